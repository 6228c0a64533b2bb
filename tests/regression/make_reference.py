"""Write reference/<name>.npz for every regression run (tests/regression/runs.py).

Run once from the code that the references stand for:  python tests/regression/make_reference.py
The references of issue 13 were written from main at 4ef205a, before the architecture change, and
regenerated at issue 14 item 10 (Newton convergence scaled by the problem: docs/structure.md, "Time
integration") from ef11fbf plus that change, the three runs whose iterations changed having been shown
to differ from the old references only at the Newton-tolerance level.  Regenerate them only with such a
reason, stated with the measured differences in the commit message."""
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from runs import RESUMED, RUNS, run  # noqa: E402


def main(names=None):
    out = HERE / "reference"
    out.mkdir(exist_ok=True)
    for name in names or [*RUNS, *RESUMED]:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            arrays = run(name, d)
        np.savez_compressed(out / f"{name}.npz", **arrays)
        print(f"{name}: {len(arrays)} arrays, {time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or None)
