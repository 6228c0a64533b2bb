"""Orbit, shadow, view factor and attitude frames (thermoflex_warp.environment.orbit).

References: DESIGN.md section 4 (eclipse fraction of a circular orbit, view factor against
direct integration), Montenbruck & Gill, Satellite Orbits (2000) sec. 3.4.2 (conical
shadow).  Distances in the view-factor integrals are in Earth radii (F is scale-free).
"""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import integrate
from scipy.optimize import brentq

from thermoflex_warp.constants import AU, EARTH_RADIUS, R_SUN
from thermoflex_warp.environment.orbit import (Environment, Orbit,
                                   earth_view_factor, eclipse_fraction)

RE = EARTH_RADIUS
EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------
# eclipse fraction
# --------------------------------------------------------------------------------------
def _eclipse_closed_form(alt, beta):
    r = RE + alt
    if abs(beta) >= np.arcsin(RE / r):
        return 0.0
    return np.arccos(np.sqrt(alt ** 2 + 2 * RE * alt) / (r * np.cos(beta))) / np.pi


@pytest.mark.parametrize("alt", [300e3, 500e3, 800e3, 2000e3, 20000e3])
@pytest.mark.parametrize("beta_deg", [-50.0, 0.0, 10.0, 45.0, 65.0, 80.0, 90.0])
def test_eclipse_fraction_closed_form(alt, beta_deg):
    """f = (1/pi) acos(sqrt(alt^2 + 2 R_E alt) / ((R_E + alt) cos beta)) for
    |beta| < asin(R_E/(R_E+alt)), else 0 (DESIGN.md sec. 4).  Same expression evaluated
    independently: agreement to a few ulps (tolerance 1e-14 absolute on f in [0, 1/2])."""
    f = eclipse_fraction(alt, np.radians(beta_deg))
    assert isinstance(f, float)
    assert f == pytest.approx(_eclipse_closed_form(alt, np.radians(beta_deg)), abs=1e-14)


def test_eclipse_fraction_special_values_and_broadcast():
    """beta = 0: the shadow half-angle is asin(R_E/r), f = asin(R_E/r)/pi; at and beyond the
    critical beta f = 0; altitude and beta broadcast."""
    alt = 500e3
    assert eclipse_fraction(alt, 0.0) == pytest.approx(np.arcsin(RE / (RE + alt)) / np.pi, rel=1e-14)
    bc = np.arcsin(RE / (RE + alt))
    assert eclipse_fraction(alt, bc) == 0.0
    assert eclipse_fraction(alt, -bc - 1e-9) == 0.0
    assert eclipse_fraction(alt, np.pi / 2) == 0.0
    # continuity just below the critical angle: f ~ sqrt(delta), small
    assert 0.0 < eclipse_fraction(alt, bc - 1e-10) < 1e-4
    out = eclipse_fraction(np.array([[400e3], [800e3]]), np.radians([0.0, 30.0, 85.0]))
    assert out.shape == (2, 3) and np.all(np.isfinite(out)) and np.all(out[:, 2] == 0.0)


@pytest.mark.parametrize("alt,beta_deg", [(400e3, 0.0), (500e3, 35.0), (700e3, -55.0),
                                          (500e3, 67.0), (500e3, 70.0), (1500e3, 20.0)])
def test_eclipse_fraction_against_cylindrical_scan(alt, beta_deg):
    """Brute force: sample Orbit(shadow="cylindrical").illumination at N uniformly spaced
    times over one period.  The shadow is one arc of length f*N sample spacings, which
    contains between floor(fN) and ceil(fN) samples, so |count/N - f| < 1/N.  beta = 70 deg
    at 500 km is beyond the critical 68.0 deg: no sample may be dark."""
    orb = Orbit(alt, beta_deg=beta_deg, phase_deg=17.0, shadow="cylindrical")
    N = 20000
    t = np.arange(N) * orb.period / N
    dark = np.count_nonzero(orb.illumination(t) == 0.0)
    f = eclipse_fraction(alt, np.radians(beta_deg))
    assert abs(dark / N - f) < 1.0 / N
    if abs(np.radians(beta_deg)) >= orb.beta_critical:
        assert dark == 0 and f == 0.0


# --------------------------------------------------------------------------------------
# view factor
# --------------------------------------------------------------------------------------
def _view_factor_by_integration(H, g):
    """F = (1/pi) int_cap cos1 cos2 / s^2 dA over the cap visible from the satellite
    (cos2 > 0, polar angle th < acos(1/H)) with cos1 clipped at 0, R_E = 1.

    Satellite at (0, 0, H), surface point P = (sin th cos ph, sin th sin ph, cos th),
    d = P - sat, normal n = (sin g, 0, -cos g): n.d = A cos ph + B with A = sin g sin th,
    B = cos g (H - cos th), cos2 = (H cos th - 1)/s, s^2 = (H-1)^2 + 4 H sin^2(th/2).
    cos1 > 0 is ph in [-ph0, ph0], ph0 = acos(-B/A): the clip becomes the inner limit, and
    the outer integral is split where ph0 leaves 0 or pi (kink of the outer integrand).
    Returns (F, error bound from QUADPACK's estimates)."""
    sg, cg = np.sin(g), np.cos(g)
    thmax = np.arccos(1.0 / H)
    inner_err = [0.0]

    def outer(th):
        A, B = sg * np.sin(th), cg * (H - np.cos(th))
        phi0 = (np.pi if B > 0 else 0.0) if A <= 0 else np.arccos(np.clip(-B / A, -1, 1))
        if phi0 == 0.0:
            return 0.0
        s2 = (H - 1) ** 2 + 4 * H * np.sin(th / 2) ** 2
        w = (H * np.cos(th) - 1) * np.sin(th) / s2 ** 2
        val, err = integrate.quad(lambda p: (A * np.cos(p) + B) * w, 0.0, phi0,
                                  epsabs=1e-15, epsrel=1e-13)
        inner_err[0] = max(inner_err[0], err)
        return val

    kink = lambda th: sg * np.sin(th) - abs(cg) * (H - np.cos(th))
    pts = [brentq(kink, 0.0, thmax, xtol=1e-15)] if kink(0.0) < 0.0 < kink(thmax) else None
    v, e = integrate.quad(outer, 0.0, thmax, epsabs=1e-14, epsrel=1e-12, limit=200, points=pts)
    return 2 * v / np.pi, 2 * (e + thmax * inner_err[0]) / np.pi


def _angles(H):
    gc = np.arccos(1.0 / H)
    full = [0.0, 0.5 * gc, 0.99 * gc]
    partial = list(gc + np.array([0.01, 0.25, 0.5, 0.75, 0.99]) * (np.pi - 2 * gc)) + [np.pi / 2]
    zero = [np.pi - 0.5 * gc, np.pi]
    return [("full", g) for g in full] + [("partial", g) for g in partial] + \
           [("zero", g) for g in zero]


@pytest.mark.parametrize("alt", [400e3, 2000e3, 20000e3, 36000e3])
def test_view_factor_against_cap_integration(alt):
    """Flat face to sphere (DESIGN.md sec. 2): F = cos g / H^2 (full view), the partial
    formula, 0 beyond; reference: the cap integral above.  Tolerance: QUADPACK's error
    estimate (inner and outer) plus 8 ulps of F for the evaluation round-off."""
    H = 1 + alt / RE
    for regime, g in _angles(H):
        F = earth_view_factor(alt, g)
        Fn, err = _view_factor_by_integration(H, g)
        assert abs(F - Fn) <= err + 8 * EPS * abs(Fn), (alt, regime, np.degrees(g), F, Fn)
        if regime == "full":
            assert F == pytest.approx(np.cos(g) / H ** 2, rel=4 * EPS)
        elif regime == "zero":
            assert F == 0.0 and Fn == 0.0
        else:
            assert 0.0 < F < np.cos(np.arccos(1 / H)) / H ** 2


def _view_factor_design_literal(H, g):
    """DESIGN.md's partial-regime formula written literally (asin/acos form)."""
    L = np.sqrt(H * H - 1)
    return (0.5 - np.arcsin(L / (H * np.sin(g))) / np.pi
            + (np.cos(g) * np.arccos(-L * np.cos(g) / np.sin(g))
               - L * np.sqrt(1 - H * H * np.cos(g) ** 2)) / (np.pi * H * H))


@pytest.mark.parametrize("alt", [400e3, 5000e3, 36000e3])
def test_view_factor_matches_design_formula(alt):
    """The module evaluates the partial regime in an atan2 form (docs/environment.md);
    it must equal DESIGN.md's asin/acos form.  Away from the regime limits (margin
    1e-3 rad) asin/acos have arguments at most 1 - O(1e-3) from +-1, where their
    condition number is ~1/sqrt(2e-3) ~ 20: tolerance 1e-13 absolute."""
    H = 1 + alt / RE
    gc = np.arccos(1 / H)
    g = np.linspace(gc + 1e-3, np.pi - gc - 1e-3, 201)
    np.testing.assert_allclose(earth_view_factor(alt, g), _view_factor_design_literal(H, g),
                               rtol=0, atol=1e-13)


@pytest.mark.parametrize("alt", [400e3, 2000e3, 36000e3])
def test_view_factor_continuity_limits_and_monotone(alt):
    """F(0) = 1/H^2; no NaN anywhere on [0, pi]; continuity at gamma_c = acos(1/H) (the
    partial formula's first-order sqrt terms cancel, so F is C1 there: the jump over one
    ulp of gamma is ~ulp * sin(gamma_c)/H^2) and at pi - gamma_c (F ~ delta^1.5 -> 0);
    F non-increasing in gamma and strictly decreasing where it is positive."""
    H = 1 + alt / RE
    assert earth_view_factor(alt, 0.0) == pytest.approx(1 / H ** 2, rel=2 * EPS)
    gc = np.arccos(1 / H)
    for g0, full in ((gc, True), (np.pi - gc, False)):
        gs = np.array([np.nextafter(g0, 0), g0, np.nextafter(g0, 4)])
        for k in (2, 100, 10000):  # a few ulps either side, then further
            gs = np.concatenate([gs, g0 + np.array([-k, k]) * EPS * g0])
        F = earth_view_factor(alt, gs)
        assert np.all(np.isfinite(F))
        # reference: the full-view branch cos(g)/H^2 continued (resp. 0); the partial
        # branch departs from it by O(delta^1.5) < 1e-17 for delta < 1e-11 rad
        ref = np.cos(gs) / H ** 2 if full else np.zeros_like(gs)
        np.testing.assert_allclose(F, ref, rtol=0, atol=1e-13 / H ** 3)
    g = np.linspace(0.0, np.pi, 20001)
    F = earth_view_factor(np.full_like(g, alt), g)
    assert np.all(np.isfinite(F)) and F[0] == pytest.approx(1 / H ** 2) and F[-1] == 0.0
    dF = np.diff(F)
    assert np.all(dF <= 0.0)
    assert np.all(dF[F[:-1] > 1e-9] < 0.0)
    # broadcasting
    assert earth_view_factor(np.array([400e3, 800e3])[:, None], g[None, :5]).shape == (2, 5)


# --------------------------------------------------------------------------------------
# conical vs cylindrical shadow
# --------------------------------------------------------------------------------------
def _expected_penumbra(orb):
    """Penumbra duration from the geometry alone (independent of the module's vector code
    and of the overlap formula).  Seen from the satellite the Earth's disc has radius
    b = asin(R_E/r) and the sun's a = asin(R_sun/D), a ~ 0.267 deg; the penumbra is
    b - a < c < b + a, c the separation of their centres.  With x = -r_hat.s =
    cos(beta) cos(u - pi) and the sun at AU s: D^2 = AU^2 + 2 AU r x + r^2 and
    cos c = (AU x + r)/D, so both boundaries are roots x_-+ of c(x) = b -/+ a(x)
    (brentq, xtol 1e-15), at u - pi = +-acos(x/cos beta).  Without parallax (r/AU -> 0)
    and at beta = 0 this is the sun's angular width over the orbit rate, 2a/n."""
    r, b = orb.radius, np.arcsin(RE / orb.radius)
    D = lambda x: np.sqrt(AU ** 2 + 2 * AU * r * x + r ** 2)
    c = lambda x: np.arccos((AU * x + r) / D(x))
    a = lambda x: np.arcsin(R_SUN / D(x))
    x_out = brentq(lambda x: c(x) - (b + a(x)), 0.0, 1.0, xtol=1e-15)
    x_in = brentq(lambda x: c(x) - (b - a(x)), 0.0, 1.0, xtol=1e-15)
    cb = np.cos(orb.beta)
    return (np.arccos(x_out / cb) - np.arccos(x_in / cb)) / orb.mean_motion


@pytest.mark.parametrize("beta_deg", [0.0, 40.0, -60.0])
def test_conical_shadow_regimes_and_penumbra_duration(beta_deg):
    """Montenbruck & Gill 3.4.2: f_sun = 1 in full light, 0 in the umbra, strictly
    between in the penumbra, which lasts _expected_penumbra's duration.  Tolerance: the
    brentq tolerances of both sides (1e-9 s on the times; 1e-15 on x, amplified by
    du/dx = 1/sqrt(cos^2 beta - x^2) < 10 here) -> 1e-7 s.  At beta = 0 the no-parallax
    estimate 2a/n (8.39 s at 500 km) holds to the parallax's relative size 3 r/AU."""
    orb = Orbit(500e3, beta_deg=beta_deg, phase_deg=0.0, shadow="conical")
    n, P = orb.mean_motion, orb.period
    tp = orb.penumbra_times(0.0, P)
    assert tp.shape == (4,)  # penumbra entry, umbra entry, umbra exit, penumbra exit
    # sunlit arc: noon and the quadratures are in full light, the anti-sun point is umbra
    assert np.all(orb.illumination(np.array([0.0, 0.25 * P, 0.75 * P])) == 1.0)
    assert orb.illumination(np.pi / n) == 0.0
    assert np.all(orb.illumination(np.linspace(tp[1], tp[2], 101)[1:-1]) == 0.0)
    assert np.all(orb.illumination(np.linspace(0, tp[0], 101)[:-1]) == 1.0)
    for lo, hi, sign in ((tp[0], tp[1], -1), (tp[2], tp[3], 1)):
        f = orb.illumination(np.linspace(lo, hi, 101)[1:-1])
        assert np.all((f > 0.0) & (f < 1.0))
        assert np.all(sign * np.diff(f) > 0)  # dims on entry, brightens on exit
        assert hi - lo == pytest.approx(_expected_penumbra(orb), abs=1e-7)
        if beta_deg == 0.0:
            assert 8.0 < hi - lo < 10.0
            two_a_over_n = 2 * np.arcsin(R_SUN / AU) / n
            assert hi - lo == pytest.approx(two_a_over_n, rel=3 * orb.radius / AU)
        else:
            assert hi - lo > 8.0


def test_conical_total_shadow_matches_cylindrical():
    """The cylindrical boundary c = b lies inside the penumbra b - a < c < b + a, so the
    umbra time < cylindrical eclipse time < umbra + both penumbrae, and the lost light
    int (1 - f_sun) dt equals the cylindrical eclipse time to within one penumbra
    duration (the partial overlap is nearly antisymmetric about c = b)."""
    alt, beta = 500e3, 20.0
    con = Orbit(alt, beta_deg=beta, shadow="conical")
    T_cyl = eclipse_fraction(alt, np.radians(beta)) * con.period
    tp = con.penumbra_times(0.0, con.period)
    T_umbra = tp[2] - tp[1]
    lost = T_umbra + sum(integrate.quad(lambda t: 1.0 - con.illumination(t), lo, hi,
                                        epsabs=1e-10)[0]
                         for lo, hi in ((tp[0], tp[1]), (tp[2], tp[3])))
    w = tp[1] - tp[0]
    assert T_umbra < T_cyl < tp[3] - tp[0]
    assert abs(lost - T_cyl) < w


def test_annular_and_full_light_branches():
    """Annular branch of M&G 3.4.2: when the occulting disc is smaller than the sun's
    (b < a; for the real Earth only beyond r = R_E AU/R_sun ~ 1.4e9 m, so an artificial
    1 km Earth here) and inside it (c < a - b), f = 1 - b^2/a^2."""
    tiny = Orbit(500e3, earth_radius=1.0e3, shadow="conical")  # b ~ 2e-3 rad < a
    a = np.arcsin(R_SUN / (AU + tiny.radius))
    b = np.arcsin(1.0e3 / tiny.radius)
    assert tiny.illumination(np.pi / tiny.mean_motion) == pytest.approx(1 - b * b / (a * a),
                                                                        rel=1e-6)
    assert tiny.illumination(0.0) == 1.0


# --------------------------------------------------------------------------------------
# shadow crossings
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("alt,beta_deg", [(500e3, 0.0), (500e3, 50.0), (800e3, -30.0),
                                          (500e3, 67.9), (500e3, 68.5), (400e3, 90.0)])
def test_shadow_crossings_land_on_the_jump(alt, beta_deg):
    """Crossings u = pi -/+ acos(sqrt(1 - (R_E/r)^2) / cos beta): two per period below the
    critical beta (68.03 deg at 500 km), none above; the cylindrical illumination differs
    1e-6 s before and after each (a 7.6 mm move; the crossing time carries round-off
    ~1e-12 s), and exit - entry = f P (eclipse_fraction) to 1e-9 s."""
    orb = Orbit(alt, beta_deg=beta_deg, phase_deg=123.0, shadow="cylindrical")
    t0 = 1000.0
    tc = orb.shadow_crossings(t0, t0 + orb.period)
    f = eclipse_fraction(alt, np.radians(beta_deg))
    if abs(orb.beta) < orb.beta_critical:
        assert tc.shape == (2,) and np.all(np.diff(tc) > 0) and np.all((tc > t0))
        for t in tc:
            assert orb.illumination(t - 1e-6) != orb.illumination(t + 1e-6)
        # the dark interval is the one whose midpoint is dark
        mid = 0.5 * (tc[0] + tc[1])
        dark = tc[1] - tc[0] if orb.illumination(mid) == 0.0 else orb.period - (tc[1] - tc[0])
        assert dark == pytest.approx(f * orb.period, abs=1e-9)
        # several periods: 2 per period; the interval is open (tc[0] itself excluded)
        many = orb.shadow_crossings(tc[0], tc[0] + 3 * orb.period - 1.0)
        assert many.size == 5 and many[0] > tc[0]
        np.testing.assert_allclose(many[1::2] - tc[0], orb.period * np.arange(1, 3), rtol=1e-13)
    else:
        assert tc.size == 0 and f == 0.0


# --------------------------------------------------------------------------------------
# frames, attitudes, environment
# --------------------------------------------------------------------------------------
def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_nadir_attitude_is_the_nadir_frame():
    """Columns: x along v, z = -r_hat, y = z x x = -orbit normal; proper rotation."""
    orb = Orbit(600e3, beta_deg=25.0, phase_deg=40.0)
    t = np.linspace(0.0, orb.period, 7)
    A = orb.nadir_attitude(t)
    assert A.shape == (7, 3, 3)
    r, v = orb.position(t), orb.velocity(t)
    for k in range(t.size):
        Ak = A[k]
        np.testing.assert_allclose(Ak.T @ Ak, np.eye(3), atol=1e-15)
        assert np.linalg.det(Ak) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(Ak[:, 2], -r[k] / np.linalg.norm(r[k]), atol=1e-15)
        np.testing.assert_allclose(Ak[:, 0], v[k] / np.linalg.norm(v[k]), atol=1e-15)
        np.testing.assert_allclose(Ak[:, 1], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(orb.nadir_attitude(t[2]), A[2], atol=0)


def test_orbital_rate_body_is_the_frame_rate():
    """A^T dA/dt = skew(omega_body).  Central difference with step h: the frame turns
    about one fixed axis, so A^T (A(t+h) - A(t-h))/(2h) = skew(omega) sin(nh)/(nh):
    relative error (nh)^2/6 (~2e-9 for h = 0.1 s), plus round-off eps/(nh) ~ 2e-12."""
    orb = Orbit(500e3, beta_deg=10.0, phase_deg=75.0)
    n, h = orb.mean_motion, 0.1
    w = orb.orbital_rate_body()
    assert np.allclose(w, [0.0, -n, 0.0], rtol=0, atol=0)
    for t in (0.0, 1234.5, 4000.0):
        dA = (orb.nadir_attitude(t + h) - orb.nadir_attitude(t - h)) / (2 * h)
        W = orb.nadir_attitude(t).T @ dA
        tol = n * ((n * h) ** 2 / 6 + 10 * EPS / (n * h))
        np.testing.assert_allclose(W, _skew(w), rtol=0, atol=tol)


@pytest.mark.parametrize("beta_deg", [-60.0, 0.0, 30.0, 90.0])
def test_sun_attitude(beta_deg):
    """z column = sun direction, x = (0, 1, 0) (perpendicular to the sun), proper rotation."""
    orb = Orbit(500e3, beta_deg=beta_deg)
    A = orb.sun_attitude()
    s = orb.sun_direction()
    np.testing.assert_allclose(A[:, 2], s, atol=1e-15)
    np.testing.assert_allclose(A[:, 0], [0, 1, 0], atol=0)
    np.testing.assert_allclose(A.T @ A, np.eye(3), atol=1e-15)
    assert np.linalg.det(A) == pytest.approx(1.0, abs=1e-15)
    assert np.linalg.norm(s) == pytest.approx(1.0, abs=1e-15)


def test_kinematics_and_environment():
    """Circular orbit: |r| = R_E + alt, |v| = n r, r.v = 0, n = sqrt(mu/r^3); u = 0 is
    orbit noon (r_hat . s = cos beta there); environment() is consistent with the methods;
    from_case reads a duck-typed case.orbit."""
    case = SimpleNamespace(orbit=SimpleNamespace(altitude=550e3, beta_deg=15.0, phase_deg=30.0,
                                                 earth_radius=RE, shadow="cylindrical"))
    orb = Orbit.from_case(case)
    assert orb.shadow == "cylindrical" and orb.u0 == pytest.approx(np.radians(30.0))
    r0 = RE + 550e3
    assert orb.radius == r0 and orb.period == pytest.approx(2 * np.pi * np.sqrt(r0 ** 3 / 3.986004418e14))
    t = np.linspace(0.0, 6000.0, 11)
    r, v = orb.position(t), orb.velocity(t)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), r0, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), orb.mean_motion * r0, rtol=1e-15)
    np.testing.assert_allclose(np.sum(r * v, axis=1), 0.0, atol=1e-6 * r0)
    t_noon = (2 * np.pi - orb.u0) / orb.mean_motion
    assert orb.albedo_factor(t_noon) == pytest.approx(np.cos(orb.beta), rel=1e-12)
    assert orb.illumination(t_noon) == 1.0
    e = orb.environment(2500.0)
    assert isinstance(e, Environment)
    assert e.position.shape == e.r_hat.shape == e.velocity.shape == e.sun.shape == (3,)
    assert e.f_sun == orb.illumination(2500.0) and e.H == pytest.approx(r0 / RE)
    assert e.albedo_factor == pytest.approx(max(float(e.r_hat @ e.sun), 0.0), abs=1e-15)
    assert e.u == pytest.approx(orb.angle(2500.0))
    with pytest.raises(ValueError):
        Orbit(500e3, shadow="umbral")
