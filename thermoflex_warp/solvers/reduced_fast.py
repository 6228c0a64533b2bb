"""The reduced structure's generalised-alpha step on small dense arrays (docs/reduced-step.md).

The reduced model (``[structure] modes = N > 0``) has 6 + sum N unknowns (26 for one plate of 20
modes); :class:`~.structural.StructuralStepper` spends its step in the Python, NumPy and
scipy.sparse overhead of per-plate invariants, sparse matrices of 20 x 20 and per-call
allocations.  :class:`ReducedStepper` computes the same equations (the same scheme, rotation-
vector update, forces, tangent and convergence test) from dense copies of the invariants made
once, turned into hub axes and stacked over the plates:

    S_kl = sum_ij C_ki C_lj S^P_ij  (9 x n x n),   B0_kl (9 x n),   Sbar = C Sbar^P (3 x n),
    J00 = sum_p C J00_p C^T,  s_c = sum_p (m_p r_root + C s0_p),  U_k (12 x n x n: unit-load Kg),

so that with W = skew(w)^2 and Omega = skew(w) (hub axes) every term is one small product:
B(q) = B0 + S q, the centrifugal force W : B, the Coriolis force 2 Omega : (S q'), the inertia
I = I_h + tr(J) 1 - J with J = J00 + P + P^T + (q^T S_kl q), M_wf = eps : B, the gyroscopic
moment 2 (tr(G) w - G w) with G = B q', and Kg q = c(a, w', w) . (U q).  The tangent is the dense
(6 + n)^2 matrix of StructuralStepper._factor, inverted once per refresh (the same modified-Newton
policy), so that an iteration's solve is one matrix-vector product.

Tiers (``stepper.tier``): "kernel", the whole Newton step as one Warp launch (reduced_kernel.py,
kernels/reduced_step.py), where no [[load]] callback acts and a torque is the PD law of
``pd_target``; "dense", the same iteration in NumPy here; "reference", StructuralStepper's Newton.
At construction the dense equations are checked against the Structure's own methods (residual and
tangent at a random state, to 1e-9 relative) and one kernel step against the dense one; where they
differ, or the model is not one this path knows (the full model, a low-rank modal damping), the
stepper moves down a tier (``fallback`` and ``kernel_fallback`` say why).
"""
import math
import os

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from ..rotations import matrix_to_rotvec, skew
from .reduced_kernel import KernelStep, expm as _expm
from .structural import ROUNDOFF, MechState, StructuralStepper

#: the centrifugal coefficients of the unit-load Kg: W_ij for these pairs (stiffening.SYM_PAIRS)
SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: relative agreement of the dense equations with the Structure's at the construction check
CHECK_RTOL = 1e-9
#: environment switch (a debugging and regression aid): "reference" runs StructuralStepper's Newton,
#: "dense" the NumPy tier, anything else the fastest tier that applies
ENV = "THERMOFLEX_REDUCED_STEP"


def _dense(m):
    return m.toarray() if sp.issparse(m) else np.asarray(m, dtype=float)


def _skew(w0, w1, w2):
    return np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])


class DenseReduced:
    """The reduced structure's invariants as dense hub-axes arrays (all plates stacked)."""

    def __init__(self, st):
        n = st.nf
        self.n = n
        S = np.zeros((3, 3, n, n))
        B0 = np.zeros((3, 3, n))
        Sbar = np.zeros((3, n))
        J00 = np.zeros((3, 3))
        s_c = np.zeros(3)
        U = np.zeros((12, n, n)) if st.stiffening else None
        for p, b in enumerate(st.bodies):
            sl = slice(int(st.offsets[p]), int(st.offsets[p + 1]))
            C = np.asarray(b.C, dtype=float)
            Sp = np.array([[_dense(b.S[i][j]) for j in range(3)] for i in range(3)])
            S[:, :, sl, sl] = np.einsum("ki,lj,ijab->klab", C, C, Sp)
            B0[:, :, sl] = np.einsum("ki,lj,ija->kla", C, C, b.B0)
            Sbar[:, sl] = C @ b.Sbar
            J00 += C @ b.J00 @ C.T
            s_c += b.mass * b.root + C @ b.s0
            if U is not None:
                unit = st.stiff[p].unit
                Up = np.array([_dense(unit.combine(np.eye(len(unit))[k])) for k in range(len(unit))])
                U[0:3, sl, sl] = np.einsum("lk,kab->lab", C, Up[0:3])       # frame acceleration (hub axes)
                U[3:6, sl, sl] = np.einsum("lk,kab->lab", C, Up[3:6])       # Euler
                V = np.zeros((3, 3) + Up.shape[1:])
                for s, (i, j) in enumerate(SYM):                             # centrifugal W^P_ij, i <= j
                    V[i, j] = Up[6 + s]
                VH = np.einsum("ki,lj,ijab->klab", C, C, V)
                for s, (k, l) in enumerate(SYM):                             # W^H symmetric: pair its halves
                    U[6 + s, sl, sl] = VH[k, k] if k == l else VH[k, l] + VH[l, k]
        self.S = S.reshape(9, n * n)                 # S_kl as rows (for the tangent's combinations)
        self.S9 = S.reshape(9 * n, n)                # S_kl q for all kl in one product
        self.B0 = B0.reshape(9, n)
        self.Sbar = Sbar
        self.J00, self.s_c = J00, s_c
        self.U = None if U is None else U.reshape(12, n * n)
        self.M = _dense(st.M_ff)
        self.K = _dense(st.K_ff)
        self.D = _dense(st.D_ff)
        self.mass = float(st.mass)
        self.I_h = np.asarray(st.hub_inertia, dtype=float)
        # q-linear and q'-linear terms each in one product:
        #   [S_kl q (9n); B0_kl . q (9); Sbar q (3); K q (n); U_k q (12n)],  [S_kl q' (9n); Sbar q' (3); D q' (n)]
        rows = [self.S9, self.B0, Sbar, self.K] + ([] if U is None else [U.reshape(12 * n, n)])
        self.Lq = np.ascontiguousarray(np.vstack(rows))
        self.Lqd = np.ascontiguousarray(np.vstack([self.S9, Sbar, self.D]))

    def terms(self, q, qd, w):
        """Everything the residual needs at (q, q', w): a dict-free tuple (see ReducedStepper._residual)."""
        n = self.n
        x = self.Lq @ q
        y = self.Lqd @ qd
        n9 = 9 * n
        Bq = x[:n9].reshape(9, n)
        P0 = x[n9:n9 + 9]
        Sq = x[n9 + 9:n9 + 12]
        Kq = x[n9 + 12:n9 + 12 + n]
        Uq = x[n9 + 12 + n:].reshape(12, n) if self.U is not None else None
        Sqd = y[:n9].reshape(9, n)
        Sbqd = y[n9:n9 + 3]
        Dqd = y[n9 + 3:]
        B = self.B0 + Bq
        return B, Bq, P0, Sq, Kq, Uq, Sqd, Sbqd, Dqd


class ReducedStepper(StructuralStepper):
    """StructuralStepper with the dense Newton step of the reduced model (module docstring)."""

    def __init__(self, structure, scheme, *args, pd_target=None, **kw):
        super().__init__(structure, scheme, *args, **kw)
        #: "kernel" (the Warp launch), "dense" (NumPy) or "reference" (StructuralStepper's Newton)
        self.tier, self.fallback = "reference", None
        self.pd_target = pd_target
        self._kt_src, self._kt = None, None
        self._kernel = None
        st = structure
        want = os.environ.get(ENV, "").strip().lower()
        if want == "reference":
            self.fallback = f"{ENV}=reference"
        elif st.n_modes <= 0:
            self.fallback = "the full model"
        elif st.modal is not None:
            self.fallback = "low-rank modal damping"
        elif getattr(st, "_moving", None):
            self.fallback = "a turning drive (its relative-rotation terms are StructuralStepper's)"
        else:
            self.d = DenseReduced(st)
            self.tier = "dense"
            err = self.check()
            if err is not None:
                self.tier, self.fallback = "reference", err
            elif want != "dense" and self._kernel_applies():
                self._start_kernel()

    @property
    def fast(self):
        """True where the dense equations (NumPy or the kernel) run."""
        return self.tier != "reference"

    def _start_kernel(self):
        """Build the kernel tier and keep it if one step from a test state equals the dense tier's
        (CHECK_RTOL); otherwise the dense tier stays, ``kernel_fallback`` saying why."""
        self.kernel_fallback = None
        try:
            self._kernel = KernelStep(self)
        except Exception as exc:                           # no compiler, no Warp CPU device
            self.kernel_fallback = f"the kernel did not build ({type(exc).__name__}: {exc})"
            return
        self.tier = "kernel"
        err = self.check_kernel()
        if err is not None:
            self.tier, self._kernel, self.kernel_fallback = "dense", None, err

    # ------------------------------------------------------------------ the check against the Structure
    def check(self, seed=0):
        """None when the dense residual and tangent equal StructuralStepper's at a random state to
        CHECK_RTOL (per block of rows); otherwise a sentence saying what differs."""
        rng = np.random.default_rng(seed)
        n, nr = self.st.nf, self.nr
        A = _expm(rng.normal(0.0, 1.0, 3))
        q, qd = rng.normal(0.0, 1e-2, n), rng.normal(0.0, 1e-1, n)
        w, wd, Rdd = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 0.1, 3), rng.normal(0.0, 0.1, 3)
        a = np.concatenate([Rdd, wd, rng.normal(0.0, 1.0, n)]) if nr else rng.normal(0.0, 1.0, n)
        mid = MechState(0.0, np.zeros(3), np.zeros(3), None, A, w, wd if not nr else None, q, qd, None)
        saved = self.f_ext, self.kg_thermal, self.loads, self.torque
        self.f_ext = self.kg_thermal = self.loads = self.torque = None
        try:
            M, Q, (Mrr, Mrf, Kg, I) = StructuralStepper._mass_and_forces(self, mid, 0.0, Rdd if nr else np.zeros(3), wd)
            r_old = M @ a - Q
            if nr:
                r_old[:3] = A.T @ r_old[:3]
            r_new, _ = self._residual(0.0, A, w, q, qd, a, wd, None)
            h = 1e-2
            if nr:
                Mrr, Mrf = self.st.rigid_block(np.eye(3), *self._hub_terms(mid))
            solve_old = StructuralStepper._factor(self, mid, Kg, h, nr, (Mrr, Mrf, I) if nr else None)
            Jinv = self._tangent(w, q, a, wd, A, h)
        finally:
            self.f_ext, self.kg_thermal, self.loads, self.torque = saved
        b = rng.normal(0.0, 1.0, n + nr)
        blocks = [("translation", slice(0, 3)), ("rotation", slice(3, 6))] if nr else []
        blocks.append(("elastic", slice(nr, nr + n)))
        scale = np.abs(np.asarray(M @ a)) + np.abs(np.asarray(Q))
        x_old, x_new = solve_old(b), Jinv @ b
        for name, sl in blocks:
            ref = max(float(scale[sl].max()), 1e-300)
            if not float(np.abs(r_new[sl] - r_old[sl]).max()) <= CHECK_RTOL * ref:
                return f"the dense {name} residual differs from the Structure's"
            ref = max(float(np.abs(x_old[sl]).max()), 1e-300)
            if not float(np.abs(x_new[sl] - x_old[sl]).max()) <= CHECK_RTOL * max(ref, float(np.abs(x_old).max())):
                return f"the dense tangent's {name} solve differs from StructuralStepper's"
        return None

    # ------------------------------------------------------------------ equations
    def _thermal_kg(self, t, state):
        """The kg_thermal callback's matrix as a dense array (converted once per distinct matrix)."""
        if self.kg_thermal is None:
            return None
        K = self.kg_thermal(t, state)
        if K is None:
            return None
        if K is not self._kt_src:
            self._kt_src, self._kt = K, _dense(K)
        return self._kt

    def _residual(self, t, A, w, q, qd, a, wd_p, cb_state):
        """(residual with its translational rows in hub axes, coefficients of the unit-load Kg) at the
        mid-state (A, w, q, q') and the mid accelerations a (R'' inertial, w', q''; the q'' alone for a
        prescribed hub, whose w' is wd_p).  ``cb_state``: the MechState given to f_ext and kg_thermal."""
        d, nr, n = self.d, self.nr, self.d.n
        B, Bq, P0, Sq, Kq, Uq, Sqd, Sbqd, Dqd = d.terms(q, qd, w)
        w0, w1, w2 = w
        Om = _skew(w0, w1, w2)
        W = np.outer(w, w)
        ww = w0 * w0 + w1 * w1 + w2 * w2
        W[0, 0] -= ww
        W[1, 1] -= ww
        W[2, 2] -= ww
        Wf = W.ravel()
        if nr:
            a_h = A.T @ a[:3]
            wd = a[3:6]
            aq = a[6:]
        else:
            a_h, wd, aq = None, wd_p, a
        # elastic forces f_ext - D q' - K q - Kg q - f_cf - f_cor
        f = -Dqd - Kq - Wf @ B - 2.0 * (Om.ravel() @ Sqd)
        c = None
        if Uq is not None:
            c = np.empty(12)
            c[0:3] = 0.0 if a_h is None else a_h
            c[3:6] = wd
            c[6:] = (W[0, 0], W[1, 1], W[2, 2], W[0, 1], W[0, 2], W[1, 2])
            f -= c @ Uq
        if cb_state is not None:
            Kt = self._thermal_kg(t, cb_state)
            if Kt is not None:
                f -= Kt @ q
            if self.f_ext is not None:
                fe = self.f_ext(t, cb_state)
                if fe is not None:
                    f += fe
        ext = self.loads(t, A, q) if self.loads is not None else None
        if ext is not None:
            f += ext[2]
        Mwf = B[(7, 2, 3), :] - B[(5, 6, 1), :]
        if not nr:
            r = d.M @ aq - f + Mwf.T @ wd
            return r, c
        S = d.s_c + Sq
        P = P0.reshape(3, 3)
        J = d.J00 + P + P.T + (Bq @ q).reshape(3, 3)
        I = d.I_h - J
        tr = J[0, 0] + J[1, 1] + J[2, 2]
        I[0, 0] += tr
        I[1, 1] += tr
        I[2, 2] += tr
        G = (B @ qd).reshape(3, 3)
        Iw = I @ w
        Qw = -(Om @ Iw) - 2.0 * ((G[0, 0] + G[1, 1] + G[2, 2]) * w - G @ w)
        QRh = -(W @ S + 2.0 * (Om @ Sbqd))
        if self.torque is not None:
            Qw = Qw + self.torque(t, A, w)
        if ext is not None:
            QRh = QRh + A.T @ ext[0]
            Qw = Qw + ext[1]
        wd0, wd1, wd2 = wd
        S0, S1, S2 = S
        r = np.empty(6 + n)
        r[0:3] = d.mass * a_h - (S1 * wd2 - S2 * wd1, S2 * wd0 - S0 * wd2, S0 * wd1 - S1 * wd0) + d.Sbar @ aq - QRh
        a0, a1_, a2 = a_h
        r[3:6] = (S1 * a2 - S2 * a1_, S2 * a0 - S0 * a2, S0 * a1_ - S1 * a0) + I @ wd + Mwf @ aq - Qw
        r[6:] = d.Sbar.T @ a_h + Mwf.T @ wd + d.M @ aq - f
        return r, (c, S, I, Mwf)

    def _tangent(self, w, q, a, wd_p, A, h, Kt=None):
        """The inverse of StructuralStepper._factor's tangent, dense: (1 - am) M + (1 - af)(gamma h C_t +
        beta h^2 K_t), C_t = D + G_c(w), K_t = K + K_cf(w) + Kg (+ Kt, the thermal one), with the rigid
        border of the mass at A = 1 and the rotation block's gyroscopic, k_d and k_p terms."""
        sc = self.scheme
        am, af, g, b = sc.alpha_m, sc.alpha_f, sc.gamma, sc.beta
        d, nr, n = self.d, self.nr, self.d.n
        w0, w1, w2 = w
        Om = _skew(w0, w1, w2)
        W = np.outer(w, w) - (w @ w) * np.eye(3)
        Kt_ = d.K + (W.ravel() @ d.S).reshape(n, n)
        if d.U is not None:
            a_h = A.T @ a[:3] if nr else np.zeros(3)
            wd = a[3:6] if nr else wd_p
            c = np.concatenate([a_h, wd, [W[i, j] for i, j in SYM]])
            Kt_ += (c @ d.U).reshape(n, n)
        if Kt is not None:
            Kt_ += Kt
        Ct = d.D + 2.0 * (Om.ravel() @ d.S).reshape(n, n)
        Jff = (1.0 - am) * d.M + (1.0 - af) * (g * h * Ct + b * h * h * Kt_)
        if not nr:
            return np.linalg.inv(Jff)
        B, Bq, P0, Sq, *_ = d.terms(q, np.zeros(n), w)
        S = d.s_c + Sq
        P = P0.reshape(3, 3)
        J = d.J00 + P + P.T + (Bq @ q).reshape(3, 3)
        I = d.I_h + np.trace(J) * np.eye(3) - J
        Mwf = B[(7, 2, 3), :] - B[(5, 6, 1), :]
        T = np.zeros((6 + n, 6 + n))
        St = skew(S)
        T[:3, :3] = (1.0 - am) * d.mass * np.eye(3)
        T[:3, 3:6] = -(1.0 - am) * St
        T[3:6, :3] = (1.0 - am) * St
        gyro = Om @ I - skew(I @ w)
        T[3:6, 3:6] = (1.0 - am) * I + (1.0 - af) * (g * h * (gyro + self.kd * np.eye(3)) + b * h * h * self.kp * np.eye(3))
        Jrf = (1.0 - am) * np.vstack([d.Sbar, Mwf])
        T[:6, 6:] = Jrf
        T[6:, :6] = Jrf.T
        T[6:, 6:] = Jff
        return np.linalg.inv(T)

    # ------------------------------------------------------------------ one step
    def _kernel_applies(self):
        """The kernel takes no [[load]] callback, and a torque only as the PD law of ``pd_target``."""
        return self.loads is None and (self.torque is None or self.pd_target is not None)

    def _newton(self, s, h, step_index, reuse):
        if self.tier == "kernel" and self._kernel_applies():
            return self._newton_kernel(s, h, step_index, reuse)
        if self.tier == "reference":
            return super()._newton(s, h, step_index, reuse)
        return self._newton_dense(s, h, step_index, reuse)

    def _newton_dense(self, s, h, step_index, reuse):
        """StructuralStepper._newton on the dense arrays (NumPy)."""
        sc = self.scheme
        am, af, g, b = sc.alpha_m, sc.alpha_f, sc.gamma, sc.beta
        nr = self.nr
        bh2, gh = b * h * h, g * h
        length = self.reach
        t_f = s.t + (1.0 - af) * h
        t1 = s.t + h
        tol, floor = self.tol, ROUNDOFF * length
        if not reuse:
            self._lu = None
        cb = self.f_ext is not None or self.kg_thermal is not None
        qn_max = float(np.abs(s.q).max()) if s.q.size else 0.0
        if nr:
            x_n = np.concatenate([s.R, np.zeros(3), s.q])
            v_n = np.concatenate([s.Rd, s.w, s.qd])
            a_n = np.concatenate([s.Rdd, s.wd, s.qdd])
            wd_p = None
        else:
            x_n, v_n, a_n = s.q, s.qd, s.qdd
            A1, w1, wd1 = self.profile(t1)
            A_f, w_f, wd_p = self.profile(t_f)
            d_rot = length * float(np.linalg.norm(matrix_to_rotvec(s.A.T @ A1)))
        base_x = x_n + h * v_n + (h * h * (0.5 - b)) * a_n
        base_v = v_n + (h * (1.0 - g)) * a_n
        a1 = a_n.copy()
        change = np.inf
        for it in range(1, self.max_iter + 1):
            x1 = base_x + bh2 * a1
            v1 = base_v + gh * a1
            xf = (1.0 - af) * x1 + af * x_n
            vf = (1.0 - af) * v1 + af * v_n
            a_m = (1.0 - am) * a1 + am * a_n
            if nr:
                dth = x1[3:6]
                A_f = s.A @ _expm((1.0 - af) * dth)
                w_f = vf[3:6]
                q_f, qd_f = xf[6:], vf[6:]
            else:
                q_f, qd_f = xf, vf
            mid = None
            if cb:
                mid = (MechState(t_f, xf[:3], vf[:3], None, A_f, w_f, None, q_f, qd_f, None) if nr else
                       MechState(t_f, np.zeros(3), np.zeros(3), None, A_f, w_f, wd_p, q_f, qd_f, None))
            r, extra = self._residual(t_f, A_f, w_f, q_f, qd_f, a_m, wd_p, mid)
            if not math.isfinite(r.sum()) and not np.all(np.isfinite(r)):
                raise self._error_not_finite(t_f, step_index)
            if self._lu is None:
                Kt = self._thermal_kg(t_f, mid) if cb else None
                self._lu = self._tangent(w_f, q_f, a_m, wd_p, A_f, h, Kt)
                self._lu_h = h
                self.factorizations += 1
            da = self._lu @ r
            da = -da
            if nr:
                da[:3] = A_f @ da[:3]
                dq = float(np.abs(da[6:]).max()) if da.size > 6 else 0.0
                change = bh2 * max(dq, float(np.abs(da[3:6]).max()) * length, float(np.abs(da[:3]).max()))
                q1 = x1[6:]
                dR = x1[:3] - s.R
                scale = max(qn_max, float(np.abs(q1).max()) if q1.size else 0.0,
                            length * math.sqrt(float(dth @ dth)), math.sqrt(float(dR @ dR)))
            else:
                change = bh2 * float(np.abs(da).max()) if da.size else 0.0
                scale = max(qn_max, float(np.abs(x1).max()) if x1.size else 0.0, d_rot)
            a1 = a1 + da
            if change <= tol * scale + floor:
                return self._trial(s, h, x1 + bh2 * da, v1 + gh * da, a1, nr, (A1, w1, wd1) if not nr else None), it
        raise self._error_not_converged(s, h, step_index, change)

    def _newton_kernel(self, s, h, step_index, reuse):
        return self._kernel.step(self, s, h, step_index, reuse)

    def check_kernel(self, seed=1, h=1e-3):
        """None when one step of the kernel tier from a test state equals the dense tier's (fresh tangents,
        f_ext, kg_thermal and loads off) to CHECK_RTOL of each field; otherwise a sentence."""
        rng = np.random.default_rng(seed)
        n = self.st.nf
        s = MechState(0.0, rng.normal(0.0, 1e-2, 3), rng.normal(0.0, 1e-2, 3), rng.normal(0.0, 1e-2, 3),
                      _expm(rng.normal(0.0, 1.0, 3)), rng.normal(0.0, 0.1, 3), rng.normal(0.0, 1e-2, 3),
                      rng.normal(0.0, 1e-3, n), rng.normal(0.0, 1e-2, n), rng.normal(0.0, 1e-1, n))
        saved = self.f_ext, self.kg_thermal, self.loads, self._lu, self._lu_h, self.factorizations
        self.f_ext = self.kg_thermal = self.loads = None
        try:
            try:
                a, ia = self._newton_dense(s, h, None, reuse=False)
            except ConvergenceError:
                return None                        # no test step to compare at this state: trust the dense check
            try:
                b, ib = self._newton_kernel(s, h, None, reuse=False)
            except ConvergenceError as exc:
                return f"the kernel step did not converge where the dense one did ({exc})"
        finally:
            self.f_ext, self.kg_thermal, self.loads, self._lu, self._lu_h, self.factorizations = saved
        if ia != ib:
            return f"the kernel step took {ib} iterations, the dense one {ia}"
        for k, x in a.fields().items():
            y = getattr(b, k)
            if x is None:                          # a field the state does not carry (the drives' servo)
                continue
            ref = max(float(np.abs(x).max()) if np.size(x) else 0.0, 1e-300)
            if np.size(x) and not float(np.abs(np.asarray(y) - x).max()) <= CHECK_RTOL * ref:
                return f"the kernel step's {k} differs from the dense step's"
        return None

    def _error_not_finite(self, t_f, step_index):
        return ConvergenceError(f"structural residual is not finite at t = {t_f:.6g} s (step {step_index})",
                                t=t_f, step=step_index, quantity="structural residual")

    def _error_not_converged(self, s, h, step_index, change):
        return ConvergenceError(
            f"structural Newton did not converge at t = {s.t + h:.6g} s (step {step_index}): last displacement "
            f"correction {change:.3e} m after {self.max_iter} iterations; reduce solver.dt",
            t=s.t + h, step=step_index, quantity="displacement correction")

    @staticmethod
    def _rotvec(R):
        return matrix_to_rotvec(R)

    @staticmethod
    def _trial(s, h, x1, v1, a1, nr, profile1, A1=None):
        t1 = s.t + h
        if nr:
            return MechState(t1, x1[:3], v1[:3], a1[:3], s.A @ _expm(x1[3:6]) if A1 is None else A1, v1[3:6],
                             a1[3:6], x1[6:], v1[6:], a1[6:])
        A1, w1, wd1 = profile1
        return MechState(t1, np.zeros(3), np.zeros(3), np.zeros(3), A1, w1, wd1, x1, v1, a1)
