"""Multi-objective gait search: NSGA-II (pymoo) over config keys, logged and resumable, with constraints.

The trade-off a builder faces (a faster gait costs more energy and torque) is a front, not a point: NSGA-II
(Deb, Pratap, Agarwal & Meyarivan 2002, IEEE Trans. Evol. Comput. 6:182; pymoo's implementation) evolves a
population towards the non-dominated set of two or more objectives.  Each objective has its sense
(:data:`OBJECTIVE_SENSES`: speeds maximised, costs minimised).  Constraints (``--constraint``, the rods' angle
limit) enter as pymoo's inequality constraints ``g <= 0`` (each violation relative to its bound), which NSGA-II
handles by constraint domination (a feasible point dominates an infeasible one; two infeasible ones compare by
their violation): the feasibility-first rule of :mod:`wormsim.search._constraints`.  A failed evaluation
(diverged, inaccurate, an invalid config, or a cost of transport of a gait that does not move forward) breaks
one more constraint, by :data:`FAILED`.

As ``optimize``, every evaluation is appended to ``evaluations.jsonl`` as it finishes and NSGA-II is
deterministic for its seed, so a killed run resumed replays the logged evaluations and simulates only the rest.
After each generation the non-dominated set of all feasible evaluations so far is written, atomically: the table
``front.csv`` and a complete TOML config per point in ``points/``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from wormsim.config import config_toml
from wormsim.errors import ConfigError
from wormsim.io import atomic_write_bytes
from wormsim.params import Params
from wormsim.search._constraints import Constraint, constraint_record, parse_constraint, total_violation
from wormsim.search._executors import Executor, SerialExecutor
from wormsim.search._optimize import (
    LOG_NAME,
    EvaluationLog,
    ReplayingEvaluator,
    feasible,
    make_problem,
    prepare_search_folder,
)

OBJECTIVE_SENSES: dict[str, str] = {
    "mean_speed": "max",
    "mean_ground_speed": "max",
    "distance": "max",
    "cost_of_transport": "min",
    "actuator_work": "min",
    "actuator_positive_work": "min",
    "peak_joint_torque": "min",
    "rms_joint_torque": "min",
    "peak_joint_power": "min",
    "joint_positive_work": "min",
    "max_rod_angle": "min",
}
"""The objectives ``pareto`` takes and whether each is maximised or minimised."""
FAILED = 1e6
"""The violation of a failed evaluation's own constraint, and its objectives' values (to be minimised)."""
SPEC_NAME = "pareto.json"
FRONT_NAME = "front.csv"
POINTS_DIR = "points"
SUMMARY_NAME = "summary.json"
DEFAULT_POPSIZE = 20


@dataclass(frozen=True)
class ParetoProblem:
    """What ``pareto`` searches: the varied keys in their box, the objectives, the constraints and NSGA-II's
    settings (``popsize`` points a generation, ``seed``)."""

    base: Params
    keys: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    objectives: tuple[str, ...]
    constraints: tuple[Constraint, ...] = ()
    max_rod_angle: float | None = math.pi / 2
    seed: int = 1
    popsize: int = DEFAULT_POPSIZE
    start: tuple[float, ...] | None = None
    """A gait the first generation holds (the others drawn at random), e.g. a constrained optimum; None: all
    random."""

    def spec(self) -> dict[str, Any]:
        """JSON-ready description; a resumed run must have the same one."""
        return {
            "method": "nsga2",
            "objectives": list(self.objectives),
            "senses": [OBJECTIVE_SENSES[o] for o in self.objectives],
            "keys": list(self.keys),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "constraints": [c.text for c in self.constraints],
            "max_rod_angle": self.max_rod_angle,
            "seed": self.seed,
            "popsize": self.popsize,
            **({"start": list(self.start)} if self.start is not None else {}),
            "base_config": config_toml(self.base),
        }

    def first_generation(self) -> np.ndarray:
        """The first generation in unit coordinates (popsize, d): uniform at random for the seed, the start point
        (if any) in its first row."""
        rng = np.random.default_rng(self.seed)
        units = rng.random((self.popsize, len(self.keys)))
        if self.start is not None:
            lo, hi = np.asarray(self.lower), np.asarray(self.upper)
            units[0] = (np.asarray(self.start) - lo) / (hi - lo)
        return units

    def from_unit(self, u: Sequence[float]) -> tuple[float, ...]:
        """Config values at unit coordinates ``u`` (clipped to [0, 1])."""
        return tuple(
            float(lo + min(1.0, max(0.0, float(ui))) * (hi - lo))
            for lo, hi, ui in zip(self.lower, self.upper, u, strict=True)
        )

    def params(self, x: Sequence[float]) -> Params:
        return self.base.updated(dict(zip(self.keys, x, strict=True)))

    @property
    def n_constraints(self) -> int:
        """pymoo's inequality constraints: the failure's, the rods' angle limit (if any), then ``constraints``."""
        return 1 + (self.max_rod_angle is not None) + len(self.constraints)


def parse_objectives(text: str) -> tuple[str, ...]:
    """``"mean_speed,cost_of_transport"`` as a tuple; two or more known, distinct objectives.

    Raises
    ------
    ConfigError
    """
    names = tuple(name.strip() for name in text.split(","))
    for name in names:
        if name not in OBJECTIVE_SENSES:
            raise ConfigError(f"--objectives: unknown objective {name!r}; one of {', '.join(OBJECTIVE_SENSES)}")
        if names.count(name) > 1:
            raise ConfigError(f"--objectives: {name} is given more than once")
    if len(names) < 2:
        raise ConfigError("--objectives: give two or more, separated by commas (one is `wormsim optimize`'s job)")
    return names


def make_pareto_problem(
    base: Params,
    keys: Sequence[str],
    objectives: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    constraints: Sequence[str | Constraint] = (),
    max_rod_angle: float | None = math.pi / 2,
    seed: int = 1,
    popsize: int = DEFAULT_POPSIZE,
    start: Mapping[str, float] | None = None,
) -> ParetoProblem:
    """Check the pieces of a Pareto search (as :func:`~wormsim.search.make_problem` does its keys, bounds,
    constraints and seed) and assemble its :class:`ParetoProblem`.

    Raises
    ------
    ConfigError
    """
    objectives = parse_objectives(",".join(objectives))
    if popsize < 4 or popsize % 2:
        raise ConfigError(f"--popsize {popsize}: must be an even number >= 4")
    single = make_problem(
        base,
        keys,
        bounds=bounds,
        start=start,
        seed=seed,
        max_rod_angle=max_rod_angle,
        constraints=constraints,
        method="cma",
    )
    parsed = tuple(c if isinstance(c, Constraint) else parse_constraint(c) for c in constraints)
    return ParetoProblem(
        base,
        single.keys,
        single.lower,
        single.upper,
        objectives,
        parsed,
        max_rod_angle,
        seed,
        popsize,
        None if start is None else single.start,
    )


def objective_values(row: Mapping[str, Any], objectives: Sequence[str]) -> list[float] | None:
    """Each objective's value as measured (not negated), or None for a failed evaluation: not ok, a value that
    is not finite, or a cost of transport of a gait that does not move forward."""
    if row["status"] != "ok":
        return None
    values = []
    for name in objectives:
        value = _number(row.get(name))
        if not math.isfinite(value) or (name == "cost_of_transport" and not row["mean_speed"] > 0):
            return None
        values.append(value)
    return values


def constraint_values(row: Mapping[str, Any], problem: ParetoProblem, failed: bool) -> list[float]:
    """pymoo's ``g`` of an evaluation (feasible where every entry is <= 0): the failure's (0, or
    :data:`FAILED`), the rods' angle's ``(angle - limit) / limit``, each constraint's signed relative distance
    from its bound."""
    g = [FAILED if failed else 0.0]
    if problem.max_rod_angle is not None:
        angle = math.nan if failed else _number(row.get("max_rod_angle"))
        g.append((angle - problem.max_rod_angle) / problem.max_rod_angle if math.isfinite(angle) else FAILED)
    for c in problem.constraints:
        value = math.nan if failed else _number(row.get(c.metric))
        if not math.isfinite(value):
            g.append(FAILED)
            continue
        g.append(((value - c.bound) if c.sense == "<=" else (c.bound - value)) / c.scale)
    return g


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _describe(problem: ParetoProblem):
    def describe(row: Mapping[str, Any]) -> dict[str, Any]:
        values = objective_values(row, problem.objectives)
        violation = total_violation(row, problem.constraints) if values is not None else math.inf
        meets = values is not None and feasible(row, problem.max_rod_angle) and violation == 0.0
        record: dict[str, Any] = {
            "objectives": None if values is None else dict(zip(problem.objectives, values, strict=True)),
            "feasible": meets,
        }
        if problem.constraints:
            record["constraints"] = constraint_record(row, problem.constraints)
            record["violation"] = violation if math.isfinite(violation) else None
        return record

    return describe


def _fg(record: Mapping[str, Any], problem: ParetoProblem) -> tuple[list[float], list[float]]:
    """pymoo's ``f`` (minimised: maximised objectives negated) and ``g`` of a logged record."""
    values = record.get("objectives")
    failed = values is None
    if failed:
        f = [FAILED] * len(problem.objectives)
    else:
        f = [-values[o] if OBJECTIVE_SENSES[o] == "max" else values[o] for o in problem.objectives]
    return f, constraint_values(record, problem, failed)


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Indices of the rows of ``points`` (shape (P, k), every column minimised) that no other row dominates
    (no worse in every column and better in one), in row order; of equal rows the first."""
    keep = []
    for i in range(points.shape[0]):
        others = np.delete(points, i, axis=0)
        dominated = np.any(np.all(others <= points[i], axis=1) & np.any(others < points[i], axis=1))
        duplicate = np.any(np.all(points[:i] == points[i], axis=1))
        if not dominated and not duplicate:
            keep.append(i)
    return np.array(keep, dtype=int)


def front_records(records: Sequence[Mapping[str, Any]], problem: ParetoProblem) -> list[Mapping[str, Any]]:
    """The non-dominated set of the feasible records, sorted by the first objective (best first)."""
    good = [r for r in records if r.get("feasible")]
    if not good:
        return []
    points = np.array([_fg(r, problem)[0] for r in good])
    front = [good[i] for i in non_dominated(points)]
    return sorted(front, key=lambda r: _fg(r, problem)[0][0])


def write_front(out: Path, records: Sequence[Mapping[str, Any]], problem: ParetoProblem) -> list[Mapping[str, Any]]:
    """``front.csv`` and ``points/point_NNN.toml`` of the current front, atomically (the new points folder is
    written whole, then swapped in); returns the front."""
    front = front_records(records, problem)
    columns = ["point", "eval", *problem.keys, *problem.objectives, "status"]
    first = front[0] if front else {}
    metric_columns = [k for k in first if isinstance(first[k], (int, float)) and not isinstance(first[k], bool)]
    metric_columns = [k for k in metric_columns if k not in ("eval", *columns, "violation")]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns + metric_columns)
    staging = out / f".{POINTS_DIR}.new"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    for number, record in enumerate(front):
        x = tuple(record["params"][k] for k in problem.keys)
        row = [number, record["eval"], *x, *(record["objectives"][o] for o in problem.objectives), record["status"]]
        writer.writerow(row + [record[k] for k in metric_columns])
        (staging / f"point_{number:03d}.toml").write_text(config_toml(problem.params(x)), encoding="utf-8")
    old = out / f".{POINTS_DIR}.old"
    if old.exists():
        shutil.rmtree(old)
    if (out / POINTS_DIR).exists():
        (out / POINTS_DIR).rename(old)
    staging.rename(out / POINTS_DIR)
    if old.exists():
        shutil.rmtree(old)
    atomic_write_bytes(out / FRONT_NAME, buffer.getvalue().encode("utf-8"))
    return front


@dataclass(frozen=True)
class ParetoReport:
    """What :func:`run_pareto` found: the front's size and extremes, the evaluations, why it stopped."""

    front: list[dict[str, Any]]
    """Each front point's ``eval``, ``params`` and ``objectives``, sorted by the first objective (best first)."""
    evaluations: int
    computed: int
    generations: int
    message: str
    wall_time_s: float

    def extremes(self) -> dict[str, dict[str, Any]]:
        """For each objective, the front point best in it."""
        out: dict[str, dict[str, Any]] = {}
        for name, sense in ((o, OBJECTIVE_SENSES[o]) for o in (self.front[0]["objectives"] if self.front else {})):
            pick = max if sense == "max" else min
            out[name] = pick(self.front, key=lambda p, name=name: p["objectives"][name])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "front_size": len(self.front),
            "front": self.front,
            "extremes": self.extremes(),
            "evaluations": self.evaluations,
            "computed": self.computed,
            "generations": self.generations,
            "message": self.message,
            "wall_time_s": self.wall_time_s,
        }


def run_pareto(
    problem: ParetoProblem,
    out: str | PathLike[str],
    *,
    max_evals: int = 400,
    resume: bool = False,
    executor: Executor | None = None,
    progress: bool = True,
) -> ParetoReport:
    """NSGA-II on ``problem``, logging into the directory ``out``, for at most ``max_evals`` evaluations (whole
    generations of ``problem.popsize``).

    ``out`` gets ``pareto.json`` (the problem), ``evaluations.jsonl`` (every evaluation, as it finishes),
    ``front.csv`` and ``points/`` (the front so far, after each generation) and ``summary.json`` (at the end).

    Raises
    ------
    ConfigError
        ``out`` holds another search, or holds this one and ``resume`` is false, or none and ``resume`` is
        true; ``max_evals`` below one generation.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem as PymooProblem
    from pymoo.problems.static import StaticProblem

    from wormsim.progress import Progress

    start_time = time.perf_counter()
    if max_evals < problem.popsize:
        raise ConfigError(f"--max-evals {max_evals}: must be at least one generation (--popsize {problem.popsize})")
    out = Path(out)
    prepare_search_folder(
        out,
        SPEC_NAME,
        problem.spec(),
        resume,
        "a Pareto search",
        "objectives, keys, bounds, constraints, seed, population and config",
    )
    log = EvaluationLog(out / LOG_NAME)
    own = executor is None
    executor = executor or SerialExecutor()
    evaluator = ReplayingEvaluator(
        problem.base, problem.keys, problem.from_unit, log, executor, max_evals, _describe(problem)
    )
    d = len(problem.keys)
    space = PymooProblem(
        n_var=d, n_obj=len(problem.objectives), n_ieq_constr=problem.n_constraints, xl=np.zeros(d), xu=np.ones(d)
    )
    algorithm = NSGA2(pop_size=problem.popsize, sampling=problem.first_generation())
    algorithm.setup(space, termination=("n_gen", 10**9), seed=problem.seed, verbose=False)
    records: list[dict[str, Any]] = []
    generations = 0
    message = f"stopped: the next generation would exceed --max-evals {max_evals}"
    try:
        with Progress(
            max_evals, "pareto (nsga2)", "evaluation", initial=min(len(log.records), max_evals), enabled=progress
        ) as bar:
            evaluator.progress = bar
            while True:
                population = algorithm.ask()
                if evaluator.count + len(population) > max_evals:
                    break
                batch = evaluator.records(population.get("X"))
                f, g = (np.array(a, dtype=float) for a in zip(*(_fg(r, problem) for r in batch), strict=True))
                Evaluator().eval(StaticProblem(space, F=f, G=g), population)
                algorithm.tell(infills=population)
                records += batch
                generations += 1
                write_front(out, records, problem)
    finally:
        if own:
            executor.close()
    front = write_front(out, records, problem)
    report = ParetoReport(
        front=[{k: r[k] for k in ("eval", "params", "objectives")} for r in front],
        evaluations=evaluator.count,
        computed=evaluator.computed,
        generations=generations,
        message=message,
        wall_time_s=time.perf_counter() - start_time,
    )
    summary = {"objectives": list(problem.objectives), **report.to_dict()}
    atomic_write_bytes(out / SUMMARY_NAME, (json.dumps(summary, indent=2) + "\n").encode("utf-8"))
    return report
