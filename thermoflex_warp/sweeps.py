"""Parameter sweeps on Dask: the Cartesian product of case overrides, one run per point.

    sweep(case, {"damping.rayleigh_stiffness": [0, 5e-3, 2e-2]}, scheduler=None, output="out/sweep")

By default a ``LocalCluster`` on this machine (scheduler, workers and dashboard on loopback
only), shut down at the end or on Ctrl-C; ``scheduler="tcp://host:8786"`` (or ``tls://``) uses an
existing cluster with Dask's own configuration (security included).  Each point runs in its own
folder ``DIR/case-NNN`` (results, summary, figure, ``params.json``); a point whose folder holds a
completed run with the same parameters is not run again.  ``DIR/sweep.csv`` and
``DIR/sweep.json`` tabulate the parameters against the summary figures, and
``DIR/sweep.png`` plots each figure against each swept numeric parameter.

Workers import the kernels from the installed package (nothing is defined in ``__main__``); the
Warp kernel cache is warmed in this process before the workers start, so they load compiled
modules instead of compiling them each.
"""
import csv
import io
import itertools
import json
import os
from pathlib import Path

from .config.toml_text import tomllib
from .io.atomic import atomic_savefig, atomic_write_bytes
from .io.results import jsonable

FIGURES = ("max_abs_tip_deflection_m", "max_abs_tip_temperature_difference_K", "max_temperature_K",
           "min_temperature_K", "max_attitude_error_deg")


def expand(params):
    """Cartesian product of {key: [values]} as a list of {key: value} (first key varies slowest)."""
    keys = list(params)
    for k in keys:
        if not isinstance(params[k], (list, tuple)) or not params[k]:
            from .errors import CaseError
            raise CaseError(k, params[k], "a non-empty list of values")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(params[k] for k in keys))]


def run_point(case_toml, overrides, directory, kind="coupled", t_end=None, device=None):
    """Run one sweep point into ``directory`` (on a worker); returns its table row."""
    from .config.case import Case
    from .simulation import Simulation
    d = Path(directory)
    done = d / "summary.json"
    if done.exists():
        try:
            s = json.loads(done.read_text())
            if s.get("completed") and json.loads((d / "params.json").read_text()) == jsonable(overrides):
                return _row(overrides, s, d, skipped=True)
        except (OSError, ValueError):
            pass
    case = Case.from_dict(tomllib.loads(case_toml)).override(overrides)
    sim = Simulation(case, device=device or os.environ.get("THERMOFLEX_DEVICE"),
                     thermal_only=kind == "thermal-only", mechanical_only=kind == "mechanical-only")
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(d / "params.json", json.dumps(jsonable(overrides)).encode())
    from .errors import ConvergenceError
    try:
        res = sim.run(t_end=t_end, progress=False, checkpoint_dir=d)
    except ConvergenceError as exc:
        res = exc.results
    res.save(d)
    return _row(overrides, res.summary(), d)


def _row(overrides, summary, d, skipped=False):
    row = {"case_dir": d.name, **jsonable(overrides), "completed": bool(summary.get("completed", True)),
           "wall_time_s": summary.get("wall_time_s"), "device": summary.get("device"), "skipped": skipped}
    row.update({k: summary.get("peaks", {}).get(k) for k in FIGURES})
    return row


def warm_kernel_cache(case, kind):
    """Compile every kernel once in this process (Warp's cache in its default location)."""
    from .simulation import Simulation
    tiny = case.override({f"plate.{i}.mesh": [2, 1] for i in range(len(case.plates))})
    sim = Simulation(tiny, thermal_only=kind == "thermal-only", mechanical_only=kind == "mechanical-only")
    sim.run(t_end=sim.dt, progress=False)


def _set_gpu(index):
    os.environ["CUDA_VISIBLE_DEVICES"] = str(index)
    os.environ["THERMOFLEX_DEVICE"] = "cuda:0"
    return index


def gpu_assignment(worker_addresses, gpus):
    """Worker address -> GPU index, round robin (one worker per GPU when counts match)."""
    return {addr: i % gpus for i, addr in enumerate(sorted(worker_addresses))}


def sweep(case, params, scheduler=None, workers=None, gpus=0, output="thermoflex-out/sweep", kind="coupled",
          t_end=None, progress=True):
    """Run the sweep; returns the table (a list of rows, one per point, in product order)."""
    from distributed import Client, LocalCluster, as_completed

    from .config.case import case_to_toml, load_case
    case = load_case(case)
    points = expand(params)
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    warm_kernel_cache(case, kind)
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = int(workers or (gpus if gpus else min(len(points), os.cpu_count() or 1)))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0")
        client = Client(cluster)
    try:
        if gpus:
            for addr, g in gpu_assignment(client.scheduler_info()["workers"], gpus).items():
                client.run(_set_gpu, g, workers=[addr])
        text = case_to_toml(case)
        futures = {client.submit(run_point, text, p, str(out / f"case-{i:03d}"), kind, t_end, pure=False): i
                   for i, p in enumerate(points)}
        rows = [None] * len(points)
        for k, fut in enumerate(as_completed(futures), 1):
            rows[futures[fut]] = fut.result()
            if progress:
                print(f"\rsweep: {k}/{len(points)} cases done", end="", flush=True)
        if progress:
            print()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_table(rows, out)
    return rows


def write_table(rows, out):
    out = Path(out)
    atomic_write_bytes(out / "sweep.json", json.dumps(rows, indent=1).encode())
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in r.items()})
    atomic_write_bytes(out / "sweep.csv", buf.getvalue().encode())
    plot_table(rows, out / "sweep.png")


def plot_table(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fixed = {"case_dir", "completed", "wall_time_s", "device", "skipped", *FIGURES}
    swept = [k for k in rows[0] if k not in fixed and all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool)
                                                          for r in rows)]
    figs = [f for f in FIGURES if all(r.get(f) is not None for r in rows)]
    if not swept or not figs:
        return
    fig, axes = plt.subplots(len(figs), len(swept), figsize=(4 * len(swept), 2.4 * len(figs)), squeeze=False)
    for j, p in enumerate(swept):
        for i, f in enumerate(figs):
            ax = axes[i, j]
            pts = sorted((r[p], r[f]) for r in rows)
            ax.plot([a for a, _ in pts], [b for _, b in pts], "o")
            ax.set_xlabel(p)
            ax.set_ylabel(f, fontsize=7)
            ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
