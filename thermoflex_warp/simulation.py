"""Simulation.run: the time loop, the recorder and the results.

Three kinds of run:
- coupled (default): attitude, elastic plates and T0/T1 fields, one staggered iteration
  converged inside each step (coupled.py);
- thermal-only: the plate temperatures with the structure rigid and the attitude as the
  case says (prescribed profile, or the rigid satellite's free or controlled motion);
- mechanical-only: the structure with thermal loads off.
"""
import time
import warnings

import numpy as np
import warp as wp

from .environment.attitude import AttitudeModel, matrix_to_quat, rotation_angle_deg
from .config.case import CaseError
from .environment.heating import PlateHeating, heating_view
from .solvers.integrator import ConvergenceError, FirstOrderAlpha
from .fe.mesh import PlateMesh
from .environment.orbit import Orbit
from .io.progress import Progress
from .io.results import Results, versions
from .fe.thermal import PlateThermal, ThermalSystem
from .warp_setup import resolve_device


class StiffGradientWarning(UserWarning):
    """dt >> tau1 with rho_inf near 1: the through-thickness gradient T1 will chatter."""


def time_grid(t0, t1, dt, events=()):
    """Step end times from t0 to t1 with step dt, landing exactly on each event time.

    Where t0 lies on the grid k dt the steps are the absolute multiples of dt, so that a run
    resumed at t0 steps through the same instants as an uninterrupted one."""
    k0 = int(round(t0 / dt))
    if abs(t0 - k0 * dt) <= 1e-9 * dt:
        n = max(int(np.ceil((t1 - k0 * dt) / dt - 1e-9)), 1)
        grid = list(dt * np.arange(k0 + 1, k0 + n + 1))
    else:
        n = max(int(np.ceil((t1 - t0) / dt - 1e-9)), 1)
        grid = list(t0 + dt * np.arange(1, n + 1))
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
    """A run of a :class:`~thermoflex_warp.config.case.Case` on a Warp device.

    ``thermal_only=True``: temperatures with the structure rigid; ``mechanical_only=True``:
    the structure without thermal loads; neither: the coupled run.
    """

    def __init__(self, case, device=None, coupling=None, thermal_only=False, mechanical_only=False):
        if thermal_only and mechanical_only:
            raise CaseError("run", "thermal-only and mechanical-only", "one of them")
        self.case = case
        self.mechanical_only = mechanical_only
        self.device = resolve_device(device or case.solver.device)
        self.coupling = coupling or case.coupling.model
        heating_view(self.coupling, np.eye(3), np.eye(3))  # validates the name
        self.thermal_only = thermal_only
        self.dt = float(case.solver.thermal_dt or case.solver.dt) if thermal_only else float(case.solver.dt)
        self.orbit = Orbit.from_case(case)
        self.attitude = AttitudeModel(case, self.orbit)
        self.integrator = FirstOrderAlpha(float(case.solver.rho_inf))
        self.t = 0.0
        self.step_index = 0
        self.warnings = []
        self.mech = None
        if not thermal_only:
            from .config.case import check_time_step
            from .solvers.mechanical import MechanicalModel
            check_time_step(case, self.dt)
            with wp.ScopedDevice(self.device):
                self.mech = MechanicalModel(case, self.orbit, self.attitude, self.device)
            if mechanical_only:
                self._records = {}
                self._iterations = (0, 0)
                return
        with wp.ScopedDevice(self.device):
            self.meshes = [PlateMesh.from_plate(p) for p in case.plates]
            self.heaters = [PlateHeating(m, p, case.environment, self.device) for m, p in zip(self.meshes, case.plates)]
            self.plates = [PlateThermal(m, p, case.material_of(i), case.hub.temperature, self.device)
                           for i, (m, p) in enumerate(zip(self.meshes, case.plates))]
        self.thermal = ThermalSystem(self.plates)
        self._scale = self.thermal.scale()
        self.krylov = None
        self._thermal_factor = {}        # modified Newton: the kept thermal factor (integrator.FirstOrderAlpha.step)
        if case.solver.linear_solver == "krylov":      # device-resident Newton + Warp CG (thermal_krylov.py)
            from .solvers.thermal_krylov import KrylovThermalStepper
            self.krylov = KrylovThermalStepper(self.thermal, self.integrator, self.device)
        self._tips = []
        for m in self.meshes:
            e, s, t = m.tip_point
            self._tips.append((m.connectivity[e], m.bilinear_weights(s, t)))
        self.warnings = self._check_stiffness()
        self.t = 0.0
        self.step_index = 0
        self.T = self.thermal.initial(float(case.thermal.initial_temperature))
        self.V = None
        self.coupled = None
        self._records = {}
        self._iterations = (0, 0)
        if self.mech is not None:
            from .solvers.coupled import CoupledStep
            self.coupled = CoupledStep(self)

    @property
    def kind(self) -> str:
        if self.thermal_only:
            return "thermal-only"
        return "mechanical-only" if self.mechanical_only else "coupled"

    # -------------------------------------------------------------- checks
    def _check_stiffness(self):
        msgs = []
        T0 = float(self.case.thermal.initial_temperature)
        for i, p in enumerate(self.plates):
            tau1 = p.section.gradient_time_constant(T0, T0)
            ratio = self.dt / tau1
            if ratio > 10.0 and self.integrator.rho_inf > 0.8:
                msg = (f"plate {i}: dt / tau1 = {ratio:.3g} (tau1 = {tau1:.3g} s) with rho_inf = "
                       f"{self.integrator.rho_inf}: the through-thickness gradient T1 will flip sign each step "
                       "and the thermal moment chatter; use rho_inf <= 0.8 (e.g. the default 0.6)")
                warnings.warn(msg, StiffGradientWarning, stacklevel=3)
                msgs.append(msg)
        return msgs

    # -------------------------------------------------------------- physics
    def attitude_at(self, t):
        """(nominal A, computed A, computed omega) at t (computed: the current structural state in a
        coupled run, the rigid satellite's attitude in a thermal-only run)."""
        A_nom, _ = self.attitude.nominal(t)
        if self.mech is not None and abs(self.mech.state.t - t) < 1e-12:
            return A_nom, self.mech.state.A, self.mech.state.w
        A, w = self.attitude.rigid(t)
        return A_nom, A, w

    def heating_params(self, t):
        """(environment, per-plate kernel parameters, per-plate slope fields or None) at time t."""
        env = self.orbit.environment(t)
        A_nom, A, _ = self.attitude_at(t)
        A_heat, deformed = heating_view(self.coupling, A_nom, A)
        slopes = [None] * len(self.heaters)
        if deformed and self.coupled is not None and abs(self.mech.state.t - t) < 1e-12:
            slopes = self.coupled.slopes(self.mech.state.q)
        return env, [h.params(env, A_heat, deformed) for h in self.heaters], slopes

    def _fluxes_factory(self):
        cache = {}

        def fluxes_at(t):
            if cache.get("t") != t:
                _, params, slopes = self.heating_params(t)
                cache["t"] = t
                cache["fluxes"] = [h.element_fluxes(p, sl) for h, p, sl in zip(self.heaters, params, slopes)]
            return cache["fluxes"]
        return fluxes_at

    def _residual_factory(self):
        fluxes_at = self._fluxes_at = self._fluxes_factory()
        return lambda T, t: self.thermal.residual_tangent(T, fluxes_at(t))

    def thermal_step(self, T, V, t, dt, fluxes_at, step_index=None, V_guess=None):
        """One generalised-alpha thermal step from (T, V) at t [s]; ``fluxes_at(t)`` gives the device
        fluxes.  Direct (SuperLU on the host) or device Krylov, as solver.linear_solver says.
        ``V_guess``: Newton's starting V_{n+1} (default V_n)."""
        sol = self.case.solver
        kw = dict(tol=float(sol.tolerance), max_iter=int(sol.max_iterations), step_index=step_index,
                  V_guess=V_guess)
        if self.krylov is not None:
            with wp.ScopedDevice(self.device):
                return self.krylov.step(T, V, t, dt, fluxes_at, **kw)
        return self.integrator.step(T, V, t, dt, self.thermal.C,
                                    lambda T_, t_: self.thermal.residual_tangent(T_, fluxes_at(t_)), self._scale,
                                    cache=self._thermal_factor, **kw)

    def prepare(self):
        """Consistent initial temperature rate C V0 = -F(T0, t0) (done once, before the first step)."""
        if self.mechanical_only:
            return
        if getattr(self, "_residual", None) is None:
            self._residual = self._residual_factory()
        if self.V is None:
            with wp.ScopedDevice(self.device):
                F0, _ = self._residual(self.T, self.t)
                self.V = self.integrator.initial_rate(self.thermal.C, F0)

    def steady_temperatures(self, t=None):
        """Steady T0/T1 (dof vector) for the fluxes frozen at time t [s] (default: now)."""
        t = self.t if t is None else float(t)
        with wp.ScopedDevice(self.device):
            _, params, slopes = self.heating_params(t)
            fluxes = [h.element_fluxes(p, sl) for h, p, sl in zip(self.heaters, params, slopes)]
            return self.thermal.solve_steady(fluxes, self.T)

    # -------------------------------------------------------------- recorder
    def _record(self, rec, t, iterations):
        if self.mechanical_only:
            self.mech.record(rec, iterations)
            if self.case.output.fields:
                from .io import fields
                fields.record(self, rec)
            return
        env, params, slopes = self.heating_params(t)
        A_nom, A, w = self.attitude_at(t)
        if self.mech is not None:
            self.mech.record(rec, iterations)
        else:
            rec.setdefault("time", []).append(t)
        rec.setdefault("illumination", []).append(env.f_sun)
        tm, td, tmax, tmin, fl = [], [], [], [], []
        for p, h, prm, sl, Tp, (nodes, wts) in zip(self.plates, self.heaters, params, slopes,
                                                   self.thermal.split(self.T), self._tips):
            T0 = float(wts @ Tp[2 * nodes])
            T1 = float(wts @ Tp[2 * nodes + 1])
            tm.append(T0)
            td.append(p.section.h * T1)
            top, bot = p.face_temperatures(Tp)
            tmax.append(max(top.max(), bot.max()))
            tmin.append(min(top.min(), bot.min()))
            fl.append(h.point_fluxes(prm, sl)[0])
        fl = np.array(fl)  # (plate, 6)
        rec.setdefault("tip_temperature_mean", []).append(tm)
        rec.setdefault("tip_temperature_difference", []).append(td)
        rec.setdefault("temperature_max", []).append(tmax)
        rec.setdefault("temperature_min", []).append(tmin)
        rec.setdefault("tip_flux_solar", []).append(fl[:, 0:2].T)
        rec.setdefault("tip_flux_albedo", []).append(fl[:, 2:4].T)
        rec.setdefault("tip_flux_ir", []).append(fl[:, 4:6].T)
        if self.mech is None:
            rec.setdefault("attitude_quaternion", []).append(matrix_to_quat(A))
            rec.setdefault("angular_velocity", []).append(w)
            rec.setdefault("attitude_error_deg", []).append(rotation_angle_deg(A_nom, A))
            rec.setdefault("angular_momentum", []).append(self.attitude.angular_momentum(A, w))
            rec.setdefault("newton_iterations", []).append(iterations)
        if self.case.output.fields:
            from .io import fields
            fields.record(self, rec, params, slopes)

    # -------------------------------------------------------------- run
    def run(self, t_end=None, progress=True, checkpoint_dir=None) -> Results:
        """Integrate from the current time to ``t_end`` [s] (default ``solver.t_end``).

        With ``checkpoint_dir`` and ``[output] checkpoint_every = N > 0``, every N steps the
        integrator state and the records so far go to ``checkpoint_dir/checkpoint.npz``, and
        ``results.npz`` / ``summary.json`` are refreshed, each written atomically (write, then
        rename): a run killed at any moment leaves complete files.  The returned Results hold
        every record since t = 0, including those of the run this one resumed."""
        if t_end is None and getattr(self, "default_t_end", None):
            t_end = self.default_t_end
        if t_end is None:
            sol = self.case.solver
            t_end = sol.thermal_t_end if (self.thermal_only and sol.thermal_t_end) else sol.t_end
        t_end = float(t_end)
        if t_end <= self.t:
            raise CaseError("solver.t_end", t_end, f"> {self.t} s (the current time)")
        wall0 = time.perf_counter()
        with wp.ScopedDevice(self.device):
            self.prepare()
            cyl = self.case.orbit.shadow == "cylindrical" and not self.mechanical_only
            grid = time_grid(self.t, t_end, self.dt, self.orbit.shadow_crossings(self.t, t_end) if cyl else ())
            rec = self._records
            if not rec:
                self._record(rec, self.t, 0)
            bar = Progress(self.t, t_end, self.kind, enabled=progress)
            total_it, max_it = self._iterations
            every = int(self.case.output.every)
            ck_every = int(self.case.output.checkpoint_every)
            for k, t1 in enumerate(grid):
                try:
                    it = self._step(float(t1) - self.t)
                except ConvergenceError as exc:
                    bar.close()
                    exc.results = self._results(rec, self.t, wall0, k, total_it, max_it, failed=str(exc))
                    raise
                self.t = float(t1)
                self.step_index += 1
                total_it += it
                max_it = max(max_it, it)
                self._iterations = (total_it, max_it)
                if self.step_index % every == 0 or k == len(grid) - 1:
                    self._record(rec, self.t, it)
                if ck_every and self.step_index % ck_every == 0:
                    if self.mech is not None:       # same iterations whether or not the run is resumed here
                        self.mech.stepper._lu = None
                    self._thermal_factor = {}       # the kept thermal factor too
                    if checkpoint_dir is not None and k < len(grid) - 1:
                        from .io.checkpoint import write_checkpoint
                        write_checkpoint(self, checkpoint_dir, self._results(
                            rec, t_end, wall0, self.step_index, total_it, max_it, failed=None, partial=True), t_end)
                bar.update(self.t)
            bar.close()
        return self._results(rec, t_end, wall0, self.step_index, total_it, max_it)

    def _step(self, dt):
        """One step of the run's kind; returns its Newton iterations."""
        index = self.step_index + 1
        if self.mech is not None:
            it = self.mech.step(dt, index) if self.mechanical_only else self.coupled.step(dt, index)
            self._check_runaway(index)
            return it
        self.T, self.V, it = self.thermal_step(self.T, self.V, self.t, dt, self._fluxes_at, step_index=index)
        return it

    def _check_runaway(self, index):
        """Stop a run whose deflection exceeds its plate's length: the linear model no longer holds."""
        tips = self.mech.structure.tip_deflections(self.mech.state.q)
        for i, (w, pl) in enumerate(zip(tips, self.case.plates)):
            if not np.isfinite(w) or abs(w) > pl.length:
                t = self.mech.state.t
                raise ConvergenceError(
                    f"runaway deflection at t = {t:.6g} s (step {index}): plate {i} tip deflection {w:.3e} m exceeds "
                    f"its length {pl.length} m, beyond the small-deflection model", t=t, step=index,
                    quantity=f"plate {i} tip deflection")

    def _results(self, rec, t_end, wall0, steps, total_it, max_it, failed=None, partial=False):
        arrays = {k: np.asarray(v, dtype=float) for k, v in rec.items()}
        arrays["newton_iterations"] = arrays["newton_iterations"].astype(np.int32)
        if self.case.output.fields:
            from .io import fields
            arrays.update(fields.static_arrays(self))
        kind = self.kind
        meta = {
            "case_name": self.case.name, "case": self.case.to_dict(), "run_kind": kind, "coupling": self.coupling,
            "device": self.device, "wall_time_s": time.perf_counter() - wall0,
            "steps": steps, "dt_s": self.dt, "t_end_s": t_end,
            "newton_iterations_total": total_it, "newton_iterations_max": max_it,
            "mesh": [list(p.mesh) for p in self.case.plates], "versions": versions(),
            "warnings": self.warnings, "completed": failed is None and not partial,
            **({"failure": failed} if failed else {}),
        }
        from .config.case import case_to_toml
        return Results(arrays, meta, case_to_toml(self.case))
