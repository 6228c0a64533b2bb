"""The hub's shadow on a panel at low sun: self-shadowing on and off (docs/shading.md).

    python examples/hub_shadow.py [--device cuda:0] [--t-end 1500] [--output DIR] [--mesh 16x8]

The aluminium-plate case (a 2 m x 1 m panel on the +x face of the 1.2 m hub, cells to zenith,
nadir pointing) flown thermal-only from orbit phase 20 deg through the afternoon to the eclipse
entry (~113 deg): as the sun sinks behind the hub (the panel leads the hub along the velocity),
the hub's shadow creeps over the cell face from the root until the sun goes below the panel's
plane (phase 90 deg); the white back then takes the low sun from below, again partly behind the
hub; the hub also hides part of the Earth (albedo and IR) from the back near the root.  With
``[environment] self_shadowing = false`` the panel sees the unobstructed sun: the difference is
the error of ignoring the hub.
"""
from pathlib import Path

import numpy as np

import thermoflex_warp as tf


def run(device="cpu", t_end=1500.0, mesh=(16, 8), dt=30.0):
    base = tf.load_case("aluminium-plate").override({
        "orbit.phase_deg": 20.0, "plate.0.mesh": list(mesh), "solver.thermal_dt": dt,
        "solver.thermal_t_end": t_end, "output.every": 1})
    return {name: tf.Simulation(base.override({"environment.self_shadowing": on}), device=device,
                                thermal_only=True).run(progress=False)
            for name, on in (("no self-shadowing", False), ("self-shadowing", True))}


def plot(results, path):
    from _common import figure, save
    fig, (a1, a2, a3) = figure(3, "aluminium-plate, afternoon to eclipse entry: the hub's shadow on the panel")
    on = results["self-shadowing"]
    a1.plot(on["time"], on["panel_illuminated_fraction"][:, 0], color="k")
    a1.set_ylabel("sunlit share of\ncell face [-]")
    for k, r in results.items():
        ls = "-" if k == "self-shadowing" else "--"
        a2.plot(r["time"], r["temperature_min"][:, 0], ls=ls, color="C0", label=f"coldest node, {k}")
        a2.plot(r["time"], r["temperature_max"][:, 0], ls=ls, color="C3", label=f"hottest node, {k}")
        a3.plot(r["time"], r["tip_flux_solar"][:, 0, 0], ls=ls, color="C1", label=f"tip solar top, {k}")
        a3.plot(r["time"], r["tip_flux_solar"][:, 1, 0], ls=ls, color="C2", label=f"tip solar bottom, {k}")
    a2.set_ylabel("face temperature [K]")
    a3.set_ylabel("absorbed at tip\n[W/m$^2$]")
    a3.set_xlabel("time [s]")
    a2.legend(fontsize=7)
    a3.legend(fontsize=7)
    save(fig, path)


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--mesh", default="16x8")
    known, rest = ap.parse_known_args(argv)
    mesh = tuple(int(v) for v in known.mesh.split("x"))
    from _common import run_and_plot
    res, png = run_and_plot(rest, __doc__, 1500.0, "thermoflex-out/hub-shadow",
                            lambda device, t_end: run(device, t_end, mesh), plot, "hub_shadow.png")
    on, off = res["self-shadowing"], res["no self-shadowing"]
    f = on["panel_illuminated_fraction"][:, 0]
    print(f"sunlit share of the cell face: {f.max():.3f} .. {f.min():.3f}")
    print(f"coldest node: {on['temperature_min'].min():.2f} K with the hub's shadow, "
          f"{off['temperature_min'].min():.2f} K without; largest change of the coldest node "
          f"{np.abs(on['temperature_min'] - off['temperature_min']).max():.2f} K, "
          f"of the hottest {np.abs(on['temperature_max'] - off['temperature_max']).max():.2f} K")
    print(f"wrote {png}")
    return res


if __name__ == "__main__":
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
