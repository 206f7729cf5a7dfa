"""The Pareto search: NSGA-II's front against a grid's (by hypervolume), non-dominated against everything it
evaluated, within its constraints, the same on worker processes, resumed after a torn log exactly, its figure,
and bad input refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wormsim import Params, load_config, simulate
from wormsim.batch import simulate_batch
from wormsim.cli import main
from wormsim.search._pareto import make_pareto_problem, non_dominated, run_pareto

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0, "solver.check": False, "solver.dt": 1e-3}
SHORT_SET = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={str(value).lower()}")]
BASE = Params().updated(SHORT)
BOX = {"drive.A": (0.4, 1.6), "joints.b": (5.0, 100.0)}
OBJECTIVES = ("mean_speed", "cost_of_transport")


def _records(folder) -> list[dict]:
    lines = (folder / "evaluations.jsonl").read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["eval"])


def hypervolume(points: np.ndarray, reference: np.ndarray) -> float:
    """Area dominated by ``points`` (shape (P, 2), both columns minimised) up to ``reference``: the union of
    their rectangles, swept in the first column."""
    inside = points[np.all(points < reference, axis=1)]
    area, ceiling = 0.0, reference[1]
    for x, y in sorted(map(tuple, inside)):
        if y < ceiling:
            area += (reference[0] - x) * (ceiling - y)
            ceiling = y
    return area


def test_non_dominated_keeps_exactly_the_rows_no_other_row_dominates():
    points = np.array([[1.0, 5.0], [2.0, 3.0], [3.0, 3.0], [2.0, 3.0], [4.0, 1.0], [5.0, 5.0]])
    assert non_dominated(points).tolist() == [0, 1, 4]
    assert hypervolume(points[[0, 1, 4]], np.array([6.0, 6.0])) == pytest.approx(5 * 1 + 4 * 2 + 2 * 2)


def test_the_nsga2_front_covers_a_grid_s_front_and_nothing_it_evaluated_dominates_it(tmp_path):
    """Speed against cost of transport over the amplitude and the damping: 120 evaluations of NSGA-II dominate
    at least 97 % of the hypervolume an 8 x 8 grid's front does (64 evaluations), and no evaluation of its own
    log dominates a point of its front."""
    grid = [(a, b) for a in np.linspace(*BOX["drive.A"], 8) for b in np.geomspace(*BOX["joints.b"], 8)]
    rows = simulate_batch([BASE.updated({"drive.A": float(a), "joints.b": float(b)}) for a, b in grid])
    moving = rows[(rows["mean_speed"] > 0) & (rows["max_rod_angle"] <= np.pi / 2)]
    grid_points = np.column_stack([-moving["mean_speed"], moving["cost_of_transport"]])
    grid_front = grid_points[non_dominated(grid_points)]
    problem = make_pareto_problem(BASE, list(BOX), OBJECTIVES, bounds=BOX, popsize=12)
    report = run_pareto(problem, tmp_path / "front", max_evals=120, progress=False)
    assert report.generations == 10 and report.evaluations == 120
    front = np.array([[-p["objectives"]["mean_speed"], p["objectives"]["cost_of_transport"]] for p in report.front])
    reference = np.array([0.0, grid_points[:, 1].max()])
    assert hypervolume(front, reference) >= 0.97 * hypervolume(grid_front, reference)
    logged = [r for r in _records(tmp_path / "front") if r["feasible"]]
    every = np.array([[-r["objectives"]["mean_speed"], r["objectives"]["cost_of_transport"]] for r in logged])
    for point in front:
        assert not np.any(np.all(every <= point, axis=1) & np.any(every < point, axis=1))
    # the table and a config per point, which simulate reproduces
    lines = (tmp_path / "front" / "front.csv").read_text().splitlines()
    assert len(lines) == 1 + len(report.front) and lines[0].startswith("point,eval,drive.A,joints.b,mean_speed")
    again = simulate(load_config(tmp_path / "front" / "points" / "point_000.toml"))
    assert again.metrics.mean_speed == report.front[0]["objectives"]["mean_speed"]
    assert report.extremes()["mean_speed"] is report.front[0]  # sorted by the first objective, best first


def test_every_front_point_meets_the_constraints_and_processes_give_the_serial_log(tmp_path, capsys):
    args = ["pareto", *SHORT_SET, "--objectives", "mean_speed,peak_joint_power", "--vary", "drive.A,joints.b"]
    args += ["--bounds", "drive.A=0.4:1.6", "--bounds", "joints.b=5:100", "--constraint", "rms_joint_torque<=9.5"]
    args += ["--popsize", "8", "--max-evals", "32", "--quiet", "--json"]
    assert main([*args, "--workers", "1", "--out", str(tmp_path / "serial")]) == 0
    assert main([*args, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    serial, pool = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    records = _records(tmp_path / "serial")
    assert records == _records(tmp_path / "pool") and serial["front"] == pool["front"]
    assert any(not r["feasible"] for r in records if r["status"] == "ok")  # the bound cuts the box
    front_evals = {p["eval"] for p in serial["front"]}
    for r in records:
        if r["eval"] in front_evals:
            assert r["rms_joint_torque"] <= 9.5 and r["feasible"]
    assert main(["plot", str(tmp_path / "serial"), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "pareto_front.png").stat().st_size > 10_000


def test_a_resumed_search_after_a_torn_log_ends_as_an_uninterrupted_one(tmp_path, capsys):
    args = ["pareto", *SHORT_SET, "--objectives", "mean_speed,cost_of_transport", "--vary", "drive.A,joints.b"]
    args += ["--bounds", "drive.A=0.4:1.6", "--bounds", "joints.b=5:100", "--popsize", "8", "--quiet", "--json"]
    assert main([*args, "--max-evals", "32", "--out", str(tmp_path / "whole")]) == 0
    assert main([*args, "--max-evals", "16", "--out", str(tmp_path / "part")]) == 0
    capsys.readouterr()
    log = tmp_path / "part" / "evaluations.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:11]) + lines[11][:40])  # killed while writing evaluation 12
    assert main([*args, "--max-evals", "32", "--out", str(tmp_path / "part")]) == 2  # without --resume: refused
    assert main([*args, "--max-evals", "32", "--out", str(tmp_path / "part"), "--resume"]) == 0
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert summary["computed"] == 32 - 11
    assert _records(tmp_path / "part") == _records(tmp_path / "whole")
    assert (tmp_path / "part" / "front.csv").read_bytes() == (tmp_path / "whole" / "front.csv").read_bytes()


BAD = [
    (["--objectives", "mean_speed"], "give two or more"),
    (["--objectives", "mean_speed,speed"], "unknown objective 'speed'"),
    (["--objectives", "mean_speed,mean_speed"], "mean_speed is given more than once"),
    (["--objectives", "mean_speed,cost_of_transport", "--popsize", "7"], "--popsize 7: must be an even number"),
    (["--objectives", "mean_speed,cost_of_transport", "--max-evals", "10"], "must be at least one generation"),
    (["--objectives", "mean_speed,cost_of_transport", "--constraint", "torque<=3"], "unknown metric 'torque'"),
    (["--objectives", "mean_speed,cost_of_transport", "--vary", "body.N"], "only real-valued keys"),
    (["--objectives", "mean_speed,cost_of_transport", "--resume"], "holds no Pareto search"),
]


@pytest.mark.parametrize(("extra", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_before_anything_is_written(extra, message, tmp_path, capsys):
    out = tmp_path / "front"
    code = main(["pareto", *SHORT_SET, *extra, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_a_start_point_seeds_the_first_generation(tmp_path):
    start = {"drive.A": 1.1, "joints.b": 20.0}
    problem = make_pareto_problem(BASE, list(BOX), OBJECTIVES, bounds=BOX, popsize=8, start=start)
    run_pareto(problem, tmp_path / "seeded", max_evals=8, progress=False)
    first = _records(tmp_path / "seeded")[0]
    assert first["params"] == pytest.approx(start, rel=1e-12)
    assert first["objectives"]["mean_speed"] == simulate(BASE.updated(start)).metrics.mean_speed
