"""The stability analysis with the hub free or under its PD law (issue 16 item 2; DESIGN.md section 2
'Stability'): the rigid coordinates eliminated by momentum conservation, checked against the
unreduced system, the free-floating modes and the coupled transients of the free and the controlled
satellite."""
import json

import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.analysis.modes import free_floating_frequencies
from thermoflex_warp.analysis.stability import StabilityModel, perturbed_steady_run, stability
from thermoflex_warp.cli import main
from thermoflex_warp.errors import CaseError

#: the thermal-flutter panel (2 m x 0.5 m x 1.4 mm polyimide, ~2 kg) on a light hub (10 kg, 4 kg m^2),
#: mesh 8 x 2 (the analysis and the transients share it): the hub's rotation and translation change
#: the flutter mode (0.079 -> 0.10 Hz) and its growth (0.0076 -> 0.0049 1/s at b_K = 2 ms) far beyond
#: the tolerances below
LIGHT_HUB = {"hub.mass": 10.0, "hub.inertia": [[4.0, 0, 0], [0, 4.0, 0], [0, 0, 4.0]],
             "damping.rayleigh_stiffness": 0.002, "plate.0.mesh": [8, 2]}


def light_case(**extra):
    case = load_case("thermal-flutter")
    return case.override({**LIGHT_HUB, "attitude.target": list(case.attitude.initial), **extra})


def envelope_rate(t, eta, after):
    """Slope of log|eta| at its peaks after time ``after`` [1/s]."""
    peaks = [i for i in range(1, len(eta) - 1) if abs(eta[i]) >= abs(eta[i - 1]) and abs(eta[i]) >= abs(eta[i + 1])
             and t[i] > after]
    return np.polyfit(t[peaks], np.log(np.abs(eta[peaks])), 1)[0]


def transient(case, attitude, periods, frequency):
    sim, phi, q_ss = perturbed_steady_run(case, attitude=attitude)
    M = sim.model.structure.M_ff
    dt, t, eta = case.solver.dt, [], []
    for _ in range(int(round(periods / (frequency * dt)))):
        s = sim.step(dt)
        t.append(s.t)
        eta.append(phi @ (M @ (s.q - q_ss)))
    t, eta = np.array(t), np.array(eta)
    ups = [t[i] for i in range(1, len(eta)) if eta[i - 1] < 0 <= eta[i]]
    return t, eta, (len(ups) - 1) / (ups[-1] - ups[0])


@pytest.mark.parametrize("attitude, zeros", [("free", 12), ("controlled", 6)])
def test_reduced_spectrum_is_the_unreduced_one_less_the_rigid_zeros(attitude, zeros):
    """Momentum conservation of the coordinates without stiffness, M_ee x_e'' + M_ek x_k'' = 0, removes
    them exactly: the unreduced first-order system (all six rigid coordinates) has the reduced one's
    eigenvalues plus ``zeros`` zero eigenvalues (2x2 Jordan blocks: numerically up to ~sqrt(eps |A|) = 1e-5
    at |A| ~ 1e6 1/s, below the slowest physical rate, the mean temperature's ~5e-4 1/s).  The reduced eigenvalues are found in the
    unreduced set to 1e-7 relative (the conditioning of the elastic modes' eigenvalues)."""
    case = light_case(**{"attitude.kp": 4.0, "attitude.kd": 1.0})
    m = StabilityModel(case, attitude=attitude)
    m.steady()
    m.operators()
    assert m.rigid_zero_eigenvalues == zeros
    red = np.linalg.eigvals(m.system(0.0, 0.002))
    full = np.linalg.eigvals(m.system(0.0, 0.002, unreduced=True))
    assert full.size == red.size + zeros
    scale = np.abs(full).max()
    order = np.argsort(np.abs(full))
    jordan = 10 * np.sqrt(np.finfo(float).eps * scale)
    assert np.abs(full[order[zeros - 1]]) < jordan < np.abs(full[order[zeros]])
    for lam in red:
        assert np.min(np.abs(full - lam)) <= 1e-7 * max(abs(lam), 1e-3 * scale)


def test_free_hub_mass_gives_the_free_floating_frequencies():
    """With no thermal load (expansion 0: q* = 0, no prestress) the free hub's reduced mass M_r and the
    stiffness K give the free-floating satellite's frequencies of ``thermoflex modes`` (its own assembly:
    the 6 + nf mass matrix with the rigid zeros dropped, shift-invert) to round-off -- 1e-6: the
    elimination, shift-invert and a dense QZ of the singular pencil agree to ~3e-8 here -- and lie above
    the clamped ones."""
    inert = {"type": "isotropic", "density": 1420.0, "youngs_modulus": 2.5e9, "poisson_ratio": 0.34,
             "expansion": 0.0, "conductivity": 0.12, "conductivity_z": 0.12, "specific_heat": 1090.0}
    case = light_case(**{"materials.inert": inert,
                         "plate.0.layup": [{"material": "inert", "thickness": 1.4e-3}]})
    m = StabilityModel(case, attitude="free")
    m.steady()
    m.operators()
    from scipy.linalg import eigh
    w2 = eigh(m.K, 0.5 * (m.Mr + m.Mr.T), eigvals_only=True, subset_by_index=[0, 3])
    ref = free_floating_frequencies(m.st, 4)
    np.testing.assert_allclose(np.sqrt(w2) / (2 * np.pi), ref, rtol=1e-6)
    clamped = m.st.bodies[0].fe.clamped_modes(1)[0][0]
    assert ref[0] > 1.2 * clamped


def test_free_hub_growth_rate_matches_a_free_transient():
    """Coupled transient of the free satellite (full model, zero momentum) from the steady state plus a
    small first-mode deflection, the hub turned by the rotation zero angular momentum gives it: the
    modal amplitude oscillates at the free analysis' frequency and grows at its rate.  h = 0.1 s,
    w h = 0.064: the generalised-alpha period error ~(w h)^2/12 = 3e-4 and its algorithmic damping
    ~(w h)^3 w / 8 ~ 2e-5 1/s (0.4 % of the rate), the thermal scheme's phase ~(h/tau)^2 = 2e-3: 2 % on
    the rate (and the envelope fit over five periods), 0.5 % on the frequency.  The held hub's figures
    (0.079 Hz, 0.0076 1/s) are far outside both: the test sees the hub's motion."""
    case = light_case()
    free = stability(case, attitude="free")
    held = stability(case)
    assert free["attitude"] == "free" and free["rigid_zero_eigenvalues"] == 12
    assert free["max_growth_rate"] > 0
    assert abs(held["max_growth_rate"] / free["max_growth_rate"] - 1) > 0.3
    assert abs(held["frequency_hz"] / free["frequency_hz"] - 1) > 0.2
    t, eta, f = transient(case, "free", 5.0, free["frequency_hz"])
    assert f == pytest.approx(free["frequency_hz"], rel=0.005)
    assert envelope_rate(t, eta, 3.0) == pytest.approx(free["max_growth_rate"], rel=0.02)


def test_controlled_hub_growth_rate_matches_a_controlled_transient():
    """The same with the hub under its PD law (kp = 4 N m/rad, kd = 1 N m s/rad about the initial
    attitude): the controller's own, overdamped motion dies out in ~30 s, after which the flutter mode's
    envelope grows at the controlled analysis' rate (error budget as for the free hub, the fit over the
    last five of eight periods: 5 %), distinct from both the free and the held hub's."""
    case = light_case(**{"attitude.kp": 4.0, "attitude.kd": 1.0})
    ctl = stability(case, attitude="controlled")
    assert ctl["attitude"] == "controlled" and ctl["rigid_zero_eigenvalues"] == 6
    free = stability(case, attitude="free")
    assert abs(ctl["frequency_hz"] / free["frequency_hz"] - 1) > 0.2
    t, eta, f = transient(case, "controlled", 8.0, ctl["frequency_hz"])
    assert f == pytest.approx(ctl["frequency_hz"], rel=0.005)
    assert envelope_rate(t, eta, 35.0) == pytest.approx(ctl["max_growth_rate"], rel=0.05)


def test_heavy_hub_free_analysis_tends_to_the_held_one():
    """The bundled case's 500 kg hub with its default inertia carries the 2 kg panel almost as a held hub:
    free and held growth rates within 2 %, frequencies within 1 % (the panel's mass and inertia about the
    hub, m_p/m_h = 0.4 %, I_p/I_h ~ 1 %, set the size of the difference), the free one the higher."""
    case = load_case("thermal-flutter").override({"plate.0.mesh": [8, 2]})
    held = stability(case)
    free = stability(case, attitude="free")
    assert free["max_growth_rate"] == pytest.approx(held["max_growth_rate"], rel=0.02)
    assert free["frequency_hz"] == pytest.approx(held["frequency_hz"], rel=0.01)
    assert free["frequency_hz"] > held["frequency_hz"]
    assert held["attitude"] == "prescribed" and held["rigid_zero_eigenvalues"] == 0


def test_stability_cli_attitude_flag(capsys):
    assert main(["stability", "thermal-flutter", "--json", "--attitude", "free", "--set", "plate.0.mesh=[8,2]"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["attitude"] == "free" and out["rigid_zero_eigenvalues"] == 12
    assert out["single_mode_basis"] == "free-floating"
    with pytest.raises(CaseError, match="attitude"):
        StabilityModel("thermal-flutter", attitude="spinning")


def test_steady_state_is_converged_and_the_reduced_structure_runs():
    """The steady state is the fixed point q* = (K + Kg_T(T*))^-1 f_T(T*), T* the steady temperatures of
    q*'s fluxes, to 1e-10 (the Anderson-accelerated loop; the plain one contracts at only 0.74 a pass
    here).  The reduced structure (six clamped modes) in the full coupling with a free hub: the first
    free-floating mode to 2 % of the full model's (measured 1.4 %), the growth to 10 % (8 %: the modal
    truncation of the thermal load and prestress)."""
    from thermoflex_warp.fe import linalg
    import warp as wp
    case = light_case()
    m = StabilityModel(case, attitude="free")
    T, q = m.steady()
    with wp.ScopedDevice(m.model.device):
        T2 = m.model.thermal.solve_steady(m.fluxes(q), T)
    f, Kg = m.model.thermal_loads(T2)
    g = linalg.solve(m.st.K_ff + Kg, f)
    assert np.max(np.abs(g - q)) <= 1e-9 * np.max(np.abs(q))
    full = stability(case, attitude="free")
    red = stability(light_case(**{"structure.modes": 6}), attitude="free")
    assert red["frequency_hz"] == pytest.approx(full["frequency_hz"], rel=0.02)
    assert red["max_growth_rate"] == pytest.approx(full["max_growth_rate"], rel=0.1)
