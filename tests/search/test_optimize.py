"""Optimisation: Nelder-Mead finds the optimum a grid finds, the log replays exactly, bad input is refused."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wormsim import Params, load_config, simulate
from wormsim.batch import simulate_batch
from wormsim.cli import main
from wormsim.search import make_problem, run_optimization

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0, "solver.check": False, "solver.dt": 1e-3}
"""Short unchecked runs; the step is fine enough that speed against b is smooth at the grid's spacing."""
SHORT_SET = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={str(value).lower()}")]
BASE = Params().updated(SHORT)


def _records(folder) -> list[dict]:
    lines = (folder / "evaluations.jsonl").read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["eval"])


def test_nelder_mead_reaches_the_best_speed_of_a_fine_grid(tmp_path):
    # speed against the joint damping b has an interior maximum (a flat one, near b = 10-25 N m s/rad)
    grid = np.linspace(5.0, 60.0, 45)
    speeds = simulate_batch([BASE.updated({"joints.b": float(b)}) for b in grid])["mean_speed"].to_numpy()
    assert 0 < speeds.argmax() < len(grid) - 1
    problem = make_problem(BASE, ["joints.b"], bounds={"joints.b": (5.0, 200.0)})
    report = run_optimization(problem, tmp_path / "nm", max_evals=40, progress=False)
    assert report.best_objective >= speeds.max() - 2e-6
    # the best config reproduces the logged speed through simulate() and the TOML file
    again = simulate(load_config(tmp_path / "nm" / "best.toml"))
    assert again.metrics.mean_speed == report.best_objective
    records = _records(tmp_path / "nm")
    assert len(records) == report.evaluations <= 40
    assert report.best_objective == max(r["mean_speed"] for r in records)


def test_a_resumed_run_replays_the_log_and_ends_where_an_uninterrupted_run_ends(tmp_path, capsys):
    args = ["optimize", *SHORT_SET, "--vary", "joints.b,drive.A", "--quiet", "--json"]
    assert main([*args, "--max-evals", "16", "--out", str(tmp_path / "whole")]) == 0
    capsys.readouterr()
    assert main([*args, "--max-evals", "7", "--out", str(tmp_path / "part")]) == 0
    capsys.readouterr()
    # a crash in the middle of writing a line leaves half of it: it is dropped and recomputed
    log = tmp_path / "part" / "evaluations.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:5]) + lines[5][: len(lines[5]) // 2])
    assert main([*args, "--max-evals", "16", "--out", str(tmp_path / "part"), "--resume"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["computed"] == 16 - 5
    assert _records(tmp_path / "part") == _records(tmp_path / "whole")
    assert (tmp_path / "part" / "best.toml").read_text() == (tmp_path / "whole" / "best.toml").read_text()


def test_sigkill_loses_no_finished_evaluation(tmp_path):
    out = tmp_path / "killed"
    sets = ["--set", "run.t_end=20.0", "--set", "run.t_settle=5.0", "--set", "solver.check=false"]
    command = [sys.executable, "-m", "wormsim", "optimize", *sets, "--vary", "joints.b,drive.A", "--quiet", "--json"]
    command += ["--max-evals", "30", "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    log = out / "evaluations.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and log.read_bytes().count(b"\n") >= 4:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the optimisation finished before it could be killed"
    logged = log.read_bytes().count(b"\n")
    assert 4 <= logged < 30
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout)["computed"] == json.loads(resumed.stdout)["evaluations"] - logged
    # the same optimisation uninterrupted, in this process: the same log and the same best config
    whole = tmp_path / "whole"
    argv = command[command.index("optimize") :]
    assert main([*argv[: argv.index("--out")], "--out", str(whole)]) == 0
    assert _records(out) == _records(whole)
    assert (out / "best.toml").read_text() == (whole / "best.toml").read_text()


def test_cma_population_in_parallel_equals_serial(tmp_path, capsys):
    args = ["optimize", *SHORT_SET, "--method", "cma", "--vary", "joints.b,drive.A,drive.omega", "--popsize", "6"]
    args += ["--max-evals", "18", "--seed", "3", "--quiet", "--json"]
    assert main([*args, "--workers", "1", "--out", str(tmp_path / "serial")]) == 0
    assert main([*args, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    serial, pool = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    assert serial["evaluations"] == 18 and serial["best_params"] == pool["best_params"]
    # three populations of 6 fill the budget of 18 exactly; a budget of 16 stops after two, and says so
    assert serial["message"] == "stopped: --max-evals 18 reached"
    short = [*args[:-6], "--max-evals", "16", "--seed", "3", "--quiet", "--workers", "1"]
    assert main([*short, "--out", str(tmp_path / "short")]) == 0
    out = capsys.readouterr().out
    assert "evaluations       12 (12 computed now)" in out
    assert "outcome           stopped early: 12 of --max-evals 16 evaluations, as the next population of 6" in out
    assert _records(tmp_path / "serial") == _records(tmp_path / "pool")
    start = simulate(BASE).metrics.mean_speed
    assert serial["best_objective"] > start  # three generations improve on Table 1's short-run speed


def test_gaits_whose_rods_fold_back_are_infeasible(tmp_path, capsys):
    # theta near 5.75 rad folds the body over (rods beyond 90 degrees of +x) and is faster: excluded
    args = ["optimize", *SHORT_SET, "--vary", "drive.theta,drive.A", "--bounds", "drive.theta=5.0:6.0"]
    args += ["--max-evals", "25", "--quiet", "--json"]
    assert main([*args, "--out", str(tmp_path / "feasible")]) == 0
    assert main([*args, "--out", str(tmp_path / "any"), "--max-rod-angle", "180"]) == 0
    feasible, unconstrained = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    records = _records(tmp_path / "feasible")
    folded = [r for r in records if r["max_rod_angle"] > np.pi / 2]
    assert folded, "the box holds folding gaits"
    assert all(r["objective"] is None and r["feasible"] is False for r in folded)
    best = next(r for r in records if r["eval"] == feasible["best_eval"])
    assert best["max_rod_angle"] <= np.pi / 2 and best["mean_speed"] == feasible["best_objective"]
    assert unconstrained["best_objective"] > feasible["best_objective"]


def test_invalid_combinations_inside_the_box_are_failed_evaluations(tmp_path, capsys):
    # mu0 < mu is not a valid config: such candidates are logged as invalid, and the run goes on
    args = ["optimize", *SHORT_SET, "--method", "cma", "--workers", "1", "--vary", "ground.mu,ground.mu0"]
    args += ["--bounds", "ground.mu=0.1:0.6", "--bounds", "ground.mu0=0.5:0.9", "--max-evals", "12", "--popsize", "6"]
    assert main([*args, "--quiet", "--json", "--out", str(tmp_path / "mu")]) == 0
    records = _records(tmp_path / "mu")
    invalid = [r for r in records if r["status"] == "invalid"]
    assert invalid and all(r["params"]["ground.mu0"] < r["params"]["ground.mu"] for r in invalid)
    assert all(r["objective"] is None and "must be >= ground.mu" in r["message"] for r in invalid)
    best = json.loads(capsys.readouterr().out)["best_params"]
    assert best["ground.mu0"] >= best["ground.mu"]


def test_blank_lines_in_the_log_are_skipped_and_garbage_is_refused(tmp_path, capsys):
    out = tmp_path / "opt"
    args = ["optimize", *SHORT_SET, "--vary", "joints.b", "--max-evals", "4", "--out", str(out), "--quiet"]
    assert main(args) == 0
    log = out / "evaluations.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text(lines[0] + "\n" + "".join(lines[1:]))
    assert main([*args, "--resume"]) == 0
    log.write_text(lines[0] + "not json\n" + "".join(lines[1:]))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "line 2 is not an evaluation record" in err and len(err.strip().splitlines()) == 1


BAD = [
    (["--vary", "joints.b", "--bounds", "joints.b=60:100"], "exclude the start value joints.b = 50"),
    (["--vary", "joints.b", "--bounds", "joints.b=100:10"], "need finite LO < HI"),
    (["--vary", "joints.b", "--bounds", "joints.b=1"], "expected KEY=LO:HI"),
    (["--vary", "joints.b", "--bounds", "joints.b=a:b"], "LO and HI must be numbers"),
    (["--vary", "joints.b", "--bounds", "drive.A=0:1"], "not one of the varied keys"),
    (["--vary", "joints.q"], "unknown key joints.q"),
    (["--vary", "body.N"], "only real-valued keys can be optimised"),
    (["--vary", "ground.mu"], "has no default range"),
    (["--vary", "joints.b,joints.b"], "more than once"),
    (["--vary", "joints.b", "--max-evals", "0"], "--max-evals 0: must be >= 1"),
    (["--vary", "joints.b", "--start", "/nonexistent.toml"], "does not exist"),
    (["--vary", "joints.b", "--seed", "0", "--method", "cma"], "--seed 0: must be >= 1"),
    (["--vary", "joints.b", "--resume"], "holds no optimisation"),
    (["--vary", "joints.b", "--max-rod-angle", "0"], "must be in (0, 180] degrees"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_before_anything_is_written(args, message, tmp_path, capsys):
    out = tmp_path / "opt"
    code = main(["optimize", *SHORT_SET, *args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_an_existing_optimisation_is_not_overwritten_or_mixed(tmp_path, capsys):
    out = tmp_path / "opt"
    args = ["optimize", *SHORT_SET, "--vary", "joints.b", "--max-evals", "3", "--out", str(out), "--quiet"]
    assert main(args) == 0
    before = (out / "evaluations.jsonl").read_bytes()
    assert main(args) == 2 and "add --resume" in capsys.readouterr().err
    assert main([*args, "--objective", "cost_of_transport", "--resume"]) == 2
    assert "holds a different optimisation (objective differ)" in capsys.readouterr().err
    assert (out / "evaluations.jsonl").read_bytes() == before


def test_a_snake_optimised_for_its_ground_speed(tmp_path):
    """The spatial fast integrator under the optimiser: the best ground speed is the best logged one, and the
    best config reproduces it."""
    snake = Path(__file__).resolve().parents[2] / "examples" / "snake.toml"
    base = load_config(snake).updated({**SHORT, "body.N": 8, "drive_lateral.theta": 0.9})
    problem = make_problem(
        base, ["drive_lateral.A"], bounds={"drive_lateral.A": (0.1, 0.6)}, objective="mean_ground_speed"
    )
    report = run_optimization(problem, tmp_path / "snake", max_evals=12, progress=False)
    records = _records(tmp_path / "snake")
    assert report.best_objective == max(r["mean_ground_speed"] for r in records) > 0.01
    again = simulate(load_config(tmp_path / "snake" / "best.toml"))
    assert again.metrics.mean_ground_speed == report.best_objective
