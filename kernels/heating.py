"""Absorbed environmental fluxes on the two faces of each plate element.

At each quadrature point: the local normal in plate axes, undeformed ``(0, 0, 1)`` or
deformed ``normalize(-w_x, -w_y, 1)`` from the BFS slope field, carried to inertial axes by
``R = A(q) C_BP``; then, per face (top: +n, bottom: -n), with d the nadir direction,

    solar   alpha (1 - eta) S f_sun max(n.s, 0)
    albedo  alpha (1 - eta) A_E S F(gamma) max(r_hat.s, 0)
    IR      eps J_E F(gamma),          cos(gamma) = n.d

F is the flat-face-to-sphere view factor (docs/environment.md).  ``eta`` is the electrical
share of the absorbed sunlight on the face carrying cells (zero on the other face).  The
``max(., 0)`` switch is evaluated as is (the flux is continuous, its derivative one-sided).

Output layout of the element kernel: ``out[j, q, e]`` (flux, quadrature point, element), with
j over (solar_top, solar_bottom, albedo_top, albedo_bottom, ir_top, ir_bottom), absorbed
heat [W/m^2].  The element index is the fastest one, so the threads of a warp (consecutive
elements) write consecutive addresses (coalesced stores; docs/performance.md).  The point
kernel writes ``out[i, j]``.
"""
import numpy as np
import warp as wp

from . import shape

# max_unroll 4 (Warp's default is 16): the exact albedo's 3 x 8 Gauss points, each with two
# 3-piece arc integrals, unrolled into every kernel that calls face_fluxes made a 3.5 MB cubin
# that NVRTC took 321 s to build for sm_90 (a first CUDA run waited minutes); at 4 it builds in
# 8 s (565 KB) and the CPU kernel runs as fast (0.0019 vs 0.0020 s at 128x64; docs/performance.md).
wp.set_module_options({"enable_backward": False, "max_unroll": 4})

NFLUX = 6


@wp.struct
class HeatingParams:
    """Environment and surface data of one plate at one instant (SI units)."""

    R: wp.mat33d          # plate axes -> inertial axes (A(q) C_BP)
    sun: wp.vec3d         # unit sun direction, inertial
    nadir: wp.vec3d       # unit nadir direction, inertial
    f_sun: wp.float64     # illuminated fraction of the solar disc [-]
    albedo_factor: wp.float64  # max(r_hat . s, 0) [-]
    H: wp.float64         # (R_E + alt) / R_E [-]
    inv_H2: wp.float64    # 1 / H^2, from H by make_params (no division per point)
    L: wp.float64         # sqrt(H^2 - 1), from H by make_params
    solar_flux: wp.float64  # S [W/m^2], zero when the solar flux is switched off
    albedo_flux: wp.float64  # A_E S [W/m^2], zero when albedo is off
    ir_flux: wp.float64   # J_E [W/m^2], zero when Earth IR is off
    alpha_top: wp.float64
    alpha_bottom: wp.float64
    eps_top: wp.float64
    eps_bottom: wp.float64
    eta_top: wp.float64   # electrical share of absorbed sunlight, top face
    eta_bottom: wp.float64
    deformed: int         # 1: deformed normal (full model), 0: undeformed
    albedo_exact: int     # 1: albedo by the sunlit-cap integral (albedo_model = "exact"), 0: cosine model
    # per-launch constants of the exact albedo model (make_params; unused by the cosine model)
    sun_z: wp.float64     # s . r_hat, the cosine of the sub-satellite solar zenith angle [-]
    sun_p: wp.float64     # |s - (s . r_hat) r_hat| [-]
    sun_perp: wp.vec3d    # unit horizontal sun direction at the sub-satellite point (zero if s = +-r_hat)
    cap_lam0: wp.float64  # acos(1/H), the half-angle (Earth-central) of the visible cap [rad]
    cap_scale: wp.float64  # a = (H - 1)/sqrt(H) of the substitution lambda = a sinh(v) [rad]
    cap_v0: wp.float64    # asinh(lam0 / a), the horizon in v
    cap_vs: wp.float64    # the terminator breakpoint |asin(s.r_hat)| in v, cap_v0 if outside the cap


@wp.func
def clip(x: wp.float64, lo: wp.float64, hi: wp.float64) -> wp.float64:
    return wp.min(wp.max(x, lo), hi)


@wp.func
def face_pair_view_factors(cos_g: wp.float64, H: wp.float64, inv_H2: wp.float64, L: wp.float64) -> wp.vec2d:
    """(F(cos g), F(-cos g)): the view factors of a face and of its back face, sharing the work.

    With q = sqrt(1 - H^2 c^2), L = sqrt(H^2 - 1) (q depends on cos^2 g only) and, for q >= 0,
    atan2(q, L c) = pi - atan2(q, -L c), both faces' partial-regime values come from one square
    root and two atan2 instead of two and four:
    F(-c) = [atan2(q, L) + (-c (pi - atan2(q, -L c)) - L q) / H^2] / pi.  If one face sees the
    whole Earth (c >= 1/H or c <= -1/H) the other sees none of it.  ``inv_H2`` = 1/H^2 and
    L = sqrt(H^2 - 1) come per launch (HeatingParams), not per point; the regime test
    H c >= 1 is c >= 1/H without a division.
    """
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    c = clip(cos_g, -one, one)
    Hc = H * c
    if Hc >= one:
        return wp.vec2d(c * inv_H2, zero)
    if Hc <= -one:
        return wp.vec2d(zero, -c * inv_H2)
    q = wp.sqrt(wp.max(one - Hc * Hc, zero))
    pi = wp.float64(3.141592653589793)
    inv_pi = wp.float64(0.3183098861837907)      # 1 / pi
    a = wp.atan2(q, L)
    b = wp.atan2(q, -L * c)
    Lq = L * q
    f_top = (a + (c * b - Lq) * inv_H2) * inv_pi
    f_back = (a + (-c * (pi - b) - Lq) * inv_H2) * inv_pi
    return wp.vec2d(wp.max(f_top, zero), wp.max(f_back, zero))


@wp.func
def view_factor_constants(H: wp.float64) -> wp.vec2d:
    """(1/H^2, sqrt(H^2 - 1)) of :func:`face_pair_view_factors` (make_params sets the same per launch)."""
    one = wp.float64(1.0)
    return wp.vec2d(one / (H * H), wp.sqrt(wp.max(H * H - one, wp.float64(0.0))))


@wp.func
def earth_view_factor(cos_g: wp.float64, H: wp.float64) -> wp.float64:
    """View factor from a flat face to a sphere; cos_g = n . nadir, H = r / R_E.

    Partial regime in the atan2 form (identical to DESIGN.md's asin/acos expression, with
    q = sqrt(1 - H^2 cos^2 g), L = sqrt(H^2 - 1)):
    F = [atan2(q, L) + (cos g atan2(q, -L cos g) - L q) / H^2] / pi,
    which stays accurate to round-off at both regime limits (docs/environment.md); the face's
    value of :func:`face_pair_view_factors`.
    """
    k = view_factor_constants(H)
    return face_pair_view_factors(cos_g, H, k[0], k[1])[0]


# 8-point Gauss-Legendre rule on [-1, 1]: the positive nodes and their weights (symmetric rule).
GL8_X = wp.constant(wp.vec4d(0.18343464249564978, 0.525532409916329, 0.7966664774136267, 0.9602898564975362))
GL8_W = wp.constant(wp.vec4d(0.36268378337836166, 0.3137066458778869, 0.22238103445337443, 0.10122853629037706))


@wp.func
def arc_half_width(alpha: wp.float64, beta: wp.float64) -> wp.float64:
    """Half-width w in [0, pi] of the azimuth arc |phi - phi0| < w where alpha + beta cos(phi - phi0) > 0 (beta >= 0)."""
    zero = wp.float64(0.0)
    pi = wp.float64(3.141592653589793)
    if beta <= zero:
        if alpha > zero:
            return pi
        return zero
    return wp.acos(clip(-alpha / beta, wp.float64(-1.0), wp.float64(1.0)))


@wp.func
def arc_product_integral(a1: wp.float64, b1: wp.float64, w1: wp.float64,
                         a2: wp.float64, b2: wp.float64, w2: wp.float64, D: wp.float64) -> wp.float64:
    """Integral over phi of (a1 + b1 cos phi)(a2 + b2 cos(phi - D)) on the intersection of the arcs
    |phi| < w1 and |phi - D| < w2 (mod 2 pi), where both factors are positive; D in (-pi, 2 pi].

    The second arc's copies at D - 2 pi, D, D + 2 pi are cut with [-w1, w1] (w <= pi: at most two
    pieces); on each piece the trigonometric polynomial is integrated in closed form."""
    two_pi = wp.float64(6.283185307179586)
    half = wp.float64(0.5)
    cD = wp.cos(D)
    total = wp.float64(0.0)
    for k in range(3):
        c = D + two_pi * wp.float64(k - 1)
        lo = wp.max(-w1, c - w2)
        hi = wp.min(w1, c + w2)
        if hi > lo:
            dphi = hi - lo
            total += (a1 * a2 * dphi + a1 * b2 * (wp.sin(hi - D) - wp.sin(lo - D))
                      + a2 * b1 * (wp.sin(hi) - wp.sin(lo))
                      + half * b1 * b2 * (dphi * cD + half * (wp.sin(wp.float64(2.0) * hi - D)
                                                              - wp.sin(wp.float64(2.0) * lo - D))))
    return total


@wp.func
def albedo_cap_factors(n: wp.vec3d, p: HeatingParams) -> wp.vec2d:
    """(G(n), G(-n)): the exact albedo factors of a face and its back face, E = A_E S G.

    G(n) = (1/pi) int_cap max(s.N, 0) max(n.(P - r), 0) (N.(r - P)) / |r - P|^4 dA over the cap of the
    Earth (unit sphere, r = H r_hat) visible from the satellite; N = P the ground normal.  Ground
    points by Earth-central angle lambda and azimuth phi about r_hat: s.N = s_z cos(lam) + s_p sin(lam)
    cos(phi), n.(P - r) = n_z (cos(lam) - H) + n_p sin(lam) cos(phi - D), N.(r - P) = H cos(lam) - 1,
    |r - P|^2 = 1 + H^2 - 2 H cos(lam), dA = sin(lam) dlam dphi.  The phi integral of the product of
    the two clipped cosines is closed-form (:func:`arc_product_integral`); lambda in [0, acos(1/H)] by
    lambda = a sinh(v), a = (H - 1)/sqrt(H) (the width of the 1/|r - P|^4 peak under the satellite: the
    integrand becomes smooth in v, analytic in a strip of half-width pi/2, at every altitude),
    the v range cut at the terminator ring |asin(s_z)| and at the ring where the face's plane
    becomes tangent, 8 Gauss-Legendre points on each piece (docs/environment.md).
    """
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    half = wp.float64(0.5)
    pi = wp.float64(3.141592653589793)
    inv_pi = wp.float64(0.3183098861837907)
    out = wp.vec2d(zero, zero)
    if p.sun_z <= -wp.sin(p.cap_lam0):     # the whole visible cap is dark
        return out
    r_hat = -p.nadir
    H = p.H
    nz = wp.dot(n, r_hat)
    n_perp = n - nz * r_hat
    n_p = wp.length(n_perp)
    D = wp.atan2(wp.dot(r_hat, wp.cross(p.sun_perp, n_perp)), wp.dot(p.sun_perp, n_perp))
    Db = D + pi
    # ring where the face's plane is tangent: cos(lam - delta) = H |n_z|, delta = atan2(n_p, |n_z|)
    vf = p.cap_v0
    anz = wp.abs(nz)
    if H * anz < one:
        lf = wp.atan2(n_p, anz) - wp.acos(H * anz)
        if lf > zero and lf < p.cap_lam0:
            x = lf / p.cap_scale
            vf = wp.log(x + wp.sqrt(x * x + one))     # asinh
    e1 = wp.min(vf, p.cap_vs)
    e2 = wp.max(vf, p.cap_vs)
    a = p.cap_scale
    top = zero
    bot = zero
    for piece in range(3):
        lo = zero
        hi = e1
        if piece == 1:
            lo = e1
            hi = e2
        if piece == 2:
            lo = e2
            hi = p.cap_v0
        if hi > lo:
            mid = half * (hi + lo)
            hl = half * (hi - lo)
            for j in range(8):
                jj = j % 4
                x = GL8_X[jj]
                if j >= 4:
                    x = -x
                v = mid + hl * x
                lam = a * wp.sinh(v)
                cl = wp.cos(lam)
                sl = wp.sin(lam)
                d2 = one + H * H - wp.float64(2.0) * H * cl
                g = hl * GL8_W[jj] * a * wp.cosh(v) * sl * (H * cl - one) / (d2 * d2)
                a1 = p.sun_z * cl
                b1 = p.sun_p * sl
                a2 = nz * (cl - H)
                b2 = n_p * sl
                w1 = arc_half_width(a1, b1)
                if w1 > zero:
                    w2 = arc_half_width(a2, b2)
                    top += g * arc_product_integral(a1, b1, w1, a2, b2, w2, D)
                    bot += g * arc_product_integral(a1, b1, w1, -a2, b2, pi - w2, Db)
    return wp.vec2d(wp.max(top * inv_pi, zero), wp.max(bot * inv_pi, zero))


@wp.func
def face_fluxes(n: wp.vec3d, p: HeatingParams) -> wp.spatial_vectord:
    """The six absorbed fluxes for an inertial unit normal n of the top face."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    ns = wp.dot(n, p.sun)
    nd = wp.dot(n, p.nadir)
    sun_lit = p.solar_flux * p.f_sun
    sol_t = p.alpha_top * (one - p.eta_top) * sun_lit * wp.max(ns, zero)
    sol_b = p.alpha_bottom * (one - p.eta_bottom) * sun_lit * wp.max(-ns, zero)
    F = face_pair_view_factors(nd, p.H, p.inv_H2, p.L)
    f_t = F[0]
    f_b = F[1]
    alb = p.albedo_flux * p.albedo_factor
    alb_t = p.alpha_top * (one - p.eta_top) * alb * f_t
    alb_b = p.alpha_bottom * (one - p.eta_bottom) * alb * f_b
    if p.albedo_exact != 0:
        alb_t = zero
        alb_b = zero
        if p.albedo_flux > zero:
            G = albedo_cap_factors(n, p)
            alb_t = p.alpha_top * (one - p.eta_top) * p.albedo_flux * G[0]
            alb_b = p.alpha_bottom * (one - p.eta_bottom) * p.albedo_flux * G[1]
    ir_t = p.eps_top * p.ir_flux * f_t
    ir_b = p.eps_bottom * p.ir_flux * f_b
    return wp.spatial_vectord(sol_t, sol_b, alb_t, alb_b, ir_t, ir_b)


@wp.func
def local_normal(
    wdofs: wp.array2d(dtype=wp.float64), n0: int, n1: int, n2: int, n3: int,
    s: wp.float64, t: wp.float64, a: wp.float64, b: wp.float64, inv_a: wp.float64, inv_b: wp.float64,
    p: HeatingParams,
) -> wp.vec3d:
    """Unit normal of the top face at (s, t), inertial axes; inv_a, inv_b = 1/a, 1/b (per thread)."""
    one = wp.float64(1.0)
    nP = wp.vec3d(wp.float64(0.0), wp.float64(0.0), one)
    if p.deformed != 0:
        g = shape.bfs_slope_sums(wdofs, n0, n1, n2, n3, s, t, a, b)
        gx = g[0] * inv_a
        gy = g[1] * inv_b
        inv_len = one / wp.sqrt(one + gx * gx + gy * gy)     # one division for the unit normal
        nP = wp.vec3d(-gx * inv_len, -gy * inv_len, inv_len)
    return p.R * nP


@wp.kernel
def element_fluxes_kernel(
    conn: wp.array2d(dtype=wp.int32),
    qp: wp.array2d(dtype=wp.float64),
    wdofs: wp.array2d(dtype=wp.float64),
    a: wp.float64,
    b: wp.float64,
    p: HeatingParams,
    out: wp.array3d(dtype=wp.float64),
):
    """One element per thread: fluxes at each of its quadrature points -> out[6, q, e]."""
    e = wp.tid()
    n0 = conn[e, 0]
    n1 = conn[e, 1]
    n2 = conn[e, 2]
    n3 = conn[e, 3]
    inv_a = wp.float64(1.0) / a                  # once per element, not per point
    inv_b = wp.float64(1.0) / b
    for q in range(qp.shape[0]):
        n = local_normal(wdofs, n0, n1, n2, n3, qp[q, 0], qp[q, 1], a, b, inv_a, inv_b, p)
        f = face_fluxes(n, p)
        for j in range(6):
            out[j, q, e] = f[j]


@wp.kernel
def point_fluxes_kernel(
    conn: wp.array2d(dtype=wp.int32),
    elem: wp.array(dtype=wp.int32),
    st: wp.array2d(dtype=wp.float64),
    wdofs: wp.array2d(dtype=wp.float64),
    a: wp.float64,
    b: wp.float64,
    p: HeatingParams,
    out: wp.array2d(dtype=wp.float64),
):
    """One point per thread (element index and reference coordinates) -> out[i, 6]."""
    i = wp.tid()
    e = elem[i]
    n = local_normal(wdofs, conn[e, 0], conn[e, 1], conn[e, 2], conn[e, 3], st[i, 0], st[i, 1], a, b,
                     wp.float64(1.0) / a, wp.float64(1.0) / b, p)
    f = face_fluxes(n, p)
    for j in range(6):
        out[i, j] = f[j]


@wp.kernel
def albedo_cap_kernel(normals: wp.array(dtype=wp.vec3d), p: HeatingParams, out: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    G = albedo_cap_factors(normals[i], p)
    out[i, 0] = G[0]
    out[i, 1] = G[1]


@wp.kernel
def view_factor_kernel(cos_g: wp.array(dtype=wp.float64), H: wp.float64, out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = earth_view_factor(cos_g[i], H)


@wp.kernel
def pair_view_factor_kernel(cos_g: wp.array(dtype=wp.float64), H: wp.float64, out: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    k = view_factor_constants(H)
    F = face_pair_view_factors(cos_g[i], H, k[0], k[1])
    out[i, 0] = F[0]
    out[i, 1] = F[1]


def make_params(**kw) -> HeatingParams:
    """Build a :class:`HeatingParams` from keyword values (numpy / float)."""
    p = HeatingParams()
    p.R = wp.mat33d(*np.asarray(kw["R"], dtype=np.float64).ravel())
    p.sun = wp.vec3d(*np.asarray(kw["sun"], dtype=np.float64))
    p.nadir = wp.vec3d(*np.asarray(kw["nadir"], dtype=np.float64))
    for name in ("f_sun", "albedo_factor", "H", "solar_flux", "albedo_flux", "ir_flux",
                 "alpha_top", "alpha_bottom", "eps_top", "eps_bottom", "eta_top", "eta_bottom"):
        setattr(p, name, float(kw[name]))
    p.deformed = int(kw.get("deformed", 0))
    p.inv_H2 = 1.0 / (p.H * p.H)
    p.L = float(np.sqrt(max(p.H * p.H - 1.0, 0.0)))
    set_albedo_constants(p, int(kw.get("albedo_exact", 0)), kw["sun"], -np.asarray(kw["nadir"], dtype=np.float64), p.H)
    return p


def set_albedo_constants(p: HeatingParams, exact: int, sun, r_hat, H: float):
    """The per-launch constants of the exact albedo model (:func:`albedo_cap_factors`)."""
    s = np.asarray(sun, dtype=np.float64)
    r = np.asarray(r_hat, dtype=np.float64)
    sz = float(s @ r)
    perp = s - sz * r
    sp = float(np.linalg.norm(perp))
    lam0 = float(np.arccos(min(1.0 / H, 1.0)))
    scale = (H - 1.0) / np.sqrt(H)
    v0 = float(np.arcsinh(lam0 / scale)) if scale > 0.0 else 0.0
    ls = abs(float(np.arcsin(np.clip(sz, -1.0, 1.0))))
    p.albedo_exact = int(exact)
    p.sun_z = sz
    p.sun_p = sp
    p.sun_perp = wp.vec3d(*(perp / sp if sp > 0.0 else np.zeros(3)))
    p.cap_lam0 = lam0
    p.cap_scale = float(scale) if scale > 0.0 else 1.0
    p.cap_v0 = v0
    p.cap_vs = float(np.arcsinh(ls / scale)) if 0.0 < ls < lam0 else v0


def launch_element_fluxes(conn, qp, wdofs, a, b, params, out, device):
    wp.launch(element_fluxes_kernel, dim=conn.shape[0],
              inputs=[conn, qp, wdofs, float(a), float(b), params, out], device=device)


def launch_point_fluxes(conn, elem, st, wdofs, a, b, params, out, device):
    wp.launch(point_fluxes_kernel, dim=elem.shape[0],
              inputs=[conn, elem, st, wdofs, float(a), float(b), params, out], device=device)


def albedo_cap_factors_host(normals, r_hat, sun, H, device="cpu") -> np.ndarray:
    """The kernel's exact albedo factors (G(n), G(-n)) per inertial unit normal, shape (N, 2)
    (testing and benchmarks); E = A_E S G on a face of normal n."""
    nrm = np.ascontiguousarray(np.atleast_2d(normals), dtype=np.float64)
    p = make_params(R=np.eye(3), sun=sun, nadir=-np.asarray(r_hat, dtype=np.float64), f_sun=1.0,
                    albedo_factor=max(float(np.dot(r_hat, sun)), 0.0), H=H, solar_flux=0.0, albedo_flux=1.0,
                    ir_flux=0.0, alpha_top=1.0, alpha_bottom=1.0, eps_top=0.0, eps_bottom=0.0, eta_top=0.0,
                    eta_bottom=0.0, albedo_exact=1)
    a = wp.array(nrm, dtype=wp.vec3d, device=device)
    out = wp.zeros((nrm.shape[0], 2), dtype=wp.float64, device=device)
    wp.launch(albedo_cap_kernel, dim=nrm.shape[0], inputs=[a, p, out], device=device)
    return out.numpy()


def view_factor(cos_g, H, device="cpu"):
    """Evaluate the kernel's view factor for an array of cos(gamma) (testing and benchmarks)."""
    c = wp.array(np.ascontiguousarray(cos_g, dtype=np.float64), dtype=wp.float64, device=device)
    out = wp.zeros(c.shape[0], dtype=wp.float64, device=device)
    wp.launch(view_factor_kernel, dim=c.shape[0], inputs=[c, float(H), out], device=device)
    return out.numpy()


def pair_view_factors(cos_g, H, device="cpu"):
    """The kernel's (F(c), F(-c)) per entry, as the heating kernel evaluates a face and its back."""
    c = wp.array(np.ascontiguousarray(cos_g, dtype=np.float64), dtype=wp.float64, device=device)
    out = wp.zeros((c.shape[0], 2), dtype=wp.float64, device=device)
    wp.launch(pair_view_factor_kernel, dim=c.shape[0], inputs=[c, float(H), out], device=device)
    return out.numpy()
