"""Second-order generalised-alpha (Chung & Hulbert 1993) on the floating-frame equations,
with a rotation-vector (Lie-group) update of the hub attitude (Bruels & Cardona 2010).

    alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1), gamma = 1/2 - alpha_m + alpha_f,
    beta = (1 - alpha_m + alpha_f)^2 / 4
    x_{n+1} = x_n + h v_n + h^2 ((1/2 - beta) a_n + beta a_{n+1}),  v_{n+1} = v_n + h ((1 - gamma) a_n + gamma a_{n+1})
    A_{n+1} = A_n exp(skew(dtheta)),  dtheta = h w_n + h^2 ((1/2 - beta) w'_n + beta w'_{n+1})
    balance:  M(x_{n+1-af}) a_{n+1-am} = Q(t_{n+1-af}, x_{n+1-af}, v_{n+1-af})

with the intermediate attitude A_n exp((1 - alpha_f) skew(dtheta)) on the geodesic, so the
attitude stays a rotation (the quaternion unit) by construction.  The loads act at
t_n + h/(1 + rho_inf), the same instant as the thermal scheme's.  Newton iterations on the
accelerations use the tangent (1 - am) M + (1 - af)(gamma h C_t + beta h^2 K_t), with the
elastic block factorised once per step and the six rigid unknowns through a bordered
Schur complement.
"""
import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from ..fe import linalg
from ..rotations import matrix_to_rotvec, rotvec_to_matrix, skew
from ..timing import timed
from .integrator import same_step
from ..structure.resultant_kg import ResultantKg
from .structural_krylov import select as select_krylov

#: round-off floor of a position correction, relative to the reach L of the plate points [-]
#: (positions of size L carry ~1e-16 L each; the test must not ask for less than a few dozen of them)
ROUNDOFF = 1e-14
#: later coupled passes of the device path start the Newton from the previous pass (StructuralStepper.warm_passes)
WARM_PASSES = True


@dataclass(frozen=True)
class SecondOrderAlpha:
    rho_inf: float = 0.6

    @property
    def alpha_m(self):
        return (2.0 * self.rho_inf - 1.0) / (self.rho_inf + 1.0)

    @property
    def alpha_f(self):
        return self.rho_inf / (self.rho_inf + 1.0)

    @property
    def gamma(self):
        return 0.5 - self.alpha_m + self.alpha_f

    @property
    def beta(self):
        return 0.25 * (1.0 - self.alpha_m + self.alpha_f) ** 2


class BorderedMass:
    """The mass matrix [[Mrr, Mrf], [Mrf^T, M_ff]] kept as blocks (dense 6-row border + sparse)."""

    def __init__(self, Mrr, Mrf, Mff):
        self.Mrr, self.Mrf, self.Mff = Mrr, Mrf, Mff

    def __matmul__(self, a):
        ar, af = a[:6], a[6:]
        return np.concatenate([self.Mrr @ ar + self.Mrf @ af, self.Mrf.T @ ar + self.Mff @ af])

    def solve(self, Q, lu_ff):
        """a = M^-1 Q by block elimination with a factor of the constant M_ff (``lu_ff.solve``):
        a_r = (Mrr - Mrf M_ff^-1 Mrf^T)^-1 (Q_r - Mrf M_ff^-1 Q_f), a_f = M_ff^-1 (Q_f - Mrf^T a_r),
        and one step of iterative refinement against the whole product."""
        n = self.Mrr.shape[0]
        Mrf = np.asarray(self.Mrf.toarray() if sp.issparse(self.Mrf) else self.Mrf)
        Y = lu_ff.solve(np.ascontiguousarray(Mrf.T))                       # M_ff^-1 Mrf^T  (nf, n)
        schur = np.asarray(self.Mrr) - Mrf @ Y

        def once(r):
            y = lu_ff.solve(np.ascontiguousarray(r[n:]))
            ar = np.linalg.solve(schur, r[:n] - Mrf @ y)
            return np.concatenate([ar, y - Y @ ar])

        Q = np.asarray(Q, dtype=float)
        a = once(Q)
        return a + once(Q - self @ a)

    def sparse(self):
        return sp.bmat([[sp.csr_matrix(self.Mrr), sp.csr_matrix(self.Mrf)],
                        [sp.csr_matrix(self.Mrf.T), self.Mff]], format="csr")


class _Solver:
    """A ``solve`` function with SuperLU's interface (``.solve(b)``)."""

    def __init__(self, solve):
        self.solve = solve


#: the structural fields of a state, after its time t
MECH_FIELDS = ("R", "Rd", "Rdd", "A", "w", "wd", "q", "qd", "qdd", "drive")


@dataclass
class MechState:
    """Everything the structural integrator carries (true accelerations: Chung-Hulbert form)."""

    t: float
    R: np.ndarray
    Rd: np.ndarray
    Rdd: np.ndarray
    A: np.ndarray
    w: np.ndarray
    wd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    #: (n_wings, 3) sun-tracking drives' angle [rad], rate [rad/s], reference [rad]; None without one
    drive: np.ndarray | None = None

    def fields(self) -> dict:
        """The fields after t by name (those of a :class:`~thermoflex_warp.state.State` too)."""
        return {k: getattr(self, k) for k in MECH_FIELDS}


class StructuralStepper:
    """Time stepping of a :class:`~thermoflex_warp.structure.system.Structure`.

    ``attitude`` is "free", "controlled" (``torque(t, A, w) -> tau``) or "prescribed"
    (``profile(t) -> (A, w, w')``; the hub centre is then held at the origin).
    ``f_ext(t, state) -> elastic load`` and ``kg_thermal(t, state) -> Kg`` add thermal effects;
    ``loads(t, A, q) -> (Q_R inertial, Q_w hub, Q_q)`` the case's external loads (structure/loads.py).
    """

    def __init__(self, structure, scheme: SecondOrderAlpha, mode="free", profile=None, torque=None,
                 torque_gains=(0.0, 0.0), f_ext=None, kg_thermal=None, tol=1e-8, max_iter=30, loads=None,
                 sun=None):
        self.st = structure
        #: t -> the inertial sun direction (the sun-tracking drives' target), None without them
        self.sun = sun
        self.scheme = scheme
        self.mode = mode
        self.profile = profile
        self.torque = torque
        self.kp, self.kd = torque_gains
        self.f_ext = f_ext
        self.kg_thermal = kg_thermal
        self.loads = loads
        self.tol, self.max_iter = tol, max_iter
        self.nr = 0 if mode == "prescribed" else 6
        self.refactor_after = 3
        self.factorizations = 0       # tangent factorisations since construction (a counter for tests and benches)
        self._lu = None
        self._lu_h = None
        self._lu_mass = None          # factor of the constant M_ff for the initial accelerations (freed by step)
        #: [solver] linear_solver = "krylov": the multigrid-Krylov backend (structural_krylov.py), else None;
        #: krylov_reason says why it falls back to the direct solves where krylov was asked for
        self.krylov, self.krylov_reason = select_krylov(structure)
        #: the accelerations of a state to start the next step's Newton from, instead of the last state's
        #: (a later coupled pass: the previous pass's converged ones, solvers/coupled.py); used once
        self.start = None

    @property
    def warm_passes(self) -> bool:
        """A later coupled pass starts the Newton from the previous pass's accelerations: with the
        device solves ("krylov", the full model), where a Newton iteration is a Krylov solve.  The
        "direct" path keeps the last state's start, so its results (and stored references) stay as
        they were; both converge to the same solution within the Newton tolerance."""
        return WARM_PASSES and self.krylov is not None

    def accelerations(self, s):
        """The Newton's unknowns of a state: (R'', w', q'') or q'' (prescribed attitude)."""
        return np.concatenate([s.Rdd, s.wd, s.qdd]) if self.nr else s.qdd.copy()

    def reset_caches(self):
        """Drop the kept tangent factor (the next step factorises afresh, as a new stepper would)."""
        self._lu = None

    # ------------------------------------------------------------------ initial state
    def initial_state(self, A0, w0, q0=None, qd0=None, dt=None):
        """The state at t = 0 with consistent accelerations; ``dt`` the run's step, which plans the
        sun-tracking drives' first step (their acceleration at t = 0 enters the balance)."""
        st = self.st
        q = np.zeros(st.nf) if q0 is None else np.array(q0, float)
        qd = np.zeros(st.nf) if qd0 is None else np.array(qd0, float)
        if self.mode == "prescribed":
            A, w, wd = self.profile(0.0)
            R = np.zeros(3)
            Rd = np.zeros(3)
        else:
            A, w, wd = np.array(A0, float), np.array(w0, float), np.zeros(3)
            _, S, _, _, Sb = st.state_terms(q)
            R = -A @ S / st.mass                                   # system centre of mass at the origin
            Rd = -A @ (np.cross(w, S) + Sb @ qd) / st.mass         # and at rest
        drive = st.drive_array(0.0, A, w, self.sun(0.0)) if st.servos else None
        s = MechState(0.0, R, Rd, np.zeros(3), A, w, wd, q, qd, np.zeros(st.nf), drive)
        if drive is not None and dt is not None:
            self.plan_drives(s, float(dt))
        a = self._solve_accelerations(s)
        if self.mode != "prescribed":
            s.Rdd, s.wd = a[:3], a[3:6]
        s.qdd = a[self.nr:]
        return s

    def _solve_accelerations(self, s):
        """Accelerations of a state: M a = Q, with M_ff (constant) factorised once per stepper and
        the 6-row rigid border eliminated (BorderedMass.solve)."""
        M, Q = self._mass_and_forces(s, s.t, s.Rdd, s.wd)[:2]
        if self._lu_mass is None:
            self._lu_mass = (self.krylov.mass() if self.krylov is not None
                             else linalg.factorize_split(self.st.M_ff, self.st.bending_membrane_groups()))
        if isinstance(M, BorderedMass):
            return M.solve(Q, self._lu_mass)
        return self._lu_mass.solve(np.asarray(Q, dtype=float))

    # ------------------------------------------------------------------ equations
    def _mass_and_forces(self, s, t, Rdd, wd):
        st = self.st
        st.set_time(t)                      # the drives' turn at the instant of the balance
        Bs, S, I, Mwf, Sb = st.state_terms(s.q)
        Kg = st.geometric_stiffness(s.A, Rdd, s.w, wd)
        if self.kg_thermal is not None:
            Kt = self.kg_thermal(t, s)
            if Kt is not None:
                Kg = Kt if Kg is None else Kg + Kt
        fext = self.f_ext(t, s) if self.f_ext is not None else None
        ext = self.loads(t, s.A, s.q) if self.loads is not None else None
        if ext is not None:
            fext = ext[2] if fext is None else fext + ext[2]
        Qf = st.elastic_forces(s.w, s.q, s.qd, Bs, Kg, fext)
        if self.mode == "prescribed":
            Qf = Qf - Mwf.T @ wd - Sb.T @ (s.A.T @ Rdd)
            return st.mass_operator, Qf, (None, None, Kg, None)
        tau = self.torque(t, s.A, s.w) if self.torque is not None else None
        QR, Qw = st.rigid_forces(s.A, s.w, s.q, s.qd, Bs, S, I, Sb, tau)
        if ext is not None:
            QR, Qw = QR + ext[0], Qw + ext[1]
        Mrr, Mrf = st.rigid_block(s.A, S, I, Mwf, Sb)
        return BorderedMass(Mrr, Mrf, st.mass_operator), np.concatenate([QR, Qw, Qf]), (Mrr, Mrf, Kg, I)

    # ------------------------------------------------------------------ one step
    def step(self, s: MechState, h: float, step_index=None) -> tuple:
        """One step; returns (state at t + h, Newton iterations).

        Modified Newton: the factorised tangent is kept from step to step (it changes only
        through the slowly varying rate, deflection and stiffening) and refreshed when a
        step needs more than ``refactor_after`` iterations, when h changes, or when a stale
        tangent fails to converge.  The converged solution is the same either way.
        """
        self._lu_mass = None          # the initial states are done: free M_ff's factor before the tangent's
        self.plan_drives(s, h)
        try:
            return self._attempts(s, h, step_index)
        finally:
            self.start = None         # a start is for the one step it was set for

    def _attempts(self, s, h, step_index):
        for attempt in range(2):
            stale = self._lu is not None and same_step(self._lu_h, h) and attempt == 0
            try:
                out, it = self._newton(s, h, step_index, reuse=stale)
            except ConvergenceError:
                if stale:
                    self._lu = None
                    continue
                raise
            if it > self.refactor_after:
                self._lu = None
            return out, it
        raise AssertionError("unreachable")

    def plan_drives(self, s, h):
        """The sun-tracking servos' motion over the step from s (structure/drives.py; idempotent)."""
        if s.drive is not None:
            self.st.begin_drive_step(s.t, h, s.drive, s.A, s.w, self.sun(s.t))

    def _newton(self, s, h, step_index, reuse):
        sc = self.scheme
        am, af, b = sc.alpha_m, sc.alpha_f, sc.beta
        nr = self.nr
        a_n = self.accelerations(s)
        start = self.start
        a1 = start.copy() if start is not None and start.shape == a_n.shape else a_n.copy()
        t_f = s.t + (1.0 - af) * h
        pre = self._predictor(s, h)
        length = self.reach
        change = np.inf
        if not reuse:
            self._lu = None
        for it in range(1, self.max_iter + 1):
            trial, mid = self._states(s, a_n, a1, h, t_f, pre)
            a_m = (1.0 - am) * a1 + am * a_n
            if nr:
                M, Q, (Mrr, Mrf, Kg, I) = self._mass_and_forces(mid, t_f, a_m[:3], a_m[3:6])
            else:
                M, Q, (_, _, Kg, _) = self._mass_and_forces(mid, t_f, np.zeros(3), mid.wd)
            r = M @ a_m - Q
            if not np.all(np.isfinite(r)):
                raise ConvergenceError(f"structural residual is not finite at t = {t_f:.6g} s (step {step_index})",
                                       t=t_f, step=step_index, quantity="structural residual")
            with timed("solve"):
                if self._lu is None:
                    if nr:
                        Mrr, Mrf = self.st.rigid_block(np.eye(3), *self._hub_terms(mid))
                    self._lu = self._factor(mid, Kg, h, nr, (Mrr, Mrf, I) if nr else None)
                    self._lu_h = h
                    self.factorizations += 1
                if nr:                               # hub-axes form of the translational rows
                    r = r.copy()
                    r[:3] = mid.A.T @ r[:3]
                    da = -self._lu(r)
                    da[:3] = mid.A @ da[:3]
                else:
                    da = -self._lu(r)
            a1 = a1 + da
            dq = b * h * h * np.abs(da[nr:])
            change = float(dq.max()) if dq.size else 0.0
            if nr:   # rotation (times the reach) and hub translation corrections, metres
                change = max(change, b * h * h * float(np.abs(da[3:6]).max()) * length,
                             b * h * h * float(np.abs(da[:3]).max()))
            if change <= self.tol * self.displacement_scale(s, trial) + ROUNDOFF * length:
                trial, _ = self._states(s, a_n, a1, h, t_f, pre)
                return trial, it
        raise ConvergenceError(
            f"structural Newton did not converge at t = {s.t + h:.6g} s (step {step_index}): last displacement "
            f"correction {change:.3e} m after {self.max_iter} iterations; reduce solver.dt",
            t=s.t + h, step=step_index, quantity="displacement correction")

    def displacement_scale(self, s, trial) -> float:
        """The displacement d [m] of the plate points that a step s -> trial describes (docs/structure.md,
        Time integration): the elastic one from the undeformed plate, max(|q_n|, |q_n+1|) (inf-norm), or
        the rigid one over the step, L |dtheta| and |R_n+1 - R_n|, whichever is largest.  The Newton
        corrections (and the coupled passes' changes) are converged below tol * d."""
        dq = max(float(np.max(np.abs(s.q))), float(np.max(np.abs(trial.q)))) if s.q.size else 0.0
        dth = float(np.linalg.norm(matrix_to_rotvec(s.A.T @ trial.A)))
        return max(dq, self.reach * dth, float(np.linalg.norm(trial.R - s.R)))

    def _hub_terms(self, mid):
        _, S, I, Mwf, Sb = self.st.state_terms(mid.q)
        return S, I, Mwf, Sb

    @functools.cached_property
    def reach(self):
        """The reach L [m]: the largest distance of a plate point from the hub centre, |r_root| + |(L, W/2)|
        (a rotation correction dtheta moves the plate points by up to L dtheta); a constant of the structure."""
        return max(float(np.linalg.norm(m.root)) + float(np.hypot(m.length, 0.5 * m.width)) for m in self.st.meshes)

    def _predictor(self, s, h):
        """The parts of a step's flexible states that do not depend on the accelerations a1: q_n + h q'_n,
        (1/2 - beta) q''_n, (1 - gamma) q''_n, alpha_f q_n, alpha_f q'_n (formed once a step: each Newton
        iterate's states then take four vector operations where they took seven)."""
        sc = self.scheme
        af, g, b = sc.alpha_f, sc.gamma, sc.beta
        return s.q + h * s.qd, (0.5 - b) * s.qdd, (1.0 - g) * s.qdd, af * s.q, af * s.qd

    def _states(self, s, a_n, a1, h, t_f, pre=None):
        """(trial state at t + h, the alpha-level state at t_f) of the accelerations a1; ``pre`` the step's
        :meth:`_predictor` (formed here if None).  The flexible vectors are the same operations in the
        same order as the Newmark formulas written out (IEEE addition and multiplication commute), so
        the same numbers, formed in place."""
        sc = self.scheme
        af, g, b = sc.alpha_f, sc.gamma, sc.beta
        nr = self.nr
        qdd1 = a1[nr:]
        P0, P1, P2, P3, P4 = self._predictor(s, h) if pre is None else pre
        q1 = b * qdd1                   # q_n + h q'_n + h^2 ((1/2 - beta) q''_n + beta q''_1)
        q1 += P1
        q1 *= h * h
        q1 += P0
        qd1 = g * qdd1                  # q'_n + h ((1 - gamma) q''_n + gamma q''_1)
        qd1 += P2
        qd1 *= h
        qd1 += s.qd
        qm = (1 - af) * q1              # (1 - alpha_f) x_1 + alpha_f x_n
        qm += P3
        qdm = (1 - af) * qd1
        qdm += P4
        t1 = s.t + h
        if nr:
            Rdd1, wd1 = a1[:3], a1[3:6]
            R1 = s.R + h * s.Rd + h * h * ((0.5 - b) * s.Rdd + b * Rdd1)
            Rd1 = s.Rd + h * ((1.0 - g) * s.Rdd + g * Rdd1)
            dth = h * s.w + h * h * ((0.5 - b) * s.wd + b * wd1)
            A1 = s.A @ rotvec_to_matrix(dth)
            w1 = s.w + h * ((1.0 - g) * s.wd + g * wd1)
            Af = s.A @ rotvec_to_matrix((1.0 - af) * dth)
            mid = MechState(t_f, (1 - af) * R1 + af * s.R, (1 - af) * Rd1 + af * s.Rd, None, Af,
                            (1 - af) * w1 + af * s.w, None, qm, qdm, None)
            trial = MechState(t1, R1, Rd1, Rdd1.copy(), A1, w1, wd1.copy(), q1, qd1, qdd1.copy())
            trial.drive = None if s.drive is None else self.st.drive_array(t1)
        else:
            A1, w1, wd1 = self.profile(t1)
            Af, wf, wdf = self.profile(t_f)
            mid = MechState(t_f, np.zeros(3), np.zeros(3), None, Af, wf, wdf, qm, qdm, None)
            trial = MechState(t1, np.zeros(3), np.zeros(3), np.zeros(3), A1, w1, wd1, q1, qd1, qdd1.copy())
            trial.drive = None if s.drive is None else self.st.drive_array(t1)
        return trial, mid

    def _factor(self, mid, Kg, h, nr, rigid):
        sc = self.scheme
        am, af, g, b = sc.alpha_m, sc.alpha_f, sc.gamma, sc.beta
        st = self.st
        if self.krylov is not None and (Kg is None or isinstance(Kg, ResultantKg)) and st.D_joint is None:
            # formed on the device from Ms, K and Kg's resultants (fe/device_matrices.py)
            d = st.case.damping
            lu_ff = self.krylov.tangent_parts([bd.C for bd in st.bodies], mid.w, Kg, 1.0 - am, (1.0 - af) * g * h,
                                              (1.0 - af) * b * h * h,
                                              (float(d.rayleigh_mass), float(d.rayleigh_stiffness)))
        else:
            Kt = st.K_ff + st.centrifugal_stiffness(mid.w)
            if Kg is not None:
                Kt = Kt + Kg
            Ct = st.D_ff + st.coriolis_matrix(mid.w)
            Jff = ((1.0 - am) * st.M_ff + (1.0 - af) * (g * h * Ct + b * h * h * Kt)).tocsc()
            lu_ff = self.krylov.tangent(Jff) if self.krylov is not None else linalg.factorize(Jff)
        if st.modal is not None:      # the rank-k modal damping by Woodbury (structure/modal.py says why)
            lu_ff = _Solver(st.modal.woodbury(lu_ff.solve, (1.0 - af) * g * h))
        if not nr:
            return lu_ff.solve
        Mrr, Mrf, I = rigid
        Jrr = (1.0 - am) * Mrr
        w = mid.w
        gyro = skew(w) @ I - skew(I @ w)
        Jrr[3:, 3:] += (1.0 - af) * (g * h * (gyro + self.kd * np.eye(3)) + b * h * h * self.kp * np.eye(3))
        Jrf = (1.0 - am) * Mrf
        Y = lu_ff.solve(np.ascontiguousarray(Jrf.T))          # Jff^-1 Jfr
        Schur = Jrr - Jrf @ Y
        Sinv = np.linalg.inv(Schur)

        def solve(r):
            rr, rf = r[:nr], r[nr:]
            zf = lu_ff.solve(rf)
            xr = Sinv @ (rr - Jrf @ zf)
            xf = zf - Y @ xr
            return np.concatenate([xr, xf])
        return solve

