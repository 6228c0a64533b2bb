"""Reduced-order structure ([structure] modes = N): converges to the full model as modes are added
(DESIGN.md section 2, 'Reduced order')."""
import numpy as np

from thermoflex_warp import load_case
from thermoflex_warp.analysis import free_floating_frequencies
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.structure import Structure

BASE = {"plate.0.mesh": [6, 3], "attitude.angular_velocity": [0.0, 0.02, 0.01]}


def test_free_floating_frequencies_converge_with_modes():
    """Ritz projection on the clamped modes: the free-floating frequencies approach the full model's from
    above (Rayleigh-Ritz upper bounds) and the error falls as modes are added."""
    case = load_case("leo-solar-array").override(BASE)
    full = free_floating_frequencies(Structure(case), 3)
    errs = []
    for n in (3, 6, 12):
        red = free_floating_frequencies(Structure(case.override({"structure.modes": n})), 3)
        assert red.size >= 1 and np.all(red >= full[:red.size] * (1 - 1e-9))   # upper bounds, to eigensolver round-off
        errs.append((red[0] - full[0]) / full[0])
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-6


def test_transient_converges_to_the_full_model():
    """A coupled free-floating run through the eclipse exit: the tip deflection of the reduced model
    approaches the full model's as modes are added (monotone, below 1 % at 24 modes); the thermal
    fields stay on the full mesh in both."""
    case = load_case("leo-solar-array").override(BASE)
    ref = Simulation(case).run(t_end=8.0, progress=False)
    scale = np.max(np.abs(ref["tip_deflection"]))
    errs = []
    for n in (2, 6, 24):
        r = Simulation(case.override({"structure.modes": n})).run(t_end=8.0, progress=False)
        errs.append(np.max(np.abs(r["tip_deflection"] - ref["tip_deflection"])) / scale)
        assert r["tip_temperature_mean"].shape == ref["tip_temperature_mean"].shape
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.01, errs
