"""Shape functions on the unit reference square (s, t) in [0, 1]^2.

Element corners, counter-clockwise: k = 0 (0, 0), 1 (1, 0), 2 (1, 1), 3 (0, 1).
A rectangle of size a x b maps x = x0 + a s, y = y0 + b t.

Bogner-Fox-Schmit: per corner the dofs (w, w_x, w_y, w_xy) in that order; the
shape function of dof d = dx + 2 dy at corner k is Hx(s; ix, dx) Hy(t; iy, dy) with
the cubic Hermite polynomials below (slope dofs carry the element length, so the nodal
slopes are physical).
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

F64 = wp.float64


@wp.func
def corner_x(k: int) -> int:
    if k == 1 or k == 2:
        return 1
    return 0


@wp.func
def corner_y(k: int) -> int:
    if k >= 2:
        return 1
    return 0


@wp.func
def lin(s: wp.float64, i: int) -> wp.float64:
    """1-D linear function of end i (0 or 1) on [0, 1]."""
    if i == 0:
        return wp.float64(1.0) - s
    return s


@wp.func
def lin_d(i: int) -> wp.float64:
    """d/ds of :func:`lin`."""
    if i == 0:
        return wp.float64(-1.0)
    return wp.float64(1.0)


@wp.func
def bilinear(s: wp.float64, t: wp.float64, k: int) -> wp.float64:
    return lin(s, corner_x(k)) * lin(t, corner_y(k))


@wp.func
def bilinear_ds(s: wp.float64, t: wp.float64, k: int) -> wp.float64:
    return lin_d(corner_x(k)) * lin(t, corner_y(k))


@wp.func
def bilinear_dt(s: wp.float64, t: wp.float64, k: int) -> wp.float64:
    return lin(s, corner_x(k)) * lin_d(corner_y(k))


@wp.func
def hermite(s: wp.float64, a: wp.float64, i: int, d: int) -> wp.float64:
    """Cubic Hermite function on [0, 1]: end i, dof d (0 value, 1 slope in physical units)."""
    s2 = s * s
    s3 = s2 * s
    if i == 0:
        if d == 0:
            return wp.float64(1.0) - wp.float64(3.0) * s2 + wp.float64(2.0) * s3
        return a * (s - wp.float64(2.0) * s2 + s3)
    if d == 0:
        return wp.float64(3.0) * s2 - wp.float64(2.0) * s3
    return a * (s3 - s2)


@wp.func
def hermite_ds(s: wp.float64, a: wp.float64, i: int, d: int) -> wp.float64:
    """d/ds of :func:`hermite`."""
    s2 = s * s
    if i == 0:
        if d == 0:
            return wp.float64(6.0) * (s2 - s)
        return a * (wp.float64(1.0) - wp.float64(4.0) * s + wp.float64(3.0) * s2)
    if d == 0:
        return wp.float64(6.0) * (s - s2)
    return a * (wp.float64(3.0) * s2 - wp.float64(2.0) * s)


@wp.func
def hermite_dss(s: wp.float64, a: wp.float64, i: int, d: int) -> wp.float64:
    """d2/ds2 of :func:`hermite`."""
    if i == 0:
        if d == 0:
            return wp.float64(12.0) * s - wp.float64(6.0)
        return a * (wp.float64(6.0) * s - wp.float64(4.0))
    if d == 0:
        return wp.float64(6.0) - wp.float64(12.0) * s
    return a * (wp.float64(6.0) * s - wp.float64(2.0))


@wp.func
def bfs_slope_sums(
    wdofs: wp.array2d(dtype=wp.float64),
    n0: int, n1: int, n2: int, n3: int,
    s: wp.float64, t: wp.float64, a: wp.float64, b: wp.float64,
) -> wp.vec2d:
    """(a w_x, b w_y) at (s, t): the reference-coordinate derivatives (w_s, w_t) of the BFS field."""
    wx = wp.float64(0.0)
    wy = wp.float64(0.0)
    for k in range(4):
        node = n0
        if k == 1:
            node = n1
        elif k == 2:
            node = n2
        elif k == 3:
            node = n3
        ix = corner_x(k)
        iy = corner_y(k)
        for d in range(4):
            dx = d % 2
            dy = d / 2
            q = wdofs[node, d]
            wx += hermite_ds(s, a, ix, dx) * hermite(t, b, iy, dy) * q
            wy += hermite(s, a, ix, dx) * hermite_ds(t, b, iy, dy) * q
    return wp.vec2d(wx, wy)


@wp.func
def thermal_at(conn: wp.array2d(dtype=wp.int32), T: wp.array(dtype=wp.float64), e: int,
               s: wp.float64, t: wp.float64) -> wp.vec2d:
    """(T0, T1) at (s, t) of element e from the interleaved nodal thermal dofs T."""
    T0 = wp.float64(0.0)
    T1 = wp.float64(0.0)
    for k in range(4):
        nk = bilinear(s, t, k)
        n = conn[e, k]
        T0 += nk * T[2 * n]
        T1 += nk * T[2 * n + 1]
    return wp.vec2d(T0, T1)
