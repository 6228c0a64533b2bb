"""The multigrid V-cycle and MG-PCG on many right-hand sides at once (docs/multigrid.md, "Many
right-hand sides").

The reduced model's prestress operator needs N(N+1)/2 membrane solves with one matrix (210 for 20
modes, structure/prestress_device.py); one at a time they are ~21 V-cycles each, ~4400 in all, and
each V-cycle reads every level's operator, smoother and transfer matrices again.  Here k columns
go through one cycle together: the same operators of :class:`~thermoflex_warp.fe.multigrid.Multigrid`
(its levels, Chebyshev or Jacobi smoother with the same coefficients, Galerkin coarse operators,
the coarsest solve), applied by a kernel that reads each 6 x 6 block once for all k columns
(kernels/multivector.py).  The k CGs run in lockstep, each with its own scalars (device arrays); a
converged column is frozen (alpha = beta = 0), and one read a iteration of the k residual norms
decides which are.  Each column is then the CG of :func:`~thermoflex_warp.fe.multigrid.pcg` on its
own right-hand side, up to the order of its sums (chunked, fixed order).
"""
import numpy as np
import warp as wp

from ..kernels import multigrid as km
from ..kernels import multivector as kv
from ..kernels.multigrid import vec6d


def _flat(X):
    """A (n, k) vec6d block as one (n k,) vec6d vector (a view): the ops with one scalar for all columns."""
    return X.flatten()


class BlockCycle:
    """The V-cycle (W-cycle) of a Multigrid ``mg`` on blocks of ``k`` columns, with its own work blocks."""

    def __init__(self, mg, k):
        self.mg, self.k = mg, int(k)
        dev = mg.device
        z = lambda n: wp.zeros((n, self.k), dtype=vec6d, device=dev)
        # the finest level's x is the caller's result block
        self.work = [dict(b=z(L.n), x=z(L.n) if i else None, r=z(L.n), d=z(L.n)) for i, L in enumerate(mg.levels)]

    def residual(self, L, B, X, R):
        wp.copy(R, B)
        kv.bsr_mm(L.A, X, R, alpha=-1.0, beta=1.0)

    def smooth(self, level, B, X):
        mg, L, w = self.mg, self.mg.levels[level], self.work[level]
        R, D = w["r"], w["d"]
        if mg.smoother == "jacobi":
            om = mg.omega / L.lam_max
            for _ in range(mg.steps):
                self.residual(L, B, X, R)
                kv.bsr_mm(L.Dinv, R, X, alpha=om, beta=1.0)
            return
        hi, lo = 1.1 * L.lam_max, L.lam_max / mg.ratio
        theta, delta = 0.5 * (hi + lo), 0.5 * (hi - lo)
        sigma = theta / delta
        rho = 1.0 / sigma
        self.residual(L, B, X, R)
        kv.bsr_mm(L.Dinv, R, D, alpha=1.0 / theta, beta=0.0)
        for s in range(mg.steps):
            km.axpy(_flat(D), _flat(X), 1.0)
            if s == mg.steps - 1:
                break
            self.residual(L, B, X, R)
            rho_new = 1.0 / (2.0 * sigma - rho)
            kv.bsr_mm(L.Dinv, R, D, alpha=2.0 * rho_new / delta, beta=rho_new * rho)
            rho = rho_new

    def cycle(self, level, B, X):
        """X = cycle(B) on ``level`` from X = 0, column by column the Multigrid.cycle."""
        mg = self.mg
        L = mg.levels[level]
        if level == len(mg.levels) - 1:
            if mg._coarse_dense:
                kv.bsr_mm(mg.Cinv, B, X, alpha=1.0, beta=0.0)
            else:                                           # the host factor, all columns in one solve
                n, k = L.n, self.k
                rhs = B.numpy().transpose(0, 2, 1).reshape(6 * n, k)
                sol = np.asarray(mg.Cinv.solve(np.ascontiguousarray(rhs))).reshape(n, 6, k).transpose(0, 2, 1)
                X.assign(np.ascontiguousarray(sol))
            return
        w, c = self.work[level], self.work[level + 1]
        X.zero_()
        self.smooth(level, B, X)
        for _ in range(mg.gamma):
            self.residual(L, B, X, w["r"])
            kv.bsr_mm(L.R, w["r"], c["b"], alpha=1.0, beta=0.0)
            self.cycle(level + 1, c["b"], c["x"])
            kv.bsr_mm(L.P, c["x"], X, alpha=1.0, beta=1.0)
        self.smooth(level, B, X)

    def apply(self, R, Z):
        """Z = M^-1 R, every column."""
        if R.shape != (self.mg.levels[0].n, self.k) or Z.shape != R.shape:
            raise ValueError(f"blocks {R.shape} and {Z.shape} for a cycle of {self.k} columns on "
                             f"{self.mg.levels[0].n} nodes")
        b = self.work[0]["b"]
        wp.copy(b, R)
        self.cycle(0, b, Z)


def block_pcg(cyc: BlockCycle, B, X, rtol=1e-8, maxiter=1000):
    """k preconditioned CGs on A X[:, j] = B[:, j] (A the finest operator of ``cyc``'s multigrid; X the
    start, overwritten), each stopped at ||b_j - A x_j||_2 <= rtol ||b_j||_2 (its recursive residual),
    as :func:`~thermoflex_warp.fe.multigrid.pcg`.  Returns (iterations (k,), relative residuals (k,))."""
    A = cyc.mg.levels[0].A
    dev, k, n = B.device, B.shape[1], B.shape[0]
    if k != cyc.k or X.shape != B.shape:
        raise ValueError(f"blocks {B.shape} and {X.shape} for a cycle of {cyc.k} columns")
    R, Z, P, Q = (wp.zeros((n, k), dtype=vec6d, device=dev) for _ in range(4))
    parts = wp.zeros(((n + kv.CHUNK - 1) // kv.CHUNK, k), dtype=wp.float64, device=dev)
    s = lambda: wp.zeros(k, dtype=wp.float64, device=dev)
    rz, rz_new, pq, rr, alpha, beta = s(), s(), s(), s(), s(), s()
    bnorm = np.sqrt(kv.column_dots(B, B, parts, rr).numpy().copy())
    active = bnorm > 0.0
    iterations = np.zeros(k, dtype=int)
    res = np.zeros(k)
    if not active.all():                 # a zero right-hand side has the solution zero (as pcg's)
        kv.axpy_columns(X, X, wp.array(np.where(active, 0.0, 1.0), dtype=wp.float64, device=dev), -1.0)
    if not active.any():
        return iterations, res
    wp.copy(R, B)
    kv.bsr_mm(A, X, R, alpha=-1.0, beta=1.0)
    act = wp.array(active.astype(np.int32), dtype=wp.int32, device=dev)
    cyc.apply(R, Z)
    wp.copy(P, Z)
    kv.column_dots(R, Z, parts, rz)
    for it in range(1, maxiter + 1):
        kv.bsr_mm(A, P, Q, alpha=1.0, beta=0.0)
        kv.column_dots(P, Q, parts, pq)
        kv.cg_alpha(rz, pq, act, alpha)
        kv.axpy_columns(P, X, alpha, 1.0)
        kv.axpy_columns(Q, R, alpha, -1.0)
        r = np.sqrt(kv.column_dots(R, R, parts, rr).numpy().copy())
        now = active.copy()
        res[now] = r[now] / bnorm[now]
        iterations[now] = it
        active = now & ~(res <= rtol)
        if not active.any():
            return iterations, res
        act.assign(active.astype(np.int32))
        cyc.apply(R, Z)
        kv.column_dots(R, Z, parts, rz_new)
        kv.cg_beta(rz_new, rz, act, beta)
        kv.xpby_columns(Z, P, beta)
    return iterations, res
