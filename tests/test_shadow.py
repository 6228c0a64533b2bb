"""Self-shadowing by ray casting (``[environment] self_shadowing``; docs/shading.md).

References: the shadow of a convex box on a plane is the convex hull of its vertices projected
along the sun direction (exact, penumbra-free: the sun a point at infinity); a plate bent to
w = kappa x^2 / 2 meets the ray that grazes the box's far top edge where the line and the parabola
cross (a quadratic); CPU and CUDA run the same kernel on the same float32 mesh.
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from conftest import requires_cuda
from thermoflex_warp import load_case
from thermoflex_warp.config.schema import CaseError, EnvironmentSection
from thermoflex_warp.environment.heating import PlateHeating
from thermoflex_warp.environment.shadow import SelfShadow, box_vertices
from thermoflex_warp.fe.mesh import PlateMesh, plate_axes
from thermoflex_warp.kernels import heating as kh

PLATE = NS(top_absorptivity=0.9, bottom_absorptivity=0.4, top_emissivity=0.8, bottom_emissivity=0.7,
           electrical_efficiency=0.0, cell_face="top")
SOLAR = NS(fluxes=("solar",), solar_flux=1361.0, albedo=0.3, earth_ir=237.0)
HUB = (1.0, 1.0, 1.0)
# a plate in the plane of the hub box's bottom face (z = -0.5), beside the box (x from 0.5 to 2.5)
ROOT = np.array([0.5, 0.0, -0.5])


def plate_mesh(nx, ny, root=ROOT, span=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), length=2.0, width=1.2):
    return PlateMesh(length, width, nx, ny, 2, np.asarray(root, float), plate_axes(span, normal))


def params(mesh, sun_hub, deformed=False):
    """Heating parameters with the hub attitude = identity (hub axes = inertial axes)."""
    return kh.make_params(R=mesh.C_BP, sun=np.asarray(sun_hub) / np.linalg.norm(sun_hub), nadir=(0.0, 0.0, 1.0),
                          f_sun=1.0, albedo_factor=0.0, H=1.08, solar_flux=1361.0, albedo_flux=0.0, ir_flux=0.0,
                          alpha_top=0.9, alpha_bottom=0.4, eps_top=0.8, eps_bottom=0.7, eta_top=0.0, eta_bottom=0.0,
                          deformed=int(deformed))


def quadrature_points(mesh):
    """(nq, n_elements, 2) plate-axes (x, y) of the quadrature points, in the kernel's lit[f, q, e] order."""
    st, _ = mesh.quadrature
    x0 = mesh.element_origin
    return np.stack([x0 + st[q] * np.array([mesh.a, mesh.b]) for q in range(st.shape[0])])


def box_shadow_polygon(sun, z_plane=-0.5):
    """The box's shadow on the plane z = z_plane: hull of the vertices projected along -sun (hub axes)."""
    s = np.asarray(sun, float) / np.linalg.norm(sun)
    v = box_vertices(HUB)
    p = v[:, :2] - np.outer((v[:, 2] - z_plane) / s[2], s[:2])
    hull = ConvexHull(p)
    return p[hull.vertices]                     # counter-clockwise


def clip(poly, xmin, xmax, ymin, ymax):
    """Sutherland-Hodgman: a convex polygon cut to a rectangle."""
    def cut(pts, inside, inter):
        out = []
        for i in range(len(pts)):
            a, b = pts[i - 1], pts[i]
            if inside(b):
                if not inside(a):
                    out.append(inter(a, b))
                out.append(b)
            elif inside(a):
                out.append(inter(a, b))
        return out

    def at_x(x0):
        return lambda a, b: a + (b - a) * (x0 - a[0]) / (b[0] - a[0])

    def at_y(y0):
        return lambda a, b: a + (b - a) * (y0 - a[1]) / (b[1] - a[1])
    pts = [np.asarray(p, float) for p in poly]
    for inside, inter in ((lambda p: p[0] >= xmin, at_x(xmin)), (lambda p: p[0] <= xmax, at_x(xmax)),
                          (lambda p: p[1] >= ymin, at_y(ymin)), (lambda p: p[1] <= ymax, at_y(ymax))):
        pts = cut(pts, inside, inter) if pts else pts
    return pts


def area(pts):
    if len(pts) < 3:
        return 0.0
    p = np.array(pts)
    return 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))


def inside_convex(poly, pts):
    """Signed distance-like test: min over the counter-clockwise edges of the cross product (> 0 inside)."""
    d = np.full(pts.shape[:-1], np.inf)
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        e = (b - a) / np.linalg.norm(b - a)
        d = np.minimum(d, e[0] * (pts[..., 1] - a[1]) - e[1] * (pts[..., 0] - a[0]))
    return d


SUNS = [(-1.0, 0.0, 1.0), (-1.0, 0.3, 1.0), (-0.6, -0.5, 0.4), (-2.0, 0.8, 1.0), (-0.3, 0.2, 1.0)]


@pytest.mark.parametrize("sun", SUNS)
def test_box_shadow_on_plate_matches_the_analytic_polygon(sun):
    """Reference: the shadow of the hub box on the plane of its bottom face is the convex hull of its
    8 vertices projected along the sun direction (exact for a point sun at infinity).  Every
    quadrature point farther than 1e-4 m from the hull's edges is dark inside it and lit outside,
    and the illuminated fraction (quadrature weights x element areas) differs from the exact
    1 - area(hull cut to the plate) / area(plate) by no more than the area of the elements that the
    hull's boundary cuts (those are the only ones where a point rule can miss: the quadrature's
    resolution), over two meshes."""
    poly = box_shadow_polygon(sun)
    exact = 1.0 - area(clip(poly, 0.5, 2.5, -0.6, 0.6)) / (2.0 * 1.2)
    for nx, ny in ((16, 10), (48, 30)):
        m = plate_mesh(nx, ny)
        h = PlateHeating(m, PLATE, SOLAR, "cpu")
        sh = SelfShadow([m], HUB, "cpu")
        sh.refit()
        prm = params(m, sun)
        lit = sh.shade_elements(0, h, prm)[0].numpy()
        xy = quadrature_points(m) + np.array([0.5, 0.0])          # plate (x, y) -> hub (x, y)
        d = inside_convex(poly, xy)
        clear = np.abs(d) > 1e-4
        np.testing.assert_array_equal(lit[0][clear], (d[clear] < 0).astype(float))
        assert np.all(lit[1] == 0.0)                              # the bottom faces away from the sun
        frac = sh.illuminated_fraction(0, h, prm, face="top")
        cut = 0.0
        for x0, y0 in m.element_origin:
            ae = area(clip(poly, 0.5 + x0, 0.5 + x0 + m.a, y0, y0 + m.b))
            if 1e-12 < ae < m.a * m.b - 1e-12:
                cut += m.a * m.b
        assert abs(frac - exact) <= cut / m.area + 1e-12, (nx, frac, exact, cut / m.area)
        assert 0.05 < exact < 0.95                               # the sun directions do cast a partial shadow


def test_faces_and_unshadowed_directions():
    """The lit face is the one that faces the sun (the heating's n.s): from below, the bottom face is
    all lit (the box is above the plate's plane) and the cell face (top) has fraction 0; with the
    sun ahead of the plate (+x), nothing is hidden."""
    m = plate_mesh(8, 4)
    h = PlateHeating(m, PLATE, SOLAR, "cpu")
    sh = SelfShadow([m], HUB, "cpu")
    sh.refit()
    prm = params(m, (-0.5, 0.2, -1.0))
    assert sh.illuminated_fraction(0, h, prm, face="top") == 0.0
    assert sh.illuminated_fraction(0, h, prm, face="bottom") == 1.0
    assert sh.illuminated_fraction(0, h, params(m, (1.0, 0.1, 0.4)), face="top") == 1.0


def test_solar_flux_multiplied_by_the_sunlit_indicator():
    """Heating with the shadow attached: the solar rows are the unshadowed ones times lit, exactly;
    albedo and IR rows unchanged; the point path (tip) shades like the element path."""
    env = NS(fluxes=("solar", "albedo", "earth_ir"), solar_flux=1361.0, albedo=0.3, earth_ir=237.0)
    m = plate_mesh(8, 4)
    free = PlateHeating(m, PLATE, env, "cpu")
    shaded = PlateHeating(m, PLATE, env, "cpu")
    sh = SelfShadow([m], HUB, "cpu")
    shaded.attach_shadow(sh, 0)
    sh.refit()
    prm = kh.make_params(R=m.C_BP, sun=np.array([-1.0, 0.3, 1.0]) / np.linalg.norm([-1.0, 0.3, 1.0]),
                         nadir=(0.0, 0.0, -1.0), f_sun=1.0, albedo_factor=0.5, H=1.08, solar_flux=1361.0,
                         albedo_flux=400.0, ir_flux=237.0, alpha_top=0.9, alpha_bottom=0.4, eps_top=0.8,
                         eps_bottom=0.7, eta_top=0.0, eta_bottom=0.0)
    q0 = free.element_fluxes(prm).numpy().copy()
    q1 = shaded.element_fluxes(prm).numpy()
    lit, view = (a.numpy() for a in sh.shade_elements(0, shaded, prm))
    np.testing.assert_array_equal(q1[0:2], q0[0:2] * lit)
    np.testing.assert_array_equal(q1[2:], q0[2:] * view)
    assert 0 < lit[0].sum() < lit[0].size
    pts = [(e, 0.3, 0.7) for e in range(m.n_elements)]
    free.set_points(pts)
    shaded.set_points(pts)
    p0, p1 = free.point_fluxes(prm), shaded.point_fluxes(prm)
    lp, vp = (a.numpy() for a in sh.shade_points(0, shaded, prm))
    np.testing.assert_array_equal(p1[:, 0:2], p0[:, 0:2] * lp)
    np.testing.assert_array_equal(p1[:, 2:], p0[:, 2:] * vp)
    assert 0 < lp[:, 0].sum() < m.n_elements


def bend_slopes(mesh, kappa):
    """Nodal (w, w_x, w_y, w_xy) of w = kappa x^2 / 2 (reproduced exactly by the BFS cubics)."""
    x = mesh.nodes[:, 0]
    return np.column_stack([0.5 * kappa * x ** 2, kappa * x, np.zeros_like(x), np.zeros_like(x)])


def test_refit_after_a_prescribed_bend_moves_the_shadow_edge():
    """Reference: with the sun in the x-z plane, sun = (-1, 0, c)/|.|, a plate point at plate x (hub
    x = 0.5 + x, z = -0.5 + w(x)) is dark iff its ray reaches the box face x = 0.5 below the box's
    top, -0.5 + w(x) + c x < 0.5.  Flat: the edge is at x = 1/c; bent to w = kappa x^2/2 (towards the
    sun) the edge solves kappa x^2/2 + c x - 1 = 0.  After refitting the mesh to the bend, every
    quadrature point farther than 2 mm from the predicted edge is classified by it (the mesh is the
    triangulated surface: its chord sag kappa a^2/8 ~ 1e-5 m moves the edge by ~1e-5 m), and the
    points between the two edges turn from dark to lit."""
    c, kappa = 0.8, 0.2
    m = plate_mesh(64, 2)
    h = PlateHeating(m, PLATE, SOLAR, "cpu")
    sh = SelfShadow([m], HUB, "cpu")
    sun = (-1.0, 0.0, c)
    x = quadrature_points(m)[..., 0]
    import warp as wp
    slopes = wp.array(bend_slopes(m, kappa), dtype=wp.float64, device="cpu")
    edges = {False: 1.0 / c, True: (-c + np.sqrt(c * c + 2.0 * kappa)) / kappa}
    lit = {}
    for bent in (False, True):
        sh.refit([slopes] if bent else None)
        lit[bent] = sh.shade_elements(0, h, params(m, sun, deformed=bent), slopes if bent else None)[0].numpy()[0].copy()
        clear = np.abs(x - edges[bent]) > 2e-3
        np.testing.assert_array_equal(lit[bent][clear], (x[clear] > edges[bent]).astype(float))
    between = (x > edges[True] + 2e-3) & (x < edges[False] - 2e-3)
    assert between.sum() >= 8
    assert np.all(lit[False][between] == 0.0) and np.all(lit[True][between] == 1.0)
    sh.refit(None)                                  # back to flat: the flat shadow again
    np.testing.assert_array_equal(sh.shade_elements(0, h, params(m, sun))[0].numpy()[0], lit[False])


def two_plates_scene(device):
    """Two plates (one bent, one tilted and offset so that it shades the first) and the hub box."""
    import warp as wp
    m0 = plate_mesh(24, 12)
    m1 = plate_mesh(12, 6, root=(0.5, 0.0, 0.4), span=(1.0, 0.0, 0.2) / np.linalg.norm((1.0, 0.0, 0.2)),
                    normal=(-0.2, 0.0, 1.0) / np.linalg.norm((-0.2, 0.0, 1.0)), length=1.4, width=0.8)
    sh = SelfShadow([m0, m1], HUB, device)
    sl = [wp.array(bend_slopes(m0, 0.05), dtype=wp.float64, device=device),
          wp.array(bend_slopes(m1, -0.03), dtype=wp.float64, device=device)]
    sh.refit(sl)
    hs = [PlateHeating(m, PLATE, SOLAR, device) for m in (m0, m1)]
    return sh, hs, sl, (m0, m1)


SUNS_PARITY = [(-0.7, 0.31, 0.9), (0.23, -0.4, 1.0), (-0.1, 0.05, -1.0)]


def test_upper_plate_shades_the_lower_one():
    """A panel is an occluder too: with the sun overhead the lower plate is dark under the upper one's
    footprint (its projection along the sun) and lit elsewhere outside the box's shadow."""
    sh, hs, sl, (m0, m1) = two_plates_scene("cpu")
    prm = params(m0, (0.0, 0.0, 1.0), deformed=True)
    lit = sh.shade_elements(0, hs[0], prm, sl[0])[0].numpy()[0]
    x, y = quadrature_points(m0)[..., 0], quadrature_points(m0)[..., 1]
    span1 = np.cos(np.arctan(0.2)) * 1.4              # upper plate's extent along hub x from x = 0.5
    under = (x > 0.05) & (x < span1 - 0.05) & (np.abs(y) < 0.4 - 0.02)
    outside = (x > span1 + 0.05) | (np.abs(y) > 0.4 + 0.02)
    assert np.all(lit[under] == 0.0) and np.all(lit[outside] == 1.0)


@requires_cuda
def test_cuda_ray_cast_shadows_match_cpu():
    """CPU and CUDA cast the same rays (float64 geometry cast to the same float32 mesh, the same
    any-hit test) on a scene of the hub box, a bent plate and a tilted, bent plate that shades it,
    for three sun directions: the sunlit indicators agree point for point, and the Earth-view shares
    to 1e-12 (their weights carry the devices' last-bit differences of cos and sin; one ray flipped
    would differ by ~1/64).  A ray that grazes a triangle edge to float32 round-off could differ;
    none of these directions makes one."""
    res = {}
    for d in ("cpu", "cuda:0"):
        sh, hs, sl, ms = two_plates_scene(d)
        res[d] = [tuple(a.numpy().copy() for a in sh.shade_elements(i, hs[i], params(ms[i], s, deformed=True), sl[i]))
                  for s in SUNS_PARITY for i in (0, 1)]
    for (lit_c, view_c), (lit_g, view_g) in zip(res["cpu"], res["cuda:0"]):
        np.testing.assert_array_equal(lit_c, lit_g)
        np.testing.assert_allclose(view_c, view_g, rtol=0, atol=1e-12)
    assert any(0 < r[0][0].sum() < r[0][0].size for r in res["cpu"])   # partial shadows, not a trivial scene
    assert any(np.min(r[1]) < 0.9 for r in res["cpu"])                 # and partly hidden Earth views


# ---------------------------------------------------------------------------- the Earth view (albedo, IR)
def earth_params(mesh, H, sun=(0.0, 0.6, -0.8), nadir=(0.0, 0.0, 1.0), exact=0):
    return kh.make_params(R=mesh.C_BP, sun=np.asarray(sun) / np.linalg.norm(sun), nadir=nadir, f_sun=1.0,
                          albedo_factor=0.8, H=H, solar_flux=1361.0, albedo_flux=400.0, ir_flux=237.0, alpha_top=0.9,
                          alpha_bottom=0.4, eps_top=0.8, eps_bottom=0.7, eta_top=0.0, eta_bottom=0.0, albedo_exact=exact)


@pytest.mark.parametrize("H", [1.0785, 1.3, 3.0])
def test_a_wall_through_nadir_hides_half_of_the_earth_view(H):
    """Reference (symmetry): a nadir-facing face beside a plane wall that contains the nadir direction
    (a 1000 m x 2000 m panel, so its edges are 1e-4 rad from the point's view) sees exactly half of
    its Earth view factor: the hidden half-cone mirrors the visible one, with the weight |n.d| (IR,
    cosine albedo) and, with the sun in the wall's plane, the sunlit ground's s.N (exact albedo).
    The Fibonacci estimate is within 0.02 of 1/2 at 64 rays (docs/shading.md: 0.015 measured) and
    within 0.005 at 1024; the face turned away from the Earth is left alone (share 1)."""
    m0 = plate_mesh(2, 2, root=(1.0, 0.0, 2.0), length=0.2, width=0.2)          # top face to nadir (+z)
    wall = plate_mesh(1, 1, root=(0.5, 0.0, 1.9), span=(0, 0, 1), normal=(1, 0, 0), length=1000.0, width=2000.0)
    h = PlateHeating(m0, PLATE, SOLAR, "cpu")
    for n, tol in ((64, 0.02), (1024, 0.005)):
        sh = SelfShadow([m0, wall], HUB, "cpu", earth_samples=n)
        sh.refit()
        for exact in (0, 1):
            view = sh.shade_elements(0, h, earth_params(m0, H, exact=exact))[1].numpy()
            np.testing.assert_allclose(view[[0, 2]], 0.5, atol=tol)
            np.testing.assert_array_equal(view[[1, 3]], 1.0)


def test_earth_view_estimate_error_at_64_rays():
    """The stated error of the estimate (docs/shading.md): the aluminium-plate geometry (plate on the
    hub's +x face) under three attitudes, 64 rays against 4096 (the same estimator converged, error
    ~ N^-3/4): |share difference| x F(gamma)/F(0), the flux error in units of a nadir face's full
    view, is at most 0.06 and 0.007 rms over the 512 points and both faces (0.051 and 0.0054 measured
    over 12 attitudes)."""
    from thermoflex_warp.kernels.heating import view_factor
    from thermoflex_warp.rotations import rotvec_to_matrix
    m = PlateMesh(2.0, 1.0, 16, 8, 2, np.array([0.6, 0.0, 0.0]), plate_axes((1, 0, 0), (0, 0, -1)))
    h = PlateHeating(m, PLATE, SOLAR, "cpu")
    H = 1.0785
    out = {}
    for n in (64, 4096):
        sh = SelfShadow([m], (1.2, 1.2, 1.2), "cpu", earth_samples=n)
        sh.refit()
        out[n] = []
        for rv in ((0, 0, 0), (0.3, -0.4, 0.2), (-0.5, 0.2, 0.6)):
            nadir = rotvec_to_matrix(rv).T @ np.array([0, 0, 1.0])
            nz = (m.C_BP @ np.array([0, 0, 1.0])) @ nadir
            F = view_factor(np.array([nz, -nz]), H) * H ** 2
            v = sh.shade_elements(0, h, earth_params(m, H, sun=(0.5, 0.3, -0.8), nadir=nadir, exact=1))[1].numpy()
            out[n].append(v * np.array([F[0], F[1], F[0], F[1]])[:, None, None])
    e = np.abs(np.array(out[64]) - np.array(out[4096]))
    assert e.max() <= 0.06 and np.sqrt(np.mean(e ** 2)) <= 0.007
    assert np.max(1.0 - np.array(out[4096])) > 0.3            # the hub does hide a good part of the view


# ---------------------------------------------------------------------------- the case key and the run
def test_self_shadowing_key():
    """Off by default (64 Earth rays a point once on); a non-boolean, or a ray count outside 0..4096, is a
    CaseError naming the key."""
    assert EnvironmentSection().self_shadowing is False and EnvironmentSection().earth_view_samples == 64
    with pytest.raises(CaseError) as e:
        load_case("aluminium-plate").override({"environment.earth_view_samples": -1})
    assert "environment.earth_view_samples" in str(e.value)
    case = load_case("aluminium-plate")
    assert case.override({"environment.self_shadowing": True}).environment.self_shadowing is True
    with pytest.raises(CaseError) as e:
        case.override({"environment.self_shadowing": "yes"})
    assert "environment.self_shadowing" in str(e.value)


def test_thermal_only_run_records_the_illuminated_fraction(tmp_path):
    """aluminium-plate (plate beside the hub's +x face, top face to zenith) before sunset: the hub
    shades part of the panel; panel_illuminated_fraction (time, plate) in [0, 1] with its unit and
    shape in summary.json; the element sunlit shares are ParaView cell data and the quadrature points
    a point series of their own (shadow_points.xdmf); the Earth view of the
    nadir face near the root is partly hidden by the hub (albedo and IR lower there, never higher);
    without the key the run has neither array."""
    import json
    over = {"orbit.phase_deg": 40.0, "solver.thermal_dt": 60.0, "solver.thermal_t_end": 600.0, "output.fields": True}
    from thermoflex_warp.simulation import Simulation
    base = load_case("aluminium-plate").override(over)
    off = Simulation(base, thermal_only=True).run(progress=False)
    on = Simulation(base.override({"environment.self_shadowing": True}), thermal_only=True).run(progress=False)
    assert "panel_illuminated_fraction" not in off and "element_sunlit_plate0" not in off
    f = on["panel_illuminated_fraction"]
    assert f.shape == (len(on["time"]), 1) and np.all((f >= 0) & (f <= 1)) and 0.0 < f.min() < 1.0
    np.testing.assert_allclose(f[:, 0], on["element_sunlit_plate0"][:, :, 0].mean(axis=1), rtol=0, atol=1e-15)
    assert np.all(on["element_flux_plate0"][..., 0] <= off["element_flux_plate0"][..., 0] + 1e-12)
    assert np.any(on["element_flux_plate0"][..., 0] < off["element_flux_plate0"][..., 0] - 1.0)
    # the hub also hides part of the Earth from the nadir (bottom) face near the root: albedo and IR drop there
    assert np.all(on["element_flux_plate0"][..., 2:] <= off["element_flux_plate0"][..., 2:] * (1 + 1e-14))
    ir_on, ir_off = on["element_flux_plate0"][..., 5], off["element_flux_plate0"][..., 5]
    assert np.min(ir_on / ir_off) < 0.8 and np.max(ir_on / ir_off) > 0.97
    on.save(tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["arrays"]["panel_illuminated_fraction"]["unit"] == "-"
    assert s["arrays"]["panel_illuminated_fraction"]["shape"] == "(time, plate)"
    q = on["quadrature_sunlit_plate0"]                           # (time, element, point, 2)
    assert q.shape == (len(on["time"]), 32, 4, 2) and set(np.unique(q)) <= {0.0, 1.0}
    np.testing.assert_allclose(on["element_sunlit_plate0"], q.mean(axis=2), rtol=0, atol=1e-15)
    pytest.importorskip("meshio")
    assert "sunlit_top" in (tmp_path / "fields.xdmf").read_text()
    import meshio
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "shadow_points.xdmf")) as rd:
        pts, cells = rd.read_points_cells()
        _, pdata, _ = rd.read_data(len(on["time"]) - 1)
    assert pts.shape == (32 * 4, 3) and np.all(pts[:, 0] > 0.6)          # on the panel, beside the hub's +x face
    np.testing.assert_array_equal(pdata["sunlit_top"], q[-1, :, :, 0].ravel())


def test_the_rays_see_what_the_heating_sees():
    """docs/shading.md, the geometry table: in the full model the mesh and the ray origins follow the
    deflection (a prescribed bend w = kappa x^2/2 toward zenith lifts the panel out of the hub's
    shadow), with the rigid-thermal (and uncoupled) model the plates stay flat whatever q is: the
    sunlit indicator is the flat one, bit for bit."""
    from thermoflex_warp.model import build_model
    case = load_case("aluminium-plate").override({"orbit.phase_deg": 60.0, "environment.self_shadowing": True})
    lit = {}
    for coupling in ("full", "rigid-thermal"):
        m = build_model(case, "cpu", coupling=coupling)
        fe = m.structure.bodies[0].fe
        x = m.meshes[0].nodes[:, 0]
        full = np.zeros(6 * m.meshes[0].n_nodes)
        full[0::6], full[1::6] = 0.5 * 0.2 * x ** 2, 0.2 * x
        h = m.heaters[0]
        out = []
        for q in (None, full[fe.free]):
            _, prm, sl = m.heating(0.0, m.attitude.A0, q)
            out.append(m.shadow.shade_elements(0, h, prm[0], sl[0], earth_samples=0)[0].numpy()[0].copy())
        lit[coupling] = out
    np.testing.assert_array_equal(lit["rigid-thermal"][0], lit["rigid-thermal"][1])
    np.testing.assert_array_equal(lit["full"][0], lit["rigid-thermal"][0])
    assert lit["full"][1].sum() > lit["full"][0].sum() + 4          # the bent panel rises into the light
    assert np.all(lit["full"][1] >= lit["full"][0])


def test_coupled_run_with_self_shadowing():
    """The full coupled step shades its fluxes too (a short run; the hub shades part of the panel)."""
    from thermoflex_warp.simulation import Simulation
    case = load_case("aluminium-plate").override({"orbit.phase_deg": 60.0, "environment.self_shadowing": True})
    r = Simulation(case).run(t_end=0.5, progress=False)
    f = r["panel_illuminated_fraction"][:, 0]
    assert np.all((f > 0.3) & (f < 0.8))
