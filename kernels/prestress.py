"""Kernels of the reduced thermal-prestress operator's device build (``structure/prestress_device.py``).

One thread per (element, mode pair) or (mode pair, node), float64.  The element tables (the bilinear
corner functions and their derivatives at the quadrature points and at the centre) are the same for
every element of the uniform plate mesh.  Element contributions go to (element, corner) rows and are
summed per node by :func:`gather_nodes_kernel` over the node's elements in a fixed order (no atomics:
deterministic, the same on "cpu" and "cuda:0").
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

vec6d = wp.types.vector(length=6, dtype=wp.float64)


@wp.kernel
def point_slopes_kernel(Phi: wp.array2d(dtype=wp.float64), dofs: wp.array2d(dtype=wp.int32),
                        P: wp.array3d(dtype=wp.float64), Gx: wp.array3d(dtype=wp.float64),
                        Gy: wp.array3d(dtype=wp.float64)):
    """G[e, q, m] = (w_x, w_y) of mode m (Phi: full dofs x modes) at point q of element e, from the
    element's bending dofs (local l with l mod 6 < 4) and the shape table P[q, l] = (N, N_x, N_y)."""
    e, q, m = wp.tid()
    gx = wp.float64(0.0)
    gy = wp.float64(0.0)
    for c in range(4):
        for k in range(4):
            l = 6 * c + k
            v = Phi[dofs[e, l], m]
            gx += P[q, l, 1] * v
            gy += P[q, l, 2] * v
    Gx[e, q, m] = gx
    Gy[e, q, m] = gy


@wp.kernel
def pair_products_kernel(Gx: wp.array3d(dtype=wp.float64), Gy: wp.array3d(dtype=wp.float64),
                         w: wp.array(dtype=wp.float64), pm: wp.array(dtype=wp.int32), pn: wp.array(dtype=wp.int32),
                         S: wp.array3d(dtype=wp.float64)):
    """S[p, e] = sum_q w_q (Gx_m Gx_n, Gy_m Gy_n, Gx_m Gy_n + Gy_m Gx_n), (m, n) = pair p, G the
    modes' slopes at the element's points (e, q, mode)."""
    e, p = wp.tid()
    m, n = pm[p], pn[p]
    sxx = wp.float64(0.0)
    syy = wp.float64(0.0)
    sxy = wp.float64(0.0)
    for q in range(Gx.shape[1]):
        gxm, gxn, gym, gyn = Gx[e, q, m], Gx[e, q, n], Gy[e, q, m], Gy[e, q, n]
        sxx += w[q] * gxm * gxn
        syy += w[q] * gym * gyn
        sxy += w[q] * gxm * gyn + w[q] * gym * gxn
    S[p, e, 0] = sxx
    S[p, e, 1] = syy
    S[p, e, 2] = sxy


@wp.kernel
def membrane_load_kernel(S: wp.array3d(dtype=wp.float64), A: wp.mat33d, dxc: wp.array(dtype=wp.float64),
                         dyc: wp.array(dtype=wp.float64), gu: wp.array2d(dtype=wp.float64),
                         gv: wp.array2d(dtype=wp.float64)):
    """The element's part of g = B_c^T A S (B_c the centre strains of the bilinear u, v): rows
    (4 e + corner), columns pairs."""
    e, p = wp.tid()
    s = A * wp.vec3d(S[p, e, 0], S[p, e, 1], S[p, e, 2])
    for c in range(4):
        gu[4 * e + c, p] = dxc[c] * s[0] + dyc[c] * s[2]
        gv[4 * e + c, p] = dyc[c] * s[1] + dxc[c] * s[2]


@wp.kernel
def gather_nodes_kernel(src: wp.array2d(dtype=wp.float64), adj: wp.array2d(dtype=wp.int32),
                        out: wp.array2d(dtype=wp.float64)):
    """out[p, node] = sum of src[r, p] over the node's (element, corner) rows r = adj[node, :] (-1: none)."""
    p, node = wp.tid()
    s = wp.float64(0.0)
    for i in range(adj.shape[1]):
        r = adj[node, i]
        if r >= 0:
            s += src[r, p]
    out[p, node] = s


@wp.kernel
def membrane_rhs_block_kernel(gu: wp.array2d(dtype=wp.float64), gv: wp.array2d(dtype=wp.float64), p0: int,
                              keep_u: wp.array(dtype=wp.float64), keep_v: wp.array(dtype=wp.float64),
                              B: wp.array2d(dtype=vec6d)):
    """Column j of B: the nodal right-hand side of pair p0 + j, (0, 0, 0, 0, g_u, g_v), zero at the held
    membrane dofs, and zero past the last pair."""
    node, j = wp.tid()
    zero = wp.float64(0.0)
    p = p0 + j
    if p < gu.shape[0]:
        B[node, j] = vec6d(zero, zero, zero, zero, gu[p, node] * keep_u[node], gv[p, node] * keep_v[node])
    else:
        B[node, j] = vec6d()


@wp.kernel
def store_membrane_block_kernel(X: wp.array2d(dtype=vec6d), p0: int, Z: wp.array3d(dtype=wp.float64)):
    """Z[p0 + j] = the membrane part (u, v) of column j of X, for the pairs p0 + j that exist."""
    node, j = wp.tid()
    p = p0 + j
    if p < Z.shape[0]:
        Z[p, node, 0] = X[node, j][4]
        Z[p, node, 1] = X[node, j][5]


@wp.kernel
def prestress_element_kernel(conn: wp.array2d(dtype=wp.int32), Z: wp.array3d(dtype=wp.float64),
                             S: wp.array3d(dtype=wp.float64), shp: wp.array3d(dtype=wp.float64),
                             w: wp.array(dtype=wp.float64), w_ref: wp.array(dtype=wp.float64),
                             cN: wp.array2d(dtype=wp.float64), he: wp.array3d(dtype=wp.float64)):
    """The element's part of H_a[p] = I^T (cN_a . [w eps(z_p) - w_ref S_e,p]) over its points: rows
    (4 e + corner) of he[a], column p.  shp[q, c] = (N_c, N_c,x, N_c,y) of the bilinear corner c."""
    e, p = wp.tid()
    zu = wp.vec4d(Z[p, conn[e, 0], 0], Z[p, conn[e, 1], 0], Z[p, conn[e, 2], 0], Z[p, conn[e, 3], 0])
    zv = wp.vec4d(Z[p, conn[e, 0], 1], Z[p, conn[e, 1], 1], Z[p, conn[e, 2], 1], Z[p, conn[e, 3], 1])
    for a in range(cN.shape[0]):
        for c in range(4):
            he[a, 4 * e + c, p] = wp.float64(0.0)
    for q in range(shp.shape[0]):
        ux = wp.float64(0.0)
        uy = wp.float64(0.0)
        vx = wp.float64(0.0)
        vy = wp.float64(0.0)
        for c in range(4):
            ux += shp[q, c, 1] * zu[c]
            uy += shp[q, c, 2] * zu[c]
            vx += shp[q, c, 1] * zv[c]
            vy += shp[q, c, 2] * zv[c]
        P0 = w[q] * ux - w_ref[q] * S[p, e, 0]
        P1 = w[q] * vy - w_ref[q] * S[p, e, 1]
        P2 = w[q] * (uy + vx) - w_ref[q] * S[p, e, 2]
        for a in range(cN.shape[0]):
            val = cN[a, 0] * P0 + cN[a, 1] * P1 + cN[a, 2] * P2
            for c in range(4):
                he[a, 4 * e + c, p] += val * shp[q, c, 0]
