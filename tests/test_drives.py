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


def _momentum_drift(dt):
    panels = [panel(hinge_stiffness=40.0, hinge_damping=0.1), panel(hinge_stiffness=25.0)]
    case = two_wings(panels, attitude={"mode": "free", "angular_velocity": [0.01, 0.02, -0.03]},
                     hub={"mass": 20.0, "inertia": [[5.0, 0.3, 0], [0.3, 6.0, 0], [0, 0, 4.0]]},
                     solver={"dt": dt, "tolerance": 1e-11})
    case = case.override({"wing.1.drive_rate": 0.5 * OMEGA})           # asymmetric: the hub tumbles
    H = tf.Simulation(case, mechanical_only=True).run(t_end=1.0, progress=False).arrays["angular_momentum"]
    return np.abs(H - H[0]).max() / np.linalg.norm(H[0])


def test_momentum_is_conserved_with_drives_and_hinges():
    """A free, tumbling hub with two hinged wings whose drives spin up at different rates: every drive
    and hinge moment is internal, so the total angular momentum is constant for the exact solution; the
    generalised-alpha scheme keeps it to O(dt^2): the fitted order over two halvings lies in [1.7, 2.3]."""
    dts = [0.01, 0.005, 0.0025]
    e = [_momentum_drift(dt) for dt in dts]
    order = np.polyfit(np.log(dts), np.log(e), 1)[0]
    assert 1.7 <= order <= 2.3, (order, e)


def test_the_heating_sees_the_turned_wing():
    """A held hub facing the sun with +z, a wing on +y whose cells start facing +z and turn about y at
    0.2 rad/s: the cell pointing error is the drive angle (cos error = cos phi), to round-off of the
    orbit's sun direction."""
    case = two_wings(attitude={"mode": "prescribed", "profile": "inertial", "initial": "sun"},
                     orbit={"beta_deg": 0.0, "phase_deg": 0.0}, solver={"dt": 0.01, "t_end": 3.0})
    r = tf.Simulation(case).run(progress=False).arrays
    err = np.radians(r["cell_pointing_error_deg"][:, 0])
    np.testing.assert_allclose(np.cos(err), np.cos(r["drive_angle"][:, 0]), atol=1e-9)
    assert r["drive_angle"][-1, 0] > 0.3
