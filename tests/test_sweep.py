"""Parameter sweeps on a local Dask cluster (issue 6); when a point is reused (issue 14, item 7)."""
import json
import shutil
import subprocess
import sys
import time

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


# ------------------------------------------------------------------ when a point is reused (issue 14, item 7)
# One small sweep (2 points, 4 x 1 mesh, 0.5 s, 2 workers) is run once from the command line; the
# tests below rerun it over a copy of its folder.
SMALL = ["sweep", "thermal-flutter", "--param", "damping.rayleigh_stiffness=0,0.02", "--set", "plate.0.mesh=[4,1]",
         "--t-end", "0.5", "--workers", "2"]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "thermoflex_warp", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("small-sweep") / "out"
    r = _cli(*SMALL, "--output", str(out))
    assert r.returncode == 0, r.stderr
    return out, r


@pytest.fixture
def rerun(small_sweep, tmp_path):
    """A copy of the small sweep's folder, and main() over it with extra arguments."""
    from thermoflex_warp.cli import main
    out = tmp_path / "out"
    shutil.copytree(small_sweep[0], out)
    return out, lambda *extra: main([*SMALL, "--output", str(out), *extra])


def test_local_sweep_closes_its_cluster_without_nanny_warnings(small_sweep):
    """The end of a sweep on a LocalCluster: the client, the workers (given time to stop) and the
    cluster are closed in order, so stderr has no 'nanny ... killing' or 'Restarting worker' lines."""
    out, r = small_sweep
    bad = [line for line in r.stderr.splitlines()
           if any(w in line.lower() for w in ("nanny", "killing", "restarting worker", "traceback"))]
    assert not bad, r.stderr
    key = json.loads((out / "case-001" / "sweep-key.json").read_text())
    assert len(key["sha256"]) == 64 and key["inputs"]["run_kind"] == "coupled" and key["inputs"]["t_end"] == 0.5


def test_same_sweep_rerun_reuses_every_point(rerun, capsys, monkeypatch):
    """A point is reused when its sweep-key.json matches: the identical sweep reruns nothing (every
    row skipped, the results untouched) and starts no cluster."""
    import distributed
    out, main = rerun
    monkeypatch.setattr(distributed, "LocalCluster", _no_cluster)
    before = (out / "case-000" / "results.npz").stat().st_mtime_ns
    assert main() == 0
    assert "(2 already done)" in capsys.readouterr().out
    assert all(r["skipped"] for r in json.loads((out / "sweep.json").read_text()))
    assert (out / "case-000" / "results.npz").stat().st_mtime_ns == before


def test_a_point_folder_rewritten_by_another_run_is_not_reused(rerun, capsys, monkeypatch):
    """sweep-key.json is the sweep's note; the committed round says what made the results: a run
    written into a point's folder by other means (here `thermoflex run --output` with another dt)
    leaves the old key file behind, and the rerun of the sweep refuses the point, naming solver.dt."""
    import distributed

    from thermoflex_warp.cli import main as cli_main
    out, main = rerun
    monkeypatch.setattr(distributed, "LocalCluster", _no_cluster)
    d = out / "case-000"
    assert cli_main(["run", "thermal-flutter", "--output", str(d), "--no-progress", "--t-end", "0.5",
                     "--set", "plate.0.mesh=[4,1]", "--set", "solver.dt=0.05"]) == 0
    capsys.readouterr()
    assert main() == 2
    err = capsys.readouterr().err
    assert str(d) in err and "solver.dt" in err


def test_changed_set_is_refused_naming_the_keys_then_recomputed_with_overwrite(rerun, capsys):
    """A rerun with another --set, --t-end or run kind never reuses the stale results: exit 2 naming
    the point folders and the differing keys (results untouched); with --overwrite the points are
    recomputed with the new settings and their key rewritten."""
    out, main = rerun
    key0 = json.loads((out / "case-000" / "sweep-key.json").read_text())
    assert main("--set", "solver.dt=0.05") == 2
    err = capsys.readouterr().err
    assert "solver.dt (0.1 -> 0.05)" in err and str(out / "case-000") in err and str(out / "case-001") in err
    assert main("--t-end", "0.4", "--thermal-only") == 2
    err = capsys.readouterr().err
    assert "t_end (0.5 -> 0.4)" in err and 'run kind ("coupled" -> "thermal-only")' in err
    assert json.loads((out / "case-000" / "sweep-key.json").read_text()) == key0
    assert main("--set", "solver.dt=0.05", "--overwrite", "--workers", "1") == 0
    assert "(0 already done)" in capsys.readouterr().out
    summary = json.loads((out / "case-000" / "summary.json").read_text())
    assert summary["dt_s"] == 0.05 and summary["completed"]
    assert json.loads((out / "case-000" / "sweep-key.json").read_text())["sha256"] != key0["sha256"]


def test_results_without_a_key_file_are_refused(rerun, capsys):
    """A point folder holding results but no sweep-key.json (an older version, or a run stopped
    before its end) counts as other settings: refused, naming the folder."""
    out, main = rerun
    (out / "case-001" / "sweep-key.json").unlink()
    assert main() == 2
    err = capsys.readouterr().err
    assert "1 of 2" in err and str(out / "case-001") in err and "no sweep-key.json" in err


def _no_cluster(*args, **kwargs):
    raise AssertionError("a cluster was started")


@pytest.mark.parametrize("t_end", ["nan", "inf", "-inf", "0", "-1"])
def test_invalid_t_end_is_refused_before_any_cluster(t_end, tmp_path, capsys, monkeypatch):
    """--t-end nan, inf, <= 0: exit 2 naming --t-end, before any cluster starts or any file is written."""
    import distributed

    from thermoflex_warp.cli import main
    monkeypatch.setattr(distributed, "LocalCluster", _no_cluster)
    assert main(["sweep", "thermal-flutter", "--param", "damping.rayleigh_stiffness=0", f"--t-end={t_end}",
                 "--output", str(tmp_path / "out")]) == 2
    assert "--t-end" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_bad_t_end_and_time_step_refused_before_any_cluster(tmp_path, capsys, monkeypatch):
    """sweep(t_end=...) refuses nan and non-numbers (CaseError naming t_end); --t-end abc is an
    argparse error (exit 2); a point over the structural time-step limit is refused (exit 2,
    solver.dt) before any cluster starts."""
    import distributed

    from thermoflex_warp.cli import main
    from thermoflex_warp.errors import CaseError
    monkeypatch.setattr(distributed, "LocalCluster", _no_cluster)
    for bad in (float("nan"), "10", True):
        with pytest.raises(CaseError, match="t_end"):
            sweep("thermal-flutter", {"damping.rayleigh_stiffness": [0.0]}, output=tmp_path / "o", t_end=bad)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "thermal-flutter", "--param", "damping.rayleigh_stiffness=0", "--t-end", "abc"])
    assert exc.value.code == 2
    capsys.readouterr()
    assert main(["sweep", "thermal-flutter", "--param", "solver.dt=0.1,5", "--output", str(tmp_path / "o")]) == 2
    assert "solver.dt = 5" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_unreachable_scheduler_is_exit_2_naming_it(tmp_path, capsys):
    """--scheduler at an address where nothing listens: exit 2 naming the address within seconds,
    not a traceback after Dask's 30 s default."""
    from thermoflex_warp.cli import main
    t0 = time.perf_counter()
    assert main(["sweep", "thermal-flutter", "--param", "damping.rayleigh_stiffness=0",
                 "--scheduler", "tcp://127.0.0.1:1", "--output", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t0 < 10
    err = capsys.readouterr().err
    assert "--scheduler tcp://127.0.0.1:1" in err and "Traceback" not in err
