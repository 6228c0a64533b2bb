"""Geometric multigrid for the clamped plate stiffness (issue 18 item 1, first increment;
docs/multigrid.md): the nested prolongation, the Galerkin products, the hierarchy, and the
mesh-independent iteration counts of the V-cycle-preconditioned CG."""
import inspect
import numpy as np
import pytest
import warp as wp

from thermoflex_warp import load_case
from thermoflex_warp.fe import linalg
from thermoflex_warp.fe import multigrid as mg
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.plate import PlateFE, bfs_value

from conftest import requires_cuda


def fe_of(nx, ny, device="cpu", support=None):
    over = {"plate.0.mesh": [nx, ny]}
    if support:
        over["plate.0.root_inplane"] = support
    case = load_case("aluminium-plate").override(over)
    pl = case.plates[0]
    return PlateFE(PlateMesh.from_plate(pl), pl, case.section_of(0), device, stack=case.stack_of(0))


def bilinear_value(mesh, U, e, s, t, d):
    return mesh.bilinear_weights(s, t) @ U[6 * mesh.connectivity[e] + d]


def test_prolongation_reproduces_coarse_functions():
    """P U_c is the coarse function itself on the fine grid: w (BFS) and u, v (bilinear) of a
    random coarse vector agree at random points located in either grid's elements."""
    fine = PlateMesh(2.0, 1.0, 8, 4)
    coarse = mg.halved(fine)
    assert (coarse.nx, coarse.ny, coarse.length, coarse.width) == (4, 2, 2.0, 1.0)
    P = mg.prolongation(coarse)
    assert P.shape == (fine.n_structural_dofs, coarse.n_structural_dofs)
    rng = np.random.default_rng(1)
    Uc = rng.standard_normal(coarse.n_structural_dofs)
    Uf = P @ Uc
    for x, y in zip(rng.uniform(0, 2.0, 40), rng.uniform(-0.5, 0.5, 40)):
        ec, sc, tc = coarse.locate(x, y)
        ef, sf, tf = fine.locate(x, y)
        wc = bfs_value(coarse, Uc, ec, sc, tc)
        assert abs(bfs_value(fine, Uf, ef, sf, tf) - wc) <= 1e-13 * np.abs(Uc).max()
        for d in (4, 5):
            assert abs(bilinear_value(fine, Uf, ef, sf, tf, d) - bilinear_value(coarse, Uc, ec, sc, tc, d)) <= 1e-14


def test_halving_and_ladder():
    m = PlateMesh(2.0, 1.0, 64, 32)
    assert [(g.nx, g.ny) for g in mg.mesh_ladder(m)] == [(64, 32), (32, 16), (16, 8), (8, 4)]
    # an odd count stops the halving (the non-nested grids are a later increment)
    assert [(g.nx, g.ny) for g in mg.mesh_ladder(PlateMesh(2.0, 1.0, 24, 12))] == [(24, 12), (12, 6), (6, 3)]
    with pytest.raises(ValueError):
        mg.halved(PlateMesh(2.0, 1.0, 6, 3))


@pytest.mark.parametrize("support", ["determinate", "sliding", "clamped"])
def test_galerkin_product_is_the_coarse_assembly(support):
    """For the nested spaces P^T K_fine P is the coarse grid's own K to round-off, for the full
    dofs and for the free ones (P restricted to coarse free -> fine free); free_dofs is
    PlateFE.free."""
    fine, coarse = fe_of(8, 4, support=support), fe_of(4, 2, support=support)
    for fe in (fine, coarse):
        assert fe.root_inplane == support
        assert np.array_equal(mg.free_dofs(fe.mesh, fe.root_inplane), fe.free)
    P = mg.prolongation(coarse.mesh)
    scale = abs(coarse.K).max()
    assert abs(P.T @ fine.K @ P - coarse.K).max() <= 1e-13 * scale
    Pf = P[fine.free][:, coarse.free]
    assert abs(Pf.T @ fine.reduce(fine.K) @ Pf - coarse.reduce(coarse.K)).max() <= 1e-13 * scale
    # the fixed fine dofs receive nothing from the free coarse ones
    fixed = np.setdiff1d(np.arange(fine.n), fine.free)
    assert abs(P[fixed][:, coarse.free]).max() == 0.0


def test_device_galerkin_hierarchy(device):
    """The hierarchy's coarse operators (bsr_mm on the device) are the coarse grids' own
    constrained stiffness matrices."""
    fe = fe_of(16, 8, device)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device, coarsest_nodes=20)
    assert M.grids == [(16, 8), (8, 4), (4, 2)]
    for L, (nx, ny) in zip(M.levels[1:], M.grids[1:]):
        own = fe_of(nx, ny)
        ref = mg.constrained(own.K, mg.fixed_mask(own.mesh, own.root_inplane).ravel())
        assert abs(mg.to_scipy(L.A) - ref).max() <= 1e-12 * abs(ref).max()


def _load(fe):
    """A tip line load in w and a tensile tip load in u (bending and membrane)."""
    f = np.zeros(fe.n)
    tip = fe.mesh.root_nodes + fe.mesh.nx
    f[6 * tip], f[6 * tip + 4] = 1.0, 1.0
    return f


def _solve(fe, precond, device):
    f = _load(fe)
    b = wp.array(f.reshape(-1, 6), dtype=mg.vec6d, device=device)
    x = wp.zeros_like(b)
    A = precond.levels[0].A if isinstance(precond, mg.Multigrid) else precond.A
    its, res = mg.pcg(A, b, x, precond, rtol=1e-8, maxiter=20000)
    assert res <= 1e-8
    return its, x.numpy().ravel()


def test_vcycle_is_symmetric(device):
    """<M r1, r2> = <r1, M r2>: the V-cycle (same smoother before and after) is a symmetric
    preconditioner, as CG needs; and positive."""
    fe = fe_of(16, 8, device)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device)
    free = ~mg.fixed_mask(fe.mesh).ravel()
    rng = np.random.default_rng(2)
    r1, r2 = (rng.standard_normal(fe.n) * free for _ in range(2))
    z1, z2 = [], []
    for r, z in ((r1, z1), (r2, z2)):
        out = wp.zeros(fe.mesh.n_nodes, dtype=mg.vec6d, device=device)
        M.apply(wp.array(r.reshape(-1, 6), dtype=mg.vec6d, device=device), out)
        z.append(out.numpy().ravel())
    a, b = z1[0] @ r2, r1 @ z2[0]
    assert abs(a - b) <= 1e-10 * abs(a)
    assert z1[0] @ r1 > 0 and np.all(z1[0][~free] == 0.0)


def test_multigrid_iterations_do_not_grow():
    """The check that it is multigrid: V-cycle PCG to rtol 1e-8 takes about the same number of
    iterations at 16x8, 32x16 and 64x32 (max / min <= 1.5), where block-Jacobi PCG's count
    grows with the mesh (over 4x from 16x8 to 64x32); the solution is SuperLU's to 1e-8."""
    mg_its, bj_its = [], []
    for nx in (16, 32, 64):
        fe = fe_of(nx, nx // 2)
        its, x = _solve(fe, mg.Multigrid(fe.K, fe.mesh, fe.root_inplane), "cpu")
        ref = np.zeros(fe.n)
        ref[fe.free] = linalg.solve(fe.reduce(fe.K), _load(fe)[fe.free])
        assert np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)
        mg_its.append(its)
        bj_its.append(_solve(fe, mg.BlockJacobi(fe.K, fe.mesh, fe.root_inplane), "cpu")[0])
    assert max(mg_its) <= 1.5 * min(mg_its) and max(mg_its) <= 20, mg_its
    assert bj_its[2] >= 4 * bj_its[0] and min(bj_its) > 5 * max(mg_its), bj_its


@pytest.mark.parametrize("options", [dict(cycle="W"), dict(smoother="jacobi", steps=2), dict(steps=3),
                                     dict(block=False)])
def test_cycle_variants(options):
    """W-cycle, damped block-Jacobi smoothing, three Chebyshev steps and the scalar diagonal in
    place of the 6 x 6 blocks: all converge to the SuperLU solution in under 20 iterations at
    32x16."""
    fe = fe_of(32, 16)
    its, x = _solve(fe, mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, **options), "cpu")
    ref = np.zeros(fe.n)
    ref[fe.free] = linalg.solve(fe.reduce(fe.K), _load(fe)[fe.free])
    assert its <= 20 and np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)


def test_odd_stop_with_a_host_coarse_solve():
    """60x30 halves once to 30x15 (odd: the ladder stops there); that coarsest grid (2976 dofs)
    is solved by SuperLU on the host once a cycle.  Its "determinate" root midpoint (j = 7) is not
    the fine one (j = 15): a Galerkin coarse space that is not the constrained fine space, still a
    good one."""
    fe = fe_of(60, 30)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane)
    assert M.grids == [(60, 30), (30, 15)] and not M._coarse_dense
    its, x = _solve(fe, M, "cpu")
    ref = np.zeros(fe.n)
    ref[fe.free] = linalg.solve(fe.reduce(fe.K), _load(fe)[fe.free])
    assert its <= 15 and np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)


def test_solve_drops_the_load_on_the_supports():
    """Multigrid.solve: a uniform pressure (load on the root dofs too) gives SuperLU's K_ff
    solution, zero at the supports."""
    fe = fe_of(16, 8)
    f = fe.moments[0] * (fe.direction == 2) / fe.areal_mass
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane)
    u, its = M.solve(f)
    ref = np.zeros(fe.n)
    ref[fe.free] = linalg.solve(fe.reduce(fe.K), f[fe.free])
    assert its <= 15 and np.linalg.norm(u - ref) <= 1e-8 * np.linalg.norm(ref)


def test_warp_cg_with_the_cycle_as_preconditioner(device):
    """The cycle as a LinearOperator preconditions warp.optim.linear.cg: the same iteration
    count as our pcg loop, and SuperLU's solution."""
    from warp.optim.linear import cg
    fe = fe_of(32, 16, device)
    f = _load(fe)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device)
    b = wp.array(f.reshape(-1, 6), dtype=mg.vec6d, device=device)
    x = wp.zeros_like(b)
    # use_graph (Warp >= 1.20) off: the cycle's Python-side launches are not graph-capturable
    extra = {"use_graph": False} if "use_graph" in inspect.signature(cg).parameters else {}
    its, res, atol = cg(M.levels[0].A, b, x, tol=1e-8, maxiter=100, M=M.linear_operator(), check_every=1, **extra)
    assert res <= atol
    assert its == mg.pcg(M.levels[0].A, b, wp.zeros_like(b), M)[0]
    ref = np.zeros(fe.n)
    ref[fe.free] = linalg.solve(fe.reduce(fe.K), f[fe.free])
    assert np.linalg.norm(x.numpy().ravel() - ref) <= 1e-8 * np.linalg.norm(ref)


def test_nonnested_interpolation_at_the_fine_nodes():
    """Odd counts, odd="coarsen": 9x5 -> 5x3 (coarse nodes not all fine nodes).  P U_c holds the
    coarse function's w and bilinear u, v at every fine node (the fine function is its
    interpolant there, not the coarse function itself between the nodes)."""
    fine = PlateMesh(2.0, 1.0, 9, 5)
    coarse = mg.coarsened(fine)
    assert (coarse.nx, coarse.ny) == (5, 3)
    P = mg.prolongation(coarse, fine)
    rng = np.random.default_rng(3)
    Uc = rng.standard_normal(coarse.n_structural_dofs)
    Uf = (P @ Uc).reshape(-1, 6)
    for n, (x, y) in enumerate(fine.nodes):
        e, s, t = coarse.locate(x, y)
        assert abs(Uf[n, 0] - bfs_value(coarse, Uc, e, s, t)) <= 1e-13 * np.abs(Uc).max()
        for d in (4, 5):
            assert abs(Uf[n, d] - bilinear_value(coarse, Uc, e, s, t, d)) <= 1e-14
    # a cubic in x times a quadratic in y is in both spaces: reproduced exactly, slopes too
    def field(X, Y):
        return np.column_stack([X ** 3 * Y ** 2, 3 * X ** 2 * Y ** 2, 2 * X ** 3 * Y, 6 * X ** 2 * Y, X + Y, X * Y])
    got = (P @ field(*coarse.nodes.T).ravel()).reshape(-1, 6)
    want = field(*fine.nodes.T)
    assert np.allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_nonnested_ladder_and_counts():
    """odd="coarsen" goes on through odd counts (580x290 -> 290x145 -> 145x73 -> ... -> 5x3), and
    the MG-PCG count at 36x18 (-> 18x9 -> 9x5 -> 5x3) and 60x30 is that of the nested ladders,
    the solution SuperLU's."""
    assert [(g.nx, g.ny) for g in mg.mesh_ladder(PlateMesh(2.0, 1.0, 580, 290), odd="coarsen")] == [
        (580, 290), (290, 145), (145, 73), (73, 37), (37, 19), (19, 10), (10, 5), (5, 3)]
    for nx in (36, 60):
        fe = fe_of(nx, nx // 2)
        M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, odd="coarsen")
        assert len(M.levels) == 4
        its, x = _solve(fe, M, "cpu")
        ref = np.zeros(fe.n)
        ref[fe.free] = linalg.solve(fe.reduce(fe.K), _load(fe)[fe.free])
        assert its <= 15 and np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)


def test_gmres_with_the_cycle_on_the_symmetric_part():
    """Right-preconditioned GMRES on a nonsymmetric A = S + G (S = K + c M the clamped SPD part, G a
    skew matrix on M's pattern, the Coriolis form of the structural tangent, here far larger) with the V-cycle on S
    (set_operator on a kept hierarchy): the solution equals SuperLU's, to the conditioning times the
    residual tolerance (1e-11 asked; 1e-8 allowed), in a mesh-independent count like PCG's."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    fe = fe_of(16, 8)
    fixed = mg.fixed_mask(fe.mesh, fe.root_inplane).ravel()
    S = mg.constrained(fe.K + 1e4 * fe.M, fixed)          # c = 1e4 s^-2: b h^2 K against M at h ~ 0.02 s
    B = sp.triu(1e4 * fe.M, 1).tocsr()           # a skew part of 30 % of the mass term, entrywise (the
    B.data = np.random.default_rng(3).uniform(-0.3, 0.3, B.nnz) * np.abs(B.data)   # tangent's Coriolis: < 1 %)
    A = (S + mg.constrained(B - B.T, fixed) - sp.diags(fixed.astype(float))).tocsr()
    assert abs(A - A.T).max() >= 0.5 * abs(B).max()
    M = mg.Multigrid(None, fe.mesh, fe.root_inplane).set_operator(mg.to_bsr(S, "cpu"))
    ref = mg.Multigrid(fe.K + 1e4 * fe.M, fe.mesh, fe.root_inplane)
    for a, b in zip(M.levels, ref.levels):      # the same hierarchy either way
        assert abs(mg.to_scipy(a.A) - mg.to_scipy(b.A)).max() <= 1e-13 * abs(S).max()
    f = np.where(fixed, 0.0, np.random.default_rng(4).standard_normal(fixed.size))
    b = wp.array(f.reshape(-1, 6), dtype=mg.vec6d, device="cpu")
    x = wp.zeros_like(b)
    its, res = mg.gmres(mg.to_bsr(A, "cpu"), b, x, M, rtol=1e-11, restart=30)
    want = spla.spsolve(A.tocsc(), f)
    assert res <= 1e-10 and its <= 30
    assert np.abs(x.numpy().ravel() - want).max() <= 1e-8 * np.abs(want).max()


def test_lambda_max_bounds_the_spectrum_of_the_scaled_operator(device):
    """The smoother's lambda_max (power iteration on the device, 30 steps): a Rayleigh quotient of
    D^-1 A in the A inner product, so lambda_max <= lambda_1(D^-1 A) (dense eigenvalues,
    scipy.linalg.eigh(A, D)), and within the Chebyshev interval's 10 % margin of it (1.1 lambda_max
    must cover lambda_1, or the cycle loses its positive definiteness)."""
    from scipy.linalg import eigh
    fe = fe_of(16, 8, device)
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device, coarsest_nodes=20)
    assert len(M.levels) == 3
    for L in M.levels:
        A = L.host.toarray()
        D = np.zeros_like(A)
        for i in range(L.n):
            D[6 * i:6 * i + 6, 6 * i:6 * i + 6] = A[6 * i:6 * i + 6, 6 * i:6 * i + 6]
        lam1 = eigh(A, D, eigvals_only=True)[-1]
        assert lam1 / 1.1 <= L.lam_max <= lam1 * (1 + 1e-12)


@requires_cuda
def test_cycle_as_a_cuda_graph_equals_the_launches(monkeypatch):
    """On CUDA the V-cycle is captured once as a graph (Multigrid.apply) and replayed for every later
    right-hand side: the same kernels with the same launch dimensions on the same arrays and no
    atomics (bsr_mv sums each row in a fixed order), so z = M^-1 r equals the plain launches' bit for
    bit, for the right-hand side of the capture and for two others on the same hierarchy."""
    fe = fe_of(32, 16, "cuda:0")
    rng = np.random.default_rng(1)
    fixed = mg.fixed_mask(fe.mesh, fe.root_inplane)
    rhs = [np.where(fixed, 0.0, b) for b in (_load(fe).reshape(-1, 6), rng.standard_normal((fe.mesh.n_nodes, 6)),
                                            rng.standard_normal((fe.mesh.n_nodes, 6)))]
    out = {}
    for graphs in (False, True):
        monkeypatch.setattr(mg, "GRAPHS", graphs)
        M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, "cuda:0", odd="coarsen")
        out[graphs] = []
        for b in rhs:
            r = wp.array(b, dtype=mg.vec6d, device="cuda:0")
            z = wp.zeros_like(r)
            M.apply(r, z)
            out[graphs].append(z.numpy())
        assert bool(M._graph) == graphs
    for plain, graph in zip(out[False], out[True]):
        assert np.array_equal(plain, graph)
    assert not np.array_equal(out[True][1], out[True][2])
