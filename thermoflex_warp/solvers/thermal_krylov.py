"""Device-resident thermal step: `[solver] linear_solver = "krylov"`.

The linear backend of the one thermal Newton loop (``integrator.newton``, equations in that
module's docstring) with every vector and matrix value kept on the Warp device and each
Newton correction solved by Warp's preconditioned conjugate gradients
(``warp.optim.linear.cg``, Jacobi preconditioner).

Why CG: the Newton matrix ``alpha_m C + alpha_f gamma dt (K + J_rad)`` is symmetric positive
definite (capacity and conduction are SPD; the radiation tangent ``4 eps sigma T^3`` integrated
with the bilinear shape functions is symmetric and non-negative), and it is well conditioned at
any structural time step: its condition number is that of a mass matrix (about 9 for bilinear
quads after Jacobi scaling) times ``1 + dt k / (rho c a^2)``, O(1) to O(10) for the cases here,
so CG converges in a few tens of iterations independently of the mesh size (docs/performance.md).

The linear tolerance ``rtol`` (relative to the right-hand side) is far below the Newton
tolerance, so the converged step equals the direct (SuperLU) step to the Newton tolerance; the
parity test bounds the difference.  Per Newton iteration only three scalars cross to the host
(the correction's size, a non-finite flag and the CG iteration count); the step's result is
copied to the host once.  On CUDA with conditional graph nodes the CG loop is one graph with its
convergence test on the device (``check_every = 0``); elsewhere the host tests every 10 iterations.

On CUDA with conditional graph nodes the whole Newton iteration (the alpha-level states, the
radiation kernels and their gathers, the residual, the Newton matrix's values, the Jacobi
diagonal, the CG loop and the correction's update) is captured once as one CUDA graph and replayed
for every later iteration (:data:`GRAPHS`): a kernel's scalar arguments are baked into the graph, so
the step's scalars (dt, alpha_m, alpha_f, gamma and their products) are read from a device array
(``coef``, kernels/vector.COEF) written before each replay, and the graph is keyed by the flux
buffers it reads, captured again when they change.  The CG's own while-loop is then a conditional
node inside that graph, so Warp does not build and free a graph per CG call.  The replay runs the
same kernels, in the same order, on the same arrays, so it equals the plain launches bit for bit
(the CUDA test).
"""
from contextlib import nullcontext

import numpy as np
import warp as wp
import warp.optim.linear as wpl
import warp.sparse as wps

from ..kernels import vector as kv
from ..timing import timed
from ..warp_setup import host_copy
from .integrator import non_finite_residual

#: capture the Newton iteration as one CUDA graph where the device supports conditional nodes
GRAPHS = True


class KrylovLinear:
    """Device arrays and Warp CG for the thermal Newton loop (``integrator.newton``) of a
    :class:`~thermoflex_warp.fe.thermal.ThermalSystem` on its device."""

    def __init__(self, system, device, rtol=1e-12, max_cg=None):
        self.system, self.device = system, device
        self.rtol = float(rtol)
        plates = system.plates
        n = system.n_dofs
        self.n = n
        # the block-diagonal pattern of all plates, in CSR order (each plate's pattern is sorted)
        indptr, indices, self.nnz_offsets = [np.zeros(1, dtype=np.int64)], [], [0]
        for p, off in zip(plates, system.offsets[:-1]):
            pat = p.pattern
            for M in (p.C, p.K):
                if M.nnz != pat.nnz or not np.array_equal(M.indices, pat.indices):
                    raise RuntimeError("thermal matrix is not on its element pattern")
            indptr.append(pat.indptr[1:].astype(np.int64) + self.nnz_offsets[-1])
            indices.append(pat.indices.astype(np.int64) + off)
            self.nnz_offsets.append(self.nnz_offsets[-1] + pat.nnz)
        self.indptr = np.concatenate(indptr).astype(np.int32)
        self.indices = np.concatenate(indices).astype(np.int32)
        nnz = int(self.indices.size)
        rows = np.repeat(np.arange(n, dtype=np.int32), np.diff(self.indptr))
        diag = np.flatnonzero(rows == self.indices)
        if diag.size != n:
            raise RuntimeError("thermal pattern lacks a diagonal entry")
        with wp.ScopedDevice(device):
            d = dict(dtype=wp.float64, device=device)
            self.C_vals = wp.array(np.concatenate([p.C.data for p in plates]), **d)
            self.K_vals = wp.array(np.concatenate([p.K.data for p in plates]), **d)
            self.J_vals = wp.zeros(nnz, **d)
            self.f_root = wp.array(system.f_root, **d)
            self.scale = wp.array(system.scale(), **d)
            self.diag_index = wp.array(diag.astype(np.int32), dtype=wp.int32, device=device)
            self.A = self._bsr(rows)
            self.Cm = self._bsr(rows)
            self.Km = self._bsr(rows)
            wp.copy(self.Cm.values, self.C_vals)
            wp.copy(self.Km.values, self.K_vals)
            self.T_n, self.V_n, self.V1 = wp.zeros(n, **d), wp.zeros(n, **d), wp.zeros(n, **d)
            self.T_af, self.V_am = wp.zeros(n, **d), wp.zeros(n, **d)
            self.T_res, self.V_res = wp.zeros(n, **d), wp.zeros(n, **d)     # the last converged step
            self.T_mid = wp.zeros(n, **d)
            self.R, self.b, self.dV, self.r_rad = wp.zeros(n, **d), wp.zeros(n, **d), wp.zeros(n, **d), wp.zeros(n, **d)
            self.dinv = wp.zeros(n, **d)
            self.change = wp.zeros(1, **d)
            self.coef = wp.zeros(len(kv.COEF), **d)
            self.status = wp.zeros(3, **d)
            self.bad = wp.zeros(1, dtype=wp.int32, device=device)
            dev = wp.get_device(device)
            self.M = wpl.LinearOperator((n, n), wp.float64, dev, self._jacobi)
            # on CUDA with conditional graph nodes the whole CG loop is one graph whose convergence
            # test runs on the device (it stops at the first converged iteration, no host round
            # trips); elsewhere the host checks the residual every 10 iterations
            self.device_loop = bool(dev.is_cuda and wp.is_conditional_graph_supported())
            self.cg = wpl.cg(self.A, self.b, self.dV, tol=self.rtol, atol=1e-300, maxiter=max_cg or max(n, 50),
                             M=self.M, check_every=0 if self.device_loop else 10, run=False)
        self._graph, self._graph_key, self._cg_it = None, None, None
        self.captures = 0                   # graphs captured (one per distinct set of flux buffers)
        self._warm, self.graph_failed = False, False
        self._src, self._res = [None, None], [None, None]
        self._ref = (None, None)            # (host T_n, its ref) of the last start
        self.fluxes_at = None               # t -> device fluxes of the step being taken
        self.last_cg_iterations = 0
        #: result() returns the device arrays themselves (a pass of the coupled step; to_host at its end)
        self.device_result = False
        with wp.ScopedDevice(device):
            self.T_prev = wp.zeros(n, dtype=wp.float64, device=device)    # the previous pass's T_{n+1}
            self._pass = wp.zeros(2, dtype=wp.float64, device=device)

    def _bsr(self, rows):
        A = wps.bsr_zeros(self.n, self.n, wp.float64, device=self.device)
        r = wp.array(rows, dtype=wp.int32, device=self.device)
        c = wp.array(self.indices, dtype=wp.int32, device=self.device)
        ones = wp.full(self.indices.size, 1.0, dtype=wp.float64, device=self.device)
        wps.bsr_set_from_triplets(A, r, c, ones, prune_numerical_zeros=False)
        if not (np.array_equal(A.offsets.numpy()[:self.n + 1], self.indptr)
                and np.array_equal(A.columns.numpy()[:self.indices.size], self.indices)):
            raise RuntimeError("warp.sparse reordered the thermal pattern")
        return A

    def _jacobi(self, x, y, z, alpha, beta):
        wp.launch(kv.diagonal_apply_kernel, dim=self.n, inputs=[x, y, z, self.dinv, float(alpha), float(beta)],
                  device=self.device)

    # ---------------------------------------------------------------- host <-> device
    def _load(self, T, V):
        """Put the host start state (T_n, V_n) on the device, unless it is already there: a repeated
        pass of the same step (same host arrays), or the previous step's result (copied device to
        device).  The simulation replaces its state arrays, never edits them in place; the
        returned results are read-only so that nobody else can either."""
        for host, dest, key in ((T, self.T_n, 0), (V, self.V_n, 1)):
            if host is not self._src[key]:
                self._put(dest, host, key)
                self._src[key] = host

    def _put(self, dest, host, key):
        """dest <- host: a device copy when host is a device array (a pass's result) or the last
        host result's T (key 0) or V (key 1), else an upload."""
        if isinstance(host, wp.array):
            wp.copy(dest, host)
        elif host is self._res[key]:
            wp.copy(dest, (self.T_res, self.V_res)[key])
        else:
            dest.assign(np.ascontiguousarray(host, dtype=np.float64))

    def _radiation(self, fluxes):
        """Per plate: radiation residual and tangent at T_af, gathered into the global arrays (timed by
        the caller: a timer synchronises, which a graph capture must not)."""
        for i, (p, q) in enumerate(zip(self.system.plates, fluxes)):
            lo, hi = int(self.system.offsets[i]), int(self.system.offsets[i + 1])
            p.radiation_device(self.T_af[lo:hi], q, self.r_rad[lo:hi],
                               self.J_vals[self.nnz_offsets[i]:self.nnz_offsets[i + 1]])

    def midpoint(self, w):
        """Device array T_n + w (T_{n+1} - T_n) of the last step (the thermal state at t_n + w dt)."""
        wp.launch(kv.lerp_kernel, dim=self.n, inputs=[self.T_n, self.T_res, float(w), self.T_mid], device=self.device)
        return self.T_mid

    def forget(self):
        """Drop the record of which host arrays are on the device (the next step uploads its start)."""
        self._src, self._res = [None, None], [None, None]
        self._ref = (None, None)

    # ---------------------------------------------------------------- one Newton iteration
    def start(self, scheme, T, V, t, dt, V_guess, step_index):
        """Begin a step from host (T_n, V_n) (``fluxes_at`` set before): the start state and Newton's
        V_{n+1} (``V_guess``, host: the last result's V is found on the device; else V_n) on the
        device.  Returns ref = max(max|scale*T_n|, 1 K)."""
        self.am, self.af, self.g = scheme.alpha_m, scheme.alpha_f, scheme.gamma
        self.dt, self.step_index = dt, step_index
        self.t_af = t + self.af * dt
        af, g = self.af, self.g
        # the step's scalars, as the kernels read them (kernels/vector.COEF): bit-equal to the products
        # formed on the host before (af * g * dt, g * dt)
        self.coef.assign(np.array([dt, self.am, af, g, af * g * dt, g * dt], dtype=np.float64))
        self._load(T, V)
        if V_guess is None:
            wp.copy(self.V1, self.V_n)
        else:
            self._put(self.V1, V_guess, 1)
        self.fluxes = self.fluxes_at(self.t_af)
        self.cg_total = 0
        if T is not self._ref[0]:           # a later pass of the same step: the same T_n, the same ref
            self.change.zero_()
            P = kv.max_threads(self.n)
            wp.launch(kv.abs_max_kernel, dim=P, inputs=[self.T_n, self.scale, self.change, P], device=self.device)
            self._ref = (T, max(float(self.change.numpy()[0]), 1.0))
        return self._ref[1]

    def _iteration(self, timing=True):
        """The device work of one Newton iteration (no host reads): the correction dV, V1 += dV, and
        on the device the correction's size (``change``), a non-finite flag (``bad``) and the CG
        iteration count (``_cg_it``).  ``timing``: charge the radiation and the solve to their
        timers (off while capturing: a timer synchronises the device)."""
        dev, n = self.device, self.n
        wp.launch(kv.alpha_states_kernel, dim=n, inputs=[self.T_n, self.V_n, self.V1, self.coef, self.T_af, self.V_am],
                  device=dev)
        with timed("assembly") if timing else nullcontext():
            self._radiation(self.fluxes)
        with timed("solve") if timing else nullcontext():
            wps.bsr_mv(self.Cm, self.V_am, self.R, alpha=1.0, beta=0.0)
            wps.bsr_mv(self.Km, self.T_af, self.R, alpha=1.0, beta=1.0)
            self.bad.zero_()
            wp.launch(kv.newton_rhs_kernel, dim=n, inputs=[self.R, self.r_rad, self.f_root, self.b, self.bad],
                      device=dev)
            wp.launch(kv.newton_values_kernel, dim=self.J_vals.shape[0],
                      inputs=[self.C_vals, self.K_vals, self.J_vals, self.coef, self.A.values], device=dev)
            wp.launch(kv.inverse_diagonal_kernel, dim=n, inputs=[self.A.values, self.diag_index, self.dinv],
                      device=dev)
            self.dV.zero_()
            self._cg_it, _, _ = self.cg()
            self.change.zero_()
            P = kv.max_threads(n)
            wp.launch(kv.update_change_kernel, dim=P,
                      inputs=[self.V1, self.dV, self.scale, self.coef, self.change, self.bad, P], device=dev)
            if isinstance(self._cg_it, wp.array):       # the device loop's count: read with the rest
                wp.launch(kv.status_kernel, dim=1, inputs=[self.change, self.bad, self._cg_it, self.status], device=dev)

    def _replay(self):
        """Run :meth:`_iteration` as the kept CUDA graph, captured when its key (the flux buffers it
        reads) is new.  The first iteration of a KrylovLinear runs as plain launches (its kernels
        are then loaded before any capture); a capture that fails warns and leaves the plain
        launches for the rest of the run."""
        key = tuple((f.ptr, f.shape) for f in self.fluxes)
        if self._graph is None or key != self._graph_key:
            self._graph = None
            if not self._warm:
                self._warm = True
                self._iteration()
                return
            try:
                with wp.ScopedCapture(device=self.device) as capture:
                    self._iteration(timing=False)
            except Exception as err:                      # noqa: BLE001 (any capture failure: plain launches)
                import warnings
                warnings.warn(f"the thermal Newton iteration could not be captured as a CUDA graph ({err}); "
                              "plain launches from here on")
                self.graph_failed = True
                self._iteration()
                return
            self._graph, self._graph_key = capture.graph, key
            self.captures += 1
        with timed("solve"):
            wp.capture_launch(self._graph)

    def graphed(self):
        """True where the iteration runs as one CUDA graph (CUDA, conditional graph nodes, :data:`GRAPHS`)."""
        return bool(GRAPHS and self.device_loop and not self.graph_failed)

    def iterate(self):
        if self.graphed():
            self._replay()
        else:
            self._iteration()
        if isinstance(self._cg_it, wp.array):    # the device loop's count is a device array: one read of all
            change, bad, cg_it = self.status.numpy()
            change, bad, cg_it = float(change), int(bad), int(cg_it)
        else:
            change, bad, cg_it = float(self.change.numpy()[0]), int(self.bad.numpy()[0]), int(self._cg_it)
        self.cg_total += cg_it
        if bad:
            raise non_finite_residual(self.t_af, self.step_index)
        return change

    def after(self, change, last):
        pass

    def result(self):
        """(T_{n+1}, V_{n+1}): host arrays (also kept on the device for the next step), or with
        ``device_result`` the device arrays themselves (valid until the next step; :meth:`to_host`)."""
        wp.launch(kv.final_state_kernel, dim=self.n,
                  inputs=[self.T_n, self.V_n, self.V1, float(self.dt), self.g, self.T_res], device=self.device)
        wp.copy(self.V_res, self.V1)
        self.last_cg_iterations = self.cg_total
        if self.device_result:
            self._res = [None, None]
            return self.T_res, self.V_res
        return self.to_host(self.T_res, self.V_res)

    def to_host(self, T1, V1):
        """Host copies of the device result (T_res, V_res) (host arrays pass through)."""
        if not isinstance(T1, wp.array):
            return T1, V1
        if T1 is not self.T_res or V1 is not self.V_res:
            raise RuntimeError("to_host takes the last result's device arrays")
        T1h, V1h = host_copy(self.T_res), host_copy(self.V_res)
        # a next step from this result finds it on the device (matched by identity), so the
        # arrays are read-only: an edit must make a new array (state.T = state.T + dT), which is
        # then uploaded, instead of being silently ignored
        T1h.flags.writeable = V1h.flags.writeable = False
        self._res = [T1h, V1h]
        return T1h, V1h

    def remember(self, T1):
        """The device result T1 copied where the next pass's result does not overwrite it."""
        wp.copy(self.T_prev, T1)
        return self.T_prev

    def pass_change(self, T1, T0):
        """(max |scale (T1 - T0)|, max |scale T1|) [K] of two device dof vectors, one host read."""
        self._pass.zero_()
        P = kv.max_threads(self.n)
        wp.launch(kv.pass_change_kernel, dim=P, inputs=[T1, T0, self.scale, self._pass, P], device=self.device)
        d, a = (float(v) for v in self._pass.numpy())
        if not (np.isfinite(d) and np.isfinite(a)):      # a non-finite field (the kernel's +inf): NaN, which
            return np.nan, np.nan                        # fails every comparison, as the host test's would
        return d, a
