"""The State of a run: everything that changes from one step to the next, and nothing else.

A solver advances it (``solver.step(model, state, dt) -> State``); the Simulation keeps the
current one (``sim.state``, assignable); a checkpoint is ``State.save`` and a resume
``State.load``.  Constant things (meshes, operators, the orbit, the attitude law) live in the
:class:`~thermoflex_warp.model.Model`; kept factors and device copies live in the solvers.

Which fields a run kind fills: thermal-only runs T, V and the rigid satellite's attitude (A, w;
the R..., q... fields are None); mechanical-only runs the structural fields (T, V None);
coupled runs all of them.
"""
import json
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .io.atomic import atomic_savez

#: the arrays of a State, in file order
ARRAY_FIELDS = ("T", "V", "R", "Rd", "Rdd", "A", "w", "wd", "q", "qd", "qdd", "drive")
FORMAT = "thermoflex-state/1"


@dataclass
class State:
    """The changing part of a run (SI units; shapes below, n_T thermal and n_q elastic dofs)."""

    #: [s] time since the start of the run
    t: float = 0.0
    #: [-] steps taken since t = 0
    step: int = 0
    #: (n_T,) thermal dofs: per plate, per node (T0 [K], T1 [K/m]) interleaved; plates in case order
    T: np.ndarray | None = None
    #: (n_T,) their rate dT/dt [K/s, K/(m s)] (the first-order generalised-alpha scheme carries it)
    V: np.ndarray | None = None
    #: (3,) hub centre position [m], inertial axes of the frame that follows the centre of mass
    R: np.ndarray | None = None
    #: (3,) hub centre velocity [m/s], inertial axes
    Rd: np.ndarray | None = None
    #: (3,) hub centre acceleration [m/s^2], inertial axes (Chung-Hulbert carries true accelerations)
    Rdd: np.ndarray | None = None
    #: (3, 3) hub attitude: maps hub axes to inertial axes
    A: np.ndarray | None = None
    #: (3,) hub angular velocity [rad/s], hub axes
    w: np.ndarray | None = None
    #: (3,) hub angular acceleration [rad/s^2], hub axes
    wd: np.ndarray | None = None
    #: (n_q,) elastic coordinates of every plate's free dofs [m, rad] (modal amplitudes [-] with
    #: ``structure.modes`` > 0), plates in case order
    q: np.ndarray | None = None
    #: (n_q,) their rates [m/s, rad/s]
    qd: np.ndarray | None = None
    #: (n_q,) their accelerations [m/s^2, rad/s^2]
    qdd: np.ndarray | None = None
    #: (n_wings, 3) the sun-tracking drives' servo state: angle [rad], rate [rad/s], reference [rad]
    #: (structure/drives.py; None without one)
    drive: np.ndarray | None = None

    def copy(self) -> "State":
        """A deep copy (every array copied)."""
        return replace(self, **{k: None if getattr(self, k) is None else np.array(getattr(self, k))
                                for k in ARRAY_FIELDS})

    def arrays(self) -> dict:
        """The fields as a name -> array dict (None fields left out)."""
        out = {"t": np.float64(self.t), "step": np.int64(self.step)}
        for k in ARRAY_FIELDS:
            v = getattr(self, k)
            if v is not None:
                out[k] = np.asarray(v, dtype=np.float64)
        return out

    def save(self, path) -> Path:
        """Write the state to ``path`` (.npz), atomically (a temporary file, then a rename)."""
        path = Path(path)
        arrays = self.arrays()
        arrays["format"] = np.frombuffer(json.dumps({"format": FORMAT}).encode(), dtype=np.uint8)
        atomic_savez(path, arrays)
        return path

    @classmethod
    def load(cls, path) -> "State":
        """Read a state written by :meth:`save`."""
        with np.load(Path(path)) as z:
            data = {k: z[k] for k in z.files}
        fmt = json.loads(bytes(data.pop("format", np.zeros(0, np.uint8))).decode() or "{}").get("format")
        if fmt != FORMAT:
            raise ValueError(f"{path}: not a thermoflex state file (format {fmt!r}, expected {FORMAT!r})")
        vals = {k: data[k].copy() for k in ARRAY_FIELDS if k in data}
        return cls(t=float(data["t"]), step=int(data["step"]), **vals)

    def equals(self, other, rtol=0.0) -> bool:
        """Field-by-field equality, to ``rtol`` relative to each array's largest entry."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a is None or b is None:
                if a is not b:
                    return False
                continue
            a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
            if a.shape != b.shape:
                return False
            if np.max(np.abs(a - b), initial=0.0) > rtol * max(float(np.max(np.abs(b), initial=0.0)), 1e-300):
                return False
        return True
