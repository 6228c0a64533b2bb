"""Each example runs at a small size and writes its figure."""
import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_orbit_temperatures(tmp_path):
    """Adding albedo and Earth IR only adds heat: the tip is never colder with more loads on."""
    mod = load("orbit_temperatures")
    res = mod.main(["--output", str(tmp_path), "--mesh", "4x2", "--dt", "60", "--t-end", "3000"])
    assert (tmp_path / "orbit_temperatures.png").stat().st_size > 0
    T = [r["tip_temperature_mean"][:, 0] for r in res.values()]
    assert np.all(T[1] >= T[0] - 1e-9) and np.all(T[2] >= T[1] - 1e-9)
    assert np.max(T[2] - T[0]) > 5.0
