"""The geometric stiffness kept as its membrane stress resultants on the device (issue 18 item 4).

Kg(N) is linear in the membrane resultants N = (Nx, Ny, Nxy) [N/m] (kernels/plate.py), and every Kg of
the full model is of element-constant resultants: the inertial prestress is ``sum_k c_k N_k`` over
the twelve unit loads of the frame motion (structure/stiffening.PlateStiffening), the thermal one the
membrane solution of the thermal load.  So a sum of geometric stiffnesses is the geometric stiffness of
the summed resultants, ``Kg(N_1) + Kg(N_2) = Kg(N_1 + N_2)``, and a product ``Kg q`` needs one
element kernel, one gather into a warp.sparse BSR matrix and one ``bsr_mv`` on the plate's device.

With ``[solver] linear_solver = "krylov"`` (the full model of plates clamped to the hub) the
structure hands :class:`ResultantKg` objects to the stepper instead of host SciPy matrices: the
Newton's per-iteration sum ``Kg_inertial + Kg_T`` (a host ``csr_plus_csr`` of two 1e6-dof matrices)
becomes a sum of (n_elements, 3) arrays, ``Kg @ q`` a device product, and the thermal prestress of a
pass is never copied to the host.  Where a host matrix is asked for (``+`` with a SciPy matrix, the
direct factorisation, the stability analysis) :meth:`ResultantKg.tocsr` assembles the free-dof CSR,
entry for entry what ``PlateFE.geometric_stiffness(N, element_constant=True, free=True)`` gives.

Each plate keeps one device BSR buffer (:class:`PlateKg`), refilled by whichever ResultantKg used it
last (the 580x290 plate's Kg is 435 MB of BSR values: one at a time).
"""
import weakref

import numpy as np
import scipy.sparse as sp
import warp as wp
import warp.sparse as wps

from ..fe.device_matrices import FreeMap
from ..kernels import multigrid as km
from ..kernels import plate as kp


class PlateKg:
    """One plate's device geometric stiffness: the element units, the BSR layout of its pattern
    (FixedPattern.block_gather) and one BSR buffer with the resultants it holds."""

    def __init__(self, fe):
        self.fe = fe
        self.device = fe.device
        self.ne = fe.n_elements
        self.free = np.asarray(fe.free)
        self.n = fe.n
        self._gather = fe.pattern.block_gather(6)
        self._bsr = None
        self._owner = None                  # weak reference to the ResultantKg whose Kg is in _bsr
        self._x = wp.zeros(fe.mesh.n_nodes, dtype=km.vec6d, device=self.device)
        self._y = wp.zeros_like(self._x)
        self._map = FreeMap(self.free, fe.mesh.n_nodes, self.device)

    def zeros(self) -> wp.array:
        return wp.zeros((self.ne, 1, 3), dtype=wp.float64, device=self.device)

    def resultants(self, N) -> wp.array:
        """Element-constant resultants as a device (ne, 1, 3) array of their own: N host (ne, 3) or
        (ne, k, 3), or device (ne, k, 3) (its first point's values, as membrane_resultants gives them)."""
        if isinstance(N, wp.array):
            return kp.resultant_lincomb(N, N, 1.0, 0.0, self.zeros(), self.device)
        N = np.asarray(N, dtype=np.float64)
        N = N[:, None, :] if N.ndim == 2 else N[:, :1, :]
        return wp.array(np.ascontiguousarray(N), dtype=wp.float64, device=self.device)

    def _element_blocks(self, N):
        fe = self.fe
        if fe._G is None:
            fe._G = kp.geometric_units(fe.qp, fe.qw, fe.props, self.device)
        kp.launch_geometric_constant(N, fe._G, fe._Kg, self.device)
        return fe._Kg

    def bsr(self, owner, N) -> wps.BsrMatrix:
        """The full-dof Kg(N) as the plate's device BSR buffer (6 x 6 nodal blocks; refilled unless
        ``owner``'s resultants are already in it)."""
        if self._owner is None or self._owner() is not owner:
            self._bsr = self._gather.matrix(self._element_blocks(N), out=self._bsr)
            self._owner = weakref.ref(owner)
        return self._bsr

    def matvec(self, owner, N, q) -> np.ndarray:
        """Kg(N) q for the plate's free-dof vector q (host), on the device."""
        self._map.to_nodal(q, self._x)
        wps.bsr_mv(self.bsr(owner, N), self._x, self._y, alpha=1.0, beta=0.0)
        return self._map.from_nodal(self._y)

    def host(self, N) -> sp.csr_matrix:
        """The free-dof Kg(N) on the host (PlateFE.geometric_stiffness's)."""
        return self.fe.geometric_stiffness(N, element_constant=True, free=True).tocsr()


class ResultantKg:
    """The block-diagonal free-dof geometric stiffness of a structure's plates, held as each plate's
    element-constant resultants (device (ne, 1, 3) arrays).  Supports ``+`` and ``-`` (with another
    ResultantKg: the resultants combine; with a SciPy matrix: the host CSR), ``@`` a host vector (on
    the device), ``tocsr``/``toarray`` and ``bsr(k)`` (plate k's device BSR, full dofs)."""

    __array_priority__ = 1000               # NumPy defers to the operators below

    def __init__(self, plates, N, offsets):
        self.plates, self.N = list(plates), list(N)
        self.offsets = np.asarray(offsets, dtype=int)
        n = int(self.offsets[-1])
        self.shape = (n, n)

    def _combine(self, other, beta):
        if other.plates is not self.plates and any(a is not b for a, b in zip(self.plates, other.plates)):
            raise ValueError("geometric stiffnesses of different structures")
        N = [kp.resultant_lincomb(a, b, 1.0, beta, p.zeros(), p.device) for p, a, b in zip(self.plates, self.N, other.N)]
        return ResultantKg(self.plates, N, self.offsets)

    def __add__(self, other):
        if isinstance(other, ResultantKg):
            return self._combine(other, 1.0)
        if sp.issparse(other):
            return self.tocsr() + other
        return NotImplemented

    def __radd__(self, other):
        if sp.issparse(other):
            return other + self.tocsr()
        return NotImplemented

    def __sub__(self, other):
        if isinstance(other, ResultantKg):
            return self._combine(other, -1.0)
        if sp.issparse(other):
            return self.tocsr() - other
        return NotImplemented

    def __rsub__(self, other):
        if sp.issparse(other):
            return other - self.tocsr()
        return NotImplemented

    def __matmul__(self, q):
        q = np.asarray(q, dtype=float)
        if q.ndim != 1 or q.size != self.shape[1]:
            return NotImplemented
        o = self.offsets
        return np.concatenate([p.matvec(self, N, q[o[k]:o[k + 1]]) for k, (p, N) in enumerate(zip(self.plates, self.N))])

    def bsr(self, k) -> wps.BsrMatrix:
        """Plate k's full-dof Kg as a device BSR matrix: the plate's shared buffer, valid until another
        ResultantKg of that plate is used (copy it to keep it; the tangent's combination reads it at once)."""
        return self.plates[k].bsr(self, self.N[k])

    @property
    def T(self):
        return self                          # Kg is symmetric

    def tocsr(self) -> sp.csr_matrix:
        blocks = [p.host(N) for p, N in zip(self.plates, self.N)]
        return blocks[0] if len(blocks) == 1 else sp.block_diag(blocks, format="csr")

    def tocsc(self):
        return self.tocsr().tocsc()

    def toarray(self):
        return self.tocsr().toarray()
