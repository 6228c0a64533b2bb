"""The membrane multigrid: the V-cycle of fe/multigrid.py on the plate's in-plane dofs (u, v) alone,
2 x 2 nodal blocks (docs/multigrid.md, "The membrane solves").

The geometric stiffening solves K_mm u_m = F_m (the bending dofs held) once per unit load at the
setup and once per coupled pass for the thermal prestress (structure/stiffening.py).  In the plate's
6 x 6 nodal layout (blockdiag(I, K_mm)) four of a block's 36 entries are the membrane's and every
vector carries four held zeros a node, so a cycle there reads about nine times the matrix data and
three times the vector data it needs: on the H200 at 580x290 a membrane MG-PCG iteration took about
3 ms, as long as one of the bending tangent's.  Here the operator is K_mm itself on the same element
pattern: each 2 x 2 block is the (u, v) x (u, v) part of the plate's constrained 6 x 6 block
(kernels/multigrid.membrane_blocks, on the device), the fixed membrane dofs held by the identity
trick as in the plate's, and the prolongation is the bilinear interpolation of (u, v)
(fe/prolongation.membrane_prolongation; exact for the nested grids, the membrane element being
bilinear).  Grids, smoother, Galerkin coarse operators, the coarsest dense inverse, the CUDA graph of
the cycle and :func:`~thermoflex_warp.fe.multigrid.pcg` are the plate multigrid's.

A laminate with B != 0 couples u, v to the bending dofs; holding those, as the host's K_mm does,
leaves exactly this 2 x 2 block.
"""
import numpy as np
import warp as wp
import warp.sparse as wps

from . import multigrid as mg
from ..kernels import multigrid as km


class MembraneMultigrid(mg.Multigrid):
    """The :class:`~thermoflex_warp.fe.multigrid.Multigrid` of the (u, v) dofs: 2 x 2 blocks, vec2d
    vectors, node-major numbering 2 node + (0 u, 1 v)."""

    nd = 2

    def fixed_mask(self, mesh, root_inplane):
        return np.ascontiguousarray(mg.fixed_mask(mesh, root_inplane)[:, 4:6])

    def prolongation(self, coarse, fine):
        return mg.membrane_prolongation(coarse, fine)


def membrane_operator(K6: wps.BsrMatrix) -> wps.BsrMatrix:
    """The 2 x 2 BSR matrix of the (u, v) sub-blocks of a 6 x 6 BSR matrix, on its pattern and device."""
    nnz = int(K6.nnz_sync()) if hasattr(K6, "nnz_sync") else K6.nnz
    off = K6.offsets.numpy()[:K6.nrow + 1]
    rows = np.repeat(np.arange(K6.nrow, dtype=np.int32), np.diff(off))
    dev = K6.device
    vals = wp.zeros(nnz, dtype=km.mat22d, device=dev)
    km.membrane_blocks(K6.values[:nnz], vals)
    return wps.bsr_from_triplets(K6.nrow, K6.ncol, wp.array(rows, dtype=wp.int32, device=dev),
                                 wp.clone(K6.columns[:nnz]), vals, prune_numerical_zeros=False)


def membrane_dofs(full_dofs) -> np.ndarray:
    """The membrane multigrid's numbering 2 node + (d - 4) of full plate dofs 6 node + d (d = 4, 5)."""
    full_dofs = np.asarray(full_dofs)
    node, d = np.divmod(full_dofs, 6)
    if np.any(d < 4):
        raise ValueError("membrane_dofs takes the u, v dofs (6 node + 4, 6 node + 5) only")
    return 2 * node + (d - 4)
