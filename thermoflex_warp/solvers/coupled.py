"""The coupled rigid-flexible-thermal step: a staggered iteration converged inside each step.

Per step t_n -> t_n + h, with both schemes balanced at the same instant
t_mid = t_n + h/(1 + rho_inf) and the same weight w = 1/(1 + rho_inf) on the new state:

    repeat
        heating at t_mid from the structural mid-state (attitude A_mid; slopes of q_mid for `full`)
        thermal generalised-alpha step (Newton on the radiation)     -> T_{n+1},  T_mid = T_n + w (T_{n+1} - T_n)
        thermal loads f_T(T_mid) and thermal prestress Kg_T(T_mid)
        structural generalised-alpha step (Newton)                   -> q_{n+1}, A_{n+1}, ...
    until T_{n+1} and q_{n+1} change by less than the tolerance

The converged iterate is the solution of the monolithic coupled step (the same equations
at the same instants); see docs/coupling.md for why this form was chosen.  With the
`uncoupled` model the heating does not depend on the structure and one pass is exact.
"""
import numpy as np

from ..errors import ConvergenceError
from ..rotations import matrix_to_rotvec, rotvec_to_matrix
from ..state import State
from .mechanical import mech_state, structural_stepper, with_mech
from .structural import ROUNDOFF
from .thermal import ThermalStep


class CoupledSolver:
    """Coupled run kind: attitude, elastic plates and T0/T1 fields, the staggered iteration above
    converged inside each step.  Keeps the thermal step's factor or device arrays and the
    structural stepper's tangent."""

    kind = "coupled"

    def __init__(self, model, max_outer=12):
        self.max_outer = max_outer
        self.w_mid = 1.0 / (1.0 + model.thermal_scheme.rho_inf)
        self.coupling = model.coupling
        self.thermal = ThermalStep(model)
        self.stepper = structural_stepper(model)
        self.iterations = 0          # Newton iterations (thermal + structural, all passes) of the last step
        self.passes = 0              # staggered passes of the last step

    def reset_caches(self):
        self.thermal.reset_caches()
        self.stepper.reset_caches()

    def _mid(self, s, trial, h):
        w = self.w_mid
        if trial is None:                       # predictor: constant rates
            A_mid, q_mid = s.A @ rotvec_to_matrix(w * h * s.w), s.q + w * h * s.qd
        else:
            dth = matrix_to_rotvec(s.A.T @ trial.A)
            A_mid, q_mid = s.A @ rotvec_to_matrix(w * dth), s.q + w * (trial.q - s.q)
        if self.stepper.mode == "prescribed":   # the structure sees the profile itself at t_mid
            A_mid = self.stepper.profile(s.t + w * h)[0]
        return A_mid, q_mid

    def one_pass(self):
        """True when the heating does not depend on the structural unknowns (one pass is exact)."""
        return self.coupling == "uncoupled" or (self.coupling == "rigid-thermal" and self.stepper.mode == "prescribed")

    def step(self, model, state: State, h: float) -> State:
        s = mech_state(state)
        step_index = state.step + 1
        T_n, V_n = state.T, state.V
        t_mid = s.t + self.w_mid * h
        tol = float(model.case.solver.tolerance)
        stepper = self.stepper
        trial, T1_prev, q1_prev, A1_prev, V1 = None, None, None, None, None
        it_total = 0
        stepper.plan_drives(s, h)             # the heating of the first pass sees the drives' new turn
        for outer in range(1, self.max_outer + 1):
            A_mid, q_mid = self._mid(s, trial, h)
            fluxes = model.fluxes(t_mid, A_mid, q_mid)
            # a later pass starts the thermal Newton from the previous pass's V_{n+1}: the fluxes
            # moved only with the structure's small update, so it converges in about one iteration
            # with the Krylov solve T1 and V1 stay on the device until the step's end (to_host)
            T1, V1, it_t = self.thermal(T_n, V_n, s.t, h, lambda t, f=fluxes: f, step_index=step_index, V_guess=V1,
                                        on_device=True)
            f_T, Kg_T = model.thermal_loads(self.thermal.midpoint(T_n, T1, self.w_mid))
            stepper.f_ext = lambda t, st_, f=f_T: f
            stepper.kg_thermal = lambda t, st_, K=Kg_T: K
            if trial is not None and getattr(stepper, "warm_passes", False):
                stepper.start = stepper.accelerations(trial)
            trial, it_s = stepper.step(s, h, step_index)
            it_total += it_t + it_s
            if self.one_pass():
                break
            if T1_prev is not None:
                dT, Tref = self.thermal.pass_change(T1, T1_prev)
                Tref = max(Tref, 1.0)
                dq = float(np.max(np.abs(trial.q - q1_prev))) if trial.q.size else 0.0
                # the structural Newton's scales (docs/structure.md, Time integration): the displacement
                # d [m] of the step and the reach L [m]; the attitude change moves plate points by L dA
                L = stepper.reach
                dref = tol * stepper.displacement_scale(s, trial) + ROUNDOFF * L      # [m]
                dA = float(np.linalg.norm(matrix_to_rotvec(trial.A.T @ A1_prev)))
                if dT <= tol * Tref and dq <= dref and L * dA <= dref:
                    break
            T1_prev, q1_prev, A1_prev = self.thermal.remember(T1), trial.q.copy(), trial.A.copy()
        else:
            raise ConvergenceError(
                f"coupled iteration did not converge at t = {s.t + h:.6g} s (step {step_index}) in "
                f"{self.max_outer} passes; reduce solver.dt", t=s.t + h, step=step_index,
                quantity="coupled thermal-structural iteration")
        self.iterations, self.passes = it_total, outer
        T1, V1 = self.thermal.to_host(T1, V1)
        return with_mech(state, trial, T=T1, V=V1)
