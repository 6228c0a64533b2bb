"""Linearised thermal-flutter analysis (DESIGN.md section 2, 'Stability'; docs/coupling.md).

About a steady sunlit state: the orbit position frozen at ``phase_deg`` (refused in shadow),
the hub at rest in its equilibrium attitude (``attitude``: "prescribed" holds it at the case's
initial attitude, the default; "free" leaves it free, at the initial attitude with zero momentum;
"controlled" puts it under the case's PD law about its target, frozen at t = 0), the temperatures
T* and the static thermal deflection q* that the frozen fluxes produce together (a fixed point: the
full model's heating depends on q*).  Generalised coordinates x = (R, theta, q): hub translation
(inertial axes), hub rotation theta (A = A* exp(skew theta), hub axes) and the elastic coordinates:

    M(q*) x'' + D x' + K x = B T           K = diag(0, kp I, K_e + Kg_T(T*)), D = diag(0, kd I, D_e)
    C T'  + J_T T + R_theta theta + R_q q = 0

(the velocity terms of the floating frame -- Coriolis, centrifugal, gyroscopic -- are products of
small quantities at rest and drop out; M's elastic rows carry Kg of the hub accelerations times q*
when geometric stiffening is on).  R_q and R_theta, the change of the absorbed-heat residual with
the elastic coordinates (the deformed normal of every quadrature point) and with the hub rotation,
come from one-sided differences of the heating kernel (the max(n.s, 0) switch has a one-sided
derivative at grazing incidence).  The rigid coordinates that carry no stiffness -- the
translation, and the rotation of a free hub -- obey momentum conservation, M_ee x_e'' + M_ek x_k''
= 0, and are eliminated exactly: x_e = -M_ee^-1 M_ek x_k (zero momentum, and the neutral offset
of a free hub's attitude, which only shifts the equilibrium, set to zero), so

    M_r = M_kk - M_ke M_ee^-1 M_ek,   R_r = R_k - R_e M_ee^-1 M_ek,

and their zero eigenvalues (6 for the translation, 6 more for a free rotation) are reported apart:
the rest of the spectrum is that of the reduced system (tests/test_stability_free.py checks it
against the unreduced one).  Flutter is an eigenvalue with a positive real part.

Single-mode reduction (for K and tau, and the cubic): mode phi (M-orthonormal) with frequency w --
the clamped mode of plate 0 with the thermal prestress, (K + Kg_T(T*)) phi = w^2 M phi, as the full
system has it (the free-floating mode of M_r for a free hub) -- and T_d the tip temperature
difference [K]:
    q_m'' + 2 zeta w q_m' + w^2 q_m = w^2 p T_d,    tau T_d' + T_d = T* + dT_d/dq_m q_m,
    p = phi^T B dT(T_d = 1 K) / w^2,   K = -phi^T B dT_fast(phi) / w^2,
    dT_fast(phi): the quasi-steady temperature change of a unit modal deflection with each node's
    mean temperature held (the mean's radiative time constant, minutes, is far above the period:
    it does not follow the oscillation; with it the gain would take its slow part too),
    tau = rho c h^2 / (12 (k_z + h sigma (eps_t T_t^3 + eps_b T_b^3)))   at the tip,
    zeta = phi^T D phi / (2 w),
    tau s^3 + (1 + 2 zeta w tau) s^2 + (2 zeta w + w^2 tau) s + w^2 (1 + K) = 0.
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from ..config.case import load_case
from ..errors import CaseError
from ..environment.attitude import resolve_attitude
from ..environment.orbit import Orbit
from ..fe import linalg
from ..model import build_model
from ..rotations import matrix_to_quat, rotvec_to_matrix
from ..structure.modal import modal_damping_matrix

#: the hub in the analysis: held, free, or under the case's PD law
ATTITUDES = ("prescribed", "free", "controlled")
#: rigid coordinates (0-2 translation, 3-5 rotation) eliminated by momentum conservation
_ELIMINATED = {"prescribed": (), "free": (0, 1, 2, 3, 4, 5), "controlled": (0, 1, 2)}
#: rotation step of the heating's attitude derivative [rad] (as the elastic one, 1e-7 m)
_EPS_THETA = 1e-7


class StabilityModel:
    """The linearised coupled system about the steady sunlit state of a case."""

    def __init__(self, case, device=None, attitude="prescribed"):
        case = load_case(case)
        if attitude not in ATTITUDES:
            raise CaseError("attitude", attitude, f"one of {', '.join(ATTITUDES)}")
        for w, wing in enumerate(case.wings):
            if wing.drive != "fixed" and (wing.drive == "sun-tracking" or wing.drive_rate != 0.0):
                raise CaseError(f"wing.{w}.drive", wing.drive, "a moving drive has no steady state to linearise about",
                                '"fixed" (docs/wings.md, "Drives")')
        self.case = case
        self.attitude = attitude
        att = case.attitude
        self.gains = (float(att.kp), float(att.kd)) if attitude == "controlled" else (0.0, 0.0)
        spec = att.target if attitude == "controlled" else att.initial
        over = {"attitude.mode": "prescribed", "attitude.profile": "inertial"}
        if attitude == "controlled" or att.mode != "prescribed" or att.profile != "inertial":
            # the heating model holds the hub at the equilibrium attitude; the hub's motion about it
            # is in the linear algebra below
            A0, _ = resolve_attitude(spec, Orbit.from_case(case), 0.0)
            over["attitude.initial"] = list(matrix_to_quat(A0))
        self.model = build_model(case.override(over), device)
        self.env = self.model.orbit.environment(0.0)
        if self.env.f_sun < 1.0:
            raise CaseError("orbit.phase_deg", case.orbit.phase_deg,
                            f"a sunlit orbit position (illumination there is {self.env.f_sun:.3g})")
        self.st = self.model.structure
        self.A = self.model.attitude.A0
        self.deformed = self.model.coupling == "full"
        self.nf = self.st.nf
        self.nt = self.model.thermal.n_dofs
        self.eliminated = _ELIMINATED[attitude]
        self.kept_rigid = tuple(j for j in range(6) if attitude != "prescribed" and j not in self.eliminated)

    @property
    def rigid_zero_eigenvalues(self) -> int:
        """The exact zeros that the elimination takes out (two per eliminated rigid coordinate)."""
        return 2 * len(self.eliminated)

    # ------------------------------------------------------------------ pieces
    def fluxes(self, q, A=None):
        """Device fluxes at the frozen orbit position (t = 0), hub at attitude A (default the equilibrium),
        plates deflected by q."""
        return self.model.fluxes(0.0, self.A if A is None else A, q)

    def residual(self, T, q, A=None):
        with wp.ScopedDevice(self.model.device):
            F, J = self.model.thermal.residual_tangent(T, self.fluxes(q, A))
        return F, J

    def steady(self, max_iter=60, tol=1e-10, depth=5):
        """The steady state (T*, q*): q = G(q), G(q) = (K + Kg_T(T))^-1 f_T(T) with T the steady
        temperatures of the fluxes that q's deformed plates absorb.  Plain iteration converges at the
        rate of the static loop gain -- 0.74 on thermal-flutter, where the mean temperature's change
        reaches the bending through the prestress on q*: ~80 iterations to 1e-10 -- and not at all
        where the gain exceeds 1 (a reduced basis whose prestressed stiffness is near zero), so the
        iteration is Anderson-accelerated (depth 5).  Converged when |G(q) - q| <= tol |G(q)| (inf-norm),
        or when the change stops halving below 1e-8 |G(q)| (the solves' round-off floor); ConvergenceError
        otherwise."""
        from ..errors import ConvergenceError
        model = self.model
        q = np.zeros(self.nf)
        T = model.thermal.initial(float(model.case.thermal.initial_temperature))
        dF, dG, prev = [], [], None
        change = np.inf
        for _ in range(max_iter):
            with wp.ScopedDevice(model.device):
                T = model.thermal.solve_steady(self.fluxes(q), T)
            f_T, Kg_T = model.thermal_loads(T)
            Kt = self.st.K_ff if Kg_T is None else self.st.K_ff + Kg_T
            g = linalg.solve(Kt, f_T)
            r = g - q
            last, change = change, float(np.max(np.abs(r)))
            scale = max(float(np.max(np.abs(g))), 1e-12)
            # converged below tol, or stalled at the round-off floor of the solves (a stiff stack's
            # thin metal faces give the steady thermal solve a floor of ~1e-10 relative: solve_steady)
            if change <= tol * scale or (change <= 1e-8 * scale and change >= 0.5 * last):
                self.T, self.q, self.Kt = T, g, Kt
                return T, g
            if prev is not None:
                dF.append(r - prev[0])
                dG.append(g - prev[1])
                del dF[:-depth], dG[:-depth]
            prev = (r, g)
            if dF:
                gamma = np.linalg.lstsq(np.column_stack(dF), r, rcond=None)[0]
                q = g - np.column_stack(dG) @ gamma
            else:
                q = g
        raise ConvergenceError(
            f"the steady sunlit state (temperatures with the static deflection they cause) did not converge in "
            f"{max_iter} iterations: last change {change:.3e} m (a static thermal divergence, K <= -1, or a "
            f"reduced basis too poor for the thermal prestress: raise structure.modes or use 0)",
            t=0.0, quantity="steady deflection")

    def operators(self):
        T, q = self.T, self.q
        F0, J = self.residual(T, q)
        self.J_T = J.toarray()
        Rq = np.zeros((self.nt, self.nf))
        if self.deformed:
            if self.st.n_modes > 0:       # the reduced model's coordinates are clamped modes: all of them
                bend = np.arange(self.nf)
            else:                         # the full model's out-of-plane dofs (u, v do not tilt the normal)
                bend = np.flatnonzero(np.concatenate([b.fe.direction[b.fe.free] for b in self.st.bodies]) == 2)
            for j in bend:
                eps = 1e-7
                dq = q.copy()
                dq[j] += eps
                Rq[:, j] = (self.residual(T, dq)[0] - F0) / eps
        self.R_q = Rq
        # the heating's change with the hub rotation (zero when the heating sees the nominal attitude)
        self.R_theta = np.zeros((self.nt, 3))
        if self.attitude != "prescribed" and self.model.coupling != "uncoupled":
            for j in range(3):
                e = np.zeros(3)
                e[j] = _EPS_THETA
                self.R_theta[:, j] = (self.residual(T, q, self.A @ rotvec_to_matrix(e))[0] - F0) / _EPS_THETA
        f0, Kg0 = self.model.thermal_loads(T)
        B = np.zeros((self.nf, self.nt))
        for i in range(self.nt):
            dT = T.copy()
            dT[i] += 1.0
            f, Kg = self.model.thermal_loads(dT)
            B[:, i] = f - f0
            if Kg is not None:           # the prestress change of dT acting on the static deflection
                B[:, i] -= (Kg - Kg0) @ q
        self.B = B
        self.M = self.st.M_ff.toarray()
        self.K = self.Kt.toarray()
        self.C = self.model.thermal.C.toarray()
        self._reduce()

    def full_mass(self):
        """(6 + nf)^2 mass matrix of (R, theta, q) at q*: the floating frame's rigid block and coupling,
        the elastic rows with Kg(hub accelerations) q* when geometric stiffening is on."""
        st, q = self.st, self.q
        _, S, I, Mwf, Sb = st.state_terms(q)
        Mrr, Mrf = st.rigid_block(self.A, S, I, Mwf, Sb)
        Mrf = np.asarray(Mrf.toarray() if sp.issparse(Mrf) else Mrf)
        Mfr = Mrf.T.copy()
        if st.stiffening:
            for j in range(6):
                e = np.zeros(6)
                e[j] = 1.0
                Kg = st.geometric_stiffness(self.A, e[:3], np.zeros(3), e[3:])
                if Kg is not None:
                    Mfr[:, j] += Kg @ q
        return np.block([[Mrr, Mrf], [Mfr, self.M]])

    def full_R(self):
        """nt x (6 + nf) heating sensitivity of (R, theta, q): the translation moves no heating."""
        return np.hstack([np.zeros((self.nt, 3)), self.R_theta, self.R_q])

    def _reduce(self):
        """The reduced mass M_r and heating sensitivity R_r of the kept coordinates (module docstring)."""
        R_full = self.full_R()
        if self.attitude == "prescribed":
            self.Mr, self.Rr = self.M, self.R_q
            self.elimination = None
            return
        Mx = self.full_mass()
        e = list(self.eliminated)
        k = list(self.kept_rigid) + list(range(6, 6 + self.nf))
        E = -np.linalg.solve(Mx[np.ix_(e, e)], Mx[np.ix_(e, k)])      # x_e = E x_k
        self.elimination = E
        self.Mr = Mx[np.ix_(k, k)] + Mx[np.ix_(k, e)] @ E
        self.Rr = R_full[:, k] + R_full[:, e] @ E

    def hub_rotation_of(self, q):
        """theta [rad, hub axes] of a free hub with zero momentum when the plates deflect by q from q*."""
        if self.attitude != "free":
            return np.zeros(3)
        return self.elimination[3:6] @ q

    def damping(self, a_M, b_K, ratios=None):
        """D = a_M M + b_K K + D_modal: the stepper's damping (structure/modal.py), with the case's
        modal ratios or ``ratios`` (a list, lowest clamped mode first; [] for none)."""
        st = self.st
        if ratios is None:
            ratios = self.case.damping.ratios()
        D = a_M * self.M + b_K * st.K_ff.toarray()
        return D + modal_damping_matrix(st, list(ratios)) if len(ratios) else D

    def _blocks(self, a_M, b_K, ratios, unreduced=False):
        """(M, D, K, B, R) of the second-order system in its coordinates."""
        nk = len(self.kept_rigid)
        De = self.damping(a_M, b_K, ratios)
        if unreduced and self.attitude != "prescribed":
            nk, M = 6, self.full_mass()
            R = self.full_R()
            rot = [3, 4, 5] if self.attitude == "controlled" else []
        else:
            M, R, rot = self.Mr, self.Rr, list(range(nk))
        n = nk + self.nf
        K = np.zeros((n, n))
        D = np.zeros((n, n))
        K[nk:, nk:], D[nk:, nk:] = self.K, De
        kp, kd = self.gains
        for j in rot:
            K[j, j], D[j, j] = kp, kd
        B = np.zeros((n, self.nt))
        B[nk:] = self.B
        return M, D, K, B, R

    def system(self, a_M, b_K, ratios=None, unreduced=False):
        """The first-order matrix of y = (x, x', T); ``unreduced``: all six rigid coordinates kept
        (with their zero eigenvalues), for checks."""
        M, D, K, B, R = self._blocks(a_M, b_K, ratios, unreduced)
        n, m = M.shape[0], self.nt
        Cinv = np.linalg.inv(self.C)
        A = np.zeros((2 * n + m, 2 * n + m))
        A[:n, n:2 * n] = np.eye(n)
        A[n:2 * n, :n] = -np.linalg.solve(M, K)
        A[n:2 * n, n:2 * n] = -np.linalg.solve(M, D)
        A[n:2 * n, 2 * n:] = np.linalg.solve(M, B)
        A[2 * n:, :n] = -Cinv @ R
        A[2 * n:, 2 * n:] = -Cinv @ self.J_T
        return A

    def eigen(self, a_M, b_K, ratios=None):
        """(all eigenvalues, the oscillatory ones) of :meth:`system`.  Oscillatory: |Im| above 1e-9 of the
        eigenvalue's own modulus (LAPACK gives real eigenvalues of a real matrix an exact zero imaginary
        part).  Not relative to the spectrum's largest modulus: with b_K ~ 0.06 s the overdamped top
        modes of a fine mesh reach |lambda| ~ b_K w_max^2 ~ 1e9 1/s, and such a floor dropped the flutter
        mode (0.49 rad/s) at 32 x 8 -- the critical b_K there came out 10 % low until issue 16."""
        lam = np.linalg.eigvals(self.system(a_M, b_K, ratios))
        osc = lam[np.abs(lam.imag) > 1e-9 * np.abs(lam)]
        return lam, osc

    # ------------------------------------------------------------------ single mode
    def tip_dT(self, T):
        model = self.model
        nodes, wts = model.tips[0]
        return model.thermal.plates[0].at_point(model.thermal.split(T)[0], nodes, wts)[1]

    def fast_response(self, r):
        """dT solving J_T dT = -r with each node's mean temperature (stack.mean . fields) held at zero: the
        quasi-steady through-thickness response at a frequency far above the mean's (slow, radiative)
        one.  Bordered solve [[J_T, P^T], [P, 0]] with P the per-node mean rows."""
        rows, cols, vals = [], [], []
        node = 0
        for p, lo in zip(self.model.thermal.plates, self.model.thermal.offsets[:-1]):
            nf_t = p.stack.mean.size
            for i in range(p.mesh.n_nodes):
                rows += [node + i] * nf_t
                cols += list(range(int(lo) + i * nf_t, int(lo) + (i + 1) * nf_t))
                vals += list(p.stack.mean)
            node += p.mesh.n_nodes
        P = sp.csr_matrix((vals, (rows, cols)), shape=(node, self.nt)).toarray()
        KKT = np.block([[self.J_T, P.T], [P, np.zeros((node, node))]])
        return np.linalg.solve(KKT, np.concatenate([-r, np.zeros(node)]))[:self.nt]

    def mode(self, omega_hint):
        """(w, phi): the single-mode reduction's prestressed mode nearest omega_hint -- plate 0's
        clamped mode (hub held or controlled), or the free-floating mode of M_r (free hub)."""
        from scipy.linalg import eigh
        if self.attitude == "free":
            Ke, Me = self.K, 0.5 * (self.Mr + self.Mr.T)
            n0 = self.nf
        else:
            n0 = self.st.bodies[0].nf
            Ke, Me = self.K[:n0, :n0], self.M[:n0, :n0]
        lam, V = eigh(Ke, Me, subset_by_index=[0, min(5, n0 - 1)])
        if not np.any(lam > 0.0):
            raise ValueError("the prestressed stiffness has no positive mode among the lowest six: "
                             "statically unstable (thermal buckling), no single-mode reduction")
        w_all = np.where(lam > 0.0, np.sqrt(np.abs(lam)), np.inf)      # a negative mode is not oscillatory
        k = int(np.argmin(np.abs(w_all - omega_hint)))
        phi = np.zeros(self.nf)
        phi[:n0] = V[:, k]
        return float(w_all[k]), phi

    def single_mode(self, a_M, b_K, omega_hint):
        w, phi = self.mode(omega_hint)
        plate0 = self.model.thermal.plates[0]
        h = plate0.section.h
        dT = np.zeros(self.nt)
        dT[:plate0.n_dofs] = np.tile(plate0.stack.gradient_fields / h, plate0.mesh.n_nodes)   # T_d = 1 K on plate 0
        p = phi @ (self.B @ dT) / w ** 2
        R = self.Rr[:, len(self.kept_rigid):]
        dT_fast = self.fast_response(R @ phi)
        dTd_dq = self.tip_dT(dT_fast)
        # the modal thermal force of the quasi-steady temperature change that a unit modal deflection
        # causes (its whole field, not only the tip's): w^2 (1 + K) is the quasi-static stiffness
        K = -(phi @ (self.B @ dT_fast)) / w ** 2
        nodes, wts = self.model.tips[0]
        _, _, T_top, T_bot = plate0.at_point(self.model.thermal.split(self.T)[0], nodes, wts)
        tau = plate0.section.gradient_time_constant(T_top, T_bot)
        # zeta = phi^T D phi / (2 w), affine in b_K: zeta_0 + b_K k_phi / (2 w)
        zeta0 = phi @ self.damping(a_M, 0.0) @ phi / (2 * w)
        k_phi = phi @ (self.st.K_ff @ phi)
        zeta = zeta0 + b_K * k_phi / (2 * w)
        roots = np.roots([tau, 1 + 2 * zeta * w * tau, 2 * zeta * w + w * w * tau, w * w * (1 + K)])
        top = roots[np.argmax(roots.real)]
        crit_zeta = critical_zeta(w, tau, K)
        crit_b_K = 2 * w * (crit_zeta - zeta0) / k_phi if crit_zeta is not None else None
        return dict(omega=w, p=p, K=K, tau=tau, zeta=zeta, growth=float(top.real), frequency=abs(top.imag) / (2 * np.pi),
                    critical_zeta=crit_zeta, critical_b_K=crit_b_K, T_d=self.tip_dT(self.T), dTd_dq=dTd_dq,
                    phi=phi)


def critical_zeta(w, tau, K):
    """Root zeta >= 0 of 4 w tau zeta^2 + 2 (1 + w^2 tau^2) zeta - w tau K = 0 (None if K <= 0)."""
    if K <= 0:
        return None
    a, b, c = 4 * w * tau, 2 * (1 + (w * tau) ** 2), -w * tau * K
    return float((-b + np.sqrt(b * b - 4 * a * c)) / (2 * a))


def stability(case, device=None, attitude="prescribed"):
    """Linearised thermal-flutter analysis; returns the JSON object of ``thermoflex stability``.
    ``attitude``: "prescribed" (hub held, the default), "free" or "controlled" (module docstring)."""
    model = StabilityModel(case, device, attitude)
    model.steady()
    model.operators()
    d = model.case.damping
    a_M, b_K = float(d.rayleigh_mass), float(d.rayleigh_stiffness)
    lam, osc = model.eigen(a_M, b_K)
    pool = osc if osc.size else lam
    i = int(np.argmax(pool.real))
    growth = float(pool[i].real)
    freq = float(abs(pool[i].imag) / (2 * np.pi))
    sm = model.single_mode(a_M, b_K, abs(pool[i].imag))

    def g_of(b):
        return float(model.eigen(a_M, b)[1].real.max())

    crit = 0.0
    if g_of(0.0) > 0.0:
        lo, hi = 0.0, max(b_K, 1e-6)
        while g_of(hi) > 0.0 and hi < 10.0:
            lo, hi = hi, 4 * hi
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g_of(mid) > 0.0 else (lo, mid)
            if hi - lo <= 1e-6 * hi:
                break
        crit = 0.5 * (lo + hi)
    return {
        "stable": bool(growth <= 0.0), "max_growth_rate": growth, "frequency_hz": freq,
        "critical_rayleigh_stiffness": crit, "single_mode_gain": float(sm["K"]),
        "thermal_time_constant": float(sm["tau"]), "single_mode_growth_rate": sm["growth"],
        "single_mode_critical_rayleigh_stiffness": sm["critical_b_K"], "omega_tau": sm["omega"] * sm["tau"],
        "mode_frequency_hz": sm["omega"] / (2 * np.pi), "steady_tip_temperature_difference": sm["T_d"],
        "illumination": model.env.f_sun, "modal_ratios": model.case.damping.ratios(),
        "single_mode_critical_zeta": sm["critical_zeta"], "single_mode_frequency_hz": float(sm["frequency"]),
        "attitude": attitude, "attitude_quaternion": [float(x) for x in matrix_to_quat(model.A)],
        "rigid_zero_eigenvalues": model.rigid_zero_eigenvalues,
        "single_mode_basis": "free-floating" if attitude == "free" else "clamped",
    }


def critical_modal_ratio(model, a_M=0.0, b_K=0.0, count=None, tol=1e-3, hi=0.02):
    """The smallest modal damping ratio zeta, the same for ``count`` clamped modes (default: the case's
    ``modal_count``, or as many as its list), with Rayleigh a_M, b_K on top, at which the largest
    oscillatory growth rate of the StabilityModel ``model`` (steady() and operators() done) is <= 0:
    0.0 if stable undamped, None if not reached below zeta = 0.99; bisection to ``tol`` relative (each
    step a dense eigenvalue solve, so it is not part of :func:`stability`)."""
    d = model.case.damping
    if count is None:
        count = len(d.modal_ratios) if isinstance(d.modal_ratios, tuple) else int(d.modal_count)

    def g_of(z):
        return float(model.eigen(a_M, b_K, [z] * count)[1].real.max())
    if g_of(0.0) <= 0.0:
        return 0.0
    lo = 0.0
    while g_of(hi) > 0.0:
        if hi >= 0.99:
            return None
        lo, hi = hi, min(4 * hi, 0.99)
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g_of(mid) > 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def perturbed_steady_run(case, amplitude=1e-3, device=None, attitude="prescribed"):
    """A coupled :class:`~thermoflex_warp.simulation.Simulation` started at the steady state of the
    analysis (temperatures T*, static deflection q*, the hub at rest in the equilibrium attitude of
    ``attitude``) plus a first-mode deflection whose largest component is ``amplitude`` [m].  A free
    hub starts turned by the rotation that zero angular momentum gives that deflection
    (StabilityModel.hub_rotation_of), so that the run stays on the analysis' zero-momentum manifold.
    Returns (simulation, mode shape phi, q*): the transient that the stability analysis predicts, for
    growth-rate checks and the damping study."""
    from ..simulation import Simulation
    stab = StabilityModel(case, device, attitude)
    T_ss, q_ss = stab.steady()
    A = stab.A
    fe = stab.st.bodies[0].fe
    _, V = fe.clamped_modes(1)
    phi = np.zeros(stab.st.nf)
    phi[:fe.free.size] = V[fe.free, 0]
    dq = amplitude * phi / np.abs(phi).max()
    if attitude == "free":
        stab.operators()
        A = A @ rotvec_to_matrix(stab.hub_rotation_of(dq))
    over = {"attitude.mode": attitude, "attitude.initial": list(matrix_to_quat(A))}
    if attitude == "prescribed":
        over["attitude.profile"] = "inertial"
    else:
        over["attitude.angular_velocity"] = [0.0, 0.0, 0.0]
    if attitude == "controlled":
        over["attitude.target"] = list(matrix_to_quat(stab.A))
    sim = Simulation(stab.model.case.override(over), device=device)
    sim.state = sim.model.initial_state(T=T_ss.copy(), q_offset=dq)
    return sim, phi, q_ss
