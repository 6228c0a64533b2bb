"""Plate element kernels: Bogner-Fox-Schmit bending + bilinear membrane on rectangles.

Element dofs, per corner k (counter-clockwise, see shape.py): (w, w_x, w_y, w_xy, u, v),
local index 6 k + f.  Each dof has a scalar shape function psi: the BFS function of
(corner, dof) for f < 4, the bilinear function of the corner for u and v.

Laminated Kirchhoff plate (classical lamination theory, thermoflex_warp/laminate.py), curvature
kappa = -(w_xx, w_yy, 2 w_xy), membrane strain eps = (u_x, v_y, u_y + v_x); g_i = (eps_i, kappa_i)
the generalised strain of dof i:

    K  = int g_i^T [[A, B], [B, D]] g_j        (A, B, D full 3 x 3: anisotropy and B != 0 allowed)
    Kg = int grad(w)^T [[Nx, Nxy], [Nxy, Ny]] grad(w)       (geometric stiffness for given N)
    Ms = int m psi_i psi_j, m = int rho dz (all dof pairs; the mass matrix keeps the pairs of the
         same direction; the mass is carried at the reference surface)
    fT = int g_i^T (N_T, M_T),   (N_T, M_T) = sum_a (cN_a, cM_a) (T_a - T_ref u_a)

with T_a the through-thickness fields (T0, T1 of the linear model, or the layered model's
interface temperatures) and cN_a, cM_a their resultant coefficients (laminate.StackThermal).
An isotropic plate takes the free curvature -w_xx = -w_yy = alpha T1 (hot top face convex).
Integrals by 4 x 4 Gauss points (exact for every product above on rectangles).
"""
import warp as wp

from . import shape

wp.set_module_options({"enable_backward": False})

vec24d = wp.types.vector(length=24, dtype=wp.float64)


@wp.struct
class PlateProps:
    a: wp.float64        # element size along x [m]
    b: wp.float64        # element size along y [m]
    m: wp.float64        # areal mass int rho dz [kg/m^2]
    A: wp.mat33d         # membrane stiffness [N/m]
    B: wp.mat33d         # bending-membrane coupling [N]
    D: wp.mat33d         # bending stiffness [N m]
    nf: int              # through-thickness thermal fields per node


@wp.func
def strain6(i: int, dx: vec24d, dy: vec24d, dxx: vec24d, dyy: vec24d, dxy: vec24d):
    """Generalised strain (eps, kappa) of dof i's shape function: membrane (u_x, v_y, u_y + v_x) and
    curvature -(w_xx, w_yy, 2 w_xy)."""
    f = i % 6
    e = wp.vec3d()
    k = wp.vec3d()
    if f < 4:
        k = wp.vec3d(-dxx[i], -dyy[i], wp.float64(-2.0) * dxy[i])
    elif f == 4:
        e = wp.vec3d(dx[i], wp.float64(0.0), dy[i])
    else:
        e = wp.vec3d(wp.float64(0.0), dy[i], dx[i])
    return e, k


@wp.func
def strains_all(dx: vec24d, dy: vec24d, dxx: vec24d, dyy: vec24d, dxy: vec24d):
    """The components of :func:`strain6` for all 24 dofs: (eps_x, eps_y, gamma_xy, kappa_x, kappa_y,
    kappa_xy), one vec24d each."""
    e0 = vec24d()
    e1 = vec24d()
    e2 = vec24d()
    k0 = vec24d()
    k1 = vec24d()
    k2 = vec24d()
    for j in range(24):
        ej, kj = strain6(j, dx, dy, dxx, dyy, dxy)
        e0[j] = ej[0]
        e1[j] = ej[1]
        e2[j] = ej[2]
        k0[j] = kj[0]
        k1[j] = kj[1]
        k2[j] = kj[2]
    return e0, e1, e2, k0, k1, k2


@wp.func
def psi_all(s: wp.float64, t: wp.float64, a: wp.float64, b: wp.float64):
    """Values, x- and y-derivatives and xx, yy, xy second derivatives of the 24 dof shape functions."""
    v = vec24d()
    dx = vec24d()
    dy = vec24d()
    dxx = vec24d()
    dyy = vec24d()
    dxy = vec24d()
    for k in range(4):
        ix = shape.corner_x(k)
        iy = shape.corner_y(k)
        for d in range(4):
            ex = d % 2
            ey = d / 2
            hx = shape.hermite(s, a, ix, ex)
            hy = shape.hermite(t, b, iy, ey)
            hxs = shape.hermite_ds(s, a, ix, ex) / a
            hyt = shape.hermite_ds(t, b, iy, ey) / b
            i = 6 * k + d
            v[i] = hx * hy
            dx[i] = hxs * hy
            dy[i] = hx * hyt
            dxx[i] = shape.hermite_dss(s, a, ix, ex) / (a * a) * hy
            dyy[i] = hx * shape.hermite_dss(t, b, iy, ey) / (b * b)
            dxy[i] = hxs * hyt
        n = shape.bilinear(s, t, k)
        nx = shape.bilinear_ds(s, t, k) / a
        ny = shape.bilinear_dt(s, t, k) / b
        for f in range(4, 6):
            i = 6 * k + f
            v[i] = n
            dx[i] = nx
            dy[i] = ny
    return v, dx, dy, dxx, dyy, dxy


@wp.func
def is_bending(i: int) -> bool:
    return (i % 6) < 4


@wp.kernel
def constant_kernel(
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    origin: wp.array2d(dtype=wp.float64),
    p: PlateProps,
    K: wp.array3d(dtype=wp.float64),
    Ms: wp.array3d(dtype=wp.float64),
    moments: wp.array3d(dtype=wp.float64),
):
    """Stiffness K, scalar mass Ms and the first shape moments int m psi_i (1, x, y) (plate axes)."""
    e = wp.tid()
    rh = p.m
    area = p.a * p.b
    for i in range(24):
        for c in range(3):
            moments[e, c, i] = wp.float64(0.0)
        for j in range(24):
            K[e, i, j] = wp.float64(0.0)
            Ms[e, i, j] = wp.float64(0.0)
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        w = qw[q] * area
        x = origin[e, 0] + p.a * s
        y = origin[e, 1] + p.b * t
        v, dx, dy, dxx, dyy, dxy = psi_all(s, t, p.a, p.b)
        # the 24 dofs' generalised strains once a point (strain6 in the j loop cost 24x the work)
        e0, e1, e2, k0, k1, k2 = strains_all(dx, dy, dxx, dyy, dxy)
        for i in range(24):
            moments[e, 0, i] = moments[e, 0, i] + w * rh * v[i]
            moments[e, 1, i] = moments[e, 1, i] + w * rh * x * v[i]
            moments[e, 2, i] = moments[e, 2, i] + w * rh * y * v[i]
            ei = wp.vec3d(e0[i], e1[i], e2[i])
            ki = wp.vec3d(k0[i], k1[i], k2[i])
            ni = p.A * ei + p.B * ki            # (N, M) of dof i's strain
            mi = p.B * ei + p.D * ki
            for j in range(24):
                Ms[e, i, j] = Ms[e, i, j] + w * rh * v[i] * v[j]
                ej = wp.vec3d(e0[j], e1[j], e2[j])
                kj = wp.vec3d(k0[j], k1[j], k2[j])
                K[e, i, j] = K[e, i, j] + w * (wp.dot(ej, ni) + wp.dot(kj, mi))


@wp.kernel
def geometric_kernel(
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    N: wp.array3d(dtype=wp.float64),
    p: PlateProps,
    Kg: wp.array3d(dtype=wp.float64),
):
    """Geometric stiffness of the bending dofs for the stress resultants N[e, q, (Nx, Ny, Nxy)] [N/m]."""
    e = wp.tid()
    area = p.a * p.b
    for i in range(24):
        for j in range(24):
            Kg[e, i, j] = wp.float64(0.0)
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        w = qw[q] * area
        nx = N[e, q, 0]
        ny = N[e, q, 1]
        nxy = N[e, q, 2]
        v, dx, dy, dxx, dyy, dxy = psi_all(s, t, p.a, p.b)
        for i in range(24):
            if is_bending(i):
                for j in range(24):
                    if is_bending(j):
                        Kg[e, i, j] = Kg[e, i, j] + w * (nx * dx[i] * dx[j] + ny * dy[i] * dy[j]
                                                         + nxy * (dx[i] * dy[j] + dy[i] * dx[j]))


@wp.kernel
def geometric_constant_kernel(N: wp.array3d(dtype=wp.float64), G: wp.array3d(dtype=wp.float64),
                              Kg: wp.array3d(dtype=wp.float64)):
    """Kg of element e for resultants constant over it (N[e, 0, :], e.g. the centre values of
    membrane_resultants_kernel): Nx G0 + Ny G1 + Nxy G2, no shape functions re-evaluated."""
    e = wp.tid()
    nx = N[e, 0, 0]
    ny = N[e, 0, 1]
    nxy = N[e, 0, 2]
    for i in range(24):
        for j in range(24):
            Kg[e, i, j] = nx * G[0, i, j] + ny * G[1, i, j] + nxy * G[2, i, j]


@wp.kernel
def resultant_lincomb_kernel(a: wp.array3d(dtype=wp.float64), b: wp.array3d(dtype=wp.float64),
                             alpha: wp.float64, beta: wp.float64, out: wp.array3d(dtype=wp.float64)):
    """out[e, 0, :] = alpha a[e, 0, :] + beta b[e, 0, :]: element-constant resultants (the first point's
    values, as geometric_constant_kernel reads them) combined; Kg is linear in N."""
    e = wp.tid()
    for c in range(3):
        out[e, 0, c] = alpha * a[e, 0, c] + beta * b[e, 0, c]


@wp.func
def resultants_at(conn: wp.array2d(dtype=wp.int32), T: wp.array(dtype=wp.float64), tc: wp.array2d(dtype=wp.float64),
                  nf: int, e: int, s: wp.float64, t: wp.float64):
    """Thermal resultants (N_T, M_T) at (s, t) of element e: sum over the fields a of
    (cN_a, cM_a) (T_a - T_ref u_a), tc[a] = (cN_a, cM_a, T_ref u_a), T interleaved nf per node."""
    nt = wp.vec3d()
    mt = wp.vec3d()
    for a in range(nf):
        Ta = wp.float64(0.0)
        for k in range(4):
            Ta += shape.bilinear(s, t, k) * T[nf * conn[e, k] + a]
        d = Ta - tc[a, 6]
        nt += wp.vec3d(tc[a, 0], tc[a, 1], tc[a, 2]) * d
        mt += wp.vec3d(tc[a, 3], tc[a, 4], tc[a, 5]) * d
    return nt, mt


@wp.kernel
def thermal_load_kernel(
    conn: wp.array2d(dtype=wp.int32),
    T: wp.array(dtype=wp.float64),
    tc: wp.array2d(dtype=wp.float64),
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    p: PlateProps,
    f: wp.array2d(dtype=wp.float64),
    NT: wp.array3d(dtype=wp.float64),
):
    """Thermal load vector int g_i . (N_T, M_T) from the bilinear through-thickness fields
    (interleaved nodal dofs, p.nf per node), and N_T at the points.  The 24 sums run in a local
    vector, written once (the same sums in the same order as accumulating in f, which cost 24 global
    read-modify-writes a point: 1.3 ms a call at 580x290 on an H100)."""
    e = wp.tid()
    area = p.a * p.b
    acc = vec24d()
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        w = qw[q] * area
        nt, mt = resultants_at(conn, T, tc, p.nf, e, s, t)
        for c in range(3):
            NT[e, q, c] = nt[c]
        v, dx, dy, dxx, dyy, dxy = psi_all(s, t, p.a, p.b)
        for i in range(24):
            ei, ki = strain6(i, dx, dy, dxx, dyy, dxy)
            acc[i] = acc[i] + w * (wp.dot(ei, nt) + wp.dot(ki, mt))
    for i in range(24):
        f[e, i] = acc[i]


@wp.kernel
def membrane_resultants_kernel(
    conn: wp.array2d(dtype=wp.int32),
    U: wp.array(dtype=wp.float64),
    NT: wp.array3d(dtype=wp.float64),
    qp: wp.array2d(dtype=wp.float64),
    qw: wp.array(dtype=wp.float64),
    p: PlateProps,
    N: wp.array3d(dtype=wp.float64),
):
    """In-plane stress resultants of the membrane state N = A eps(u, v) - N_T [N/m], U the nodal
    structural dofs (6 per node), NT[e, q, :] the thermal resultants at the points (zeros when
    thermal strain is off).  The curvature term B kappa of a coupled laminate is left out: this
    is the prestress of the membrane solution (docs/structure.md).

    Evaluated at the element centre, where the bilinear element's strain is superconvergent (exact
    for quadratic displacements, e.g. the free expansion under a linear temperature), and used as
    a constant over the element: point values would carry O(h) spurious thermal stresses that the
    geometric stiffness of a thin plate (buckling load ~ D / L^2) magnifies."""
    e = wp.tid()
    s = wp.float64(0.5)
    t = wp.float64(0.5)
    ux = wp.float64(0.0)
    uy = wp.float64(0.0)
    vx = wp.float64(0.0)
    vy = wp.float64(0.0)
    for k in range(4):
        n = conn[e, k]
        gx = shape.bilinear_ds(s, t, k) / p.a
        gy = shape.bilinear_dt(s, t, k) / p.b
        ux += gx * U[6 * n + 4]
        uy += gy * U[6 * n + 4]
        vx += gx * U[6 * n + 5]
        vy += gy * U[6 * n + 5]
    nt = wp.vec3d()
    for q in range(qp.shape[0]):
        nt += qw[q] * wp.vec3d(NT[e, q, 0], NT[e, q, 1], NT[e, q, 2])   # the element mean = its centre value
    nn = p.A * wp.vec3d(ux, vy, uy + vx) - nt
    for q in range(qp.shape[0]):
        for c in range(3):
            N[e, q, c] = nn[c]


def launch_constant(qp, qw, origin, props, K, Ms, moments, device):
    wp.launch(constant_kernel, dim=K.shape[0], inputs=[qp, qw, origin, props, K, Ms, moments], device=device)


def launch_geometric(qp, qw, N, props, Kg, device):
    wp.launch(geometric_kernel, dim=Kg.shape[0], inputs=[qp, qw, N, props, Kg], device=device)


def geometric_units(qp, qw, props, device):
    """The element's Kg for N = (1, 0, 0), (0, 1, 0), (0, 0, 1): the point kernel on three 'elements'
    (it does not depend on where an element sits on the uniform mesh)."""
    import numpy as np
    N = np.zeros((3, qp.shape[0], 3))
    for c in range(3):
        N[c, :, c] = 1.0
    G = wp.zeros((3, 24, 24), dtype=wp.float64, device=device)
    launch_geometric(qp, qw, wp.array(N, dtype=wp.float64, device=device), props, G, device)
    return G


def launch_geometric_constant(N, G, Kg, device):
    wp.launch(geometric_constant_kernel, dim=Kg.shape[0], inputs=[N, G, Kg], device=device)


def resultant_lincomb(a, b, alpha, beta, out, device):
    wp.launch(resultant_lincomb_kernel, dim=out.shape[0], inputs=[a, b, wp.float64(alpha), wp.float64(beta), out],
              device=device)
    return out


def launch_thermal_load(conn, T, tc, qp, qw, props, f, NT, device):
    wp.launch(thermal_load_kernel, dim=conn.shape[0], inputs=[conn, T, tc, qp, qw, props, f, NT], device=device)


def launch_membrane_resultants(conn, U, NT, qp, qw, props, N, device):
    wp.launch(membrane_resultants_kernel, dim=conn.shape[0], inputs=[conn, U, NT, qp, qw, props, N], device=device)


@wp.kernel
def point_shapes_kernel(qp: wp.array2d(dtype=wp.float64), p: PlateProps, out: wp.array3d(dtype=wp.float64)):
    """Values and x-, y-derivatives of the 24 element shape functions at each quadrature point,
    out[q, i, (v, dx, dy)] (identical for every element of the uniform mesh)."""
    q = wp.tid()
    v, dx, dy, dxx, dyy, dxy = psi_all(qp[q, 0], qp[q, 1], p.a, p.b)
    for i in range(24):
        out[q, i, 0] = v[i]
        out[q, i, 1] = dx[i]
        out[q, i, 2] = dy[i]


def point_shapes(qp, props, device):
    out = wp.zeros((qp.shape[0], 24, 3), dtype=wp.float64, device=device)
    wp.launch(point_shapes_kernel, dim=qp.shape[0], inputs=[qp, props, out], device=device)
    return out.numpy()
