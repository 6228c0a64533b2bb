"""The environment of the satellite: orbit, sun, shadow and view factors (orbit.py), attitude laws
(attitude.py), the heating launch (heating.py)."""
