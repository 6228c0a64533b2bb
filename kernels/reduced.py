"""Reduced-basis kernels: projection of full-mesh vectors on the modes and expansion of modal
coordinates back to the mesh (the device-resident part of ``[structure] modes = N``).

``basis`` is stored (N, n) row-major: row m is mode m over the n full-mesh dofs (zero on the
fixed dofs).  Projection ``y = basis x`` runs in two passes with fixed summation order (no
atomics, so CPU and CUDA add alike): thread (m, c) sums the entries c, c + P, c + 2P, ... of
row m (consecutive threads read consecutive addresses: coalesced), then one thread per mode
adds its P partial sums in order.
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
def sum_partial_kernel(partial: wp.array2d(dtype=wp.float64), y: wp.array(dtype=wp.float64)):
    m = wp.tid()
    acc = wp.float64(0.0)
    for c in range(partial.shape[1]):
        acc += partial[m, c]
    y[m] = acc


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


def project(basis, x, partial, y, device, offset=0.0, x_stride=1):
    """y = basis (x[::x_stride] - offset) on the device; ``partial`` is (N, P) scratch."""
    wp.launch(project_partial_kernel, dim=partial.shape,
              inputs=[basis, x, partial.shape[1], float(offset), int(x_stride), partial], device=device)
    wp.launch(sum_partial_kernel, dim=partial.shape[0], inputs=[partial, y], device=device)
    return y


def expand_slopes(basis, q, out, device):
    wp.launch(expand_slopes_kernel, dim=out.shape, inputs=[basis, q, out], device=device)
    return out
