"""``thermoflex bench``: the performance table of DESIGN.md section 6 (measured, never asserted).

Per plate mesh of a ladder: nodes and dofs; the Warp assembly of the constant operators
(structural K and mass, thermal capacity and conduction: element kernels + gather into CSR;
the sparsity pattern is built once and not timed) and the same matrices assembled by
scikit-fem on the same mesh and elements (ElementQuadBFS bending and mass, bilinear conduction,
capacity and plane-stress membrane), checked equal and timed in the same process; the heating
kernel's time and achieved bandwidth (the bytes it must move) beside the device's copy
bandwidth; a coupled step (full model, and the reduced structure with 20 modes) split into
heating, assembly, solve and the rest, with its setup time; thermal-only steps with the direct
and the Krylov solve side by side; the full model's coupled step with the structure's
multigrid-preconditioned Krylov solves (``--parts multigrid``: grids, mean iterations per
structural solve, seconds in those solves); the plate's lowest clamped modes by the direct
solver and by the multigrid LOBPCG (``--parts modes``: seconds, outer iterations); the exponent of step cost against dofs (least squares);
peak host and GPU memory.
"""
import json
import resource
import time

import numpy as np
import warp as wp

from . import timing
from .environment.heating import PlateHeating
from .fe.mesh import PlateMesh
from .fe.plate import PlateFE
from .fe.thermal import PlateThermal
from .laminate import Section
from .warp_setup import resolve_device

QUICK = [(8, 4), (16, 8), (32, 16)]
CPU_LADDER = [(8, 4), (16, 8), (32, 16), (64, 32), (128, 64)]
GPU_LADDER = [(16, 8), (32, 16), (64, 32), (128, 64), (256, 128), (580, 290)]


def _median_time(fn, device, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def _copy_gbps(device):
    if not device.startswith("cuda"):
        return None
    a = wp.zeros(2 ** 25, dtype=wp.float64, device=device)
    b = wp.zeros_like(a)
    t = _median_time(lambda: wp.copy(b, a), device, 10)
    return 2 * a.size * 8 / t / 1e9


def skfem_assembly(mesh: PlateMesh, h, mat):
    """The same constant matrices by scikit-fem, permuted to our numbering; (seconds, dict)."""
    from skfem import Basis, BilinearForm, ElementQuad1, ElementQuadBFS, ElementVector, MeshQuad
    from skfem.helpers import dd, ddot, dot, grad, sym_grad, trace
    E, nu, rho, k = mat.youngs_modulus, mat.poisson_ratio, mat.density, mat.conductivity
    D = E * h ** 3 / (12 * (1 - nu ** 2))
    lam, mu = E * h * nu / (1 - nu ** 2), E * h / (2 * (1 + nu))
    m = MeshQuad.init_tensor(np.linspace(0, mesh.length, mesh.nx + 1),
                             np.linspace(-0.5 * mesh.width, 0.5 * mesh.width, mesh.ny + 1))

    @BilinearForm
    def bending(u, v, w):
        return D * ((1 - nu) * ddot(dd(u), dd(v)) + nu * trace(dd(u)) * trace(dd(v)))

    @BilinearForm
    def mass(u, v, w):
        return rho * h * u * v

    @BilinearForm
    def conduction(u, v, w):
        return k * h * dot(grad(u), grad(v))

    @BilinearForm
    def membrane(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return 2 * mu * ddot(eu, ev) + lam * trace(eu) * trace(ev)

    t0 = time.perf_counter()
    bb = Basis(m, ElementQuadBFS())
    b1 = Basis(m, ElementQuad1())
    bv = Basis(m, ElementVector(ElementQuad1()))
    t_basis = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = {"bending": bending.assemble(bb), "bfs_mass": mass.assemble(bb), "conduction": conduction.assemble(b1),
           "membrane": membrane.assemble(bv)}
    t_asm = time.perf_counter() - t0
    key = {(round(x, 9), round(y, 9)): i for i, (x, y) in enumerate(mesh.nodes)}
    perm = np.array([key[(round(x, 9), round(y, 9))] for x, y in m.p.T])
    return t_asm, t_basis, out, perm, (bb, b1, bv)


def _compare(fe, th, sk):
    """Relative difference (max entry / max entry) of each matrix against scikit-fem's, same dofs.

    The bilinear ones agree to round-off; scikit-fem's ElementQuadBFS is an ElementGlobal (its
    basis from a monomial Vandermonde in physical coordinates), whose conditioning worsens as
    elements shrink away from the origin: its BFS bending and mass drift from the analytic
    Hermite values as the mesh is refined (figures per mesh: docs/performance-log.md, 'Numerics
    behind the figures')."""
    _, _, mats, perm, (bb, b1, bv) = sk
    K, Ms, C = fe.K.tocsr(), fe.Ms.tocsr(), th.K.tocsr()
    Pb = np.zeros(bb.N, dtype=int)
    for d in range(4):
        Pb[bb.nodal_dofs[d]] = 6 * perm + d
    Pv = np.zeros(bv.N, dtype=int)
    for d in range(2):
        Pv[bv.nodal_dofs[d]] = 6 * perm + 4 + d
    pairs = {"bending": (K[Pb][:, Pb], mats["bending"]), "bfs_mass": (Ms[Pb][:, Pb], mats["bfs_mass"]),
             "conduction": (C[2 * perm][:, 2 * perm], mats["conduction"]), "membrane": (K[Pv][:, Pv], mats["membrane"])}
    return {k: float(abs(a - b).max() / abs(b).max()) for k, (a, b) in pairs.items()}


def _case(nx, ny, modes, linear_solver):
    from .config.case import load_case
    from .constants import DEFAULT_CASE
    return load_case(DEFAULT_CASE).override({"plate.0.mesh": [nx, ny], "structure.modes": modes,
                                                  "attitude.angular_velocity": [0.0, 0.02, 0.01],
                                                  "solver.linear_solver": linear_solver})


def _split(total, steps):
    t = {k: v / steps for k, v in timing.TIMERS.items()}
    rest = total - sum(t.get(k, 0.0) for k in ("heating", "assembly", "solve"))
    return {"step_s": total, "heating_s": t.get("heating", 0.0), "assembly_step_s": t.get("assembly", 0.0),
            "solve_s": t.get("solve", 0.0), "rest_s": rest}


def _step_timing(nx, ny, device, modes, steps, linear_solver, profile=None):
    """A coupled step (after one warm-up step: factorisations, kernel loads), split by the timers.
    With ``profile`` (a directory), the setup, the warm-up step and the timed steps run under
    cProfile, written there as ``setup-``, ``warmup-`` and ``step-<nx>x<ny>-<full|reduced>.prof``,
    each with the 30 largest own times in a ``.txt`` (written as each phase ends)."""
    from .simulation import Simulation
    case = _case(nx, ny, modes, linear_solver)
    kind = "reduced" if modes else "full"
    label = f"{nx}x{ny} {kind}"
    t0 = time.perf_counter()
    prof = _profiler(profile)
    timing.enable(device)             # the setup's own timers (setup_modes, setup_prestress, setup_projections)
    sim = Simulation(case, device=device)
    sim.state                         # the initial state (equilibrium, accelerations) is part of the setup
    setup = time.perf_counter() - t0
    setup_split = {f"{k}_s": v for k, v in timing.TIMERS.items() if k.startswith("setup_")}
    timing.disable()
    _stage(f"{label}: setup {setup:.1f} s")
    _write_profile(prof, profile, f"setup-{nx}x{ny}-{kind}")
    prof = _profiler(profile)
    t0 = time.perf_counter()
    sim.step()
    _stage(f"{label}: warm-up step {time.perf_counter() - t0:.1f} s")
    _write_profile(prof, profile, f"warmup-{nx}x{ny}-{kind}")
    timing.enable(device)
    prof = _profiler(profile)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    out = _split((time.perf_counter() - t0) / steps, steps)
    timing.disable()
    _write_profile(prof, profile, f"step-{nx}x{ny}-{kind}")
    out["setup_s"] = setup
    out.update(setup_split)
    if profile is not None:
        out["profiled"] = True        # setup_s and step_s then include cProfile's overhead
    out["passes"] = sim.solver.passes
    if linear_solver == "krylov":
        out["cg_iterations"] = sim.solver.thermal.last_cg_iterations
    return out


def _multigrid_timing(nx, ny, device, steps):
    """The full model's coupled step with the structure's multigrid-Krylov solves (``linear_solver =
    "krylov"``, solvers/structural_krylov.py), after a warm-up step: the grids of the hierarchy, the
    mean preconditioned iterations per structural solve of the timed steps (PCG / GMRES), the
    solves per step, and the seconds per step in those solves, in operator setups and in the whole
    step."""
    from .simulation import Simulation
    sim = Simulation(_case(nx, ny, 0, "krylov"), device=device)
    sim.state
    stepper = sim.solver.stepper
    kr = stepper.krylov
    if kr is None:
        return {"mg_levels": None, "mg_fallback": stepper.krylov_reason}
    sim.step()
    kr.reset_log()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    total = (time.perf_counter() - t0) / steps
    its = [k[2] for k in kr.log]
    return {"mg_levels": kr.levels, "mg_iterations": float(np.mean(its)) if its else 0.0,
            "mg_max_iterations": max(its, default=0), "mg_solves": len(its) / steps,
            "mg_solve_s": kr.solve_s / steps, "mg_setup_s": kr.setup_s / steps, "mg_step_s": total}


def _modes_timing(mesh, plate, mat, device, count):
    """The plate's ``count`` lowest clamped modes by the direct solver (SuperLU shift-invert Lanczos)
    and by the multigrid LOBPCG (fe/eigen.py): seconds of each (one call, operators assembled
    before), LOBPCG's outer iterations (bending + membrane blocks) and operator applications, and
    the largest relative difference of the eigenvalues."""
    fe = PlateFE(mesh, plate, Section.coerce(mat, plate.thickness), device=device)
    t0 = time.perf_counter()
    f0, _ = fe.clamped_modes(count)
    t1 = time.perf_counter()
    f1, _ = fe.clamped_modes(count, solver="krylov")
    t2 = time.perf_counter()
    out = {"modes_direct_s": t1 - t0, "modes_fallback": fe.modes_fallback}
    if fe.modes_fallback is None:
        info = fe.modes_info
        out.update({"modes_lobpcg_s": t2 - t1, "modes_iterations": info["iterations"],
                    "modes_block_iterations": {k: v["iterations"] for k, v in info["blocks"].items()},
                    "modes_cycles": info["applications"]["T"], "modes_levels": info["levels"],
                    "modes_max_rel_diff": float(np.max(np.abs(f1 ** 2 / f0 ** 2 - 1.0)))})
    return out


def _stage(text):
    """One line on stderr per finished stage of a long row, so that a run killed at a time limit
    still says how far it got (the JSON rows are written per mesh)."""
    import sys
    print(f"[bench] {text}", file=sys.stderr, flush=True)


def _profiler(directory):
    """A running cProfile.Profile where ``directory`` is given (None otherwise)."""
    if directory is None:
        return None
    import cProfile
    prof = cProfile.Profile()
    prof.enable()
    return prof


def _write_profile(prof, directory, name):
    """Stop ``prof`` and write it to ``directory``/``name``.prof and .txt (the 30 largest own times,
    then the 40 largest cumulative ones); nothing if prof is None."""
    import io
    import pstats
    from pathlib import Path
    if prof is None:
        return
    prof.disable()
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    prof.dump_stats(str(d / f"{name}.prof"))
    text = io.StringIO()
    pstats.Stats(prof, stream=text).sort_stats("tottime").print_stats(30)
    pstats.Stats(prof, stream=text).sort_stats("cumulative").print_stats(40)
    (d / f"{name}.txt").write_text(text.getvalue())


def _graph_time(fn, device, batch):
    """Seconds per call of ``fn`` (Warp launches only) with ``batch`` calls captured in one CUDA
    graph and replayed: no Python launch cost, the kernels back to back."""
    with wp.ScopedCapture(device) as cap:
        for _ in range(batch):
            fn()
    return _median_time(lambda: wp.capture_launch(cap.graph), device, 5) / batch


def _flux_timing(mesh, plate, env, envi, device, batch=20):
    """The heating kernel on one mesh: one launch (``flux_s``), ``batch`` launches back to back with
    one synchronisation (the launch latency overlaps the kernels), and on CUDA the same launches
    as one graph beside a graph of copies moving the kernel's byte count (what a kernel of this
    size can reach on this device).  Bandwidths from the bytes the kernel must move: connectivity
    and slope field read, six fluxes per quadrature point written."""
    heat = PlateHeating(mesh, plate, env, device)
    slopes = wp.array(np.random.default_rng(0).normal(0, 1e-3, (mesh.n_nodes, 4)), dtype=wp.float64)
    prm = heat.params(envi, np.eye(3), True)
    nq = mesh.quadrature[0].shape[0]
    nbytes = mesh.n_elements * (4 * 4 + nq * 6 * 8) + mesh.n_nodes * 4 * 8
    row = {"flux_s": _median_time(lambda: heat.element_fluxes(prm, slopes), device, 10)}
    row["flux_batch_s"] = _median_time(
        lambda: [heat.element_fluxes(prm, slopes) for _ in range(batch)], device, 5) / batch
    if device.startswith("cuda"):
        row["flux_graph_s"] = _graph_time(lambda: heat.element_fluxes(prm, slopes), device, batch)
        src = wp.zeros(nbytes // 16, dtype=wp.float64, device=device)      # half read, half written
        dst = wp.zeros_like(src)
        row["copy_same_bytes_gbps"] = 2 * src.size * 8 / _graph_time(lambda: wp.copy(dst, src), device, batch) / 1e9
    for k in ("flux", "flux_batch", "flux_graph"):
        if f"{k}_s" in row:
            row[f"{k}_gbps"] = nbytes / row[f"{k}_s"] / 1e9
    return row


def _thermal_step_timing(nx, ny, device, steps, linear_solver):
    """Thermal-only steps at the structural dt (the heating and the T0/T1 Newton), for the
    Krylov-against-direct comparison on the same mesh and device."""
    from dataclasses import replace

    from .simulation import Simulation
    case = _case(nx, ny, 0, linear_solver).override({"solver.thermal_dt": 0.05})
    sim = Simulation(case, device=device, thermal_only=True)
    sim.state = replace(sim.state, t=30.0)        # in sunlight, past the eclipse exit
    sim.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return (time.perf_counter() - t0) / steps


PARTS = ("assembly", "skfem", "flux", "thermal", "full", "reduced", "multigrid", "modes")


def fit_exponent(rows, key, lo=1e4, hi=1.1e6):
    """Least-squares slope of log(row[key]) against log(dofs) over lo <= dofs <= hi (None below 2 rows)."""
    pts = [(r["dofs"], r[key]) for r in rows if r.get(key) and lo <= r["dofs"] <= hi]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def bench(device="cpu", quick=False, sizes=None, step_limit=None, skfem_limit=None, steps=5, modes=20,
          parts=PARTS, full_limit=None, output=None, profile=None):
    """The table's rows (one per mesh).  ``parts`` picks the measurements (PARTS); the full-model
    coupled step runs up to ``full_limit`` structural dofs (the multigrid and modes parts too where
    it is given; else to 1.1e6 on CUDA), the reduced one (``modes`` per plate) and
    the thermal steps up to ``step_limit``; scikit-fem up to ``skfem_limit``.  With ``output`` (a
    path) the rows so far are written there as JSON after each mesh (atomically), so a run that is
    killed keeps what it measured; with ``profile`` (a directory) the timed coupled steps are
    profiled there (cProfile), each with its setup and warm-up step."""
    device = resolve_device(device)
    cuda = device.startswith("cuda")
    ladder = sizes or (QUICK if quick else (GPU_LADDER if cuda else CPU_LADDER))
    step_limit = step_limit or (2e4 if quick else (1.1e6 if cuda else 5e4))
    # the multigrid and modes parts run the device solvers whose point is the largest mesh: on CUDA up
    # to 1.1e6 dofs unless --full-limit is given (the direct full-model step stops at 2.1e5)
    mg_limit = full_limit or (2e4 if quick else (1.1e6 if cuda else 5e4))
    full_limit = full_limit or (2e4 if quick else (2.1e5 if cuda else 5e4))
    skfem_limit = skfem_limit or (2e4 if quick else 1.1e6)
    solver = "krylov" if cuda else "direct"
    from types import SimpleNamespace as NS
    mat = NS(density=2700.0, youngs_modulus=68.9e9, poisson_ratio=0.33, expansion=23.6e-6, conductivity=167.0,
             conductivity_z=167.0, specific_heat=896.0, reference_temperature=293.15)
    plate = NS(thickness=0.002, top_absorptivity=0.92, bottom_absorptivity=0.3, top_emissivity=0.85,
               bottom_emissivity=0.8, electrical_efficiency=0.28, cell_face="top", root_conductance=0.0,
               root_inplane="sliding")
    env = NS(fluxes=("solar", "albedo", "earth_ir"), solar_flux=1361.0, albedo=0.3, earth_ir=237.0)
    envi = NS(sun=np.array([0.6, 0.0, 0.8]), r_hat=np.array([0.0, 0.0, 1.0]), f_sun=1.0, albedo_factor=0.8, H=1.078)
    copy = _copy_gbps(device)
    rows = []
    with wp.ScopedDevice(device):
        for nx, ny in ladder:
            mesh = PlateMesh(2.0, 1.0, nx, ny)
            row = {"mesh": f"{nx}x{ny}", "nodes": mesh.n_nodes, "dofs": mesh.n_structural_dofs,
                   "thermal_dofs": mesh.n_thermal_dofs, "device": device, "linear_solver": solver, "modes": modes}
            for k in ("assemble_s", "assemble_skfem_s", "skfem_basis_s", "skfem_max_rel_diff", "flux_s", "flux_gbps",
                      "step_s", "solve_s", "step_s_reduced"):
                row[k] = None
            if "assembly" in parts or "skfem" in parts:
                sec = Section.coerce(mat, plate.thickness)
                fe = PlateFE(mesh, plate, sec, device=device)
                th = PlateThermal(mesh, plate, sec, 293.15, device)
                row["assemble_s"] = _median_time(lambda: (fe.assemble_constant(), th.assemble_constant()), device, 3)
                # the same operators as device BSR matrices, nothing copied to the host (what a device run
                # needs; issue 18 item 4): the layouts are built once, outside the timing, as the patterns are
                fe.pattern.block_gather(6), th.pattern.block_gather(th.nf)
                row["assemble_device_s"] = _median_time(
                    lambda: (fe.assemble_constant_device(), th.assemble_constant_device()), device, 3)
                if "skfem" in parts and row["dofs"] <= skfem_limit:
                    try:
                        sk = skfem_assembly(mesh, plate.thickness, mat)
                        row["assemble_skfem_s"], row["skfem_basis_s"] = sk[0], sk[1]
                        diff = _compare(fe, th, sk)
                        row["skfem_rel_diff"] = diff
                        row["skfem_max_rel_diff"] = max(diff.values())
                        del sk
                    except ImportError:
                        pass
                    except np.linalg.LinAlgError as err:
                        # scikit-fem's ElementQuadBFS (an ElementGlobal element) inverts a per-element dof
                        # matrix whose conditioning worsens away from the origin: at 580x290 it is singular
                        row["skfem_error"] = f"scikit-fem's BFS basis: {err}"
                del fe, th
            if "flux" in parts:
                row.update(_flux_timing(mesh, plate, env, envi, device))
                row["copy_gbps"] = copy
            if "thermal" in parts and row["dofs"] <= step_limit:
                for ls in ("direct", "krylov"):
                    row[f"thermal_step_{ls}_s"] = _thermal_step_timing(nx, ny, device, steps, ls)
            if "full" in parts and row["dofs"] <= full_limit:
                row.update(_step_timing(nx, ny, device, 0, steps, solver, profile))
            if "reduced" in parts and row["dofs"] <= step_limit:
                st = _step_timing(nx, ny, device, modes, steps, solver, profile)
                row.update({f"{k}_reduced": v for k, v in st.items()})
            if "multigrid" in parts and row["dofs"] <= mg_limit:
                row.update(_multigrid_timing(nx, ny, device, steps))
            if "modes" in parts and row["dofs"] <= mg_limit:
                row.update(_modes_timing(mesh, plate, mat, device, modes))
            row["peak_mem_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            row["peak_gpu_mem_mb"] = (wp.get_mempool_used_mem_high(device) / 2 ** 20
                                      if cuda and wp.is_mempool_enabled(device) else None)
            rows.append(row)
            if output is not None:
                from pathlib import Path
                from .io.atomic import atomic_write_bytes
                atomic_write_bytes(Path(output), main_json(rows).encode())
    return rows


def print_table(rows, stream=None):
    import sys
    out = stream or sys.stdout
    cols = [("mesh", "{:>9}"), ("nodes", "{:>8}"), ("dofs", "{:>8}"), ("assemble_s", "{:>10.4f}"),
            ("assemble_device_s", "{:>10.4f}"),
            ("assemble_skfem_s", "{:>10.4f}"), ("flux_s", "{:>9.2e}"), ("flux_gbps", "{:>7.1f}"),
            ("step_s", "{:>8.4f}"), ("solve_s", "{:>8.4f}"), ("step_s_reduced", "{:>8.4f}"),
            ("setup_s_reduced", "{:>8.2f}"), ("setup_modes_s_reduced", "{:>8.2f}"),
            ("setup_prestress_s_reduced", "{:>8.2f}"), ("thermal_step_direct_s", "{:>8.4f}"), ("thermal_step_krylov_s", "{:>8.4f}"), ("mg_levels", "{:>3d}"),
            ("mg_iterations", "{:>6.1f}"), ("mg_solve_s", "{:>8.4f}"), ("modes_direct_s", "{:>8.3f}"),
            ("modes_lobpcg_s", "{:>8.3f}"), ("modes_iterations", "{:>4d}"), ("peak_mem_mb", "{:>8.0f}")]
    cells = [[("-" if r.get(c) is None else f.format(r[c]).strip()) for c, f in cols] for r in rows]
    width = [max([len(c)] + [len(row[i]) for row in cells]) for i, (c, _) in enumerate(cols)]
    print(" ".join(f"{c:>{w}}" for (c, _), w in zip(cols, width)), file=out)
    for row in cells:
        print(" ".join(f"{v:>{w}}" for v, w in zip(row, width)), file=out)
    if rows and rows[0].get("copy_gbps"):
        print(f"device copy bandwidth {rows[0]['copy_gbps']:.0f} GB/s (read + write)", file=out)
    for key in ("step_s", "step_s_reduced", "thermal_step_krylov_s"):
        e = fit_exponent(rows, key)
        if e is not None:
            print(f"{key} ~ dofs^{e:.2f} (least squares over 1e4..1.1e6 dofs)", file=out)


def main_json(rows):
    return json.dumps(rows, indent=1)
