"""Constrained optimisation: the result meets every constraint and reaches the constrained optimum a grid finds,
the log says how far each evaluation is from the constraints, and bad or unreachable constraints are refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wormsim import Params
from wormsim.batch import simulate_batch
from wormsim.cli import main
from wormsim.errors import ConfigError
from wormsim.search import make_problem, run_optimization
from wormsim.search._constraints import Constraint, parse_constraint, total_violation

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0, "solver.check": False, "solver.dt": 1e-3}
SHORT_SET = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={str(value).lower()}")]
BASE = Params().updated(SHORT)
POWER_LIMIT = 30.0
"""W: Table 1's gait grows faster and needs more power with its amplitude; 30 W holds A near 0.95 rad."""


def _records(folder) -> list[dict]:
    lines = (folder / "evaluations.jsonl").read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["eval"])


def test_constraints_parse_and_measure_their_violation():
    c = parse_constraint("peak_joint_torque<=40")
    assert c == Constraint("peak_joint_torque", "<=", 40.0) and c.text == "peak_joint_torque<=40"
    assert (c.violation(38.0), c.violation(46.0), c.violation(None)) == (0.0, 6.0, math.inf)
    floor = parse_constraint(" mean_speed >= 0.05 ")
    assert floor.violation(0.04) == pytest.approx(0.01) and floor.violation(0.06) == 0.0
    row = {"peak_joint_torque": 46.0, "mean_speed": 0.04}
    assert total_violation(row, [c, floor]) == pytest.approx(6.0 / 40 + 0.01 / 0.05)


def test_the_constrained_optimum_is_the_grid_s_best_feasible_gait(tmp_path):
    """Over the amplitude the speed and the peak power both grow: the optimum under ``peak_joint_power <= 30``
    sits on the constraint, and Nelder-Mead, started outside it (A = 1.3 needs 43 W), reaches the grid's best
    feasible speed there; every logged record says how far it is from the bound."""
    amplitudes = np.linspace(0.8, 1.1, 13)
    rows = simulate_batch([BASE.updated({"drive.A": float(a)}) for a in amplitudes])
    feasible = rows[rows["peak_joint_power"] <= POWER_LIMIT]
    assert 0 < len(feasible) < len(rows)  # the bound cuts the grid
    grid_best = float(feasible["mean_speed"].max())
    problem = make_problem(
        BASE.updated({"drive.A": 1.3}),
        ["drive.A"],
        bounds={"drive.A": (0.2, 1.6)},
        constraints=[f"peak_joint_power<={POWER_LIMIT}"],
    )
    report = run_optimization(problem, tmp_path / "opt", max_evals=30, progress=False)
    records = _records(tmp_path / "opt")
    best = next(r for r in records if r["eval"] == report.best_eval)
    assert best["peak_joint_power"] <= POWER_LIMIT and best["feasible"]
    assert report.best_objective >= grid_best - 1e-4
    assert report.best_objective < float(rows["mean_speed"].max())  # the unconstrained grid goes faster
    assert report.best_constraints == best["constraints"]
    for r in records:
        entry = r["constraints"][f"peak_joint_power<={POWER_LIMIT:g}"]
        assert entry["value"] == r["peak_joint_power"]
        assert entry["violation"] == pytest.approx(max(0.0, r["peak_joint_power"] - POWER_LIMIT))
        assert r["feasible"] == (entry["violation"] == 0.0)
        assert (r["objective"] is None) == (not r["feasible"])
    assert any(not r["feasible"] for r in records)  # it started outside and was led in
    assert records[0]["score"] > records[-1]["score"]


def test_no_gait_meeting_every_constraint_reports_the_closest_and_exits_1(tmp_path, capsys):
    out = tmp_path / "opt"
    args = ["optimize", *SHORT_SET, "--vary", "drive.A", "--max-evals", "5", "--out", str(out), "--quiet"]
    assert main([*args, "--constraint", "mean_speed>=5", "--json"]) == 1
    summary = json.loads(capsys.readouterr().out)
    records = _records(out)
    assert summary["best_params"] is None and not (out / "best.toml").exists()
    fastest = max(records, key=lambda r: r["mean_speed"])
    assert summary["closest"]["eval"] == fastest["eval"]
    assert summary["closest"]["violation"] == pytest.approx((5 - fastest["mean_speed"]) / 5)
    # another constraint is another optimisation: not resumed
    assert main([*args, "--constraint", "mean_speed>=4", "--resume"]) == 2
    assert "constraints" in capsys.readouterr().err


BAD = [
    (["--constraint", "speed<=1"], "unknown metric 'speed'"),
    (["--constraint", "peak_joint_torque<40"], "expected METRIC<=VALUE or METRIC>=VALUE"),
    (["--constraint", "peak_joint_torque<=forty"], "'forty' is not a number"),
    (["--constraint", "peak_joint_torque<=inf"], "the bound must be finite"),
    (["--constraint", "peak_joint_torque<=-1"], "no run can meet it (peak_joint_torque is always >= 0)"),
    (["--constraint", "max_rod_angle>=4"], "no run can meet it (max_rod_angle is always <= 3.14159)"),
    (["--constraint", "status<=1"], "unknown metric 'status'"),
    (["--constraint", "rms_joint_torque<=9", "--constraint", "rms_joint_torque<=9"], "given more than once"),
    (
        ["--set", "joints.torque_limit=10", "--constraint", "peak_joint_torque>=30"],
        "no point of the box can meet it (its servos' stall torque is at most 10 N m)",
    ),
]


@pytest.mark.parametrize(("extra", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_constraints_exit_2_before_anything_is_written(extra, message, tmp_path, capsys):
    out = tmp_path / "opt"
    code = main(["optimize", *SHORT_SET, "--vary", "joints.b", *extra, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_a_varied_stall_torque_bounds_the_reachable_torque_by_its_upper_bound():
    keys = ["joints.torque_limit"]
    bounds = {"joints.torque_limit": (5.0, 25.0)}
    make_problem(BASE, keys, bounds=bounds, constraints=["peak_joint_torque>=24"])  # reachable at the top
    with pytest.raises(ConfigError, match="at most 25 N m"):
        make_problem(BASE, keys, bounds=bounds, constraints=["peak_joint_torque>=30"])
