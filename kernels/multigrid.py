"""Vector kernels of the geometric multigrid (``thermoflex_warp/fe/multigrid.py``): one node
(a ``vec6d`` of its six structural dofs w, w_x, w_y, w_xy, u, v, or a ``vec2d`` of the membrane
multigrid's u, v) per thread, float64.  The vector operations are generic over the node's vector
type (Warp makes one overload per type at its first launch)."""
from typing import Any

import warp as wp

from .reduced import reduce_partial_kernel     # the strided row sums of row_dots' second pass

wp.set_module_options({"enable_backward": False})

#: 6 x 6 nodal block and 6-vector of the structural dofs
mat66d = wp.types.matrix(shape=(6, 6), dtype=wp.float64)
vec6d = wp.types.vector(length=6, dtype=wp.float64)
#: 2 x 2 nodal block and 2-vector of the membrane dofs u, v (fe/multigrid_membrane.py)
mat22d = wp.types.matrix(shape=(2, 2), dtype=wp.float64)
vec2d = wp.types.vector(length=2, dtype=wp.float64)


@wp.kernel
def axpy_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), alpha: wp.float64):
    """y += alpha x."""
    i = wp.tid()
    y[i] = y[i] + alpha * x[i]


@wp.kernel
def xpby_kernel(x: wp.array(dtype=Any), y: wp.array(dtype=Any), beta: wp.float64):
    """y = x + beta y."""
    i = wp.tid()
    y[i] = x[i] + beta * y[i]


def axpy(x, y, alpha):
    """y += alpha x (vec6d or vec2d arrays on one device)."""
    wp.launch(axpy_kernel, dim=x.shape[0], inputs=[x, y, wp.float64(alpha)], device=x.device)


def xpby(x, y, beta):
    """y = x + beta y."""
    wp.launch(xpby_kernel, dim=x.shape[0], inputs=[x, y, wp.float64(beta)], device=x.device)


@wp.kernel
def lincomb_kernel(a: wp.array(dtype=Any), y: wp.array(dtype=Any), z: wp.array(dtype=Any),
                   alpha: wp.float64, beta: wp.float64):
    """z = alpha a + beta y (z may be y)."""
    i = wp.tid()
    z[i] = alpha * a[i] + beta * y[i]


def lincomb(a, y, z, alpha, beta):
    """z = alpha a + beta y."""
    wp.launch(lincomb_kernel, dim=a.shape[0], inputs=[a, y, z, wp.float64(alpha), wp.float64(beta)],
              device=a.device)


@wp.kernel
def scale_kernel(x: wp.array(dtype=Any), alpha: wp.float64):
    """x *= alpha."""
    i = wp.tid()
    x[i] = alpha * x[i]


def scale(x, alpha):
    """x *= alpha."""
    wp.launch(scale_kernel, dim=x.shape[0], inputs=[x, wp.float64(alpha)], device=x.device)


@wp.kernel
def gather_blocks_kernel(values: wp.array(dtype=Any), index: wp.array(dtype=wp.int32),
                         out: wp.array(dtype=Any)):
    """out[i] = values[index[i]] (e.g. the diagonal blocks of a BSR matrix)."""
    i = wp.tid()
    out[i] = values[index[i]]


def gather_blocks(values, index, out):
    wp.launch(gather_blocks_kernel, dim=index.shape[0], inputs=[values, index, out], device=values.device)
    return out


@wp.kernel
def combine_blocks_kernel(ms: wp.array(dtype=mat66d), k: wp.array(dtype=mat66d), kg: wp.array(dtype=mat66d),
                          has_kg: int, cms: mat66d, ck: wp.float64, ckg: wp.float64,
                          rows: wp.array(dtype=wp.int32), cols: wp.array(dtype=wp.int32),
                          keep: wp.array(dtype=vec6d), out: wp.array(dtype=mat66d)):
    """One 6 x 6 block b of ``cms o Ms + ck K + ckg Kg`` (o the entrywise product; Ms, K, Kg on one BSR
    layout), constrained: the entries of held dofs (keep = 0) zeroed and 1 on their diagonal."""
    b = wp.tid()
    v = wp.cw_mul(cms, ms[b]) + ck * k[b]
    if has_kg != 0:
        v = v + ckg * kg[b]
    ki = keep[rows[b]]
    kj = keep[cols[b]]
    same = rows[b] == cols[b]
    for i in range(6):
        for j in range(6):
            v[i, j] = v[i, j] * ki[i] * kj[j]
        if same and ki[i] == wp.float64(0.0):
            v[i, i] = wp.float64(1.0)
    out[b] = v


def combine_blocks(ms, k, kg, cms, ck, ckg, rows, cols, keep, out):
    wp.launch(combine_blocks_kernel, dim=rows.shape[0],
              inputs=[ms, k, ms if kg is None else kg, 0 if kg is None else 1, mat66d(*cms.ravel()),
                      wp.float64(ck), wp.float64(ckg), rows, cols, keep, out], device=ms.device)
    return out


@wp.kernel
def membrane_blocks_kernel(values: wp.array(dtype=mat66d), out: wp.array(dtype=mat22d)):
    """out[b] = the (u, v) x (u, v) sub-block (rows and columns 4, 5) of the 6 x 6 block values[b]."""
    b = wp.tid()
    v = values[b]
    out[b] = mat22d(v[4, 4], v[4, 5], v[5, 4], v[5, 5])


# The generic kernels' overloads for both node types, declared at import: Warp then builds them with
# the module, so a first vec2d launch does not rebuild and reload the module mid-run (or mid-capture).
for _v in (vec6d, vec2d):
    _a = wp.array(dtype=_v)
    wp.overload(axpy_kernel, {"x": _a, "y": _a})
    wp.overload(xpby_kernel, {"x": _a, "y": _a})
    wp.overload(lincomb_kernel, {"a": _a, "y": _a, "z": _a})
    wp.overload(scale_kernel, {"x": _a})
for _m in (mat66d, mat22d):
    wp.overload(gather_blocks_kernel, {"values": wp.array(dtype=_m), "out": wp.array(dtype=_m)})


def membrane_blocks(values, out):
    wp.launch(membrane_blocks_kernel, dim=values.shape[0], inputs=[values, out], device=values.device)
    return out


@wp.kernel
def split_directions_kernel(x: wp.array(dtype=vec6d), ox: wp.array(dtype=vec6d), oy: wp.array(dtype=vec6d),
                            oz: wp.array(dtype=vec6d)):
    """The nodal vector x by the direction of its dofs (fe/plate.DOF_DIRECTION): u into ox, v into oy,
    w and its slopes into oz, the other entries zero."""
    i = wp.tid()
    v = x[i]
    zero = wp.float64(0.0)
    ox[i] = vec6d(zero, zero, zero, zero, v[4], zero)
    oy[i] = vec6d(zero, zero, zero, zero, zero, v[5])
    oz[i] = vec6d(v[0], v[1], v[2], v[3], zero, zero)


def split_directions(x, ox, oy, oz):
    wp.launch(split_directions_kernel, dim=x.shape[0], inputs=[x, ox, oy, oz], device=x.device)


@wp.kernel
def abs_blocks_kernel(values: wp.array(dtype=mat66d)):
    """values = |values| entrywise."""
    b = wp.tid()
    v = values[b]
    for i in range(6):
        for j in range(6):
            v[i, j] = wp.abs(v[i, j])
    values[b] = v


def abs_blocks(values):
    wp.launch(abs_blocks_kernel, dim=values.shape[0], inputs=[values], device=values.device)


@wp.kernel
def block_dots_kernel(V: wp.array2d(dtype=vec6d), w: wp.array(dtype=vec6d), stride: int,
                      out: wp.array2d(dtype=wp.float64)):
    """out[i, b] = sum over the nodes t = b, b + P, b + 2P, ... (P = stride) of V[i, t] . w[t]: partial
    inner products of the rows of V with w, consecutive threads on consecutive nodes (coalesced; summed
    in a fixed order: deterministic, no atomics)."""
    i, b = wp.tid()
    n = w.shape[0]
    s = wp.float64(0.0)
    for t in range(b, n, stride):
        s += wp.dot(V[i, t], w[t])
    out[i, b] = s


@wp.kernel
def subtract_rows_kernel(V: wp.array2d(dtype=vec6d), h: wp.array(dtype=wp.float64), k: int,
                         w: wp.array(dtype=vec6d)):
    """w -= sum_{i < k} h[i] V[i]."""
    t = wp.tid()
    acc = w[t]
    for i in range(k):
        acc = acc - h[i] * V[i, t]
    w[t] = acc


#: nodes per partial sum of row_dots (about: the partial sums are DOT_PARTS at most a row), and the
#: second pass's sums a row
DOT_CHUNK, DOT_PARTS, DOT_SECOND = 64, 4096, 32


def dot_parts(n):
    """(partials, second-pass sums) a row of row_dots for vectors of n nodes."""
    p = max(1, min(DOT_PARTS, (n + DOT_CHUNK - 1) // DOT_CHUNK))
    return p, min(DOT_SECOND, p)


def row_dots(V, k, w, out):
    """(k,) host array: the inner products of V[0..k-1] with w (``out`` a pair of (>= k, dot_parts(n))
    work arrays).  Two device passes in a fixed order, then k x DOT_SECOND sums cross to the host (the
    former one pass of 256 consecutive nodes a thread read a warp's nodes 12 kB apart: 0.47 ms a call
    at 580x290 on an H100, 47 ms of a full-model step)."""
    parts, second = out
    wp.launch(block_dots_kernel, dim=(k, parts.shape[1]), inputs=[V, w, parts.shape[1], parts], device=w.device)
    wp.launch(reduce_partial_kernel, dim=(k, second.shape[1]), inputs=[parts, second], device=w.device)
    return second.numpy()[:k].sum(axis=1)


def subtract_rows(V, h, k, w):
    wp.launch(subtract_rows_kernel, dim=w.shape[0], inputs=[V, h, int(k), w], device=w.device)
