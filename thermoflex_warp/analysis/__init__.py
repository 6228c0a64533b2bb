"""Analyses built on the model: natural frequencies (modes.py) and the linearised thermal-flutter
analysis (stability.py)."""
