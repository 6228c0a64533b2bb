"""Finite elements: plate meshes (mesh.py), fixed assembly patterns (assembly.py), SuperLU helpers
(linalg.py), the plate (plate.py) and thermal (thermal.py) element operators."""
