"""Helpers of the visualisation tests: one short run (a fixture), the CLI in-process, synthetic scans.

Not a conftest.py: the suite's own tests import `conftest` by name, so a second one would shadow it.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from wormsim.cli import main

SHORT_RUN = ["--set", "run.t_end=3", "--set", "run.t_settle=1"]
"""A 3 s run (the fast integrator makes it in well under a second)."""


def run_cli(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run ``wormsim argv`` in this process; returns (exit status, stdout, stderr)."""
    try:
        status = main(list(argv))
    except SystemExit as exc:  # argparse errors
        status = int(exc.code or 0)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def saved_short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Save a 3 s run of the reference worm (for a module-scoped ``run_dir`` fixture); returns its directory."""
    out = tmp_path_factory.mktemp("run") / "short"
    assert main(["simulate", *SHORT_RUN, "--json", "--out", str(out)]) == 0
    return out


GRID = {
    "joints.k": [100.0, 300.0, 900.0, 2700.0],
    "drive.omega": [1.0, 2.0, 3.0, 4.0, 5.0],
    "drive.A": [0.5, 1.0, 1.5],
}


def synthetic_scan(keys: Sequence[str]) -> tuple[dict[str, list[float]], np.ndarray]:
    """A made-up mean speed over ``keys`` of :data:`GRID` with one failed point; returns (grid, speed)."""
    grid = {k: GRID[k] for k in keys}
    mesh = dict(zip(grid, np.meshgrid(*[np.array(v) for v in grid.values()], indexing="ij"), strict=True))
    speed = np.full(mesh[keys[0]].shape, 0.04)
    if "joints.k" in mesh:
        speed = speed * np.exp(-((np.log(mesh["joints.k"] / 300.0)) ** 2))
    if "drive.omega" in mesh:
        speed = speed * np.exp(-(((mesh["drive.omega"] - 3.0) / 2.0) ** 2))
    if "drive.A" in mesh:
        speed = speed * mesh["drive.A"]
    speed.flat[1] = np.nan  # a point that diverged
    return grid, speed


def write_scan(path: Path, keys: Sequence[str], *, scan_attr: bool = True) -> np.ndarray:
    """Write a scan store in the format of ``wormsim scan`` (Zarr); returns its mean speed."""
    import xarray as xr

    grid, speed = synthetic_scan(keys)
    status = np.where(np.isnan(speed), "diverged", "ok")
    dims = list(grid)
    attrs = {"wormsim_scan": json.dumps({"grid": grid, "base_config": ""})} if scan_attr else {}
    ds = xr.Dataset(
        {
            "mean_speed": (dims, speed, {"units": "m s-1"}),
            "distance": (dims, 30 * speed, {"units": "m"}),
            "status": (dims, status.astype(object)),
        },
        coords={k: np.array(v, dtype=float) for k, v in grid.items()},
        attrs=attrs,
    )
    ds.to_zarr(path, mode="w", consolidated=False)
    return speed


def chromium_dom(page: Path, tmp_path: Path, budget_ms: int = 2000) -> str:
    """The DOM headless Chromium leaves of ``page`` after ``budget_ms`` of virtual time (skips the test where
    Chromium is not installed); fails on a non-zero exit or an uncaught script error."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("Chromium is not installed (Debian package 'chromium'; .ci/run installs it where it can)")
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--force-device-scale-factor=1",
        f"--virtual-time-budget={budget_ms}",
    ]
    proc = subprocess.run(
        [browser, *flags, "--dump-dom", page.resolve().as_uri()], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Uncaught" not in proc.stderr, proc.stderr[-2000:]
    return proc.stdout
