"""Parameter sweeps on a local Dask cluster (issue 6)."""
import json

import pytest

from thermoflex_warp.sweeps import expand, gpu_assignment, sweep

pytest.importorskip("distributed")


def test_expand_is_the_cartesian_product_in_order():
    pts = expand({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(pts) == 6 and pts[0] == {"a": 1, "b": "x"} and pts[-1] == {"a": 2, "b": "z"}
    from thermoflex_warp.errors import CaseError
    with pytest.raises(CaseError):
        expand({"a": []})


def test_gpu_assignment_one_worker_per_gpu():
    """Each worker sees its own device (CUDA_VISIBLE_DEVICES), round robin when workers > GPUs."""
    addrs = [f"tcp://127.0.0.1:{p}" for p in (4003, 4001, 4002, 4000)]
    m = gpu_assignment(addrs, 4)
    assert sorted(m.values()) == [0, 1, 2, 3]
    assert gpu_assignment(addrs, 2)[sorted(addrs)[2]] == 0


def test_four_case_sweep_on_two_workers_and_restart(tmp_path):
    """A 2 x 2 sweep on a 2-worker LocalCluster writes each case, the table and the figure; started
    again over the same folder it reruns nothing."""
    params = {"damping.rayleigh_stiffness": [0.0, 0.02], "plate.0.mesh": [[4, 1], [6, 1]]}
    rows = sweep("thermal-flutter", params, workers=2, output=tmp_path, t_end=1.0, progress=False)
    assert len(rows) == 4 and all(r["completed"] and not r["skipped"] for r in rows)
    assert [r["damping.rayleigh_stiffness"] for r in rows] == [0.0, 0.0, 0.02, 0.02]
    for i in range(4):
        assert (tmp_path / f"case-{i:03d}" / "results.npz").exists()
    table = json.loads((tmp_path / "sweep.json").read_text())
    assert table == rows
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 5
    assert (tmp_path / "sweep.png").exists()
    again = sweep("thermal-flutter", params, workers=2, output=tmp_path, t_end=1.0, progress=False)
    assert all(r["skipped"] for r in again)
    assert [r["max_abs_tip_deflection_m"] for r in again] == [r["max_abs_tip_deflection_m"] for r in rows]


def test_sweep_cli_refuses_a_bad_point_before_starting(capsys):
    from thermoflex_warp.cli import main
    assert main(["sweep", "thermal-flutter", "--param", "plate.0.thickness=0.001,-1"]) == 2
    assert "plate.0.thickness" in capsys.readouterr().err


def test_atomic_writes_replace_whole_files_and_clean_up(tmp_path):
    """io/atomic.py (the sweep's tables, params and figure): the file is replaced whole, and a write
    that fails leaves the previous file and no temporary file."""
    import numpy as np

    from thermoflex_warp.io.atomic import atomic_savez, atomic_write_bytes
    p = tmp_path / "a.json"
    atomic_write_bytes(p, b"one")
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two"
    atomic_savez(tmp_path / "z.npz", {"x": np.arange(3)})
    with np.load(tmp_path / "z.npz") as z:
        assert z["x"].tolist() == [0, 1, 2]
    with pytest.raises(TypeError):
        atomic_write_bytes(p, "not bytes")
    assert p.read_bytes() == b"two"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a.json", "z.npz"]
