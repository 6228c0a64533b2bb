"""Hinged multi-panel wings (issue 17 items 1, 2, 4, 6; docs/wings.md): the wing's finite-element
model (fe/wing.py), its floating-frame body (structure/bodies.WingBody), the hinge and root loads."""
import numpy as np
import pytest
from scipy.optimize import brentq

import thermoflex_warp as tf
from thermoflex_warp.analysis.modes import free_floating_frequencies, modes
from thermoflex_warp.config import Case
from thermoflex_warp.errors import CaseError
from thermoflex_warp.recorder import RecordPoint
from thermoflex_warp.solvers.structural import SecondOrderAlpha, StructuralStepper
from thermoflex_warp.structure.system import Structure

#: an isotropic aluminium with nu = 0: a narrow plate's cylindrical bending is exactly a beam's
NU0 = {"type": "isotropic", "density": 2700.0, "youngs_modulus": 70e9, "poisson_ratio": 0.0, "expansion": 2.3e-5,
       "conductivity": 150.0, "specific_heat": 900.0}


def panel(length=1.0, width=0.5, thickness=0.002, mesh=(4, 2), **kw):
    return dict(length=length, width=width, thickness=thickness, material="nu0", mesh=list(mesh), **kw)


def wing_case(panels, yoke=0.0, wings=None, **sections):
    data = {"name": "wing-test", "hub": {"mass": 100.0}, "materials": {"nu0": NU0},
            "wing": wings if wings is not None else [{"root": [0.5, 0.0, 0.0], "yoke_length": yoke, "panel": panels}]}
    data.update(sections)
    return Case.from_dict(data)


def test_rigid_panel_on_a_hinge_spring():
    """A stiff panel (50 mm thick) on a line hinge k_h at the end of a yoke, hub held: the rigid plate
    on a torsion spring, omega = sqrt(k_h / J), J = m L^2 / 3 about the hinge line.  The panel's own
    bending lowers it by a share of order (f / f_cantilever)^2 (Rayleigh; 2.7e-6 and 3.2e-5 here), the
    bound of the check."""
    L, W, h = 1.0, 0.5, 0.05
    for kh in (10.0, 100.0):
        case = wing_case([panel(L, W, h, (4, 2), hinge_stiffness=kh)], yoke=0.3)
        f = Structure(case).bodies[0].fe.clamped_modes(3)[0][0]
        m = NU0["density"] * L * W * h
        f_ref = np.sqrt(kh / (m * L ** 2 / 3.0)) / (2.0 * np.pi)
        f_cant = 1.8751 ** 2 * np.sqrt(NU0["youngs_modulus"] * h ** 2 / 12.0 / NU0["density"]) / L ** 2 / (2 * np.pi)
        assert abs(f / f_ref - 1.0) < (f_ref / f_cant) ** 2, (kh, f, f_ref)


def elastically_restrained_beam(R, count):
    """Roots beta L of the Euler-Bernoulli cantilever on a rotational root spring, R = K L / EI
    (w(0) = 0, EI w''(0) = K w'(0), w''(L) = w'''(L) = 0, w = A cos + B sin + C cosh + D sinh of beta x)."""
    def det(lam):
        c, s, ch, sh = np.cos(lam), np.sin(lam), np.cosh(lam), np.sinh(lam)
        return np.linalg.det(np.array([[1, 0, 1, 0], [-lam, -R, lam, -R], [-c, -s, ch, sh], [s, -c, sh, ch]]))
    grid = np.linspace(0.05, 12.0, 3000)
    v = [det(x) for x in grid]
    return [brentq(det, grid[i], grid[i + 1]) for i in range(grid.size - 1) if v[i] * v[i + 1] < 0][:count]


def test_flexible_panel_on_a_hinge_spring_converges_to_the_beam():
    """A 2 mm panel (nu = 0, one element across: cylindrical bending, a beam) on a root hinge spring
    k_h = 50 N m/rad: its first bending frequency against the elastically restrained Euler-Bernoulli
    cantilever (the frequency equation above, EI = E W h^3 / 12).  The BFS element converges at
    O(h^4) in frequency: the error falls by 16 +- 30 % a halving (measured 15.9, 16.1) and is below
    1e-6 at 16 elements."""
    L, W, h, kh = 1.0, 0.5, 0.002, 50.0
    EI = NU0["youngs_modulus"] * W * h ** 3 / 12.0
    mu = NU0["density"] * W * h
    lam = elastically_restrained_beam(kh * L / EI, 1)[0]
    f_ref = (lam / L) ** 2 * np.sqrt(EI / mu) / (2 * np.pi)
    errs = []
    for nx in (4, 8, 16):
        f = Structure(wing_case([panel(L, W, h, (nx, 1), hinge_stiffness=kh)])).bodies[0].fe.clamped_modes(2)[0][0]
        errs.append(abs(f / f_ref - 1.0))
    assert errs[-1] < 1e-6
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    np.testing.assert_allclose(ratios, 16.0, rtol=0.3)


def two_latched_and_long(**sections):
    """Two latched 1 m panels (4 + 4 elements) and the 2 m plate of 8 elements in their place."""
    wing = wing_case([panel(mesh=(4, 2)), panel(mesh=(4, 2))], **sections)
    long = Case.from_dict({"name": "long", "hub": {"mass": 100.0}, "materials": {"nu0": NU0}, **sections,
                           "plate": [dict(panel(2.0, mesh=(8, 2)), root=[0.5, 0.0, 0.0])]})
    return wing, long


def test_latched_panels_are_one_long_plate():
    """Two panels joined by latched (rigid) joints share every nodal dof of their common edge: the wing's
    FE space is the long plate's, so its clamped and free-floating frequencies and its floating-frame
    invariants (mass, first and second moments) are the plate's to round-off (the free-floating
    frequencies to the dense generalised eigensolver's eps lambda_max / lambda_1 ~ 1e-16 x 1e8, with
    six rigid zeros beside them: 1e-7; measured 3e-9)."""
    wing, long = two_latched_and_long()
    sw, sl = Structure(wing), Structure(long)
    assert sw.nf == sl.nf
    np.testing.assert_allclose(sw.bodies[0].fe.clamped_modes(6)[0], sl.bodies[0].fe.clamped_modes(6)[0], rtol=1e-10)
    np.testing.assert_allclose(free_floating_frequencies(sw, 4), free_floating_frequencies(sl, 4), rtol=1e-7)
    _, Sw, Iw, _, _ = sw.state_terms(np.zeros(sw.nf))
    _, Sl, Il, _, _ = sl.state_terms(np.zeros(sl.nf))
    np.testing.assert_allclose(Sw, Sl, rtol=1e-13)
    np.testing.assert_allclose(Iw, Il, rtol=1e-13)


def test_latched_wing_run_equals_the_long_plate_run():
    """The same satellite in motion (free hub spinning, a ramped force on the outboard panel at the
    long plate's point x = 1.6 m): the tip deflection of the outboard panel and the root loads equal the
    long plate's to the Newton tolerance (the dof orders differ, so the round-off does)."""
    spin = {"attitude": {"mode": "free", "angular_velocity": [0.01, 0.03, -0.02]},
            "solver": {"dt": 0.01, "tolerance": 1e-11}}
    wing, long = two_latched_and_long(**spin)
    force = {"type": "plate_force", "direction": [0.0, 0.6, 0.8], "amplitude": 1.0, "profile": "ramp", "t0": 0.0,
             "duration": 0.2}
    wing = wing.override({"load": [dict(force, plate=1, point=[0.6, 0.1])]})
    long = long.override({"load": [dict(force, plate=0, point=[1.6, 0.1])]})
    rw = tf.Simulation(wing, mechanical_only=True).run(t_end=0.3, progress=False).arrays
    rl = tf.Simulation(long, mechanical_only=True).run(t_end=0.3, progress=False).arrays
    scale = np.abs(rl["tip_deflection"]).max()
    np.testing.assert_allclose(rw["tip_deflection"][:, 1], rl["tip_deflection"][:, 0], atol=1e-7 * scale)
    for key in ("root_force", "root_moment"):
        np.testing.assert_allclose(rw[key], rl[key], atol=1e-7 * np.abs(rl[key]).max())
    # the latched joint's moment is the long plate's internal bending moment there: the root's for joint 0
    np.testing.assert_allclose(rw["hinge_moment"][:, 0], rl["root_moment"][:, 0, 1], atol=1e-7 * np.abs(rl["root_moment"]).max())


def hinged_case(**sections):
    sections.setdefault("solver", {"dt": 0.01})
    return wing_case([panel(mesh=(4, 2), hinge_stiffness=40.0, hinge_damping=0.2),
                      panel(mesh=(4, 2), hinge_stiffness=25.0, hinge_damping=0.1)], yoke=0.2, **sections)


def test_hinge_moment_is_the_spring_and_damper_moment():
    """The moment about a hinge line from the momentum balance of the panels outboard of it equals the
    hinge's own k_h d + c_h d' (d = int (w_x,out - w_x,in) dy / W), which `hinge_moment` reports: the
    rigid rotation of the outboard panels about the hinge line is in the FE space, its virtual work
    sees no panel strain, only the hinge.  Checked on the initial state of a spinning free hub with the
    wing in its first two modes (consistent accelerations M a0 = Q, solved to round-off): to 1e-7 of
    the largest moment (measured 2e-8).  Without geometric stiffening and damping: the prestress Kg q
    and a Rayleigh damping force do work on that rotation too; later states carry the integrator's
    acceleration error (docs/wings.md, 'Loads')."""
    case = hinged_case(attitude={"mode": "free", "angular_velocity": [0.02, 0.05, -0.03]},
                       structure={"initial_modal_amplitude": [[0.05, 0.01]], "initial_modal_velocity": [[0.02, 0.05]],
                                  "geometric_stiffening": False})
    sim = tf.Simulation(case, mechanical_only=True)
    s = sim.state
    st = sim.model.structure
    _, _, hinge = RecordPoint(sim.model, s, 0).joint_loads
    _, _, bal = st.joint_loads(s.A, s.Rdd, s.w, s.wd, s.q, s.qd, s.qdd, balance=True)
    fe = st.bodies[0].fe
    W = fe.width
    spring = [(j.hinge_stiffness * (r @ s.q) + j.hinge_damping * (r @ s.qd)) / W
              for j, r in zip(fe.joints, fe.hinge_rows)]
    assert hinge.shape == (2,)
    np.testing.assert_allclose(hinge, spring, rtol=1e-14, atol=0)
    np.testing.assert_allclose(bal, spring, rtol=0, atol=1e-7 * np.abs(spring).max())
    assert np.abs(spring).max() > 1e-3                    # the check is not of zeros


def _free_wing_run(dt, t_end=1.0):
    case = hinged_case(hub={"mass": 20.0, "inertia": [[5.0, 0, 0], [0, 6.0, 0], [0, 0, 4.0]]})
    st = Structure(case)
    stp = StructuralStepper(st, SecondOrderAlpha(0.6), "free", tol=1e-11)
    fe = st.bodies[0].fe
    _, V = fe.clamped_modes(1)
    q0 = 0.05 * V[:, 0] / np.abs(V[:, 0]).max()
    s = stp.initial_state(np.eye(3), np.array([0.02, 0.1, -0.03]), q0)
    p0, H0 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)
    for k in range(int(round(t_end / dt))):
        s, _ = stp.step(s, dt, k)
    p1, H1 = st.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)
    return np.linalg.norm(H1 - H0) / np.linalg.norm(H0), np.linalg.norm(p1 - p0)


def test_free_satellite_with_hinged_wing_conserves_momenta():
    """No external torque on a free hub carrying a wing of two hinged, damped panels on a yoke: the
    total angular momentum about the centre of mass is constant for the exact solution (the hinges'
    springs and dampers are internal); the generalised-alpha scheme keeps it to O(dt^2): the fitted
    order over two halvings lies in [1.7, 2.3] and the drift is below 1e-6 at dt = 5 ms."""
    dts = [0.02, 0.01, 0.005]
    eH = [_free_wing_run(dt)[0] for dt in dts]
    order = np.polyfit(np.log(dts), np.log(eH), 1)[0]
    assert 1.7 <= order <= 2.3, (order, eH)
    assert eH[-1] < 1e-6


def test_two_mirrored_wings_cancel():
    """Two identical hinged wings on opposite faces (span +x and -x, normals +z), a hub spinning about z:
    by symmetry the two wings' root loads mirror each other, and the hub's angular velocity keeps its
    direction (the x and y components stay zero to the Newton tolerance)."""
    wings = [{"root": [0.5, 0.0, 0.0], "span_axis": [1.0, 0.0, 0.0], "panel": [panel(hinge_stiffness=40.0), panel(hinge_stiffness=25.0)]},
             {"root": [-0.5, 0.0, 0.0], "span_axis": [-1.0, 0.0, 0.0], "panel": [panel(hinge_stiffness=40.0), panel(hinge_stiffness=25.0)]}]
    case = wing_case(None, wings=wings, attitude={"mode": "free", "angular_velocity": [0.0, 0.0, 0.2]},
                     solver={"dt": 0.01})
    r = tf.Simulation(case, mechanical_only=True).run(t_end=0.2, progress=False).arrays
    assert r["root_force"].shape[1:] == (2, 3) and r["hinge_moment"].shape[1] == 4
    np.testing.assert_allclose(r["root_force"][:, 0], r["root_force"][:, 1], atol=1e-9 * np.abs(r["root_force"]).max())
    np.testing.assert_allclose(r["hinge_moment"][:, :2], r["hinge_moment"][:, 2:], atol=1e-9 * np.abs(r["hinge_moment"]).max())
    assert np.abs(r["angular_velocity"][:, :2]).max() < 1e-9


def test_modes_of_a_wing_case():
    """`thermoflex modes --json` for a wing: one list of clamped frequencies per wing (its root support,
    the hinges as springs) and the free-floating satellite's, above them (the hub moves)."""
    out = modes(hinged_case(), 4)
    assert len(out["plate_clamped_hz"]) == 1
    ff, fc = np.array(out["free_floating_hz"]), np.array(out["plate_clamped_hz"][0])
    assert np.all(ff >= fc * (1 - 1e-9))


def test_reduced_wing_matches_the_full_one():
    """The reduced model of a wing (its lowest clamped modes, hinges included): a short free-hub run with
    a tip load follows the full model's tip deflection within 1 % (12 modes of a 2 x 4 x 2 mesh)."""
    base = hinged_case(attitude={"mode": "free", "angular_velocity": [0.0, 0.05, 0.0]}, solver={"dt": 0.01},
                       load=[{"type": "plate_force", "plate": 1, "point": [1.0, 0.0], "direction": [0.0, 0.0, 1.0],
                              "amplitude": 0.5, "profile": "ramp", "t0": 0.0, "duration": 0.5}])
    red = base.override({"structure.modes": 12})
    rf = tf.Simulation(base, mechanical_only=True).run(t_end=1.0, progress=False).arrays
    rr = tf.Simulation(red, mechanical_only=True).run(t_end=1.0, progress=False).arrays
    scale = np.abs(rf["tip_deflection"]).max()
    assert scale > 1e-4
    np.testing.assert_allclose(rr["tip_deflection"], rf["tip_deflection"], atol=0.01 * scale)


def test_panels_are_thermally_plates():
    """A thermal-only run of a wing equals that of [[plate]]s at the panels' places: the panels exchange
    no heat through their joints (docs/wings.md), so each is the plate of today (same heating, same
    thermal model), to round-off."""
    wing = hinged_case(solver={"dt": 5.0, "t_end": 60.0})
    plates = [dict(panel(mesh=(4, 2)), root=[0.7, 0.0, 0.0]), dict(panel(mesh=(4, 2)), root=[1.7, 0.0, 0.0])]
    flat = Case.from_dict({"name": "flat", "hub": {"mass": 100.0}, "materials": {"nu0": NU0}, "plate": plates,
                           "solver": {"dt": 5.0, "t_end": 60.0}})
    rw = tf.Simulation(wing, thermal_only=True).run(progress=False).arrays
    rp = tf.Simulation(flat, thermal_only=True).run(progress=False).arrays
    for key in ("tip_temperature_mean", "tip_temperature_difference", "temperature_max"):
        np.testing.assert_allclose(rw[key], rp[key], rtol=1e-12)


@pytest.mark.parametrize("coupling", ["uncoupled", "rigid-thermal", "full"])
def test_coupled_wing_runs(coupling):
    """The coupled step with a hinged wing, geometric stiffening on (the wing's membrane solves and
    panel-wise Kg), in each coupling model: it runs, the thermal bending deflects the panels and loads
    the hinges, and the free satellite's angular momentum stays within the scheme's O(dt^2) drift."""
    case = hinged_case(solver={"dt": 0.02, "t_end": 0.6}, coupling={"model": coupling},
                       attitude={"mode": "free"})
    r = tf.Simulation(case).run(progress=False).arrays
    assert np.abs(r["tip_deflection"]).max() > 0.0
    assert np.all(np.isfinite(r["hinge_moment"]))
    H = r["angular_momentum"]
    assert np.abs(H - H[0]).max() < 1e-6 * np.abs(H).max() + 1e-12


@pytest.mark.parametrize("change, key", [
    ({"wing.0.panel.1.width": 0.4}, "wing.0.panel.1.width"),
    ({"wing.0.panel.1.mesh": [4, 3]}, "wing.0.panel.1.mesh"),
    ({"wing.0.panel.1.root": [0.0, 0.0, 0.0]}, "wing.0.panel.1.root"),
    ({"wing.0.panel.0.hinge_stiffness": None}, "wing.0.panel.0.hinge_damping"),
    ({"wing.0.panel.1.hinge_stiffness": -1.0}, "wing.0.panel.1.hinge_stiffness"),
    ({"wing.0.panel.1.root_conductance": 5.0}, "wing.0.panel.1.root_conductance"),
    ({"wing.0.drive": "sun-tracking"}, "wing.0.kp"),
    ({"wing.0.drive": "spinning"}, "wing.0.drive"),
    ({"wing.0.panel.0.thickness": 2.0}, "wing.0.panel.0.thickness"),
])
def test_wing_case_errors_name_the_key(change, key):
    with pytest.raises(CaseError) as err:
        hinged_case().override(change)
    assert key in str(err.value)


@pytest.mark.parametrize("modes", [0, 4])
def test_one_hinged_panel_runs(modes):
    """A [[wing]] of a single panel on a hinge spring (a WingFE of one panel, not a clamped plate): the
    mechanical-only and the coupled step run, full and reduced, and its hinge moment is the spring's
    k_h d (the root joint's rotation d, the root moment's y component the same to the balance's O(h))."""
    case = wing_case([panel(mesh=(4, 2), hinge_stiffness=40.0)], solver={"dt": 0.01, "t_end": 0.1},
                     attitude={"mode": "free", "angular_velocity": [0.0, 0.05, 0.0]},
                     structure={"modes": modes})
    for kw in ({"mechanical_only": True}, {}):
        r = tf.Simulation(case, **kw).run(progress=False).arrays
        assert r["hinge_moment"].shape[1] == 1 and np.all(np.isfinite(r["hinge_moment"]))
        assert np.abs(r["hinge_moment"]).max() > 0.0


def test_stability_of_a_hinged_wing():
    """`thermoflex stability` on a hinged wing (fixed drive, the hub held facing the sun, Rayleigh
    b_K = 1e-3 s): it finds the steady state and the spectrum; with the weak thermal coupling of a 2 mm
    aluminium wing the least damped oscillatory mode is the wing's first (a hinge) mode, its frequency
    within 2 % of the clamped one (the thermal prestress of the steady state shifts it) and damped; a
    moving drive is refused, naming the key."""
    case = hinged_case(attitude={"mode": "prescribed", "profile": "inertial", "initial": "sun"},
                       orbit={"beta_deg": 90.0}, damping={"rayleigh_stiffness": 1e-3})
    out = tf.stability(case)
    f1 = Structure(case).bodies[0].fe.clamped_modes(2)[0][0]
    assert out["stable"] and out["max_growth_rate"] < 0.0
    assert abs(out["frequency_hz"] / f1 - 1.0) < 0.02, (out["frequency_hz"], f1)
    with pytest.raises(CaseError) as err:
        tf.stability(case.override({"wing.0.drive": "prescribed", "wing.0.drive_rate": 0.1}))
    assert "wing.0.drive" in str(err.value)
