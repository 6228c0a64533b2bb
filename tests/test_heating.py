"""Flux kernel laws (DESIGN.md section 2, 'Heating of each element'), on every device."""
import numpy as np
import pytest
import warp as wp

from thermoflex_warp.rotations import rotvec_to_matrix
from thermoflex_warp.environment.heating import PlateHeating, heating_view
from thermoflex_warp.kernels.heating import pair_view_factors, view_factor
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.environment.orbit import Environment, earth_view_factor
from types import SimpleNamespace as NS

from thermoflex_warp.constants import EARTH_RADIUS as RE

S = 1361.0
PLATE = NS(top_absorptivity=0.9, bottom_absorptivity=0.4, top_emissivity=0.8, bottom_emissivity=0.7,
           electrical_efficiency=0.0, cell_face="top")
ENV_ALL = NS(fluxes=("solar", "albedo", "earth_ir"), solar_flux=S, albedo=0.3, earth_ir=237.0)


def environment(sun=(1.0, 0.0, 0.0), r_hat=(1.0, 0.0, 0.0), f_sun=1.0, H=(RE + 500e3) / RE):
    sun = np.asarray(sun, float) / np.linalg.norm(sun)
    r_hat = np.asarray(r_hat, float) / np.linalg.norm(r_hat)
    return Environment(t=0.0, u=0.0, position=r_hat * H * RE, r_hat=r_hat, velocity=np.zeros(3), sun=sun,
                       f_sun=f_sun, albedo_factor=max(float(r_hat @ sun), 0.0), H=H)


def heater(device, plate=PLATE, env=ENV_ALL, mesh=(3, 2)):
    m = PlateMesh(1.0, 0.5, *mesh)
    return m, PlateHeating(m, plate, env, device)


def fluxes(h, env, A, deformed=False, slopes=None):
    return h.host_fluxes(h.element_fluxes(h.params(env, A, deformed), slopes))


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 89.0, 120.0, 180.0])
def test_solar_cosine_law_and_face_switching(device, theta_deg):
    """solar_top = alpha_t S f_sun max(n.s, 0), solar_bottom = alpha_b S f_sun max(-n.s, 0) (exact to round-off)."""
    env = environment(sun=(0.0, 0.0, 1.0), r_hat=(0.0, 0.0, 1.0), f_sun=0.7)
    A = rotvec_to_matrix([0.0, np.radians(theta_deg), 0.0])   # tilts the plate normal (hub z) by theta
    _, h = heater(device, env=NS(**{**ENV_ALL.__dict__, "fluxes": ("solar",)}))
    q = fluxes(h, env, A)
    c = np.cos(np.radians(theta_deg))
    np.testing.assert_allclose(q[..., 0], 0.9 * S * 0.7 * max(c, 0.0), atol=1e-9)
    np.testing.assert_allclose(q[..., 1], 0.4 * S * 0.7 * max(-c, 0.0), atol=1e-9)
    assert np.all(q[..., 2:] == 0.0)


def test_zero_in_shadow(device):
    """f_sun = 0 gives no direct sunlight; a dark sub-satellite point (r.s < 0) gives no albedo; IR stays."""
    env = environment(sun=(1.0, 0.0, 0.0), r_hat=(-1.0, 0.0, 0.0), f_sun=0.0)
    A = np.eye(3)
    _, h = heater(device)
    q = fluxes(h, env, A)
    assert np.all(q[..., 0:4] == 0.0)
    assert np.all(q[..., 4:6] >= 0.0) and np.max(q[..., 4:6]) > 0.0


@pytest.mark.parametrize("gamma_deg", [0.0, 40.0, 80.0, 100.0, 150.0, 180.0])
def test_albedo_and_ir_follow_the_view_factor(device, gamma_deg):
    """albedo = alpha A_E S F(gamma) max(r.s,0), IR = eps J_E F(gamma); bottom face uses pi - gamma."""
    H = (RE + 500e3) / RE
    env = environment(sun=(0.0, 0.0, 1.0), r_hat=(0.0, 0.0, 1.0), f_sun=1.0, H=H)   # nadir = -z
    # top normal = hub z rotated so that the angle to nadir (-z) is gamma
    A = rotvec_to_matrix([0.0, np.radians(180.0 - gamma_deg), 0.0])
    _, h = heater(device)
    q = fluxes(h, env, A)
    alt = (H - 1.0) * RE
    Ft = float(earth_view_factor(alt, np.radians(gamma_deg)))
    Fb = float(earth_view_factor(alt, np.radians(180.0 - gamma_deg)))
    np.testing.assert_allclose(q[..., 2], 0.9 * 0.3 * S * Ft, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(q[..., 3], 0.4 * 0.3 * S * Fb, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(q[..., 4], 0.8 * 237.0 * Ft, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(q[..., 5], 0.7 * 237.0 * Fb, rtol=1e-12, atol=1e-10)


def test_kernel_view_factor_matches_numpy(device):
    """The kernel's F(gamma) equals orbit.earth_view_factor over all regimes (both are the exact formula)."""
    g = np.linspace(0.0, np.pi, 4001)
    for alt in (300e3, 500e3, 2000e3, 35786e3):
        H = (RE + alt) / RE
        np.testing.assert_allclose(view_factor(np.cos(g), H, device), earth_view_factor(alt, g), rtol=1e-12, atol=1e-15)


def test_kernel_face_pair_view_factors_match_numpy(device):
    """The heating kernel's shared evaluation of a face and its back face, (F(gamma), F(pi - gamma))
    through atan2(q, L c) = pi - atan2(q, -L c), equals orbit.earth_view_factor for both faces over
    all regimes and on both sides of the limits cos(gamma) = +-1/H (the identity is exact; round-off
    of pi and of the sums allows a few 1e-16 relative)."""
    g = np.linspace(0.0, np.pi, 4001)
    for alt in (300e3, 500e3, 2000e3, 35786e3):
        H = (RE + alt) / RE
        lim = np.arccos(1.0 / H)
        gs = np.concatenate([g, lim + np.array([-1e-9, -1e-13, 0.0, 1e-13, 1e-9]),
                             np.pi - lim + np.array([-1e-9, -1e-13, 0.0, 1e-13, 1e-9])])
        F = pair_view_factors(np.cos(gs), H, device)
        np.testing.assert_allclose(F[:, 0], earth_view_factor(alt, gs), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(F[:, 1], earth_view_factor(alt, np.pi - gs), rtol=1e-12, atol=1e-15)


def test_electrical_efficiency_on_cell_face(device):
    """Cells convert eta of the absorbed sunlight (direct and albedo) on their face only; IR is unaffected."""
    env = environment(sun=(0.0, 0.0, 1.0), r_hat=(0.3, 0.0, 1.0))
    A = np.eye(3)
    _, h0 = heater(device)
    _, h1 = heater(device, plate=NS(**{**PLATE.__dict__, "electrical_efficiency": 0.25}))
    q0, q1 = fluxes(h0, env, A), fluxes(h1, env, A)
    np.testing.assert_allclose(q1[..., [0, 2]], 0.75 * q0[..., [0, 2]], rtol=1e-14)
    np.testing.assert_allclose(q1[..., [1, 3, 4, 5]], q0[..., [1, 3, 4, 5]], rtol=1e-14)


def test_coupling_models_see_their_normal(device):
    """uncoupled: nominal attitude; rigid-thermal: computed attitude; full: computed attitude + deformed normal.

    A slope field w = theta x (nodal w_x = theta) tilts the deformed normal to normalize(-theta, 0, 1):
    the full model's solar flux is alpha S n_P.s exactly, the others see the flat normal.
    """
    A_nom = np.eye(3)
    A_cmp = rotvec_to_matrix([0.0, 0.2, 0.0])
    assert heating_view("uncoupled", A_nom, A_cmp) == (A_nom, False)
    assert heating_view("rigid-thermal", A_nom, A_cmp)[0] is A_cmp
    assert heating_view("full", A_nom, A_cmp) == (A_cmp, True)
    with pytest.raises(ValueError):
        heating_view("partial", A_nom, A_cmp)
    theta = 0.3
    m, h = heater(device, env=NS(**{**ENV_ALL.__dict__, "fluxes": ("solar",)}))
    slopes = np.zeros((m.n_nodes, 4))
    slopes[:, 0] = theta * m.nodes[:, 0]
    slopes[:, 1] = theta
    wd = wp.array(slopes, dtype=wp.float64, device=device)
    sun = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    env = environment(sun=sun, r_hat=(0.0, 0.0, 1.0))
    for model, expect_deformed in (("uncoupled", False), ("rigid-thermal", False), ("full", True)):
        A, deformed = heating_view(model, A_nom, A_nom)
        q = fluxes(h, env, A, deformed, wd)
        n = np.array([-theta, 0.0, 1.0]) / np.hypot(theta, 1.0) if expect_deformed else np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(q[..., 0], 0.9 * S * max(n @ sun, 0.0), rtol=1e-12)


def test_point_fluxes_equal_element_fluxes_at_the_same_point(device):
    """The tip evaluation uses the same heating function as the quadrature points."""
    m, h = heater(device)
    st, _ = m.quadrature
    h.set_points([(4, st[1, 0], st[1, 1])])
    env = environment(sun=(0.2, 0.1, 1.0), r_hat=(0.5, 0.0, 1.0))
    A = rotvec_to_matrix([0.1, -0.4, 0.2])
    prm = h.params(env, A, False)
    np.testing.assert_allclose(h.point_fluxes(prm)[0], h.host_fluxes(h.element_fluxes(prm))[4, 1], rtol=1e-14)
