"""Iteration counts and times of the multigrid-preconditioned CG on the clamped plate stiffness
(thermoflex_warp/fe/multigrid.py, docs/multigrid.md), against block-Jacobi PCG and SuperLU.

    PYTHONPATH=. python bench/multigrid.py [--device cpu] [--sizes 16x8,32x16,64x32,128x64]
        [--case aluminium-plate] [--load tip|pressure] [--jacobi-max 50000] [--superlu-max N] [--scalar-jacobi-max N] [--options "cycle='W'"] [--json]

The aluminium-plate case (2 m x 1 m x 2 mm, "determinate" in-plane root support; --case for
another bundled case's plate 0) at each mesh; K_ff u = f with f a unit tip line load in w plus a
unit tensile tip load in u (every tip node; --load pressure: a uniform unit pressure),
CG to ||r|| <= 1e-8 ||f|| (r the recursive residual; ``mg_res`` the true one, from the host
K_ff).  ``mg_error``: the relative distance to the SuperLU solution; ``mg_error_refined``: to
SuperLU after one step of iterative refinement (SuperLU's own residual is ``superlu_res``).  Block-Jacobi PCG is skipped for meshes with more than --jacobi-max
free dofs, scalar-Jacobi PCG (the diagonal only) above --scalar-jacobi-max.  Times are wall seconds of one call on this device (the first calls include Warp's
kernel compilation: a 4x2 warm-up solve runs first).
"""
import argparse
import json
import time

import numpy as np
import warp as wp

from thermoflex_warp import load_case
from thermoflex_warp.fe import linalg
from thermoflex_warp.fe import multigrid as mg
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.plate import PlateFE


CASE = "aluminium-plate"
LOAD = "tip"


def fe_of(nx, ny, device):
    case = load_case(CASE).override({"plate.0.mesh": [nx, ny]})
    pl = case.plates[0]
    return PlateFE(PlateMesh.from_plate(pl), pl, case.section_of(0), device, stack=case.stack_of(0))


def measure(nx, ny, device, jacobi_max, options, superlu_max=10 ** 7, scalar_max=0):
    fe = fe_of(nx, ny, device)
    f = np.zeros(fe.n)
    if LOAD == "pressure":                                # uniform unit pressure: int psi_i dA on w dofs
        f[:] = fe.moments[0] * (fe.direction == 2) / fe.areal_mass
    else:
        tip = fe.mesh.root_nodes + fe.mesh.nx
        f[6 * tip], f[6 * tip + 4] = 1.0, 1.0
    f[np.setdiff1d(np.arange(fe.n), fe.free)] = 0.0        # the supports take the load there
    out = dict(mesh=f"{nx}x{ny}", dofs=int(fe.free.size))
    ref = None
    if fe.free.size <= superlu_max:
        t = time.perf_counter()
        Kf, ff = fe.reduce(fe.K), f[fe.free]
        lu = linalg.factorize(Kf, check=False)
        ref = np.zeros(fe.n)
        ref[fe.free] = lu.solve(ff)
        out["superlu_s"] = time.perf_counter() - t
        out["superlu_res"] = float(np.linalg.norm(ff - Kf @ ref[fe.free]) / np.linalg.norm(ff))
        refined = ref.copy()                              # one step of iterative refinement
        refined[fe.free] += lu.solve(ff - Kf @ ref[fe.free])
    t = time.perf_counter()
    M = mg.Multigrid(fe.K, fe.mesh, fe.root_inplane, device, **options)
    wp.synchronize_device(device)
    out["mg_setup_s"] = time.perf_counter() - t
    out["grids"] = "/".join(f"{a}x{b}" for a, b in M.grids)
    b = wp.array(f.reshape(-1, 6), dtype=mg.vec6d, device=device)
    x = wp.zeros_like(b)
    t = time.perf_counter()
    out["mg_its"], _ = mg.pcg(M.levels[0].A, b, x, M)
    wp.synchronize_device(device)
    out["mg_solve_s"] = time.perf_counter() - t
    xh = x.numpy().ravel()
    out["mg_res"] = float(np.linalg.norm(f[fe.free] - fe.reduce(fe.K) @ xh[fe.free]) / np.linalg.norm(f))
    if ref is not None:
        out["mg_error"] = float(np.linalg.norm(xh - ref) / np.linalg.norm(ref))
        out["mg_error_refined"] = float(np.linalg.norm(xh - refined) / np.linalg.norm(refined))
    if fe.free.size <= jacobi_max:
        J = mg.BlockJacobi(fe.K, fe.mesh, fe.root_inplane, device)
        x.zero_()
        t = time.perf_counter()
        out["bj_its"], _ = mg.pcg(J.A, b, x, J, maxiter=200000)
        wp.synchronize_device(device)
        out["bj_solve_s"] = time.perf_counter() - t
    if fe.free.size <= scalar_max:
        J = mg.BlockJacobi(fe.K, fe.mesh, fe.root_inplane, device, scalar=True)
        x.zero_()
        t = time.perf_counter()
        out["sj_its"], _ = mg.pcg(J.A, b, x, J, maxiter=400000)
        wp.synchronize_device(device)
        out["sj_solve_s"] = time.perf_counter() - t
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="16x8,32x16,64x32,128x64")
    ap.add_argument("--jacobi-max", type=int, default=50000)
    ap.add_argument("--options", default="", help="Multigrid keyword arguments, e.g. \"cycle='W'\"")
    ap.add_argument("--superlu-max", type=int, default=10 ** 7, help="skip SuperLU above this many free dofs")
    ap.add_argument("--scalar-jacobi-max", type=int, default=0, help="scalar-Jacobi PCG up to this many free dofs")
    ap.add_argument("--case", default="aluminium-plate", help="bundled case (its plate 0)")
    ap.add_argument("--load", default="tip", choices=["tip", "pressure"])
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    options = eval(f"dict({a.options})")
    global CASE, LOAD
    CASE, LOAD = a.case, a.load
    measure(4, 2, a.device, 0, options)                   # warm-up: kernel compilation
    for size in a.sizes.split(","):
        nx, ny = (int(s) for s in size.split("x"))
        r = measure(nx, ny, a.device, a.jacobi_max, options, a.superlu_max, a.scalar_jacobi_max)
        if a.json:
            print(json.dumps(r), flush=True)
        else:
            print("  ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
