"""`linear_solver = "krylov"`: the device-resident thermal Newton step with Warp's CG.

Reference: the same first-order generalised-alpha step solved by SuperLU on the host
(integrator.FirstOrderAlpha).  Both iterate Newton on the same residual to the same fixed
point; the direct step stops when its last correction is below tol * ref, and Newton on this
smooth T^4 residual converges quadratically, so the two results differ by at most about the
last correction of either: the tests allow 10 tol ref (ref = max|T| in kelvin).
"""
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from conftest import requires_cuda
from thermoflex_warp import load_case
from thermoflex_warp.model import build_model
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.solvers.thermal import ThermalStep

TOL = 1e-10


class _Thermal:
    """A thermal-only model, its initial state, the rigid satellite's fluxes and the host residual."""

    def __init__(self, device, mesh=(12, 6)):
        case = load_case("aluminium-plate").override({"plate.0.mesh": list(mesh)})
        self.model = build_model(case, device=device, kind="thermal-only")
        s = self.model.initial_state()
        self.T, self.V = s.T, s.V
        self.thermal = self.model.thermal
        self.integrator = self.model.thermal_scheme
        self.scale = self.thermal.scale()
        self.device = self.model.device

    def fluxes(self):
        return self.model.flux_function()

    def krylov(self):
        return ThermalStep(self.model, "krylov")


def _thermal_sim(device, mesh=(12, 6)):
    return _Thermal(device, mesh)


@pytest.mark.parametrize("dt", [0.05, 10.0])
def test_krylov_step_equals_direct_step(device, dt):
    """Two steps (one over the eclipse exit's rising flux) from the same state, krylov vs SuperLU."""
    sim = _thermal_sim(device)
    kr = sim.krylov()
    fl = sim.fluxes()
    res = lambda T, t: sim.thermal.residual_tangent(T, fl(t))
    T, V, t = sim.T, sim.V, 25.0
    Td, Vd, Tk, Vk = T, V, T, V
    for k in range(2):
        Td, Vd, itd = sim.integrator.step(Td, Vd, t + k * dt, dt, sim.thermal.C, res, sim.scale, tol=TOL)
        Tk, Vk, itk = kr(Tk, Vk, t + k * dt, dt, fl, tol=TOL)
        ref = np.max(np.abs(sim.scale * Td))
        assert np.max(np.abs(sim.scale * (Td - Tk))) <= 10 * TOL * ref
        assert abs(itd - itk) <= 1
        assert kr.last_cg_iterations > 0
    assert np.max(np.abs(Tk - T)) > 1e3 * TOL * ref          # the steps did move the temperatures


def test_newton_from_the_previous_pass_takes_one_iteration(device):
    """A later staggered pass starts the thermal Newton from the previous pass's V_{n+1}
    (solvers/coupled.py). From a converged V_{n+1} of the same step, Newton's first correction is below
    the tolerance: one iteration, and the same step to the bound above (10 tol ref), for the
    direct and the Krylov step alike; from V_n (no guess) the same step takes more."""
    sim = _thermal_sim(device)
    kr = sim.krylov()
    fl = sim.fluxes()
    res = lambda T, t: sim.thermal.residual_tangent(T, fl(t))
    T, V, t, dt = sim.T, sim.V, 25.0, 10.0
    Td, Vd, itd = sim.integrator.step(T, V, t, dt, sim.thermal.C, res, sim.scale, tol=TOL)
    Td2, _, itd2 = sim.integrator.step(T, V, t, dt, sim.thermal.C, res, sim.scale, tol=TOL, V_guess=Vd)
    Tk, Vk, itk = kr(T, V, t, dt, fl, tol=TOL)
    Tk2, _, itk2 = kr(T, V, t, dt, fl, tol=TOL, V_guess=Vk)        # found on the device (identity)
    Tk3, _, itk3 = kr(T, V, t, dt, fl, tol=TOL, V_guess=np.array(Vd))  # uploaded from the host
    ref = np.max(np.abs(sim.scale * Td))
    assert itd > 1 and itk > 1
    assert itd2 == 1 and itk2 == 1 and itk3 == 1
    for other in (Td2, Tk, Tk2, Tk3):
        assert np.max(np.abs(sim.scale * (Td - other))) <= 10 * TOL * ref


def test_krylov_newton_matrix_is_spd_and_cg_solves_it(device):
    """CG needs an SPD matrix: alpha_m C + alpha_f gamma dt (K + J_rad) is symmetric and its
    smallest eigenvalue positive (J_rad: 2x2 point blocks [[d00, d01], [d01, d11]] with
    d00 d11 - d01^2 = 64 (h/2)^2 e_t e_b sigma^2 T_t^3 T_b^3 >= 0)."""
    sim = _thermal_sim(device, mesh=(6, 3))
    th = sim.thermal
    fl = sim.fluxes()
    T = th.initial(280.0)
    T[1::2] = 200.0                       # a strong gradient: T_top, T_bottom = 280 +/- 0.2 K
    _, J = th.residual_tangent(T, fl(30.0))
    ig = sim.integrator
    M = (ig.alpha_m * th.C + ig.alpha_f * ig.gamma * 0.05 * J).tocsc()
    assert spla.norm(M - M.T) <= 1e-14 * spla.norm(M)
    lam_min = spla.eigsh(M, k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0]
    assert lam_min > 0


def test_krylov_coupled_run_matches_direct():
    """A short coupled run (attitude, plate, temperatures) with either linear solver: the recorded
    tip deflection and temperatures agree to the Newton tolerance."""
    base = load_case("aluminium-plate").override({"plate.0.mesh": [8, 4], "solver.t_end": 1.0,
                                                 "solver.tolerance": TOL})
    r = {ls: Simulation(base.override({"solver.linear_solver": ls}), device="cpu").run(progress=False)
         for ls in ("direct", "krylov")}
    for name, floor in (("tip_deflection", 1e-9), ("tip_temperature_mean", 1.0), ("tip_temperature_difference", 1e-3)):
        a, b = r["direct"][name], r["krylov"][name]
        scale = max(np.max(np.abs(a)), floor)
        assert np.max(np.abs(a - b)) <= 1e-7 * scale, name


def test_modified_newton_keeps_the_factor_and_the_solution(device):
    """integrator.FirstOrderAlpha.step with a cache (modified Newton): the residual is exact, so each
    step equals plain Newton's to the tolerance (bound as above), while one factorisation serves
    many steps of the same dt (the radiation tangent is ~1e-4 of the Newton matrix at dt = 0.05 s)."""
    sim = _thermal_sim(device)
    fl = sim.fluxes()
    res = lambda T, t: sim.thermal.residual_tangent(T, fl(t))
    cache = {}
    Tp, Vp, Tm, Vm = sim.T, sim.V, sim.T, sim.V
    grid = 25.0 + 0.05 * np.arange(7)            # through the penumbra: the fluxes change each step
    for k in range(6):
        t, dt = grid[k], grid[k + 1] - grid[k]   # step sizes that differ in their last bits, as in a run
        Tp, Vp, _ = sim.integrator.step(Tp, Vp, t, dt, sim.thermal.C, res, sim.scale, tol=TOL)
        Tm, Vm, _ = sim.integrator.step(Tm, Vm, t, dt, sim.thermal.C, res, sim.scale, tol=TOL, cache=cache)
        ref = np.max(np.abs(sim.scale * Tp))
        assert np.max(np.abs(sim.scale * (Tp - Tm))) <= 10 * TOL * ref
    assert cache["factorizations"] == 1


def test_krylov_two_plates_match_direct(device):
    """Two plates (a wing on each side, different lengths and meshes): the device system is one
    block-diagonal pattern with per-plate views; a short coupled run with 6 modes per plate
    (device thermal loads, slopes and prestress) records what the direct run records."""
    from thermoflex_warp.config.case import Case
    d = load_case("aluminium-plate").override({"plate.0.mesh": [6, 3], "solver.t_end": 0.5,
                                               "solver.tolerance": TOL, "structure.modes": 6,
                                               "attitude.angular_velocity": [0.0, 0.02, 0.01]}).to_dict()
    d["plate"].append(dict(d["plate"][0], root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0], length=1.5,
                           mesh=[5, 3]))
    two = Case.from_dict(d)
    r = {ls: Simulation(two.override({"solver.linear_solver": ls}), device=device).run(progress=False)
         for ls in ("direct", "krylov")}
    for name, floor in (("tip_deflection", 1e-9), ("tip_temperature_mean", 1.0)):
        a, b = r["direct"][name], r["krylov"][name]
        assert a.shape[1] == 2
        assert np.max(np.abs(a - b)) <= 1e-7 * max(np.max(np.abs(a)), floor), name


def test_modified_newton_retries_with_a_fresh_factor():
    """A kept factor that cannot converge within max_iter (here one of a 1000x too stiff matrix) is
    dropped and the step retried with a fresh factor: the result is plain Newton's."""
    from thermoflex_warp.fe import linalg
    sim = _thermal_sim("cpu")
    fl = sim.fluxes()
    res = lambda T, t: sim.thermal.residual_tangent(T, fl(t))
    cache = {"dt": 0.05, "lu": linalg.factorize(1e3 * sim.thermal.C)}
    Tp, _, itp = sim.integrator.step(sim.T, sim.V, 25.0, 0.05, sim.thermal.C, res, sim.scale, tol=TOL)
    # max_iter = plain Newton's count: the stale factor cannot make it, only the retry can
    Tm, _, itm = sim.integrator.step(sim.T, sim.V, 25.0, 0.05, sim.thermal.C, res, sim.scale, tol=TOL,
                                     max_iter=itp, cache=cache)
    assert itm == itp
    assert np.max(np.abs(sim.scale * (Tp - Tm))) <= 10 * TOL * np.max(np.abs(sim.scale * Tp))
    assert cache["factorizations"] == 1


def test_krylov_results_are_read_only():
    """The Krylov step keeps its result on the device and recognises it by identity, so the host
    copies it returns are read-only: an in-place edit fails loudly instead of being ignored."""
    sim = _thermal_sim("cpu")
    kr = sim.krylov()
    T1, V1, _ = kr(sim.T, sim.V, 25.0, 0.05, sim.fluxes(), tol=TOL)
    with pytest.raises(ValueError):
        T1[0] += 1.0
    T2, _, _ = kr(T1 + 1.0, V1, 25.05, 0.05, sim.fluxes(), tol=TOL)   # a new array is uploaded
    T3, _, _ = kr(T1, V1, 25.05, 0.05, sim.fluxes(), tol=TOL)
    assert np.max(np.abs((T2 - T3)[0::2])) > 0.5


def test_krylov_thermal_only_run_matches_direct():
    """`--thermal-only` with the Krylov solve: an orbit arc over the eclipse exit at thermal_dt = 20 s
    records the same tip temperatures as SuperLU (bound as above, per recorded step)."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [8, 4], "solver.thermal_dt": 20.0,
                                                 "solver.tolerance": TOL})
    r = {ls: Simulation(case.override({"solver.linear_solver": ls}), device="cpu", thermal_only=True)
         .run(t_end=400.0, progress=False) for ls in ("direct", "krylov")}
    for name in ("tip_temperature_mean", "tip_temperature_difference", "temperature_max"):
        a, b = r["direct"][name], r["krylov"][name]
        assert np.max(np.abs(a - b)) <= 10 * TOL * max(np.max(np.abs(r["direct"]["temperature_max"])), 1.0), name
    assert np.ptp(r["direct"]["tip_temperature_mean"]) > 1.0          # the arc does heat the plate


@requires_cuda
def test_newton_iteration_as_a_cuda_graph_equals_the_launches(monkeypatch):
    """On CUDA the thermal Newton iteration is captured once as a graph (thermal_krylov.GRAPHS) and
    replayed for every later iteration and step: the same kernels on the same arrays with the step's
    scalars read from a device array, and the CG's loop a conditional node that stops at the same
    iteration, so the steps equal the plain launches' bit for bit, also where the step sizes differ
    in their last bits (the absolute time grid) and the fluxes change each step (the penumbra)."""
    from thermoflex_warp.solvers import thermal_krylov as tk
    grid = 25.0 + 0.05 * np.arange(5)
    out = {}
    for graphs in (False, True):
        monkeypatch.setattr(tk, "GRAPHS", graphs)
        sim = _thermal_sim("cuda:0")
        kr, fl = sim.krylov(), sim.fluxes()
        T, V, rows = sim.T, sim.V, []
        for k in range(4):
            T, V, it = kr(T, V, grid[k], grid[k + 1] - grid[k], fl, tol=TOL)
            rows.append((T.copy(), V.copy(), it, kr.last_cg_iterations))
        assert kr.krylov.graphed() == graphs
        assert kr.krylov.captures == (1 if graphs else 0)     # one flux buffer: one capture serves all steps
        out[graphs] = rows
    for (Tp, Vp, itp, cgp), (Tg, Vg, itg, cgg) in zip(out[False], out[True]):
        assert np.array_equal(Tp, Tg) and np.array_equal(Vp, Vg)
        assert itp == itg and cgp == cgg
    assert not np.array_equal(out[True][0][0], out[True][-1][0])


def test_coupled_passes_keep_the_temperatures_on_the_device(monkeypatch):
    """solvers.coupled with the Krylov solve: a pass's T_{n+1}, V_{n+1} stay on the device and the
    passes' test max|scale (T1 - T1_prev)| <= tol max(max|scale T1|, 1 K) is evaluated there
    (thermal_krylov.pass_change, one read).  It applies the same IEEE operations as the host test
    (a difference, a product, an absolute value, an exact maximum), and the next pass starts from
    the same V_{n+1}, so the run equals the one that copies every pass's result to the host, bit for
    bit; the full model's feedback makes the steps take several passes, so the test is exercised."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [8, 4], "coupling.model": "full",
                                                 "attitude.angular_velocity": [0.0, 0.03, 0.01],
                                                 "solver.linear_solver": "krylov"})
    runs = {}
    for on_device in (True, False):
        sim = Simulation(case, device="cpu")
        kr = sim.solver.thermal.krylov
        if not on_device:
            monkeypatch.setattr(sim.solver, "thermal", _HostPasses(sim.solver.thermal))
        passes = []
        for _ in range(3):
            sim.step()
            passes.append(sim.solver.passes)
        runs[on_device] = (sim.state, passes)
        if on_device:                   # the device test's two maxima, against NumPy's on the same fields
            T1, T0, sc = kr.T_res.numpy(), kr.T_prev.numpy(), sim.solver.thermal.scale
            assert not np.array_equal(T1, T0)
            assert kr.pass_change(kr.T_res, kr.T_prev) == (np.max(np.abs(sc * (T1 - T0))), np.max(np.abs(sc * T1)))
    (a, pa), (b, pb) = runs[True], runs[False]
    assert pa == pb and max(pa) > 1
    for name in ("T", "V", "q", "qd", "w"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert isinstance(a.T, np.ndarray) and not a.T.flags.writeable


class _HostPasses:
    """A thermal step whose every pass returns host arrays (the reference of the test above)."""

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __call__(self, *a, on_device=False, **kw):
        return self.inner(*a, on_device=False, **kw)


def test_a_non_finite_pass_never_converges():
    """thermal_krylov.pass_change: a non-finite T_{n+1} gives NaN for both the change and the size, so
    that the coupled step's test dT <= tol max(Tref, 1 K) fails, as the host test's NaN does."""
    import warp as wp
    sim = _thermal_sim("cpu")
    kr = sim.krylov().krylov
    T = np.full(kr.n, 300.0)
    T1 = T.copy()
    T1[3] = np.nan
    d, a = kr.pass_change(wp.array(T1, dtype=wp.float64, device="cpu"), wp.array(T, dtype=wp.float64, device="cpu"))
    assert np.isnan(d) and np.isnan(a)
    assert not (d <= 1e-6 * max(a, 1.0))
    d, a = kr.pass_change(wp.array(T + 1.0, dtype=wp.float64, device="cpu"), wp.array(T, dtype=wp.float64, device="cpu"))
    assert (d, a) == (float(np.max(np.abs(sim.scale * 1.0))), float(np.max(np.abs(sim.scale * 301.0))))
