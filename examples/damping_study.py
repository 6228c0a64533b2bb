"""Study (c) of Liu & Pan (2016): damping reduces thermally induced flutter.

    python examples/damping_study.py [--device cuda:0] [--t-end 120] [--output DIR]

The thermal-flutter case (hub held, grazing sun): the linearised growth rate of the flutter
mode against the Rayleigh stiffness damping b_K (from `stability`), and coupled transients at
b_K = 0, half the critical value and 1.5 times it, started from the steady state with a small
first-mode deflection: the oscillation grows less, and then decays, as damping rises.
"""
from pathlib import Path

import numpy as np

import thermoflex_warp as tf
from thermoflex_warp.analysis.stability import StabilityModel, perturbed_steady_run, stability


def transient(case, b_K, t_end, device="cpu"):
    """Tip deflection about the steady state [m] of a coupled run from a perturbed steady state."""
    sim, _, q_ss = perturbed_steady_run(case.override({"damping.rayleigh_stiffness": b_K}), device=device)
    structure = sim.model.structure
    dt, t, tip = case.solver.dt, [], []
    for _ in range(int(round(t_end / dt))):
        s = sim.step(dt)
        t.append(s.t)
        tip.append(structure.tip_deflections(s.q - q_ss)[0])
    return np.array(t), np.array(tip)


def run(device="cpu", t_end=120.0, n_curve=9):
    case = tf.load_case("thermal-flutter")
    st = stability(case, device)
    crit = st["critical_rayleigh_stiffness"]
    model = StabilityModel(case, device)
    model.steady()
    model.operators()
    bks = np.linspace(0.0, 2.0 * crit, n_curve)
    curve = [float(model.eigen(0.0, b)[1].real.max()) for b in bks]
    runs = {b: transient(case, b, t_end, device) for b in (0.0, 0.5 * crit, 1.5 * crit)}
    return {"critical": crit, "b_K": bks, "growth": np.array(curve), "transients": runs}


def plot(res, path):
    from _common import save
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.5, 6.0))
    a1.plot(res["b_K"] * 1e3, res["growth"], "o-")
    a1.axhline(0, color="k", lw=0.8)
    a1.axvline(res["critical"] * 1e3, color="C3", ls="--", label=f"critical b_K = {res['critical'] * 1e3:.2f} ms")
    a1.set_xlabel("Rayleigh stiffness damping b_K [ms]")
    a1.set_ylabel("flutter growth rate [1/s]")
    a1.legend(fontsize=8)
    for b, (t, w) in res["transients"].items():
        a2.plot(t, w * 1e3, label=f"b_K = {b * 1e3:.2f} ms")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("tip deflection about\nthe steady state [mm]")
    a2.legend(fontsize=8)
    fig.suptitle("damping reduces thermal flutter (thermal-flutter case, full model)", fontsize=10)
    save(fig, path)


def main(argv=None):
    from _common import run_and_plot
    res, png = run_and_plot(argv, __doc__, 120.0, "thermoflex-out/damping-study", run, plot, "damping_study.png")
    print(f"critical b_K = {res['critical']:.4g} s")
    for b, (t, w) in res["transients"].items():
        half = t > t[-1] / 2
        print(f"  b_K = {b:.4g} s: late/early amplitude {np.abs(w[half]).max() / np.abs(w[~half]).max():.3f}")
    print(f"wrote {png}")
    return res


if __name__ == "__main__":
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
