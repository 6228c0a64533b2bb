"""The lowest clamped modes of a plate by a multigrid-preconditioned LOBPCG on the Warp device
(issue 18 item 3, first increment; docs/multigrid.md, "Clamped modes by LOBPCG").

K x = lambda M x with K, M the plate's free-dof stiffness and mass (SPD).  The operators are the
plate's constrained 6 x 6 nodal BSR matrices on the device (the identity trick of fe/multigrid.py:
a vector that is zero at the fixed dofs stays so); the preconditioner is one V-cycle of
fe/multigrid.Multigrid on K.  The block vectors (n x m) live where fe/blocks.py puts them: on a
CUDA device as Warp (m, n) arrays, with their Gram products, linear combinations and residuals as
kernels there, so that only the small Gram matrices cross to the host for the Cholesky-QR and the
Rayleigh-Ritz eigenproblems; on the CPU as NumPy arrays, each column going to the Warp device for
K x, M x and the cycle (``warp.sparse.bsr_mv``) and back.

Where B = 0 (K and M do not couple bending and membrane), the V-cycle on the whole K does not
couple them either (P, the smoother's 6 x 6 blocks and the Galerkin operators are block-diagonal
over the two groups), so one hierarchy serves the bending block and the membrane block, each
solved on its own positions (PlateFE.clamped_modes' split, kept here: :func:`clamped_modes`).

LOBPCG (Knyazev 2001) with the search space [X, W, P]: W = T R of the active (unconverged) columns
only -- soft locking: a converged column stays in X and in the Rayleigh-Ritz step but gets no new
directions -- and P the implicit conjugate directions.  The basis is made M-orthonormal by
Cholesky-QR twice, and where the Gram matrix is not numerically positive definite by the
eigenvalue-based SVQB, which drops the dependent directions (on a failure P is dropped first).
K X and M X are recomputed exactly each iteration, so the residuals are true ones.  Start: the
lowest modes of the coarsest grid's Galerkin pair (P^T K P, P^T M P) prolonged, which is why the
outer iteration counts stay flat over the mesh ladder.  Stop: every wanted column has
||K x - theta M x||_2 <= tol theta ||M x||_2.  The Ritz values then approximate the eigenvalues to
about tol^2 (relative), and the vectors are M-orthonormal to round-off.
"""
import copy
import functools

import numpy as np
import scipy.linalg as sla
import warp as wp
import warp.sparse as wps

from . import multigrid as mg
from . import multigrid_block as mb
from .blocks import HostBlocks, blocks_for, on_device
from .device_matrices import flat_view
from ..kernels import blocks as kb
from ..kernels import multigrid as km
from ..kernels import multivector as kv

#: the relative residual each wanted pair is taken to (eigenvalues to ~TOL^2)
TOL = 1e-9
MAXITER = 100
#: a residual within FLOOR times the round-off of evaluating K x counts as converged
FLOOR = 10.0
EPS = np.finfo(float).eps
#: guard columns beyond the wanted ones (faster convergence of the last wanted pair)
GUARD = 4
#: coarsest grid of the eigensolver's hierarchy (fe/multigrid.mesh_ladder): 16x8 -> 8x4
COARSEST_NODES = 50
#: odd element counts coarsen on non-nested grids, as the structure's solves do (solvers/structural_krylov.ODD)
ODD = "coarsen"


def ineligible(fe) -> str | None:
    """Why the multigrid eigensolver does not apply to the plate ``fe``, or None where it does."""
    if getattr(fe, "support", "clamped") != "clamped" or not hasattr(fe, "mesh"):
        return "not a root-clamped plate (a wing panel): direct eigensolver"
    why = mg.plate_ineligible(fe, COARSEST_NODES, ODD)
    return None if why is None else f"{why}: direct eigensolver"


class PlateEigen:
    """The device operators of one plate (constrained K and M, the V-cycle on K) and their
    application to blocks of vectors (host, or device blocks of fe/blocks.py) over a set of
    positions of the full nodal dofs."""

    def __init__(self, fe, device=None, hierarchy=None):
        from .device_matrices import SAME, PlateOperators
        self.device = device = device or fe.device
        self.fe = fe
        self.mesh = fe.mesh
        self.fixed = mg.fixed_mask(fe.mesh, fe.root_inplane).ravel()
        self.nn = fe.mesh.n_nodes
        with wp.ScopedDevice(device):
            # with the device blocks (CUDA, fe/blocks.py) the constrained K and M are formed on the device
            # from the plate's device-assembled K and Ms (M = Ms o SAME, fe/device_matrices.py): no host
            # constrained copies nor BSR conversions (7.7 s at 580x290); on the CPU the host ones are faster
            if device == fe.device and on_device(device):
                ops = PlateOperators(fe, self.fixed)
                self.K = ops.combine(np.zeros((6, 6)), 1.0)
                self.M = ops.combine(SAME, 0.0)
            else:
                self.K, self.M = mg.to_bsr(self.Kh, device), mg.to_bsr(self.Mh, device)
            if hierarchy is not None:
                ladder = hierarchy
            elif device == fe.device:
                ladder = mg.plate_hierarchy(fe, COARSEST_NODES, ODD)          # the plate's kept ladder
            else:
                ladder = mg.Multigrid(None, fe.mesh, fe.root_inplane, device, coarsest_nodes=COARSEST_NODES, odd=ODD)
            # a kept ladder (grids, P, R): only the operators are set, on a copy
            self.mg = copy.copy(ladder).set_operator(self.K)
            self._x = wp.zeros(self.nn, dtype=mg.vec6d, device=device)
            self._y = wp.zeros(self.nn, dtype=mg.vec6d, device=device)
        #: operator applications (columns) of K, M, the cycle and |K| since construction
        self.counts = {"K": 0, "M": 0, "T": 0, "A": 0}
        self._cycle = None                  # the block V-cycle of the last column count (its work blocks)

    @functools.cached_property
    def Kh(self):
        """The constrained K on the host (the dense solve of a small group), made on first use."""
        return mg.constrained(self.fe.K, self.fixed)

    @functools.cached_property
    def Mh(self):
        return mg.constrained(self.fe.M, self.fixed)

    @property
    def Kabs(self):
        """|K| entrywise (device BSR; the convergence test's round-off floor), made on first use."""
        if getattr(self, "_Kabs", None) is None:
            self._Kabs = wps.bsr_copy(self.K)
            km.abs_blocks(self._Kabs.values)
        return self._Kabs

    def _apply(self, kind, X, idx):
        """K, M, |K| or the cycle ("K", "M", "A", "T") on each column of the host block X (len(idx), c)
        on the full-dof positions idx (a device int32 array): the block goes to the device once (as
        the (c, len(idx)) device block of :meth:`_apply_blocks`), each column is scattered into and
        gathered from the nodal vectors there, the result comes back once (per-column host fancy
        indexing of 1e6 entries was most of the 580x290 LOBPCG's host time)."""
        Xd = wp.array(np.ascontiguousarray(np.asarray(X, dtype=np.float64).T), dtype=wp.float64, device=self.device)
        return self._apply_blocks(kind, Xd, idx).numpy().T

    def _apply_blocks(self, kind, X, idx):
        """:meth:`_apply` for a device block X (c, len(idx)) (fe/blocks.DeviceBlocks): no host copy.  The c
        columns go through the operator together, as one (n_nodes, c) nodal block: one block product,
        or one block V-cycle (fe/multigrid_block.py), not c products or cycles."""
        c = X.shape[0]
        with wp.ScopedDevice(self.device):
            Y = wp.empty_like(X)
            if c == 0:
                return Y
            Xn = wp.empty((self.nn, c), dtype=mg.vec6d, device=self.device)
            Yn = wp.empty((self.nn, c), dtype=mg.vec6d, device=self.device)
            kv.scatter_block(X, idx, Xn)
            if kind == "T":             # one kept block cycle, made anew when the column count changes
                if self._cycle is None or self._cycle.k != c:      # (LOBPCG's active count shrinks)
                    self._cycle = None
                    self._cycle = mb.BlockCycle(self.mg, c)
                self._cycle.apply(Xn, Yn)
            else:
                A = self.Kabs if kind == "A" else (self.M if kind == "M" else self.K)
                kv.bsr_mm(A, Xn, Yn, alpha=1.0, beta=0.0)
            kv.gather_block(Yn, idx, Y)
        self.counts[kind] += c
        return Y

    def operators(self, idx, kinds=("K", "M", "T"), blocks=None):
        """The operators ``kinds`` ("K", "M", "T" the cycle, "A" |K|) as functions of a block on the
        full-dof positions ``idx`` (uploaded once for all of them): a host block (len(idx), c), or with
        ``blocks`` a fe/blocks.DeviceBlocks a device block (c, len(idx))."""
        idx = wp.array(np.asarray(idx).astype(np.int32), dtype=wp.int32, device=self.device)
        apply = self._apply if blocks is None or isinstance(blocks, HostBlocks) else self._apply_blocks
        return tuple((lambda X, k=k: apply(k, X, idx)) for k in kinds)

    def _coarse_basis(self, idx):
        """(cdofs, Z): the coarsest grid's free dofs of ``idx``'s dof kinds and the device block
        (cdofs.size, len(idx)) of their unit vectors prolonged to the fine grid through the kept
        prolongations (device BSR), on the positions idx."""
        idx = np.asarray(idx)
        dof_kinds = np.unique(idx % 6)
        cfix = self.mg.fixed[-1].ravel()
        cdofs = np.flatnonzero(~cfix & np.isin(np.arange(cfix.size) % 6, dof_kinds))
        dev = self.device
        with wp.ScopedDevice(dev):
            xs = [self._x] + [wp.zeros(m.n_nodes, dtype=mg.vec6d, device=dev) for m in self.mg.meshes[1:]]
            Z = wp.empty((cdofs.size, idx.size), dtype=wp.float64, device=dev)
            idx_d = wp.array(idx.astype(np.int32), dtype=wp.int32, device=dev)
            unit = np.zeros(cfix.size)
            for j, d in enumerate(cdofs):
                unit[d] = 1.0
                xs[-1].assign(unit.reshape(-1, 6))
                unit[d] = 0.0
                for k in reversed(range(len(self.mg.P))):
                    wps.bsr_mv(self.mg.P[k], xs[k + 1], xs[k], alpha=1.0, beta=0.0)
                wp.launch(kb.gather_row_kernel, dim=idx.size,
                          inputs=[flat_view(xs[0]), idx_d, j, Z], device=dev)
        return cdofs, Z

    def coarse_start(self, idx, m, seed=0, ops=None):
        """A block of m columns on the full-dof positions ``idx`` (of ``ops``, fe/blocks.py; default host
        (len(idx), m)): the lowest modes of the coarsest grid's Galerkin pair (P^T K P, P^T M P) on
        the positions of idx's dof kinds, prolonged, and random columns where the coarse grid has too
        few.  The Galerkin pair comes from the prolonged unit vectors Z as Z^T K Z and Z^T M Z, all on
        the device (host sparse products of the fine operators were 18 s of the 580x290 setup)."""
        ops = HostBlocks() if ops is None else ops
        cdofs, Zd = self._coarse_basis(idx)
        Z = ops.upload(Zd.numpy().T) if isinstance(ops, HostBlocks) else Zd
        K, M = self.operators(idx, ("K", "M"), blocks=ops)
        Kc, Mc = ops.gram(Z, K(Z)), ops.gram(Z, M(Z))
        X = np.random.default_rng(seed).standard_normal((len(idx), m))
        c = min(m, cdofs.size)
        if not c:
            return ops.upload(X)
        _, V = sla.eigh(0.5 * (Kc + Kc.T), 0.5 * (Mc + Mc.T), subset_by_index=[0, c - 1])
        C = np.zeros((cdofs.size + m - c, m))               # [Z, random columns] -> [Z V, random columns]
        C[:cdofs.size, :c] = V
        C[cdofs.size:, c:] = np.eye(m - c)
        return ops.lincomb([Z, ops.upload(X[:, c:])], C)


def _against(ops, V, Q, BQ):
    """V minus its M-projection on the M-orthonormal Q (BQ = M Q), twice (classical Gram-Schmidt
    with reorthogonalisation)."""
    for _ in range(2):
        V = ops.lincomb([Q], -ops.gram(BQ, V), base=V)
    return V


def _orthonormalize(ops, V, BV, AV, drop=1e-10):
    """M-orthonormal columns: Cholesky-QR twice on G = V^T M V (scaled to unit diagonal); where G is
    not numerically positive definite, SVQB (its eigenvectors; the directions below ``drop`` of the
    largest eigenvalue are dropped).  Returns (V, BV, AV) transformed alike."""
    for _ in range(2):
        G = ops.gram(V, BV)
        G = 0.5 * (G + G.T)
        d = np.sqrt(np.abs(np.diag(G)))
        d[d == 0.0] = 1.0
        Gs = G / d[:, None] / d[None, :]
        try:
            R = np.linalg.cholesky(Gs).T                        # Gs = R^T R
            if np.diag(R).min() < 1e-4:                         # cond(Gs) > 1e8: Cholesky-QR loses
                raise np.linalg.LinAlgError("ill-conditioned")
            T = sla.solve_triangular(R, np.eye(R.shape[0])) / d[:, None]
        except np.linalg.LinAlgError:                            # SVQB: drop the dependent directions
            w, U = np.linalg.eigh(Gs)
            keep = w > drop * w.max()
            T = (U[:, keep] / np.sqrt(w[keep])) / d[:, None]
        V, BV, AV = (ops.lincomb([Y], T) for Y in (V, BV, AV))
    return V, BV, AV


def _ritz(ops, S, BS, AS):
    """Rayleigh-Ritz on the basis of the blocks S (about M-orthonormal; BS, AS their images):
    (theta ascending, C)."""
    H = np.block([[ops.gram(Si, Aj) for Aj in AS] for Si in S])
    G = np.block([[ops.gram(Si, Bj) for Bj in BS] for Si in S])
    return sla.eigh(0.5 * (H + H.T), 0.5 * (G + G.T))


def lobpcg(K, M, T, X, k, tol=TOL, maxiter=MAXITER, Kabs=None, ops=None):
    """The k lowest eigenpairs of K x = lambda M x by LOBPCG from the block X (host (n, m >= k), or a block
    of ``ops``); K, M,
    T functions of blocks of ``ops`` (fe/blocks.py; default host NumPy blocks), T the preconditioner
    ~ K^-1.  A column has converged at a relative residual ||K x - theta M x|| / (theta ||M x||) <=
    max(tol, FLOOR x the round-off of K x: eps || |K| |x| || / (theta ||M x||)), ``Kabs`` the function
    |K| (none: tol alone).  Returns (lam (k,), V (n, k) M-orthonormal, host, info: iterations, the
    residuals relative to that stop (<= tol: converged), their history (the largest wanted one per
    iteration), converged)."""
    ops = HostBlocks() if ops is None else ops
    X = ops.upload(X)
    m = ops.cols(X)
    X, BX, AX = _orthonormalize(ops, X, M(X), K(X))
    theta, C = _ritz(ops, [X], [BX], [AX])
    X, AX, BX = (ops.lincomb([Y], C) for Y in (X, AX, BX))
    P = None
    history = []
    it = 0
    while True:
        R = ops.residual(AX, BX, theta)
        scale = np.abs(theta) * ops.norms(BX)
        res = ops.norms(R) / scale
        if Kabs is not None:
            res = res * np.minimum(1.0, tol / (FLOOR * EPS * ops.norms(Kabs(ops.abs(X))) / scale))
        history.append(float(res[:k].max()))
        if res[:k].max() <= tol or it >= maxiter:
            break
        it += 1
        active = np.flatnonzero(res > tol)                    # soft locking: no new directions for the rest
        W = _against(ops, T(ops.select(R, active)), X, BX)
        W, BW, AW = _orthonormalize(ops, W, M(W), K(W))
        blocks = [(X, BX, AX), (W, BW, AW)]
        if P is not None:
            Pa = _against(ops, _against(ops, ops.select(P, active), X, BX), W, BW)
            Pa, BPa, APa = _orthonormalize(ops, Pa, M(Pa), K(Pa))
            if ops.cols(Pa):
                blocks.append((Pa, BPa, APa))
        S, BS, AS = ([b[i] for b in blocks] for i in range(3))
        theta_all, C = _ritz(ops, S, BS, AS)
        C = C[:, :m]
        P = ops.lincomb(S[1:], C[m:])                         # the new X's part outside the old X
        X = ops.lincomb(S, C)
        X, BX, AX = _orthonormalize(ops, X, M(X), K(X))       # exact images: true residuals
        theta, C = _ritz(ops, [X], [BX], [AX])
        X, AX, BX = (ops.lincomb([Y], C) for Y in (X, AX, BX))
    info = {"iterations": it, "residuals": res[:k], "history": history, "converged": bool(res[:k].max() <= tol),
            "blocks": "device" if ops.device is not None else "host"}
    return theta[:k], ops.download(ops.select(X, np.arange(k))), info


def _normalise_signs(V):
    """Each column's largest-magnitude entry positive (the eigensolvers' signs are arbitrary)."""
    j = np.argmax(np.abs(V), axis=0)
    s = np.sign(V[j, np.arange(V.shape[1])])
    s[s == 0] = 1.0
    return V * s


def lowest(op: PlateEigen, idx, count, tol=TOL, maxiter=MAXITER, guard=GUARD):
    """The ``count`` lowest pairs on the full-dof positions ``idx`` (a group that K and M do not
    couple to the rest): (lam, V over idx, info)."""
    n = len(idx)
    m = min(count + guard, n // 3)
    if m < count:                                             # too small for a block method: dense
        Kd, Md = op.Kh[idx][:, idx].toarray(), op.Mh[idx][:, idx].toarray()
        lam, V = sla.eigh(Kd, Md, subset_by_index=[0, count - 1])
        return lam, V, {"iterations": 0, "dense": True, "converged": True, "blocks": "dense"}
    ops = blocks_for(op.device)
    K, M, T, Kabs = op.operators(idx, ("K", "M", "T", "A"), blocks=ops)
    lam, V, info = lobpcg(K, M, T, op.coarse_start(idx, m, ops=ops), count, tol, maxiter, Kabs=Kabs, ops=ops)
    return lam, V, info


def clamped_modes(fe, count=6, tol=TOL, maxiter=MAXITER, device=None):
    """(lam (k,), V (n_free, k) M-orthonormal, info) of the plate ``fe`` (PlateFE) clamped at its
    root, the k = min(count, n_free - 2) lowest, by the multigrid LOBPCG; the bending / membrane
    split and merge of PlateFE.clamped_modes where B = 0.  Signs: each mode's largest entry positive.
    Raises ValueError with the reason where the solver does not apply (:func:`ineligible`)."""
    reason = ineligible(fe)
    if reason:
        raise ValueError(reason)
    op = PlateEigen(fe, device)
    free = fe.free
    K, M = fe.reduce(fe.K), fe.reduce(fe.M)
    k = min(count, free.size - 2)
    b, m = fe.free_groups()
    info = {"blocks": {}}
    if fe.coupled or K[b][:, m].count_nonzero() or M[b][:, m].count_nonzero():
        lam, vec, info["blocks"]["coupled"] = lowest(op, free, k, tol, maxiter)
    else:
        lam_b, vec_b, info["blocks"]["bending"] = lowest(op, free[b], min(k, b.size - 2), tol, maxiter)
        j = min(k, 6, m.size - 2)
        lam_m, vec_m, info["blocks"]["membrane"] = lowest(op, free[m], j, tol, maxiter)
        if j < min(k, m.size - 2) and (lam_m[-1] < lam_b[-1] or lam_b.size + j < k):   # more may count
            lam_m, vec_m, info["blocks"]["membrane"] = lowest(op, free[m], min(k, m.size - 2), tol, maxiter)
        lam = np.concatenate([lam_b, lam_m])
        vec = np.zeros((free.size, lam.size))
        vec[b, :lam_b.size] = vec_b
        vec[m, lam_b.size:] = vec_m
        o = np.argsort(lam, kind="stable")[:k]
        lam, vec = lam[o], vec[:, o]
    info["iterations"] = sum(v["iterations"] for v in info["blocks"].values())
    info["applications"] = dict(op.counts)
    info["levels"] = len(op.mg.levels)
    return lam, _normalise_signs(vec), info
