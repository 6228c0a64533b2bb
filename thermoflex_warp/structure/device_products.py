"""The full model's sparse products of a Newton iteration on the device (issue 18 item 4).

Every sparse matrix in the structural residual of the full model is a direction block of the plate's
scalar mass Ms or its stiffness K (structure/bodies.py): ``S_ij = mask_i Ms mask_j`` (mask_j the free
dofs of direction j: u for x, v for y, w and its slopes for z), ``M = sum_j S_jj``, D = a_R M + b_R K
(Rayleigh; the full model of clamped plates has no other damping matrix).  So the nine ``S_ij q`` of
B(q), the Coriolis force ``2 sum_ij skew(wP)_ij S_ij q'``, ``M a``, ``D q'`` and ``K q`` need only
the three products ``P_j(x) = Ms (mask_j x)`` (i's rows are then mask_i P_j) and ``K x``: one upload of
x, a kernel that splits it by direction, three ``bsr_mv`` with the plate's device Ms
(PlateFE.constant_device) and the copies back.  With ``[solver] linear_solver = "krylov"`` these
replace the host SciPy ``csr_matvec`` of a Newton iteration (~20 of them: 1.5 s a 580x290 step on an
H200 host, docs/performance-log.md).  The last few P(x) are kept, so that the products of one vector
(q' in the Coriolis force, the damping and B's sibling terms) are formed once, on the device.

B(q) and its consumers stay there too (DirectionalB, kernels/body_terms.py): B's (3, 3, nf) array is
two thirds zeros, its rows b = b0 + P(q) are formed by a kernel, and only what the Newton needs crosses
to the host: the centrifugal and Coriolis forces (nf), the rotation coupling (3, nf) and 3 x 3 moments.
On an H200 host these were ~260 ms of NumPy an iteration at 1e6 dofs (B, its consumers, P's copies).
"""
import numpy as np
import warp as wp
import warp.sparse as wps

from ..fe.device_matrices import FreeMap
from ..kernels import body_terms as kt
from ..kernels import multigrid as km
from ..warp_setup import host_copy

#: how many recent vectors' directional products a plate keeps (q, q', a of an iteration)
KEEP = 4
#: the stride of the sample that a kept-vector lookup compares before the whole vector
SAMPLE = 997


class _Kept:
    """A vector x's device copy (1, nf) and its three products P_j(x) (3, nf) (one of KEEP slots)."""

    def __init__(self, nf, device):
        self.host = None
        self.x = wp.zeros((1, nf), dtype=wp.float64, device=device)
        self.P = wp.zeros((3, nf), dtype=wp.float64, device=device)


class PlateProducts:
    """One plate's device Ms and K products on its free-dof vectors (host in, host out)."""

    def __init__(self, fe):
        self.K, self.Ms = fe.constant_device()
        self.free = np.asarray(fe.free)
        self.n, self.device = fe.n, fe.device
        dirs = fe.direction[self.free]
        #: (3, nf) 1 where a free dof has direction j (x: u, y: v, z: w and its slopes)
        self.masks = np.stack([(dirs == j).astype(float) for j in range(3)])
        nn, nf = fe.mesh.n_nodes, self.free.size
        self.nf = nf
        dev = self.device
        new = lambda: wp.zeros(nn, dtype=km.vec6d, device=dev)
        self._x, self._y = new(), new()
        self._parts = [new() for _ in range(3)]
        self._out = wp.zeros((3, nn), dtype=km.vec6d, device=dev)    # the three P_j, nodal
        # the free-dof <-> nodal maps on the device: a host vector crosses as its nf entries, no
        # host full-length copy nor fancy indexing (31 ms a product at 1e6 dofs on an H200 host)
        self._map = FreeMap(self.free, nn, dev)
        self._dirs = wp.array(dirs.astype(np.int32), dtype=wp.int32, device=dev)
        self._xf = wp.zeros((1, nf), dtype=wp.float64, device=dev)
        self._kept = []                      # [_Kept] most recent first
        self._spare = [_Kept(nf, dev) for _ in range(KEEP)]
        self._vec = wp.zeros((1, nf), dtype=wp.float64, device=dev)     # a device result of one row
        self._mat = wp.zeros((3, nf), dtype=wp.float64, device=dev)     # a device result of three rows
        self._partial = wp.zeros((nf + kt.CHUNK - 1) // kt.CHUNK, dtype=wp.mat33d, device=dev)
        self._G = wp.zeros(1, dtype=wp.mat33d, device=dev)
        #: (3, nf) the free dofs' moments int rho N, int rho x N, int rho y N (bodies.FlexiblePlate)
        self._mom = np.ascontiguousarray(np.asarray(fe.moments)[:, self.free], dtype=float)
        self._base = (None, None)            # (rP, device base(rP)): B0's nonzero rows, kept for the axes rP

    # ------------------------------------------------------------------ products
    def _upload(self, x, into):
        """x (host) into the device row ``into`` (1, nf) and, scattered, into the nodal vector _x."""
        into.assign(np.ascontiguousarray(x, dtype=np.float64).reshape(1, -1))
        self._map.scatter(into, self._x)

    def _find(self, x):
        """The kept slot of the vector x, or None.  A slot's sample (every SAMPLE-th entry) is compared
        first, so a slot of another vector costs ~nf / SAMPLE comparisons, and only a candidate the
        whole vector."""
        for k in self._kept:
            if (k.host.shape == x.shape and np.array_equal(k.host[::SAMPLE], x[::SAMPLE])
                    and np.array_equal(k.host, x)):
                return k
        return None

    def _product(self, x) -> _Kept:
        """x's kept slot (its device copy and P_j(x)), formed where x is not among the last KEEP vectors."""
        x = np.asarray(x, dtype=float)
        kept = self._find(x)
        if kept is not None:
            return kept
        slot = self._spare.pop() if self._spare else self._kept.pop()
        self._upload(x, slot.x)
        km.split_directions(self._x, *self._parts)
        for j in range(3):
            wps.bsr_mv(self.Ms, self._parts[j], self._out[j], alpha=1.0, beta=0.0)
            self._map.gather(self._out[j], j, slot.P)
        slot.host = x.copy()
        self._kept.insert(0, slot)
        return slot

    def device_vector(self, x):
        """x (1, nf) on the device: its kept copy, else uploaded into a scratch row (valid until the next call)."""
        x = np.asarray(x, dtype=float)
        kept = self._find(x)
        if kept is not None:
            return kept.x
        self._xf.assign(np.ascontiguousarray(x, dtype=np.float64).reshape(1, -1))
        return self._xf

    def directional(self, x) -> np.ndarray:
        """(3, nf): P_j = Ms (mask_j x) on the free rows, so that S_ij x = mask_i P_j (a host copy)."""
        return host_copy(self._product(x).P)

    def weighted(self, x, W) -> np.ndarray:
        """sum_ij W_ij S_ij x = sum_j W[d, j] P_j(x) on each free dof of direction d (nf,)."""
        kt.weighted(self._dirs, self._product(x).P, np.asarray(W, dtype=float), self._vec)
        return host_copy(self._vec)[0]

    def mass(self, x) -> np.ndarray:
        """M x = sum_j mask_j P_j(x)."""
        return self.weighted(x, np.eye(3))

    def stiffness(self, x) -> np.ndarray:
        """K x (free dofs)."""
        self._upload(x, self._xf)
        wps.bsr_mv(self.K, self._x, self._y, alpha=1.0, beta=0.0)
        return host_copy(self._map.gather(self._y, 0, self._xf))[0]

    # ------------------------------------------------------------------ B(q) and its consumers
    def base(self, rP):
        """(3, nf) device b0_j = int rho N (rho0_j): B0_ij = mask_i b0_j (the dof's direction i carries all
        of it), b0_j = rP_j int rho N + [j = 0] int rho x N + [j = 1] int rho y N."""
        rP = np.asarray(rP, dtype=float)
        key, b0 = self._base
        if key is None or not np.array_equal(key, rP):
            mom = self._mom
            h = mom[0][None, :] * rP[:, None]
            h[0] += mom[1]
            h[1] += mom[2]
            b0 = wp.array(h, dtype=wp.float64, device=self.device)
            self._base = (rP.copy(), b0)
        return b0

    def B(self, q, rP) -> "DirectionalB":
        """B_ij(q) = B0_ij + S_ij q = mask_i (b0_j + P_j(q)) in its compact form (rows on the device)."""
        b0 = self.base(rP)
        b = wp.empty((3, self.nf), dtype=wp.float64, device=self.device)
        return DirectionalB(self, kt.rows(b0, self._product(q).P, b), b0)

    def _moments(self, x, b) -> np.ndarray:
        kt.moments(self._dirs, self.device_vector(x), b, self._partial, self._G)
        return np.asarray(self._G.numpy()[0], dtype=float).copy()


class DirectionalB:
    """B_ij(q) = int rho N_i^T rho_P,j (structure/bodies.py) of a plate whose every free dof has one
    direction d (u: x, v: y, w and its slopes: z): B_ij[k] = [i = d(k)] b_j[k], so the (3, 3, nf) array
    is two thirds zeros and its three rows b_j (3, nf, on the device) hold it all.  Its consumers take
    the rows (kernels/body_terms.py):

        sum_ij W_ij B_ij = sum_j W[d, j] b_j              (the centrifugal force, W = skew(w_P)^2)
        sum_bc eps_abc B_cb = mask_c b_b - mask_b b_c     (a, b, c cyclic: the rotation coupling)
        G_ij = sum_k B_ij[k] x_k = (mask_i x) . b_j       (the gyroscopic moment, the second moment)

    the same sums as over the full array less its zero terms.  ``np.asarray`` gives the full array."""

    __slots__ = ("products", "b", "b0")

    def __init__(self, products, b, b0):
        self.products, self.b, self.b0 = products, b, b0

    def __array__(self, dtype=None, copy=None):
        out = self.products.masks[:, None, :] * self.b.numpy()[None, :, :]
        return out if dtype is None else out.astype(dtype)

    def weighted(self, W) -> np.ndarray:
        """sum_ij W_ij B_ij, shape (nf,)."""
        pr = self.products
        kt.weighted(pr._dirs, self.b, np.asarray(W, dtype=float), pr._vec)
        return host_copy(pr._vec)[0]

    def curl(self, C=None) -> np.ndarray:
        """(3, nf): row a = sum_bc eps_abc B_cb, turned by C (plate -> hub axes) where given."""
        pr = self.products
        kt.curl(pr._dirs, self.b, np.eye(3) if C is None else np.asarray(C, dtype=float), pr._mat)
        return host_copy(pr._mat)

    def moments(self, x) -> np.ndarray:
        """(3, 3): G_ij = sum_k B_ij[k] x_k."""
        return self.products._moments(x, self.b)

    def second_moment(self, q) -> np.ndarray:
        """P + P^T + Q of the second moment (bodies.FlexiblePlate.second_moment_P): with X = (mask q) b^T,
        X_ij = q . B_ij = P_ji + Q_ij and P = ((mask q) b0^T)^T."""
        pr = self.products
        return pr._moments(q, self.b0).T + pr._moments(q, self.b)


class DeviceMass:
    """The structure's M_ff as an operator (``@`` a host free-dof vector) of the plates' device
    products; symmetric."""

    def __init__(self, products, offsets):
        self.products, self.offsets = products, np.asarray(offsets, dtype=int)
        n = int(self.offsets[-1])
        self.shape = (n, n)

    def __matmul__(self, x):
        o = self.offsets
        return np.concatenate([p.mass(x[o[k]:o[k + 1]]) for k, p in enumerate(self.products)])

    @property
    def T(self):
        return self
