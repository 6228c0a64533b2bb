"""Reduced-basis kernels: projection of full-mesh vectors on the modes and expansion of modal
coordinates back to the mesh (the device-resident part of ``[structure] modes = N``).

``basis`` is stored (N, n) row-major: row m is mode m over the n full-mesh dofs (zero on the
fixed dofs).  Projection ``y = basis x`` runs in three passes with fixed summation order (no
atomics, so CPU and CUDA add alike): thread (m, c) sums the entries c, c + P, c + 2P, ... of
row m (consecutive threads read consecutive addresses: coalesced), thread (m, j) sums the partial
sums j, j + Q, j + 2Q, ... of row m, and one thread per mode adds its Q sums in order.  P is chosen
so that N P threads fill a GPU (:func:`partial_columns`): with 20 modes and P = 1024 (the former
two passes) each thread walked ~1000 entries of a 1e6-dof row one dependent load at a time, and
the sum of 1024 partials per mode another 1024 (about 1.5 ms a projection on an H200).
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def project_partial_kernel(
    basis: wp.array2d(dtype=wp.float64), x: wp.array(dtype=wp.float64), stride: int, offset: wp.float64,
    x_stride: int, partial: wp.array2d(dtype=wp.float64),
):
    """partial[m, c] = sum_k basis[m, c + k P] (x[(c + k P) x_stride] - offset), P = stride."""
    m, c = wp.tid()
    acc = wp.float64(0.0)
    n = basis.shape[1]
    for i in range(c, n, stride):
        acc += basis[m, i] * (x[i * x_stride] - offset)
    partial[m, c] = acc


@wp.kernel
def reduce_partial_kernel(partial: wp.array2d(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    """out[m, j] = sum_k partial[m, j + k Q], Q = out.shape[1]."""
    m, j = wp.tid()
    acc = wp.float64(0.0)
    for c in range(j, partial.shape[1], out.shape[1]):
        acc += partial[m, c]
    out[m, j] = acc


@wp.kernel
def sum_partial_kernel(partial: wp.array2d(dtype=wp.float64), y: wp.array(dtype=wp.float64)):
    m = wp.tid()
    acc = wp.float64(0.0)
    for c in range(partial.shape[1]):
        acc += partial[m, c]
    y[m] = acc


#: threads of a projection's first pass (rows x partial columns), and the second pass's sums a row
THREADS, SECOND = 1 << 18, 32


def partial_columns(rows: int, n: int) -> int:
    """P, the first pass's partial sums a row, for ``rows`` rows of length ``n``: THREADS / rows, raised
    to 1024 where that is fewer, then capped at n / 8 (short rows: at least 8 entries a partial sum)
    and at least 1."""
    return int(max(1, min(max(1024, THREADS // max(rows, 1)), n // 8 if n >= 8 else n)))


class Projector:
    """The scratch of :func:`project` for ``rows`` rows of length ``n`` on ``device``."""

    def __init__(self, rows, n, device):
        self.partial = wp.zeros((rows, partial_columns(rows, n)), dtype=wp.float64, device=device)
        self.second = wp.zeros((rows, min(SECOND, self.partial.shape[1])), dtype=wp.float64, device=device)
        self.y = wp.zeros(rows, dtype=wp.float64, device=device)
        self.device = device

    def __call__(self, basis, x, offset=0.0, x_stride=1):
        """y = basis (x[::x_stride] - offset) (a device array of the rows, valid until the next call)."""
        return project(basis, x, self, self.y, self.device, offset, x_stride)


@wp.kernel
def expand_slopes_kernel(
    basis: wp.array2d(dtype=wp.float64), q: wp.array(dtype=wp.float64), out: wp.array2d(dtype=wp.float64),
):
    """out[node, k] = sum_m basis[m, 6 node + k] q[m], k < 4: (w, w_x, w_y, w_xy) of the modal field."""
    node, k = wp.tid()
    acc = wp.float64(0.0)
    for m in range(basis.shape[0]):
        acc += basis[m, 6 * node + k] * q[m]
    out[node, k] = acc


def project(basis, x, scratch, y, device, offset=0.0, x_stride=1):
    """y = basis (x[::x_stride] - offset) on the device; ``scratch`` a :class:`Projector` of basis's shape."""
    partial, second = scratch.partial, scratch.second
    wp.launch(project_partial_kernel, dim=partial.shape,
              inputs=[basis, x, partial.shape[1], float(offset), int(x_stride), partial], device=device)
    wp.launch(reduce_partial_kernel, dim=second.shape, inputs=[partial, second], device=device)
    wp.launch(sum_partial_kernel, dim=second.shape[0], inputs=[second, y], device=device)
    return y


def expand_slopes(basis, q, out, device):
    wp.launch(expand_slopes_kernel, dim=out.shape, inputs=[basis, q, out], device=device)
    return out
