"""The many-right-hand-side multigrid (fe/multigrid_block.py, kernels/multivector.py).

References, column by column: the one-vector operations of fe/multigrid.py on the same hierarchy.
- bsr_mm against warp.sparse's bsr_mv: the same products of at most 9 blocks of 6 entries a row, summed
  in another order: entry by entry within 64 eps (|A| |x|).
- the block V-cycle against Multigrid.apply: the same linear operations with the same coefficients,
  so the columns agree to the round-off of a cycle, taken as 1e-11 of the column's largest entry
  (a cycle is a product of ~5 operators a level, each of norm O(1) against its result).
- block PCG against mg.pcg: each column stops at its own relative residual <= rtol (checked against
  the host matrix: ||b - A x|| <= 2 rtol ||b|| allows the recursive residual's drift), within one
  iteration of the one-vector CG; a zero column gives zero; columns of one right-hand side agree to
  1e-12 (the same operations; the host coarsest factor solves its columns together).
"""
import numpy as np
import pytest
import warp as wp

from thermoflex_warp.fe import multigrid as mg
from thermoflex_warp.fe import multigrid_block as mb
from thermoflex_warp.kernels import multivector as kv

from test_multigrid import fe_of

EPS = np.finfo(float).eps


def _columns(fe, k, seed=3):
    """k random loads (free dofs only), as a host (n, 6, k) array and a device (n, k) vec6d block."""
    free = ~mg.fixed_mask(fe.mesh, fe.root_inplane)
    rng = np.random.default_rng(seed)
    F = rng.standard_normal((fe.mesh.n_nodes, 6, k)) * free[:, :, None]
    return F


def _block(F, device):
    return wp.array(np.ascontiguousarray(F.transpose(0, 2, 1)), dtype=mg.vec6d, device=device)


def _col(Xd, j):
    return Xd.numpy()[:, j, :].ravel()


def test_bsr_mm_equals_bsr_mv(device):
    fe = fe_of(16, 8, device)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device)
    A = M.levels[0].A
    F = _columns(fe, 5)
    X = _block(F, device)
    Y = wp.zeros_like(X)
    Y0 = _block(np.ones_like(F), device)
    kv.bsr_mm(A, X, Y, alpha=2.0, beta=0.0)
    kv.bsr_mm(A, X, Y0, alpha=1.0, beta=-0.5)
    Ah = abs(M.levels[0].host)
    for j in range(5):
        x = wp.array(F[:, :, j].copy(), dtype=mg.vec6d, device=device)
        y = wp.zeros_like(x)
        import warp.sparse as wps
        wps.bsr_mv(A, x, y, alpha=1.0, beta=0.0)
        ref = y.numpy().ravel()
        bound = 64 * EPS * (Ah @ np.abs(F[:, :, j].ravel()))
        assert np.all(np.abs(_col(Y, j) - 2.0 * ref) <= 2.0 * bound)
        assert np.all(np.abs(_col(Y0, j) - (ref - 0.5)) <= bound + EPS)


@pytest.mark.parametrize("smoother, cycle", [("chebyshev", "V"), ("jacobi", "V"), ("chebyshev", "W")])
def test_block_cycle_equals_the_cycle_column_by_column(device, smoother, cycle):
    fe = fe_of(32, 16, device)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device, coarsest_nodes=20, smoother=smoother, cycle=cycle)
    assert len(M.levels) >= 3
    F = _columns(fe, 4)
    cyc = mb.BlockCycle(M, 4)
    Z = wp.zeros((fe.mesh.n_nodes, 4), dtype=mg.vec6d, device=device)
    cyc.apply(_block(F, device), Z)
    for j in range(4):
        z = wp.zeros(fe.mesh.n_nodes, dtype=mg.vec6d, device=device)
        M.apply(wp.array(F[:, :, j].copy(), dtype=mg.vec6d, device=device), z)
        ref = z.numpy().ravel()
        assert np.abs(_col(Z, j) - ref).max() <= 1e-11 * np.abs(ref).max()


@pytest.mark.parametrize("coarse", ["dense", "host"])
def test_block_pcg_solves_every_column(coarse, device):
    fe = fe_of(32, 16, device) if coarse == "dense" else fe_of(64, 32, device)   # a coarsest grid of 153 / 561 nodes
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device, coarsest_nodes=20 if coarse == "dense" else 600)
    assert M._coarse_dense == (coarse == "dense")
    k = 5
    F = _columns(fe, k)
    F[:, :, 2] = 0.0                                  # a zero right-hand side
    F[:, :, 4] = F[:, :, 0]                           # a repeated one
    B = _block(F, device)
    S = np.zeros_like(F)
    S[:, :, 2] = 1.0
    X = _block(S, device)                              # zero starts, but one that the zero column must drop
    rtol = 1e-9
    its, res = mb.block_pcg(mb.BlockCycle(M, k), B, X, rtol)
    A = M.levels[0].host
    for j in range(k):
        x, f = _col(X, j), F[:, :, j].ravel()
        if j == 2:
            assert its[j] == 0 and np.all(x == 0.0)
            continue
        assert res[j] <= rtol and np.linalg.norm(f - A @ x) <= 2 * rtol * np.linalg.norm(f)
        b = wp.array(F[:, :, j].copy(), dtype=mg.vec6d, device=device)
        x1 = wp.zeros_like(b)
        its1, _ = mg.pcg(M.levels[0].A, b, x1, M, rtol)
        assert abs(its[j] - its1) <= 1
    # a repeated column: the same CG (the host factor's many-column solve may round each column its own way)
    assert its[4] == its[0] and np.abs(_col(X, 4) - _col(X, 0)).max() <= 1e-12 * np.abs(_col(X, 0)).max()
    assert its.max() > 3


def test_eigensolver_block_operators_equal_the_column_products(device):
    """fe/eigen.PlateEigen applies K, M and the cycle to a device block of c columns as one nodal block
    (scatter, block product or block cycle, gather): column by column the one-vector bsr_mv (64 eps
    |A||x|) and Multigrid.apply (1e-11 of the column, as above), on the free dofs of the bending kinds."""
    import warp.sparse as wps
    from thermoflex_warp.fe import eigen
    from thermoflex_warp.fe.blocks import DeviceBlocks
    fe = fe_of(16, 8, device)
    op = eigen.PlateEigen(fe, device=device)
    idx = np.flatnonzero(~op.fixed & np.isin(np.arange(fe.n) % 6, [0, 1, 2, 3]))
    c = 3
    rng = np.random.default_rng(8)
    Xh = rng.standard_normal((c, idx.size))
    K, M, T = op.operators(idx, ("K", "M", "T"), blocks=DeviceBlocks(device))
    X = wp.array(Xh, dtype=wp.float64, device=device)
    got = {name: f(X).numpy() for name, f in (("K", K), ("M", M), ("T", T))}
    for j in range(c):
        full = np.zeros(fe.n)
        full[idx] = Xh[j]
        x = wp.array(full.reshape(-1, 6), dtype=mg.vec6d, device=device)
        for name, A in (("K", op.K), ("M", op.M)):
            y = wp.zeros_like(x)
            wps.bsr_mv(A, x, y, alpha=1.0, beta=0.0)
            bound = 64 * EPS * (abs(mg.to_scipy(A)) @ np.abs(full))[idx]
            assert np.all(np.abs(got[name][j] - y.numpy().ravel()[idx]) <= bound)
        z = wp.zeros_like(x)
        op.mg.apply(x, z)
        ref = z.numpy().ravel()[idx]
        assert np.abs(got["T"][j] - ref).max() <= 1e-11 * np.abs(ref).max()
    assert op.counts["T"] == c
