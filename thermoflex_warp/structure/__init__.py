"""The satellite's structure in the floating frame: plates (bodies.py), hub and plates
(system.py), the reduced thermal prestress (prestress.py)."""
