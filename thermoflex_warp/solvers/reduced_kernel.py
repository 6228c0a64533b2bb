"""The reduced structure's whole Newton step as one Warp launch (kernels/reduced_step.py).

:class:`KernelStep` holds the dense hub-axes invariants of a :class:`~.reduced_fast.DenseReduced`
as Warp arrays on the CPU, the packed per-step inputs and the scratch, and one recorded launch
(``wp.launch(..., record_cmd=True)``): a step writes the state into the inputs through NumPy
views of the arrays (zero-copy on the CPU), replays the launch and reads the result back the same
way, so that the Python around the compiled step is a few slice assignments.  The kernel is
device-agnostic (the arrays could live on a GPU and the launch be captured in a CUDA graph), but
the reduced structure's data and the state live on the host, and the zero-copy views need host
arrays, so this launcher runs it on ``"cpu"``.
"""
import math

import numpy as np
import warp as wp

from ..kernels import reduced_step as kernel
from .structural import MechState


def expm(v):
    """exp(skew(v)) (Rodrigues), as rotations.rotvec_to_matrix, for a 3-vector v."""
    x, y, z = v
    th2 = x * x + y * y + z * z
    if th2 < 1e-16:                    # |v| < 1e-8: 1 + K + K^2/2, as rotvec_to_matrix
        a, b = 1.0, 0.5
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    xy, xz, yz = b * x * y, b * x * z, b * y * z
    return np.array([[1.0 - b * (y * y + z * z), xy - a * z, xz + a * y],
                     [xy + a * z, 1.0 - b * (x * x + z * z), yz - a * x],
                     [xz - a * y, yz + a * x, 1.0 - b * (x * x + y * y)]])


class KernelStep:
    """One ReducedStepper's arrays and recorded launch; see ReducedStepper._newton_kernel."""

    def __init__(self, stepper):
        d, nr = stepper.d, stepper.nr
        n = d.n
        N = n + nr
        self.n, self.nr, self.N = n, nr, N
        device = "cpu"                   # the .numpy() views below are the arrays themselves only on the CPU

        def arr(x):
            return wp.array(np.ascontiguousarray(x, dtype=np.float64), dtype=wp.float64, device=device)

        def zeros(*shape, dtype=wp.float64):
            return wp.zeros(shape, dtype=dtype, device=device)
        sc = stepper.scheme
        U = d.U.reshape(12 * n, n) if d.U is not None else np.zeros((1, 1))
        rig = np.concatenate([[d.mass], d.I_h.ravel(), d.J00.ravel(), d.s_c])
        self.arrays = dict(
            S9=arr(d.S9), B0=arr(d.B0), Sbar=arr(d.Sbar), U=arr(U), M=arr(d.M), K=arr(d.K), D=arr(d.D),
            rig=arr(rig), prm=zeros(12), ipr=zeros(8, dtype=wp.int32), xn=zeros(N), vn=zeros(N), an=zeros(N),
            att=zeros(36), fext=zeros(max(n, 1)), Kt=zeros(max(n, 1), max(n, 1)), V=zeros(10, N), B=zeros(9, max(n, 1)),
            SM=zeros(8, 12), F=zeros(4, max(n, 1)), T=zeros(N, 2 * N), Jinv=zeros(N, N), out_f=zeros(10),
            out_i=zeros(3, dtype=wp.int32))
        a = self.arrays
        # zero-copy views of the host arrays the step writes and reads
        self.prm, self.ipr, self.xn, self.vn, self.an = (a[k].numpy() for k in ("prm", "ipr", "xn", "vn", "an"))
        self.att, self.fext, self.Kt, self.V = (a[k].numpy() for k in ("att", "fext", "Kt", "V"))
        self.Jinv, self.out_f, self.out_i = (a[k].numpy() for k in ("Jinv", "out_f", "out_i"))
        self.prm[:] = [sc.alpha_m, sc.alpha_f, sc.gamma, sc.beta, 0.0, stepper.tol, 0.0, stepper.reach,
                       stepper.kp, stepper.kd, 0.0, 0.0]
        self.ipr[:] = [nr, n, int(d.U is not None), 0, 0, stepper.max_iter, 1, 0]
        order = ("S9", "B0", "Sbar", "U", "M", "K", "D", "rig", "prm", "ipr", "xn", "vn", "an", "att", "fext", "Kt",
                 "V", "B", "SM", "F", "T", "Jinv", "out_f", "out_i")
        self.cmd = wp.launch(kernel.reduced_step_kernel, dim=1, inputs=[a[k] for k in order], device=device,
                             record_cmd=True)

    def launch(self):
        self.cmd.launch()

    # ------------------------------------------------------------------ one step
    def step(self, stp, s, h, step_index, reuse):
        """StructuralStepper._newton for ReducedStepper ``stp`` in one launch: (state at t + h, iterations).
        f_ext and kg_thermal are taken once, at the step's first iterate, and asked again at its last: a
        callback whose value changed within the step (none of this package's do: they hold the step's
        thermal loads) sends the step, and the stepper's later ones, to the dense tier."""
        sc = stp.scheme
        af, b, g = sc.alpha_f, sc.beta, sc.gamma
        nr, N = self.nr, self.N
        t_f = s.t + (1.0 - af) * h
        t1 = s.t + h
        if not reuse:
            stp._lu = None
        kept = stp._lu
        if kept is not None and kept is not self.Jinv:
            self.Jinv[:] = kept                     # a tangent the dense tier inverted
        xn, vn, an, att, prm, ipr = self.xn, self.vn, self.an, self.att, self.prm, self.ipr
        if nr:
            xn[:3], xn[3:6], xn[6:] = s.R, 0.0, s.q
            vn[:3], vn[3:6], vn[6:] = s.Rd, s.w, s.qd
            an[:3], an[3:6], an[6:] = s.Rdd, s.wd, s.qdd
            att[0:9] = s.A.ravel()
            profile1 = None
        else:
            xn[:], vn[:], an[:] = s.q, s.qd, s.qdd
            A1, w1, wd1 = profile1 = stp.profile(t1)
            A_f, w_f, wd_f = stp.profile(t_f)
            att[0:9], att[9:18], att[18:21], att[21:24] = s.A.ravel(), A_f.ravel(), w_f, wd_f
            prm[11] = stp.reach * float(np.linalg.norm(stp._rotvec(s.A.T @ A1)))
        if stp.pd_target is not None:
            At, wt = stp.pd_target(t_f)
            att[24:33], att[33:36] = np.asarray(At, dtype=float).ravel(), wt
        prm[4] = h
        prm[10] = float(np.abs(s.q).max()) if s.q.size else 0.0
        ipr[4] = int(stp.pd_target is not None and stp.torque is not None)
        ipr[6] = int(kept is None)
        cb = stp.f_ext is not None or stp.kg_thermal is not None
        ipr[3] = ipr[7] = 0
        if cb:
            mid0 = self._mid(stp, s, h, an, t_f)
            fe, Kt = self._callbacks(stp, t_f, mid0)
        self.launch()
        it, status, factored = (int(v) for v in self.out_i)
        if factored:
            stp._lu, stp._lu_h = self.Jinv, h
            stp.factorizations += 1
        if status == 2:
            raise stp._error_not_finite(t_f, step_index)
        if status != 1:
            raise stp._error_not_converged(s, h, step_index, float(self.out_f[9]))
        V = self.V
        if cb:
            mid1 = self._mid(stp, s, h, V[5] - V[7], t_f)
            fe1, Kt1 = self._callbacks(stp, t_f, mid1)
            if not (_same(fe, fe1) and _same(Kt, Kt1)):
                stp.tier, stp._kernel = "dense", None
                stp._lu = kept
                return stp._newton_dense(s, h, step_index, reuse)
        return stp._trial(s, h, V[0].copy(), V[1].copy(), V[5].copy(), nr,
                          profile1 if not nr else None, None if not nr else self.out_f[:9].reshape(3, 3).copy()), it

    def _mid(self, stp, s, h, a1, t_f):
        """The MechState of the mid-point for accelerations a1 at t + h (what the callbacks are given)."""
        sc = stp.scheme
        af, b, g = sc.alpha_f, sc.beta, sc.gamma
        x1 = self.xn + h * self.vn + h * h * ((0.5 - b) * self.an + b * a1)
        v1 = self.vn + h * ((1.0 - g) * self.an + g * a1)
        xf, vf = (1.0 - af) * x1 + af * self.xn, (1.0 - af) * v1 + af * self.vn
        if self.nr:
            return MechState(t_f, xf[:3], vf[:3], None, s.A @ expm((1.0 - af) * x1[3:6]), vf[3:6], None, xf[6:],
                             vf[6:], None)
        A_f = self.att[9:18].reshape(3, 3).copy()
        return MechState(t_f, np.zeros(3), np.zeros(3), None, A_f, self.att[18:21].copy(), self.att[21:24].copy(),
                         xf, vf, None)

    def _callbacks(self, stp, t_f, mid):
        """f_ext and the thermal Kg at ``mid``, written into the kernel's inputs (flags in ipr)."""
        fe = stp.f_ext(t_f, mid) if stp.f_ext is not None else None
        Kt = stp._thermal_kg(t_f, mid)
        self.ipr[7] = int(fe is not None)
        if fe is not None:
            self.fext[:self.n] = fe
        self.ipr[3] = int(Kt is not None)
        if Kt is not None:
            self.Kt[:self.n, :self.n] = Kt
        return fe, Kt


def _same(a, b):
    if a is b:
        return True
    if a is None or b is None:
        return False
    return np.array_equal(np.asarray(a), np.asarray(b))
