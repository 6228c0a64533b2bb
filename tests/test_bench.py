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
