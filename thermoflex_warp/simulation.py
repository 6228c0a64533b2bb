"""Simulation: the convenient front of a run (DESIGN.md section 3).

    sim = Simulation(case)            # sim.model (constant), sim.state (changing), sim.solver
    sim.step() -> State               # one step of the model's dt
    sim.run(t_end) -> Results         # the time grid, the recorder, checkpoints

Three kinds of run, one solver class each (solvers/): coupled (default: attitude, elastic
plates and T0/T1 fields, one staggered iteration converged inside each step); thermal-only
(the plate temperatures with the structure rigid and the attitude as the case says); and
mechanical-only (the structure with thermal loads off).
"""
import time
from contextlib import ExitStack

import numpy as np
import warp as wp

from .config import case_to_toml, load_case
from .config.budget import check_budget, check_end_time, default_t_end, estimate
from .errors import CaseError, ConvergenceError
from .io.checkpoint import read_checkpoint, refuse, write_checkpoint
from .io.lock import output_lock
from .io.rounds import begin, tidy
from .io.progress import Progress
from .io.results import Results, versions
from .model import build_model
from .recorder import Recorder
from .solvers import make_solver
from .state import State


def time_grid(t0, t1, dt, events=()):
    """Step end times from t0 to t1 with step dt, landing exactly on each event time.

    The steps are the absolute multiples of dt, so that a run resumed at t0 steps through the same
    instants as an uninterrupted one, also from an event time: one within 0.05 dt of the multiple
    k dt took that grid point's place (the grid goes on at (k + 1) dt), one farther was inserted
    (the grid goes on at the next multiple)."""
    k0 = int(round(t0 / dt))
    if abs(t0 - k0 * dt) > 0.05 * dt:
        k0 = int(np.floor(t0 / dt))
    n = max(int(np.ceil((t1 - k0 * dt) / dt - 1e-9)), 1)
    grid = list(dt * np.arange(k0 + 1, k0 + n + 1))
    grid[-1] = t1
    for te in events:
        if not (t0 < te < t1):
            continue
        k = int(np.argmin([abs(g - te) for g in grid]))
        if abs(grid[k] - te) < 0.05 * dt and k != len(grid) - 1:
            grid[k] = te
        else:
            grid.append(te)
    return np.array(sorted(set(grid)))


class Simulation:
    """A run of a :class:`~thermoflex_warp.config.Case` on a Warp device.

    ``thermal_only=True``: temperatures with the structure rigid; ``mechanical_only=True``:
    the structure without thermal loads; neither: the coupled run.  ``coupling`` overrides
    ``[coupling] model``.  ``sim.model`` is the constant part, ``sim.state`` the changing part
    (assignable: ``sim.state = State.load(path)`` continues from it), ``sim.solver`` the solver
    of the run kind.
    """

    def __init__(self, case, device=None, coupling=None, thermal_only=False, mechanical_only=False):
        case = load_case(case)            # a Case passes through; a bundled name or a path is loaded
        if thermal_only and mechanical_only:
            raise CaseError("run", "thermal-only and mechanical-only", "one of them")
        kind = "thermal-only" if thermal_only else ("mechanical-only" if mechanical_only else "coupled")
        check_budget(estimate(case, kind))  # the model's memory, before anything is built
        self.case = case
        self.model = build_model(case, device, coupling, kind)
        self.solver = make_solver(self.model)
        self.recorder = Recorder(self.model)
        self._state = None           # the initial state, built on first use (a resume replaces it unbuilt)
        #: (total, largest a step) Newton iterations since t = 0
        self.iterations = (0, 0)
        #: Newton iterations of the last step
        self.last_iterations = 0
        self._t_end = None          # where a resumed run ends unless told otherwise
        #: True for a Simulation resumed from a folder whose run was completed (nothing left to do
        #: unless run() is given a later t_end)
        self.complete = False
        self._extendable = True      # False: a resumed completed run that kept no final state

    # -------------------------------------------------------------- what the run is
    @property
    def kind(self) -> str:
        return self.model.kind

    @property
    def device(self) -> str:
        return self.model.device

    @property
    def coupling(self) -> str:
        return self.model.coupling

    @property
    def dt(self) -> float:
        """[s] the step of the run (``solver.thermal_dt`` in thermal-only runs where given)."""
        return self.model.dt

    @property
    def t_end(self):
        """[s] where :meth:`run` ends when given no t_end: a resumed run's end time (None: the case's)."""
        return self._t_end

    @property
    def warnings(self) -> list:
        return self.model.warnings

    @property
    def state(self) -> State:
        """The current :class:`State` (at first: ``model.initial_state()``)."""
        if self._state is None:
            self._state = self.model.initial_state()
        return self._state

    @state.setter
    def state(self, state: State):
        """Continue from ``state`` (e.g. ``State.load(path)``): checked against the model; the
        solver's kept factors are dropped, as at a checkpoint, so the continuation equals a run
        resumed there."""
        self.model.check_state(state)
        self.solver.reset_caches()
        self.model.sync_drives(state)
        self._state = state

    @property
    def t(self) -> float:
        """[s] the current time."""
        return self.state.t

    def steady_temperatures(self, t=None):
        """Steady T0/T1 (dof vector) for the fluxes frozen at time t [s] (default: now), seen from
        the current state at its own time, else from the rigid satellite's attitude."""
        t = self.t if t is None else float(t)
        s, model = self.state, self.model
        if abs(s.t - t) < 1e-12 and s.A is not None:
            A, q = s.A, (s.q if self.kind == "coupled" else None)
        else:
            A, q = model.attitude.rigid(t)[0], None
        return model.steady_temperatures(t, A, q, T_guess=s.T)

    # -------------------------------------------------------------- stepping
    def step(self, dt=None) -> State:
        """Advance one step of ``dt`` [s] (default: the run's dt) and return the new State (nothing
        is recorded; :meth:`run` records)."""
        self._advance(self.t + (self.dt if dt is None else float(dt)))
        return self._state

    def _advance(self, t1):
        with wp.ScopedDevice(self.model.device):
            s = self.state
            new = self.solver.step(self.model, s, t1 - s.t)
        new.t = t1                        # the run's clock lands on its time grid
        self._state = new
        it = self.last_iterations = int(self.solver.iterations)
        self.iterations = (self.iterations[0] + it, max(self.iterations[1], it))
        if self.model.structure is not None:
            self._check_runaway()

    def _check_runaway(self):
        """Stop a run whose deflection exceeds its plate's length: the linear model no longer holds."""
        s = self._state
        tips = self.model.structure.tip_deflections(s.q)
        for i, (w, pl) in enumerate(zip(tips, self.case.plates)):
            if not np.isfinite(w) or abs(w) > pl.length:
                raise ConvergenceError(
                    f"runaway deflection at t = {s.t:.6g} s (step {s.step}): plate {i} tip deflection {w:.3e} m "
                    f"exceeds its length {pl.length} m, beyond the small-deflection model", t=s.t, step=s.step,
                    quantity=f"plate {i} tip deflection")

    # -------------------------------------------------------------- run
    def run(self, t_end=None, progress=True, checkpoint_dir=None) -> Results:
        """Integrate from the current time to ``t_end`` [s] (default ``solver.t_end``).

        ``checkpoint_dir`` is checked writable and locked for the run (io/lock.py: CaseError if it
        cannot be written or another run holds it) before the first step; with ``[output]
        checkpoint_every = N > 0`` every N steps the records so far and the state go there as one
        round committed by its manifest (io/checkpoint.py, io/rounds.py): a run killed at any
        moment leaves the previous round or the new one, whole.  The returned Results hold every
        record since t = 0, including those of the run this one resumed."""
        if not self._extendable:
            raise CaseError("t_end", t_end, "a completed run that kept no final state ([output] checkpoint_every = "
                            "0) cannot be continued; run it again from the start with the new end time")
        if t_end is None:
            t_end = self._t_end
        if t_end is None:
            t_end = default_t_end(self.case, self.kind)
        t_end = check_end_time(t_end, self.t, self.kind)       # finite, in range, after now
        check_budget(estimate(self.case, self.kind, t_end, t0=self.t))
        wall0 = time.perf_counter()
        model, rec = self.model, self.recorder
        with ExitStack() as held, wp.ScopedDevice(model.device):
            if checkpoint_dir is not None:      # checked, locked and tidied before the first step
                held.enter_context(output_lock(checkpoint_dir, key="checkpoint_dir"))
                tidy(checkpoint_dir)
                if not len(rec):
                    begin(checkpoint_dir)       # an older run's files there are no longer a round
            cyl = self.case.orbit.shadow == "cylindrical" and self.kind != "mechanical-only"
            grid = time_grid(self.t, t_end, self.dt, model.orbit.shadow_crossings(self.t, t_end) if cyl else ())
            if not len(rec):
                rec.record(self.state, 0)
            bar = Progress(self.t, t_end, self.kind, enabled=progress)
            every = int(self.case.output.every)
            ck_every = int(self.case.output.checkpoint_every)
            for k, t1 in enumerate(grid):
                try:
                    self._advance(float(t1))
                except ConvergenceError as exc:
                    bar.close()
                    exc.results = self.results(self.t, wall0, failed=str(exc))
                    raise
                step = self._state.step
                if step % every == 0 or k == len(grid) - 1:
                    rec.record(self._state, self.last_iterations)
                if ck_every and step % ck_every == 0:
                    self.solver.reset_caches()      # same iterations whether or not the run is resumed here
                    if checkpoint_dir is not None and k < len(grid) - 1:
                        write_checkpoint(checkpoint_dir, self._state, self.results(t_end, wall0, partial=True))
                bar.update(self.t)
            bar.close()
        return self.results(t_end, wall0)

    def results(self, t_end=None, wall0=None, failed=None, partial=False) -> Results:
        """The records so far as :class:`Results` (``t_end``: the run's end time for the metadata)."""
        arrays = self.recorder.arrays()
        total_it, max_it = self.iterations
        meta = {
            "case_name": self.case.name, "case": self.case.to_dict(), "run_kind": self.kind, "coupling": self.coupling,
            "device": self.device, "wall_time_s": 0.0 if wall0 is None else time.perf_counter() - wall0,
            "steps": self.state.step, "dt_s": self.dt, "t_end_s": self.t if t_end is None else t_end,
            "newton_iterations_total": total_it, "newton_iterations_max": max_it,
            "mesh": [list(p.mesh) for p in self.case.plates], "versions": versions(),
            "warnings": self.warnings, "completed": failed is None and not partial,
            **({"failure": failed} if failed else {}),
        }
        return Results(arrays, meta, case_to_toml(self.case))

    @classmethod
    def resume(cls, directory, device=None) -> "Simulation":
        """A Simulation continuing from ``directory``'s committed round (io/rounds.py): its case,
        state, records and end time (``run()`` then ends where the interrupted run would have).
        A folder that cannot be resumed (no committed round, a file damaged or edited, a state
        that does not fit the case) raises CaseError("--resume") saying what is wrong.  From a
        completed run: ``sim.complete`` is True, and ``run(t_end)`` with a later t_end extends it
        from its final state (kept where ``[output] checkpoint_every > 0``)."""
        case_path, state, partial, manifest = read_checkpoint(directory, need_state=False)
        meta = partial.meta
        complete = bool(meta.get("completed")) and (manifest is None or bool(manifest.get("final")))
        if "failure" in meta:
            raise refuse(directory, f"the run stopped with a failure ({meta['failure']})")
        if state is None and not complete:
            raise refuse(directory, "the committed round has no checkpoint.npz")
        try:
            case = load_case(str(case_path))
        except CaseError as exc:
            raise refuse(directory, f"case.toml is not a valid case ({exc})") from None
        kind = meta.get("run_kind", "coupled")
        sim = cls(case, device=device or meta.get("device"), coupling=meta.get("coupling"),
                  thermal_only=kind == "thermal-only", mechanical_only=kind == "mechanical-only")
        try:
            if state is not None:
                sim.state = state
            sim.recorder.load(partial.arrays, upto=sim.t if state is not None else None)
        except (ValueError, KeyError, IndexError) as exc:
            raise refuse(directory, f"the saved state or records do not fit case.toml's model ({exc}): the case "
                         "was edited or the files are of different runs") from None
        try:
            sim.iterations = (int(meta.get("newton_iterations_total", 0)), int(meta.get("newton_iterations_max", 0)))
            sim._t_end = None if meta.get("t_end_s") is None else float(meta["t_end_s"])
        except (TypeError, ValueError) as exc:
            raise refuse(directory, f"summary.json's run counters do not read ({exc})") from None
        sim.complete = complete
        sim._extendable = state is not None
        return sim
