"""Mechanics of bead networks: Hertz-Mindlin contacts, the bead/contact lattice model
(mass/stiffness assembly, Bloch reduction), dispersion analysis, time integration and wave
analysis. Knows nothing of magnets."""
