"""Behaviour unchanged through the architecture change (issue 13).

Reference: ``tests/regression/reference/<name>.npz``, the ``results.npz`` arrays that the code
before the change (main at 4ef205a) wrote for each run of ``tests/regression/runs.py``; they were
regenerated once, at issue 14 item 10 (the structural Newton's convergence test scaled by the
displacement of the problem, docs/structure.md "Time integration"), from the commit before that
change (ef11fbf) plus the change, after the runs whose iteration sequence changed (leo-reduced,
leo-mechanical-only, leo-mechanical-only-resumed) were shown to differ from the old references only
at the Newton-tolerance level (the other runs' arrays came out equal; their files were kept).  Regenerate them only for such a stated reason (a deliberate change
of the numbers, with the measured differences in the commit message).  The runs: every
bundled case at a coarse mesh and each run kind, the three coupling models, the direct and the
Krylov thermal solves, the reduced structure, nodal fields, two plates, a controlled attitude
and checkpointed runs that were stopped and resumed.  Moving code must not change an
operation's order, but the libraries beneath it may: another NumPy / SciPy build (SuperLU's
ordering, BLAS's summation order) perturbs each linear solve by ~eps cond(A) relative, the condition number of
a stiff plate beside its rigid border amplifying the 1e-16 of float64: each array must equal its
reference to RTOL = 1e-9 of its largest value, plus an absolute floor (ATOL) for the two arrays
that are themselves round-off: a free-floating satellite's linear momentum (~1e-9 N s, zero for
the exact solution): eps times the momentum scale m |w| L (<= 20 N s for the bundled cases) is
4.4e-15 N s a step, floor 1e-14 N s; the attitude error of a held attitude (~1e-6 deg): an
angle from a rotation matrix of O(1) entries to eps a step over <= 1000 steps is 2.2e-13 rad,
floor 1.3e-11 deg.  A fresh install on 2026-12-21 (NumPy 2.4.6, SciPy 1.17.1; Warp
1.19.0 and 1.20.1 alike) moved them by at most 1.0e-14 deg and 1.4e-17 N s in those two arrays (1.3e-8 and
2e-8 of their own largest values) and 2.8e-11 relative in every other array.  A real change of the physics or of the iteration sequence moves them
by far more (the default Newton tolerance, `[solver] tolerance`, is 1e-8).  Integer arrays (Newton
iterations) must be equal.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent / "regression"
sys.path.insert(0, str(HERE))

from runs import RESUMED, RUNS, run  # noqa: E402

RTOL = 1e-9
#: absolute floors [the array's unit] of the round-off arrays (derived in the docstring)
ATOL = {"linear_momentum": 1e-14, "attitude_error_deg": 1.3e-11}
#: result arrays added after the references were written (new outputs; the old arrays must not change)
ADDED = {"root_force", "root_moment", "cell_pointing_error_deg"}        # issue 17 item 4


@pytest.mark.parametrize("name", [*RUNS, *RESUMED])
def test_results_equal_the_reference(name, tmp_path, monkeypatch):
    base = RESUMED[name][0] if name in RESUMED else name
    if RUNS[base][1].get("structure.modes", 0):
        # the reduced model's dense step (solvers/reduced_fast.py) solves the same equations with other
        # round-off (the linear momentum, zero up to ~5e-10 N s of round-off, moves by 2e-17 N s); these runs
        # keep StructuralStepper, whose answer the references hold; tests/test_reduced_fast.py compares the
        # dense step with the same reference at the Newton tolerance
        monkeypatch.setenv("THERMOFLEX_REDUCED_STEP", "reference")
    with np.load(HERE / "reference" / f"{name}.npz") as z:
        ref = {k: z[k] for k in z.files}
    got = run(name, tmp_path)
    assert set(got) - ADDED == set(ref), name
    for k, b in ref.items():
        a = np.asarray(got[k])
        assert a.shape == b.shape and a.dtype == b.dtype, k
        if b.dtype.kind in "iu":
            assert np.array_equal(a, b), k
        else:
            scale = max(float(np.max(np.abs(b))) if b.size else 0.0, 1e-300)
            assert float(np.max(np.abs(a - b), initial=0.0)) <= RTOL * scale + ATOL.get(k, 0.0), k
