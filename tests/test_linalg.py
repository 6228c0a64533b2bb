"""fe/linalg.py: SuperLU in symmetric mode and the split solve give the solution of A x = b.

Reference: SciPy's default spsolve.  Both are backward stable on these SPD / positive-real
matrices, so they agree to the conditioning times round-off: 1e-10 relative here (cond ~1e4)."""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from thermoflex_warp.fe import linalg


def _spd(n, seed):
    rng = np.random.default_rng(seed)
    L = sp.random(n, n, density=0.05, random_state=rng) + sp.eye(n)
    return (L @ L.T + sp.eye(n)).tocsc()


def test_symmetric_mode_and_positive_real_solves():
    """SPD, and SPD plus a skew part (the structural tangent's Coriolis term): same x as SciPy's default."""
    A = _spd(120, 1)
    S = sp.random(120, 120, density=0.05, random_state=np.random.default_rng(2))
    for M in (A, (A + 0.3 * (S - S.T)).tocsc()):
        b = np.arange(120, dtype=float)
        x = linalg.factorize(M).solve(b)
        ref = spla.spsolve(M, b)
        assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))


def _uncoupled(n1, n2, seeds):
    """An SPD (n1 + n2)^2 matrix (LIL) of two interleaved index groups that it does not couple."""
    perm = np.random.default_rng(seeds[2]).permutation(n1 + n2)
    g1, g2 = perm[:n1], perm[n1:]
    A = sp.lil_matrix((n1 + n2, n1 + n2))
    A[np.ix_(g1, g1)] = _spd(n1, seeds[0]).toarray()
    A[np.ix_(g2, g2)] = _spd(n2, seeds[1]).toarray()
    return A, g1, g2


def test_split_solve_equals_the_whole_and_falls_back_when_coupled():
    """Two uncoupled groups (interleaved, like bending and membrane dofs): solved apart = solved
    whole; a single coupling entry makes solve_split use the whole matrix (still the right x)."""
    A, g1, g2 = _uncoupled(60, 40, seeds=(3, 4, 5))
    b = np.cos(np.arange(100.0))
    x = linalg.solve_split(A.tocsr(), b, [g1, g2])
    ref = spla.spsolve(A.tocsc(), b)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))
    A[g1[0], g2[0]] = A[g2[0], g1[0]] = 0.5
    x = linalg.solve_split(A.tocsr(), b, [g1, g2])
    ref = spla.spsolve(A.tocsc(), b)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_split_factor_solves_several_right_hand_sides():
    """linalg.factorize_split: the block factors solve a (n, k) right-hand side column by column like
    the whole matrix's factor (as BorderedMass.solve uses it for M_ff^-1 Mrf^T); groups=None gives the
    whole factor.  SPD blocks, condition ~1e2: 1e-10 of the solution."""
    A, g1, g2 = _uncoupled(30, 20, seeds=(6, 7, 8))
    A = A.tocsr()
    B = np.random.default_rng(9).normal(size=(50, 6))
    ref = np.linalg.solve(A.toarray(), B)
    split = linalg.factorize_split(A, [g1, g2])
    assert isinstance(split, linalg.SplitFactor)
    for lu in (split, linalg.factorize_split(A, None)):
        X = lu.solve(B)
        assert X.shape == B.shape
        assert np.max(np.abs(X - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_lowest_eigenpairs_dense_and_shift_invert_agree():
    """lowest_eigenpairs: the shift-invert Lanczos pairs (about 0 and about a negative shift) equal
    the dense LAPACK ones (eigenvalues to 1e-10 relative, the eigenvectors up to sign), ascending
    and M-orthonormal; without vectors, the same eigenvalues."""
    K, M = _spd(150, 3), (_spd(150, 4) * 1e-2).tocsc()
    lam_d, V_d = linalg.lowest_eigenpairs(K, M, 5, dense=True)
    assert np.all(np.diff(lam_d) > 0)
    for shift in (0.0, -1.0):
        lam, V = linalg.lowest_eigenpairs(K, M, 5, shift=shift)
        np.testing.assert_allclose(lam, lam_d, rtol=1e-10)
        np.testing.assert_allclose(V.T @ (M @ V), np.eye(5), atol=1e-10)
        np.testing.assert_allclose(np.abs(np.sum(V * (M @ V_d), axis=0)), 1.0, atol=1e-8)
        np.testing.assert_allclose(linalg.lowest_eigenpairs(K, M, 5, shift=shift, vectors=False), lam_d, rtol=1e-10)
    np.testing.assert_allclose(linalg.lowest_eigenpairs(K, M, 5, vectors=False, dense=True), lam_d, rtol=1e-14)


def test_jacobi_pcg_solves_a_capacity_matrix_and_reports_breakdowns():
    """linalg.jacobi_pcg on a bilinear-quad capacity (mass) matrix with badly scaled dofs (a second
    dof per node 1e-6 of the first, as T1 beside T0): cond(A) ~ 1e13 but cond(D^-1 A) = O(10), so it
    stops in a few dozen iterations with the A-norm error within cond(D^-1 A) rtol of SuperLU's
    (asked 1e-11 of max|x|); an indefinite matrix (p . A p <= 0) and a zero diagonal return
    converged = False (the caller falls back to SuperLU)."""
    from thermoflex_warp.fe.mesh import PlateMesh
    mesh = PlateMesh(1.0, 0.5, 12, 6)
    rng = np.random.default_rng(2)
    n = mesh.n_nodes
    Me = np.array([[4, 2, 1, 2], [2, 4, 2, 1], [1, 2, 4, 2], [2, 1, 2, 4]]) / 36.0 * mesh.a * mesh.b
    conn = mesh.connectivity
    rows = np.repeat(conn, 4, axis=1).ravel()
    cols = np.tile(conn, (1, 4)).ravel()
    M1 = sp.coo_matrix((np.tile(Me.ravel(), conn.shape[0]), (rows, cols)), shape=(n, n)).tocsr()
    A = sp.block_diag([M1, 1e-6 * M1]).tocsr()
    b = rng.standard_normal(2 * n)
    x, ok = linalg.jacobi_pcg(A, b)
    ref = spla.spsolve(A.tocsc(), b)
    assert ok and np.abs(x - ref).max() <= 1e-11 * np.abs(ref).max()
    assert not linalg.jacobi_pcg(sp.csr_matrix([[1.0, 2.0], [2.0, 1.0]]), np.array([1.0, -1.0]))[1]   # eigenvalues 3, -1
    assert not linalg.jacobi_pcg(sp.diags([1.0, 0.0, 2.0]).tocsr(), np.ones(3))[1]
