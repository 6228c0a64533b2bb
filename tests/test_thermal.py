"""Plate thermal model against closed forms (DESIGN.md sections 2 'Temperature' and 4)."""
import numpy as np
from scipy.optimize import fsolve

from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.fe.thermal import PlateThermal

from helpers import SIGMA, sun_facing_case


def fitted_order(h, err):
    return np.polyfit(np.log(h), np.log(err), 1)[0]


def test_radiative_equilibrium_of_a_sun_facing_plate(device):
    """Steady T0/T1 of an isolated plate facing the sun (albedo, IR off) solve both heat equations:

        q_in,top + q_in,bot = 0,   -k_z h T1 + (h/2)(q_in,top - q_in,bot) = 0,
        q_in,top = alpha_t S - eps_t sigma (T0 + h T1/2)^4,  q_in,bot = -eps_b sigma (T0 - h T1/2)^4.

    A uniform field is represented exactly by the bilinear elements and the face
    integrals of uniform T^4 are exact, so the FE steady state equals the scalar solution
    to the Newton tolerance (1e-11 relative).  With k_z -> infinity it tends to
    T^4 = alpha S / ((eps_t + eps_b) sigma), with T1 = O(1/k_z).
    """
    case = sun_facing_case()
    sim = Simulation(case, device=device, thermal_only=True)
    T = sim.steady_temperatures(0.0)
    pl, mat = case.plates[0], case.material_of(0)
    h, kz, a = pl.thickness, mat.conductivity_z, pl.top_absorptivity
    et, eb, S = pl.top_emissivity, pl.bottom_emissivity, case.environment.solar_flux

    def eqs(x):
        T0, T1 = x
        qt = a * S - et * SIGMA * (T0 + 0.5 * h * T1) ** 4
        qb = -eb * SIGMA * (T0 - 0.5 * h * T1) ** 4
        return [(qt + qb) / S, (-kz * h * T1 + 0.5 * h * (qt - qb)) / S]

    T0_ref, T1_ref = fsolve(eqs, [300.0, 0.0], xtol=1e-14)
    np.testing.assert_allclose(T[0::2], T0_ref, rtol=1e-11)
    np.testing.assert_allclose(T[1::2], T1_ref, rtol=1e-8)
    # the k_z -> infinity limit
    stiff = sun_facing_case(**{"materials.aluminium.conductivity_z": 1e7})
    T_inf = Simulation(stiff, device=device, thermal_only=True).steady_temperatures(0.0)
    T_lim = (a * S / ((et + eb) * SIGMA)) ** 0.25
    np.testing.assert_allclose(T_inf[0::2], T_lim, rtol=1e-8)


def test_transient_reaches_the_steady_state(device):
    """The implicit transient (generalised-alpha) from 290 K settles on the steady solution after
    many T0 time constants tau0 = rho c h / (4 sigma (eps_t + eps_b) T^3) (~ 500 s here)."""
    case = sun_facing_case(**{"solver.thermal_dt": 200.0, "solver.t_end": 40000.0, "output.every": 1000})
    sim = Simulation(case, device=device, thermal_only=True)
    T_ss = sim.steady_temperatures(0.0)
    sim.run(progress=False)
    np.testing.assert_allclose(sim.state.T[0::2], T_ss[0::2], rtol=1e-9)


def test_lumped_radiative_cooling_in_shadow(device):
    """Radiation only (all fluxes off), equal emissivities so T1 = 0: C dT/dt = -eps_sum sigma T^4 with
    C = rho c h gives T(t) = T0 (1 + 3 eps_sum sigma T0^3 t / C)^(-1/3).  The generalised-alpha error
    is O(dt^2): the fitted order over three halvings lies in [1.8, 2.3] and the finest error is small."""
    errs, dts = [], [80.0, 40.0, 20.0, 10.0]
    for dt in dts:
        case = sun_facing_case(**{"environment.fluxes": [], "plate.0.top_emissivity": 0.8,
                                  "plate.0.bottom_emissivity": 0.8, "thermal.initial_temperature": 320.0,
                                  "solver.thermal_dt": dt, "solver.t_end": 2000.0})
        res = Simulation(case, device=device, thermal_only=True).run(progress=False)
        mat, pl = case.material_of(0), case.plates[0]
        C = mat.density * mat.specific_heat * pl.thickness
        t = res["time"]
        ref = 320.0 * (1.0 + 3.0 * 1.6 * SIGMA * 320.0 ** 3 * t / C) ** (-1.0 / 3.0)
        errs.append(np.max(np.abs(res["tip_temperature_mean"][:, 0] - ref)))
        assert np.max(np.abs(res["tip_temperature_difference"])) < 1e-12
    order = fitted_order(dts, errs)
    assert 1.8 <= order <= 2.3, (order, errs)
    assert errs[-1] < 0.05  # K; ~(dt/tau)^2 T with tau ~ 600 s


def test_through_thickness_gradient_and_its_time_constant(device):
    """Radiation off (eps = 0), fixed fluxes (top alpha S, bottom 0): the T1 equation is linear,

        rho c h^3/12 dT1/dt = -k_z h T1 + (h/2)(q_top - q_bot)  ->  T1 = (q_top - q_bot)/(2 k_z) (1 - exp(-t/tau1)),
        tau1 = rho c h^2 / (12 k_z).

    With dt = tau1/40 the generalised-alpha error is O((dt/tau1)^2) ~ 1e-3 of T1_inf; halving dt
    must cut it by about four.  The steady value is reached to round-off."""
    kz = 0.5
    base = {"plate.0.top_emissivity": 0.0, "plate.0.bottom_emissivity": 0.0, "plate.0.bottom_absorptivity": 0.0,
            "materials.aluminium.conductivity_z": kz}
    case = sun_facing_case(**base)
    mat, pl = case.material_of(0), case.plates[0]
    tau1 = mat.density * mat.specific_heat * pl.thickness ** 2 / (12 * kz)
    q = pl.top_absorptivity * case.environment.solar_flux
    T1_inf = q / (2 * kz)
    errs = []
    for n in (40, 80):
        c = case.override({"solver.thermal_dt": tau1 / n, "solver.t_end": 5 * tau1})
        res = Simulation(c, device=device, thermal_only=True).run(progress=False)
        ref = pl.thickness * T1_inf * (1 - np.exp(-res["time"] / tau1))
        errs.append(np.max(np.abs(res["tip_temperature_difference"][:, 0] - ref)) / (pl.thickness * T1_inf))
    assert errs[0] < 2e-3
    assert 3.2 < errs[0] / errs[1] < 4.8, errs
    c = case.override({"solver.thermal_dt": 5 * tau1, "solver.t_end": 200 * tau1})
    sim = Simulation(c, device=device, thermal_only=True)
    sim.run(progress=False)
    np.testing.assert_allclose(sim.state.T[1::2], T1_inf, rtol=1e-9)


def _manufactured_load(mesh, fun, n=4):
    """Consistent nodal load int N_i f dA by an n x n Gauss rule per element (exact enough: O(h^8))."""
    x, w = np.polynomial.legendre.leggauss(n)
    s, ws = 0.5 * (x + 1), 0.5 * w
    S, T = np.meshgrid(s, s, indexing="ij")
    W = np.outer(ws, ws)
    N = np.stack([(1 - S) * (1 - T), S * (1 - T), S * T, (1 - S) * T])
    f = np.zeros(mesh.n_nodes)
    for e, (x0, y0) in enumerate(mesh.element_origin):
        vals = fun(x0 + mesh.a * S, y0 + mesh.b * T) * W * mesh.a * mesh.b
        np.add.at(f, mesh.connectivity[e], (N * vals).sum(axis=(1, 2)))
    return f


def test_in_plane_conduction_manufactured_solution(device):
    """Manufactured steady solution with adiabatic edges, T = cos(pi x/L) cos(pi (y + W/2)/W):

        T1 block:  -(k h^3/12) lap T1 + k_z h T1 = s1      (the assembled K, T1 rows)
        T0 block:  -(k h) lap T0 + (rho c h / tau) T0 = s0  (K + C / tau, T0 rows)

    Bilinear elements converge at O(h^2) in the nodal values; the fitted order over four
    refinements must lie in [1.8, 2.3] (rectangles, smooth solution, natural boundary)."""
    from types import SimpleNamespace as NS
    L, W, h, k, kz, rc, tau = 2.0, 1.0, 0.002, 150.0, 3.0, 2.4e6, 5.0
    plate = NS(length=L, width=W, thickness=h, top_emissivity=0.0, bottom_emissivity=0.0, root_conductance=0.0)
    mat = NS(density=rc, specific_heat=1.0, conductivity=k, conductivity_z=kz)
    lap = (np.pi / L) ** 2 + (np.pi / W) ** 2

    def exact(x, y):
        return np.cos(np.pi * x / L) * np.cos(np.pi * (y + W / 2) / W)

    errs, hs = {0: [], 1: []}, []
    for n in (4, 8, 16, 32):
        m = PlateMesh(L, W, 2 * n, n)
        th = PlateThermal(m, plate, mat, 293.15, device)
        A = (th.K + th.C / tau).tocsr()
        T_ex = exact(m.nodes[:, 0], m.nodes[:, 1])
        for f, coef in ((0, k * h * lap + rc * h / tau), (1, k * h ** 3 / 12 * lap + kz * h + rc * h ** 3 / 12 / tau)):
            idx = np.arange(f, m.n_thermal_dofs, 2)
            Ab = A[idx][:, idx]
            rhs = _manufactured_load(m, lambda x, y: coef * exact(x, y))
            import scipy.sparse.linalg as spla
            sol = spla.spsolve(Ab.tocsc(), rhs)
            errs[f].append(np.max(np.abs(sol - T_ex)))
        hs.append(m.a)
    for f in (0, 1):
        order = fitted_order(hs, errs[f])
        assert 1.8 <= order <= 2.3, (f, order, errs[f])


def test_root_conductance_1d_profile(device):
    """Radiation off, uniform absorbed flux q on the top face, root tied to the hub by G [W/(m K)]:

        k h T0'' = -q,  T0'(L) = 0,  -k h T0'(0) = G (T_hub - T0(0))
        => T0(x) = T_hub + q L / G + (q / (k h)) (L x - x^2 / 2).

    Linear elements are nodally exact for this 1-D problem (Galerkin, constant load), so the
    steady nodal values match to solver round-off."""
    G, T_hub = 2.0, 293.15
    case = sun_facing_case(**{"plate.0.top_emissivity": 0.0, "plate.0.bottom_emissivity": 0.0,
                              "plate.0.bottom_absorptivity": 0.0, "plate.0.root_conductance": G,
                              "hub.temperature": T_hub, "plate.0.mesh": [8, 2]})
    sim = Simulation(case, device=device, thermal_only=True)
    T = sim.steady_temperatures(0.0)
    pl, mat = case.plates[0], case.material_of(0)
    q = pl.top_absorptivity * case.environment.solar_flux
    x = sim.model.meshes[0].nodes[:, 0]
    L, kh = pl.length, mat.conductivity * pl.thickness
    ref = T_hub + q * L / G + q / kh * (L * x - 0.5 * x ** 2)
    np.testing.assert_allclose(T[0::2], ref, rtol=1e-10)


def test_energy_balance_of_the_transient(device):
    """Heat balance over a run (conservation): the change of stored heat int rho c h T0 dA equals the
    time integral of the absorbed minus radiated power.  Checked on a uniform plate, where the
    trapezoidal integral of the recorded power is second-order accurate in dt."""
    case = sun_facing_case(**{"solver.thermal_dt": 5.0, "solver.t_end": 1500.0})
    sim = Simulation(case, device=device, thermal_only=True)
    pl, mat = case.plates[0], case.material_of(0)
    C = mat.density * mat.specific_heat * pl.thickness
    res = sim.run(progress=False)
    t = res["time"]
    T0 = res["tip_temperature_mean"][:, 0]
    T1 = res["tip_temperature_difference"][:, 0] / pl.thickness
    absorbed = res["tip_flux_solar"][:, 0, 0] + res["tip_flux_solar"][:, 1, 0]
    rad = SIGMA * (pl.top_emissivity * (T0 + 0.5 * pl.thickness * T1) ** 4
                   + pl.bottom_emissivity * (T0 - 0.5 * pl.thickness * T1) ** 4)
    net = np.trapezoid(absorbed - rad, t)
    stored = C * (T0[-1] - T0[0])
    assert abs(stored - net) < 2e-3 * abs(stored)
