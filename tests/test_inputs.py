"""Inputs refused before anything runs (issue 14 items 1, 2, 3 (names), 8, 9): numeric extremes of
every section's keys, the cost guard (steps, records, memory), run(t_end) and modes(count) in
Python, case names, invalid TOML in --set, help texts and Warp's missing-driver line.
docs/reliability.md, "Inputs refused", lists what each test shows."""
import math
import os
import re
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import thermoflex_warp as tf
from thermoflex_warp import warp_setup
from thermoflex_warp.cli import build_parser, main
from thermoflex_warp.config.wings import PANEL_KEYS, JointSection, WingSection
from thermoflex_warp.config.budget import (
    MAX_RECORDS, MAX_STEPS, check_budget, check_end_time, default_t_end, estimate,
)
from thermoflex_warp.config.case import (
    SECTIONS, TOP_LEVEL_KEYS, Case, CaseError, LoadSection, MaterialSection, PlateSection, case_to_toml,
    check_time_step, load_case,
)

BUNDLED = "aluminium-plate"
EVERY_KEY = (["name", "description"]
             + [f"{s}.{k}" for s, cls in SECTIONS.items() for k in cls.__dataclass_fields__]
             + [f"plate.0.{k}" for k in PlateSection.__dataclass_fields__]
             + [f"load.0.{k}" for k in LoadSection.__dataclass_fields__]
             + [f"materials.aluminium.{k}" for k in MaterialSection.__dataclass_fields__]
             + [f"wing.0.{k}" for k in WingSection.__dataclass_fields__ if k not in ("panels", "joints")]
             + [f"wing.0.panel.0.{k}" for k in (*PANEL_KEYS, *JointSection.__dataclass_fields__)])
#: the keys of a [[wing]] are drawn on the bundled case that has wings
WING_CASE = "two-wing-satellite"


def _base_of(key):
    return WING_CASE if key.startswith("wing.") else BUNDLED
EXTREME_NUMBERS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, -1e-300, 0, 0.0, -0.0,
                   10 ** 30, -10 ** 30, 2 ** 63, 10 ** 400, 1.3407807929942597e+154, 5e-324]
LONG = "x" * 10_000
EXTREME_TEXT = ["nan", "inf", "-inf", "+inf", "1e300", "-1e300", "1e-300", "0", "-0.0", "1e400",
                str(10 ** 30), str(-10 ** 30), "9" * 400, "1.3407807929942597e+154",
                LONG, f'"{LONG}"', "[1e300, 1e300]", "[nan, 0, 0]", "[inf, 0, 0, 1]",
                "[4096, 4096]", "[1, 1e300]", "[[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]]",
                "[[1e-300, 0, 0], [0, 1e-300, 0], [0, 0, 1e-300]]", '".."', '"."', '"a/b"',
                "[8,", '"x', "{a = 1", "true", "[]", "{}", "[[1, 0], [0, 1]]"]
# keys that a value of another key can push out of its cross-check (documented in docs/cases.md):
# dt <= 1/20 of the first clamped period (set by length, thickness and the material) and the cost
# guard's keys; a key of the same table (thickness < min(length, width), normal_axis perpendicular
# to span_axis, the required keys of a new [materials.NAME]) is accepted too.
CROSS_KEYS = {"plate.0.thickness", "plate.0.normal_axis", "solver.dt", "plate.0.mesh", "solver.t_end",
              "output.every", "wing.0.panel.1.width", "wing.0.panel.1.mesh"}


def _named_key(err):
    m = re.match(r"thermoflex: invalid case: ([^\s=:]+)", err)
    return m.group(1) if m else None


def _assert_refused_naming(err, key):
    assert "Traceback" not in err
    named = _named_key(err)
    assert named is not None, err
    sibling = "." in key and named.rsplit(".", 1)[0] == key.rsplit(".", 1)[0]   # same table
    assert named == key or named in CROSS_KEYS or sibling or key.startswith(named + "."), (key, err)


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(EVERY_KEY + ["orbit.nonsense", "plate.3.length", "materials.steel.density"]),
       text=st.one_of(st.sampled_from(EXTREME_TEXT), st.floats().map(repr), st.integers().map(str),
                      st.text(max_size=20)))
def test_every_key_with_extreme_text_is_valid_or_exit_2_naming_it(capsys, key, text):
    """`thermoflex check --set KEY=TEXT` for every key of every section and numeric extremes (nan,
    inf, 1e300, 1e-300, huge integers, 10k-character strings, invalid TOML): exit 0, or exit 2 with
    a message naming the key (or the cross-checked key it moved out of range); never a traceback,
    exit 1 or 3.  Derandomized in CI (tests/conftest.py)."""
    rc = main(["check", *([WING_CASE] if key.startswith("wing.") else []), "--set", f"{key}={text}"])
    err = capsys.readouterr().err
    assert rc in (0, 2), err
    if rc == 2:
        _assert_refused_naming(err, key)


@pytest.mark.parametrize("key", EVERY_KEY)
@pytest.mark.parametrize("value", EXTREME_NUMBERS, ids=repr)
def test_every_key_with_every_extreme_number(key, value):
    """Each key of each section set (in Python) to each numeric extreme: the case is refused with
    a CaseError, or it is valid and then the time-step check and the cost estimate also end in a
    CaseError or pass; no OverflowError, ZeroDivisionError or other exception anywhere."""
    base = load_case(BUNDLED)
    try:
        case = base.override({key: value})
    except CaseError as e:
        assert e.key and str(e)
        return
    assert isinstance(case, Case)
    for kind in ("coupled", "thermal-only", "mechanical-only"):
        try:
            if kind != "thermal-only":
                check_time_step(case)
            check_budget(estimate(case, kind, default_t_end(case, kind)))
        except CaseError as e:
            assert e.key and str(e)


@pytest.mark.parametrize("args, key", [
    (["--t-end", "nan"], "solver.t_end"),
    (["--t-end", "inf"], "solver.t_end"),
    (["--t-end=-inf"], "solver.t_end"),
    (["--t-end", "1e12"], "solver.t_end"),
    (["--t-end", "-1"], "solver.t_end"),
    (["--t-end", "0"], "solver.t_end"),
    (["--set", "solver.dt=1e-300"], "solver.dt"),
    (["--set", "solver.dt=1e-6"], "solver.t_end"),                  # 1.2e8 steps
    (["--set", "thermal.initial_temperature=1e300"], "thermal.initial_temperature"),
    (["--set", "plate.0.length=1.3407807929942597e+154"], "plate.0.length"),
    (["--set", "plate.0.width=1e154"], "plate.0.width"),
    (["--set", "environment.solar_flux=1e300"], "environment.solar_flux"),
    (["--set", "orbit.earth_radius=1"], "orbit.earth_radius"),
    (["--set", "plate.0.mesh=[4096,4096]"], "plate.0.mesh"),         # ~2.5 TB
    (["--set", "plate.0.mesh=[8,"], "plate.0.mesh"),                 # invalid TOML
    (["--set", "name=.."], "name"),
])
def test_run_refuses_extremes_before_it_starts(capsys, tmp_path, args, key):
    """The issue's examples that used to pass validation and crash (exit 1 or 3) are refused by
    `thermoflex run` with exit 2 naming the key, before any step (no results written)."""
    out = tmp_path / "out"
    rc = main(["run", "--no-progress", "--output", str(out), *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert _named_key(err) == key, err
    assert "--t-end" in err or not key.startswith("solver.t_end")
    assert not (out / "results.npz").exists()


def test_records_guard_names_output_every(capsys):
    """A thermal-only orbit at thermal_dt = 1 ms records 5.7 million times: refused naming
    output.every (and the override)."""
    rc = main(["check", "--thermal-only", "--set", "solver.thermal_dt=1e-3", "--set", "output.every=1"])
    err = capsys.readouterr().err
    assert rc == 2 and _named_key(err) == "output.every"
    assert f"{MAX_RECORDS:,}" in err and "solver.allow_large" in err


def test_cost_guard_limits_and_override():
    """check_budget refuses > MAX_STEPS steps, > MAX_RECORDS records and more memory than is
    available, naming solver.t_end (with solver.dt and --t-end), output.every and plate.N.mesh;
    [solver] allow_large = true lets each through."""
    case = load_case(BUNDLED)
    with pytest.raises(CaseError) as e:
        check_budget(estimate(case, "coupled", t_end=case.solver.dt * (MAX_STEPS + 10)))
    assert e.value.key == "solver.t_end" and "solver.dt" in str(e.value) and "--t-end" in str(e.value)
    many = case.override({"output.every": 1})
    with pytest.raises(CaseError) as e:
        check_budget(estimate(many, "coupled", t_end=many.solver.dt * (MAX_RECORDS + 10)))
    assert e.value.key == "output.every"
    with pytest.raises(CaseError) as e:
        check_budget(estimate(case, "coupled", t_end=1.0, available=10 * 2 ** 20))
    assert e.value.key == "plate.0.mesh" and "available" in str(e.value)
    free = case.override({"solver.allow_large": True})
    check_budget(estimate(free, "coupled", t_end=free.solver.dt * (MAX_STEPS + 10)))
    check_budget(estimate(free, "coupled", t_end=1.0, available=10 * 2 ** 20))
    check_budget(estimate(case, "coupled", t_end=case.solver.t_end))    # the bundled case passes


@pytest.mark.parametrize("mesh, inplane", [((8, 4), "sliding"), ((3, 2), "clamped"), ((5, 1), "determinate"), ((4, 3), "determinate")])
def test_estimated_dofs_are_the_models(mesh, inplane):
    """The estimator's dof counts (no mesh built) equal those of the built model for each run kind."""
    case = load_case(BUNDLED).override({"plate.0.mesh": list(mesh), "plate.0.root_inplane": inplane})
    for kind in ("coupled", "thermal-only", "mechanical-only"):
        sim = tf.Simulation(case, thermal_only=kind == "thermal-only", mechanical_only=kind == "mechanical-only")
        b = estimate(case, kind)
        assert b.structural_dofs == (sim.model.structure.nf if sim.model.structure is not None else 0)
        assert b.thermal_dofs == (sim.model.thermal.n_dofs if sim.model.thermal is not None else 0)
        assert b.steps is None and b.memory_bytes > 0


def test_check_prints_the_estimate(capsys):
    """`thermoflex check` prints the run's steps (t_end / dt of the default case), records, dofs and memory
    estimate."""
    assert main(["check", "--t-end", "10"]) == 0
    out = capsys.readouterr().out
    steps = round(10.0 / load_case("leo-solar-array").solver.dt)
    assert f"{steps:,} steps" in out and "records" in out and "structural dofs" in out and "memory ~" in out


# --------------------------------------------------------------------------- Python API
@pytest.mark.parametrize("t_end", [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e12, "soon", None])
def test_run_t_end_refused_with_a_value_error(t_end):
    """Simulation.run(t_end=nan | inf | <= now | > 1e9 | not a number) raises a ValueError
    (CaseError) naming solver.t_end / --t-end; None means the case's end time."""
    sim = tf.Simulation(load_case(BUNDLED).override({"plate.0.mesh": [2, 1]}))
    if t_end is None:
        assert check_end_time(sim.case.solver.t_end) == sim.case.solver.t_end
        return
    with pytest.raises(ValueError) as e:
        sim.run(t_end=t_end, progress=False)
    assert isinstance(e.value, CaseError) and e.value.key == "solver.t_end"
    assert "--t-end" in str(e.value)
    assert sim.state.step == 0


def test_simulation_takes_a_name_or_a_path(tmp_path):
    """Simulation("aluminium-plate") and Simulation(path) load the case; anything else is a
    ValueError (CaseError) naming the case."""
    sim = tf.Simulation(BUNDLED, thermal_only=True)
    assert sim.case == load_case(BUNDLED)
    path = tmp_path / "mine.toml"
    path.write_text(case_to_toml(load_case(BUNDLED).override({"name": "mine"})))
    assert tf.Simulation(path, thermal_only=True).case.name == "mine"
    assert tf.Simulation(str(path), thermal_only=True).case.name == "mine"
    with pytest.raises(ValueError) as e:
        tf.Simulation(12)
    assert e.value.key == "case"
    with pytest.raises(CaseError):
        tf.Simulation("no-such-case")


@pytest.mark.parametrize("count", [-3, 0, 1001, 2.5, True, "6"])
def test_modes_count_refused(count):
    """modes(case, count) with count outside 1..1000 or not an integer raises a ValueError naming
    `count` and its range, before anything is built."""
    with pytest.raises(ValueError) as e:
        tf.modes(load_case(BUNDLED), count)
    assert e.value.key == "count" and "1..1000" in str(e.value)


def test_modes_cli_count(capsys):
    """`thermoflex modes --count 0` exits 2 naming --count and its range."""
    assert main(["modes", "--count", "0"]) == 2
    assert "--count = 0: allowed 1..1000" in capsys.readouterr().err


# --------------------------------------------------------------------------- names
@pytest.mark.parametrize("name", [".", "..", "...", "a/b", "a\\b", "/abs", "x" * 101, "-rf", ".hidden",
                                  "name.", "a b", "tab\t", "nul\0", "", "caf\u00e9"])
def test_unusable_names_refused(name):
    """A case name is one portable path component (it is the folder thermoflex-out/<name>): no
    separators, not dots-only, <= 100 characters, letters/digits/_ . + - only."""
    with pytest.raises(CaseError) as e:
        load_case(BUNDLED).override({"name": name})
    assert e.value.key == "name" and "one path component" in str(e.value)


@pytest.mark.parametrize("name", ["aluminium-plate", "case_1.v2", "A+B", "x" * 100, "_x"])
def test_usable_names(name):
    """Names of letters, digits and _ . + - up to 100 characters are kept as given."""
    assert load_case(BUNDLED).override({"name": name}).name == name


def test_a_file_stem_is_made_a_usable_name(tmp_path):
    """A case file without `name` whose stem is not a usable name gets a cleaned-up one."""
    data = load_case(BUNDLED).to_dict()
    data.pop("name", None)
    path = tmp_path / "my case (1).toml"
    path.write_text(case_to_toml(data).replace('name = "aluminium-plate"\n', ""))
    assert load_case(path).name == "my-case-1"


# --------------------------------------------------------------------------- messages
@pytest.mark.parametrize("text", ["plate.0.mesh=[8,", 'orbit.shadow="conical', "hub.size={a = 1",
                                  "name=[x", "orbit.shadow='x"])
def test_invalid_toml_in_set_is_refused(capsys, text):
    """--set text that opens like a TOML array, table or quoted string but is not valid TOML is
    refused with exit 2 naming the key, not taken as a bare string."""
    rc = main(["check", "--set", text])
    err = capsys.readouterr().err
    assert rc == 2 and "not valid TOML" in err and _named_key(err) == text.split("=")[0]


def test_bare_words_are_still_strings():
    """orbit.shadow=cylindrical (a bare word) is still the string "cylindrical"."""
    from thermoflex_warp.config.case import parse_set
    assert parse_set("orbit.shadow=cylindrical") == ("orbit.shadow", "cylindrical")


def test_every_option_has_a_help_text():
    """Every option of every command (bench --device, sweep --t-end, --thermal-only,
    --mechanical-only included) has a help text."""
    ap = build_parser()
    sub = next(a for a in ap._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = [f"{name} {'/'.join(a.option_strings) or a.dest}" for name, p in sub.choices.items()
               for a in p._actions if not a.help]
    assert not missing


def test_wrote_line_names_fields_xdmf(capsys, tmp_path):
    """With [output] fields the "wrote" line names fields.xdmf (written where meshio is installed)."""
    pytest.importorskip("meshio")
    rc = main(["run", "--thermal-only", "--t-end", "20", "--no-progress", "--output", str(tmp_path),
               "--set", "plate.0.mesh=[2, 1]", "--set", "output.fields=true"])
    assert rc == 0
    wrote = [line for line in capsys.readouterr().out.splitlines() if "wrote" in line][0]
    assert str(tmp_path / "fields.xdmf") in wrote and (tmp_path / "fields.xdmf").exists()


def test_warp_driver_line_filtered_and_other_lines_kept(capfd, monkeypatch):
    """init's filter drops only Warp's missing-driver line from what wp.init() writes to fd 2;
    any other line (a real error) still reaches stderr."""
    def fake_init():
        os.write(2, b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution "
                    b"will not be available.\nWarp CUDA error: something real\n")
    monkeypatch.setattr(warp_setup.wp, "init", fake_init)
    warp_setup._init_without_driver_warning()
    err = capfd.readouterr().err
    assert "something real" in err and warp_setup.DRIVER_WARNING not in err


def test_no_driver_line_from_a_cpu_run(tmp_path):
    """A CPU run prints no "Could not find or load the NVIDIA CUDA driver" line (a subprocess, so
    Warp initialises in it)."""
    env = {k: v for k, v in os.environ.items() if k != "THERMOFLEX_WARP_VERBOSE"}
    p = subprocess.run([sys.executable, "-m", "thermoflex_warp", "run", "--thermal-only", "--t-end", "20",
                        "--no-progress", "--output", str(tmp_path), "--set", "plate.0.mesh=[2, 1]"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    assert warp_setup.DRIVER_WARNING not in p.stderr


def test_top_level_keys_are_all_covered():
    """The property tests above draw from every section of the case (SECTIONS, plate, wing, load, materials)."""
    sections = {k.split(".")[0] for k in EVERY_KEY}
    assert sections == set(TOP_LEVEL_KEYS)


@pytest.mark.parametrize("env, derandomized", [({"CI": "true"}, True), ({}, False),
                                               ({"HYPOTHESIS_PROFILE": "ci"}, True)])
def test_hypothesis_profile_follows_ci(env, derandomized):
    """With CI set (or HYPOTHESIS_PROFILE=ci) the property tests draw the same examples every run
    (derandomize, no database); locally they draw random ones."""
    base = {k: v for k, v in os.environ.items() if k not in ("CI", "HYPOTHESIS_PROFILE")}
    code = "import conftest; from hypothesis import settings; print(settings.default.derandomize)"
    tests = os.path.dirname(__file__)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tests,
                       env={**base, **env, "PYTHONPATH": os.pathsep.join([tests, base.get("PYTHONPATH", "")])})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == str(derandomized)


def test_krylov_full_model_budget_holds_no_factor():
    """The memory estimate of the full model with linear_solver = "krylov" on plates clamped to the
    hub counts KRYLOV_BYTES_PER_DOF a structural dof (no sparse LU factor), the direct one
    STRUCTURAL_BYTES_PER_DOF; the reduced model and a hinged wing (direct solves) keep the latter.
    The difference is exactly (STRUCTURAL - KRYLOV) x structural dofs."""
    from thermoflex_warp.config.budget import KRYLOV_BYTES_PER_DOF, STRUCTURAL_BYTES_PER_DOF
    case = load_case(BUNDLED).override({"plate.0.mesh": [580, 290]})
    direct = estimate(case, "coupled")
    krylov = estimate(case.override({"solver.linear_solver": "krylov"}), "coupled")
    assert direct.model_bytes - krylov.model_bytes == (STRUCTURAL_BYTES_PER_DOF - KRYLOV_BYTES_PER_DOF) * direct.structural_dofs
    assert krylov.model_bytes < 10 * 2 ** 30 < direct.model_bytes      # measured 5.6 GB on the GPU machine's host
    reduced = case.override({"solver.linear_solver": "krylov", "structure.modes": 20})
    assert estimate(reduced, "coupled").model_bytes == direct.model_bytes
    wing = load_case("two-wing-satellite")
    assert (estimate(wing.override({"solver.linear_solver": "krylov"}), "coupled").model_bytes
            == estimate(wing, "coupled").model_bytes)
