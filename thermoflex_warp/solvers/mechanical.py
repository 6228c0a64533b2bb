"""The structural stepper of a model, and the mechanical-only solver (thermal loads off).

Attitude modes (DESIGN.md section 2): ``free`` (no external torque), ``prescribed`` (the hub
follows the profile; its centre is held at the origin), ``controlled`` (PD torque on the hub
towards ``target``).
"""
from ..environment.attitude import pd_torque, resolve_attitude
from ..state import State
from .reduced_fast import ReducedStepper
from .structural import MECH_FIELDS, MechState, StructuralStepper


def structural_stepper(model, f_ext=None, kg_thermal=None) -> StructuralStepper:
    """The generalised-alpha stepper of ``model.structure`` for the case's attitude mode: the dense
    step of reduced_fast.py for the reduced model (it runs StructuralStepper's Newton where it does not
    apply), StructuralStepper for the full one."""
    case = model.case
    att = case.attitude
    mode = att.mode
    torque, gains, target = None, (0.0, 0.0), None
    if mode == "controlled":
        _, target = resolve_attitude(att.target, model.orbit)
        torque, gains = pd_torque(target, float(att.kp), float(att.kd)), (float(att.kp), float(att.kd))
    sol = case.solver
    reduced = model.structure.n_modes > 0
    cls, kw = (ReducedStepper, {"pd_target": target}) if reduced else (StructuralStepper, {})
    return cls(
        model.structure, model.structural_scheme, mode=mode,
        profile=model.attitude.prescribed if mode == "prescribed" else None, torque=torque,
        torque_gains=gains, f_ext=f_ext, kg_thermal=kg_thermal, tol=float(sol.tolerance),
        max_iter=int(sol.max_iterations), loads=None if model.loads is None else model.loads.at,
        sun=lambda t: model.orbit.environment(t).sun, **kw)


def mech_state(state: State) -> MechState:
    """The structural part of a State, as the stepper carries it."""
    return MechState(state.t, *(getattr(state, k) for k in MECH_FIELDS))


def with_mech(state: State, ms: MechState, **thermal) -> State:
    """The State one step after ``state`` with the structural part ``ms`` (and thermal fields)."""
    return State(t=ms.t, step=state.step + 1, **ms.fields(), **thermal)


class MechanicalSolver:
    """Mechanical-only run kind: the floating-frame structure without thermal loads."""

    kind = "mechanical-only"

    def __init__(self, model):
        self.stepper = structural_stepper(model)
        self.iterations = 0

    def step(self, model, state: State, dt: float) -> State:
        ms, it = self.stepper.step(mech_state(state), dt, state.step + 1)
        self.iterations = it
        return with_mech(state, ms)

    def reset_caches(self):
        self.stepper.reset_caches()
