"""Geometry -> gmsh -> scikit-fem meshes with region tags. No physics."""
