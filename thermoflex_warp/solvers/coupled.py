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
import warp as wp

from ..environment.attitude import matrix_to_rotvec, rotvec_to_matrix
from ..environment.heating import heating_view
from .integrator import ConvergenceError


class CoupledStep:
    def __init__(self, sim, max_outer=12):
        self.sim = sim
        self.max_outer = max_outer
        self.w_mid = 1.0 / (1.0 + sim.integrator.rho_inf)
        self._slopes = [wp.zeros((m.n_nodes, 4), dtype=wp.float64, device=sim.device) for m in sim.meshes]
        self.last_outer = 0
        f_T, Kg_T = self.thermal_loads(sim.T)
        sim.mech.start_in_thermal_equilibrium(f_T, Kg_T)

    def thermal_loads(self, T):
        """(elastic load vector, thermal-prestress Kg or None) of the thermal dof vector T (host, or
        a device array: then per-plate views of it)."""
        if isinstance(T, wp.array):
            off = self.sim.thermal.offsets
            return self.sim.mech.structure.thermal_state([T[int(off[i]):int(off[i + 1])] for i in range(len(off) - 1)])
        return self.sim.mech.structure.thermal_state(self.sim.thermal.split(T))

    # ------------------------------------------------------------------ helpers
    def slopes(self, q):
        """Device slope fields (w, w_x, w_y, w_xy per node) of the elastic coordinates q."""
        return self.sim.mech.structure.nodal_slopes_device(q, self._slopes)

    def fluxes(self, t, A_comp, q):
        """Element fluxes at time t for the computed attitude and deflection (device arrays per plate)."""
        sim = self.sim
        env = sim.orbit.environment(t)
        A_nom, _ = sim.attitude.nominal(t)
        A_heat, deformed = heating_view(sim.coupling, A_nom, A_comp)
        slopes = self.slopes(q) if deformed else [None] * len(sim.heaters)
        out = []
        for h, sl in zip(sim.heaters, slopes):
            out.append(h.element_fluxes(h.params(env, A_heat, deformed), sl))
        return out, env, (A_heat, deformed, slopes)

    def _mid(self, s, trial, h):
        w = self.w_mid
        stepper = self.sim.mech.stepper
        if trial is None:                       # predictor: constant rates
            A_mid, q_mid = s.A @ rotvec_to_matrix(w * h * s.w), s.q + w * h * s.qd
        else:
            dth = matrix_to_rotvec(s.A.T @ trial.A)
            A_mid, q_mid = s.A @ rotvec_to_matrix(w * dth), s.q + w * (trial.q - s.q)
        if stepper.mode == "prescribed":        # the structure sees the profile itself at t_mid
            A_mid = stepper.profile(s.t + w * h)[0]
        return A_mid, q_mid

    def one_pass(self):
        """True when the heating does not depend on the structural unknowns (one pass is exact)."""
        model = self.sim.coupling
        return model == "uncoupled" or (model == "rigid-thermal" and self.sim.mech.stepper.mode == "prescribed")

    # ------------------------------------------------------------------ the step
    def step(self, h, step_index):
        sim = self.sim
        mech = sim.mech
        s = mech.state
        T_n, V_n = sim.T, sim.V
        t_mid = s.t + self.w_mid * h
        scale = sim._scale
        tol = float(sim.case.solver.tolerance)
        trial, T1_prev, q1_prev, A1_prev, V1 = None, None, None, None, None
        it_total = 0
        for outer in range(1, self.max_outer + 1):
            A_mid, q_mid = self._mid(s, trial, h)
            fluxes, _, _ = self.fluxes(t_mid, A_mid, q_mid)
            # a later pass starts the thermal Newton from the previous pass's V_{n+1}: the fluxes
            # moved only with the structure's small update, so it converges in about one iteration
            T1, V1, it_t = sim.thermal_step(T_n, V_n, s.t, h, lambda t, f=fluxes: f, step_index=step_index,
                                            V_guess=V1)
            if sim.krylov is not None:              # T_mid on the device, next to T_n and T_{n+1}
                f_T, Kg_T = self.thermal_loads(sim.krylov.midpoint(self.w_mid))
            else:
                f_T, Kg_T = self.thermal_loads(T_n + self.w_mid * (T1 - T_n))
            mech.stepper.f_ext = lambda t, st_, f=f_T: f
            mech.stepper.kg_thermal = lambda t, st_, K=Kg_T: K
            trial, it_s = mech.stepper.step(s, h, step_index)
            it_total += it_t + it_s
            if self.one_pass():
                break
            if T1_prev is not None:
                dT = float(np.max(np.abs(scale * (T1 - T1_prev))))
                dq = float(np.max(np.abs(trial.q - q1_prev))) if trial.q.size else 0.0
                Tref = max(float(np.max(np.abs(scale * T1))), 1.0)
                qref = max(float(np.max(np.abs(trial.q))) if trial.q.size else 0.0, 1e-9)
                dA = float(np.linalg.norm(matrix_to_rotvec(trial.A.T @ A1_prev)))
                dA_ref = tol * float(np.linalg.norm(s.w)) * h + 1e-14      # [rad]; floor above round-off
                if dT <= tol * Tref and dq <= tol * qref and dA <= dA_ref:
                    break
            T1_prev, q1_prev, A1_prev = T1, trial.q.copy(), trial.A.copy()
        else:
            raise ConvergenceError(
                f"coupled iteration did not converge at t = {s.t + h:.6g} s (step {step_index}) in "
                f"{self.max_outer} passes; reduce solver.dt", t=s.t + h, step=step_index,
                quantity="coupled thermal-structural iteration")
        mech.state = trial
        sim.T, sim.V = T1, V1
        self.last_outer = outer
        return it_total
