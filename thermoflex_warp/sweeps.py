"""Parameter sweeps on Dask: the Cartesian product of case overrides, one run per point.

    sweep(case, {"damping.rayleigh_stiffness": [0, 5e-3, 2e-2]}, scheduler=None, output="out/sweep")

By default a ``LocalCluster`` on this machine (scheduler, workers and dashboard on loopback
only), shut down at the end or on Ctrl-C; ``scheduler="tcp://host:8786"`` (or ``tls://``) uses an
existing cluster with Dask's own configuration (security included).  Each point runs in its own
folder ``DIR/case-NNN`` (results, summary, figure, ``params.json`` and, once it has run,
``sweep-key.json``).  A point is reused (not run again) only when its folder holds a complete run
whose key equals the point's: the sha256 of its whole resolved case, run kind, end time and the
package version (:func:`point_key`).  A folder with results of other settings (or results and no
key) is refused with :class:`SweepError` naming the folder and the differing keys, or recomputed
with ``overwrite=True``.  Every point is validated (the time-step check included) before a worker
starts.  ``DIR/sweep.csv`` and
``DIR/sweep.json`` tabulate the parameters against the summary figures, and
``DIR/sweep.png`` plots each figure against each swept numeric parameter.

Workers import the kernels from the installed package (nothing is defined in ``__main__``); the
Warp kernel cache is warmed in this process before the workers start, so they load compiled
modules instead of compiling them each.
"""
import csv
import hashlib
import io
import itertools
import json
import logging
import numbers
import os
import socket
from pathlib import Path

from .config.budget import check_budget, check_end_time, default_t_end, estimate
from .config.toml_text import tomllib
from .constants import RUN_KINDS
from .errors import CaseError
from .io.atomic import atomic_savefig, atomic_write_bytes
from .io.lock import output_lock
from .io.results import jsonable, load_results
from .io.rounds import is_complete

#: the file in each point's folder naming what produced its results (written after the point has run)
KEY_FILE = "sweep-key.json"
#: files whose presence means a point's folder holds results (complete or not)
RESULT_FILES = ("results.npz", "summary.json", "checkpoint.npz")
#: [s] default wait for an existing scheduler (--scheduler) to answer
CONNECT_TIMEOUT = 10.0
#: [s] how long a local worker gets to stop at the end of a sweep before its nanny kills it
CLOSE_TIMEOUT = 30.0

FIGURES = ("max_abs_tip_deflection_m", "max_abs_tip_temperature_difference_K", "max_temperature_K",
           "min_temperature_K", "max_attitude_error_deg")


def expand(params):
    """Cartesian product of {key: [values]} as a list of {key: value} (first key varies slowest)."""
    keys = list(params)
    for k in keys:
        if not isinstance(params[k], (list, tuple)) or not params[k]:
            raise CaseError(k, params[k], "a non-empty list of values")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(params[k] for k in keys))]


class SweepError(ValueError):
    """A sweep refused before any point runs (exit status 2 on the command line): a point's folder
    holding results of other settings, an unreachable scheduler."""


def check_t_end(t_end):
    """``t_end`` as a float [s] (None passes: the case's own), checked as a run's end time
    (config.budget.check_end_time: finite, in the range of solver.t_end, after t = 0)."""
    if t_end is None:
        return None
    if isinstance(t_end, bool) or not isinstance(t_end, numbers.Real):
        raise CaseError("t_end", t_end, "expected a number", "a finite number > 0 [s]")
    return check_end_time(t_end)


def run_t_end(case, kind, t_end=None):
    """[s] the end time a run of ``kind`` of ``case`` has (``Simulation.run``'s default where None)."""
    return float(t_end) if t_end is not None else default_t_end(case, kind)


def point_key(case, kind, t_end=None):
    """The key of one resolved point: ``{"sha256": ..., "inputs": {case_toml, run_kind, t_end,
    version}}``.  The hash is the sha256 of the canonical JSON (sorted keys) of the resolved case
    (``case_to_toml`` read back), the run kind, the run's end time and the package version."""
    from . import __version__
    from .config.case import case_to_toml
    text = case_to_toml(case)
    inputs = {"case_toml": text, "run_kind": kind, "t_end": run_t_end(case, kind, t_end), "version": __version__}
    canonical = json.dumps({**inputs, "case_toml": tomllib.loads(text)}, sort_keys=True, default=str)
    return {"sha256": hashlib.sha256(canonical.encode()).hexdigest(), "inputs": inputs}


def _flat(data, prefix=""):
    """Nested case data as {dotted key: value} (tables and lists of tables by index: plate.0.mesh)."""
    out = {}
    for k, v in (data.items() if isinstance(data, dict) else enumerate(data)):
        if isinstance(v, dict) or (isinstance(v, list) and any(isinstance(x, dict) for x in v)):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def key_differences(old, new):
    """[(key, old value, new value)] between two keys' inputs: the case by dotted key, then t_end,
    run kind and version (a missing value is None)."""
    def flat_case(inputs):
        try:
            return _flat(tomllib.loads(inputs.get("case_toml", "")))
        except (ValueError, TypeError, AttributeError):
            return {}
    a, b = flat_case(old), flat_case(new)
    diffs = [(k, a.get(k), b.get(k)) for k in list(dict.fromkeys([*a, *b])) if a.get(k) != b.get(k)]
    for k, label in (("t_end", "t_end"), ("run_kind", "run kind"), ("version", "version")):
        if old.get(k) != new.get(k):
            diffs.append((label, old.get(k), new.get(k)))
    return diffs


def _stale(d, key):
    """Why the results in folder ``d`` are not the point's (a short text), or None when they are
    its own or there are none."""
    if not any((d / n).exists() for n in RESULT_FILES):
        return None
    try:
        old = json.loads((d / KEY_FILE).read_text())
    except FileNotFoundError:
        return f"results but no {KEY_FILE} (an older version, or a run stopped before its end)"
    except (OSError, ValueError) as exc:
        return f"{KEY_FILE} unreadable ({exc})"
    if not isinstance(old, dict):
        return f"{KEY_FILE} unreadable (not a JSON object)"
    if old.get("sha256") == key["sha256"]:
        made = _made_from(d) if is_complete(d) else None
        if made is None:
            return None
        # the key file is the sweep's note; the committed round says what really made the results
        # (a run written into the folder by other means leaves the old note behind)
        diffs = key_differences(made, key["inputs"])
        return None if not diffs else "other settings: " + ", ".join(
            f"{k} ({_short(a)} -> {_short(b)})" for k, a, b in diffs[:8])
    inputs = old.get("inputs") if isinstance(old.get("inputs"), dict) else {}
    diffs = key_differences(inputs, key["inputs"])
    if not diffs:
        return "other settings (the key differs)"
    shown = ", ".join(f"{k} ({_short(a)} -> {_short(b)})" for k, a, b in diffs[:8])
    return "other settings: " + shown + (f" and {len(diffs) - 8} more" if len(diffs) > 8 else "")


def _made_from(d):
    """The inputs of the committed round in folder ``d`` as a key holds them (case, run kind, end
    time, version), or None where they do not read."""
    try:
        r = load_results(d)
    except (ValueError, OSError):
        return None
    versions = r.meta.get("versions") if isinstance(r.meta.get("versions"), dict) else {}
    return {"case_toml": r.case_toml or "", "run_kind": r.meta.get("run_kind"), "t_end": r.meta.get("t_end_s"),
            "version": versions.get("thermoflex_warp")}


def _short(value, limit=60):
    text = "unset" if value is None else json.dumps(value, default=str)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def plan(case, points, out, kind="coupled", t_end=None, overwrite=False):
    """Validate every point and decide which ones run: a list of (folder, key, reuse) in product
    order, ``reuse`` True where the folder already holds the point's complete run.  Raises
    :class:`CaseError` for an invalid point and :class:`SweepError` listing the folders that hold
    results of other settings (unless ``overwrite``, which reruns those)."""
    from .config.case import check_time_step
    jobs, stale = [], []
    for i, p in enumerate(points):
        resolved = case.override(p)
        if kind != "thermal-only":
            check_time_step(resolved)
        check_budget(estimate(resolved, kind, run_t_end(resolved, kind, t_end)))
        d = Path(out) / f"case-{i:03d}"
        key = point_key(resolved, kind, t_end)
        why = _stale(d, key)
        if why is not None:
            stale.append(f"{d}: {why}")
        jobs.append((d, key, why is None and is_complete(d)))
    if stale and not overwrite:
        listed = "\n  ".join(stale[:10]) + (f"\n  ... and {len(stale) - 10} more" if len(stale) > 10 else "")
        raise SweepError(f"{len(stale)} of {len(points)} sweep points hold results made with other settings; "
                         f"rerun with --overwrite (overwrite=True) to recompute them, or use another output "
                         f"folder:\n  {listed}")
    return jobs


def run_point(case_toml, overrides, directory, kind="coupled", t_end=None, device=None, sweep_key=None):
    """Run one sweep point into ``directory`` (on a worker); returns its table row.  ``sweep_key``
    (:func:`point_key`) is written to ``directory/sweep-key.json`` once the results are saved."""
    from .config.case import Case
    from .errors import ConvergenceError
    from .simulation import Simulation
    d = Path(directory)
    case = Case.from_dict(tomllib.loads(case_toml)).override(overrides)
    sim = Simulation(case, device=device or os.environ.get("THERMOFLEX_DEVICE"),
                     thermal_only=kind == "thermal-only", mechanical_only=kind == "mechanical-only")
    with output_lock(d, "output"):                # the folder is this point's until its key is written
        (d / KEY_FILE).unlink(missing_ok=True)    # the old key no longer describes this folder
        atomic_write_bytes(d / "params.json", json.dumps(jsonable(overrides)).encode())
        try:
            res = sim.run(t_end=t_end, progress=False, checkpoint_dir=d)
        except ConvergenceError as exc:
            res = exc.results
        res.save(d)
        if sweep_key is not None:
            atomic_write_bytes(d / KEY_FILE, json.dumps(sweep_key, indent=1).encode())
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


def connect(address, timeout=CONNECT_TIMEOUT):
    """A ``distributed.Client`` of the scheduler at ``address``; :class:`SweepError` naming the
    address when it does not answer within ``timeout`` seconds (a refused tcp/tls port at once)."""
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port
    try:
        scheme, loc = parse_address(address)
        if scheme in ("tcp", "tls"):      # a refused or unroutable port fails here, fast
            socket.create_connection(parse_host_port(loc, 8786), timeout=timeout).close()
    except (OSError, ValueError, TypeError) as exc:
        raise SweepError(_unreachable(address, timeout, exc)) from None
    try:
        return Client(address, timeout=timeout)
    except Exception as exc:  # noqa: BLE001 -- whatever answered is not a usable scheduler
        raise SweepError(_unreachable(address, timeout, exc)) from None


def _unreachable(address, timeout, exc):
    return (f"--scheduler {address}: no Dask scheduler answers there ({type(exc).__name__}: "
            f"{str(exc)[:200] or 'no message'}; connect timeout {timeout:g} s)")


async def _close_nannies(nannies, timeout):
    import asyncio
    await asyncio.gather(*(n.close(timeout=timeout) for n in nannies), return_exceptions=True)


def shut_down(client, cluster=None, timeout=CLOSE_TIMEOUT):
    """Close the client, then (a local cluster) each worker with ``timeout`` seconds to stop before
    its nanny kills it, then the cluster; distributed's shutdown messages are held back meanwhile
    (errors still show)."""
    quiet = {n: logging.getLogger(n) for n in list(logging.root.manager.loggerDict)
             if n == "distributed" or n.startswith("distributed.")}
    levels = {n: lg.level for n, lg in quiet.items()}
    for lg in quiet.values():
        lg.setLevel(logging.ERROR)
    try:
        client.close(timeout=timeout)
        if cluster is not None:
            nannies = [w for w in cluster.workers.values() if hasattr(w, "close")]
            cluster.sync(_close_nannies, nannies, timeout)
            cluster.close(timeout=timeout)
    finally:
        for n, lg in quiet.items():
            lg.setLevel(levels[n])


def sweep(case, params, scheduler=None, workers=None, gpus=0, output="thermoflex-out/sweep", kind="coupled",
          t_end=None, progress=True, overwrite=False, connect_timeout=CONNECT_TIMEOUT):
    """Run the sweep; returns the table (a list of rows, one per point, in product order).

    Before any worker starts: ``t_end`` and every point are validated (:class:`CaseError`), and a
    point whose folder holds results of other settings is refused (:class:`SweepError`) unless
    ``overwrite``; points whose folder holds their own complete run are reused (``skipped``)."""
    from .config.case import load_case
    if kind not in RUN_KINDS:
        raise CaseError("kind", kind, "invalid value", ", ".join(RUN_KINDS))
    t_end = check_t_end(t_end)
    case = load_case(case)
    points = expand(params)
    out = Path(output)
    jobs = plan(case, points, out, kind, t_end, overwrite)
    rows = [None] * len(points)
    for i, (d, _, reuse) in enumerate(jobs):
        if reuse:
            rows[i] = _row(points[i], json.loads((d / "summary.json").read_text()), d, skipped=True)
    todo = [i for i, (_, _, reuse) in enumerate(jobs) if not reuse]
    out.mkdir(parents=True, exist_ok=True)
    if todo:
        _run_points(case, points, jobs, todo, rows, scheduler, workers, gpus, kind, t_end, progress,
                    connect_timeout)
    write_table(rows, out)
    return rows


def _run_points(case, points, jobs, todo, rows, scheduler, workers, gpus, kind, t_end, progress, connect_timeout):
    """Run the points ``todo`` on the cluster, filling their ``rows``."""
    from distributed import Client, LocalCluster, as_completed

    from .config.case import case_to_toml
    cluster = None
    client = connect(scheduler, connect_timeout) if scheduler else None
    warm_kernel_cache(case, kind)
    finished = False
    try:
        if client is None:
            n = int(workers or (gpus if gpus else min(len(todo), os.cpu_count() or 1)))
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0")
            client = Client(cluster)
        if gpus:
            for addr, g in gpu_assignment(client.scheduler_info()["workers"], gpus).items():
                client.run(_set_gpu, g, workers=[addr])
        text = case_to_toml(case)
        # (positional: ``key`` is submit's own keyword)
        futures = {client.submit(run_point, text, points[i], str(jobs[i][0]), kind, t_end, None, jobs[i][1],
                                 pure=False): i for i in todo}
        for k, fut in enumerate(as_completed(futures), 1):
            rows[futures[fut]] = fut.result()
            if progress:
                print(f"\rsweep: {k}/{len(todo)} cases run", end="", flush=True)
        if progress:
            print()
        finished = True
    finally:
        # a normal end gives the workers time to stop; after an error or Ctrl-C they are killed soon
        if client is not None:
            shut_down(client, cluster, CLOSE_TIMEOUT if finished else 3.0)
        elif cluster is not None:
            cluster.close()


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
