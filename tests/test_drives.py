"""Solar-array drives (issue 17 item 2; structure/drives.py, docs/wings.md 'Drives'): the wing frame
turning relative to the hub, its inertia terms, the drive torque and the reaction on the hub."""
import math

import numpy as np
import pytest

import thermoflex_warp as tf
from thermoflex_warp.config import Case
from thermoflex_warp.structure.drives import Drive

NU0 = {"type": "isotropic", "density": 2700.0, "youngs_modulus": 70e9, "poisson_ratio": 0.0, "expansion": 2.3e-5,
       "conductivity": 150.0, "specific_heat": 900.0}
OMEGA, SPIN_UP = 0.2, 2.0


def panel(h=0.004, **kw):
    return dict(length=1.0, width=0.5, thickness=h, material="nu0", mesh=[4, 2], **kw)


def two_wings(panels=None, rate=OMEGA, hub_inertia=10.0, attitude=None, **sections):
    """Two wings on the hub's +-y faces, spans along +-y, both driven about +y (the -y wing's own axis
    is -y, so its rate is -rate), smooth spin-up over SPIN_UP seconds."""
    panels = panels or [panel()]
    wings = [{"root": [0.0, 0.6, 0.0], "span_axis": [0, 1, 0], "normal_axis": [0, 0, 1], "drive": "prescribed",
              "drive_rate": rate, "drive_spin_up": SPIN_UP, "panel": panels},
             {"root": [0.0, -0.6, 0.0], "span_axis": [0, -1, 0], "normal_axis": [0, 0, 1], "drive": "prescribed",
              "drive_rate": -rate, "drive_spin_up": SPIN_UP, "panel": panels}]
    data = {"name": "drives", "materials": {"nu0": NU0}, "wing": wings,
            "hub": {"mass": 50.0, "inertia": [[hub_inertia, 0, 0], [0, hub_inertia, 0], [0, 0, hub_inertia]]},
            "attitude": attitude or {"mode": "free", "angular_velocity": [0.0, 0.0, 0.0]},
            "solver": {"dt": 0.01, "tolerance": 1e-10}, "structure": {"geometric_stiffening": False}}
    data.update(sections)
    return Case.from_dict(data)


def test_drive_kinematics_are_consistent():
    """phi' and phi'' of the smooth start are the derivatives of phi (central differences to 1e-6), the
    rate reaches drive_rate at drive_spin_up and stays, phi is continuous there."""
    d = Drive(two_wings().wings[0])
    for t in (0.3, 1.1, 1.9, 2.5):
        e = 1e-4
        p0, p1, p2 = (d.kinematics(t + k * e)[0] for k in (-1, 0, 1))
        assert abs((p2 - p0) / (2 * e) - d.kinematics(t)[1]) < 1e-6
        assert abs((d.kinematics(t + e)[1] - d.kinematics(t - e)[1]) / (2 * e) - d.kinematics(t)[2]) < 1e-6
    assert d.kinematics(SPIN_UP)[1] == pytest.approx(OMEGA) and d.kinematics(5.0)[2] == 0.0
    assert abs(d.kinematics(SPIN_UP - 1e-9)[0] - d.kinematics(SPIN_UP + 1e-9)[0]) < 1e-8


def test_free_hub_counter_rotates_by_angular_momentum():
    """Two wings spun up about the hub's y axis by their drives on a free hub at rest: the drive torques
    are internal, so the total angular momentum stays zero and the hub turns the other way,

        (I_hub + 2 I_w) w_y + 2 I_w Omega = 0,    I_w = m W^2 / 12

    (each wing's inertia about its span, which is the hub's y axis through its centre of mass).  After
    the spin-up: within 1e-4 (the wings' elastic twist and the scheme's O(dt^2) drift; measured 2e-6),
    x and z rates zero by symmetry."""
    r = tf.Simulation(two_wings(), mechanical_only=True).run(t_end=3.0, progress=False).arrays
    m = NU0["density"] * 1.0 * 0.5 * 0.004
    Iw = m * 0.5 ** 2 / 12.0
    w_ref = -2.0 * Iw * OMEGA / (10.0 + 2.0 * Iw)
    np.testing.assert_allclose(r["angular_velocity"][-1, 1], w_ref, rtol=1e-4)
    assert np.abs(r["angular_velocity"][:, [0, 2]]).max() < 1e-12
    np.testing.assert_allclose(r["drive_angle"][-1], [OMEGA * (3.0 - SPIN_UP / 2), -OMEGA * (3.0 - SPIN_UP / 2)],
                               rtol=1e-12)
    assert np.abs(r["angular_momentum"]).max() < 1e-4 * 2 * Iw * OMEGA


def test_drive_torque_accelerates_the_wing_on_a_held_hub():
    """An inertially held hub: the drive torque is the wing's inertia about its span times the drive's
    angular acceleration, tau = I_w phi'' (the span is a principal axis through the root: no torque at
    constant rate).  A stiffer 8 mm panel, whose first torsion mode (~38 Hz) the slow spin-up (0.25 Hz)
    excites quasi-statically: within 1 % of the peak (measured 0.3 %), and the torque of the second
    wing the first's, negated (its own axis is -y)."""
    case = two_wings([panel(h=0.008)], attitude={"mode": "prescribed", "profile": "inertial"},
                     solver={"dt": 0.002, "tolerance": 1e-10})
    r = tf.Simulation(case, mechanical_only=True).run(t_end=2.5, progress=False).arrays
    m = NU0["density"] * 1.0 * 0.5 * 0.008
    Iw = m * 0.5 ** 2 / 12.0
    d = Drive(case.wings[0])
    ref = np.array([Iw * d.kinematics(t)[2] for t in r["time"]])
    np.testing.assert_allclose(r["drive_torque"][:, 0], ref, atol=0.01 * np.abs(ref).max())
    np.testing.assert_allclose(r["drive_torque"][:, 1], -r["drive_torque"][:, 0], atol=1e-9 * np.abs(ref).max())


def _momentum_drift(dt, tracking=False):
    panels = [panel(hinge_stiffness=40.0, hinge_damping=0.1), panel(hinge_stiffness=25.0)]
    case = two_wings(panels, attitude={"mode": "free", "angular_velocity": [0.01, 0.02, -0.03]},
                     hub={"mass": 20.0, "inertia": [[5.0, 0.3, 0], [0.3, 6.0, 0], [0, 0, 4.0]]},
                     solver={"dt": dt, "tolerance": 1e-11})
    case = case.override({"wing.1.drive_rate": 0.5 * OMEGA})           # asymmetric: the hub tumbles
    if tracking:                 # the -y wing's drive a sun-tracking servo, 20 deg off the sun at the start
        case = case.override({"wing.1.drive": "sun-tracking", "wing.1.kp": 2.0, "wing.1.kd": 1.0,
                              "wing.1.drive_angle_deg": 20.0, "wing.1.rate_limit": 0.01})
    H = tf.Simulation(case, mechanical_only=True).run(t_end=1.0, progress=False).arrays["angular_momentum"]
    return np.abs(H - H[0]).max() / np.linalg.norm(H[0])


@pytest.mark.parametrize("tracking", [False, True])
def test_momentum_is_conserved_with_drives_and_hinges(tracking):
    """A free, tumbling hub with two hinged wings whose drives spin up at different rates (or one of them
    a sun-tracking servo 20 deg off the sun, its reference slewing at the rate limit behind the sun's
    apparent motion in the tumbling hub): every drive and hinge moment is internal, so the total
    angular momentum is constant for the exact solution; the generalised-alpha scheme keeps it to
    O(dt^2): the fitted order over two halvings lies in [1.7, 2.3]."""
    dts = [0.01, 0.005, 0.0025]
    e = [_momentum_drift(dt, tracking) for dt in dts]
    order = np.polyfit(np.log(dts), np.log(e), 1)[0]
    assert 1.7 <= order <= 2.3, (order, e)


def test_the_heating_sees_the_turned_wing():
    """A held hub facing the sun with +z, a wing on +y whose cells start facing +z and turn about y at
    0.2 rad/s: the cell pointing error is the drive angle (cos error = cos phi), to round-off of the
    orbit's sun direction, and the heating kernel's absorbed sunlight follows cos phi."""
    case = two_wings(attitude={"mode": "prescribed", "profile": "inertial", "initial": "sun"},
                     orbit={"beta_deg": 0.0, "phase_deg": 0.0}, solver={"dt": 0.01, "t_end": 3.0})
    r = tf.Simulation(case).run(progress=False).arrays
    err = np.radians(r["cell_pointing_error_deg"][:, 0])
    np.testing.assert_allclose(np.cos(err), np.cos(r["drive_angle"][:, 0]), atol=1e-9)
    assert r["drive_angle"][-1, 0] > 0.3
    # the heating kernel's own view: the top face's absorbed sunlight at the tip is a S cos(phi) (the wing
    # stays flat to ~1e-6 rad: the deformed normal's share is below 1e-5 of it)
    a, S = case.plates[0].top_absorptivity, case.environment.solar_flux
    np.testing.assert_allclose(r["tip_flux_solar"][:, 0, 0], a * S * np.cos(r["drive_angle"][:, 0]), rtol=1e-5)


def tracking_case(offset_deg=10.0, kp=2.0, kd=1.5, J=0.5, **sections):
    """A hub turning at a constant rate about +y (prescribed, spin profile), one stiff wing on +y whose
    drive tracks the sun: the target turns at the hub's rate backwards, a ramp."""
    wings = [{"root": [0.0, 0.6, 0.0], "span_axis": [0, 1, 0], "normal_axis": [0, 0, 1], "drive": "sun-tracking",
              "drive_angle_deg": offset_deg, "kp": kp, "kd": kd, "rate_limit": 1.0, "drive_inertia": J,
              "panel": [panel(h=0.004)]}]
    data = {"name": "tracking", "materials": {"nu0": NU0}, "wing": wings, "hub": {"mass": 50.0},
            "attitude": {"mode": "prescribed", "profile": "inertial", "initial": "sun"},
            "orbit": {"beta_deg": 0.0, "phase_deg": 0.0},
            "solver": {"dt": 0.01, "tolerance": 1e-10}, "structure": {"geometric_stiffening": False}}
    data.update(sections)
    return Case.from_dict(data)


@pytest.mark.parametrize("spin", [0.0, 0.05])
def test_sun_tracking_drive_follows_the_pd_law(spin):
    """A hub facing the sun with +z, held or spinning at 0.05 rad/s about the drive axis (+y; spun up in
    1 ms), the cells starting 10 deg off the sun: the target phi_t is the sun's angle about the axis, a
    constant or a ramp at -spin, and the servo's error e = phi_t - phi obeys J e'' + kd e' + kp e = 0 (J =
    drive_inertia + the wing's inertia about the axis, m W^2 / 12; the law feeds the target's rate
    forward, so a ramp leaves no steady error), e(0) = -10 deg, e'(0) = -spin: the damped oscillator's
    closed form, to 1e-6 rad held (the law is solved exactly over each step) and to spin x dt = 5e-4 rad
    spinning: the servo samples its target (angle and rate) at each step's start, and the first step
    starts before the 1 ms spin-up, so the ramp reaches it one step late (measured 3.3e-4 rad)."""
    att = ({"mode": "prescribed", "profile": "inertial", "initial": "sun"} if spin == 0.0 else
           {"mode": "prescribed", "profile": "spin-up", "initial": "sun", "spin_axis": [0.0, 1.0, 0.0],
            "spin_rate": spin, "spin_time": 1e-3})
    case = tracking_case(attitude=att)
    r = tf.Simulation(case, mechanical_only=True).run(t_end=4.0, progress=False).arrays
    m = NU0["density"] * 1.0 * 0.5 * 0.004
    J = 0.5 + m * 0.5 ** 2 / 12.0
    kp, kd = 2.0, 1.5
    wn, z = math.sqrt(kp / J), kd / (2.0 * math.sqrt(kp * J))
    wd = wn * math.sqrt(1.0 - z * z)
    e0, ed0 = -math.radians(10.0), -spin
    t = r["time"]
    decay = np.exp(-z * wn * t)
    e = decay * (e0 * np.cos(wd * t) + (ed0 + z * wn * e0) / wd * np.sin(wd * t))
    target = -spin * t                            # the sun's angle about +y in hub axes (phi from +z)
    np.testing.assert_allclose(target - r["drive_angle"][:, 0], e, atol=1e-6 if spin == 0.0 else spin * 0.01)
    assert np.abs(e).max() > 0.1


def test_saved_state_with_a_servo_resumes_exactly(tmp_path):
    """The servo's state (angle, rate, reference) is part of the State: a coupled run of the bundled
    two-wing satellite (shortened, coarse) saved after 3 steps, loaded into a new Simulation and stepped
    on equals the uninterrupted run to 1e-12 relative (round-off), and its drive field moved."""
    case = tf.load_case("two-wing-satellite").override(
        {**{f"wing.{w}.panel.{k}.mesh": [2, 2] for w in range(2) for k in range(3)},
         "environment.earth_view_samples": 4})
    a = tf.Simulation(case)
    for _ in range(3):
        a.step()
    path = a.state.save(tmp_path / "state.npz")
    a.state = a.state
    for _ in range(3):
        a.step()
    b = tf.Simulation(case)
    b.state = tf.State.load(path)
    for _ in range(3):
        b.step()
    assert a.state.drive.shape == (2, 3)
    assert b.state.equals(a.state, rtol=1e-12)
    assert not np.allclose(a.state.drive, tf.State.load(path).drive, rtol=0, atol=1e-12)


def test_prescribed_angle_profile():
    """A prescribed drive's angle table (drive_times, drive_angles_deg): the drive angle passes through
    the table's angles (a clamped cubic spline: at rest at both ends) and holds the last one after the
    table; on a held hub the drive's angular impulse is the wing's angular momentum about its span,
    int_0^t tau dt = I_w phi'(t) (the spline's phi'' steps at t = 0 and rings the wing's 38 Hz torsion,
    whose impulse is bounded by its amplitude I_w phi''(0) / omega: 1 % of I_w max phi' here; 3 %)."""
    case = two_wings([panel(h=0.008)], attitude={"mode": "prescribed", "profile": "inertial"},
                     solver={"dt": 0.002, "tolerance": 1e-10})
    table = {"drive_rate": 0.0, "drive_times": [0.0, 1.0, 2.0], "drive_angles_deg": [5.0, 12.0, 20.0]}
    case = case.override({**{f"wing.0.{k}": v for k, v in table.items()},
                          **{f"wing.1.{k}": v for k, v in table.items()}})
    r = tf.Simulation(case, mechanical_only=True).run(t_end=2.5, progress=False).arrays
    t = r["time"]
    for tk, ak in zip(table["drive_times"], table["drive_angles_deg"]):
        k = int(np.argmin(np.abs(t - tk)))
        assert abs(t[k] - tk) < 1e-9
        assert r["drive_angle"][k, 0] == pytest.approx(math.radians(ak), abs=1e-12)
    assert r["drive_angle"][-1, 0] == pytest.approx(math.radians(20.0), abs=1e-12)
    d = Drive(case.wings[0])
    Iw = NU0["density"] * 1.0 * 0.5 * 0.008 * 0.5 ** 2 / 12.0
    tau = r["drive_torque"][:, 0]
    impulse = np.concatenate([[0.0], np.cumsum(0.5 * (tau[1:] + tau[:-1]) * np.diff(t))])
    ref = np.array([Iw * d.kinematics(x)[1] for x in t])
    np.testing.assert_allclose(impulse, ref, atol=0.03 * np.abs(ref).max())



def test_sun_tracking_slews_at_the_rate_limit():
    """The hub spinning at 0.05 rad/s about the drive axis, the servo limited to 0.02 rad/s: the
    reference slews at the limit behind the sun, and the drive, once its PD transient has died out
    (e^(-zeta wn t) after the reference settles on the limit: measured 3e-4 rad/s off at 6 s, 4e-6 at
    9 s), turns at -0.02 rad/s at 10 s: within 2e-4 rad/s."""
    att = {"mode": "prescribed", "profile": "spin-up", "initial": "sun", "spin_axis": [0.0, 1.0, 0.0],
           "spin_rate": 0.05, "spin_time": 1e-3}
    case = tracking_case(attitude=att).override({"wing.0.rate_limit": 0.02})
    r = tf.Simulation(case, mechanical_only=True).run(t_end=10.0, progress=False).arrays
    rate = np.diff(r["drive_angle"][-2:, 0]) / np.diff(r["time"][-2:])
    assert rate[0] == pytest.approx(-0.02, abs=2e-4)


def test_sun_tracking_points_bottom_cells():
    """Cells on the bottom face (cell_face = "bottom"): the servo points the panels' -z at the sun (the
    target is pi away from the top face's): after 10 s the drive angle is +-pi to 1e-3 rad; the rigid
    satellite's ideal pointing (thermal-only) has the cells' pointing error 0."""
    case = tracking_case().override({"wing.0.panel.0.cell_face": "bottom", "solver.thermal_dt": 1.0})
    r = tf.Simulation(case, mechanical_only=True).run(t_end=10.0, progress=False).arrays
    assert abs(abs(r["drive_angle"][-1, 0]) - math.pi) < 1e-3          # the top face turned away: phi = +-pi
    rt = tf.Simulation(case, thermal_only=True).run(t_end=3.0, progress=False).arrays
    assert np.abs(rt["cell_pointing_error_deg"][:, 0]).max() < 1e-6


def _composite_profile(hub, drive, s):
    """The hub-then-drive attitude as one prescribed profile: A = A_h R_s(psi), w = R^T w_h + psi' s,
    w' = R^T w_h' + (R^T w_h) x (psi' s) + psi'' s (rotations about the fixed axis s commute)."""
    from thermoflex_warp.rotations import rotvec_to_matrix

    def profile(t):
        A_h, w_h, wd_h = hub(t)
        psi, rate, acc = drive.kinematics(t)
        R = rotvec_to_matrix((psi - drive.phi0) * s)
        w = R.T @ w_h + rate * s
        wd = R.T @ wd_h + np.cross(R.T @ w_h, rate * s) + acc * s
        return A_h @ R, w, wd
    return profile


def test_turning_wing_equals_a_wing_on_a_turning_hub():
    """The drive's relative-rotation terms, all of them (rigid, elastic, the turning frame's stiffening):
    a hinged wing turned by its drive (smooth spin-up to 0.3 rad/s about +y) on a hub tumbling at
    0.2 rad/s about an oblique axis, both prescribed, is the same motion as the same wing held by a fixed
    drive on a hub whose prescribed attitude is the composition A_h(t) R_s(psi(t)) (root on the drive axis
    through the hub's centre).  The elastic coordinates agree to 1e-9 of their size after 100 steps
    (Newton tolerance 1e-12), the root loads and the joints' moments in wing axes (from the step-end
    accelerations, whose Newton corrections differ between the two runs' round-off) to 1e-7."""
    from thermoflex_warp.rotations import rotvec_to_matrix
    from thermoflex_warp.solvers.structural import SecondOrderAlpha, StructuralStepper
    from thermoflex_warp.structure.system import Structure
    panels = [panel(hinge_stiffness=40.0), panel()]
    wing = {"root": [0.0, 0.6, 0.0], "span_axis": [0, 1, 0], "normal_axis": [0, 0, 1], "panel": panels}
    data = {"name": "ab", "materials": {"nu0": NU0}, "hub": {"mass": 50.0}, "solver": {"dt": 0.005}}
    turning = Case.from_dict({**data, "wing": [dict(wing, drive="prescribed", drive_rate=0.3, drive_spin_up=0.2)]})
    fixed = Case.from_dict({**data, "wing": [wing]})
    a_axis = np.array([0.6, 0.0, 0.8])
    hub = lambda t: (rotvec_to_matrix(0.2 * t * a_axis), 0.2 * a_axis, np.zeros(3))
    st_b, st_a = Structure(turning), Structure(fixed)
    d = st_b.drives[0]
    runs = []
    for st, prof in ((st_b, hub), (st_a, _composite_profile(hub, d, d.axis))):
        stp = StructuralStepper(st, SecondOrderAlpha(0.6), "prescribed", profile=prof, tol=1e-12)
        s = stp.initial_state(None, None)
        for k in range(100):
            s, _ = stp.step(s, 0.005, k)
        st.set_time(s.t)
        runs.append((s, st.joint_loads(s.A, s.Rdd, s.w, s.wd, s.q, s.qd, s.qdd, balance=True)))
    (sb, lb), (sa, la) = runs
    assert np.abs(sb.q).max() > 1e-6
    np.testing.assert_allclose(sb.q, sa.q, rtol=0, atol=1e-9 * np.abs(sa.q).max())
    for x, y in zip(lb, la):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-7 * np.abs(y).max())
