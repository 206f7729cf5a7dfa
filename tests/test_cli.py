"""The command line: bad input gives one line, exit status 2 and no files."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import xarray as xr

from wormsim import load_config
from wormsim.cli import main

BAD = [
    (["--set", "body.N=1"], "body.N = 1: must be an integer >= 2"),
    (["--set", "body.m=0"], "body.m = 0.0: must be > 0"),
    (["--set", "body.L=-1"], "body.L = -1.0: must be > 0"),
    (["--set", "ground.mu=-0.5"], "ground.mu = -0.5: must be >= 0"),
    (["--set", "ground.mu0=0.2"], "ground.mu0 = 0.2: must be >= ground.mu"),
    (["--set", "joints.k=-5"], "joints.k = -5.0: must be >= 0"),
    (["--set", "joints.b=-5"], "joints.b = -5.0: must be >= 0"),
    (["--set", "ground.k_g=0"], "ground.k_g = 0.0: must be > 0"),
    (["--t-end", "0"], "run.t_end = 0.0: must be > 0"),
    (["--t-end", "5", "--t-settle", "5"], "run.t_settle = 5.0: must be < run.t_end = 5.0"),
    (["--t-settle", "-1"], "run.t_settle = -1.0: must be >= 0"),
    (["--set", "drive.A=nan"], "drive.A = nan: must be a finite number"),
    (["--set", "drive.A=inf"], "drive.A = inf: must be a finite number"),
    (["--set", "drive.law=force"], "drive.law = 'force': must be one of angle, torque"),
    (["--set", "drive.torque=650"], "drive.torque = 650.0: an actuator torque needs drive.law = 'torque'"),
    (["--set", "drive_lateral.torque_offset=2"], "drive_lateral.torque_offset = 2.0: an actuator torque needs"),
    (["--set", "body.N=twenty"], "body.N = 'twenty': wrong type str"),
    (["--set", "body.segments=3"], "unknown key body.segments"),
    (["--set", "muscle.A=3"], "unknown table [muscle]"),
    (["--set", "nodot=3"], "expected table.key=value"),
    (["--config", "/nonexistent/worm.toml"], "does not exist"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(args, message, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_bad_toml_file_and_unknown_option(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[drive]\nA = 1.0\nomega = 'fast'\n")
    proc = subprocess.run(
        [sys.executable, "-m", "wormsim", "simulate", "--config", str(cfg)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.strip() == "wormsim: error: drive.omega = 'fast': wrong type str, expected a number; must be >= 0"
    )
    proc = subprocess.run([sys.executable, "-m", "wormsim", "simulate", "--frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2 and "unrecognized arguments: --frobnicate" in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "wormsim", "simulate", "--friction", "sticky"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "invalid choice" in proc.stderr


def test_help_lists_the_options():
    proc = subprocess.run([sys.executable, "-m", "wormsim", "simulate", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0
    for option in ("--config", "--set", "--t-end", "--friction", "--out", "--json"):
        assert option in proc.stdout


def test_json_output_and_saved_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--set",
            "body.N=4",
            "--t-end",
            "3.5",
            "--set",
            "run.t_settle=0.3",
            "--friction",
            "smooth",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "mean_speed",
        "distance",
        "max_constraint_error",
        "cost_of_transport",
        "wall_time_s",
        "friction",
        "integrator",
    ):
        assert key in data
    assert data["friction"] == "smooth" and data["integrator"] == "fast"
    params = load_config(out / "config.toml")
    assert params.body.N == 4 and params.run.t_end == 3.5 and params.ground.friction == "smooth"
    ds = xr.open_dataset(out / "result.nc")
    # 876 steps of 3.5/876 s (an even count, for the check), a sample every 5th (0.02 s) and at t_end
    assert ds.sizes["node"] == 4 and ds.sizes["time"] == 177
    assert float(ds.time[-1]) == 3.5
    assert ds.attrs["mean_speed"] == pytest.approx(data["mean_speed"], rel=1e-12)
    assert load_config(None).updated({}) != params
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "result.nc"]  # no temporary files left
    ds.close()


def test_reference_runs_report_progress_on_stderr(capsys):
    code = main(["simulate", "--integrator", "reference", "--set", "run.t_end=1.0", "--set", "run.t_settle=0.5"])
    assert code == 0
    captured = capsys.readouterr()
    # metrics only: the progress of 101 checkpoints (1 % of the run apart), no series
    assert "simulate: 101/101 checkpoints (100 %)" in captured.err
    assert "mean speed" in captured.out and "checkpoints" not in captured.out


def test_reference_runs_with_a_series_report_its_samples(capsys, tmp_path):
    args = ["simulate", "--integrator", "reference", "--set", "run.t_end=1.0", "--set", "run.t_settle=0.5"]
    assert main([*args, "--out", str(tmp_path / "run")]) == 0
    assert "simulate: 51/51 samples (100 %)" in capsys.readouterr().err


def _integrator_line(out: str) -> str:
    return next(line for line in out.splitlines() if line.startswith("friction, integrator"))


def test_an_unchecked_run_says_not_checked_and_the_reference_line_says_nothing_of_it(capsys):
    short = ["--t-end", "0.5", "--set", "run.t_settle=0"]
    assert main(["simulate", *short, "--set", "solver.check=false"]) == 0
    line = _integrator_line(capsys.readouterr().out)
    assert line.endswith("speed error estimate not checked)") and "nan" not in line
    assert main(["simulate", *short]) == 0
    line = _integrator_line(capsys.readouterr().out)
    assert "speed error estimate " in line and line.endswith(" m/s)") and "not checked" not in line
    assert main(["simulate", *short, "--integrator", "reference"]) == 0
    line = _integrator_line(capsys.readouterr().out)
    assert line.split()[-1] == "reference" and "error estimate" not in line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["optimize", "--vary", "body.N", "--out", "{}"], "--vary: body.N takes an integer value;"),
        (["optimize", "--vary", "solver.check", "--out", "{}"], "--vary: solver.check takes a true/false value;"),
        (["scan", "--grid", "ground.friction=1", "--out", "{}"], "ground.friction takes a string value;"),
        (
            ["optimize", "--set", "drive.law=torque", "--vary", "drive.A,drive.omega", "--out", "{}"],
            "--vary: drive.A is not read under drive.law = 'torque'; its wave is drive.torque",
        ),
        (
            ["optimize", "--set", "drive.law=torque", "--out", "{}"],  # the default: drive.torque in place of A
            "--bounds: drive.torque has no default range; give --bounds drive.torque=LO:HI",
        ),
        (
            ["scan", "--set", "drive.law=torque", "--grid", "drive.c=0:0.2:3", "--out", "{}"],
            "--grid: drive.c is not read under drive.law = 'torque'; its wave is drive.torque_offset",
        ),
    ],
)
def test_kinds_of_values_are_named_in_words(argv, message, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([part.format(out) for part in argv]) == 2
    err = capsys.readouterr().err
    assert message in err and " a int " not in err and err.count("\n") == 1
    assert not out.exists()


def test_scan_text_marks_the_fold_limit_in_degrees(tmp_path, capsys):
    argv = ["scan", "--set", "run.t_end=0.5", "--set", "run.t_settle=0", "--grid", "joints.k=500", "--workers", "1"]
    assert main([*argv, "--quiet", "--out", str(tmp_path / "s.zarr")]) == 0
    out = capsys.readouterr().out
    assert "rods <= 90 deg" in out and "within 90 " not in out


def test_compile_refuses_no_processes_in_one_line(capsys):
    assert main(["compile", "--jobs", "0"]) == 2
    err = capsys.readouterr().err
    assert err == "wormsim: error: --jobs 0: must be at least 1\n"


def test_compile_leaves_every_fast_path_cached(capsys):
    """``wormsim compile --fast`` compiles what is not cached yet (in the whole suite the session's start has
    compiled it: then it says so and does nothing) and leaves both fast paths, planar and spatial, with and
    without a series, cached."""
    from wormsim.compilation import FAST_PATHS, is_cached

    assert main(["compile", "--fast"]) == 0
    err = capsys.readouterr().err
    assert "every path (2) is cached already" in err or "compiled in" in err, err
    for path in FAST_PATHS:
        params = path.params()
        assert is_cached(params, True) and is_cached(params, False)
        assert params.is_spatial == path.spatial and params.solver.integrator == "fast"
