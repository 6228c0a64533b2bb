"""The full model's floating-frame terms of one plate on the device (structure/device_products.py), float64.

Every free dof k of a plate has one direction d(k) (0: u, 1: v, 2: w and its slopes), so the shape
integral B_ij = int rho N_i^T rho_P,j is B_ij[k] = [i = d(k)] b_j[k] with b_j = b0_j + P_j(q)
(structure/device_products.DirectionalB).  The kernels take the rows b (3, nf) and the directions:

    weighted:  out_k = sum_j W[d(k), j] b_j[k]                 (sum_ij W_ij B_ij; also M x, Coriolis)
    curl:      out[:, k] = C (sum_bc eps_abc B_cb[k])_a        (the rotation coupling, hub axes)
    moments:   G_ij = sum_k [i = d(k)] x_k b_j[k]               (chunked partial sums)

The moments are summed in chunks of fixed length, then over the chunks in a fixed order: no atomics,
the same result on "cpu" and "cuda:0" for a given nf.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

#: entries of a chunk of the moments' partial sums
CHUNK = 1024


@wp.kernel
def rows_kernel(b0: wp.array2d(dtype=wp.float64), P: wp.array2d(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    """out = b0 + P (3, nf)."""
    j, k = wp.tid()
    out[j, k] = b0[j, k] + P[j, k]


@wp.kernel
def weighted_kernel(d: wp.array(dtype=wp.int32), b: wp.array2d(dtype=wp.float64), W: wp.mat33d,
                    out: wp.array2d(dtype=wp.float64)):
    """out[0, k] = sum_j W[d(k), j] b[j, k]."""
    k = wp.tid()
    i = d[k]
    out[0, k] = W[i, 0] * b[0, k] + W[i, 1] * b[1, k] + W[i, 2] * b[2, k]


@wp.kernel
def curl_kernel(d: wp.array(dtype=wp.int32), b: wp.array2d(dtype=wp.float64), C: wp.mat33d,
                out: wp.array2d(dtype=wp.float64)):
    """out[:, k] = C m with m_a = sum_bc eps_abc B_cb[k]: for d(k) = 0 m = (0, b2, -b1), 1: (-b2, 0, b0),
    2: (b1, -b0, 0)."""
    k = wp.tid()
    i = d[k]
    zero = wp.float64(0.0)
    m = wp.vec3d(zero, zero, zero)
    if i == 0:
        m = wp.vec3d(zero, b[2, k], -b[1, k])
    elif i == 1:
        m = wp.vec3d(-b[2, k], zero, b[0, k])
    else:
        m = wp.vec3d(b[1, k], -b[0, k], zero)
    v = C * m
    out[0, k] = v[0]
    out[1, k] = v[1]
    out[2, k] = v[2]


@wp.kernel
def moments_partial_kernel(d: wp.array(dtype=wp.int32), x: wp.array2d(dtype=wp.float64),
                           b: wp.array2d(dtype=wp.float64), chunk: int, out: wp.array(dtype=wp.mat33d)):
    """out[c][i, j] = sum over entries k of chunk c with d(k) = i of x[0, k] b[j, k]."""
    c = wp.tid()
    n = d.shape[0]
    lo = c * chunk
    hi = wp.min(lo + chunk, n)
    zero = wp.float64(0.0)
    g0 = wp.vec3d(zero, zero, zero)
    g1 = wp.vec3d(zero, zero, zero)
    g2 = wp.vec3d(zero, zero, zero)
    for k in range(lo, hi):
        v = x[0, k] * wp.vec3d(b[0, k], b[1, k], b[2, k])
        i = d[k]
        if i == 0:
            g0 = g0 + v
        elif i == 1:
            g1 = g1 + v
        else:
            g2 = g2 + v
    out[c] = wp.mat33d(g0[0], g0[1], g0[2], g1[0], g1[1], g1[2], g2[0], g2[1], g2[2])


@wp.kernel
def chunks_sum_kernel(partial: wp.array(dtype=wp.mat33d), out: wp.array(dtype=wp.mat33d)):
    """out[0] = sum over c of partial[c], in the order of c."""
    s = wp.mat33d()
    for c in range(partial.shape[0]):           # none for a plate without free dofs
        s = s + partial[c]
    out[0] = s


def rows(b0, P, out):
    wp.launch(rows_kernel, dim=out.shape, inputs=[b0, P, out], device=out.device)
    return out


def weighted(d, b, W, out):
    wp.launch(weighted_kernel, dim=d.shape[0], inputs=[d, b, wp.mat33d(*W.ravel()), out], device=out.device)
    return out


def curl(d, b, C, out):
    wp.launch(curl_kernel, dim=d.shape[0], inputs=[d, b, wp.mat33d(*C.ravel()), out], device=out.device)
    return out


def moments(d, x, b, partial, out):
    """G (3, 3) as out[0] (a device mat33d); partial: (ceil(nf / CHUNK),) mat33d scratch."""
    wp.launch(moments_partial_kernel, dim=partial.shape[0], inputs=[d, x, b, CHUNK, partial], device=out.device)
    wp.launch(chunks_sum_kernel, dim=1, inputs=[partial, out], device=out.device)
    return out
