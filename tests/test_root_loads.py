"""Root loads of the plates (issue 17 item 4, `root_force` / `root_moment`; docs/structure.md
'Root loads'): each plate's momentum balance in the floating frame, checked against the hub's own
equations of motion (Newton's third law at the roots) and against statics."""
import numpy as np
import pytest

import thermoflex_warp as tf
from thermoflex_warp.recorder import RecordPoint


def free_case(dt):
    """The aluminium plate on a free hub spinning about all three axes, its first two clamped modes
    moving, and a ramped oblique force near the tip: every term of the balance is exercised (hub
    translation and angular acceleration, centrifugal, Coriolis, the elastic accelerations, the
    external load)."""
    return tf.load_case("aluminium-plate").override({
        "plate.0.mesh": [6, 2], "attitude.mode": "free", "attitude.angular_velocity": [0.02, -0.03, 0.05],
        "structure.initial_modal_velocity": [[0.05, 0.02]], "solver.dt": dt,
        "load": [{"type": "plate_force", "plate": 0, "point": [1.0, 0.2], "direction": [0.0, 0.6, 0.8],
                  "amplitude": 2.0, "profile": "ramp", "t0": 0.0, "duration": 1.0}]})


def hub_residual(dt, t_end=2.0):
    """Largest residual over the second half of the run (after the load's ramp) of the hub's equations with the plate's root
    loads as the only forces on it (no hub loads), relative to the root load, (translation, rotation):

        m_h A^T R'' + C F = 0,     I_h w' + w x (I_h w) + C M_root + r_root x C F = 0   (hub axes)."""
    sim = tf.Simulation(free_case(dt), mechanical_only=True)
    st = sim.model.structure
    b = st.bodies[0]
    out = []
    for _ in range(int(round(t_end / dt))):
        s = sim.step(dt)
        F, M = RecordPoint(sim.model, s, 0).root_loads
        Fh = b.C @ F[0]
        Mh = b.C @ M[0] + np.cross(b.root, Fh)
        rt = st.hub_mass * (s.A.T @ s.Rdd) + Fh
        rr = st.hub_inertia @ s.wd + np.cross(s.w, st.hub_inertia @ s.w) + Mh
        out.append((np.abs(rt).max() / np.abs(Fh).max(), np.abs(rr).max() / np.abs(Mh).max()))
    return np.array(out[len(out) // 2:]).max(axis=0)


def test_root_loads_balance_the_hub_equations():
    """Newton's third law at the root: the load the hub applies to the plate, taken back on the hub, is
    what the integrator's hub accelerations need.  The generalised-alpha balance holds at the scheme's
    intermediate instant, so at the step's end the residual is O(h): below 1e-3 of the load at
    h = 4 ms (measured 1.3e-4) and halving with h (ratio 0.5 +- 0.1).  A wrong sign in any term (the
    centrifugal and Coriolis ones are ~1 % of the load here) would leave a residual that does not
    shrink."""
    r1 = hub_residual(0.004)
    r2 = hub_residual(0.002)
    assert np.all(r1 < 1e-3)
    np.testing.assert_allclose(r2 / r1, 0.5, atol=0.1)


def test_static_root_loads_carry_the_external_load():
    """A prescribed, inertially held hub and the plate at rest (the initial state, no thermal loads: a
    mechanical-only run with the load on at t = 0 and velocities zero): the root carries the external
    force, F_root = -F, and its moment about the root point, M_root = -(p - r_root) x F (plate axes;
    statics: the initial accelerations are those of the load's first instant, so the check is on the
    static share, F_root + m a_cg = -F, exactly)."""
    case = tf.load_case("aluminium-plate").override({
        "plate.0.mesh": [6, 2], "attitude.mode": "prescribed", "attitude.profile": "inertial",
        "load": [{"type": "plate_force", "plate": 0, "point": [1.5, 0.1], "direction": [0.0, 0.0, 1.0],
                  "amplitude": 3.0, "profile": "step", "t0": 0.0}]})
    sim = tf.Simulation(case, mechanical_only=True)
    s = sim.state
    st = sim.model.structure
    b = st.bodies[0]
    F, M = RecordPoint(sim.model, s, 0).root_loads
    Sb = b.translation_coupling()
    inertial_F = b.C.T @ (Sb @ s.qdd)                    # the plate's own inertia, m a_cg, at the start
    inertial_M = b.C.T @ (b.rotation_coupling(b.B(s.q)) @ s.qdd - np.cross(b.root, Sb @ s.qdd))
    np.testing.assert_allclose(F[0] - inertial_F, [0.0, 0.0, -3.0], atol=1e-9)
    np.testing.assert_allclose(M[0] - inertial_M, -np.cross([1.5, 0.1, 0.0], [0.0, 0.0, 3.0]), atol=1e-9)


def test_root_loads_are_in_the_results():
    res = tf.Simulation(tf.load_case("aluminium-plate").override({"plate.0.mesh": [6, 2]}),
                        mechanical_only=True).run(t_end=0.05, progress=False)
    assert res["root_force"].shape == (len(res["time"]), 1, 3)
    assert res["root_moment"].shape == (len(res["time"]), 1, 3)
    assert np.all(np.isfinite(res["root_moment"]))


@pytest.mark.parametrize("initial, cell_face, expected", [(None, "top", 80.0), (None, "bottom", 100.0),
                                                          ("sun", "top", 0.0)])
def test_cell_pointing_error(initial, cell_face, expected):
    """`cell_pointing_error_deg` = acos(n_cells . s): the thermal-flutter hub is turned 80 deg about +y from
    sun-pointing (the sun 10 deg above the top face: 80 deg; cells on the bottom face: 100 deg); held
    sun-pointing ("sun": hub +z, the plate's normal, at the sun) the cells face it (0 deg), to round-off."""
    over = {"plate.0.mesh": [8, 2], "plate.0.cell_face": cell_face}
    if initial is not None:
        over["attitude.initial"] = initial
    res = tf.Simulation(tf.load_case("thermal-flutter").override(over)).run(t_end=0.2, progress=False)
    np.testing.assert_allclose(res["cell_pointing_error_deg"][:, 0], expected, atol=1e-6)
