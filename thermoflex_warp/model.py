"""The Model: everything constant in a run, built once from a Case on a Warp device.

    case ─► build_model(case, device) ─► Model ─► model.initial_state() ─► State
                                               ─► solver.step(model, state, dt) ─► State

A Model holds the orbit, the attitude law, one :class:`~thermoflex_warp.fe.mesh.PlateMesh` per
plate (shared by the heating, the thermal system and the structure), the per-plate heating
launchers, the thermal system, the structure (with its reduced bases), the integration schemes
and the tip-interpolation weights.  It has no time, no fields and no solver factors; its only
mutable parts are scratch device buffers (the heating's slope fields and flux outputs, whose
contents are rewritten by each use) and the rigid-attitude trajectory, a cache of a function of
time.  Which parts it has follows the run kind: thermal-only models have no structure,
mechanical-only models no heating and no thermal system.
"""
import warnings

import numpy as np
import warp as wp

from .config import check_time_step
from .config.budget import run_dt
from .errors import CaseError
from .constants import RUN_KINDS
from .environment.attitude import AttitudeModel
from .environment.heating import PlateHeating, heating_view
from .environment.orbit import Orbit
from .environment.shadow import SelfShadow
from .fe import linalg
from .fe.mesh import PlateMesh
from .fe.thermal import PlateThermal, ThermalSystem
from .solvers.integrator import FirstOrderAlpha
from .solvers.mechanical import structural_stepper
from .solvers.structural import SecondOrderAlpha
from .solvers.structural_krylov import select as select_krylov
from .state import State
from .structure.drives import SunTrackingDrive, drives_of, sun_target
from .structure.loads import CaseLoads
from .structure.modal import initial_modal_state
from .structure.system import Structure
from .warp_setup import resolve_device


class StiffGradientWarning(UserWarning):
    """dt >> tau1 with rho_inf near 1: the through-thickness gradient T1 will chatter."""


class Model:
    """The constant part of a run of ``kind`` ("coupled", "thermal-only", "mechanical-only")."""

    def __init__(self, case, device=None, coupling=None, kind="coupled"):
        if kind not in RUN_KINDS:
            raise CaseError("run kind", kind, "invalid value", ", ".join(RUN_KINDS))
        self.case = case
        self.kind = kind
        self.device = resolve_device(device or case.solver.device)
        self.coupling = coupling or case.coupling.model
        heating_view(self.coupling, np.eye(3), np.eye(3))  # validates the name
        sol = case.solver
        #: [s] the run's step (solver.thermal_dt in thermal-only runs where given)
        self.dt = run_dt(case, kind)
        self.orbit = Orbit.from_case(case)
        self.attitude = AttitudeModel(case, self.orbit)
        self.thermal_scheme = FirstOrderAlpha(float(sol.rho_inf))
        self.structural_scheme = SecondOrderAlpha(float(sol.rho_inf))
        self.structure = self.thermal = self.loads = self.shadow = None
        #: one Drive a wing (structure/drives.py; None for a [[plate]]), shared with the structure
        #: the wings (config.wings.WingLayout; a [[plate]] is a one-panel wing), built once
        self.layout = case.layout()
        self.drives = drives_of(self.layout)
        #: plate -> the moving drive that turns it
        self.plate_drives = {p: d for lay, d in zip(self.layout, self.drives)
                             if d is not None and d.moving for p in lay.plates}
        self.heaters, self.warnings = [], []
        with wp.ScopedDevice(self.device):
            self.meshes = [PlateMesh.from_plate(p) for p in case.plates]
            if kind != "thermal-only":
                check_time_step(case, self.dt)
                self.structure = Structure(case, self.device, meshes=self.meshes, drives=self.drives)
                #: the case's [[load]] entries on the structure (structure/loads.py), None without any
                self.loads = CaseLoads(self.structure, case.loads) if case.loads else None
            if kind != "mechanical-only":
                self.heaters = [PlateHeating(m, p, case.environment, self.device)
                                for m, p in zip(self.meshes, case.plates)]
                if getattr(case.environment, "self_shadowing", False):
                    #: the hub box and plates shading the plates (environment/shadow.py), None when off
                    self.shadow = SelfShadow(self.meshes, case.hub.size, self.device,
                                             earth_samples=case.environment.earth_view_samples)
                    for i, h in enumerate(self.heaters):
                        h.attach_shadow(self.shadow, i)
                self.thermal = ThermalSystem([PlateThermal(m, p, case.section_of(i), case.hub.temperature, self.device,
                                                           stack=case.stack_of(i))
                                              for i, (m, p) in enumerate(zip(self.meshes, case.plates))])
        #: per plate: (the 4 nodes of the tip element, their bilinear weights at the tip point)
        self.tips = []
        for m in self.meshes:
            e, s, t = m.tip_point
            self.tips.append((m.connectivity[e], m.bilinear_weights(s, t)))
        self._slopes = None
        if self.thermal is not None:
            self.warnings = self._check_stiffness()
        if self.structure is None:            # the rigid satellite: sun-tracking drives point ideally
            for lay, d in zip(self.layout, self.drives):
                if isinstance(d, SunTrackingDrive):
                    d.aim(self.meshes[lay.plates[0]].C_BP, case.plates[lay.plates[0]].cell_face)
                    d.ideal = (lambda t, d=d: sun_target(d, d.C_ref, *self.attitude.rigid(t),
                                                         self.orbit.environment(t).sun))

    def _check_stiffness(self):
        msgs = []
        T0 = float(self.case.thermal.initial_temperature)
        rho = self.thermal_scheme.rho_inf
        for i, p in enumerate(self.thermal.plates):
            tau1 = p.section.gradient_time_constant(T0, T0)
            ratio = self.dt / tau1
            if ratio > 10.0 and rho > 0.8:
                msg = (f"plate {i}: dt / tau1 = {ratio:.3g} (tau1 = {tau1:.3g} s) with rho_inf = "
                       f"{rho}: the through-thickness gradient T1 will flip sign each step "
                       "and the thermal moment chatter; use rho_inf <= 0.8 (e.g. the default 0.6)")
                warnings.warn(msg, StiffGradientWarning, stacklevel=4)
                msgs.append(msg)
        return msgs

    # ------------------------------------------------------------------ heating
    def slopes(self, q):
        """Device slope fields (w, w_x, w_y, w_xy per node, one (n_nodes, 4) array a plate) of the
        elastic coordinates q (scratch buffers: rewritten by the next call)."""
        if self._slopes is None:
            self._slopes = [wp.zeros((m.n_nodes, 4), dtype=wp.float64, device=self.device) for m in self.meshes]
        return self.structure.nodal_slopes_device(q, self._slopes)

    def heating(self, t, A, q=None):
        """(orbit environment, per-plate heating-kernel parameters, per-plate slope fields or None)
        at time t [s] for the computed hub attitude A (3x3, hub to inertial) and elastic coordinates
        q (None: plates undeformed).  The coupling model decides what the heating sees: the nominal
        attitude (``uncoupled``), A (``rigid-thermal``), or A and the deformed normals (``full``); with
        self-shadowing the shadow mesh is refit here to the same geometry (the deflection w only where
        the deformed normals are used)."""
        env = self.orbit.environment(t)
        A_nom, _ = self.attitude.nominal(t)
        A_heat, deformed = heating_view(self.coupling, A_nom, A)
        slopes = self.slopes(q) if (deformed and q is not None) else [None] * len(self.heaters)
        turn = {p: d.rotation(t) for p, d in self.plate_drives.items()}      # the drives' turn at t
        if self.shadow is not None:           # the shadow mesh sees what the heating sees
            self.shadow.refit(slopes, {p: R @ self.meshes[p].C_BP for p, R in turn.items()})
        return env, [h.params(env, A_heat @ turn[i] if i in turn else A_heat, deformed)
                     for i, h in enumerate(self.heaters)], slopes

    def fluxes(self, t, A, q=None):
        """Absorbed fluxes at every quadrature point, one device array (6, nq, n_elements) [W/m^2] a
        plate (the heaters' output buffers), for the state (t, A, q) as in :meth:`heating`."""
        _, params, slopes = self.heating(t, A, q)
        return [h.element_fluxes(p, sl) for h, p, sl in zip(self.heaters, params, slopes)]

    def flux_function(self):
        """t -> :meth:`fluxes` of the rigid satellite (thermal-only runs: undeformed plates, the rigid
        attitude), computed once per distinct t."""
        cache = {}

        def fluxes_at(t):
            if cache.get("t") != t:
                cache["t"] = t
                cache["fluxes"] = self.fluxes(t, self.attitude.rigid(t)[0])
            return cache["fluxes"]
        return fluxes_at

    # ------------------------------------------------------------------ thermal -> structure
    def thermal_loads(self, T):
        """(elastic load vector [N, free dofs], thermal-prestress Kg or None) of the thermal dof
        vector T: a host array, or a device array (then per-plate views of it)."""
        if isinstance(T, wp.array):
            off = self.thermal.offsets
            return self.structure.thermal_state([T[int(off[i]):int(off[i + 1])] for i in range(len(off) - 1)])
        return self.structure.thermal_state(self.thermal.split(T))

    def steady_temperatures(self, t, A, q=None, T_guess=None):
        """Steady T0/T1 (dof vector) for the fluxes frozen at (t, A, q) (see :meth:`heating`)."""
        with wp.ScopedDevice(self.device):
            T_guess = self.thermal.initial(float(self.case.thermal.initial_temperature)) if T_guess is None else T_guess
            return self.thermal.solve_steady(self.fluxes(t, A, q), T_guess)

    # ------------------------------------------------------------------ the initial state
    def initial_state(self, T=None, q_offset=None) -> State:
        """The State at t = 0: uniform T0 = ``thermal.initial_temperature`` and T1 = 0 (or the
        thermal dof vector ``T``); in a coupled run the structure starts from the static deflection
        under the initial thermal loads (membrane expansion and bending of that field), at rest
        relative to the hub, so that the run does not begin with a thermal load step that no
        physical satellite sees (plus ``q_offset``, elastic coordinates, and the clamped modes of
        ``[structure] initial_modal_amplitude``, with the elastic velocity of ``initial_modal_velocity``:
        structure/modal.initial_modal_state); the case's loads act from t = 0; the accelerations and the
        temperature rate are consistent: M a0 = Q(state), C V0 = -F(T0, 0)."""
        with wp.ScopedDevice(self.device):
            if self.thermal is not None and T is None:
                T = self.thermal.initial(float(self.case.thermal.initial_temperature))
            ms = None
            if self.structure is not None:
                st = self.structure
                q0, f_T, Kg_T = None, None, None
                if self.thermal is not None:
                    f_T, Kg_T = self.thermal_loads(T)
                    krylov, _ = select_krylov(st)                                  # [solver] linear_solver
                    if krylov is not None and (Kg_T is None or st.kg_resultants):  # formed on the device
                        q0 = krylov.stiffness(Kg_T).solve(f_T)
                    else:
                        K = st.K_ff if Kg_T is None else (st.K_ff + Kg_T)
                        q0 = (krylov.spd(K).solve(f_T) if krylov is not None      # K, Kg: bending and membrane apart
                              else linalg.solve_split(K, f_T, st.bending_membrane_groups()))
                if q_offset is not None:
                    q0 = (np.zeros(st.nf) if q0 is None else q0) + np.asarray(q_offset, dtype=float)
                qd0 = None
                sc = self.case.structure
                if sc.initial_modal_amplitude is not None or sc.initial_modal_velocity is not None:
                    dq, qd0 = initial_modal_state(st, sc.initial_modal_amplitude, sc.initial_modal_velocity)
                    q0 = dq if q0 is None else q0 + dq
                stepper = structural_stepper(
                    self, f_ext=None if f_T is None else (lambda t, s, f=f_T: f),
                    kg_thermal=None if f_T is None else (lambda t, s, K=Kg_T: K))
                ms = stepper.initial_state(self.attitude.A0, self.attitude.omega0, q0, qd0, dt=self.dt)
            if ms is None:                   # the rigid satellite of a thermal-only run
                A, w = self.attitude.rigid(0.0)
                mech, fluxes = {"A": A, "w": w}, self.fluxes(0.0, A)
            else:
                mech = ms.fields()
                fluxes = self.fluxes(0.0, ms.A, ms.q) if self.thermal is not None else None
            if self.thermal is None:
                return State(t=0.0, step=0, **mech)
            F0, _ = self.thermal.residual_tangent(T, fluxes)
            V = self.thermal_scheme.initial_rate(self.thermal.C, F0,
                                                 iterative=self.case.solver.linear_solver == "krylov")
            return State(t=0.0, step=0, T=T, V=V, **mech)

    def sync_drives(self, state: State):
        """Plan the sun-tracking drives' next step from ``state`` (a loaded or assigned one), so that what
        is computed before that step sees the drives where the state has them."""
        st = self.structure
        if st is not None and st.servos and state.drive is not None:
            st.begin_drive_step(state.t, self.dt, np.asarray(state.drive), state.A, state.w,
                                self.orbit.environment(state.t).sun)

    def check_state(self, state: State):
        """Raise a ValueError naming the first field of ``state`` that does not fit this model."""
        n_T = self.thermal.n_dofs if self.thermal is not None else None
        n_q = self.structure.nf if self.structure is not None else None
        for name, n in (("T", n_T), ("V", n_T), ("q", n_q), ("qd", n_q), ("qdd", n_q)):
            v = getattr(state, name)
            if n is None:
                continue
            if v is None or np.shape(v) != (n,):
                raise ValueError(f"state.{name}: shape {None if v is None else np.shape(v)}, this {self.kind} model "
                                 f"needs ({n},)")
        if self.structure is not None and self.structure.servos:
            n_w = len(self.structure.bodies)
            if state.drive is None or np.shape(state.drive) != (n_w, 3):
                raise ValueError(f"state.drive: shape {None if state.drive is None else np.shape(state.drive)}, this "
                                 f"model's sun-tracking drives need ({n_w}, 3) (angle, rate, reference)")
        if self.structure is not None:
            for name, shape in (("R", (3,)), ("Rd", (3,)), ("Rdd", (3,)), ("A", (3, 3)), ("w", (3,)), ("wd", (3,))):
                v = getattr(state, name)
                if v is None or np.shape(v) != shape:
                    raise ValueError(f"state.{name}: shape {None if v is None else np.shape(v)}, this {self.kind} "
                                     f"model needs {shape}")


def build_model(case, device=None, coupling=None, kind="coupled") -> Model:
    """The :class:`Model` of a case on a Warp device ("cpu", "cuda:0"; default ``[solver] device``,
    itself "cpu" by default); ``coupling`` overrides
    ``[coupling] model``; ``kind`` is the run kind it serves ("coupled", "thermal-only",
    "mechanical-only")."""
    return Model(case, device, coupling, kind)
