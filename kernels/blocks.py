"""Dense block-vector kernels of the device LOBPCG (``thermoflex_warp/fe/blocks.py``), float64.

A block of c vectors of length n is a (c, n) array: row j is vector j, contiguous, so that a
thread per (vector, entry) reads its neighbours' entries.  The Gram products are summed in chunks
of fixed length (partial sums, then a sum over the chunks in a fixed order): no atomics, the
result depends only on n, so it is deterministic and the same on "cpu" and "cuda:0".
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def gram_partial_kernel(X: wp.array2d(dtype=wp.float64), Y: wp.array2d(dtype=wp.float64), chunk: int,
                        out: wp.array3d(dtype=wp.float64)):
    """out[c, i, j] = sum over entries r of chunk c of X[i, r] Y[j, r]."""
    c, i, j = wp.tid()
    n = X.shape[1]
    lo = c * chunk
    hi = wp.min(lo + chunk, n)
    s = wp.float64(0.0)
    for r in range(lo, hi):
        s += X[i, r] * Y[j, r]
    out[c, i, j] = s


@wp.kernel
def chunk_sum_kernel(partial: wp.array3d(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    """out[i, j] = sum over c of partial[c, i, j], in the order of c."""
    i, j = wp.tid()
    s = wp.float64(0.0)
    for c in range(partial.shape[0]):
        s += partial[c, i, j]
    out[i, j] = s


@wp.kernel
def lincomb_kernel(X: wp.array2d(dtype=wp.float64), C: wp.array2d(dtype=wp.float64), row0: int,
                   out: wp.array2d(dtype=wp.float64)):
    """out[j, r] += sum_i X[i, r] C[row0 + i, j] (X's vectors combined by rows row0.. of C)."""
    j, r = wp.tid()
    s = wp.float64(0.0)
    for i in range(X.shape[0]):
        s += X[i, r] * C[row0 + i, j]
    out[j, r] = out[j, r] + s


@wp.kernel
def residual_kernel(A: wp.array2d(dtype=wp.float64), B: wp.array2d(dtype=wp.float64),
                    theta: wp.array(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    """out[j, r] = A[j, r] - B[j, r] theta[j]: the residuals K x - theta M x of a block."""
    j, r = wp.tid()
    out[j, r] = A[j, r] - B[j, r] * theta[j]


@wp.kernel
def abs_kernel(X: wp.array2d(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    j, r = wp.tid()
    out[j, r] = wp.abs(X[j, r])


@wp.kernel
def select_kernel(X: wp.array2d(dtype=wp.float64), rows: wp.array(dtype=wp.int32), out: wp.array2d(dtype=wp.float64)):
    """out[k] = X[rows[k]]."""
    k, r = wp.tid()
    out[k, r] = X[rows[k], r]


@wp.kernel
def scatter_row_kernel(X: wp.array2d(dtype=wp.float64), j: int, idx: wp.array(dtype=wp.int32),
                       out: wp.array(dtype=wp.float64)):
    """out[idx[r]] = X[j, r]: vector j of a block onto its positions of a full vector."""
    r = wp.tid()
    out[idx[r]] = X[j, r]


@wp.kernel
def gather_row_kernel(y: wp.array(dtype=wp.float64), idx: wp.array(dtype=wp.int32), j: int,
                      out: wp.array2d(dtype=wp.float64)):
    """out[j, r] = y[idx[r]]."""
    r = wp.tid()
    out[j, r] = y[idx[r]]
