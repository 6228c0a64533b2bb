"""Checkpoints: every vector the integrators carry, and the records so far (crash-safe runs).

``DIR/checkpoint.npz`` holds the time and step index, the thermal T and its rate V (the
first-order generalised-alpha carries V = dT/dt), the whole structural state of the
Chung-Hulbert scheme (positions, velocities and the true accelerations it carries: R, R', R'',
A, w, w', q, q', q''), the Newton-iteration counts and every record since t = 0.  It is written
to a temporary name and renamed (atomic on POSIX), after ``results.npz`` and ``summary.json``
have been refreshed the same way; ``case.toml`` beside them is what a resume reads back.

The modified-Newton tangent that the structural stepper keeps between steps is dropped at
each checkpoint, so an uninterrupted run and a resumed one take the same iterations and
agree to round-off.
"""
import json
from pathlib import Path

import numpy as np

from .results import atomic_savez

MECH_FIELDS = ("t", "R", "Rd", "Rdd", "A", "w", "wd", "q", "qd", "qdd")


def write_checkpoint(sim, directory, partial_results, t_end=None):
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    partial_results.save(d, figure=False)
    arrays = {"t": np.float64(sim.t), "step_index": np.int64(sim.step_index),
              "iterations": np.array(sim._iterations, dtype=np.int64)}
    if not sim.mechanical_only:
        arrays["T"], arrays["V"] = sim.T, sim.V
    if sim.mech is not None:
        for f in MECH_FIELDS:
            arrays[f"mech_{f}"] = np.asarray(getattr(sim.mech.state, f))
        sim.mech.stepper._lu = None
    sim._thermal_factor = {}
    for k, v in sim._records.items():
        arrays[f"rec_{k}"] = np.asarray(v)
    meta = {"kind": sim.kind, "coupling": sim.coupling, "device": sim.device, "t_end": t_end}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    atomic_savez(d / "checkpoint.npz", arrays)


def resume(directory, device=None):
    """A :class:`~thermoflex_warp.simulation.Simulation` restored from ``directory``'s last checkpoint."""
    from ..config.case import CaseError, load_case
    from ..solvers.structural import MechState
    from ..simulation import Simulation
    d = Path(directory)
    if not (d / "checkpoint.npz").exists() or not (d / "case.toml").exists():
        raise CaseError("--resume", str(d), "a run directory with checkpoint.npz and case.toml "
                        "(run with [output] checkpoint_every > 0)")
    case = load_case(str(d / "case.toml"))
    with np.load(d / "checkpoint.npz") as z:
        ck = {k: z[k] for k in z.files}
    meta = json.loads(bytes(ck["meta"]).decode())
    sim = Simulation(case, device=device or meta["device"], coupling=meta["coupling"],
                     thermal_only=meta["kind"] == "thermal-only", mechanical_only=meta["kind"] == "mechanical-only")
    sim.t = float(ck["t"])
    sim.step_index = int(ck["step_index"])
    sim._iterations = tuple(int(x) for x in ck["iterations"])
    if "T" in ck:
        sim.T, sim.V = ck["T"].copy(), ck["V"].copy()
        sim.prepare()          # builds the residual closure; V is kept
    if sim.mech is not None:
        vals = {f: ck[f"mech_{f}"].copy() for f in MECH_FIELDS}
        vals["t"] = float(vals["t"])
        sim.mech.state = MechState(**vals)
    sim._records = {k[4:]: list(v) for k, v in ck.items() if k.startswith("rec_")}
    sim.default_t_end = meta.get("t_end")       # a resumed run ends where the interrupted one would have
    return sim
