"""Where a membrane MG-PCG iteration's time goes (fe/multigrid_membrane.py against the 6 x 6 layout
it replaced; docs/multigrid.md, "The membrane solves").

    PYTHONPATH=. python bench/membrane_cycle.py [--device cuda:0] [--size 580x290] [--coarsest 20,200,600]

For the aluminium plate at one mesh: the grids, and median wall seconds (the device synchronised) of
one fine-level operator product, one V-cycle (a CUDA graph on CUDA), one inner product read to the
host, and a whole MG-PCG solve of a tip load to 1e-12 with its iteration count; for the 2 x 2
membrane multigrid at each coarsest size and for the 6 x 6 blockdiag(I, K_mm) hierarchy.  JSON on
stdout.
"""
import argparse
import copy
import json

import numpy as np
import warp as wp
import warp.sparse as wps

from thermoflex_warp import load_case
from thermoflex_warp.bench import _median_time
from thermoflex_warp.fe import multigrid as mg
from thermoflex_warp.fe.device_matrices import ODD, PlateOperators
from thermoflex_warp.fe.mesh import PlateMesh
from thermoflex_warp.fe.multigrid_membrane import MembraneMultigrid, membrane_operator
from thermoflex_warp.fe.plate import PlateFE


def _time(fn, device, repeat=20):
    """The median of ``repeat`` synchronised calls (thermoflex bench's timer) after one untimed call."""
    fn()
    wp.synchronize_device(device)
    return _median_time(fn, device, repeat)


def measure(M, A, b, device):
    x, z = wp.zeros_like(b), wp.zeros_like(b)
    row = {"grids": M.grids, "nd": M.nd,
           "mv_s": _time(lambda: wps.bsr_mv(A, b, z, alpha=1.0, beta=0.0), device),
           "cycle_s": _time(lambda: M.apply(b, z), device),
           "dot_s": _time(lambda: float(wp.utils.array_inner(b, b)), device)}
    def solve():
        x.zero_()
        row["iterations"] = mg.pcg(A, b, x, M, 1e-12, 1000)[0]
    row["pcg_s"] = _time(solve, device, repeat=5)
    row["per_iteration_s"] = row["pcg_s"] / max(row["iterations"], 1)
    return row


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--device", default="cpu")
    p.add_argument("--size", default="64x32")
    p.add_argument("--coarsest", default="20,200,600")
    a = p.parse_args(argv)
    nx, ny = (int(v) for v in a.size.split("x"))
    wp.init()
    case = load_case("aluminium-plate").override({"plate.0.mesh": [nx, ny]})
    pl = case.plates[0]
    rows = []
    with wp.ScopedDevice(a.device):
        fe = PlateFE(PlateMesh.from_plate(pl), pl, case.section_of(0), a.device, stack=case.stack_of(0))
        held = mg.fixed_mask(fe.mesh, fe.root_inplane)
        held[:, :4] = True
        K6 = PlateOperators(fe, held).combine(np.zeros((6, 6)), 1.0)
        A2 = membrane_operator(K6)
        n = fe.mesh.n_nodes
        tip = fe.mesh.root_nodes + fe.mesh.nx
        f = np.zeros((n, 6))
        f[tip, 4], f[tip, 5] = 1.0, 0.5
        b2 = wp.array(np.ascontiguousarray(f[:, 4:6]), dtype=mg.VEC[2])
        b6 = wp.array(f, dtype=mg.VEC[6])
        for c in (int(v) for v in a.coarsest.split(",")):
            M = MembraneMultigrid(None, fe.mesh, fe.root_inplane, a.device, coarsest_nodes=c, odd=ODD).set_operator(A2)
            rows.append(dict(measure(M, A2, b2, a.device), coarsest_nodes=c))
        M6 = copy.copy(mg.plate_hierarchy(fe, 20, ODD)).set_operator(K6)
        rows.append(dict(measure(M6, K6, b6, a.device), coarsest_nodes=20))
    print(json.dumps({"mesh": a.size, "device": a.device, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
