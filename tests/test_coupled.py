"""The coupled rigid-flexible-thermal run (DESIGN.md section 4): Boley's sudden heating,
momentum with thermal loads, and how the three coupling models differ."""
import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.simulation import Simulation


def test_boley_sudden_heating_amplitude():
    """Sudden heating, no damping, no radiation: T1 = T1_inf (1 - exp(-t/tau)), tau = rho c h^2/(12 k_z),
    so each mode k obeys eta'' + w_k^2 eta = w_k^2 p_k (1 - exp(-t/tau)) and oscillates about its
    quasi-static value p_k (1 - exp(-t/tau)) with relative amplitude 1/sqrt(1 + (w_k tau)^2) (Boley).
    The first modal coordinate eta_1 = phi_1^T M q (M-orthonormal clamped mode) isolates mode 1 exactly
    (linear, undamped plate).  Tolerance 2 %: the time discretisation ((w h)^2 ~ 3e-3 in the period,
    (h/tau)^2 ~ 4e-3 in the thermal rise) and the sampling of the extremes ((w h)^2/8)."""
    case = load_case("boley")
    sim = Simulation(case)
    fe = sim.model.structure.bodies[0].fe
    f, V = fe.clamped_modes(1)
    w1 = 2 * np.pi * f[0]
    phi = V[fe.free, 0]
    M = sim.model.structure.M_ff
    pl, mat = case.plates[0], case.material_of(0)
    tau = mat.density * mat.specific_heat * pl.thickness ** 2 / (12 * mat.conductivity_z)
    assert 0.5 < w1 * tau < 1.2
    # modal load of the final gradient: T1_inf = alpha_top S / (2 k_z)
    T1_inf = pl.top_absorptivity * case.environment.solar_flux / (2 * mat.conductivity_z)
    T = np.zeros(fe.mesh.n_thermal_dofs)
    T[0::2], T[1::2] = mat.reference_temperature, T1_inf
    p1 = phi @ fe.thermal_load(T)[fe.free] / w1 ** 2
    etas, times = [], []
    dt = case.solver.dt
    for _ in range(int(round(case.solver.t_end / dt))):
        s = sim.step(dt)
        times.append(s.t)
        etas.append(phi @ (M @ s.q))
    t, eta = np.array(times), np.array(etas)
    osc = eta - p1 * (1 - np.exp(-t / tau))
    late = t > 6 * tau
    amp = 0.5 * (osc[late].max() - osc[late].min()) / abs(p1)
    assert amp == pytest.approx(1 / np.sqrt(1 + (w1 * tau) ** 2), rel=0.02)


def _free_coupled(model, t_end=3.0, **kw):
    base = {"plate.0.mesh": [4, 2], "attitude.angular_velocity": [0.0, 0.03, 0.01], "coupling.model": model,
            "orbit.phase_deg": 240.0, "thermal.initial_temperature": 250.0}
    base.update(kw)
    case = load_case("aluminium-plate").override(base)
    return Simulation(case).run(t_end=t_end, progress=False)


def test_thermal_loads_are_internal_angular_momentum_is_conserved():
    """Free satellite heated through an eclipse exit: the thermal loads act inside the plates, so the
    total angular momentum about the centre of mass stays constant to the integrator's O(dt^2) drift
    (same bound as the torque-free mechanical test: 1e-6 relative over the run)."""
    res = _free_coupled("full", t_end=40.0, **{"orbit.phase_deg": 246.0})
    H = res["angular_momentum"]
    assert np.ptp(res["tip_temperature_mean"]) > 0.1          # the temperatures do move
    assert np.max(np.linalg.norm(H - H[0], axis=1)) < 1e-6 * np.linalg.norm(H[0])


def test_uncoupled_equals_rigid_thermal_for_a_prescribed_attitude():
    """With a prescribed attitude the computed attitude is the nominal one: rigid-thermal = uncoupled
    by construction (DESIGN.md section 2), to round-off."""
    kw = {"attitude.mode": "prescribed", "attitude.profile": "orbital-rate"}
    a, b = _free_coupled("uncoupled", **kw), _free_coupled("rigid-thermal", **kw)
    for k in ("tip_deflection", "tip_temperature_difference", "tip_flux_solar"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-15)


def test_full_model_departs_when_slopes_matter():
    """The full model's heating sees the deformed normal: with the sun near grazing incidence on a
    bending plate its tip fluxes and temperatures differ from the rigid-thermal model's, which sees
    the flat normal; the attitude-only difference (rigid-thermal vs uncoupled) is far smaller here."""
    kw = {"orbit.phase_deg": 265.0, "attitude.angular_velocity": "orbital", "plate.0.thickness": 0.001,
          "solver.dt": 0.02}
    full, rigid, unc = (_free_coupled(m, t_end=4.0, **kw) for m in ("full", "rigid-thermal", "uncoupled"))
    d_full = np.max(np.abs(full["tip_flux_solar"] - rigid["tip_flux_solar"]))
    d_att = np.max(np.abs(rigid["tip_flux_solar"] - unc["tip_flux_solar"]))
    assert d_full > 1e-6 and d_full > 10 * d_att


def test_later_passes_start_the_thermal_newton_from_the_previous_pass():
    """solvers.coupled.CoupledSolver: pass k > 1 of a step gives the thermal Newton the V_{n+1} of pass k - 1
    as its start (the fixed point is the same; Newton's tolerance decides the result), and the
    first pass starts from V_n. With the full model's feedback the step takes several passes, and
    the later ones then need a single thermal Newton iteration."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2], "coupling.model": "full",
                                                  "attitude.angular_velocity": [0.0, 0.03, 0.01]})
    sim = Simulation(case)
    calls = []

    class Spy:                      # the solver's thermal step, with its calls noted
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def __call__(self, T, V, t, dt, fluxes_at, step_index=None, V_guess=None, **kw):
            out = self.inner(T, V, t, dt, fluxes_at, step_index=step_index, V_guess=V_guess, **kw)
            calls.append((V_guess, out[1], out[2]))
            return out
    sim.solver.thermal = Spy(sim.solver.thermal)
    sim.step()
    assert len(calls) >= 2
    assert calls[0][0] is None
    for (_, V_prev, _), (guess, _, iters) in zip(calls, calls[1:]):
        assert guess is V_prev
        assert iters == 1
