"""Case files: loading, defaults, overrides, refusals (DESIGN.md section 1, "Case files")."""
import math
import os
import pickle
import textwrap

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thermoflex_warp.config.case import (
    SECTIONS, Case, CaseError, MaterialSection, PlateSection, case_to_toml, check_time_step,
    first_clamped_frequency_estimate, list_cases, load_case, parse_param, parse_set,
    time_step_limit,
)

BUNDLED = "aluminium-plate"

MINIMAL = textwrap.dedent("""\
    [[plate]]
    length = 2.0
    width = 1.0
    thickness = 0.002
    material = "al"

    [materials.al]
    density = 2700.0
    youngs_modulus = 68.9e9
    poisson_ratio = 0.33
    expansion = 23.6e-6
    conductivity = 167.0
    specific_heat = 896.0
""")

# The documented defaults (the brief / DESIGN.md), written out independently of the schema.
DEFAULTS = {
    "orbit": dict(altitude=500e3, beta_deg=0.0, phase_deg=0.0, earth_radius=6371e3,
                  shadow="conical"),
    "environment": dict(solar_flux=1361.0, albedo=0.30, earth_ir=237.0,
                        fluxes=("solar", "albedo", "earth_ir"), albedo_model="cosine", self_shadowing=False,
                        earth_view_samples=64),
    "hub": dict(mass=500.0, inertia=((400.0, 0.0, 0.0), (0.0, 400.0, 0.0), (0.0, 0.0, 300.0)),
                size=(1.0, 1.0, 1.0), temperature=293.15),
    "attitude": dict(mode="free", initial="nadir", angular_velocity="orbital",
                     profile="inertial", spin_axis=(0.0, 1.0, 0.0), spin_rate=0.0,
                     spin_time=1.0, target="nadir", kp=0.0, kd=0.0),
    "thermal": dict(initial_temperature=290.0, through_thickness="linear", layers_per_ply=2),
    "coupling": dict(model="full"),
    "structure": dict(geometric_stiffening=True, modes=0, initial_modal_amplitude=None, initial_modal_velocity=None),
    "damping": dict(rayleigh_mass=0.0, rayleigh_stiffness=0.0, modal_ratios=None, modal_count=10),
    "solver": dict(dt=0.05, t_end=600.0, thermal_dt=None, thermal_t_end=None, rho_inf=0.6, tolerance=1e-8,
                   max_iterations=30, device="cpu", linear_solver="direct", allow_large=False),
    "output": dict(every=1, fields=False, checkpoint_every=0),
}
PLATE_DEFAULTS = dict(root=(0.5, 0.0, 0.0), span_axis=(1.0, 0.0, 0.0),
                      normal_axis=(0.0, 0.0, 1.0), mesh=(8, 4), top_absorptivity=0.80,
                      top_emissivity=0.85, bottom_absorptivity=0.30, bottom_emissivity=0.80,
                      electrical_efficiency=0.0, cell_face="top", root_conductance=0.0, root_inplane="determinate")
MATERIAL_DEFAULTS = dict(reference_temperature=293.15)


@pytest.fixture(scope="module")
def case():
    return load_case(BUNDLED)


@pytest.fixture
def minimal(tmp_path):
    path = tmp_path / "tiny-case.toml"
    path.write_text(MINIMAL)
    return load_case(path)


def _write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- loading
def test_bundled_case_loads_and_lists(case):
    assert case.name == BUNDLED
    assert case.source == f"bundled:{BUNDLED}"
    assert case.description
    names = [n for n, _ in list_cases()]
    assert BUNDLED in names and names == sorted(names)
    assert dict(list_cases())[BUNDLED] == case.description
    assert len(case.plates) == 1 and isinstance(case.plates[0], PlateSection)
    assert isinstance(case.material_of(0), MaterialSection)
    assert case.plates[0].normal_axis == (0.0, 0.0, -1.0)
    assert case.material_of(0).conductivity_z == 167.0


def test_bundled_case_shows_the_eclipse_exit(case):
    """Cylindrical eclipse half-angle about u = 180 deg:
    acos(sqrt(alt^2 + 2 R alt) / ((R + alt) cos beta)); the default run starts in the
    eclipse (phase_deg inside it) and t_end reaches past its exit by at least a minute."""
    o = case.orbit
    r = o.earth_radius + o.altitude
    half = math.degrees(math.acos(math.sqrt(o.altitude ** 2 + 2 * o.earth_radius * o.altitude)
                                  / (r * math.cos(math.radians(o.beta_deg)))))
    rate = math.degrees(math.sqrt(3.986004418e14 / r ** 3))  # deg/s
    assert 180.0 - half < o.phase_deg < 180.0 + half
    assert o.phase_deg + rate * (case.solver.t_end - 60.0) > 180.0 + half


def test_bundled_case_defaults_where_not_given(case):
    raw = case.raw
    for section, defaults in DEFAULTS.items():
        for key, value in defaults.items():
            if key not in raw.get(section, {}):
                assert getattr(getattr(case, section), key) == value, f"{section}.{key}"


def test_every_default(minimal):
    assert minimal.name == "tiny-case" and minimal.description == ""
    for section, defaults in DEFAULTS.items():
        obj = getattr(minimal, section)
        assert set(defaults) == set(type(obj).__dataclass_fields__), section
        for key, value in defaults.items():
            assert getattr(obj, key) == value, f"{section}.{key}"
    for key, value in PLATE_DEFAULTS.items():
        assert getattr(minimal.plates[0], key) == value, key
    mat = minimal.material_of(0)
    assert mat.reference_temperature == 293.15
    assert mat.conductivity_z == mat.conductivity == 167.0
    # raw is the file's data, defaults not filled
    assert set(minimal.raw) == {"plate", "materials"}


def test_raw_is_a_copy(case):
    r = case.raw
    r["orbit"]["altitude"] = 1.0
    r["plate"][0]["thickness"] = 9.0
    assert case.raw["orbit"]["altitude"] == 500e3
    assert case.to_dict() == case.raw
    with pytest.raises(TypeError):
        case.materials["x"] = case.material_of(0)


def test_load_errors(tmp_path):
    with pytest.raises(CaseError) as e:
        load_case("no-such-case")
    assert e.value.key == "case" and BUNDLED in str(e.value)
    with pytest.raises(CaseError):
        load_case(tmp_path / "missing.toml")
    with pytest.raises(CaseError) as e:
        load_case(_write(tmp_path, "[orbit\naltitude = 1"))
    assert "TOML" in str(e.value)
    with pytest.raises(CaseError) as e:
        load_case(_write(tmp_path, "[orbit]\naltitude = 500e3\n"))
    assert e.value.key == "plate"


def test_path_case_source_and_name(tmp_path):
    path = _write(tmp_path, 'name = "mine"\n' + MINIMAL)
    c = load_case(str(path))
    assert c.name == "mine" and c.source == os.path.abspath(path)
    assert load_case(c) is c


# --------------------------------------------------------------------------- overrides
def test_override_nested_and_indexed(case):
    c = case.override({"plate.0.thickness": 0.003, "plate.0.mesh": [4, 2],
                       "environment.fluxes": ["solar"], "solver.t_end": 10,
                       "orbit.shadow": "cylindrical"})
    assert c.plates[0].thickness == 0.003
    assert c.plates[0].mesh == (4, 2)
    assert c.environment.fluxes == ("solar",)
    assert c.solver.t_end == 10.0 and isinstance(c.solver.t_end, float)
    assert c.orbit.shadow == "cylindrical"
    assert c.raw["plate"][0]["mesh"] == [4, 2]
    assert c.override({"plate.0.mesh.1": 3}).plates[0].mesh == (4, 3)
    # the original is untouched
    assert case.plates[0].thickness == 0.002 and case.plates[0].mesh == (8, 4)
    assert case.raw["plate"][0]["thickness"] == 0.002
    assert case.environment.fluxes == ("solar", "albedo", "earth_ir")
    assert c != case


def test_override_adds_sections_deletes_keys_and_normalises(minimal):
    c = minimal.override({"solver.thermal_dt": 5.0, "plate.0.normal_axis": [0, 0.7071, 0.7071],
                          "attitude.initial": (0.0, 0.0, 0.0, 1.0)})
    assert c.solver.thermal_dt == 5.0
    n = c.plates[0].normal_axis
    assert math.isclose(math.hypot(*n), 1.0, rel_tol=1e-15) and n[1] == n[2]
    assert c.attitude.initial == (0.0, 0.0, 0.0, 1.0)
    assert c.override({"solver.thermal_dt": None}).solver.thermal_dt is None
    assert "orbit" not in minimal.raw


def test_override_numpy_values(minimal):
    np = pytest.importorskip("numpy")
    c = minimal.override({"plate.0.root": np.array([0.7, 0.0, 0.1]),
                          "plate.0.mesh": np.array([6, 3]), "solver.dt": np.float64(0.01)})
    assert c.plates[0].root == (0.7, 0.0, 0.1) and c.plates[0].mesh == (6, 3)
    assert type(c.raw["plate"][0]["mesh"][0]) is int
    case_to_toml(c)


@pytest.mark.parametrize("key, value, key_named, text", [
    ("orbit.altitud", 1.0, "orbit.altitud", "unknown key (allowed keys in [orbit]: altitude"),
    ("orbt.altitude", 1.0, "orbt.altitude", "unknown section"),
    ("plate.1.thickness", 0.1, "plate.1.thickness", "0..0"),
    ("plate.x.thickness", 0.1, "plate.x.thickness", "no item"),
    ("plate.0.thickness.x", 0.1, "plate.0.thickness.x", "not a table"),
    ("plate.0.mesh.2", 4, "plate.0.mesh.2", "0..1"),
    ("plate.0.colour", "red", "plate.0.colour", "allowed keys in [[plate]]"),
    ("materials.aluminium.colour", 1, "materials.aluminium.colour", "[materials.NAME]"),
    ("bad key!", 1, "bad key!", "not a dotted key"),
])
def test_override_bad_keys(case, key, value, key_named, text):
    with pytest.raises(CaseError) as e:
        case.override({key: value})
    assert e.value.key == key_named
    assert text in str(e.value)


# --------------------------------------------------------------------------- refusals
BAD = [
    ("name", 3, "expected a string"), ("name", "", "not a usable name"),
    ("name", "a/b", "not a usable name"), ("description", 1.5, "expected a string"),
    ("orbit.altitude", 50e3, "out of range, allowed: >= 100e3 and < 1e8 [m]"),
    ("orbit.altitude", 2e8, "out of range"), ("orbit.altitude", "high", "expected a number"),
    ("orbit.altitude", True, "expected a number"), ("orbit.beta_deg", 91, "[-90, 90] [deg]"),
    ("orbit.phase_deg", math.inf, "not a finite number"),
    ("orbit.phase_deg", math.nan, "not a finite number"),
    ("orbit.phase_deg", 10 ** 400, "not a finite number"),
    ("orbit.earth_radius", 0, "[1e6, 1e8] [m]"), ("orbit.earth_radius", 1, "[1e6, 1e8] [m]"), ("orbit.shadow", "soft", '"conical", "cylindrical"'),
    ("orbit.shadow", 1, "expected a string"),
    ("environment.solar_flux", -1, "[0, 1e5] [W/m^2]"),
    ("environment.solar_flux", 1e300, "out of range, allowed: [0, 1e5] [W/m^2]"), ("environment.albedo", 1.5, "[0, 1]"),
    ("environment.earth_ir", -1.0, "[0, 1e5] [W/m^2]"),
    ("environment.fluxes", ["solar", "solar"], "duplicate"),
    ("environment.fluxes", ["sun"], "unknown flux"),
    ("environment.fluxes", "solar", "expected a list"),
    ("hub.mass", 0, "[1e-3, 1e12] [kg]"),
    ("hub.inertia", [[1, 0, 0], [0, 1, 0]], "3x3"),
    ("hub.inertia", [1.0, 2.0, 3.0], "3x3"),
    ("hub.inertia", [[400, 1, 0], [0, 400, 0], [0, 0, 300]], "symmetric"),
    ("hub.inertia", [[1, 0, 0], [0, -1, 0], [0, 0, 1]], "positive definite"),
    ("hub.inertia", [[1, 0, 0], [0, 1, 0], [0, 0, 3]], "triangle"),
    ("hub.size", [1, 1], "3 numbers"), ("hub.size", [1, 0, 1], "(0, 1000] [m]"),
    ("hub.temperature", 0, "[1, 5000] [K]"),
    ("attitude.mode", "drift", '"free", "prescribed", "controlled"'),
    ("attitude.initial", "moon", "quaternion"),
    ("attitude.initial", [0, 0, 0, 2], "not a unit quaternion"),
    ("attitude.initial", [0, 0, 0.6, 0.800002], "not a unit quaternion"),
    ("attitude.angular_velocity", "fast", '"orbital"'),
    ("attitude.angular_velocity", [1, 2], "3 numbers"),
    ("attitude.profile", "tumble", "spin-up"),
    ("attitude.spin_axis", [0, 0, 0], "zero vector"),
    ("attitude.spin_axis", [0, 2, 0], "not a unit vector (|v| = 2)"),
    ("attitude.spin_rate", math.nan, "finite"), ("attitude.spin_time", 0, "[1e-3, 1e7] [s]"),
    ("attitude.target", 5, "quaternion"), ("attitude.kp", -1, "[0, 1e9] [N m/rad]"),
    ("attitude.kd", -1, "[0, 1e9] [N m s/rad]"),
    ("plate.0.length", 0, "[1e-3, 1000] [m]"), ("plate.0.width", -1, "[1e-3, 1000] [m]"),
    ("plate.0.thickness", -0.001, "out of range, allowed: [1e-6, 1] [m]"),
    ("plate.0.thickness", 1.0, "min(length, width)"),
    ("plate.0.root", [0, 0], "3 numbers"),
    ("plate.0.span_axis", [1, 1, 0], "not a unit vector"),
    ("plate.0.span_axis", [1.001, 0, 0], "not a unit vector"),
    ("plate.0.normal_axis", [1, 0, 0], "perpendicular"),
    ("plate.0.normal_axis", [0.001, 0, -1], "perpendicular"),
    ("plate.0.mesh", [0, 4], "1..4096"), ("plate.0.mesh", [5000, 4], "1..4096"),
    ("plate.0.mesh", [4.0, 2], "expected an integer"), ("plate.0.mesh", [4], "2 integers"),
    ("plate.0.mesh", [True, 2], "expected an integer"),
    ("plate.0.material", 3, "expected a string"),
    ("plate.0.material", "steel", "no [materials.steel] section (defined: aluminium)"),
    ("plate.0.top_absorptivity", 1.1, "[0, 1]"), ("plate.0.top_emissivity", -0.1, "[0, 1]"),
    ("plate.0.bottom_absorptivity", 2, "[0, 1]"),
    ("plate.0.bottom_emissivity", "x", "expected a number"),
    ("plate.0.electrical_efficiency", 1.0, "[0, 1)"),
    ("plate.0.cell_face", "side", '"top", "bottom"'),
    ("plate.0.root_conductance", -1, "[0, 1e6] [W/(m K)]"),
    ("materials.aluminium.density", 0, "[0.01, 1e5] [kg/m^3]"),
    ("materials.aluminium.youngs_modulus", -1, "[1000, 1e13] [Pa]"),
    ("materials.aluminium.poisson_ratio", 0.5, "(-1, 0.5)"),
    ("materials.aluminium.poisson_ratio", -1, "(-1, 0.5)"),
    ("materials.aluminium.expansion", 1e-2, "1e-3 [1/K]"),
    ("materials.aluminium.conductivity", 0, "[1e-6, 1e9] [W/(m K)]"),
    ("materials.aluminium.conductivity_z", 0, "[1e-6, 1e9] [W/(m K)]"),
    ("materials.aluminium.specific_heat", 0, "[1, 1e5] [J/(kg K)]"),
    ("materials.aluminium.reference_temperature", 0, "[1, 5000] [K]"),
    ("thermal.initial_temperature", 0, "[1, 5000] [K]"),
    ("thermal.initial_temperature", 1e300, "[1, 5000] [K]"),
    ("coupling.model", "strong", '"full", "rigid-thermal", "uncoupled"'),
    ("structure.geometric_stiffening", 1, "expected true or false"),
    ("structure.modes", -1, "0..1000"), ("structure.modes", 2.0, "expected an integer"),
    ("damping.rayleigh_mass", -1, "[0, 1000] [1/s]"), ("damping.rayleigh_stiffness", -1, "[0, 100] [s]"),
    ("solver.dt", 0, "[1e-6, 1e5] [s]"), ("solver.dt", 1e-300, "[1e-6, 1e5] [s]"), ("solver.dt", False, "expected a number"),
    ("solver.t_end", 0, "(0, 1e9] [s]"), ("solver.thermal_dt", 0, "[1e-6, 1e5] [s]"),
    ("solver.rho_inf", 1.5, "[0, 1]"), ("solver.tolerance", 1, "[1e-16, 1)"),
    ("solver.tolerance", 0, "[1e-16, 1)"), ("solver.max_iterations", 0, "1..1000"),
    ("solver.max_iterations", 30.0, "expected an integer"),
    ("solver.device", "gpu", '"cuda:N"'), ("solver.device", "cuda:x", "not a device"),
    ("solver.linear_solver", "cg", '"direct", "krylov"'),
    ("output.every", 0, "1..1e9"), ("output.fields", "yes", "true or false"),
    ("output.checkpoint_every", -1, "0..1e9"),
    ("orbit", 5, "expected a table"), ("plate", {"length": 1.0}, "array of tables"),
    ("plate", [], "no plate"), ("materials", 3, "expected a table"),
]


@pytest.mark.parametrize("key, value, text", BAD, ids=[f"{k}={v!r}" for k, v, _ in BAD])
def test_refusal_names_the_key(case, key, value, text):
    with pytest.raises(CaseError) as e:
        case.override({key: value})
    err = e.value
    assert err.key == key
    assert text in str(err)
    assert str(err).startswith(key)
    if key not in ("plate", "orbit", "materials"):
        assert err.allowed


def test_error_message_format(case):
    with pytest.raises(CaseError) as e:
        case.override({"plate.0.thickness": -0.001})
    assert str(e.value) == "plate.0.thickness = -0.001: out of range, allowed: [1e-6, 1] [m]"
    assert e.value.value == -0.001 and e.value.allowed == "[1e-6, 1] [m]"
    assert isinstance(e.value, ValueError)
    again = pickle.loads(pickle.dumps(e.value))
    assert str(again) == str(e.value) and again.key == e.value.key


def test_missing_required_keys_and_sections(tmp_path, minimal):
    for key in ("length", "width", "thickness", "material"):
        bad = minimal.to_dict()
        del bad["plate"][0][key]
        with pytest.raises(CaseError) as e:
            Case.from_dict(bad)
        assert e.value.key == f"plate.0.{key}" and "missing required key" in str(e.value)
    bad = minimal.to_dict()
    del bad["materials"]["al"]["density"]
    with pytest.raises(CaseError) as e:
        Case.from_dict(bad)
    assert e.value.key == "materials.al.density"
    bad = minimal.to_dict()
    del bad["materials"]
    with pytest.raises(CaseError) as e:
        Case.from_dict(bad)
    assert e.value.key == "plate.0.material" and "defined: none" in str(e.value)
    with pytest.raises(CaseError) as e:
        load_case(_write(tmp_path, MINIMAL + "\n[orbits]\naltitude = 1.0\n"))
    assert e.value.key == "orbits" and "unknown section" in str(e.value)


def test_several_plates(case):
    two = case.to_dict()
    two["plate"].append(dict(two["plate"][0], root=[-0.6, 0.0, 0.0], span_axis=[-1.0, 0.0, 0.0],
                             length=1.0))
    c = Case.from_dict(two)
    assert len(c.plates) == 2 and c.plates[1].span_axis == (-1.0, 0.0, 0.0)
    assert time_step_limit(c)[1] == 1   # the shorter plate is stiffer
    with pytest.raises(CaseError) as e:
        c.override({"plate.1.normal_axis": [1.0, 0.0, 0.0]})
    assert e.value.key == "plate.1.normal_axis"
    assert len(c.override({"plate.1": None}).plates) == 1


# --------------------------------------------------------------------------- parsing
@pytest.mark.parametrize("text, expected", [
    ("plate.0.thickness=0.003", ("plate.0.thickness", 0.003)),
    ("plate.0.mesh=[16, 8]", ("plate.0.mesh", [16, 8])),
    ('environment.fluxes=["solar"]', ("environment.fluxes", ["solar"])),
    ("structure.geometric_stiffening=false", ("structure.geometric_stiffening", False)),
    ("output.every = 3", ("output.every", 3)),
    ("orbit.shadow=cylindrical", ("orbit.shadow", "cylindrical")),
    ('name="my case"', ("name", "my case")),
    ("description=two words", ("description", "two words")),
    ("solver.device=cuda:0", ("solver.device", "cuda:0")),
    ("x.y=a=b", ("x.y", "a=b")),
])
def test_parse_set(text, expected):
    assert parse_set(text) == expected


@pytest.mark.parametrize("text", ["plate.0.thickness", "=3", "a b=1", ""])
def test_parse_set_refuses(text):
    with pytest.raises(CaseError):
        parse_set(text)


@pytest.mark.parametrize("text, expected", [
    ("damping.rayleigh_stiffness=0,1e-4,1e-3", ("damping.rayleigh_stiffness", [0, 1e-4, 1e-3])),
    ("plate.0.mesh=[4,2],[8, 4] ,[16,8]", ("plate.0.mesh", [[4, 2], [8, 4], [16, 8]])),
    ('environment.fluxes=["solar","albedo"],["solar"],[]',
     ("environment.fluxes", [["solar", "albedo"], ["solar"], []])),
    ('name="a,b",\'c,d\',e', ("name", ["a,b", "c,d", "e"])),
    ('name="x\\",y",z', ("name", ['x",y', "z"])),
    ("orbit.shadow=conical,cylindrical", ("orbit.shadow", ["conical", "cylindrical"])),
    ("attitude.initial=nadir,[0,0,0,1]", ("attitude.initial", ["nadir", [0, 0, 0, 1]])),
    ("solver.dt=0.01", ("solver.dt", [0.01])),
])
def test_parse_param(text, expected):
    assert parse_param(text) == expected


@pytest.mark.parametrize("text", ["solver.dt", "solver.dt=", "solver.dt=1,,2", "solver.dt=1,"])
def test_parse_param_refuses(text):
    with pytest.raises(CaseError):
        parse_param(text)


def test_set_values_feed_override(case):
    c = case.override(dict(parse_set(s) for s in ["orbit.shadow=cylindrical",
                                                  "plate.0.mesh=[4, 2]", "solver.t_end=5"]))
    assert c.orbit.shadow == "cylindrical" and c.plates[0].mesh == (4, 2)


# --------------------------------------------------------------------------- TOML writer
def _roundtrip(c, tmp_path):
    path = _write(tmp_path, case_to_toml(c), name="roundtrip.toml")
    back = load_case(path)
    assert back == c
    assert back.raw == (c.raw if "name" in c.raw else {"name": c.name, **c.raw})
    return back


def test_case_to_toml_roundtrip(case, minimal, tmp_path):
    _roundtrip(case, tmp_path)
    assert _roundtrip(minimal, tmp_path).name == "tiny-case"
    odd = case.override({
        "description": 'quote " back \\ tab\t newline\n unicode \u00fc \u2603 ctrl \x01',
        "attitude.initial": [0.0, 0.0, 0.7071067811865476, 0.7071067811865476],
        "attitude.angular_velocity": [1e-3, -2.5e-17, 0.0],
        "plate.0.thickness": 1e-5, "orbit.phase_deg": -0.0, "solver.thermal_dt": 12345.678901234567,
        "environment.fluxes": [], "materials.cfrp-2": dict(case.raw["materials"]["aluminium"]),
    })
    _roundtrip(odd, tmp_path)
    assert hash(case) == hash(load_case(_write(tmp_path, case_to_toml(case), "h.toml")))


def test_case_to_toml_sections(case):
    text = case_to_toml(case)
    assert "[[plate]]" in text and "[materials.aluminium]" in text and "[materials]\n" not in text
    assert text.index("name =") < text.index("[orbit]")


# --------------------------------------------------------------------------- time step
def test_first_clamped_frequency(case):
    p, m = case.plates[0], case.material_of(0)
    d = m.youngs_modulus * p.thickness ** 3 / (12 * (1 - m.poisson_ratio ** 2))
    f = 1.8751040687 ** 2 * math.sqrt(d / (m.density * p.thickness)) / p.length ** 2 / (2 * math.pi)
    assert first_clamped_frequency_estimate(p, m) == pytest.approx(f, rel=1e-14)
    assert 0.40 < f < 0.46


def test_check_time_step(case):
    limit, plate = time_step_limit(case)
    assert plate == 0 and case.solver.dt < limit < 0.13
    check_time_step(case)                 # the bundled dt passes
    check_time_step(case, 0.99 * limit)
    with pytest.raises(CaseError) as e:
        check_time_step(case, 1.01 * limit)
    assert e.value.key == "solver.dt"
    msg = str(e.value)
    assert "plate 0" in msg and f"{limit:.4g}" in msg and f"{1.01 * limit!r}" in msg
    short = case.override({"plate.0.length": 0.5})    # 16x stiffer: 0.05 s is too long
    with pytest.raises(CaseError) as e:
        check_time_step(short)
    assert e.value.key == "solver.dt"
    load_case(BUNDLED).override({"plate.0.length": 0.5})   # load/override never check it


# --------------------------------------------------------------------------- property test
KNOWN_KEYS = (["name", "description", "plate", "materials", "materials.aluminium"]
              + list(SECTIONS)
              + [f"{s}.{k}" for s, cls in SECTIONS.items() for k in cls.__dataclass_fields__]
              + [f"plate.0.{k}" for k in PlateSection.__dataclass_fields__]
              + [f"materials.aluminium.{k}" for k in MaterialSection.__dataclass_fields__])
EXTREMES = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0, -0.0, 10 ** 30,
                            -10 ** 30, 1.3407807929942597e+154, "x" * 5000, [1e300] * 3, [1e-300] * 3,
                            [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]], [4096, 4096]])
GARBAGE = st.one_of(st.text(), st.floats(), st.integers(), st.booleans(), st.lists(st.floats()),
                    st.lists(st.integers(), max_size=5),
                    st.lists(st.lists(st.floats(), max_size=4), max_size=4), EXTREMES)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KNOWN_KEYS), value=GARBAGE)
def test_garbage_values_load_or_raise_case_error(key, value):
    """Any value (numeric extremes included) at any key: a valid case that round-trips, or a
    CaseError naming a key; a valid case's time-step check and cost estimate end in a CaseError
    or pass (no OverflowError: plate.0.length = 1.34e154 overflowed the dt check, issue 14)."""
    from thermoflex_warp.config.budget import check_budget, estimate
    base = load_case(BUNDLED)
    try:
        c = base.override({key: value})
    except CaseError as e:
        assert e.key and str(e)
    else:
        assert isinstance(c, Case)
        assert Case.from_dict(c.to_dict(), name=c.name) == c
        try:
            check_time_step(c)
            check_budget(estimate(c, "coupled", c.solver.t_end))
        except CaseError as e:
            assert e.key and str(e)
