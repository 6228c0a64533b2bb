"""Hub + flexible plates in the floating frame (DESIGN.md section 4): momenta, rotating-plate
frequencies, spin-up with and without geometric stiffening, modes."""
import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.analysis.modes import free_floating_frequencies, modes, spinning_frequencies
from thermoflex_warp.solvers.structural import SecondOrderAlpha, StructuralStepper
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.structure.system import Structure


def strip_case(**kw):
    """A beam-like aluminium strip (1 m x 0.05 m x 2 mm) rooted at the hub origin."""
    base = {"plate.0.length": 1.0, "plate.0.width": 0.05, "plate.0.mesh": [20, 1], "plate.0.root": [0.0, 0.0, 0.0],
            "plate.0.normal_axis": [0.0, 0.0, 1.0]}
    base.update(kw)
    return load_case("aluminium-plate").override(base)


def test_free_floating_tends_to_clamped_for_a_heavy_hub():
    """The free-floating satellite's elastic frequencies exceed the clamped plate's (the hub moves) and
    tend to them as the hub mass and inertia grow (x 1e6: the difference falls to ~1e-6 relative)."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [6, 3]})
    st = Structure(case)
    fc = st.bodies[0].fe.clamped_modes(4)[0]
    ff = free_floating_frequencies(st, 4)
    assert np.all(ff >= fc * (1 - 1e-9))
    heavy = case.override({"hub.mass": 5e8, "hub.inertia": [[4e8, 0, 0], [0, 4e8, 0], [0, 0, 3e8]]})
    fh = free_floating_frequencies(Structure(heavy), 4)
    np.testing.assert_allclose(fh, fc, rtol=1e-5)


def test_modes_json_shape():
    out = modes(load_case("aluminium-plate").override({"plate.0.mesh": [6, 3]}), 3)
    assert len(out["plate_clamped_hz"]) == 1 and len(out["plate_clamped_hz"][0]) == 3
    assert len(out["free_floating_hz"]) == 3 and out["free_floating_hz"][0] > 0


def _free_run(dt, t_end=1.0):
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2], "hub.mass": 20.0,
                                                  "hub.inertia": [[5.0, 0, 0], [0, 6.0, 0], [0, 0, 4.0]]})
    st = Structure(case)
    stp = StructuralStepper(st, SecondOrderAlpha(0.6), "free", tol=1e-11)
    fe = st.bodies[0].fe
    _, V = fe.clamped_modes(1)
    q0 = V[fe.free, 0]
    q0 = 0.05 * q0 / np.abs(q0).max()
    s = stp.initial_state(np.eye(3), np.array([0.02, 0.1, -0.03]), q0)
    p0, H0 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)
    for k in range(int(round(t_end / dt))):
        s, _ = stp.step(s, dt, k)
    p1, H1 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)
    return np.linalg.norm(H1 - H0) / np.linalg.norm(H0), np.linalg.norm(p1 - p0), s


def test_torque_free_satellite_conserves_momenta_to_second_order():
    """No external force or torque: total linear and angular momentum (about the centre of mass) are
    constant for the exact solution.  The generalised-alpha scheme (Chung-Hulbert, Lie-group rotation)
    keeps them to O(dt^2): the fitted order of the drift over two halvings lies in [1.7, 2.3], and the
    quaternion stays unit to round-off (rotation-vector update)."""
    dts = [0.02, 0.01, 0.005]
    res = [_free_run(dt) for dt in dts]
    eH = [r[0] for r in res]
    ep = [r[1] for r in res]
    for e in (eH, ep):
        order = np.polyfit(np.log(dts), np.log(e), 1)[0]
        assert 1.7 <= order <= 2.3, (order, e)
    assert eH[-1] < 1e-7
    A = res[-1][2].A
    assert np.max(np.abs(A.T @ A - np.eye(3))) < 1e-13


def test_bordered_mass_solve_equals_the_assembled_solve():
    """solvers.structural.BorderedMass.solve: block elimination of the 6-row rigid border with a factor of the
    constant M_ff (Schur complement Mrr - Mrf M_ff^-1 Mrf^T) solves the same system as SuperLU on
    the assembled bordered matrix, for a spinning, deflected state; both are backward stable on this
    SPD matrix (cond ~5e10 from the slope-dof scaling), so they agree to ~cond(M) eps relative
    to the solution: 1e-9 of its scale (7e-14 seen); the refined solution's backward error is round-off."""
    import scipy.sparse.linalg as spla
    from thermoflex_warp.fe import linalg
    from thermoflex_warp.solvers.structural import BorderedMass
    st = Structure(load_case("aluminium-plate").override({"plate.0.mesh": [6, 3]}))
    q = np.random.default_rng(3).normal(0.0, 1e-3, st.nf)
    A = np.eye(3)
    _, S, I, Mwf, Sb = st.state_terms(q)
    Mrr, Mrf = st.rigid_block(A, S, I, Mwf, Sb)
    M = BorderedMass(Mrr, Mrf, st.M_ff)
    assert np.abs(np.asarray(Mrf)).max() > 0                      # the border does couple
    Q = np.random.default_rng(4).normal(size=6 + st.nf)
    ref = spla.spsolve(M.sparse().tocsc(), Q)
    got = M.solve(Q, linalg.factorize(st.M_ff))
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    # componentwise backward error (Oettli-Prager) of the refined solution: round-off, <= 1e-13
    Ms = abs(M.sparse())
    assert np.max(np.abs(M @ got - Q) / (Ms @ np.abs(got) + np.abs(Q))) <= 1e-13


@pytest.mark.parametrize("axis, coef_stiff, coef_conv", [([0, 0, 1], 1.193, 0.0), ([0, 1, 0], 0.193, -1.0)])
@pytest.mark.parametrize("ratio", [0.1, 0.3])
def test_rotating_strip_first_bending_frequency(axis, coef_stiff, coef_conv, ratio):
    """Narrow strip spinning at constant Omega = ratio * w0 about an axis through its root (zero hub radius):
    about its normal w^2 = w0^2 + 1.193 Omega^2, about its width axis w^2 = w0^2 + 0.193 Omega^2 (Southwell,
    uniform cantilever); the conventional (unstiffened) model gives w0^2 and w0^2 - Omega^2.  The strip
    (W/L = 0.05, nu = 0.33) differs from the beam by O(nu W/L) in the stiffening coefficient: tolerance
    0.015 on the coefficient; the conventional model's coefficients are exact to the mesh (1e-4)."""
    case = strip_case()
    for stiff, coef, tol in ((True, coef_stiff, 0.015), (False, coef_conv, 1e-4)):
        st = Structure(case, stiffening=stiff)
        w0 = 2 * np.pi * st.bodies[0].fe.clamped_modes(1)[0][0]
        Om = ratio * w0
        f, unstable, _ = spinning_frequencies(st, np.array(axis, float) * Om, 1)
        assert not unstable
        assert ((2 * np.pi * f[0]) ** 2 - w0 ** 2) / Om ** 2 == pytest.approx(coef, abs=tol)


def test_spin_up_bounded_with_stiffening_diverges_without():
    """Spin-up about the strip's width axis through the root (Kane, Ryan & Banerjee 1987 profile) to a
    final rate 1.5 w0: with geometric stiffening the tip stays bounded (w^2 = w0^2 + 0.193 Omega^2 > 0);
    the conventional model has w0^2 - Omega^2 < 0 after the rate passes w0 and its tip grows without
    bound (exponentially, rate sqrt(Omega^2 - w0^2))."""
    case = strip_case(**{"attitude.mode": "prescribed", "attitude.profile": "spin-up", "attitude.initial": [0, 0, 0, 1],
                         "attitude.spin_axis": [0.0, 1.0, 0.0], "plate.0.mesh": [10, 1]})
    st = Structure(case)
    w0 = 2 * np.pi * st.bodies[0].fe.clamped_modes(1)[0][0]
    Om, T = 1.5 * w0, 12.0 * 2 * np.pi / w0
    case = case.override({"attitude.spin_rate": Om, "attitude.spin_time": T, "solver.dt": 0.02,
                          "structure.geometric_stiffening": True, "output.every": 5})
    from thermoflex_warp.errors import ConvergenceError
    res = Simulation(case, mechanical_only=True).run(t_end=2.0 * T, progress=False)
    stiff_tip, t = np.abs(res["tip_deflection"][:, 0]), res["time"]
    after, last = (t > T) & (t < 1.25 * T), t > 1.75 * T
    # stiffened: an undamped vibration of constant amplitude once the rate is constant
    assert stiff_tip[last].max() < 1.1 * stiff_tip[after].max() < 0.05
    # conventional: exponential growth once Omega > w0, until the run stops on a runaway deflection
    with pytest.raises(ConvergenceError, match="runaway deflection") as info:
        Simulation(case.override({"structure.geometric_stiffening": False}), mechanical_only=True).run(
            t_end=2.0 * T, progress=False)
    conv = info.value.results
    conv_tip, tc = np.abs(conv["tip_deflection"][:, 0]), conv["time"]
    assert 0.5 * T < tc[-1] < 2.0 * T and conv_tip[-1] > 10 * stiff_tip.max()   # after the rate passes w0
    early = t < 0.3 * T                                   # Omega << w0: stiffening immaterial
    np.testing.assert_allclose(stiff_tip[early], conv_tip[:early.sum()], rtol=0.1, atol=2e-3 * stiff_tip.max())


def test_mechanical_only_run_records_its_arrays(tmp_path):
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2], "attitude.angular_velocity": [0.0, 0.05, 0.01]})
    res = Simulation(case, mechanical_only=True).run(t_end=1.0, progress=False)
    nt = res["time"].size
    assert res["tip_deflection"].shape == (nt, 1)
    assert res["angular_momentum"].shape == (nt, 3) and res["attitude_quaternion"].shape == (nt, 4)
    # zero for the exact solution; the O(dt^2) drift is tiny against m |w| L ~ 50 N s
    assert np.max(np.abs(res["linear_momentum"])) < 1e-6 * 530.0 * 0.05 * 2.0
    res.save(tmp_path)
    assert (tmp_path / "summary.png").exists()


def test_dt_over_a_twentieth_of_the_first_period_is_refused():
    from thermoflex_warp.errors import CaseError
    with pytest.raises(CaseError, match="solver.dt"):
        Simulation(load_case("aluminium-plate").override({"solver.dt": 0.5}), mechanical_only=True)


def test_controlled_attitude_converges_to_the_target_with_flexible_plates():
    """PD torque on the hub towards nadir (kd = 2 sqrt(kp I), critically damped for the rigid satellite):
    the attitude error falls from its initial 5 deg well below 1 deg within ~3 rigid time constants,
    while the plates (first mode ~0.4 Hz, far above the loop bandwidth) follow quasi-statically."""
    import thermoflex_warp.rotations as att
    from thermoflex_warp.environment.orbit import Orbit
    base = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2]})
    A0 = Orbit.from_case(base).nadir_attitude(0.0) @ att.rotvec_to_matrix([0.0, np.radians(5.0), 0.0])
    q0 = att.matrix_to_quat(A0)
    I = 800.0
    kp = I * 0.2 ** 2                               # natural frequency 0.2 rad/s
    case = base.override({"attitude.mode": "controlled", "attitude.initial": list(q0), "attitude.kp": kp,
                          "attitude.kd": 2 * np.sqrt(kp * I), "solver.dt": 0.1, "output.every": 10})
    res = Simulation(case, mechanical_only=True).run(t_end=40.0, progress=False)
    err = res["attitude_error_deg"]
    assert err[0] == pytest.approx(5.0, rel=1e-6)
    assert err[-1] < 0.5 and np.all(np.diff(err) < 1e-6)


def test_bending_membrane_groups_of_two_plates_do_not_couple():
    """Structure.bending_membrane_groups (per-plate PlateFE.free_groups shifted by the plate offsets)
    partitions the free dofs of a two-plate full model into w-type and u/v dofs that K_ff and M_ff do
    not couple (flat plates: exact zeros), and is None for the reduced model."""
    from thermoflex_warp.config.case import Case
    d = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2]}).to_dict()
    d["plate"].append(dict(d["plate"][0], root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0], length=1.5,
                           mesh=[3, 2]))
    st = Structure(Case.from_dict(d))
    b, m = st.bending_membrane_groups()
    assert len(st.bodies) == 2
    assert np.array_equal(np.sort(np.concatenate([b, m])), np.arange(st.nf))
    for A in (st.K_ff, st.M_ff):
        assert A[b][:, m].count_nonzero() == 0 and A[b][:, b].count_nonzero() > 0 and A[m][:, m].count_nonzero() > 0
    assert Structure(Case.from_dict(d).override({"structure.modes": 3})).bending_membrane_groups() is None


def test_spin_only_run_converges_in_two_iterations_with_one_factorisation():
    """A free-floating satellite spinning about the plate width (leo-solar-array, 4 x 2 mesh, w = 0.05 rad/s,
    mechanical-only, h = 0.05 s): the only elastic motion is the centrifugal membrane stretch, |q| ~ 1e-8 m.
    The Newton test relative to the step's displacement of the plate points (docs/structure.md, Time
    integration: d = max(|q|, L |dtheta|, |dR|)) converges in 2 iterations once the start-up membrane transient of
    the algorithmic accelerations (amplitude x rho_inf per step) has decayed, and never needs more than
    refactor_after = 3, so the tangent is factorised once for the run.  Reference: the old floor
    tol * max(|q|, 1e-9) took 4 iterations and a factorisation in each of the first 10 steps, 3 afterwards
    (issue 14 item 10: 24.6 instead of 66.3 steps/s)."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2], "attitude.angular_velocity": [0.0, 0.05, 0.0]})
    sim = Simulation(case, mechanical_only=True)
    its = []
    for _ in range(40):
        sim.step()
        its.append(sim.solver.iterations)
    stepper = sim.solver.stepper
    assert stepper.factorizations == 1, its
    assert max(its) <= stepper.refactor_after, its
    assert max(its[12:]) <= 2, its
    assert np.max(np.abs(sim.state.q)) < 1e-6                      # the structure did stay (nearly) rigid


def _old_floor_stepper(st, tol):
    """The structural stepper with the convergence test before issue 14 item 10: corrections <= tol * max(|q_n|,
    |q_n+1|, 1e-9), rotation measured with max(plate length, 1 m), no round-off term."""
    class Old(StructuralStepper):
        def displacement_scale(self, s, trial):
            return max(float(np.abs(s.q).max()), float(np.abs(trial.q).max()), 1e-9)

        @property
        def reach(self):
            return max(max(m.length for m in self.st.meshes), 1.0)
    return Old(st, SecondOrderAlpha(0.6), "free", tol=tol)


def test_scaled_newton_test_keeps_the_answer_of_the_old_test_with_elastic_motion(monkeypatch):
    """A spinning free-floating satellite (w = 0.05 rad/s) with real elastic motion (first clamped mode, 1 mm):
    the old test (relative to |q|) was well scaled there, and the new one (docs/structure.md, Time integration)
    gives the same q and attitude to within the sum of the per-step bounds, N tol max(d) (N = 40 steps,
    tol = 1e-8; d = L |dtheta| = 6.7e-3 m dominates here, bound 2.7e-9 m; measured 7e-13 m in q, 7e-10 of |q|)."""
    import thermoflex_warp.solvers.structural as structural
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2]})
    st = Structure(case)
    fe = st.bodies[0].fe
    q0 = fe.clamped_modes(1)[1][fe.free, 0]
    q0 = 1e-3 * q0 / np.abs(q0).max()
    tol, h, n = 1e-8, 0.05, 40
    new = StructuralStepper(st, SecondOrderAlpha(0.6), "free", tol=tol)

    def run(stp):
        s = stp.initial_state(np.eye(3), np.array([0.0, 0.05, 0.0]), q0)
        out, dmax = [], 0.0
        for k in range(n):
            s1, _ = stp.step(s, h, k)
            dmax = max(dmax, new.displacement_scale(s, s1))
            s = s1
            out.append((s.q.copy(), s.A.copy()))
        return out, dmax
    got, dmax = run(new)
    monkeypatch.setattr(structural, "ROUNDOFF", 0.0)
    old, _ = run(_old_floor_stepper(st, tol))
    bound = n * tol * dmax
    dq = max(np.abs(qa - qb).max() for (qa, _), (qb, _) in zip(got, old))
    dA = max(new.reach * np.abs(Aa - Ab).max() for (_, Aa), (_, Ab) in zip(got, old))
    print(f"d_max {dmax:.3e} m, bound {bound:.3e} m, max |dq| {dq:.3e} m, L max |dA| {dA:.3e} m")
    assert dq <= bound and dA <= bound


@pytest.mark.parametrize("name,over", [("aluminium-plate", {"plate.0.mesh": [8, 4]}),
                                       ("aluminium-plate", {"plate.0.mesh": [8, 4], "structure.modes": 5}),
                                       ("two-wing-satellite", {}), ("two-wing-satellite", {"structure.modes": 4})])
def test_tip_deflection_rows_equal_the_bfs_interpolation(name, over):
    """Structure.tip_deflections by one precomputed row of each body's elastic coordinates equals the
    BFS interpolation (fe/plate.bfs_value) of the expanded nodal field at the tip point: the same
    16-term sum (times the modes for the reduced model), so to a few eps of max|w|; a plate, its
    reduced model, a hinged two-panel wing and its reduced model."""
    from thermoflex_warp.fe.plate import bfs_value
    from thermoflex_warp.model import build_model
    st = build_model(load_case(name).override(over), kind="mechanical-only").structure
    q = np.random.default_rng(0).standard_normal(st.nf)
    ref = np.array([bfs_value(m, U.ravel(), *m.tip_point) for m, U in zip(st.meshes, st.plate_fields(q))])
    got = st.tip_deflections(q)
    assert got.shape == ref.shape and np.abs(ref).min() > 1e-3
    assert np.abs(got - ref).max() <= 64 * np.finfo(float).eps * np.abs(ref).max()
