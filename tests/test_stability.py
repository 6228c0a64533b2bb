"""Linearised thermal-flutter analysis against the single-mode cubic and the coupled transient
(DESIGN.md sections 2 'Stability' and 4)."""
import json

import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.cli import main
from thermoflex_warp.analysis.stability import StabilityModel, critical_zeta, perturbed_steady_run, stability


@pytest.fixture(scope="module")
def flutter():
    return stability("thermal-flutter")


def test_flutter_case_is_near_the_boundary(flutter):
    """The bundled case: full model unstable at its low damping, omega*tau ~ 1, K > 0 (lagging restoring)."""
    assert not flutter["stable"] and flutter["max_growth_rate"] > 0
    assert 0.7 < flutter["omega_tau"] < 1.4
    assert flutter["single_mode_gain"] > 0
    assert flutter["frequency_hz"] == pytest.approx(flutter["mode_frequency_hz"], rel=0.02)


def test_full_analysis_agrees_with_the_single_mode_cubic(flutter):
    """Where the first mode dominates, the growth rate and the critical damping of the full linearised
    system agree with the cubic tau s^3 + (1 + 2 zeta w tau) s^2 + (2 zeta w + w^2 tau) s + w^2 (1 + K) = 0
    and its neutral damping 4 w tau zeta^2 + 2 (1 + w^2 tau^2) zeta - w tau K = 0, the mode taken with the
    thermal prestress Kg_T(T*) as the full system has it and K from the quasi-steady gradient response
    with the mean temperature held.  What is left is the one-mode reduction of the structure (the other
    modes' quasi-static share of the thermal load): 2.2-3.1 % in growth, 2.3-2.7 % in critical b_K over
    the mesh ladder 8 x 2 .. 32 x 8 and b_K 2 ms .. 20 ms (docs/coupling.md), so 5 % and 4 %; the cubic's
    frequency (the complex root's) within 1 % of the full one's."""
    assert flutter["single_mode_growth_rate"] == pytest.approx(flutter["max_growth_rate"], rel=0.05)
    assert flutter["single_mode_critical_rayleigh_stiffness"] == pytest.approx(
        flutter["critical_rayleigh_stiffness"], rel=0.04)
    assert flutter["single_mode_frequency_hz"] == pytest.approx(flutter["frequency_hz"], rel=0.01)


def test_cubic_is_the_one_mode_projection_of_the_full_thermal_system():
    """The cubic's only approximations beyond keeping one structural mode are in the thermal block: one
    time constant tau (the tip's) and the mean temperature held.  The one-mode projection of the
    structure with the whole thermal system kept, [q_m, q_m', T] with q_m'' + 2 zeta w q_m' + w^2 q_m =
    phi^T B T and C T' + J_T T + R_q phi q_m = 0, gives the cubic's growth to 1 % (measured 0.5 %: the
    mean's slow response -- its time constant ~10 min against the 13 s period -- acting through the
    prestress change it makes on the static deflection; the spread of tau along the span ~0.1 %) -- and,
    with the mean's slow part put into K (the whole steady response instead), the cubic would be 5 %
    lower: the held mean matters."""
    model = StabilityModel("thermal-flutter")
    model.steady()
    model.operators()
    b_K = model.case.damping.rayleigh_stiffness
    w_full = abs(model.eigen(0.0, b_K)[1][np.argmax(model.eigen(0.0, b_K)[1].real)].imag)
    sm = model.single_mode(0.0, b_K, w_full)
    phi, w, zeta = sm["phi"], sm["omega"], sm["zeta"]
    n = model.nt
    A = np.zeros((2 + n, 2 + n))
    A[0, 1] = 1.0
    A[1, 0], A[1, 1], A[1, 2:] = -w * w, -2 * zeta * w, phi @ model.B
    Cinv = np.linalg.inv(model.C)
    A[2:, 0] = -Cinv @ (model.R_q @ phi)
    A[2:, 2:] = -Cinv @ model.J_T
    one_mode = np.linalg.eigvals(A).real.max()
    assert sm["growth"] == pytest.approx(one_mode, rel=0.01)
    slow = np.linalg.solve(model.J_T, -(model.R_q @ phi))
    K_slow = -(phi @ (model.B @ slow)) / w ** 2
    roots = np.roots([sm["tau"], 1 + 2 * zeta * w * sm["tau"], 2 * zeta * w + w * w * sm["tau"], w * w * (1 + K_slow)])
    assert abs(roots.real.max() / one_mode - 1) > 0.2


def test_cubic_criterion_is_its_own_neutral_point():
    """At zeta = critical_zeta the cubic has a root on the imaginary axis (Routh-Hurwitz boundary)."""
    w, tau, K = 1.3, 0.77, 0.05
    z = critical_zeta(w, tau, K)
    roots = np.roots([tau, 1 + 2 * z * w * tau, 2 * z * w + w * w * tau, w * w * (1 + K)])
    assert abs(roots.real.max()) < 1e-10
    assert critical_zeta(w, tau, -0.1) is None


def test_damping_above_critical_suppresses_flutter(flutter):
    """b_K 10 % above the critical value: every mode decays; 10 % below: the flutter mode grows."""
    model = StabilityModel("thermal-flutter")
    model.steady()
    model.operators()
    crit = flutter["critical_rayleigh_stiffness"]
    assert model.eigen(0.0, 1.1 * crit)[1].real.max() < 0
    assert model.eigen(0.0, 0.9 * crit)[1].real.max() > 0


def test_transient_growth_matches_the_analysis(flutter):
    """Coupled transient (full model) started at the steady state plus a small first-mode deflection:
    the modal amplitude grows as exp(sigma t) with sigma the analysis' largest growth rate.  h = 0.1 s,
    w h = 0.049: the generalised-alpha algorithmic damping ~(w h)^3 w / 8 ~ 1e-5 1/s (0.2 % of sigma), its
    period error ~(w h)^2 / 12 = 2e-4, the thermal scheme's phase ~(h/tau)^2 = 2e-3, and the envelope fit
    over five periods: 2 % (measured 0.02 %, with the steady state converged to 1e-10)."""
    case = load_case("thermal-flutter")
    sim, phi, q_ss = perturbed_steady_run(case)
    M = sim.model.structure.M_ff
    dt, t, eta = case.solver.dt, [], []
    for _ in range(int(round(5.0 / (flutter["frequency_hz"] * dt)))):     # five periods
        s = sim.step(dt)
        t.append(s.t)
        eta.append(phi @ (M @ (s.q - q_ss)))
    t, eta = np.array(t), np.array(eta)
    peaks = [i for i in range(1, len(eta) - 1) if abs(eta[i]) >= abs(eta[i - 1]) and abs(eta[i]) >= abs(eta[i + 1])
             and t[i] > 3.0]
    sigma = np.polyfit(t[peaks], np.log(np.abs(eta[peaks])), 1)[0]
    assert sigma == pytest.approx(flutter["max_growth_rate"], rel=0.02)


def test_stability_cli_json_and_shadow_refusal(capsys):
    assert main(["stability", "thermal-flutter", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("stable", "max_growth_rate", "frequency_hz", "critical_rayleigh_stiffness", "single_mode_gain",
              "thermal_time_constant"):
        assert k in out
    assert main(["stability", "aluminium-plate", "--json"]) == 2      # phase 245 deg is in the eclipse
    assert "orbit.phase_deg" in capsys.readouterr().err
