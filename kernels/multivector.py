"""Kernels of the many-right-hand-side multigrid (``thermoflex_warp/fe/multigrid_block.py``), float64.

A block of k nodal vectors is a (n, k) array of ``vec6d``: node-major, the k columns of a node side
by side, so that the threads (node, column) of one matrix block row read that block once for all
columns and their columns' entries contiguously.  Per-column scalars (the k CGs' alpha, beta) live
in device arrays; the column dot products are summed in chunks of fixed length, then over the
chunks in a fixed order (no atomics: the same sums on "cpu" and "cuda:0").
"""
import warp as wp

from .multigrid import mat66d, vec6d

wp.set_module_options({"enable_backward": False})

#: nodes of a chunk of the column dot products' partial sums
CHUNK = 256


@wp.kernel
def bsr_mm_kernel(offsets: wp.array(dtype=wp.int32), columns: wp.array(dtype=wp.int32),
                  values: wp.array(dtype=mat66d), X: wp.array2d(dtype=vec6d), alpha: wp.float64,
                  beta: wp.float64, Y: wp.array2d(dtype=vec6d)):
    """Y[i, j] = alpha sum_b A_b X[col_b, j] + beta Y[i, j] over the blocks b of block row i (beta = 0:
    Y's old entries are not read)."""
    i, j = wp.tid()
    s = vec6d()
    for b in range(offsets[i], offsets[i + 1]):
        s = s + values[b] * X[columns[b], j]
    if beta == wp.float64(0.0):
        Y[i, j] = alpha * s
    else:
        Y[i, j] = alpha * s + beta * Y[i, j]


@wp.kernel
def column_dots_partial_kernel(X: wp.array2d(dtype=vec6d), Y: wp.array2d(dtype=vec6d), chunk: int,
                               out: wp.array2d(dtype=wp.float64)):
    """out[c, j] = sum over the nodes i of chunk c of X[i, j] . Y[i, j]."""
    c, j = wp.tid()
    lo = c * chunk
    hi = wp.min(lo + chunk, X.shape[0])
    s = wp.float64(0.0)
    for i in range(lo, hi):
        s += wp.dot(X[i, j], Y[i, j])
    out[c, j] = s


@wp.kernel
def chunk_columns_sum_kernel(partial: wp.array2d(dtype=wp.float64), out: wp.array(dtype=wp.float64)):
    """out[j] = sum over c of partial[c, j], in the order of c."""
    j = wp.tid()
    s = wp.float64(0.0)
    for c in range(partial.shape[0]):
        s += partial[c, j]
    out[j] = s


@wp.kernel
def axpy_columns_kernel(x: wp.array2d(dtype=vec6d), y: wp.array2d(dtype=vec6d), coef: wp.array(dtype=wp.float64),
                        sign: wp.float64):
    """y[:, j] += sign coef[j] x[:, j]."""
    i, j = wp.tid()
    y[i, j] = y[i, j] + (sign * coef[j]) * x[i, j]


@wp.kernel
def xpby_columns_kernel(x: wp.array2d(dtype=vec6d), y: wp.array2d(dtype=vec6d), coef: wp.array(dtype=wp.float64)):
    """y[:, j] = x[:, j] + coef[j] y[:, j]."""
    i, j = wp.tid()
    y[i, j] = x[i, j] + coef[j] * y[i, j]


@wp.kernel
def cg_alpha_kernel(rz: wp.array(dtype=wp.float64), pq: wp.array(dtype=wp.float64), active: wp.array(dtype=wp.int32),
                    alpha: wp.array(dtype=wp.float64)):
    """alpha_j = rz_j / (p_j . A p_j) for an active column, 0 for a converged one (its x stays)."""
    j = wp.tid()
    a = wp.float64(0.0)
    if active[j] != 0 and pq[j] != wp.float64(0.0):
        a = rz[j] / pq[j]
    alpha[j] = a


@wp.kernel
def cg_beta_kernel(rz_new: wp.array(dtype=wp.float64), rz: wp.array(dtype=wp.float64),
                   active: wp.array(dtype=wp.int32), beta: wp.array(dtype=wp.float64)):
    """beta_j = rz_new_j / rz_j (0 for a converged column); rz = rz_new."""
    j = wp.tid()
    b = wp.float64(0.0)
    if active[j] != 0 and rz[j] != wp.float64(0.0):
        b = rz_new[j] / rz[j]
    beta[j] = b
    rz[j] = rz_new[j]


def bsr_mm(A, X, Y, alpha=1.0, beta=0.0):
    """Y = alpha A X + beta Y for a warp.sparse BSR A of 6 x 6 blocks and (n, k) vec6d blocks X, Y."""
    wp.launch(bsr_mm_kernel, dim=Y.shape, inputs=[A.offsets, A.columns, A.values, X, wp.float64(alpha),
                                                  wp.float64(beta), Y], device=Y.device)


def column_dots(X, Y, partial, out):
    """out[j] = X[:, j] . Y[:, j] (partial: (ceil(n / CHUNK), k) float64 scratch)."""
    wp.launch(column_dots_partial_kernel, dim=partial.shape, inputs=[X, Y, CHUNK, partial], device=out.device)
    wp.launch(chunk_columns_sum_kernel, dim=out.shape[0], inputs=[partial, out], device=out.device)
    return out


def axpy_columns(x, y, coef, sign=1.0):
    wp.launch(axpy_columns_kernel, dim=y.shape, inputs=[x, y, coef, wp.float64(sign)], device=y.device)


def xpby_columns(x, y, coef):
    wp.launch(xpby_columns_kernel, dim=y.shape, inputs=[x, y, coef], device=y.device)


def cg_alpha(rz, pq, active, alpha):
    wp.launch(cg_alpha_kernel, dim=rz.shape[0], inputs=[rz, pq, active, alpha], device=rz.device)


def cg_beta(rz_new, rz, active, beta):
    wp.launch(cg_beta_kernel, dim=rz.shape[0], inputs=[rz_new, rz, active, beta], device=rz.device)


@wp.kernel
def scatter_block_kernel(X: wp.array2d(dtype=wp.float64), idx: wp.array(dtype=wp.int32), k: int,
                         out: wp.array(dtype=wp.float64)):
    """Column j of the (n, k) vec6d block ``out`` (as its flat float64 view) at full dof idx[r] = X[j, r]."""
    j, r = wp.tid()
    d = idx[r]
    out[((d / 6) * k + j) * 6 + d % 6] = X[j, r]


@wp.kernel
def gather_block_kernel(y: wp.array(dtype=wp.float64), idx: wp.array(dtype=wp.int32), k: int,
                        out: wp.array2d(dtype=wp.float64)):
    """out[j, r] = column j of the (n, k) vec6d block ``y`` (its flat float64 view) at full dof idx[r]."""
    j, r = wp.tid()
    d = idx[r]
    out[j, r] = y[((d / 6) * k + j) * 6 + d % 6]


def flat(X):
    """The (n, k) vec6d block X as its flat float64 entries (a view)."""
    return X.view(wp.float64).reshape((6 * X.shape[0] * X.shape[1],))


def scatter_block(X, idx, out):
    """out (n, k) vec6d = 0 except the rows of X (k, len(idx)) at the full dofs idx."""
    out.zero_()
    wp.launch(scatter_block_kernel, dim=X.shape, inputs=[X, idx, out.shape[1], flat(out)], device=out.device)


def gather_block(y, idx, out):
    wp.launch(gather_block_kernel, dim=out.shape, inputs=[flat(y), idx, y.shape[1], out], device=out.device)
