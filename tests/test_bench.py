"""`thermoflex bench` produces its table; the Warp operators equal scikit-fem's on the same mesh."""
import json

import pytest

from thermoflex_warp.cli import main

pytest.importorskip("skfem")


def test_bench_quick_json(capsys):
    """Each row carries the contract's keys; the Warp assembly of bilinear conduction and plane-stress
    membrane equals scikit-fem's to round-off (1e-13), the BFS bending and mass to the conditioning of
    scikit-fem's monomial-based ElementQuadBFS on these meshes (1e-9 and 1e-8: it grows as elements shrink)."""
    assert main(["bench", "--sizes", "8x4,16x8", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["mesh"] for r in rows] == ["8x4", "16x8"]
    for r in rows:
        for k in ("mesh", "dofs", "device", "assemble_s", "assemble_skfem_s", "flux_s", "flux_gbps", "step_s",
                  "solve_s", "peak_mem_mb"):
            assert k in r
        d = r["skfem_rel_diff"]
        assert d["conduction"] < 1e-13 and d["membrane"] < 1e-13
        assert d["bending"] < 1e-9 and d["bfs_mass"] < 1e-8
        assert r["step_s"] > r["solve_s"] > 0 and r["step_s_reduced"] > 0
        assert r["thermal_step_direct_s"] > 0 and r["thermal_step_krylov_s"] > 0
        assert r["flux_batch_s"] > 0 and r["flux_batch_gbps"] > 0
        assert r["setup_s"] > 0 and r["setup_s_reduced"] > 0 and r["modes"] == 20
        # the reduced setup's split: its clamped modes, the projections and the prestress operator within it
        split = [r[f"setup_{k}_s_reduced"] for k in ("modes", "projections", "prestress")]
        assert min(split) > 0 and sum(split) < r["setup_s_reduced"] and "setup_modes_s" not in r
        assert 0 < r["assemble_device_s"]                      # the device BSR assembly, timed beside


def test_bench_keeps_its_row_when_scikit_fem_fails(capsys, monkeypatch):
    """scikit-fem's BFS basis inverts a per-element matrix that is singular at fine meshes (580x290,
    NumPy 2.4): the row keeps the Warp figures and names the failure instead of the run ending."""
    import numpy as np
    from thermoflex_warp import bench

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(bench, "skfem_assembly", singular)
    assert main(["bench", "--sizes", "8x4", "--parts", "assembly,skfem", "--json"]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    assert r["assemble_s"] > 0 and r["assemble_skfem_s"] is None and "Singular matrix" in r["skfem_error"]


def test_bench_parts_and_bad_input(capsys, tmp_path):
    """--parts limits the measurements (the others stay None); --output keeps the rows in a file
    (rewritten after each mesh); unknown parts exit 2 naming the flag."""
    out = tmp_path / "rows.json"
    assert main(["bench", "--sizes", "8x4", "--parts", "flux", "--json", "--output", str(out)]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    assert json.loads(out.read_text()) == [r]
    assert r["flux_s"] > 0 and r["assemble_s"] is None and r["step_s"] is None
    assert main(["bench", "--sizes", "8x4", "--parts", "flux,gpu"]) == 2
    assert "--parts" in capsys.readouterr().err


def test_bench_profile_writes_the_timed_steps(capsys, tmp_path):
    """--profile DIR: the timed coupled steps of each model run under cProfile, saved as a loadable
    .prof whose entries include the coupled step, and a text of the largest own times."""
    import pstats
    prof = tmp_path / "prof"
    assert main(["bench", "--sizes", "8x4", "--parts", "reduced", "--modes", "2", "--steps", "1",
                 "--json", "--profile", str(prof)]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    assert r["step_s_reduced"] > 0 and r["step_s"] is None
    stats = pstats.Stats(str(prof / "step-8x4-reduced.prof"))
    assert any(name == "step" for (_, _, name) in stats.stats)
    assert "Ordered by: internal time" in (prof / "step-8x4-reduced.txt").read_text()
    assert not (prof / "step-8x4-full.prof").exists()


def test_fit_exponent_recovers_a_power_law():
    """The least-squares log-log slope of cost = c dofs^p is p (exact data), only over 1e4..1.1e6 dofs."""
    from thermoflex_warp.bench import fit_exponent
    rows = [{"dofs": d, "step_s": 3e-7 * d ** 1.3} for d in (1e3, 1.3e4, 5e4, 2e5, 1e6, 4e6)]
    rows[0]["step_s"] = rows[-1]["step_s"] = 1.0          # outside the range: must be ignored
    assert abs(fit_exponent(rows, "step_s") - 1.3) < 1e-12
    assert fit_exponent(rows[:2], "step_s") is None
