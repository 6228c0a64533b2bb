"""The hub's shadow on a wing and the hinge moments it causes (docs/wings.md, the bundled
two-wing-satellite case).

    python examples/two_wing_satellite.py [--device cuda:0] [--t-end 60] [--output DIR] [--mesh 4x4]

Two sun-tracking wings of three hinged sandwich panels leave the eclipse at beta = 50 deg; the sun
comes over the hub toward +y, so the hub hides part of the +y wing's inboard panel while the -y
wing is fully lit.  The case runs twice, with ``[environment] self_shadowing`` on and off: the
difference of the +y wing's hinge moments between the two runs is the moment the hub's shadow
causes (the -y wing's, unshaded, is the same in both).  The figure: the sunlit share of each
element of both wings at the end (cell faces, seen from the sun's side), the panels' sunlit
shares, the tips' through-thickness temperature differences and the hinge moments against time.
"""
import numpy as np

import thermoflex_warp as tf


def case(t_end=60.0, mesh=(4, 4), shadowing=True, fields=False):
    base = tf.load_case("two-wing-satellite")
    over = {"solver.t_end": float(t_end), "environment.self_shadowing": bool(shadowing),
            "output.fields": bool(fields), "output.every": 5}
    for w, wing in enumerate(base.wings):
        for k in range(len(wing.panels)):
            over[f"wing.{w}.panel.{k}.mesh"] = list(mesh)
    return base.override(over)


def run(device="cpu", t_end=60.0, mesh="4x4"):
    m = tuple(int(x) for x in str(mesh).split("x"))
    return {name: tf.Simulation(case(t_end, m, on, fields=on), device=device).run(progress=False)
            for name, on in (("self-shadowing", True), ("no self-shadowing", False))}


def _wing_map(ax, r, plates, t_index):
    """Element sunlit shares of the wing's cell faces at record t_index, panels along the hub's y axis."""
    im = None
    for i in plates:
        nodes = r[f"mesh_nodes_plate{i}"]
        C = r[f"mesh_axes_plate{i}"]
        cells = r[f"mesh_cells_plate{i}"]
        lit = r[f"element_sunlit_plate{i}"][t_index, :, 0]
        y = nodes[:, 1]                                  # hub y: along both spans
        across = (nodes - nodes[0]) @ C[:, 1]            # the panel's own y, across the span
        for e, c in enumerate(cells):
            im = ax.fill(y[c], across[c], color=_grey(lit[e]), edgecolor="0.5", linewidth=0.3)
    ax.axvspan(-0.6, 0.6, color="0.3", alpha=0.8)
    ax.text(0.0, 0.5, "hub", ha="center", va="center", color="w", fontsize=8)
    return im


def _grey(x):
    g = 0.15 + 0.8 * float(x)
    return (g, g * 0.95, 0.55 * g)


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    on, off = results["self-shadowing"], results["no self-shadowing"]
    case_ = tf.load_case("two-wing-satellite")
    wings = [list(w.panels) for w in case_.wings]
    fig = plt.figure(figsize=(9.0, 10.5))
    gs = fig.add_gridspec(5, 1, height_ratios=[1.1, 1, 1, 1.1, 1.1])
    ax0 = fig.add_subplot(gs[0])
    t = on["time"]
    for w in wings:
        _wing_map(ax0, on, w, -1)
    ax0.set_xlabel("hub y [m] (the spans; +y wing right, -y wing left)")
    ax0.set_ylabel("across [m]")
    ax0.set_title(f"sunlit share of the cell faces at t = {t[-1]:.0f} s (dark: the hub's shadow)", fontsize=9)
    ax0.set_aspect("equal")
    ax1 = fig.add_subplot(gs[1])
    ax2 = fig.add_subplot(gs[2], sharex=ax1)
    ax3 = fig.add_subplot(gs[3], sharex=ax1)
    ax4 = fig.add_subplot(gs[4], sharex=ax1)
    names = ["+y inboard", "+y middle", "+y outboard", "-y inboard", "-y middle", "-y outboard"]
    for i in range(on["panel_illuminated_fraction"].shape[1]):
        ax1.plot(t, on["panel_illuminated_fraction"][:, i], label=names[i] if i < len(names) else f"panel {i}",
                 ls="-" if i < 3 else "--")
        ax2.plot(t, on["tip_temperature_difference"][:, i], ls="-" if i < 3 else "--",
                 label=names[i] if i < len(names) else None)
    ax1.set_ylabel("sunlit share of\ncell face [-]")
    ax1.set_ylim(-0.05, 1.05)
    ax1.legend(fontsize=7, ncol=3, loc="lower right")
    ax2.set_ylabel("tip T_top - T_bottom\n[K]")
    hinge = ["yoke-panel 0", "panel 0-1", "panel 1-2"]
    for k in range(3):
        ax3.plot(t, 1e3 * on["hinge_moment"][:, k], color=f"C{k}", label=f"+y {hinge[k]}")
        ax3.plot(t, 1e3 * on["hinge_moment"][:, 3 + k], color=f"C{k}", ls="--", label=f"-y {hinge[k]}")
        ax4.plot(t, 1e3 * (on["hinge_moment"][:, k] - off["hinge_moment"][:, k]), color=f"C{k}",
                 label=f"+y {hinge[k]}")
    ax3.set_ylabel("hinge moment\n[mN m]")
    ax3.legend(fontsize=6.5, ncol=3, loc="best")
    ax4.set_ylabel("hinge moment, shadow\non - off [mN m]")
    ax4b = ax4.twinx()
    ax4b.plot(t, 1e3 * (on["tip_deflection"][:, 2] - off["tip_deflection"][:, 2]), color="k", lw=1.0,
              label="+y outboard tip deflection, on - off")
    ax4b.set_ylabel("tip deflection,\non - off [mm]")
    ax4.legend(fontsize=6.5, ncol=3, loc="upper left")
    ax4b.legend(fontsize=6.5, loc="lower right")
    ax4.set_xlabel("time [s]")
    for ax in (ax1, ax2, ax3, ax4):
        ax.grid(alpha=0.3)
        if "illumination" in on:
            dark = 1.0 - np.asarray(on["illumination"])
            ax.fill_between(t, 0, 1, where=dark > 1e-6, color="0.88", step="mid",
                            transform=ax.get_xaxis_transform(), zorder=0, linewidth=0)
    fig.suptitle("two-wing-satellite: the hub's shadow on the +y wing at the eclipse exit (grey band: "
                 "Earth shadow)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    from _common import run_and_plot
    res, _ = run_and_plot(argv, __doc__, 60.0, "two-wing-satellite-figure", run, plot, "two_wing_satellite.png",
                          options={"mesh": {"default": "4x4"}})
    return {k: v.arrays for k, v in res.items()}


if __name__ == "__main__":
    main()
