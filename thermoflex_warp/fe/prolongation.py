"""Prolongations of the plate multigrids (fe/multigrid.py, fe/multigrid_membrane.py), on the host.

The coarse BFS bicubic Hermite interpolant of w is evaluated (value, d/dx, d/dy, d2/dxdy) at the fine
nodes -- the tensor product of the 1-D cubic Hermite prolongation of (value, slope) pairs -- and u, v
by bilinear interpolation.  On the grid halved in both directions (the nested spaces) this is exact:
the fine space contains the coarse one, so ``P^T K_fine P`` is the coarse grid's own assembly; on
non-nested grids the same evaluation at the fine nodes is the prolongation (not exact there).
Moved from fe/multigrid.py (its size).
"""
import numpy as np
import scipy.sparse as sp

def _locate_1d(n_c: int, n_f: int):
    """Coarse interval and local coordinate s in [0, 1] of each of the n_f + 1 fine nodes of a
    segment cut into n_c coarse and n_f fine intervals."""
    x = np.arange(n_f + 1) * (n_c / n_f)                 # in coarse intervals
    e = np.minimum(np.floor(x + 1e-12).astype(int), n_c - 1)
    return e, x - e


def hermite_prolongation_1d(n_c: int, h_c: float, n_f: int = None) -> sp.csr_matrix:
    """(2 (n_f + 1), 2 (n_c + 1)): (value, slope) pairs at the fine nodes of the C1 piecewise cubic
    Hermite interpolant on the coarse nodes (spacing h_c [m]; n_f = 2 n_c by default, the nested
    halving, else any fine count: the non-nested interpolation); index 2 node + (0 value, 1 slope).
    At the midpoint of a coarse interval: value (w0 + w1)/2 + h (s0 - s1)/8, slope
    3 (w1 - w0)/(2 h) - (s0 + s1)/4."""
    n_f = 2 * n_c if n_f is None else n_f
    e, s = _locate_1d(n_c, n_f)
    h = h_c
    value = np.stack([1 - 3 * s ** 2 + 2 * s ** 3, h * (s - 2 * s ** 2 + s ** 3), 3 * s ** 2 - 2 * s ** 3,
                      h * (s ** 3 - s ** 2)], axis=1)
    slope = np.stack([(6 * s ** 2 - 6 * s) / h, 1 - 4 * s + 3 * s ** 2, (6 * s - 6 * s ** 2) / h,
                      3 * s ** 2 - 2 * s], axis=1)
    cols = np.stack([2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3], axis=1)
    i = np.arange(n_f + 1)
    rows = np.concatenate([np.repeat(2 * i, 4), np.repeat(2 * i + 1, 4)])
    A = sp.csr_matrix((np.concatenate([value.ravel(), slope.ravel()]),
                       (rows, np.concatenate([cols.ravel(), cols.ravel()]))), shape=(2 * (n_f + 1), 2 * (n_c + 1)))
    A.data[np.abs(A.data) < 1e-14 * max(1.0, 1.0 / h)] = 0.0       # exact zeros at the coarse nodes
    A.eliminate_zeros()
    return A


def linear_prolongation_1d(n_c: int, n_f: int = None) -> sp.csr_matrix:
    """(n_f + 1, n_c + 1): linear interpolation at the fine nodes (n_f = 2 n_c by default)."""
    n_f = 2 * n_c if n_f is None else n_f
    e, s = _locate_1d(n_c, n_f)
    i = np.arange(n_f + 1)
    A = sp.csr_matrix((np.concatenate([1 - s, s]), (np.concatenate([i, i]), np.concatenate([e, e + 1]))),
                      shape=(n_f + 1, n_c + 1))
    A.eliminate_zeros()
    return A


def prolongation(coarse, fine=None) -> sp.csr_matrix:
    """Full-dof P (6 n_fine, 6 n_coarse) from the PlateMesh ``coarse`` to ``fine`` (same plate;
    default the grid halved from it in both directions, 2 nx x 2 ny, where P is exact): the coarse
    BFS Hermite interpolant's (w, w_x, w_y, w_xy) and the bilinear u, v at the fine nodes."""
    nx, ny = coarse.nx, coarse.ny
    fnx, fny = (2 * nx, 2 * ny) if fine is None else (fine.nx, fine.ny)
    nfx, ncx = fnx + 1, nx + 1                       # fine / coarse nodes along x
    Hx, Hy = hermite_prolongation_1d(nx, coarse.a, fnx), hermite_prolongation_1d(ny, coarse.b, fny)
    B = sp.kron(Hy, Hx, format="coo")                # rows (2 jf + dy) * 2 nfx + (2 if + dx)
    ry, rx = np.divmod(B.row, 2 * nfx)
    cy, cx = np.divmod(B.col, 2 * ncx)
    row = 6 * (rx // 2 + nfx * (ry // 2)) + (rx % 2) + 2 * (ry % 2)      # dof = dx + 2 dy
    col = 6 * (cx // 2 + ncx * (cy // 2)) + (cx % 2) + 2 * (cy % 2)
    L = sp.kron(linear_prolongation_1d(ny, fny), linear_prolongation_1d(nx, fnx), format="coo")  # node -> node
    rows = np.concatenate([row, 6 * L.row + 4, 6 * L.row + 5])
    cols = np.concatenate([col, 6 * L.col + 4, 6 * L.col + 5])
    vals = np.concatenate([B.data, L.data, L.data])
    n_f, n_c = nfx * (fny + 1), ncx * (ny + 1)
    return sp.csr_matrix((vals, (rows, cols)), shape=(6 * n_f, 6 * n_c))


def membrane_prolongation(coarse, fine=None) -> sp.csr_matrix:
    """(2 n_fine, 2 n_coarse): the bilinear interpolation of (u, v) at the fine nodes, the membrane
    rows and columns (dofs 4, 5) of :func:`prolongation` in the membrane multigrid's numbering
    2 node + (0 u, 1 v)."""
    fnx, fny = (2 * coarse.nx, 2 * coarse.ny) if fine is None else (fine.nx, fine.ny)
    L = sp.kron(linear_prolongation_1d(coarse.ny, fny), linear_prolongation_1d(coarse.nx, fnx), format="csr")
    return sp.kron(L, sp.identity(2), format="csr")
