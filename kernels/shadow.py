"""Self-shadowing: rays toward the sun against one ``wp.Mesh`` of the hub box and every plate.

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
kernel's output (rows 0 and 1 of ``flux``) are multiplied by them.  The mesh is float32 (Warp's
``wp.Mesh``): positions are computed in float64 and cast for the query only.  Penumbra-free: a
point is lit or not.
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
    apply: int,
    lit: wp.array3d(dtype=wp.float64),
    flux: wp.array3d(dtype=wp.float64),
):
    """One element per thread: lit[2, q, e]; with ``apply``, flux[0:2, q, e] *= lit[0:2, q, e]."""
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
        f = sunlit_faces(wdofs, n0, n1, n2, n3, x0, y0, qp[q, 0], qp[q, 1], a, b, inv_a, inv_b, p, g)
        lit[0, q, e] = f[0]
        lit[1, q, e] = f[1]
        if apply != 0:
            flux[0, q, e] = flux[0, q, e] * f[0]
            flux[1, q, e] = flux[1, q, e] * f[1]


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
    apply: int,
    lit: wp.array2d(dtype=wp.float64),
    flux: wp.array2d(dtype=wp.float64),
):
    """One point per thread: lit[i, 2]; with ``apply``, flux[i, 0:2] *= lit[i, 0:2]."""
    i = wp.tid()
    e = elem[i]
    n0 = conn[e, 0]
    f = sunlit_faces(wdofs, n0, conn[e, 1], conn[e, 2], conn[e, 3], xy[n0, 0], xy[n0, 1], st[i, 0], st[i, 1],
                     a, b, wp.float64(1.0) / a, wp.float64(1.0) / b, p, g)
    lit[i, 0] = f[0]
    lit[i, 1] = f[1]
    if apply != 0:
        flux[i, 0] = flux[i, 0] * f[0]
        flux[i, 1] = flux[i, 1] * f[1]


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


def launch_element_shadow(conn, xy, qp, wdofs, a, b, params, geom, apply, lit, flux, device):
    wp.launch(element_shadow_kernel, dim=conn.shape[0],
              inputs=[conn, xy, qp, wdofs, float(a), float(b), params, geom, int(apply), lit, flux], device=device)


def launch_point_shadow(conn, xy, elem, st, wdofs, a, b, params, geom, apply, lit, flux, device):
    wp.launch(point_shadow_kernel, dim=elem.shape[0],
              inputs=[conn, xy, elem, st, wdofs, float(a), float(b), params, geom, int(apply), lit, flux],
              device=device)


def launch_mesh_points(xy, wdofs, root, C, offset, points, device):
    wp.launch(mesh_points_kernel, dim=xy.shape[0],
              inputs=[xy, wdofs, wp.vec3d(*[float(v) for v in root]), wp.mat33d(*[float(v) for v in C.ravel()]),
                      int(offset), points], device=device)
