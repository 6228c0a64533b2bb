"""Shared plotting helpers of the examples."""


def figure(rows, title, size=(8.5, 6.0)):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(rows, 1, figsize=size, sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=10)
    return fig, axes[:, 0]


def save(fig, path):
    import matplotlib.pyplot as plt
    for ax in fig.axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_and_plot(argv, doc, t_end, output, run, plot, png, options=None):
    """The examples' shared command line (--device, --t-end [s], --output DIR): run(device, t_end),
    then plot(results, DIR/png).  ``options``: {name: argparse keywords} of further options, passed
    to run as keywords (``--a-b`` -> ``a_b``).  Returns (results, the png path)."""
    import argparse
    from pathlib import Path
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--t-end", type=float, default=t_end)
    ap.add_argument("--output", default=output)
    for name, kw in (options or {}).items():
        ap.add_argument(f"--{name}", **kw)
    args = ap.parse_args(argv)
    extra = {name.replace("-", "_"): getattr(args, name.replace("-", "_")) for name in (options or {})}
    res = run(args.device, args.t_end, **extra)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    plot(res, out / png)
    return res, out / png
