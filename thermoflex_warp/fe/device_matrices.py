"""The structure-Krylov backend's matrices formed on the device (issue 18 item 4).

Every matrix that the structure's solves need is, plate by plate, a combination of three matrices
on one block layout (the plate's element pattern as 6 x 6 nodal blocks, FixedPattern.block_gather):
the scalar mass Ms, the stiffness K and the geometric stiffness Kg (structure/resultant_kg.py).
With dir(a) the direction of nodal dof a (w and its slopes: z; u: x; v: y; fe/mesh.DOF_DIRECTION)
and wP = C^T w the hub rate in plate axes (structure/bodies.py):

    M      = Ms o SAME,                 SAME[a, b] = [dir a = dir b]
    K_cf   = Ms o W[dir, dir],          W = skew(wP)^2          (the centrifugal stiffness)
    G      = Ms o 2 skew(wP)[dir, dir]                           (the Coriolis matrix, skew)
    D      = a_R M + b_R K                                       (Rayleigh damping)
    J      = c_M M + c_C (D + G) + c_K (K + K_cf + Kg)           (the step's tangent)

(o the entrywise product, the 6 x 6 coefficient matrix repeated over the blocks), so J is
``C o Ms + c_k K + c_g Kg`` with one 6 x 6 matrix C and two scalars, one kernel over the blocks
(kernels/multigrid.combine_blocks), constrained by the identity trick of fe/multigrid.py on the way.
Its symmetric part drops the skew G term.  Nothing is assembled on the host: the host path's sums
of SciPy matrices, their embedding into the nodal layout and the host copies of the block-Jacobi
inputs were the structure-Krylov setup's 8.5 s at 580x290 (H200, docs/performance-log.md).
"""
import numpy as np
import warp as wp
import warp.sparse as wps

from .mesh import DOF_DIRECTION
from ..kernels import blocks as kb
from ..kernels import multigrid as km
from ..rotations import skew, skew_square
from ..warp_setup import host_copy

#: the coarsest grid of a structural hierarchy: coarsen while a grid has more nodes (8x4 -> 4x2)
COARSEST_NODES = 20
#: odd element counts coarsen on non-nested grids (fe/multigrid.mesh_ladder): 580x290 -> 290x145 ->
#: 145x73 -> ... -> 5x3 (18 MG-PCG iterations, docs/multigrid.md) where the nested ladder stopped at
#: 290x145 (2.5e5 dofs for a host SuperLU once a cycle: the 580x290 bench row did not finish in 170 s)
ODD = "coarsen"

#: [dir a = dir b] over the six nodal dofs: the mass matrix's pairs of the scalar mass
SAME = (DOF_DIRECTION[:, None] == DOF_DIRECTION[None, :]).astype(float)


def flat_view(v: wp.array) -> wp.array:
    """The nodal vector v (vec6d, or the membrane multigrid's vec2d) as a float64 array of its dofs
    (a view, no copy)."""
    w = v.view(wp.float64)
    return w.reshape((w.size,))


class FreeMap:
    """A plate's free-dof <-> nodal maps on its device: a host free-dof vector crosses as its nf entries
    and a kernel scatters it into a nodal vector (vec6d; vec2d with nd = 2; zero elsewhere); a kernel gathers a nodal
    vector's free entries, which cross back.  No host full-length vector nor fancy indexing (which
    took ~10 ms a round trip at 1e6 dofs on the host).  ``nd``: dofs a node of the nodal vectors (6; 2
    for the membrane multigrid's vec2d, ``free`` then in its numbering, fe/multigrid_membrane.py)."""

    def __init__(self, free, n_nodes, device, nd=6):
        free = np.asarray(free)
        self.n_nodes, self.device, self.nf = int(n_nodes), device, free.size
        self.vec = {6: km.vec6d, 2: km.vec2d}[nd]
        self.free_d = wp.array(free.astype(np.int32), dtype=wp.int32, device=device)
        self._row = wp.zeros((1, free.size), dtype=wp.float64, device=device)

    def scatter(self, row, out) -> wp.array:
        """The device free-dof row ``row`` (1, nf) into the nodal vector ``out`` (zero elsewhere)."""
        out.zero_()
        wp.launch(kb.scatter_row_kernel, dim=self.nf, inputs=[row, 0, self.free_d, flat_view(out)],
                  device=self.device)
        return out

    def gather(self, y, j, out) -> wp.array:
        """The free entries of the device nodal vector y into row j of the device block ``out`` (., nf)."""
        wp.launch(kb.gather_row_kernel, dim=self.nf, inputs=[flat_view(y), self.free_d, j, out],
                  device=self.device)
        return out

    def to_nodal(self, x, out=None) -> wp.array:
        """The free-dof vector x (host) as a device nodal vector: into ``out`` if given, else a new one."""
        out = wp.zeros(self.n_nodes, dtype=self.vec, device=self.device) if out is None else out
        self._row.assign(np.ascontiguousarray(x, dtype=np.float64).reshape(1, -1))
        return self.scatter(self._row, out)

    def from_nodal(self, y) -> np.ndarray:
        """The free-dof entries (host) of the device nodal vector y."""
        return host_copy(self.gather(y, 0, self._row))[0]


def plate_ineligible(fe) -> str | None:
    """Why a plate (PlateFE) has no structural multigrid hierarchy -- so neither the multigrid-Krylov
    solves nor the rest of the device path apply to it -- or None where it has one."""
    from . import multigrid as mg
    return mg.plate_ineligible(fe, COARSEST_NODES, ODD)


def by_direction(X: np.ndarray) -> np.ndarray:
    """The 6 x 6 coefficients X[dir a, dir b] of a 3 x 3 matrix X over the directions."""
    return np.asarray(X, dtype=float)[np.ix_(DOF_DIRECTION, DOF_DIRECTION)]


class PlateOperators:
    """One plate's Ms and K as device BSR matrices of its block layout (assembled on the device and
    kept, PlateFE.constant_device) and its held dofs."""

    def __init__(self, fe, fixed):
        self.K, self.Ms = fe.constant_device()
        g = fe.pattern.block_gather(6)
        self.rows, self.cols = g._brows, g._bcols
        self.keep = wp.array((~np.asarray(fixed, dtype=bool)).astype(float).reshape(-1, 6), dtype=km.vec6d,
                             device=fe.device)

    def combine(self, cms, ck, kg=None, ckg=0.0) -> wps.BsrMatrix:
        """The constrained ``cms o Ms + ck K + ckg Kg`` (kg a device BSR of the same layout, or None)."""
        out = wps.bsr_copy(self.K, structure_only=True)
        km.combine_blocks(self.Ms.values, self.K.values, None if kg is None else kg.values, np.asarray(cms, float),
                          ck, ckg, self.rows, self.cols, self.keep, out.values)
        return out


def tangent_coefficients(C, w, cM, cC, cK, rayleigh):
    """(6 x 6 symmetric Ms coefficients, 6 x 6 skew Ms coefficients, K coefficient, Kg coefficient) of
    the tangent J above for a plate of axes C at the hub rate w (hub axes)."""
    aR, bR = rayleigh
    wP = np.asarray(C, dtype=float).T @ np.asarray(w, dtype=float)
    sym = (cM + cC * aR) * SAME + cK * by_direction(skew_square(wP))
    return sym, cC * by_direction(2.0 * skew(wP)), cC * bR + cK, cK
