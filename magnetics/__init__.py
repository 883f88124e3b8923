"""Magnetostatics of permanent magnets and soft-steel beads: B-H laws, closed-form reference
fields, scalar-potential FEM (scikit-fem) and Maxwell-stress forces. Knows nothing of elasticity."""
