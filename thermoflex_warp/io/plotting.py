"""Figures: the run summary (summary.png)."""
import numpy as np


def _shade_eclipse(ax, t, illum):
    """Grey bands where the satellite is in shadow (darker: umbra)."""
    if illum is None or len(t) < 2:
        return
    dark = 1.0 - np.asarray(illum)
    ax.fill_between(t, 0, 1, where=dark > 1e-6, color="0.85", step="mid",
                    transform=ax.get_xaxis_transform(), zorder=0, linewidth=0, label="shadow")


def summary_figure(results, path):
    """Tip deflection, root bending moment, hinge moments and drive torques (if any), tip temperatures and difference, absorbed fluxes by source, the
    sunlit share of each cell face (self-shadowing on) and attitude error against time, with the
    shadow shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = results.arrays
    t = a["time"]
    scale, unit = (1.0, "s") if t[-1] <= 2 * 3600 else (1 / 3600.0, "h")
    ts = t * scale
    illum = a.get("illumination")
    panels = []
    if "tip_deflection" in a:
        panels.append("deflection")
    if "root_moment" in a:
        panels.append("root")
    if "hinge_moment" in a:
        panels.append("hinge")
    if "drive_torque" in a:
        panels.append("drive")
    if "tip_temperature_mean" in a:
        panels += ["temperature", "difference", "flux"]
    if "panel_illuminated_fraction" in a:
        panels.append("sunlit")
    if "attitude_error_deg" in a and np.max(a["attitude_error_deg"]) > 0.0:
        panels.append("attitude")
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    n_plates = a["tip_temperature_mean"].shape[-1] if "tip_temperature_mean" in a else a["tip_deflection"].shape[-1]
    for ax, kind in zip(axes, panels):
        _shade_eclipse(ax, ts, illum)
        n = n_plates
        if kind in ("root", "drive"):
            n = a["root_moment"].shape[1]
        elif kind == "hinge":
            n = a["hinge_moment"].shape[1]
        for p in range(n):
            lab = (f"{'wing' if kind in ('root', 'drive') else 'hinge' if kind == 'hinge' else 'plate'} {p}"
                   if n > 1 else None)
            if kind == "deflection":
                ax.plot(ts, a["tip_deflection"][:, p] * 1e3, label=lab)
                ax.set_ylabel("tip deflection\n[mm]")
            elif kind == "root":
                # the bending moment about the plate's y axis (span x, normal z): the one thermal
                # bending and the flutter load the root with
                ax.plot(ts, a["root_moment"][:, p, 1], label=lab)
                ax.set_ylabel("root bending\nmoment M_y [N m]")
            elif kind == "drive":
                ax.plot(ts, a["drive_torque"][:, p], label=lab)
                ax.set_ylabel("drive torque\n[N m]")
            elif kind == "hinge":
                ax.plot(ts, a["hinge_moment"][:, p], label=lab)
                ax.set_ylabel("hinge moment\n[N m]")
            elif kind == "temperature":
                ax.plot(ts, a["tip_temperature_mean"][:, p], label=lab)
                ax.set_ylabel("tip mean\ntemperature [K]")
            elif kind == "difference":
                ax.plot(ts, a["tip_temperature_difference"][:, p], label=lab)
                ax.set_ylabel("tip top - bottom\n[K]")
            elif kind == "flux":
                styles = {"solar": "C1", "albedo": "C0", "ir": "C3"}
                for src, col in styles.items():
                    q = a[f"tip_flux_{src}"][:, :, p]
                    ax.plot(ts, q[:, 0], color=col, label=f"{src} top" if p == 0 else None)
                    ax.plot(ts, q[:, 1], color=col, ls="--", label=f"{src} bottom" if p == 0 else None)
                ax.set_ylabel("absorbed at tip\n[W/m$^2$]")
            elif kind == "sunlit":
                ax.plot(ts, a["panel_illuminated_fraction"][:, p], label=lab)
                ax.set_ylim(-0.05, 1.05)
                ax.set_ylabel("sunlit share of\ncell face [-]")
        if kind == "attitude":
            ax.plot(ts, a["attitude_error_deg"], color="k")
            ax.set_ylabel("attitude error\n[deg]")
        if kind == "flux":
            ax.legend(loc="upper right", fontsize=7, ncol=3)
        elif n > 1 and kind != "attitude":
            ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(f"time [{unit}]")
    title = results.meta.get("case_name", "")
    kind = results.meta.get("run_kind", "")
    fig.suptitle(f"{title}  ({kind}, {results.meta.get('coupling', '')}; grey: shadow)", fontsize=10)
    fig.tight_layout()
    from .atomic import atomic_savefig
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
