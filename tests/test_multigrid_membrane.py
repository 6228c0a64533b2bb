"""The membrane multigrid (fe/multigrid_membrane.py; docs/multigrid.md, "The membrane solves"): the
plate multigrid's V-cycle on the (u, v) dofs alone, 2 x 2 nodal blocks.

References: the bilinear membrane element's spaces are nested under halving, so the Galerkin product
P^T K_mm P with the bilinear prolongation is the coarse grid's own K_mm (to round-off: the element
integrals are exact); the 2 x 2 operator is the (u, v) part of the plate's constrained stiffness,
entry for entry; the solves equal SuperLU's to the CG bound ||du|| <= kappa_2 rtol ||u||; and the
iteration counts do not grow with the mesh (the check that it is multigrid)."""
import numpy as np
import pytest
import warp as wp

from thermoflex_warp.fe import multigrid as mg
from thermoflex_warp.fe.device_matrices import PlateOperators
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.multigrid_membrane import MembraneMultigrid, membrane_dofs, membrane_operator

from test_multigrid import fe_of


def _uv(n_nodes):
    """The plate's full dofs of (u, v), node-major: the membrane multigrid's order."""
    return (6 * np.arange(n_nodes)[:, None] + np.array([4, 5])).ravel()


def _K_mm(fe):
    """K_mm (host) in the membrane numbering, constrained by the identity trick at the fixed u, v."""
    uv = _uv(fe.mesh.n_nodes)
    fixed = mg.fixed_mask(fe.mesh, fe.root_inplane)[:, 4:6].ravel()
    return mg.constrained(fe.K[uv][:, uv], fixed)


def test_membrane_prolongation_is_the_plate_ones_uv_part():
    """The bilinear (u, v) prolongation is the (u, v) rows and columns of the plate's prolongation, for
    the halved grid and for a non-nested one (the odd-count coarsening)."""
    for fine in (PlateMesh(2.0, 1.0, 8, 4), PlateMesh(2.0, 1.0, 9, 5)):
        coarse = mg.coarsened(fine)
        P6 = mg.prolongation(coarse, fine)
        Pm = mg.membrane_prolongation(coarse, fine)
        ref = P6[_uv(fine.n_nodes)][:, _uv(coarse.n_nodes)]
        assert Pm.shape == ref.shape and abs(Pm - ref).max() == 0.0
        assert np.array_equal(membrane_dofs(_uv(fine.n_nodes)), np.arange(2 * fine.n_nodes))
    with pytest.raises(ValueError, match="u, v dofs"):
        membrane_dofs([6 * 3 + 1])


@pytest.mark.parametrize("support", ["determinate", "sliding", "clamped"])
def test_membrane_galerkin_product_is_the_coarse_K_mm(support):
    """Nested spaces: Pm^T K_mm(fine) Pm = K_mm(coarse) to round-off (1e-13 of its largest entry)."""
    fine, coarse = fe_of(8, 4, support=support), fe_of(4, 2, support=support)
    uf, uc = _uv(fine.mesh.n_nodes), _uv(coarse.mesh.n_nodes)
    Pm = mg.membrane_prolongation(coarse.mesh)
    ref = coarse.K[uc][:, uc]
    assert abs(Pm.T @ fine.K[uf][:, uf] @ Pm - ref).max() <= 1e-13 * abs(ref).max()


def _hierarchy(fe, device, coarsest=20, odd="coarsen"):
    held = mg.fixed_mask(fe.mesh, fe.root_inplane)
    held[:, :4] = True
    with wp.ScopedDevice(device):
        K6 = PlateOperators(fe, held).combine(np.zeros((6, 6)), 1.0)
        A = membrane_operator(K6)
        M = MembraneMultigrid(None, fe.mesh, fe.root_inplane, device, coarsest_nodes=coarsest, odd=odd)
        return A, M.set_operator(A)


def test_membrane_operator_and_coarse_levels(device):
    """The device 2 x 2 operator is the host constrained K_mm entry for entry (the (u, v) sub-blocks of
    the plate's constrained blocks are copies), and the coarse levels are the coarse grids' own K_mm."""
    fe = fe_of(16, 8, device)
    A, M = _hierarchy(fe, device, odd="stop")
    assert A.block_shape == (2, 2) and M.grids == [(16, 8), (8, 4), (4, 2)]
    ref = _K_mm(fe)
    assert abs(mg.to_scipy(A) - ref).max() == 0.0
    for L, (nx, ny) in zip(M.levels[1:], M.grids[1:]):
        own = _K_mm(fe_of(nx, ny))
        assert abs(mg.to_scipy(L.A) - own).max() <= 1e-12 * abs(own).max()


def _pcg(fe, device, rtol=1e-10):
    """MG-PCG on K_mm u = f for a tensile and a shear tip load; (iterations, error bound check)."""
    A, M = _hierarchy(fe, device)
    n = fe.mesh.n_nodes
    f = np.zeros((n, 2))
    tip = fe.mesh.root_nodes + fe.mesh.nx
    f[tip, 0], f[tip, 1] = 1.0, 0.5
    f[mg.fixed_mask(fe.mesh, fe.root_inplane)[:, 4:6]] = 0.0
    b = wp.array(f, dtype=mg.VEC[2], device=device)
    x = wp.zeros_like(b)
    its, res = mg.pcg(A, b, x, M, rtol=rtol, maxiter=500)
    assert res <= rtol
    return its, x.numpy().ravel(), f.ravel()


def test_membrane_solve_equals_superlu(device):
    """The MG-PCG solution is SuperLU's to the CG bound: ||r|| <= rtol ||b|| gives ||du||_2 <=
    kappa_2(K_mm) rtol ||u||_2 (kappa_2 from the dense eigenvalues; 10 times allowed for round-off),
    on the nested aluminium plate and on an odd mesh (non-nested coarsening)."""
    for nx, ny in ((16, 8), (18, 9)):
        fe = fe_of(nx, ny, device)
        rtol = 1e-10
        its, x, f = _pcg(fe, device, rtol)
        K = _K_mm(fe).toarray()
        ref = np.linalg.solve(K, f)
        ev = np.linalg.eigvalsh(K)
        assert its > 1 and np.linalg.norm(x - ref) <= 10 * ev[-1] / ev[0] * rtol * np.linalg.norm(ref)


def test_membrane_iterations_do_not_grow():
    """The check that it is multigrid: MG-PCG to 1e-10 takes about as many iterations at 16x8, 32x16 and
    64x32 (max / min <= 1.5, and few: <= 25), where the unpreconditioned problem's condition number
    grows as h^-2."""
    its = [_pcg(fe_of(nx, nx // 2), "cpu")[0] for nx in (16, 32, 64)]
    assert max(its) <= 1.5 * min(its) and max(its) <= 25, its
