"""Command line: ``thermoflex`` (also ``python -m thermoflex_warp``)."""
import argparse
import sys
import warnings
from pathlib import Path

from .constants import COUPLING_MODELS, DEFAULT_CASE

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


def _add_case_overrides(p):
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted path (list items by index: plate.0.thickness=0.003); "
                        "VALUE is parsed as TOML")


def _add_case_argument(p):
    p.add_argument("case", nargs="?", default=None, help="bundled case name or path to a TOML file")


def _add_kind(group):
    group.add_argument("--thermal-only", action="store_true",
                       help="temperatures only: the structure held rigid, the attitude as the case says "
                            "(step solver.thermal_dt, end solver.thermal_t_end where given)")
    group.add_argument("--mechanical-only", action="store_true",
                       help="the structure and attitude only, thermal loads off (no heating, no temperatures)")


def build_parser():
    ap = argparse.ArgumentParser(prog="thermoflex", description=(
        "Rigid-flexible-thermal coupled dynamics of a satellite with flexible solar-array plates in LEO."))
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser("run", help="run a case (bundled name or TOML path; default: the default bundled case)")
    _add_case_argument(run)
    run.add_argument("--output", "-o", default=None, metavar="DIR",
                     help="output directory (default thermoflex-out/<case name>)")
    run.add_argument("--device", default=None, help="Warp device: cpu | cuda:0 (default: solver.device of the case)")
    run.add_argument("--coupling", choices=COUPLING_MODELS, default=None,
                     help="coupling model (default: coupling.model of the case)")
    run.add_argument("--t-end", type=float, default=None, metavar="S",
                     help="end time [s], in (0, 1e9] (default solver.t_end; solver.thermal_t_end for --thermal-only)")
    _add_case_overrides(run)
    g = run.add_mutually_exclusive_group()
    _add_kind(g)
    run.add_argument("--no-progress", action="store_true", help="no progress line")
    run.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the run in DIR from its last checkpoint (the case is read back from DIR)")
    md = sub.add_parser("modes", help="natural frequencies [Hz]: each plate clamped, and the free-floating satellite")
    _add_case_argument(md)
    md.add_argument("--count", type=int, default=6, help="frequencies per list, 1..1000 (default 6)")
    md.add_argument("--json", action="store_true", help="print one JSON object")
    md.add_argument("--device", default=None, help="Warp device for the element kernels")
    _add_case_overrides(md)
    sb = sub.add_parser("stability", help="linearised thermal-flutter analysis about the steady sunlit state")
    _add_case_argument(sb)
    sb.add_argument("--json", action="store_true", help="print one JSON object")
    sb.add_argument("--device", default=None, help="Warp device for the kernels")
    sb.add_argument("--attitude", default="prescribed", choices=("prescribed", "free", "controlled"),
                    help="the hub in the analysis: held at its initial attitude (default), free (zero "
                         "momentum), or under the case's PD law about its target")
    _add_case_overrides(sb)
    sw = sub.add_parser("sweep", help="a parameter study on Dask (local cluster by default)")
    sw.add_argument("case", help="bundled case name or path to a TOML file")
    sw.add_argument("--param", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="swept key and values (TOML, commas outside brackets); several make their product")
    _add_case_overrides(sw)
    sw.add_argument("--workers", type=int, default=None, help="local workers (default: one per case, up to the cores)")
    sw.add_argument("--gpus", type=int, default=0, help="one worker per GPU, each seeing its own device")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler (tcp:// or tls://)")
    sw.add_argument("--output", "-o", default=None, metavar="DIR", help="default thermoflex-out/<case>-sweep")
    sw.add_argument("--t-end", type=float, default=None, metavar="S",
                    help="end time [s] of every point, in (0, 1e9] (default solver.t_end of each point's case)")
    sw.add_argument("--overwrite", action="store_true",
                    help="recompute the points whose folder holds results made with other settings "
                         "(default: refuse the sweep, naming them)")
    _add_kind(sw.add_mutually_exclusive_group())
    ck = sub.add_parser("check", help="validate a case (and its structural step) and estimate what a run costs "
                                      "(steps, records, dofs, memory) without running it")
    _add_case_argument(ck)
    _add_case_overrides(ck)
    ck.add_argument("--t-end", type=float, default=None, metavar="S", help="end time [s] of the run to estimate")
    _add_kind(ck.add_mutually_exclusive_group())
    bn = sub.add_parser("bench", help="the performance table: assembly (vs scikit-fem), heating kernel, coupled step")
    bn.add_argument("--device", default="cpu", help="Warp device to time: cpu | cuda | cuda:N (default cpu)")
    bn.add_argument("--json", action="store_true", help="print a list of rows as JSON")
    bn.add_argument("--quick", action="store_true", help="small meshes only (under a minute on a CPU)")
    bn.add_argument("--sizes", default=None, help="meshes, e.g. 16x8,64x32 (default: the ladder of the device)")
    bn.add_argument("--modes", type=int, default=20, help="modes per plate of the reduced step (default 20)")
    bn.add_argument("--steps", type=int, default=5, help="timed coupled steps per row (default 5)")
    bn.add_argument("--parts", default=None,
                    help="comma list of assembly,skfem,flux,thermal,full,reduced,multigrid (default: all)")
    bn.add_argument("--output", "-o", default=None, metavar="FILE",
                    help="also write the rows as JSON to FILE after each mesh (kept if the run is killed)")
    bn.add_argument("--full-limit", type=float, default=None, metavar="DOFS",
                    help="largest mesh (structural dofs) for the full-model step (default 2.1e5 on CUDA, 5e4 on CPU) "
                         "and, where given, for the multigrid and modes parts (default 1.1e6 on CUDA)")
    bn.add_argument("--profile", default=None, metavar="DIR",
                    help="also profile the setup, warm-up and timed coupled steps (cProfile: "
                         "DIR/{setup,warmup,step}-<mesh>-<model>.prof and .txt)")
    sub.add_parser("cases", help="list the bundled cases")
    return ap


def _load(case_arg, sets):
    from .config.case import load_case, parse_set
    case = load_case(case_arg or DEFAULT_CASE)
    if sets:
        case = case.override(dict(parse_set(s) for s in sets))
    return case


def cmd_run(args):
    from .io.lock import check_output_dir, output_lock
    from .simulation import Simulation
    if args.resume:
        return cmd_resume(args)
    case = _load(args.case, args.sets)
    thermal_only = args.thermal_only
    out = Path(args.output) if args.output else Path("thermoflex-out") / case.name
    check_output_dir(out, "--output")           # a bad folder is refused before anything is built
    with output_lock(out, "--output"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sim = Simulation(case, device=args.device, coupling=args.coupling, thermal_only=thermal_only,
                             mechanical_only=args.mechanical_only)
        for w in caught:
            print(f"thermoflex: warning: {w.message}", file=sys.stderr)
        return _run_and_save(sim, case, out, args)


def cmd_resume(args):
    from .errors import CaseError
    from .io.lock import output_lock
    from .simulation import Simulation
    if args.case or args.sets or args.thermal_only or args.mechanical_only or args.coupling:
        raise CaseError("--resume", args.resume, "no CASE, --set, --coupling or run kind: the case is read back from DIR")
    out = Path(args.resume)
    if not out.is_dir():
        raise CaseError("--resume", args.resume, "not a folder", "the output folder of an earlier run")
    with output_lock(out, "--resume"):
        sim = Simulation.resume(out, device=args.device)
        if sim.complete and (args.t_end is None or args.t_end <= sim.t_end):
            print(f"thermoflex: {out} holds a completed run of {sim.case.name} ({sim.kind}) to t = {sim.t_end:.6g} s: "
                  f"nothing to do (give --t-end S > {sim.t_end:.6g} to extend it)", file=sys.stderr)
            return 0
        if sim.complete and sim.state.step == 0:
            raise CaseError("--t-end", args.t_end, f"{out} holds a completed run that kept no final state "
                            "([output] checkpoint_every = 0), so it cannot be extended",
                            detail=f"{out} holds a completed run that kept no final state ([output] "
                            "checkpoint_every = 0), so it cannot be extended; run it again with the new --t-end "
                            "without --resume")
        print(f"thermoflex: resuming {sim.case.name} ({sim.kind}) at t = {sim.t:.6g} s, step {sim.state.step}",
              file=sys.stderr)
        return _run_and_save(sim, sim.case, out, args)


def _run_and_save(sim, case, out, args):
    from .errors import ConvergenceError
    keep_state = int(case.output.checkpoint_every) > 0     # the final state, so that --t-end can extend the run
    try:
        res = sim.run(t_end=args.t_end, progress=not args.no_progress, checkpoint_dir=out)
    except ConvergenceError as exc:
        partial = getattr(exc, "results", None)
        if partial is not None and partial["time"].size:
            partial.save(out)
            print(f"thermoflex: run stopped: {exc}\n  kept what was recorded up to t = {partial['time'][-1]:.6g} s "
                  f"in {out}", file=sys.stderr)
        else:
            print(f"thermoflex: run stopped: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    res.save(out, state=sim.state if keep_state else None)
    pk = res.peaks()
    print(f"{case.name} ({_run_label(res.meta)}): {res.meta['steps']} steps to t = {res.meta['t_end_s']:.1f} s on {res.meta['device']} "
          f"in {res.meta['wall_time_s']:.1f} s (Newton iterations: {res.meta['newton_iterations_total']})")
    for k, v in pk.items():
        print(f"  {k}: {v:.6g}")
    wrote = [out / "results.npz", out / "summary.json", out / "summary.png"]
    if case.output.fields and (out / "fields.xdmf").exists():
        wrote.append(out / "fields.xdmf")
    print("  wrote " + ", ".join(str(p) for p in wrote))
    return 0


def _run_label(meta):
    """The run kind and, where the heating takes part, the coupling model the run used."""
    kind = meta["run_kind"]
    return kind if kind == "mechanical-only" else f"{kind}, coupling model {meta.get('coupling')}"


def cmd_modes(args):
    import json
    from .analysis.modes import modes
    from .analysis.modes import MAX_COUNT
    if not 1 <= args.count <= MAX_COUNT:
        print(f"thermoflex: --count = {args.count}: allowed 1..{MAX_COUNT}", file=sys.stderr)
        return EXIT_BAD_INPUT
    case = _load(args.case, args.sets)
    out = modes(case, args.count, device=args.device)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{case.name}: natural frequencies [Hz]")
    for i, f in enumerate(out["plate_clamped_hz"]):
        print(f"  plate {i} clamped at its root: " + ", ".join(f"{x:.4g}" for x in f))
    print("  free-floating satellite:      " + ", ".join(f"{x:.4g}" for x in out["free_floating_hz"]))
    return 0


def cmd_stability(args):
    import json
    from .analysis.stability import stability
    case = _load(args.case, args.sets)
    out = stability(case, device=args.device, attitude=args.attitude)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{case.name}: {'stable' if out['stable'] else 'UNSTABLE (thermal flutter)'} (hub {out['attitude']}"
          + (f", {out['rigid_zero_eigenvalues']} rigid zero eigenvalues apart)" if out['rigid_zero_eigenvalues'] else ")"))
    print(f"  largest growth rate {out['max_growth_rate']:.4g} 1/s at {out['frequency_hz']:.4g} Hz")
    print(f"  critical Rayleigh stiffness damping b_K = {out['critical_rayleigh_stiffness']:.4g} s "
          f"(case: {case.damping.rayleigh_stiffness:.4g} s)")
    print(f"  single mode: K = {out['single_mode_gain']:.4g}, tau = {out['thermal_time_constant']:.4g} s, "
          f"omega tau = {out['omega_tau']:.3g}, growth {out['single_mode_growth_rate']:.4g} 1/s")
    return 0


def cmd_sweep(args):
    from .config.case import parse_param
    from .errors import CaseError
    from .sweeps import SweepError, check_t_end, sweep
    if not args.param:
        raise CaseError("--param", None, "at least one --param KEY=V1,V2,...")
    if args.workers is not None and args.workers < 1:
        raise CaseError("--workers", args.workers, ">= 1")
    if args.gpus < 0:
        raise CaseError("--gpus", args.gpus, ">= 0")
    t_end = check_t_end(args.t_end)
    case = _load(args.case, args.sets)
    params = dict(parse_param(p) for p in args.param)
    kind = "thermal-only" if args.thermal_only else ("mechanical-only" if args.mechanical_only else "coupled")
    out = Path(args.output) if args.output else Path("thermoflex-out") / f"{case.name}-sweep"
    try:   # sweep() validates every point and refuses stale results before any worker starts
        rows = sweep(case, params, scheduler=args.scheduler, workers=args.workers, gpus=args.gpus, output=out,
                     kind=kind, t_end=t_end, progress=sys.stderr.isatty(), overwrite=args.overwrite)
    except SweepError as exc:
        print(f"thermoflex: sweep refused: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{case.name}: {len(rows)} cases ({sum(r['skipped'] for r in rows)} already done) -> "
          f"{out / 'sweep.csv'}, {out / 'sweep.json'}, {out / 'sweep.png'}")
    return 0


def cmd_check(args):
    from .config.budget import check_budget, check_end_time, default_t_end, estimate
    from .config.case import check_time_step, time_step_limit
    case = _load(args.case, args.sets)
    kind = _kind(args)
    t_end = check_end_time(default_t_end(case, kind) if args.t_end is None else args.t_end, 0.0, kind)
    if kind == "thermal-only":
        step = f"dt = {case.solver.thermal_dt or case.solver.dt} s"
    else:
        check_time_step(case)
        limit, _ = time_step_limit(case)
        step = f"dt = {case.solver.dt} s <= {limit:.4g} s"
    budget = check_budget(estimate(case, kind, t_end))
    wings = f" in {len(case.wings)} [[wing]](s)" if case.wings else ""
    print(f"{case.name}: valid ({len(case.plates)} plate(s){wings}, {step}, t_end = {t_end:g} s)")
    print(f"  estimate: {budget.summary()}")
    return 0


def _kind(args):
    return "thermal-only" if args.thermal_only else ("mechanical-only" if args.mechanical_only else "coupled")


def cmd_bench(args):
    from .bench import bench, main_json, print_table
    sizes = None
    if args.sizes:
        try:
            sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
        except ValueError:
            print(f"thermoflex: --sizes = {args.sizes!r}: allowed e.g. 16x8,64x32", file=sys.stderr)
            return EXIT_BAD_INPUT
    from .bench import PARTS
    parts = PARTS if not args.parts else tuple(p.strip() for p in args.parts.split(","))
    bad = [p for p in parts if p not in PARTS]
    if bad or args.modes < 1 or args.steps < 1:
        what = (f"--parts = {args.parts!r}: allowed {', '.join(PARTS)}" if bad else
                f"--modes = {args.modes}, --steps = {args.steps}: allowed >= 1")
        print(f"thermoflex: {what}", file=sys.stderr)
        return EXIT_BAD_INPUT
    rows = bench(args.device, quick=args.quick, sizes=sizes, modes=args.modes, steps=args.steps, parts=parts,
                 full_limit=args.full_limit, output=args.output, profile=args.profile)
    if args.json:
        print(main_json(rows))
    else:
        print_table(rows)
    return 0


def cmd_cases(args):
    from .config.case import list_cases
    for name, desc in list_cases():
        mark = " (default)" if name == DEFAULT_CASE else ""
        print(f"{name}{mark}: {desc}")
    return 0


def main(argv=None):
    from .errors import CaseError
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command is None:
        ap.print_help()
        return EXIT_BAD_INPUT
    commands = {"run": cmd_run, "cases": cmd_cases, "modes": cmd_modes, "stability": cmd_stability,
                "sweep": cmd_sweep, "check": cmd_check, "bench": cmd_bench}
    from .host_memory import keep_freed_memory
    keep_freed_memory()          # fine meshes: the large host temporaries reuse freed memory (host_memory.py)
    try:
        return commands[args.command](args)
    except CaseError as exc:
        print(f"thermoflex: invalid case: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:  # e.g. an unavailable device
        if "device" in str(exc):
            print(f"thermoflex: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        raise
    except KeyboardInterrupt:
        print("\nthermoflex: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
