"""Sparse direct solves (SuperLU) for the matrices of this model.

Every matrix factorised here is symmetric positive definite (capacity, conduction, the thermal
Newton matrix, membrane stiffness, the clamped stiffness) or positive real (the structural
Newton block ``c_m M + c_d (D + G) + c_k (K + Kg)``: its symmetric part is positive definite,
the Coriolis part G skew), so an LU without pivoting exists and is stable.  SuperLU's
symmetric mode (minimum-degree ordering of A^T + A, diagonal pivots) then gives far less fill
than its default (COLAMD with partial pivoting), and a faster factorisation and solve; partial
pivoting with the minimum-degree ordering is the slowest of all, so it is never used (figures:
docs/performance-log.md, 'Numerics behind the figures').  Should a matrix not
factor this way (a zero pivot, or a test solve whose backward error exceeds 1e-8), SciPy's
default is used instead.
"""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SYMMETRIC = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))


def factorize(A, check=True):
    """SuperLU factor of A (CSC) with the symmetric-mode options; falls back to SciPy's defaults
    if the symmetric-mode factor fails or its solve of a test vector misses by over 1e-8."""
    A = A.tocsc()
    try:
        lu = spla.splu(A, **SYMMETRIC)
        if not check:
            return lu
        b = np.cos(np.arange(A.shape[0], dtype=float))
        x = lu.solve(b)
        # normwise backward error of the test solve (a stable LU gives ~1e-16 times a small factor)
        if np.all(np.isfinite(x)) and np.max(np.abs(A @ x - b)) <= 1e-8 * (abs(A).max() * np.max(np.abs(x))
                                                                              + np.max(np.abs(b))):
            return lu
    except RuntimeError:
        pass
    return spla.splu(A)


def jacobi_pcg(A, b, rtol=1e-13, maxiter=500):
    """x = A^-1 b for a symmetric positive definite, mass-like A (a capacity matrix: its condition
    number after Jacobi scaling is O(10), independent of the mesh, while cond(A) itself can be large:
    4.3e7 for the leo-solar-array T0 / T1 capacity at 4x2) by Jacobi-preconditioned CG on the host.  Stops when
    the preconditioned residual sqrt(r . D^-1 r) <= rtol sqrt(b . D^-1 b): the relative error is then
    within cond(D^-1 A) rtol in the A-norm.  Returns (x, converged); not converged on a breakdown
    (p . A p <= 0, a non-finite value) or after ``maxiter``.  No factorisation: a 1e6-dof capacity
    matrix costs a few dozen matrix-vector products instead of SuperLU's fill."""
    A = sp.csr_matrix(A)
    b = np.asarray(b, dtype=float)
    d = A.diagonal()
    x = np.zeros_like(b)
    if not np.all(np.isfinite(d) & (d > 0.0)):          # not a positive definite diagonal: no Jacobi
        return x, False
    if not np.any(b):
        return x, True
    dinv = 1.0 / d
    r = b.copy()
    z = dinv * r
    p = z.copy()
    rz = r @ z
    stop = rtol * np.sqrt(rz)
    for _ in range(maxiter):
        q = A @ p
        pq = p @ q
        if not (np.isfinite(pq) and pq > 0.0):
            return x, False
        alpha = rz / pq
        x += alpha * p
        r -= alpha * q
        z = dinv * r
        rz, rz_old = r @ z, rz
        if not np.isfinite(rz):
            return x, False
        if np.sqrt(max(rz, 0.0)) <= stop:
            return x, True
        p = z + (rz / rz_old) * p
    return x, False


def solve(A, b):
    """x = A^-1 b by :func:`factorize` (no residual check: b itself is solved)."""
    return factorize(A, check=False).solve(np.asarray(b, dtype=float))


class SplitFactor:
    """Factors of the diagonal blocks of a matrix that does not couple its index groups;
    ``solve`` takes one right-hand side or several (columns), like SuperLU's."""

    def __init__(self, A, groups):
        self.groups = groups
        self.lus = [factorize(A[g][:, g], check=False) for g in groups]

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        x = np.zeros_like(b)
        for g, lu in zip(self.groups, self.lus):
            x[g] = lu.solve(np.ascontiguousarray(b[g]))
        return x


def factorize_split(A, groups):
    """Factor of A for an A that does not couple the index groups (e.g. a flat plate's bending and
    membrane dofs): each diagonal block factorised on its own (about half the cost of the whole
    for two groups of a 2-D mesh).  Falls back to :func:`factorize` if ``groups`` is None or a
    coupling block is not exactly zero."""
    A = A.tocsr()
    if groups is None:
        return factorize(A)
    groups = [np.asarray(g) for g in groups if len(g)]
    for i, gi in enumerate(groups):
        rest = np.concatenate([g for j, g in enumerate(groups) if j != i]) if len(groups) > 1 else gi[:0]
        if rest.size and A[gi][:, rest].count_nonzero():
            return factorize(A)
    return SplitFactor(A, groups)


def solve_split(A, b, groups):
    """x = A^-1 b by :func:`factorize_split`."""
    return factorize_split(A, groups).solve(b)


def lowest_eigenpairs(K, M, k, shift=0.0, vectors=True, dense=False):
    """The k lowest eigenvalues (ascending) of K v = lam M v (K, M symmetric, M positive definite),
    and with ``vectors`` their M-orthonormal eigenvectors (columns): ``(lam, V)``, else ``lam``.

    ``dense``: LAPACK's generalised symmetric solver on the dense matrices (small problems);
    otherwise shift-invert Lanczos (ARPACK) about ``shift``, the operator (K - shift M)^-1 from
    :func:`factorize` (K itself when shift is 0: K positive definite)."""
    if dense:
        from scipy.linalg import eigh
        if not vectors:
            return np.sort(eigh(K.toarray(), M.toarray(), eigvals_only=True))[:k]
        lam, vec = eigh(K.toarray(), M.toarray())
        return lam[:k], vec[:, :k]
    lu = factorize(K.tocsc() if shift == 0.0 else (K - shift * M).tocsc())
    OPinv = spla.LinearOperator(K.shape, matvec=lu.solve, dtype=float)
    out = spla.eigsh(K.tocsc(), k=k, M=M.tocsc(), sigma=shift, which="LM", OPinv=OPinv,
                     return_eigenvectors=vectors)
    if not vectors:
        return np.sort(out)
    lam, vec = out
    o = np.argsort(lam)
    return lam[o], vec[:, o]
