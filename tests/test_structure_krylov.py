"""`[solver] linear_solver = "krylov"` for the structure (issue 18 item 2; docs/multigrid.md): the
initial equilibrium, the initial accelerations and the step's tangent by multigrid-preconditioned
PCG / GMRES on the Warp device (solvers/structural_krylov.py).

Reference: the same model with ``linear_solver = "direct"`` (SuperLU on the host), which solves the
same equations.  Tolerances, derived:

- the one-off solves stop at a relative residual of ``STATIC_RTOL`` = 1e-13; the Krylov and the
  direct q0 are then both within the round-off of K q = f, and the tests ask 1e-10 of max|q0| (a
  hundredth of the Newton tolerance: the runs start from the same state as far as the Newton can
  tell).  The initial accelerations are M^-1 of the equilibrium's residual plus the inertial loads;
  their difference is bounded by the acceleration scale a_T = max|M^-1 f_T| (what the thermal load
  would give the undeformed plate) times 1e-10;
- a run: both Newtons stop when b h^2 max|da| <= tol d (d the displacement scale, structural.py), so
  the two converged steps agree to about tol d in q, tol d / (b h^2) in qdd and g tol d / (b h) in
  qd; the tests allow 10 times that (and 10 tol for the rotation and the temperature).
"""
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from thermoflex_warp import load_case
from thermoflex_warp.model import build_model
from thermoflex_warp.solvers import make_solver
from thermoflex_warp.solvers import structural_krylov as sk

from conftest import requires_cuda

TOL = 1e-8                          # [solver] tolerance (the bundled cases' default)


def _case(name="aluminium-plate", mesh=(16, 8), solver="krylov", two=False, **over):
    case = load_case(name)
    o = {"solver.linear_solver": solver, "solver.tolerance": TOL, **over}
    if two:                          # a second, shorter plate on the hub's -x face
        p0 = dict(case.to_dict()["plate"][0], mesh=list(mesh))
        p1 = dict(p0, root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0], length=1.5)
        o["plate"] = [p0, p1]
    else:
        o["plate.0.mesh"] = list(mesh)
    return case.override(o)


def _run(case, kind, steps, device="cpu"):
    m = build_model(case, device=device, kind=kind)
    s = m.initial_state()
    sol = make_solver(m)
    out = [s]
    for _ in range(steps):
        s = sol.step(m, s, m.dt)
        out.append(s)
    return m, sol, out


def _assert_runs_agree(m, ref, got):
    sc = m.structural_scheme
    h, b, g = m.dt, sc.beta, sc.gamma
    for s0, s1, k in zip(ref[1:], ref[:-1], got[1:]):
        d = max(np.abs(s0.q).max(), np.abs(s1.q).max())
        assert np.abs(k.q - s0.q).max() <= 10 * TOL * d
        assert np.abs(k.qd - s0.qd).max() <= 10 * TOL * d * g / (b * h)
        assert np.abs(k.qdd - s0.qdd).max() <= 10 * TOL * d / (b * h * h)
        assert np.abs(k.A - s0.A).max() <= 10 * TOL
        assert np.abs(k.w - s0.w).max() <= 10 * TOL * max(np.abs(s0.w).max(), 1e-300) + 1e-15
        if s0.T is not None:
            assert np.abs(k.T - s0.T).max() <= 10 * TOL * np.abs(s0.T).max()


def test_direct_is_the_default_and_fallbacks_name_their_reason():
    m = build_model(_case(solver="direct", mesh=(8, 4)), kind="mechanical-only")
    assert sk.select(m.structure) == (None, None)
    for case, words in ((_case(mesh=(4, 2)), "no coarser grid"),
                        (_case(mesh=(8, 4), **{"structure.modes": 3}), "reduced model")):
        st = make_solver(build_model(case, kind="mechanical-only")).stepper
        assert st.krylov is None and words in st.krylov_reason
    wing = load_case("two-wing-satellite").override({"solver.linear_solver": "krylov"})
    assert "hinged wing" in sk.ineligible(build_model(wing, kind="mechanical-only").structure)


@pytest.mark.parametrize("two", [False, True])
def test_initial_state_equals_direct(two):
    """aluminium-plate 16x8 (and two plates at 8x4), coupled: q0 and the accelerations at t = 0."""
    mesh = (8, 4) if two else (16, 8)
    md = build_model(_case(mesh=mesh, solver="direct", two=two))
    mk = build_model(_case(mesh=mesh, two=two))
    sd, sk0 = md.initial_state(), mk.initial_state()
    st = mk.structure
    assert sk.select(st)[0] is not None and len(sk.select(st)[0].plates) == (2 if two else 1)
    assert np.abs(sk0.q - sd.q).max() <= 1e-10 * np.abs(sd.q).max()
    f_T, _ = mk.thermal_loads(sk0.T)
    a_T = np.abs(spla.spsolve(st.M_ff.tocsc(), f_T)).max()
    assert np.abs(sk0.qdd - sd.qdd).max() <= 1e-10 * a_T
    assert np.abs(sk0.wd - sd.wd).max() <= 1e-10 * a_T / max(1.0, max(m.length for m in st.meshes))
    log = sk.select(st)[0].log
    assert log and all(kind == "cg" and res <= sk.STATIC_RTOL for kind, _, _, res in log)
    # the thermal initial rate C V0 = -F0 by Jacobi-PCG (linalg.jacobi_pcg, to 1e-13 of the residual;
    # cond(D^-1 C) = O(10)) against SuperLU: 1e-11 of max|V0|
    assert np.abs(sk0.V - sd.V).max() <= 1e-11 * np.abs(sd.V).max()


def test_coupled_run_equals_direct():
    """aluminium-plate 16x8, 20 coupled steps: structure and temperature at every step."""
    m, _, ref = _run(_case(solver="direct"), "coupled", 20)
    _, sol, got = _run(_case(), "coupled", 20)
    assert sol.stepper.krylov is not None and sol.stepper.krylov.log
    _assert_runs_agree(m, ref, got)


@pytest.mark.parametrize("name", ["aluminium-plate", "thermal-flutter"])
def test_warm_passes_converge_to_the_cold_start_in_fewer_iterations(name, monkeypatch):
    """A later coupled pass starts the device path's Newton from the previous pass's accelerations
    (StructuralStepper.warm_passes): the same equations, so both runs stop within the Newton tolerance
    of each other (_assert_runs_agree's bounds) and the warm one needs fewer structural iterations
    (a later pass's first correction is only the pass-to-pass change of the thermal load)."""
    from thermoflex_warp.solvers import structural
    case = _case(name, (16, 4) if name == "thermal-flutter" else (16, 8))
    runs = {}
    for warm in (False, True):
        monkeypatch.setattr(structural, "WARM_PASSES", warm)
        m, sol, out = _run(case, "coupled", 6)
        assert sol.stepper.warm_passes is warm and sol.stepper.start is None
        runs[warm] = (out, len(sol.stepper.krylov.log))      # the structural solves: one a Newton iteration
    _assert_runs_agree(m, runs[False][0], runs[True][0])
    assert runs[True][1] < runs[False][1]
    # the direct path keeps its cold start
    monkeypatch.setattr(structural, "WARM_PASSES", True)
    assert not make_solver(build_model(_case(name, solver="direct", mesh=(8, 4)))).stepper.warm_passes


@pytest.mark.parametrize("name,mesh,two,kind", [("aluminium-plate", (8, 4), True, "mechanical-only"),
                                                ("thermal-flutter", (16, 4), False, "coupled")])
def test_runs_equal_direct(name, mesh, two, kind):
    """Two plates, free hub spinning (the Coriolis term: GMRES), mechanical-only; the thermal-flutter
    case (prescribed attitude) coupled."""
    over = {"attitude.angular_velocity": [0.0, 0.05, 0.02]} if kind == "mechanical-only" else {}
    m, _, ref = _run(_case(name, mesh, "direct", two, **over), kind, 12)
    _, sol, got = _run(_case(name, mesh, "krylov", two, **over), kind, 12)
    kr = sol.stepper.krylov
    assert kr is not None
    if kind == "mechanical-only":
        assert any(k == "gmres" for k, *_ in kr.log)
    _assert_runs_agree(m, ref, got)


def test_device_formed_matrices_equal_the_host_sums():
    """fe/device_matrices.py: the tangent ``J = cM M + cC (D + G(w)) + cK (K + K_cf(w) + Kg)``
    formed on the device as ``C o Ms + c_k K + c_g Kg`` equals StructuralStepper._factor's host sum of
    the SciPy matrices, plate by plate in the constrained nodal layout; so do its symmetric part
    (the V-cycle's operator: (J + J^T) / 2, the Coriolis G dropped), M_ff and K_ff + Kg.  Both are sums
    of the same <= 7 products an entry in other orders: |dJ| <= 8 eps sum of the terms' max|.|, the
    test takes 16 eps.  Two plates (their own axes C), Rayleigh damping, a tumbling hub, inertial Kg."""
    from thermoflex_warp.fe import multigrid as mg
    case = _case(mesh=(8, 4), two=True, **{"damping.rayleigh_mass": 0.02, "damping.rayleigh_stiffness": 1e-4})
    st = build_model(case, kind="coupled").structure
    kr = sk.select(st)[0]
    w = np.array([0.1, -0.3, 0.2])
    Kg = st.geometric_stiffness(np.eye(3), np.array([0.0, 0.0, 1.0]), w, np.array([0.0, 0.1, 0.0]))
    cM, cC, cK = 0.7, 0.013, 3.1e-5
    terms = [cM * st.M_ff, cC * st.D_ff, cC * st.coriolis_matrix(w), cK * st.K_ff, cK * st.centrifugal_stiffness(w),
             cK * Kg.tocsr()]
    J = sum(terms[1:], terms[0])
    eps = 16 * np.finfo(float).eps * sum(abs(t).max() for t in terms)
    assert abs(terms[2]).max() > 1e6 * eps                          # the skew part is there
    solve = kr.tangent_parts([b.C for b in st.bodies], w, Kg, cM, cC, cK, (0.02, 1e-4))
    assert solve.method == "gmres"
    for (p, Ad, prec), B in zip(solve.ops, kr.blocks(J)):
        assert abs(mg.to_scipy(Ad) - p.embed(B)).max() <= eps
        assert abs(mg.to_scipy(prec.levels[0].A) - p.embed(0.5 * (B + B.T))).max() <= eps
    at_rest = kr.tangent_parts([b.C for b in st.bodies], np.zeros(3), None, cM, cC, cK, (0.02, 1e-4))
    assert at_rest.method == "cg"
    for solve, A in ((kr.mass(), st.M_ff), (kr.stiffness(Kg), st.K_ff + Kg.tocsr())):
        tol = 16 * np.finfo(float).eps * abs(A).max()
        for (p, Ad, _), B in zip(solve.ops, kr.blocks(A)):
            assert abs(mg.to_scipy(Ad) - p.embed(B)).max() <= tol


def test_odd_counts_run_on_the_non_nested_ladder():
    """18x9 (odd ny): the ladder coarsens on non-nested grids, 18x9 -> 9x5 -> 5x3 -> 3x2 (sk.ODD; the
    Galerkin coarse spaces are valid but not nested, docs/multigrid.md), and a spinning free-hub run
    equals the direct one to the Newton tolerance, as on the nested ladder."""
    over = {"attitude.angular_velocity": [0.0, 0.05, 0.02]}
    m, _, ref = _run(_case(mesh=(18, 9), solver="direct", **over), "mechanical-only", 8)
    _, sol, got = _run(_case(mesh=(18, 9), **over), "mechanical-only", 8)
    kr = sol.stepper.krylov
    assert kr is not None and [(g.nx, g.ny) for g in kr.plates[0].hierarchy.meshes] == [(18, 9), (9, 5), (5, 3), (3, 2)]
    assert any(k == "gmres" for k, *_ in kr.log)
    _assert_runs_agree(m, ref, got)


def _iterations(mesh):
    """Mean PCG iterations of the M_ff solves at t = 0 and mean GMRES iterations of one step's
    tangent solves, aluminium-plate, free hub spinning, mechanical-only."""
    case = _case(mesh=mesh, **{"attitude.angular_velocity": [0.0, 0.05, 0.02]})
    m = build_model(case, kind="mechanical-only")
    s = m.initial_state()
    sol = make_solver(m)
    kr = sol.stepper.krylov
    kr.reset_log()
    sol.stepper.initial_state(s.A, s.w, s.q, s.qd)
    mass = [its for _, _, its, _ in kr.log]
    kr.reset_log()
    sol.step(m, s, m.dt)
    tangent = [its for k, _, its, _ in kr.log if k == "gmres"]
    return np.mean(mass), np.mean(tangent), kr.levels


def test_iterations_do_not_grow_over_the_mesh_ladder():
    """8x4 -> 16x8 -> 32x16 (2, 3, 4 grids): the multigrid's mesh independence -- every count within
    +-30 % of the 16x8 one (measured: docs/multigrid.md)."""
    counts = {mesh: _iterations(mesh) for mesh in ((8, 4), (16, 8), (32, 16))}
    assert [c[2] for c in counts.values()] == [2, 3, 4]
    mid = counts[(16, 8)]
    for mass, tangent, _ in counts.values():
        assert 0.7 * mid[0] <= mass <= 1.3 * mid[0]
        assert 0.7 * mid[1] <= tangent <= 1.3 * mid[1]
        assert tangent <= 30                            # one GMRES cycle, no restart


@requires_cuda
def test_cuda_equals_cpu():
    """The same krylov run on cuda:0 and on the CPU, to the Newton tolerance."""
    over = {"attitude.angular_velocity": [0.0, 0.05, 0.02]}
    m, _, ref = _run(_case(mesh=(16, 8), **over), "mechanical-only", 5, "cpu")
    _, sol, got = _run(_case(mesh=(16, 8), **over), "mechanical-only", 5, "cuda:0")
    assert sol.stepper.krylov is not None and sol.stepper.krylov.device.startswith("cuda")
    _assert_runs_agree(m, ref, got)
