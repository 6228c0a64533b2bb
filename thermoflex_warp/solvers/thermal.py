"""The thermal step of the plates' T0/T1 fields, and the thermal-only solver.

:class:`ThermalStep` is one first-order generalised-alpha step (integrator.py) with the linear
solves that ``[solver] linear_solver`` names: ``"direct"`` (SuperLU on the host, modified
Newton with a kept factor) or ``"krylov"`` (device arrays and Warp's CG, thermal_krylov.py).
Both run the same Newton loop (``integrator.newton``).  The coupled solver uses it inside its
staggered iteration; :class:`ThermalSolver` is the thermal-only run kind (the structure rigid,
the attitude the rigid satellite's).
"""
import numpy as np
import warp as wp

from ..state import State
from .integrator import newton


class ThermalStep:
    """One thermal step of a model's :class:`~thermoflex_warp.fe.thermal.ThermalSystem`; keeps the
    direct solve's factor or the Krylov solve's device arrays between steps."""

    def __init__(self, model, linear_solver=None):
        sol = model.case.solver
        self.model = model
        self.system = model.thermal
        self.scheme = model.thermal_scheme
        self.kind = linear_solver or sol.linear_solver
        self.tol, self.max_iter = float(sol.tolerance), int(sol.max_iterations)
        self.scale = self.system.scale()
        self._factor = {}           # modified Newton: the kept factor (integrator.FirstOrderAlpha.step)
        self.krylov = None
        if self.kind == "krylov":
            from .thermal_krylov import KrylovLinear
            with wp.ScopedDevice(model.device):
                self.krylov = KrylovLinear(self.system, model.device)

    def __call__(self, T, V, t, dt, fluxes_at, step_index=None, V_guess=None, tol=None, on_device=False):
        """(T_{n+1}, V_{n+1}, Newton iterations) of the step from host (T, V) at t [s] over dt [s];
        ``fluxes_at(t)`` gives the device fluxes; ``V_guess``: Newton's start for V_{n+1} (default V_n;
        a host array or a device result).  ``on_device``: with the Krylov solve, (T_{n+1}, V_{n+1}) are
        device arrays valid until the next call (a pass of the coupled step: :meth:`to_host`,
        :meth:`remember`, :meth:`pass_change`); host arrays otherwise."""
        tol = self.tol if tol is None else float(tol)
        if self.krylov is not None:
            with wp.ScopedDevice(self.model.device):
                self.krylov.fluxes_at = fluxes_at
                self.krylov.device_result = bool(on_device)
                return newton(self.scheme, self.krylov, T, V, t, dt, tol, self.max_iter, step_index, V_guess)
        system = self.system
        return self.scheme.step(T, V, t, dt, system.C, lambda T_, t_: system.residual_tangent(T_, fluxes_at(t_)),
                                self.scale, tol=tol, max_iter=self.max_iter, step_index=step_index,
                                cache=self._factor, V_guess=V_guess)

    def to_host(self, T1, V1):
        """Host (T_{n+1}, V_{n+1}) of a result (a device result is copied once; host arrays pass)."""
        return self.krylov.to_host(T1, V1) if self.krylov is not None else (T1, V1)

    def remember(self, T1):
        """T_{n+1} of a pass, kept for :meth:`pass_change` against the next pass's."""
        return self.krylov.remember(T1) if isinstance(T1, wp.array) else T1

    def pass_change(self, T1, T0):
        """(max |scale (T1 - T0)|, max |scale T1|) [K]: the change of T_{n+1} between two passes and its
        size (on the device for device results: one host read, no copy of the fields)."""
        if isinstance(T1, wp.array):
            return self.krylov.pass_change(T1, T0)
        return float(np.max(np.abs(self.scale * (T1 - T0)))), float(np.max(np.abs(self.scale * T1)))

    def midpoint(self, T_n, T_1, w):
        """T_n + w (T_{n+1} - T_n) of the step just taken: a device array with the Krylov solve
        (computed next to T_n and T_{n+1}), else a host array."""
        if self.krylov is not None:
            return self.krylov.midpoint(w)
        return T_n + w * (T_1 - T_n)

    @property
    def last_cg_iterations(self):
        """CG iterations of the last Krylov step (0 with the direct solve)."""
        return self.krylov.last_cg_iterations if self.krylov is not None else 0

    def reset_caches(self):
        self._factor = {}
        if self.krylov is not None:
            self.krylov.forget()


class ThermalSolver:
    """Thermal-only run kind: the T0/T1 fields with the plates rigid and the attitude of the rigid
    satellite (the case's prescribed profile, or its free or controlled motion)."""

    kind = "thermal-only"

    def __init__(self, model):
        self.thermal = ThermalStep(model)
        self.iterations = 0

    def step(self, model, state: State, dt: float) -> State:
        fluxes_at = model.flux_function()
        T1, V1, it = self.thermal(state.T, state.V, state.t, dt, fluxes_at, step_index=state.step + 1)
        self.iterations = it
        t1 = state.t + dt
        A, w = model.attitude.rigid(t1)
        return State(t=t1, step=state.step + 1, T=T1, V=V1, A=A, w=w)

    def reset_caches(self):
        self.thermal.reset_caches()
