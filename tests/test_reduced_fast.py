"""The reduced model's dense structural step (solvers/reduced_fast.py, kernels/reduced_step.py,
docs/reduced-step.md) against StructuralStepper, the stepper it replaces.

Both solve the same generalised-alpha equations with the same modified-Newton policy and the same
convergence test, each converged iterate within tol * d of its step's solution (docs/structure.md,
Time integration: corrections of the plate points' positions below tol * d + 1e-14 L, d the step's
displacement scale).  Two such runs therefore differ by at most 2 tol d_max per step in the positions
(q, R and L * the attitude angle), summed over the steps: the bound asserted below, with N steps,
d_max the largest d of the run.  In practice they take the same iterations and differ by round-off.
"""
import numpy as np
import pytest

from thermoflex_warp import load_case
from thermoflex_warp.model import build_model
from thermoflex_warp.rotations import matrix_to_rotvec
from thermoflex_warp.simulation import Simulation
from thermoflex_warp.solvers.mechanical import mech_state, structural_stepper
from thermoflex_warp.solvers.reduced_fast import ENV, ReducedStepper
from thermoflex_warp.solvers.structural import StructuralStepper

STEPS = 200
BASE = {"plate.0.mesh": [8, 2], "structure.modes": 6, "structure.initial_modal_amplitude": [[0.02, 0.005]],
        "structure.geometric_stiffening": True, "damping.rayleigh_mass": 0.01, "damping.rayleigh_stiffness": 1e-3,
        "damping.modal_ratios": [0.02, 0.01], "attitude.angular_velocity": [0.0, 0.05, 0.02], "hub.mass": 50.0,
        "hub.inertia": [[20.0, 0.0, 0.0], [0.0, 25.0, 0.0], [0.0, 0.0, 30.0]]}
MODES = {
    "free": {},
    "prescribed": {"attitude.mode": "prescribed", "attitude.profile": "spin-up", "attitude.spin_rate": 0.2,
                   "attitude.spin_time": 4.0},
    "controlled": {"attitude.mode": "controlled", "attitude.kp": 2.0, "attitude.kd": 20.0},
    "loads": {"load": [{"type": "plate_force", "amplitude": 5.0, "direction": [0.0, 0.6, 0.8], "plate": 0,
                        "point": [2.0, 0.25], "profile": "ramp", "duration": 2.0},
                       {"type": "hub_torque", "amplitude": 0.5, "direction": [0.0, 0.0, 1.0], "profile": "pulse",
                        "t0": 1.0, "duration": 1.0}]},
}


def _reference(stp):
    """StructuralStepper with the same structure, scheme, callbacks and tolerances as ``stp``."""
    return StructuralStepper(stp.st, stp.scheme, mode=stp.mode, profile=stp.profile, torque=stp.torque,
                             torque_gains=(stp.kp, stp.kd), f_ext=stp.f_ext, kg_thermal=stp.kg_thermal, tol=stp.tol,
                             max_iter=stp.max_iter, loads=stp.loads)


def _compare(model, fast, steps=STEPS):
    """Run ``fast`` and its reference side by side from the model's initial state; (largest position
    difference [m], its bound 2 N tol d_max [m], total iterations fast, reference)."""
    ref = _reference(fast)
    a = b = mech_state(model.initial_state())
    h = model.dt
    L = fast.reach
    diff, dmax, its = 0.0, 0.0, [0, 0]
    for k in range(steps):
        a1, ia = fast.step(a, h, k)
        b1, ib = ref.step(b, h, k)
        dmax = max(dmax, ref.displacement_scale(b, b1))
        a, b = a1, b1
        its[0] += ia
        its[1] += ib
        diff = max(diff, float(np.abs(a.q - b.q).max()), float(np.abs(a.R - b.R).max()),
                   L * float(np.linalg.norm(matrix_to_rotvec(a.A.T @ b.A))))
    return diff, 2.0 * steps * fast.tol * dmax, its


@pytest.mark.parametrize("tier", ["kernel", "dense"])
@pytest.mark.parametrize("mode", list(MODES))
def test_fast_step_equals_structural_stepper(mode, tier, monkeypatch):
    """Free, prescribed (spin-up) and PD-controlled hubs and the case's loads (a ramped tip force, a hub
    torque pulse), with geometric stiffening, Rayleigh and modal damping, 200 steps of 0.05 s: the
    dense step (the Warp kernel, or NumPy where asked or where loads act) gives StructuralStepper's
    answer within the Newton-tolerance bound of the module docstring, in about the same iterations."""
    if tier == "dense":
        monkeypatch.setenv(ENV, "dense")
    model = build_model(load_case("aluminium-plate").override({**BASE, **MODES[mode]}), kind="mechanical-only")
    fast = structural_stepper(model)
    assert isinstance(fast, ReducedStepper) and fast.fallback is None
    # the kernel does not take the case's loads: the dense tier runs them
    assert fast.tier == ("dense" if mode == "loads" else tier), getattr(fast, "kernel_fallback", None)
    diff, bound, its = _compare(model, fast)
    assert diff <= bound, (diff, bound)
    assert abs(its[0] - its[1]) <= 0.02 * its[1], its


def test_stiffening_off_and_two_plates():
    """Without geometric stiffening, and with a second plate on the hub's -x face (the invariants stacked
    over the plates in hub axes): the same bound."""
    case = load_case("aluminium-plate").override({**BASE, "structure.geometric_stiffening": False})
    p0 = dict(case.to_dict()["plate"][0])
    p1 = dict(p0, root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0], length=1.5, mesh=[6, 2])
    case = case.override({"plate": [p0, p1], "structure.initial_modal_amplitude": [[0.02], [0.0, 0.01]]})
    model = build_model(case, kind="mechanical-only")
    fast = structural_stepper(model)
    assert fast.tier == "kernel"
    diff, bound, its = _compare(model, fast, 100)
    assert diff <= bound, (diff, bound)


def test_full_model_and_switch_keep_structural_stepper(monkeypatch):
    """modes = 0 keeps StructuralStepper itself; THERMOFLEX_REDUCED_STEP=reference runs its Newton in the
    reduced model."""
    case = load_case("aluminium-plate").override({"plate.0.mesh": [4, 2]})
    assert type(structural_stepper(build_model(case, kind="mechanical-only"))) is StructuralStepper
    monkeypatch.setenv(ENV, "reference")
    stp = structural_stepper(build_model(case.override(BASE), kind="mechanical-only"))
    assert stp.tier == "reference" and not stp.fast


def test_a_wrong_invariant_is_caught_and_falls_back():
    """The construction check compares the dense equations with the Structure's own at a random state:
    a corrupted dense copy of an invariant sends the stepper to StructuralStepper's Newton."""
    model = build_model(load_case("aluminium-plate").override(BASE), kind="mechanical-only")
    stp = structural_stepper(model)
    assert stp.check() is None
    stp.d.B0 = stp.d.B0 * (1.0 + 1e-6)
    stp.d.Lq[9 * stp.d.n:9 * stp.d.n + 9] = stp.d.B0
    assert stp.check() is not None


def test_free_hub_conserves_angular_momentum_to_second_order():
    """Torque-free hub: the angular momentum about the centre of mass is constant for the exact solution
    (docs/structure.md, Momentum conservation).  The generalised-alpha scheme keeps it to O(h^2), and the
    Newton error adds at most ~2 tol |H| a step (a rate error 2 tol |w|, docs/structure.md): with tol =
    1e-12 that is <= 4e-10 relative over the 200 steps of the finest run, more than 10x below the scheme's
    drift, so the fast step's drift over 2 s must fall with the fitted order of the scheme, in [1.7, 2.3],
    as StructuralStepper's does (test_structure.py)."""
    tol = 1e-12
    case = load_case("aluminium-plate").override({**BASE, "solver.tolerance": tol,
                                                  "structure.initial_modal_amplitude": [[0.05]]})
    errs = []
    dts = [0.04, 0.02, 0.01]
    for dt in dts:
        model = build_model(case.override({"solver.dt": dt}), kind="mechanical-only")
        stp = structural_stepper(model)
        assert stp.tier == "kernel"
        st = model.structure
        s = mech_state(model.initial_state())
        H0 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)[1]
        for k in range(int(round(2.0 / dt))):
            s, _ = stp.step(s, dt, k)
        H1 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)[1]
        errs.append(np.linalg.norm(H1 - H0) / np.linalg.norm(H0))
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 1.7 <= order <= 2.3, (order, errs)
    assert errs[-1] > 10 * 2 * tol * round(2.0 / dts[-1]), errs    # the scheme's drift, not the Newton error


def test_coupled_reduced_run_equals_the_regression_reference():
    """The coupled reduced regression run (tests/regression: leo-reduced, 6 x 3 mesh, 4 modes, 40 steps) with
    the dense step against the stored results of StructuralStepper (test_regression runs that case with
    the reference stepper): the same Newton iterations, every array within test_regression's RTOL of its
    largest value plus its floor ATOL (the round-off of another NumPy / SciPy build: that test's docstring) but
    the linear momentum, which is zero for the exact solution and round-off of ~5e-10 N s in both runs
    (there within RTOL of the momentum scale m |w| L)."""
    from test_regression import ATOL, RTOL
    import sys
    from pathlib import Path
    here = Path(__file__).resolve().parent / "regression"
    sys.path.insert(0, str(here))
    from runs import case_of, flags_of
    flags, t_end = flags_of("leo-reduced")
    sim = Simulation(case_of("leo-reduced"), **flags)
    assert sim.solver.stepper.tier == "kernel"
    got = dict(sim.run(t_end=t_end, progress=False).arrays)
    with np.load(here / "reference" / "leo-reduced.npz") as z:
        ref = {k: z[k] for k in z.files}
    st = sim.model.structure
    scale_p = st.mass * float(np.abs(ref["angular_velocity"]).max()) * sim.solver.stepper.reach
    for k, b in ref.items():
        a = np.asarray(got[k])
        if b.dtype.kind in "iu":
            assert np.array_equal(a, b), k
            continue
        scale = scale_p if k == "linear_momentum" else max(float(np.abs(b).max()) if b.size else 0.0, 1e-300)
        assert float(np.abs(a - b).max(initial=0.0)) <= RTOL * scale + ATOL.get(k, 0.0), k
