"""Study (b) of Liu & Pan (2016): heat-flux ablation -- solar only, + albedo, + Earth IR.

    python examples/flux_ablation.py [--device cuda:0] [--t-end 90] [--output DIR] [--window eclipse-exit|day]

The default satellite (free attitude, nadir-pointing), coupled (full model), with the heat loads
switched on one by one.  The last curve repeats all three loads with ``environment.albedo_model =
"exact"`` (the sunlit-cap integral per point, which sees the deformed normal; docs/environment.md)
in place of the cosine model.  Two windows:

- ``eclipse-exit`` (default): the case as it is, from the umbra through the eclipse exit (uniform
  196 K start).  Earth IR keeps the array warmer in the eclipse and, on the Earth-facing back,
  changes the through-thickness difference and so the thermal bending and the snap at the exit.
  The sub-satellite point is dark all along (solar zenith 114 -> 109 deg): the cosine albedo is
  zero, and the exact one sees only the lit limb.
- ``day``: the same satellite on the day side, from orbit phase 280 deg (sub-satellite solar zenith
  80.6 deg, falling to 75.3 deg in 90 s), where the exact albedo on the Earth-facing cell face (the
  top face, 23 deg below the forward horizon, towards the sunrise) departs most from the cosine
  model (+40 %).  Each flux set starts from its own periodic orbit: a thermal-only run of one
  orbital period (10 s steps) ending at that phase gives the temperature field, and the coupled run
  starts there (with the static deflection of that field), so the window shows the day-side state
  and its tilt feedback rather than a start transient.
"""
from pathlib import Path

import numpy as np

import thermoflex_warp as tf

ALL = ["solar", "albedo", "earth_ir"]
SETS = {"solar": {"environment.fluxes": ["solar"]},
        "solar + albedo": {"environment.fluxes": ["solar", "albedo"]},
        "solar + albedo + IR": {"environment.fluxes": ALL},
        "all, exact albedo": {"environment.fluxes": ALL, "environment.albedo_model": "exact"}}
#: orbit phase [deg from orbit noon] of the day window's start
DAY_PHASE = 280.0
WINDOWS = ("eclipse-exit", "day")


def periodic_temperatures(case, device="cpu", dt=10.0):
    """The thermal dof vector at ``case``'s start phase after a thermal-only run of one orbital period
    that ends there (plates rigid, the nominal attitude; from the case's uniform initial temperature)."""
    from thermoflex_warp.environment.orbit import Orbit
    sim = tf.Simulation(case.override({"solver.thermal_dt": dt}), device=device, thermal_only=True)
    sim.run(t_end=Orbit.from_case(case).period, progress=False)
    return sim.state.T.copy()


def run(device="cpu", t_end=90.0, mesh=(8, 4), window="eclipse-exit"):
    if window not in WINDOWS:
        raise ValueError(f"window = {window!r}: one of {', '.join(WINDOWS)}")
    base = tf.load_case("leo-solar-array").override({"plate.0.mesh": list(mesh)})
    if window == "eclipse-exit":
        return {k: tf.Simulation(base.override(v), device=device).run(t_end=t_end, progress=False)
                for k, v in SETS.items()}
    base = base.override({"orbit.phase_deg": DAY_PHASE, "thermal.initial_temperature": 287.0})
    out = {}
    for k, v in SETS.items():
        case = base.override(v)
        T = periodic_temperatures(case, device)
        sim = tf.Simulation(case, device=device)
        sim.state = sim.model.initial_state(T=T)
        out[k] = sim.run(t_end=t_end, progress=False)
    return out


def plot(results, path):
    from _common import figure, save
    r0 = next(iter(results.values()))
    phase = r0.meta.get("case", {}).get("orbit", {}).get("phase_deg")
    where = (f"on the day side from orbit phase {phase:g} deg" if phase == DAY_PHASE
             else "through the eclipse exit")
    fig, (a1, a2, a3) = figure(3, f"heat-flux ablation, default satellite {where} (full model)")
    for k, r in results.items():
        t = r["time"]
        a1.plot(t, r["tip_deflection"][:, 0] * 1e3, label=k)
        a2.plot(t, r["tip_temperature_difference"][:, 0] * 1e3, label=k)
        a3.plot(t, r["tip_temperature_mean"][:, 0], label=k)
    a1.set_ylabel("tip deflection [mm]")
    a2.set_ylabel("tip top - bottom [mK]")
    a3.set_ylabel("tip mean T [K]")
    a3.set_xlabel("time [s]")
    a1.legend(fontsize=8)
    save(fig, path)


def main(argv=None):
    from _common import run_and_plot
    opts = {"window": dict(default="eclipse-exit", choices=WINDOWS,
                           help="eclipse-exit (the case as it is) or day (from orbit phase 280 deg)")}
    res, png = run_and_plot(argv, __doc__, 90.0, "thermoflex-out/flux-ablation", run, plot, "flux_ablation.png", opts)
    for k, r in res.items():
        alb = r["tip_flux_albedo"][:, :, 0]
        print(f"{k:>22}: tip deflection {np.ptp(r['tip_deflection']) * 1e3:.4f} mm peak-to-peak, "
              f"|dT| <= {np.abs(r['tip_temperature_difference']).max() * 1e3:.2f} mK, "
              f"absorbed albedo at the tip top {alb[0, 0]:.2f} -> {alb[-1, 0]:.2f}, "
              f"bottom {alb[0, 1]:.2f} -> {alb[-1, 1]:.2f} W/m^2")
    c, e = res["solar + albedo + IR"], res["all, exact albedo"]
    d_alb = e["tip_flux_albedo"][:, :, 0] - c["tip_flux_albedo"][:, :, 0]
    print(f"exact - cosine albedo: tip top-bottom difference max |change| "
          f"{np.abs(e['tip_temperature_difference'] - c['tip_temperature_difference']).max() * 1e3:.3f} mK, "
          f"tip mean T {np.abs(e['tip_temperature_mean'] - c['tip_temperature_mean']).max() * 1e3:.3f} mK, "
          f"tip deflection {np.abs(e['tip_deflection'] - c['tip_deflection']).max() * 1e6:.3f} um; "
          f"absorbed albedo at the tip: top {d_alb[:, 0].min():+.2f}..{d_alb[:, 0].max():+.2f}, "
          f"bottom {d_alb[:, 1].min():+.2f}..{d_alb[:, 1].max():+.2f} W/m^2")
    print(f"wrote {png}")
    return res


if __name__ == "__main__":
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
