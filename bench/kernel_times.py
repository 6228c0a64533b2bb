"""Device time of a coupled step by kernel, copy and graph (Warp's CUDA activity timing), against
the step's wall time: where the card is busy and how much of the step is host time.

    PYTHONPATH=. python bench/kernel_times.py [--device cuda:0] [--size 580x290] [--modes 0|20]
        [--steps 3] [--top 25]

The bench case (`thermoflex bench`'s: the default case at the mesh, hub rate (0, 0.02, 0.01) rad/s,
`linear_solver = "krylov"`); setup and one warm-up step untimed, then ``--steps`` steps with
``wp.timing_begin`` (CUDA events around every launch, copy and graph launch: the device sums are
exact, the events add a little host time).  JSON on stdout: wall seconds a step, device
milliseconds a step by activity type, and the ``--top`` activities by device time (a graph is one
activity: the V-cycle's, the thermal Newton iteration's).  CUDA only.
"""
import argparse
import json
import time
from collections import defaultdict

import warp as wp

from thermoflex_warp.bench import _case
from thermoflex_warp.host_memory import keep_freed_memory
from thermoflex_warp.simulation import Simulation

KINDS = {wp.TIMING_KERNEL: "kernel", wp.TIMING_KERNEL_BUILTIN: "builtin kernel", wp.TIMING_MEMCPY: "memcpy",
         wp.TIMING_MEMSET: "memset", wp.TIMING_GRAPH: "graph"}


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--size", default="580x290")
    p.add_argument("--modes", type=int, default=0)
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--top", type=int, default=25)
    a = p.parse_args(argv)
    keep_freed_memory()
    nx, ny = (int(v) for v in a.size.split("x"))
    wp.init()
    sim = Simulation(_case(nx, ny, a.modes, "krylov"), device=a.device)
    sim.state
    sim.step()
    wp.synchronize_device(a.device)
    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
    t0 = time.perf_counter()
    for _ in range(a.steps):
        sim.step()
    wp.synchronize_device(a.device)
    wall = (time.perf_counter() - t0) / a.steps
    results = wp.timing_end()
    by_kind, by_name, count = defaultdict(float), defaultdict(float), defaultdict(int)
    for r in results:
        by_kind[KINDS.get(r.filter, str(r.filter))] += r.elapsed / a.steps
        by_name[r.name] += r.elapsed / a.steps
        count[r.name] += 1
    top = sorted(by_name.items(), key=lambda kv: -kv[1])[:a.top]
    print(json.dumps({"mesh": a.size, "modes": a.modes, "device": a.device, "wall_s_per_step": wall,
                      "device_ms_per_step": dict(by_kind), "device_ms_total": sum(by_kind.values()),
                      "top": [{"name": n, "ms_per_step": v, "calls_per_step": count[n] / a.steps} for n, v in top]},
                     indent=1))


if __name__ == "__main__":
    main()
