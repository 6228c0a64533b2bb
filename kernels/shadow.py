"""Self-shadowing: rays toward the sun and the Earth against one ``wp.Mesh`` of the hub box and every plate.

The mesh lives in hub axes [m]: the hub box (8 vertices, 12 triangles, centred on the hub's
centre of mass) and each plate's node grid (two triangles an element, split along the diagonal
from corner 0 to corner 2), its nodes at ``root + C_BP (x, y, w)`` (:func:`mesh_points_kernel`,
then ``Mesh.refit``).  ``w`` is the transverse deflection (column 0 of the BFS slope field) when
the heating sees the deformed plate, else 0.

Per quadrature point (and per chosen point) of one plate, :func:`sunlit_faces`:

- the top-face normal and its cosine to the sun ``ns = n . s`` come from
  :func:`~thermoflex_warp.kernels.heating.local_normal` with the heating's own parameters, so the
  face that receives sunlight is decided by the same number as in the heating kernel;
- the ray origin is the point on the triangulated surface (``w`` interpolated linearly on the
  element's triangle that holds (s, t): the surface the other rays hit, so a concave face never
  starts under its own triangles), moved by ``eps`` along the sun-facing normal;
- the direction is the sun in hub axes, ``C_BP R^T s`` (R = A C_BP of the heating);
- ``wp.mesh_query_ray_anyhit`` up to ``max_t``: any hit, from either side of a triangle, blocks.

Output ``lit[0, q, e]`` = 1 if the top face faces the sun and the ray reaches it (0 otherwise),
``lit[1, q, e]`` the same for the bottom face; with ``apply`` the solar components of the heating
kernel's output (rows 0 and 1 of ``flux``) are multiplied by them.

Earth view (:func:`earth_view_shares`): per point, ``n_earth`` rays toward the visible Earth disc
estimate the share of each face's albedo and IR view factor that the hub and the panels leave
(``view[4, q, e]``: albedo top, bottom, IR top, bottom); with ``apply`` flux rows 2..5 are
multiplied by them.

The mesh is float32 (Warp's ``wp.Mesh``): positions are computed in float64 and cast for the
query only.  Penumbra-free: a point is lit or not.  docs/shading.md has the method and its limits.
"""
import warp as wp

from . import heating

wp.set_module_options({"enable_backward": False})


@wp.struct
class ShadowGeometry:
    """One plate's place in the shadow mesh (hub axes, SI units)."""

    mesh: wp.uint64       # the wp.Mesh id (hub box + all plates)
    root: wp.vec3d        # root-edge midpoint [m, hub axes]
    C: wp.mat33d          # C_BP: plate axes -> hub axes
    eps: wp.float64       # origin offset along the sun-facing normal [m]
    max_t: wp.float32     # ray length [m] (longer than the scene)


@wp.func
def triangle_w(wdofs: wp.array2d(dtype=wp.float64), n0: int, n1: int, n2: int, n3: int,
               s: wp.float64, t: wp.float64) -> wp.float64:
    """w on the element's triangulated surface: linear on (n0, n1, n2) for t <= s, on (n0, n2, n3) else."""
    w0 = wdofs[n0, 0]
    w2 = wdofs[n2, 0]
    if t <= s:
        return w0 + s * (wdofs[n1, 0] - w0) + t * (w2 - wdofs[n1, 0])
    return w0 + s * (w2 - wdofs[n3, 0]) + t * (wdofs[n3, 0] - w0)


@wp.func
def to_f32(v: wp.vec3d) -> wp.vec3f:
    return wp.vec3f(wp.float32(v[0]), wp.float32(v[1]), wp.float32(v[2]))


@wp.func
def sunlit_faces(
    wdofs: wp.array2d(dtype=wp.float64), n0: int, n1: int, n2: int, n3: int,
    x0: wp.float64, y0: wp.float64, s: wp.float64, t: wp.float64, a: wp.float64, b: wp.float64,
    inv_a: wp.float64, inv_b: wp.float64, p: heating.HeatingParams, g: ShadowGeometry,
) -> wp.vec2d:
    """(top lit, bottom lit) in {0, 1} at (s, t) of an element with lower-left corner (x0, y0)."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    n = heating.local_normal(wdofs, n0, n1, n2, n3, s, t, a, b, inv_a, inv_b, p)
    ns = wp.dot(n, p.sun)
    if ns == zero:
        return wp.vec2d(zero, zero)
    side = one
    if ns < zero:
        side = -one
    w = zero
    if p.deformed != 0:
        w = triangle_w(wdofs, n0, n1, n2, n3, s, t)
    RT = wp.transpose(p.R)
    nP = RT * n                      # the normal in plate axes
    sunP = RT * p.sun                # the sun in plate axes
    xP = wp.vec3d(x0 + a * s, y0 + b * t, w) + (g.eps * side) * nP
    start = g.root + g.C * xP
    direction = g.C * sunP
    lit = one
    if wp.mesh_query_ray_anyhit(g.mesh, to_f32(start), to_f32(direction), g.max_t):
        lit = zero
    if side > zero:
        return wp.vec2d(lit, zero)
    return wp.vec2d(zero, lit)


GOLDEN_ANGLE = wp.constant(wp.float64(2.399963229728653))     # pi (3 - sqrt(5)) [rad]


@wp.func
def earth_view_shares(
    wdofs: wp.array2d(dtype=wp.float64), n0: int, n1: int, n2: int, n3: int,
    x0: wp.float64, y0: wp.float64, s: wp.float64, t: wp.float64, a: wp.float64, b: wp.float64,
    inv_a: wp.float64, inv_b: wp.float64, p: heating.HeatingParams, g: ShadowGeometry, n_samples: int,
) -> wp.vec4d:
    """(albedo top, albedo bottom, IR top, IR bottom): the share of each face's Earth view factor that
    the mesh does not hide, estimated from ``n_samples`` rays toward the visible Earth disc.

    Directions on the cone of half-angle rho0 = asin(1/H) about nadir, a Fibonacci spiral of equal
    solid angle: cos(rho_k) = 1 - u_k (1 - cos rho0), u_k = (k + 1/2)/N, phi_k = k x golden angle.
    A direction belongs to the face it is in front of (sign of n . d); its weight is |n . d| (the
    projected solid angle of the view-factor integral), times the ground's max(s . N, 0) for the exact
    albedo model (its radiance; N the ground normal where the ray meets the Earth).  The share is
    (sum of the weights of the rays that reach the Earth) / (sum of all weights), 1 where a face sees
    no sample.  Uniform radiance (the IR, and the cosine albedo model's) gives the IR share."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    n = heating.local_normal(wdofs, n0, n1, n2, n3, s, t, a, b, inv_a, inv_b, p)
    RT = wp.transpose(p.R)
    nP = RT * n
    dP = RT * p.nadir
    sP = RT * p.sun
    w = zero
    if p.deformed != 0:
        w = triangle_w(wdofs, n0, n1, n2, n3, s, t)
    base = wp.vec3d(x0 + a * s, y0 + b * t, w)
    # an orthonormal frame (e1, e2, dP) about nadir
    e1 = wp.vec3d(one, zero, zero)
    if wp.abs(dP[0]) > wp.float64(0.8):
        e1 = wp.vec3d(zero, one, zero)
    e1 = wp.normalize(e1 - wp.dot(e1, dP) * dP)
    e2 = wp.cross(dP, e1)
    H = p.H
    cos0 = p.L / H
    tot_t = zero
    vis_t = zero
    tot_b = zero
    vis_b = zero
    atot_t = zero
    avis_t = zero
    atot_b = zero
    avis_b = zero
    inv_n = one / wp.float64(n_samples)
    for k in range(n_samples):
        u = (wp.float64(k) + wp.float64(0.5)) * inv_n
        c = one - u * (one - cos0)
        sr = wp.sqrt(wp.max(one - c * c, zero))
        phi = GOLDEN_ANGLE * wp.float64(k)
        d = c * dP + sr * (wp.cos(phi) * e1 + wp.sin(phi) * e2)
        nd = wp.dot(nP, d)
        if nd != zero:
            side = one
            if nd < zero:
                side = -one
            wt = wp.abs(nd)
            mu = one
            if p.albedo_exact != 0:
                tt = H * c - wp.sqrt(wp.max(one - H * H * (one - c * c), zero))
                mu = wp.max(wp.dot(sP, tt * d - H * dP), zero)      # s . N, N = H r_hat + tt d
            start = g.root + g.C * (base + (g.eps * side) * nP)
            seen = one
            if wp.mesh_query_ray_anyhit(g.mesh, to_f32(start), to_f32(g.C * d), g.max_t):
                seen = zero
            if side > zero:
                tot_t += wt
                vis_t += wt * seen
                atot_t += wt * mu
                avis_t += wt * mu * seen
            else:
                tot_b += wt
                vis_b += wt * seen
                atot_b += wt * mu
                avis_b += wt * mu * seen
    out = wp.vec4d(one, one, one, one)
    if atot_t > zero:
        out[0] = avis_t / atot_t
    if atot_b > zero:
        out[1] = avis_b / atot_b
    if tot_t > zero:
        out[2] = vis_t / tot_t
    if tot_b > zero:
        out[3] = vis_b / tot_b
    return out


@wp.kernel
def element_shadow_kernel(
    conn: wp.array2d(dtype=wp.int32),
    xy: wp.array2d(dtype=wp.float64),
    qp: wp.array2d(dtype=wp.float64),
    wdofs: wp.array2d(dtype=wp.float64),
    a: wp.float64,
    b: wp.float64,
    p: heating.HeatingParams,
    g: ShadowGeometry,
    solar: int,
    n_earth: int,
    apply: int,
    lit: wp.array3d(dtype=wp.float64),
    view: wp.array3d(dtype=wp.float64),
    flux: wp.array3d(dtype=wp.float64),
):
    """One element per thread.  With ``solar``: lit[2, q, e] (top, bottom sunlit); with ``n_earth`` > 0:
    view[4, q, e] (albedo top/bottom, IR top/bottom shares of the Earth view); with ``apply`` the
    flux rows (solar 0:2, albedo 2:4, IR 4:6) computed here are multiplied by them."""
    e = wp.tid()
    n0 = conn[e, 0]
    n1 = conn[e, 1]
    n2 = conn[e, 2]
    n3 = conn[e, 3]
    inv_a = wp.float64(1.0) / a
    inv_b = wp.float64(1.0) / b
    x0 = xy[n0, 0]
    y0 = xy[n0, 1]
    for q in range(qp.shape[0]):
        s = qp[q, 0]
        t = qp[q, 1]
        if solar != 0:
            f = sunlit_faces(wdofs, n0, n1, n2, n3, x0, y0, s, t, a, b, inv_a, inv_b, p, g)
            lit[0, q, e] = f[0]
            lit[1, q, e] = f[1]
            if apply != 0:
                flux[0, q, e] = flux[0, q, e] * f[0]
                flux[1, q, e] = flux[1, q, e] * f[1]
        if n_earth > 0:
            v = earth_view_shares(wdofs, n0, n1, n2, n3, x0, y0, s, t, a, b, inv_a, inv_b, p, g, n_earth)
            for j in range(4):
                view[j, q, e] = v[j]
                if apply != 0:
                    flux[2 + j, q, e] = flux[2 + j, q, e] * v[j]


@wp.kernel
def point_shadow_kernel(
    conn: wp.array2d(dtype=wp.int32),
    xy: wp.array2d(dtype=wp.float64),
    elem: wp.array(dtype=wp.int32),
    st: wp.array2d(dtype=wp.float64),
    wdofs: wp.array2d(dtype=wp.float64),
    a: wp.float64,
    b: wp.float64,
    p: heating.HeatingParams,
    g: ShadowGeometry,
    solar: int,
    n_earth: int,
    apply: int,
    lit: wp.array2d(dtype=wp.float64),
    view: wp.array2d(dtype=wp.float64),
    flux: wp.array2d(dtype=wp.float64),
):
    """One point per thread: lit[i, 2], view[i, 4] and flux[i, 6] as :func:`element_shadow_kernel`."""
    i = wp.tid()
    e = elem[i]
    n0 = conn[e, 0]
    n1 = conn[e, 1]
    n2 = conn[e, 2]
    n3 = conn[e, 3]
    inv_a = wp.float64(1.0) / a
    inv_b = wp.float64(1.0) / b
    if solar != 0:
        f = sunlit_faces(wdofs, n0, n1, n2, n3, xy[n0, 0], xy[n0, 1], st[i, 0], st[i, 1], a, b, inv_a, inv_b, p, g)
        lit[i, 0] = f[0]
        lit[i, 1] = f[1]
        if apply != 0:
            flux[i, 0] = flux[i, 0] * f[0]
            flux[i, 1] = flux[i, 1] * f[1]
    if n_earth > 0:
        v = earth_view_shares(wdofs, n0, n1, n2, n3, xy[n0, 0], xy[n0, 1], st[i, 0], st[i, 1], a, b, inv_a, inv_b,
                              p, g, n_earth)
        for j in range(4):
            view[i, j] = v[j]
            if apply != 0:
                flux[i, 2 + j] = flux[i, 2 + j] * v[j]


@wp.kernel
def mesh_points_kernel(
    xy: wp.array2d(dtype=wp.float64),
    wdofs: wp.array2d(dtype=wp.float64),
    root: wp.vec3d,
    C: wp.mat33d,
    offset: int,
    points: wp.array(dtype=wp.vec3f),
):
    """One node per thread: points[offset + n] = root + C (x, y, w) in hub axes (float32)."""
    n = wp.tid()
    points[offset + n] = to_f32(root + C * wp.vec3d(xy[n, 0], xy[n, 1], wdofs[n, 0]))


def make_geometry(mesh_id, root, C, eps, max_t) -> ShadowGeometry:
    g = ShadowGeometry()
    g.mesh = mesh_id
    g.root = wp.vec3d(*[float(v) for v in root])
    g.C = wp.mat33d(*[float(v) for v in C.ravel()])
    g.eps = float(eps)
    g.max_t = float(max_t)
    return g


def launch_element_shadow(conn, xy, qp, wdofs, a, b, params, geom, solar, n_earth, apply, lit, view, flux,
                          device):
    wp.launch(element_shadow_kernel, dim=conn.shape[0],
              inputs=[conn, xy, qp, wdofs, float(a), float(b), params, geom, int(solar), int(n_earth), int(apply),
                      lit, view, flux], device=device)


def launch_point_shadow(conn, xy, elem, st, wdofs, a, b, params, geom, solar, n_earth, apply, lit, view, flux,
                        device):
    wp.launch(point_shadow_kernel, dim=elem.shape[0],
              inputs=[conn, xy, elem, st, wdofs, float(a), float(b), params, geom, int(solar), int(n_earth),
                      int(apply), lit, view, flux], device=device)


def launch_mesh_points(xy, wdofs, root, C, offset, points, device):
    wp.launch(mesh_points_kernel, dim=xy.shape[0],
              inputs=[xy, wdofs, wp.vec3d(*[float(v) for v in root]), wp.mat33d(*[float(v) for v in C.ravel()]),
                      int(offset), points], device=device)
