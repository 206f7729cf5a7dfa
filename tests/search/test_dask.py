"""Scans on a real Dask cluster on loopback: a scheduler and two workers, one killed mid-scan."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

from wormsim import Params
from wormsim.cli import main
from wormsim.search import Grid, open_scan, parse_axis, run_scan
from wormsim.search._store import done_mask

distributed = pytest.importorskip("distributed", reason="the dask extra (dask.distributed) is not installed")

SETS = {"run.t_end": 120.0, "run.t_settle": 10.0, "solver.check": False}
"""Short runs (about 0.05 s each): the killed worker is stopped first, so the scan's speed does not matter."""
GRID = ["drive.A=0.6:1.4:6", "drive.omega=1,2,3,4"]


def _args() -> list[str]:
    out = [arg for key, value in SETS.items() for arg in ("--set", f"{key}={str(value).lower()}")]
    return out + [arg for spec in GRID for arg in ("--grid", spec)]


@pytest.fixture(scope="module")
def local_result(tmp_path_factory):
    path = tmp_path_factory.mktemp("local") / "local.zarr"
    run_scan(Grid([parse_axis(s) for s in GRID], Params().updated(SETS)), path, workers=1, progress=False)
    return open_scan(path).load()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    if dask is None:
        pytest.skip("the dask command is not installed next to this Python")
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    common = ["--no-dashboard"]
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(scheduler_file), *common],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        address = json.loads(scheduler_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-nanny", *common],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, procs[1:]
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def test_scan_on_the_cluster_equals_the_local_scan(cluster, local_result, tmp_path, capsys):
    address, _ = cluster
    out = tmp_path / "cluster.zarr"
    code = main(["scan", *_args(), "--out", str(out), "--scheduler", address, "--chunk-size", "2", "--quiet"])
    assert code == 0, capsys.readouterr().err
    xr.testing.assert_identical(open_scan(out).load(), local_result)


def test_a_worker_killed_mid_scan_loses_and_duplicates_nothing(cluster, local_result, tmp_path):
    """A worker that hangs holding its tasks (stopped) and is then killed: its tasks are computed elsewhere.

    The victim is stopped before the scan starts, so the scheduler hands it tasks it never finishes: the
    scan cannot end before the kill, however fast the machine (a race on the timing let it end first).
    """
    address, workers = cluster
    victim = workers[0]
    out = tmp_path / "killed-worker.zarr"
    command = [sys.executable, "-m", "wormsim", "scan", *_args(), "--out", str(out), "--scheduler", address]
    victim.send_signal(signal.SIGSTOP)
    scan = subprocess.Popen([*command, "--chunk-size", "1", "--quiet", "--json"], stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and scan.poll() is None:
        if (out / "zarr.json").exists() and done_mask(out).sum() >= 2:
            break
        time.sleep(0.01)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    done_at_kill = int(done_mask(out).sum())
    stdout, _ = scan.communicate(timeout=300)
    assert scan.returncode == 0
    assert 2 <= done_at_kill < 24, "the stopped worker held no task, so nothing was left to recover"
    summary = json.loads(stdout)
    assert (summary["points"], summary["done_before"], summary["computed"]) == (24, 0, 24)
    xr.testing.assert_identical(open_scan(out).load(), local_result)


def test_unreachable_scheduler_is_bad_input(tmp_path, capsys):
    out = tmp_path / "never.zarr"
    code = main(["scan", *_args(), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
