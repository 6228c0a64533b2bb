"""The clamped modes by the multigrid LOBPCG on the Warp device (fe/eigen.py, issue 18 item 3).

Reference everywhere: PlateFE.clamped_modes with the direct solver (SuperLU shift-invert Lanczos,
ARPACK, on the bending and membrane blocks; LAPACK on blocks of at most 400 dofs), the same plate.
Tolerances: LOBPCG stops at a relative residual rho = 1e-9 (or 10x the round-off of K x), so its
Ritz values carry an error of order rho^2 cond and its vectors an angle of order rho / (relative
gap); the eigenvalues are asked to 1e-9 of the direct ones (that is ARPACK's and LAPACK's own
accuracy on these matrices: the dense solver's lowest value is 3e-10 off ARPACK's at 16x8), the
subspaces to principal angles of 1e-6, M-orthonormality to 1e-10 (round-off of the Cholesky-QR).
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.fe import eigen
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.plate import PlateFE
from thermoflex_warp.laminate import Section
from thermoflex_warp.model import build_model
from thermoflex_warp.solvers import make_solver

from conftest import requires_cuda

AL = NS(density=2700.0, youngs_modulus=68.9e9, poisson_ratio=0.33, expansion=23.6e-6, conductivity=167.0,
        conductivity_z=167.0, specific_heat=896.0, reference_temperature=293.15)
COUNT = 8
_CACHE = {}


def _plate(nx, ny, device="cpu", section=None, inplane="determinate"):
    sec = section if section is not None else Section.coerce(AL, 0.002)
    return PlateFE(PlateMesh(2.0, 1.0, nx, ny), NS(thickness=0.002, root_inplane=inplane), sec, device)


def _both(nx, ny, device="cpu", section=None, count=COUNT):
    key = (nx, ny, device, section is None, count)
    if key not in _CACHE:
        fe = _plate(nx, ny, device, section)
        f0, V0 = fe.clamped_modes(count)
        f1, V1 = fe.clamped_modes(count, solver="krylov")
        _CACHE[key] = (fe, f0, V0, f1, V1, fe.modes_info)
    return _CACHE[key]


def _check_against_direct(fe, f0, V0, f1, V1):
    lam0, lam1 = (2 * np.pi * f0) ** 2, (2 * np.pi * f1) ** 2
    np.testing.assert_allclose(lam1, lam0, rtol=1e-9)
    M = fe.reduce(fe.M)
    A, B = V0[fe.free], V1[fe.free]
    np.testing.assert_allclose(B.T @ (M @ B), np.eye(B.shape[1]), rtol=0, atol=1e-10)
    cos = np.linalg.svd(A.T @ (M @ B), compute_uv=False)          # both M-orthonormal
    assert np.sqrt(np.maximum(0.0, 1.0 - cos.min() ** 2)) <= 1e-6
    assert np.all(np.abs(V1[np.setdiff1d(np.arange(fe.n), fe.free)]) == 0.0)


@pytest.mark.parametrize("mesh", [(16, 8), (32, 16)])
def test_modes_equal_the_direct_solver(mesh):
    """aluminium plate (B = 0: bending and membrane blocks apart): eigenvalues, subspaces and M-orthonormality."""
    fe, f0, V0, f1, V1, info = _both(*mesh)
    assert fe.modes_fallback is None and info["levels"] >= 2
    assert set(info["blocks"]) == {"bending", "membrane"}
    assert all(b["converged"] for b in info["blocks"].values())
    _check_against_direct(fe, f0, V0, f1, V1)
    j = np.argmax(np.abs(V1), axis=0)
    assert np.all(V1[j, np.arange(V1.shape[1])] > 0)               # the sign rule


def test_outer_iterations_do_not_grow_over_the_ladder():
    """The multigrid preconditioner and the coarse-grid start make LOBPCG's outer iteration count
    mesh-independent: 32x16 within +-30 % of 16x8 (each block)."""
    a, b = _both(16, 8)[-1], _both(32, 16)[-1]
    for block in ("bending", "membrane"):
        na, nb = a["blocks"][block]["iterations"], b["blocks"][block]["iterations"]
        assert 0 < nb <= 1.3 * na and nb >= na / 1.3, (block, na, nb)


def test_laminate_with_coupling_takes_the_coupled_problem():
    """composite-array's stack has B != 0: one coupled eigenproblem, equal to the direct coupled solve."""
    case = load_case("composite-array")
    sec = case.section_of(0)
    assert sec.coupled
    fe = _plate(16, 8, section=sec)
    f0, V0 = fe.clamped_modes(6)
    f1, V1 = fe.clamped_modes(6, solver="krylov")
    assert set(fe.modes_info["blocks"]) == {"coupled"}
    _check_against_direct(fe, f0, V0, f1, V1)


def test_fallback_names_its_reason_and_is_the_direct_solve():
    """8x4 has no coarser grid above the eigensolver's coarsest size: the direct result, unchanged."""
    fe = _plate(8, 4)
    f0, V0 = fe.clamped_modes(6)
    f1, V1 = fe.clamped_modes(6, solver="krylov")
    assert "no coarser grid" in fe.modes_fallback
    assert np.array_equal(f0, f1) and np.array_equal(V0, V1)


def test_reduced_run_with_krylov_equals_direct():
    """aluminium-plate 16x8 reduced to 6 clamped modes, 4 coupled steps: "krylov" (LOBPCG modes, device
    CG thermal) against "direct".  Mode signs may differ, so the physical displacement Phi q is
    compared, within 10 x the Newton tolerance of its scale; attitude and rates likewise."""
    tol = 1e-8
    out = {}
    for ls in ("direct", "krylov"):
        case = load_case("aluminium-plate").override({"plate.0.mesh": [16, 8], "structure.modes": 6,
                                                      "solver.linear_solver": ls, "solver.tolerance": tol})
        m = build_model(case, device="cpu", kind="coupled")
        s = m.initial_state()
        sol = make_solver(m)
        for _ in range(4):
            s = sol.step(m, s, m.dt)
        body = m.structure.bodies[0]
        out[ls] = (body, s)
    (bd, sd), (bk, sk) = out["direct"], out["krylov"]
    assert bk.fe.modes_fallback is None
    np.testing.assert_allclose(bk.omega, bd.omega, rtol=1e-9)
    ud, uk = bd.expand(sd.q), bk.expand(sk.q)
    assert np.abs(uk - ud).max() <= 10 * tol * np.abs(ud).max()
    assert np.abs(sk.A - sd.A).max() <= 10 * tol
    assert np.abs(sk.w - sd.w).max() <= 10 * tol * max(np.abs(sd.w).max(), 1e-300) + 1e-15
    assert np.abs(sk.T - sd.T).max() <= 10 * tol * np.abs(sd.T).max()


@requires_cuda
def test_cuda_equals_cpu():
    """The same LOBPCG on cuda:0 and on the CPU: the eigenvalues to 1e-10, the subspaces to 1e-6."""
    fe, f0, V0, f1, V1, _ = _both(16, 8, "cpu")
    g = _plate(16, 8, "cuda:0")
    f2, V2 = g.clamped_modes(COUNT, solver="krylov")
    np.testing.assert_allclose(f2, f1, rtol=1e-10)
    _check_against_direct(fe, f1, V1, f2, V2)


def test_a_kept_hierarchy_gives_the_same_modes():
    """PlateEigen on a kept Multigrid ladder (set_operator on a copy, as structural_krylov.py does)
    equals the one that builds its own: the same operators, so the same iterates (to round-off)."""
    from thermoflex_warp.fe import multigrid as mg
    fe, _, _, f1, _, _ = _both(16, 8)
    ladder = mg.Multigrid(None, fe.mesh, fe.root_inplane, "cpu", coarsest_nodes=eigen.COARSEST_NODES)
    op = eigen.PlateEigen(fe, hierarchy=ladder)
    assert ladder.levels == [] and len(op.mg.levels) == 2
    b, _ = fe.free_groups()
    lam, _, info = eigen.lowest(op, fe.free[b], 4)
    lam_ref = (2 * np.pi * f1[:4]) ** 2          # the 4 lowest of the 16x8 plate are bending modes
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-10)


def test_device_blocks_give_the_host_blocks_modes(monkeypatch):
    """fe/blocks.py: the LOBPCG with its block vectors on the Warp device (the CUDA path, here forced on
    the CPU device; its K and M then formed on the device from the device-assembled K and Ms) takes
    the same iterations as with NumPy blocks and gives the same pairs: both stop at the same residual
    tolerance from the same start, and differ only in the round-off of their Gram sums and operators
    (eigenvalues to 1e-10, far below the 1e-9 both hold against the direct solver)."""
    from thermoflex_warp.fe import blocks
    fe, f0, V0, f1, V1, info1 = _both(16, 8)
    monkeypatch.setattr(blocks, "DEVICE_BLOCKS", "always")
    g = _plate(16, 8)
    f2, V2 = g.clamped_modes(COUNT, solver="krylov")
    assert {b["blocks"] for b in g.modes_info["blocks"].values()} == {"device"}
    assert {b["blocks"] for b in info1["blocks"].values()} == {"host"}
    assert g.modes_info["iterations"] == info1["iterations"]
    np.testing.assert_allclose(f2, f1, rtol=1e-10)
    _check_against_direct(fe, f0, V0, f2, V2)
