"""One orbit of the default satellite, thermal-only, with the heat loads switched on one by one.

    python examples/orbit_temperatures.py [--device cuda:0] [--output out/orbit-temperatures]

Runs the default case (plates rigid, nadir-pointing free satellite) over one orbit with
solar only, solar + albedo, and solar + albedo + Earth IR, and plots the tip's mean
temperature and its top-minus-bottom difference against the orbit time, shadow shaded.
Writes ``orbit_temperatures.png`` and prints each run's extreme tip temperatures.
"""
import argparse
from pathlib import Path

import numpy as np

import thermoflex_warp as tf

FLUX_SETS = {"solar": ["solar"], "solar + albedo": ["solar", "albedo"],
             "solar + albedo + IR": ["solar", "albedo", "earth_ir"]}


def run(device="cpu", mesh=(16, 8), dt=10.0, t_end=None, case="leo-solar-array"):
    """Return {label: Results} for the three flux sets over one orbit (t_end default: the period)."""
    from thermoflex_warp.environment.orbit import Orbit
    base = tf.load_case(case)
    t_end = t_end or Orbit.from_case(base).period
    out = {}
    for label, fluxes in FLUX_SETS.items():
        c = base.override({"environment.fluxes": fluxes, "plate.0.mesh": list(mesh), "solver.thermal_dt": dt,
                           "output.every": 1})
        out[label] = tf.Simulation(c, device=device, thermal_only=True).run(t_end=t_end, progress=False)
    return out


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for label, r in results.items():
        t = r["time"] / 60.0
        a1.plot(t, r["tip_temperature_mean"][:, 0], label=label)
        a2.plot(t, r["tip_temperature_difference"][:, 0] * 1e3, label=label)
    r = next(iter(results.values()))
    for ax in (a1, a2):
        ax.fill_between(r["time"] / 60.0, 0, 1, where=r["illumination"] < 1.0, color="0.85",
                        transform=ax.get_xaxis_transform(), zorder=0, step="mid")
        ax.grid(alpha=0.3)
    a1.set_ylabel("tip mean temperature [K]")
    a2.set_ylabel("tip top - bottom [mK]")
    a2.set_xlabel("time [min]")
    a1.legend(fontsize=8)
    a1.set_title("default case, one orbit, plates rigid (grey: shadow)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--output", default="thermoflex-out/orbit-temperatures")
    ap.add_argument("--mesh", default="16x8", help="elements along x across, e.g. 16x8")
    ap.add_argument("--dt", type=float, default=10.0, help="thermal step [s]")
    ap.add_argument("--t-end", type=float, default=None, help="end time [s] (default one orbit)")
    args = ap.parse_args(argv)
    mesh = tuple(int(v) for v in args.mesh.split("x"))
    results = run(args.device, mesh, args.dt, args.t_end)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    plot(results, out / "orbit_temperatures.png")
    for label, r in results.items():
        T = r["tip_temperature_mean"][:, 0]
        print(f"{label:>22}: tip T0 {T.min():7.2f} .. {T.max():7.2f} K, "
              f"|T_top - T_bottom| <= {np.max(np.abs(r['tip_temperature_difference'])) * 1e3:.2f} mK")
    print(f"wrote {out / 'orbit_temperatures.png'}")
    return results


if __name__ == "__main__":
    main()
