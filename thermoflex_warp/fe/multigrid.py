"""Geometric multigrid for the clamped plate stiffness K_ff (issue 18 item 1, first increment).

Grids: a hierarchy of PlateMesh grids by halving both element counts while both are even and the
grid is larger than the coarsest size (``coarsest_nodes``); an odd count stops the halving there
(default), or with ``odd="coarsen"`` goes on to ceil(n / 2) on a non-nested grid.

Prolongation (:func:`prolongation`): exact for the nested spaces.  The coarse BFS bicubic
Hermite interpolant of w is evaluated (value, d/dx, d/dy, d2/dxdy) at the fine nodes -- the
tensor product of the 1-D cubic Hermite prolongation of (value, slope) pairs, so the fine w is
the coarse w -- and u, v by bilinear interpolation.  Since the fine space contains the coarse
one and the element integrals are exact, ``P^T K_fine P`` is the coarse grid's own assembly.
On non-nested grids the same evaluation at the fine nodes is the prolongation (not exact there).

Operators on the device: warp.sparse BSR matrices of 6 x 6 nodal blocks (w, w_x, w_y, w_xy,
u, v), vectors of ``vec6d`` per node (a subclass with other dofs a node, ``nd``, takes nd x nd blocks
and its own vectors: the membrane multigrid of fe/multigrid_membrane.py, 2 x 2).  The root supports are kept in the 6 x 6 block structure
by the identity trick: a fixed dof's row and column are zeroed and its diagonal set to 1 (the
free-dof block of that matrix is K_ff; a right-hand side that is zero at the fixed dofs keeps
the solution there zero); P has its fixed rows (fine) and columns (coarse) zeroed.  Coarse
operators are Galerkin products ``P^T A P`` by ``bsr_mm`` (plus 1 on the fixed diagonal).

Smoother: Chebyshev (default, degree 2) or damped Jacobi on the block-Jacobi-scaled operator
D^-1 A, D the 6 x 6 nodal diagonal blocks (the slope dofs have other scales than w; the blocks
smooth better than the scalar diagonal, docs/multigrid.md).  The largest eigenvalue of D^-1 A is estimated once per level by a few
power iterations.  The same polynomial before and after the coarse correction keeps the V-cycle
symmetric positive definite, so it preconditions CG.  Coarsest grid: a dense inverse (host),
stored as a dense BSR matrix and applied by ``bsr_mv`` on the device, up to 1800 dofs; above,
SuperLU on the host once a cycle.

Setup (block inverses, the coarsest inverse) runs on the host, lambda_max by power iteration on the
device; the cycle and the CG
are Warp operations on ``device`` ("cpu" or "cuda:0", the same code).
"""
from dataclasses import replace

import numpy as np
import scipy.sparse as sp
import warp as wp
import warp.sparse as wps

from . import linalg
from .prolongation import membrane_prolongation, prolongation  # noqa: F401 (mg.membrane_prolongation)
from ..kernels import multigrid as km

#: capture the V-cycle as a CUDA graph on CUDA devices (Multigrid.apply); False: plain launches
GRAPHS = True

mat66d = km.mat66d
vec6d = km.vec6d
#: the nodal vector and block types by dofs a node: 6 the plate's (w, w_x, w_y, w_xy, u, v), 2 the
#: membrane multigrid's (u, v; fe/multigrid_membrane.py)
VEC = {6: km.vec6d, 2: km.vec2d}
MAT = {6: km.mat66d, 2: km.mat22d}
# the prolongations: fe/prolongation.py


def fixed_mask(mesh, root_inplane="determinate") -> np.ndarray:
    """(n_nodes, 6) bool: the root supports of PlateFE (w, w_x, w_y, w_xy along the root; u, v
    by ``root_inplane``), the same rule as PlateFE.free."""
    fixed = np.zeros((mesh.n_nodes, 6), dtype=bool)
    root = mesh.root_nodes
    fixed[root, :4] = True
    mid, end = root[mesh.ny // 2], root[-1]
    if root_inplane == "clamped":
        fixed[root, 4:6] = True
    elif root_inplane == "sliding":
        fixed[root, 4] = True
        fixed[mid, 5] = True
    else:
        fixed[mid, 4:6] = True
        fixed[end, 4] = True
    return fixed


def free_dofs(mesh, root_inplane="determinate") -> np.ndarray:
    return np.flatnonzero(~fixed_mask(mesh, root_inplane).ravel())


def halved(mesh):
    """The PlateMesh with both element counts halved (both must be even)."""
    if mesh.nx % 2 or mesh.ny % 2:
        raise ValueError(f"{mesh.nx} x {mesh.ny}: both element counts must be even to halve")
    return replace(mesh, nx=mesh.nx // 2, ny=mesh.ny // 2)


def coarsened(mesh):
    """The PlateMesh with ceil(n / 2) elements each way: the halved grid where a count is even,
    a non-nested one (coarse nodes not all fine nodes) where it is odd."""
    return replace(mesh, nx=(mesh.nx + 1) // 2, ny=(mesh.ny + 1) // 2)


def mesh_ladder(mesh, coarsest_nodes=300 // 6, odd="stop"):
    """[fine, ..., coarsest]: coarsen while the grid has more than ``coarsest_nodes`` nodes (about
    300 dofs).  ``odd="stop"`` (default): halve while both counts are even, so an odd count ends
    the ladder where it is (the nested grids only); ``odd="coarsen"``: ceil(n / 2) each way,
    non-nested where a count is odd (580x290 -> 290x145 -> 145x73 -> ...)."""
    out = [mesh]
    while out[-1].n_nodes > coarsest_nodes:
        m = out[-1]
        if odd == "stop":
            if m.nx % 2 or m.ny % 2:
                break
            out.append(halved(m))
        else:
            c = coarsened(m)
            if (c.nx, c.ny) == (m.nx, m.ny):
                break
            out.append(c)
    return out


# ------------------------------------------------------------------ host <-> warp BSR
def to_bsr(A: sp.spmatrix, device, nd=6) -> wps.BsrMatrix:
    """A host sparse matrix of nd x nd blocks (its shape multiples of nd; 6 or 2) as a warp BSR matrix."""
    B = sp.bsr_matrix(A, blocksize=(nd, nd))
    B.sort_indices()
    rows = np.repeat(np.arange(B.shape[0] // nd), np.diff(B.indptr)).astype(np.int32)
    return wps.bsr_from_triplets(B.shape[0] // nd, B.shape[1] // nd,
                                 wp.array(rows, dtype=wp.int32, device=device),
                                 wp.array(B.indices.astype(np.int32), dtype=wp.int32, device=device),
                                 wp.array(np.ascontiguousarray(B.data), dtype=MAT[nd], device=device),
                                 prune_numerical_zeros=False)


def to_scipy(A: wps.BsrMatrix) -> sp.csr_matrix:
    """A warp BSR matrix (6 x 6 blocks here; any block shape) on the host (CSR)."""
    nnz = int(A.nnz_sync()) if hasattr(A, "nnz_sync") else A.nnz
    r, c = A.block_shape
    off = A.offsets.numpy()[:A.nrow + 1]
    cols = A.columns.numpy()[:nnz]
    vals = A.values.numpy()[:nnz].reshape(nnz, r, c)
    return sp.bsr_matrix((vals, cols, off), shape=(r * A.nrow, c * A.ncol)).tocsr()


def constrained(A: sp.spmatrix, fixed: np.ndarray) -> sp.csr_matrix:
    """A with the rows and columns of the fixed dofs zeroed and 1 on their diagonal."""
    keep = sp.diags((~fixed).astype(float))
    return (keep @ A @ keep + sp.diags(fixed.astype(float))).tocsr()


def block_diagonal_inverse(A: sp.spmatrix, nd=6) -> np.ndarray:
    """(n_nodes, nd, nd): the inverses of the nd x nd nodal diagonal blocks of A."""
    C = sp.coo_matrix(A)
    keep = C.row // nd == C.col // nd
    D = np.zeros((A.shape[0] // nd, nd, nd))
    np.add.at(D, (C.row[keep] // nd, C.row[keep] % nd, C.col[keep] % nd), C.data[keep])
    return np.linalg.inv(D)


def diagonal_blocks(A: wps.BsrMatrix) -> np.ndarray:
    """(n_rows, nd, nd) on the host: the diagonal blocks of a square warp BSR matrix of nd x nd blocks
    (gathered on the device; only they cross to the host).  A row without a stored diagonal block raises."""
    nnz = int(A.nnz_sync()) if hasattr(A, "nnz_sync") else A.nnz
    off = A.offsets.numpy()[:A.nrow + 1]
    cols = A.columns.numpy()[:nnz]
    rows = np.repeat(np.arange(A.nrow), np.diff(off))
    at = np.flatnonzero(cols == rows)
    if at.size != A.nrow:
        raise ValueError(f"{A.nrow - at.size} rows of the BSR matrix have no diagonal block")
    out = wp.zeros(A.nrow, dtype=MAT[A.block_shape[0]], device=A.device)
    km.gather_blocks(A.values, wp.array(at.astype(np.int32), dtype=wp.int32, device=A.device), out)
    return out.numpy()


def _diag_bsr(blocks: np.ndarray, device) -> wps.BsrMatrix:
    return wps.bsr_diag(wp.array(np.ascontiguousarray(blocks), dtype=MAT[blocks.shape[-1]], device=device))


def _lambda_max(A: wps.BsrMatrix, Dinv: wps.BsrMatrix, iterations=30, seed=0) -> float:
    """Largest eigenvalue of D^-1 A by power iteration in the A-norm, on A's device (setup only:
    3 ``bsr_mv`` an iteration; on the host these were 20 s of the 580x290 setup on an H200 host)."""
    n, device, nd = A.nrow, A.device, A.block_shape[0]
    x = wp.array(np.random.default_rng(seed).standard_normal((n, nd)), dtype=VEC[nd], device=device)
    t, y, Ay = (wp.zeros_like(x) for _ in range(3))
    lam = 0.0
    for _ in range(iterations):
        wps.bsr_mv(A, x, t, alpha=1.0, beta=0.0)                     # t = A x
        wps.bsr_mv(Dinv, t, y, alpha=1.0, beta=0.0)                  # y = D^-1 A x
        wps.bsr_mv(A, y, Ay, alpha=1.0, beta=0.0)
        lam = _dot(x, Ay) / _dot(x, t)                     # Rayleigh quotient in the A inner product
        wp.copy(x, y)
        km.scale(x, 1.0 / np.sqrt(_dot(y, y)))
    return lam


class Level:
    """One grid: the constrained operator A (BSR), the block-Jacobi inverse Dinv (BSR, diagonal),
    lambda_max of D^-1 A, the prolongation P to it from the next coarser grid (set by the
    hierarchy) and work vectors."""

    def __init__(self, mesh, A: wps.BsrMatrix, fixed: np.ndarray, device, block=True, host=None):
        self.mesh, self.A, self.device = mesh, A, device
        self.fixed = fixed                                  # (n_nodes, nd) bool
        self.n = mesh.n_nodes
        nd = self.nd = A.block_shape[0]
        self._host = None if host is None else sp.csr_matrix(host)
        if block:        # the diagonal blocks from the device matrix where no host copy is at hand
            Dinv = block_diagonal_inverse(self._host, nd) if host is not None else np.linalg.inv(diagonal_blocks(A))
        else:                                               # the scalar diagonal (for comparison)
            Dinv = np.zeros((self.n, nd, nd))
            Dinv[:, np.arange(nd), np.arange(nd)] = (1.0 / self.host.diagonal()).reshape(-1, nd)
        self.Dinv = _diag_bsr(Dinv, device)
        self.lam_max = _lambda_max(A, self.Dinv)
        self.P = self.R = None                              # from the coarser level to this one
        z = lambda: wp.zeros(self.n, dtype=VEC[nd], device=device)
        self.b, self.x, self.r, self.d = z(), z(), z(), z()

    @property
    def host(self) -> sp.csr_matrix:
        """The operator on the host (copied from the device on first use: the coarsest grid's)."""
        if self._host is None:
            self._host = to_scipy(self.A)
        return self._host

    def residual(self, b, x, r):
        """r = b - A x."""
        wp.copy(r, b)
        wps.bsr_mv(self.A, x, r, alpha=-1.0, beta=1.0)


class Multigrid:
    """V-cycle preconditioner for the clamped stiffness of a plate (docs/multigrid.md).

    ``K`` the full-dof stiffness (host CSR, PlateFE.K) of ``mesh``; ``root_inplane`` the
    PlateFE support rule.  ``smoother`` "chebyshev" (degree ``steps``, on [lam_max / ratio,
    1.1 lam_max] of D^-1 A) or "jacobi" (``steps`` damped block-Jacobi sweeps, weight
    ``omega / lam_max``), the same before and after the coarse correction; D the nd x nd nodal
    blocks (``block=False``: the scalar diagonal, for comparison).  ``odd``: the grid ladder's
    rule for odd element counts (:func:`mesh_ladder`; "coarsen" takes the non-nested grids).
    A subclass with other dofs a node sets :attr:`nd` and its masks and prolongations
    (fe/multigrid_membrane.py)."""

    #: dofs a node (the nodal blocks nd x nd, the vectors VEC[nd])
    nd = 6

    def fixed_mask(self, mesh, root_inplane):
        """(n_nodes, nd) bool: the held dofs of a grid."""
        return fixed_mask(mesh, root_inplane)

    def prolongation(self, coarse, fine):
        """(nd n_fine, nd n_coarse) host P from the grid ``coarse`` to ``fine``."""
        return prolongation(coarse, fine)

    def __init__(self, K, mesh, root_inplane="determinate", device="cpu", smoother="chebyshev", steps=2,
                 ratio=10.0, omega=1.0, coarsest_nodes=50, cycle="V", block=True, odd="stop"):
        self.device, self.smoother, self.steps = device, smoother, steps
        self.ratio, self.omega, self.block = ratio, omega, block
        self.gamma = 2 if cycle == "W" else 1
        self.meshes = meshes = mesh_ladder(mesh, coarsest_nodes, odd)
        #: per grid its (n_nodes, nd) fixed mask; per coarse grid the prolongation P to the next finer
        #: grid and R = P^T (device BSR), kept while the operators are rebuilt (:meth:`set_operator`)
        self.fixed = [self.fixed_mask(m, root_inplane) for m in meshes]
        self.P, self.R = [], []
        for k, coarse in enumerate(meshes[1:]):
            keep_f = sp.diags((~self.fixed[k].ravel()).astype(float))
            keep_c = sp.diags((~self.fixed[k + 1].ravel()).astype(float))
            P = to_bsr(keep_f @ self.prolongation(coarse, meshes[k]) @ keep_c, device, self.nd)
            self.P.append(P)
            self.R.append(wps.bsr_transposed(P))
        self.levels = []
        if K is not None:
            self.set_operator(to_bsr(constrained(K, self.fixed[0].ravel()), device, self.nd))

    def __copy__(self):
        """A shallow copy (the grids and prolongations shared) without the captured cycle: a graph
        records the device addresses of its own levels' arrays, so a copy captures its own."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._graph = None
        new.__dict__.pop("_graph_out", None)
        return new

    def set_operator(self, A: wps.BsrMatrix, host: sp.spmatrix = None):
        """(Re)build the levels for the fine constrained operator ``A`` (device BSR; ``host`` its
        host CSR if at hand): the Galerkin coarse operators with the kept prolongations, the
        block-Jacobi inverses, lambda_max and the coarsest inverse."""
        device, block, nd = self.device, self.block, self.nd
        self._graph = None                                  # the captured cycle belongs to the operators
        self.levels = [Level(self.meshes[0], A, self.fixed[0], device, block, host=host)]
        for k, coarse in enumerate(self.meshes[1:]):
            fine = self.levels[-1]
            P, R, cfix = self.P[k], self.R[k], self.fixed[k + 1]
            Ac = wps.bsr_mm(R, wps.bsr_mm(fine.A, P))                    # Galerkin product on the device
            ident = np.zeros((coarse.n_nodes, nd, nd))
            ident[:, np.arange(nd), np.arange(nd)] = cfix
            Ac = wps.bsr_axpy(_diag_bsr(ident, device), Ac)               # 1 on the fixed diagonal
            fine.P, fine.R = P, R
            self.levels.append(Level(coarse, Ac, cfix, device, block))
        last = self.levels[-1]
        self._coarse_dense = nd * last.n <= 1800
        if self._coarse_dense:
            Cinv = np.linalg.inv(last.host.toarray())
            Cinv = 0.5 * (Cinv + Cinv.T)
            blocks = Cinv.reshape(last.n, nd, last.n, nd).transpose(0, 2, 1, 3).reshape(-1, nd, nd)
            rows, cols = np.divmod(np.arange(last.n * last.n), last.n)
            self.Cinv = wps.bsr_from_triplets(last.n, last.n, wp.array(rows.astype(np.int32), device=device),
                                              wp.array(cols.astype(np.int32), device=device),
                                              wp.array(np.ascontiguousarray(blocks), dtype=MAT[nd], device=device),
                                              prune_numerical_zeros=False)
        else:
            self.Cinv = linalg.factorize(last.host.tocsc())
        return self

    def solve(self, f: np.ndarray, rtol=1e-8, maxiter=1000):
        """K_ff u = f[free] by MG-PCG from u = 0, for a host full-dof load f (its fixed entries
        are dropped).  Returns (u full-dof, zero at the fixed dofs; iterations)."""
        L = self.levels[0]
        g = np.where(L.fixed.ravel(), 0.0, np.asarray(f, dtype=float))
        b = wp.array(g.reshape(-1, self.nd), dtype=VEC[self.nd], device=self.device)
        x = wp.zeros_like(b)
        its, _ = pcg(L.A, b, x, self, rtol, maxiter)
        return x.numpy().ravel(), its

    def linear_operator(self):
        """The cycle as a warp.optim.linear LinearOperator (for ``warp.optim.linear.cg(A, b, x,
        M=...)`` on the nodal vector arrays (VEC[nd]), A = ``self.levels[0].A``): z = alpha M^-1 x + beta y.  Not
        graph-capturable when the coarsest solve is the host one."""
        from warp.optim.linear import LinearOperator
        L = self.levels[0]
        tmp = wp.zeros(L.n, dtype=VEC[self.nd], device=self.device)

        def matvec(x, y, z, alpha, beta):
            self.apply(x, tmp)
            km.lincomb(tmp, y, z, alpha, beta)

        return LinearOperator(L.A.shape, L.A.dtype, self.device, matvec)

    @property
    def grids(self):
        return [(m.nx, m.ny) for m in self.meshes]

    # ------------------------------------------------------------------ the cycle
    def smooth(self, L: Level, b, x):
        """``steps`` sweeps of the smoother on A x = b from the current x (in place)."""
        if self.smoother == "jacobi":
            w = self.omega / L.lam_max
            for _ in range(self.steps):
                L.residual(b, x, L.r)
                wps.bsr_mv(L.Dinv, L.r, x, alpha=w, beta=1.0)
            return
        hi, lo = 1.1 * L.lam_max, L.lam_max / self.ratio
        theta, delta = 0.5 * (hi + lo), 0.5 * (hi - lo)
        sigma = theta / delta
        rho = 1.0 / sigma
        L.residual(b, x, L.r)
        wps.bsr_mv(L.Dinv, L.r, L.d, alpha=1.0 / theta, beta=0.0)
        for k in range(self.steps):
            km.axpy(L.d, x, 1.0)
            if k == self.steps - 1:
                break
            L.residual(b, x, L.r)
            rho_new = 1.0 / (2.0 * sigma - rho)
            wps.bsr_mv(L.Dinv, L.r, L.d, alpha=2.0 * rho_new / delta, beta=rho_new * rho)
            rho = rho_new

    def cycle(self, level: int, b, x):
        """x = V-cycle(b) on ``level`` from x = 0 (W-cycle with cycle="W")."""
        L = self.levels[level]
        if level == len(self.levels) - 1:
            if self._coarse_dense:
                wps.bsr_mv(self.Cinv, b, x, alpha=1.0, beta=0.0)
            else:
                x.assign(self.Cinv.solve(b.numpy().ravel()).reshape(-1, self.nd))
            return
        C = self.levels[level + 1]
        x.zero_()
        self.smooth(L, b, x)
        for _ in range(self.gamma):                 # V: one coarse correction, W: two
            L.residual(b, x, L.r)
            wps.bsr_mv(L.R, L.r, C.b, alpha=1.0, beta=0.0)
            self.cycle(level + 1, C.b, C.x)
            wps.bsr_mv(L.P, C.x, x, alpha=1.0, beta=1.0)
        self.smooth(L, b, x)

    def apply(self, r, z):
        """z = M^-1 r: one cycle on the finest grid (r, z nodal vector arrays, VEC[nd], of its nodes).  On CUDA with the
        dense coarsest inverse the cycle is one CUDA graph (captured on first use, replayed between
        a copy in and a copy out): its ~10 launches a level cost the Python launch overhead once."""
        L = self.levels[0]
        wp.copy(L.b, r)
        # inside someone else's capture (warp.optim.linear.cg's graph) the launches join that graph
        graph = None if wp.get_device(self.device).is_capturing else self._cycle_graph()
        if graph is None:
            self.cycle(0, L.b, z)
            return
        wp.capture_launch(graph)
        wp.copy(z, self._graph_out)

    def _cycle_graph(self):
        """The captured cycle from ``levels[0].b`` into ``_graph_out`` (None where it does not apply:
        not CUDA, a host coarsest solve, or a capture that failed, remembered as False)."""
        g = getattr(self, "_graph", None)
        if g is not None:
            return g or None
        if not (GRAPHS and wp.get_device(self.device).is_cuda and self._coarse_dense):
            self._graph = False
            return None
        L = self.levels[0]
        self._graph_out = wp.zeros_like(L.b)
        self.cycle(0, L.b, self._graph_out)               # loads the kernels' modules before the capture
        try:
            with wp.ScopedCapture(self.device, force_module_load=False) as cap:
                self.cycle(0, L.b, self._graph_out)
            self._graph = cap.graph
        except Exception as err:                           # e.g. an operation that cannot be captured
            import warnings
            warnings.warn(f"multigrid cycle not captured as a CUDA graph ({err}); plain launches")
            self._graph = False
        return self._graph or None


def plate_ineligible(fe, coarsest_nodes, odd) -> str | None:
    """Why a plate (PlateFE) has no multigrid hierarchy of this coarsest size and odd rule (a mesh with
    no coarser grid, supports off the root rule), or None where it has one."""
    if len(mesh_ladder(fe.mesh, coarsest_nodes, odd)) < 2:
        return (f"the {fe.mesh.nx} x {fe.mesh.ny} mesh has no coarser grid (the ladder coarsens down to "
                f"{coarsest_nodes} nodes)")
    if not np.array_equal(free_dofs(fe.mesh, fe.root_inplane), fe.free):
        return "its supports are not the multigrid's root rule"
    return None


def plate_hierarchy(fe, coarsest_nodes, odd, cls=None) -> "Multigrid":
    """The grid ladder and prolongations of a PlateFE's mesh and supports on its device (no operator
    set), built once per (fe, coarsest_nodes, odd, class: Multigrid or a subclass) and shared:
    ``copy.copy`` it and ``set_operator``."""
    cls = Multigrid if cls is None else cls
    cache = fe.__dict__.setdefault("_mg_hierarchies", {})
    key = (int(coarsest_nodes), odd, cls)
    if key not in cache:
        cache[key] = cls(None, fe.mesh, fe.root_inplane, fe.device, coarsest_nodes=coarsest_nodes, odd=odd)
    return cache[key]


class BlockJacobi:
    """The comparison preconditioner: z = D^-1 r with the 6 x 6 nodal blocks (``scalar``: the
    diagonal only)."""

    def __init__(self, K, mesh, root_inplane="determinate", device="cpu", scalar=False):
        A = constrained(K, fixed_mask(mesh, root_inplane).ravel())
        self.A = to_bsr(A, device)
        if scalar:
            d = 1.0 / A.diagonal()
            Dinv = np.zeros((mesh.n_nodes, 6, 6))
            Dinv[:, np.arange(6), np.arange(6)] = d.reshape(-1, 6)
        else:
            Dinv = block_diagonal_inverse(A)
        self.Dinv = _diag_bsr(Dinv, device)

    def apply(self, r, z):
        wps.bsr_mv(self.Dinv, r, z, alpha=1.0, beta=0.0)


def pcg(A: wps.BsrMatrix, b, x, M, rtol=1e-8, maxiter=10000):
    """Preconditioned CG on A x = b (nodal vec6d or vec2d arrays; x the start, overwritten) with ``M.apply(r, z)``;
    A a constrained operator (identity rows at the fixed dofs): b must be zero there, else x
    takes b's fixed entries (the free part is still the K_ff solution);
    stops at ||b - A x||_2 <= rtol ||b||_2 (the recursive residual).  Returns (iterations,
    relative residual)."""
    dev = b.device
    r, z, p, q = (wp.zeros_like(b) for _ in range(4))
    wp.copy(r, b)
    wps.bsr_mv(A, x, r, alpha=-1.0, beta=1.0)
    bnorm = np.sqrt(float(wp.utils.array_inner(b, b)))
    if bnorm == 0.0:
        x.zero_()
        return 0, 0.0
    M.apply(r, z)
    wp.copy(p, z)
    rz = float(wp.utils.array_inner(r, z))
    for it in range(1, maxiter + 1):
        wps.bsr_mv(A, p, q, alpha=1.0, beta=0.0)
        alpha = rz / float(wp.utils.array_inner(p, q))
        km.axpy(p, x, alpha)
        km.axpy(q, r, -alpha)
        res = np.sqrt(float(wp.utils.array_inner(r, r))) / bnorm
        if res <= rtol:
            return it, res
        M.apply(r, z)
        rz_new = float(wp.utils.array_inner(r, z))
        km.xpby(z, p, rz_new / rz)
        rz = rz_new
    return maxiter, res


def _dot(a, b) -> float:
    return float(wp.utils.array_inner(a, b))


def gmres(A: wps.BsrMatrix, b, x, M, rtol=1e-10, restart=30, maxiter=1000):
    """Right-preconditioned GMRES(restart) on A x = b (vec6d arrays, x the start, overwritten) for a
    nonsymmetric A, with ``M.apply(r, z)`` (any fixed preconditioner; the preconditioned directions
    are kept, as in flexible GMRES, so the update needs no further cycle).  Arnoldi by classical
    Gram-Schmidt twice (CGS2: as stable as modified Gram-Schmidt, and each pass one batched reduction
    over the basis instead of j + 1 synchronised dot products), Givens rotations of the small
    Hessenberg matrix on the host.  Stops when
    the recursive residual |g_k| <= rtol ||b||_2 (as :func:`pcg`; a restart starts from the true
    residual).  Returns (iterations, true relative residual)."""
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        x.zero_()
        return 0, 0.0
    m = int(restart)
    n = b.shape[0]
    Vb = wp.zeros((m + 1, n), dtype=vec6d, device=b.device)       # the Krylov basis as rows of one array
    V = [Vb[i] for i in range(m + 1)]
    Z = [wp.zeros_like(b) for _ in range(m)]
    r = wp.zeros_like(b)
    parts = tuple(wp.zeros((m + 1, c), dtype=wp.float64, device=b.device) for c in km.dot_parts(n))
    hd = wp.zeros(m + 1, dtype=wp.float64, device=b.device)
    its = 0
    while True:
        wp.copy(r, b)
        wps.bsr_mv(A, x, r, alpha=-1.0, beta=1.0)
        beta = np.sqrt(_dot(r, r))
        if beta <= rtol * bnorm or its >= maxiter:
            return its, beta / bnorm
        km.lincomb(r, r, V[0], 1.0 / beta, 0.0)
        H = np.zeros((m + 1, m))
        cs, sn = np.zeros(m), np.zeros(m)
        g = np.zeros(m + 1)
        g[0] = beta
        k = 0
        for j in range(m):
            M.apply(V[j], Z[j])
            w = V[j + 1]
            wps.bsr_mv(A, Z[j], w, alpha=1.0, beta=0.0)
            for _ in range(2):           # classical Gram-Schmidt twice: one batched reduction a pass
                h = km.row_dots(Vb, j + 1, w, parts)
                hd.assign(np.concatenate([h, np.zeros(m + 1 - h.size)]))
                km.subtract_rows(Vb, hd, j + 1, w)
                H[:j + 1, j] += h
            hn = np.sqrt(_dot(w, w))
            H[j + 1, j] = hn
            if hn > 0.0:
                km.lincomb(w, w, w, 1.0 / hn, 0.0)
            for i in range(j):                                  # the previous rotations on column j
                H[i, j], H[i + 1, j] = cs[i] * H[i, j] + sn[i] * H[i + 1, j], -sn[i] * H[i, j] + cs[i] * H[i + 1, j]
            den = np.hypot(H[j, j], H[j + 1, j])
            cs[j], sn[j] = H[j, j] / den, H[j + 1, j] / den
            H[j, j], H[j + 1, j] = den, 0.0
            g[j], g[j + 1] = cs[j] * g[j], -sn[j] * g[j]
            k, its = j + 1, its + 1
            if abs(g[j + 1]) <= rtol * bnorm or its >= maxiter or hn == 0.0:
                break
        y = np.linalg.solve(np.triu(H[:k, :k]), g[:k]) if k else np.zeros(0)
        for i in range(k):
            km.axpy(Z[i], x, y[i])
        if k and (abs(g[k]) <= rtol * bnorm or its >= maxiter):    # converged (recursively): the true residual
            wp.copy(r, b)
            wps.bsr_mv(A, x, r, alpha=-1.0, beta=1.0)
            return its, np.sqrt(_dot(r, r)) / bnorm
