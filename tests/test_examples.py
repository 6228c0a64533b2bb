"""Each example runs at a small size and writes its figure."""
import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_orbit_temperatures(tmp_path):
    """Adding albedo and Earth IR only adds heat: the tip is never colder with more loads on."""
    mod = load("orbit_temperatures")
    res = mod.main(["--output", str(tmp_path), "--mesh", "4x2", "--dt", "60", "--t-end", "3000"])
    assert (tmp_path / "orbit_temperatures.png").stat().st_size > 0
    T = [r["tip_temperature_mean"][:, 0] for r in res.values()]
    assert np.all(T[1] >= T[0] - 1e-9) and np.all(T[2] >= T[1] - 1e-9)
    assert np.max(T[2] - T[0]) > 5.0


def _with_examples_path():
    import sys
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))


def test_three_models_study(tmp_path):
    """Study (a) at a small size: the three models run side by side; with the free hub the full model's
    heating sees the deformed normal, so its tip response departs from the rigid-thermal model's by
    more than the attitude feedback alone separates rigid-thermal from uncoupled (12 s: ~3 mm vs ~1 mm
    on a ~30 mm response)."""
    _with_examples_path()
    res = load("three_models").main(["--t-end", "12", "--output", str(tmp_path)])
    assert (tmp_path / "three_models.png").stat().st_size > 0
    w = {m: r["tip_deflection"][:, 0] for m, r in res.items()}
    d_full = np.max(np.abs(w["full"] - w["rigid-thermal"]))
    d_att = np.max(np.abs(w["rigid-thermal"] - w["uncoupled"]))
    assert d_full > 1.5 * d_att > 0.0


def test_flux_ablation_study(tmp_path):
    """Study (b) at a small size: Earth IR changes the through-thickness difference materially."""
    _with_examples_path()
    res = load("flux_ablation").main(["--t-end", "3", "--output", str(tmp_path)])
    dT = {k: np.abs(r["tip_temperature_difference"]).max() for k, r in res.items()}
    assert dT["solar + albedo + IR"] > 1.2 * dT["solar"]


def test_damping_study(tmp_path):
    """Study (c) at a small size: the linearised growth rate falls monotonically with the modal damping ratio zeta and changes sign
    at the critical value."""
    _with_examples_path()
    mod = load("damping_study")
    res = mod.run(t_end=2.0, n_curve=5)
    g = res["growth"]
    assert np.all(np.diff(g) < 0) and g[0] > 0 > g[-1]
    mod.plot(res, tmp_path / "damping_study.png")
    assert (tmp_path / "damping_study.png").stat().st_size > 0


def test_hub_shadow_example(tmp_path):
    """The hub's shadow at a small size: the sunlit share of the cell face falls from ~0.9 to 0 as the sun
    sinks behind the hub and below the panel's plane; the shaded root stays over 20 K colder than any
    node of the unshaded panel.  Shading only removes heat, but a shadow edge is a jump in the load
    and the Galerkin (consistent-capacity) thermal model overshoots beside it on a coarse mesh: the
    hottest node may gain up to 0.68 K at 8 x 4 (0.25 K at 16 x 8, 0 at 32 x 16; docs/shading.md)."""
    _with_examples_path()
    res = load("hub_shadow").main(["--mesh", "8x4", "--t-end", "1500", "--output", str(tmp_path)])
    assert (tmp_path / "hub_shadow.png").stat().st_size > 0
    on, off = res["self-shadowing"], res["no self-shadowing"]
    f = on["panel_illuminated_fraction"][:, 0]
    assert f[0] > 0.8 and f[-1] == 0.0 and np.all((f >= 0) & (f <= 1))
    assert np.all(on["temperature_max"] <= off["temperature_max"] + 1.0)
    assert np.min(on["temperature_min"] - off["temperature_min"]) < -20.0


def test_flux_ablation_day_window():
    """The day window starts and stays in full sunlight with the sub-satellite point lit (solar zenith
    ~80 -> ~75 deg over 90 s), where the exact albedo on the Earth-facing cell face exceeds the cosine
    model's (the comparison the window is for)."""
    import thermoflex_warp as tf
    from thermoflex_warp.environment.orbit import Orbit, earth_view_factor
    from thermoflex_warp.kernels.heating import albedo_cap_factors_host
    mod = load("flux_ablation")
    case = tf.load_case("leo-solar-array").override({"orbit.phase_deg": mod.DAY_PHASE})
    orbit = Orbit.from_case(case)
    for t in (0.0, 90.0):
        env = orbit.environment(t)
        zenith = np.degrees(np.arccos(env.r_hat @ env.sun))
        assert env.f_sun == 1.0 and 70.0 < zenith < 85.0
    env = orbit.environment(0.0)
    x, z = env.velocity / np.linalg.norm(env.velocity), -env.r_hat          # nadir pointing: hub axes
    a = np.asarray(case.plates[0].normal_axis, dtype=float)
    n = a[0] * x + a[1] * np.cross(z, x) + a[2] * z
    n /= np.linalg.norm(n)
    exact = albedo_cap_factors_host(n, env.r_hat, env.sun, orbit.H)[0, 0]
    cosine = earth_view_factor(orbit.altitude, np.arccos(n @ z)) * env.albedo_factor
    assert cosine > 0.05 and exact > 1.2 * cosine
