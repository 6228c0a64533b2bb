"""linalg.py: SuperLU in symmetric mode and the split solve give the solution of A x = b.

Reference: SciPy's default spsolve.  Both are backward stable on these SPD / positive-real
matrices, so they agree to the conditioning times round-off: 1e-10 relative here (cond ~1e4)."""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from thermoflex_warp import linalg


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


def test_split_solve_equals_the_whole_and_falls_back_when_coupled():
    """Two uncoupled groups (interleaved, like bending and membrane dofs): solved apart = solved
    whole; a single coupling entry makes solve_split use the whole matrix (still the right x)."""
    A1, A2 = _spd(60, 3), _spd(40, 4)
    perm = np.random.default_rng(5).permutation(100)
    g1, g2 = perm[:60], perm[60:]
    A = sp.lil_matrix((100, 100))
    A[np.ix_(g1, g1)] = A1.toarray()
    A[np.ix_(g2, g2)] = A2.toarray()
    b = np.cos(np.arange(100.0))
    x = linalg.solve_split(A.tocsr(), b, [g1, g2])
    ref = spla.spsolve(A.tocsc(), b)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))
    A[g1[0], g2[0]] = A[g2[0], g1[0]] = 0.5
    x = linalg.solve_split(A.tocsr(), b, [g1, g2])
    ref = spla.spsolve(A.tocsc(), b)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))
