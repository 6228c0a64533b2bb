"""The structural side of a run: structure + stepper from a case, and its recorder.

Attitude modes (DESIGN.md section 2): ``free`` (no external torque), ``prescribed``
(the hub follows the profile; its centre is held at the origin), ``controlled`` (PD torque
on the hub towards ``target``).
"""

from ..fe import linalg
from ..environment.attitude import matrix_to_quat, resolve_attitude, rotation_angle_deg
from .structural import SecondOrderAlpha, StructuralStepper, pd_torque
from ..structure.system import Structure



class MechanicalModel:
    def __init__(self, case, orbit, attitude_model, device="cpu", f_ext=None, kg_thermal=None):
        self.case = case
        self.attitude = attitude_model
        self.structure = Structure(case, device)
        att = case.attitude
        mode = att.mode
        torque, gains = None, (0.0, 0.0)
        if mode == "controlled":
            _, target = resolve_attitude(att.target, orbit)
            torque, gains = pd_torque(target, float(att.kp), float(att.kd)), (float(att.kp), float(att.kd))
        sol = case.solver
        self.stepper = StructuralStepper(
            self.structure, SecondOrderAlpha(float(sol.rho_inf)), mode=mode,
            profile=attitude_model.prescribed if mode == "prescribed" else None, torque=torque,
            torque_gains=gains, f_ext=f_ext, kg_thermal=kg_thermal, tol=float(sol.tolerance),
            max_iter=int(sol.max_iterations))
        self.state = self.stepper.initial_state(attitude_model.A0, attitude_model.omega0)

    def start_in_thermal_equilibrium(self, f_T, Kg_T=None):
        """Start from the static deflection under the initial thermal loads (membrane expansion and
        bending of the initial T0/T1 field), at rest relative to the hub, so that the run does not
        begin with a thermal load step that no physical satellite sees."""
        st = self.structure
        K = st.K_ff if Kg_T is None else (st.K_ff + Kg_T)
        q0 = linalg.solve_split(K, f_T, st.bending_membrane_groups())   # K, Kg: bending and membrane apart
        self.stepper.f_ext = lambda t, s, f=f_T: f
        self.stepper.kg_thermal = lambda t, s, K=Kg_T: K
        self.state = self.stepper.initial_state(self.attitude.A0, self.attitude.omega0, q0)

    def step(self, h, step_index=None):
        self.state, it = self.stepper.step(self.state, h, step_index)
        return it

    def record(self, rec, iterations):
        s = self.state
        st = self.structure
        A_nom, _ = self.attitude.nominal(s.t)
        p, H = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)
        rec.setdefault("time", []).append(s.t)
        rec.setdefault("tip_deflection", []).append(st.tip_deflections(s.q))
        rec.setdefault("attitude_quaternion", []).append(matrix_to_quat(s.A))
        rec.setdefault("angular_velocity", []).append(s.w.copy())
        rec.setdefault("attitude_error_deg", []).append(rotation_angle_deg(A_nom, s.A))
        rec.setdefault("angular_momentum", []).append(H)
        rec.setdefault("linear_momentum", []).append(p)
        rec.setdefault("newton_iterations", []).append(iterations)
