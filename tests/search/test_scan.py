"""Scans: the store's numbers equal single runs, survive SIGKILL, and refuse foreign grids."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from wormsim import Params, simulate
from wormsim.batch import simulate_batch
from wormsim.cli import main
from wormsim.search import Grid, open_scan, parse_axis, run_scan
from wormsim.search._store import done_mask

SHORT = {"run.t_end": 4.0, "run.t_settle": 1.0, "solver.check": False, "solver.dt": 2e-3}
SHORT_SET = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={str(value).lower()}")]


@pytest.fixture(scope="module")
def grid() -> Grid:
    # solver.dt = 0.1 diverges: the grid holds ok and failed points
    return Grid([parse_axis("drive.A=0.6,1.3"), parse_axis("solver.dt=0.002,0.02,0.1")], Params().updated(SHORT))


@pytest.fixture(scope="module")
def serial_store(grid, tmp_path_factory):
    path = tmp_path_factory.mktemp("scan") / "serial.zarr"
    report = run_scan(grid, path, workers=1, chunk_points=2, progress=False)
    assert (report.total, report.done_before, report.computed) == (6, 0, 6)
    return path


def test_store_equals_batch_runs_point_by_point(grid, serial_store):
    ds = open_scan(serial_store).load()
    assert ds["mean_speed"].dims == ("drive.A", "solver.dt")
    np.testing.assert_array_equal(ds["drive.A"].values, [0.6, 1.3])
    rows = simulate_batch([grid.params(i) for i in grid.indices()], workers=1)
    for index, (_, row) in zip(grid.indices(), rows.iterrows(), strict=True):
        point = ds.isel(dict(zip(grid.keys, index, strict=True)))
        assert point["status"].item() == row["status"]
        assert point["message"].item() == row["message"]
        for name in ("mean_speed", "distance", "cost_of_transport", "max_constraint_error", "n_steps"):
            np.testing.assert_array_equal(point[name].values, row[name])
    # and the first point against simulate() itself: the same numbers through the other driver
    single = simulate(grid.params((0, 0))).metrics
    first = ds.isel({"drive.A": 0, "solver.dt": 0})
    assert first["mean_speed"].item() == single.mean_speed and first["distance"].item() == single.distance
    assert first["max_rod_angle"].item() == single.max_rod_angle
    statuses = ds["status"].values
    assert (statuses[:, :2] == "ok").all()
    assert (statuses[:, 2] == "diverged").all()
    assert all(m.startswith("stopped at t = ") for m in ds["message"].values[:, 2])
    assert np.isnan(ds["mean_speed"].values[:, 2]).all()
    assert json.loads(ds.attrs["wormsim_scan"])["grid"] == {"drive.A": [0.6, 1.3], "solver.dt": [0.002, 0.02, 0.1]}
    assert Params.from_dict(__import__("tomllib").loads(ds.attrs["base_config"])) == grid.base


def test_local_processes_give_the_serial_result(grid, serial_store, tmp_path):
    report = run_scan(grid, tmp_path / "pool.zarr", workers=2, chunk_points=1, progress=False)
    assert report.computed == 6
    xr.testing.assert_identical(open_scan(tmp_path / "pool.zarr").load(), open_scan(serial_store).load())


def test_rerun_of_a_finished_scan_computes_nothing(grid, serial_store):
    report = run_scan(grid, serial_store, workers=1, progress=False)
    assert (report.done_before, report.computed) == (6, 0)


def test_sigkill_then_resume_computes_only_the_missing_points(tmp_path):
    out = tmp_path / "killed.zarr"
    # 120 s runs (about 0.1 s each): 20 s ones finished all 24 points before the poll below saw three (seen once)
    sets = ["--set", "run.t_end=120.0", "--set", "run.t_settle=5.0", "--set", "solver.check=false"]
    grids = ["--grid", "drive.A=0.6:1.4:6", "--grid", "drive.omega=1,2,3,4"]
    command = [sys.executable, "-m", "wormsim", "scan", *sets, *grids, "--out", str(out)]
    command += ["--workers", "1", "--chunk-size", "1", "--quiet", "--json"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "zarr.json").exists():
            done = int(done_mask(out).sum())
            if done >= 3:
                break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the scan finished before it could be killed"
    done = int(done_mask(out).sum())
    assert 3 <= done < 24
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout)
    assert (summary["done_before"], summary["computed"]) == (done, 24 - done)
    # the same scan uninterrupted, in this process
    params = Params().updated({"run.t_end": 120.0, "run.t_settle": 5.0, "solver.check": False})
    grid = Grid([parse_axis("drive.A=0.6:1.4:6"), parse_axis("drive.omega=1,2,3,4")], params)
    run_scan(grid, tmp_path / "whole.zarr", workers=1, chunk_points=1, progress=False)
    xr.testing.assert_identical(open_scan(out).load(), open_scan(tmp_path / "whole.zarr").load())


def test_cli_scan_prints_the_best_point(tmp_path, capsys):
    code = main(["scan", *SHORT_SET, "--grid", "drive.A=0.6,1.3", "--out", str(tmp_path / "s.zarr"), "--workers", "1"])
    assert code == 0
    out = capsys.readouterr().out
    assert "best mean speed" in out and "drive.A = 1.3" in out


BAD = [
    (["--grid", "joints.k=1000:100:3"], "inverted range"),
    (["--grid", "joints.k=100:1000:x"], "is not an integer"),
    (["--grid", "joints.q=1,2"], "unknown key joints.q"),
    (["--grid", "joints.k=1,2", "--grid", "joints.k=3"], "more than once"),
    (["--grid", "ground.mu0=0.1,0.6"], "must be >= ground.mu"),
    (["--grid", "joints.k=1,2", "--set", "drive.A=x"], "drive.A = 'x'"),
    (["--grid", "joints.k=1,2", "--workers", "0"], "--workers 0: must be >= 1"),
    (["--grid", "joints.k=1,2", "--chunk-size", "0"], "--chunk-size 0: must be >= 1"),
    (["--grid", "joints.k=1,2", "--config", "/nonexistent.toml"], "does not exist"),
    (["--grid", "joints.k=1,2", "--scheduler", "foo:bar"], "expected [SCHEME://]HOST:PORT"),
    (["--grid", "joints.k=1,2", "--scheduler", "http://127.0.0.1:9"], "expected [SCHEME://]HOST:PORT"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_before_anything_is_written(args, message, tmp_path, capsys):
    out = tmp_path / "bad.zarr"
    code = main(["scan", *args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_store_of_another_scan_or_not_a_scan_is_refused(grid, serial_store, tmp_path, capsys):
    before = open_scan(serial_store).load()
    code = main(["scan", *SHORT_SET, "--grid", "drive.A=0.6,1.4", "--grid", "solver.dt=0.002,0.02,0.1",
                 "--out", str(serial_store), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "holds another scan (its drive.A values are [0.6, 1.3]" in err
    xr.testing.assert_identical(open_scan(serial_store).load(), before)
    other = tmp_path / "notes"
    other.mkdir()
    (other / "todo.txt").write_text("mine")
    code = main(["scan", *SHORT_SET, "--grid", "drive.A=1", "--out", str(other), "--quiet"])
    assert code == 2 and "is not a wormsim scan store" in capsys.readouterr().err
    assert [p.name for p in other.iterdir()] == ["todo.txt"]


def test_an_empty_directory_becomes_the_store_and_a_file_in_the_path_is_refused(tmp_path, capsys):
    empty = tmp_path / "empty.zarr"
    empty.mkdir()
    assert main(["scan", *SHORT_SET, "--grid", "drive.A=1", "--out", str(empty), "--workers", "1", "--quiet"]) == 0
    assert open_scan(empty)["status"].values.tolist() == ["ok"]
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    capsys.readouterr()
    code = main(["scan", *SHORT_SET, "--grid", "drive.A=1", "--out", str(blocker / "s.zarr"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot create the store there" in err and len(err.strip().splitlines()) == 1
