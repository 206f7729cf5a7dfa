"""Gait optimisation: bounded Nelder-Mead (scipy) and CMA-ES (cma), logged and resumable.

Both optimisers work in unit coordinates ``u in [0, 1]^d`` (``x = lo + u (hi - lo)``), so keys
with very different scales (k in N m/rad, theta in rad) are treated alike.  Every evaluation
is appended to ``evaluations.jsonl`` as it finishes, numbered in the order the optimiser asked
for it.  Both optimisers are deterministic, so a resumed run asks for the same points again: the
logged ones are answered from the log (their parameters must match exactly) and only the rest
are simulated.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from wormsim.batch import COLUMNS, run_fast_metrics
from wormsim.config import config_toml, save_config
from wormsim.errors import ConfigError
from wormsim.gaits import GAIT_RANGES
from wormsim.io import atomic_write_bytes
from wormsim.params import Params, key_kind, key_value
from wormsim.search._constraints import (
    Constraint,
    check_reachable,
    constraint_record,
    parse_constraint,
    parse_constraints,
    total_violation,
)
from wormsim.search._executors import Executor, SerialExecutor
from wormsim.search._grid import kind_words

METHODS = ("nelder-mead", "cma")
OBJECTIVES = ("mean_speed", "mean_ground_speed", "cost_of_transport")
MAXIMISED = ("mean_speed", "mean_ground_speed")
"""The objectives maximised (speeds, m/s); the others are minimised."""
PENALTY = 1e6
"""What the optimiser sees for an evaluation that failed (diverged, inaccurate, folded past ``max_rod_angle``, or
not moving forward)."""
INFEASIBLE = 1e5
"""What the optimiser sees for a gait that breaks a ``--constraint``, plus its relative violation
(:func:`~wormsim.search._constraints.total_violation`, capped below ``PENALTY - INFEASIBLE``): above every feasible
gait's objective, below every failed evaluation (the feasibility-first rule of :mod:`wormsim.search._constraints`)."""
LOG_NAME = "evaluations.jsonl"
SPEC_NAME = "optimize.json"
BEST_NAME = "best.toml"
SUMMARY_NAME = "summary.json"
INITIAL_STEP = 0.4
"""Nelder-Mead's initial simplex: this step in ``z`` from the start (about 0.2 of a key's range mid-range)."""
CMA_SIGMA0 = 0.2
"""CMA-ES's initial step size, in unit coordinates."""


@dataclass(frozen=True)
class Problem:
    """What is optimised, within which bounds, from where, and how.

    Attributes
    ----------
    base : Params
        The config of every evaluation, but for the varied keys.
    keys : tuple of str
        The varied config keys.
    lower, upper : tuple of float
        Their bounds, shape (d,).
    start : tuple of float
        The start point, shape (d,), within the bounds.
    objective : str
        ``"mean_speed"`` (along x) or ``"mean_ground_speed"`` (in the ground plane, for snakes and sidewinders),
        maximised, or ``"cost_of_transport"``, minimised.
    method : str
        ``"nelder-mead"`` or ``"cma"``.
    seed : int
        CMA-ES's random seed (>= 1).
    popsize : int or None
        CMA-ES's population (None: cma's default).
    max_rod_angle : float or None
        Feasibility, rad: a gait whose rods turn further than this from +x (``pi / 2``: the body
        folds back over itself or tumbles) counts as failed.  None: no limit.
    constraints : tuple of Constraint
        Bounds on metrics the result must meet (``peak_joint_torque <= 40``), by the feasibility-first rule.
    """

    base: Params
    keys: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    start: tuple[float, ...]
    objective: str = "mean_speed"
    method: str = "nelder-mead"
    seed: int = 1
    popsize: int | None = None
    max_rod_angle: float | None = math.pi / 2
    constraints: tuple[Constraint, ...] = ()

    def spec(self) -> dict[str, Any]:
        """JSON-ready description; a resumed run must have the same one (``constraints`` only when there are any,
        so that a run logged before constraints existed resumes)."""
        extra = {"constraints": [c.text for c in self.constraints]} if self.constraints else {}
        return {
            **extra,
            "method": self.method,
            "objective": self.objective,
            "keys": list(self.keys),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "start": list(self.start),
            "seed": self.seed,
            "popsize": self.popsize,
            "max_rod_angle": self.max_rod_angle,
            "base_config": config_toml(self.base),
        }

    def from_unit(self, u: Sequence[float]) -> tuple[float, ...]:
        """Config values at unit coordinates ``u`` (clipped to [0, 1])."""
        return tuple(
            float(lo + min(1.0, max(0.0, float(ui))) * (hi - lo))
            for lo, hi, ui in zip(self.lower, self.upper, u, strict=True)
        )

    def to_unit(self, x: Sequence[float]) -> np.ndarray:
        """Unit coordinates of config values ``x``, shape (d,)."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        return (np.asarray(x, dtype=float) - lo) / (hi - lo)

    def params(self, x: Sequence[float]) -> Params:
        """The config with the varied keys set to ``x``."""
        return self.base.updated(dict(zip(self.keys, x, strict=True)))


def make_problem(
    base: Params,
    keys: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    start: Mapping[str, float] | None = None,
    objective: str = "mean_speed",
    method: str = "nelder-mead",
    seed: int = 1,
    popsize: int | None = None,
    max_rod_angle: float | None = math.pi / 2,
    constraints: Sequence[str | Constraint] = (),
) -> Problem:
    """Check the pieces of an optimisation and assemble its :class:`Problem`.

    ``bounds`` default to :data:`wormsim.gaits.GAIT_RANGES` for the paper's five keys; other
    keys need bounds.  ``start`` defaults to the values in ``base``.  ``constraints``: ``"METRIC<=VALUE"``,
    ``"METRIC>=VALUE"`` or :class:`~wormsim.search._constraints.Constraint`.

    Raises
    ------
    ConfigError
        Unknown, repeated or non-float keys, missing, empty or inverted bounds, bounds for a key
        not varied, a start outside the bounds, an unknown objective or method, a bad seed or
        population, a constraint on an unknown metric or one that no point of the box can meet.
    """
    parsed = tuple(c if isinstance(c, Constraint) else parse_constraint(c) for c in constraints)
    parse_constraints([c.text for c in parsed])  # none twice
    bounds = dict(bounds or {})
    keys = tuple(k.strip() for k in keys)
    if not keys or any(not k for k in keys):
        raise ConfigError("--vary: give one or more config keys separated by commas")
    for key in keys:
        if keys.count(key) > 1:
            raise ConfigError(f"--vary: {key} is given more than once")
        kind = key_kind(key)
        if kind != "float":
            raise ConfigError(f"--vary: {key} takes {kind_words(kind)} value; only real-valued keys can be optimised")
    for key in bounds:
        if key not in keys:
            raise ConfigError(f"--bounds {key}: not one of the varied keys ({', '.join(keys)})")
    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective {objective!r}: must be one of {', '.join(OBJECTIVES)}")
    if method not in METHODS:
        raise ConfigError(f"--method {method!r}: must be one of {', '.join(METHODS)}")
    if seed < 1:
        raise ConfigError(f"--seed {seed}: must be >= 1")
    if popsize is not None and popsize < 2:
        raise ConfigError(f"--popsize {popsize}: must be >= 2")
    if max_rod_angle is not None and not 0.0 < max_rod_angle <= math.pi:
        raise ConfigError(f"--max-rod-angle {math.degrees(max_rod_angle):g}: must be in (0, 180] degrees")
    lower, upper, x0 = [], [], []
    for key in keys:
        if key in bounds:
            lo, hi = bounds[key]
        elif key in GAIT_RANGES:
            lo, hi = GAIT_RANGES[key]
        else:
            raise ConfigError(f"--bounds: {key} has no default range; give --bounds {key}=LO:HI")
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ConfigError(f"--bounds {key}={lo:g}:{hi:g}: need finite LO < HI")
        if start is not None and key in start:
            value = float(start[key])
        else:  # the base's value; a key it leaves unset (a servo's limit, say) starts mid-range
            given = key_value(base, key)
            value = 0.5 * (lo + hi) if given is None else float(given)
        if not lo <= value <= hi:
            raise ConfigError(f"--bounds {key}={lo:g}:{hi:g} exclude the start value {key} = {value:g}")
        lower.append(float(lo))
        upper.append(float(hi))
        x0.append(value)
    middle = dict(zip(keys, x0, strict=True))
    for key in keys:  # every bound must give a valid config, the other keys at their start values
        for value in bounds.get(key) or GAIT_RANGES.get(key, ()):
            try:
                base.updated({**middle, key: value})
            except ConfigError as exc:
                raise ConfigError(f"--bounds {key}: {exc}") from None
    check_reachable(parsed, base, keys, upper)
    problem = Problem(
        base, keys, tuple(lower), tuple(upper), tuple(x0), objective, method, seed, popsize, max_rod_angle, parsed
    )
    problem.params(problem.start)  # the start must be a valid config
    return problem


def parse_bounds(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["KEY=LO:HI", ...]`` to ``{key: (lo, hi)}``."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        key, sep, body = item.partition("=")
        parts = body.split(":")
        if not sep or len(parts) != 2:
            raise ConfigError(f"--bounds {item!r}: expected KEY=LO:HI")
        try:
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise ConfigError(f"--bounds {item!r}: LO and HI must be numbers") from None
        key = key.strip()
        key_kind(key)
        if key in out:
            raise ConfigError(f"--bounds: {key} is given more than once")
        out[key] = (lo, hi)
    return out


def feasible(row: Mapping[str, Any], max_rod_angle: float | None) -> bool:
    """Whether a batch row's gait keeps its rods within ``max_rod_angle`` of +x (None: always)."""
    return max_rod_angle is None or bool(row["max_rod_angle"] <= max_rod_angle)


def objective_value(row: Mapping[str, Any], objective: str, max_rod_angle: float | None = None) -> float | None:
    """The value to minimise for a batch row, or None for a failed or infeasible evaluation.

    The speeds (:data:`MAXIMISED`) are negated (so minimising maximises them); ``cost_of_transport`` counts
    only for gaits that move forward.
    """
    if row["status"] != "ok" or not feasible(row, max_rod_angle):
        return None
    if objective in MAXIMISED:
        return -float(row[objective])
    if not row["mean_speed"] > 0 or not math.isfinite(row["cost_of_transport"]):
        return None
    return float(row["cost_of_transport"])


def score(row: Mapping[str, Any], problem: Problem) -> float:
    """What the optimiser is given for a batch row (it minimises): the objective (:func:`objective_value`) of a
    gait that meets every constraint, :data:`INFEASIBLE` plus the relative violation for one that does not,
    :data:`PENALTY` for a failed evaluation."""
    value = objective_value(row, problem.objective, problem.max_rod_angle)
    if row["status"] != "ok" or not feasible(row, problem.max_rod_angle):
        return PENALTY
    violation = total_violation(row, problem.constraints)
    if violation > 0.0:
        return INFEASIBLE + min(violation, 0.5 * (PENALTY - INFEASIBLE))
    return PENALTY if value is None else value


def evaluate_candidate(task: tuple[Params, tuple[str, ...], tuple[float, ...]]) -> dict[str, Any]:
    """One evaluation ``task = (base, keys, values)``: the fast integrator's metrics row.

    A combination that is not a valid config (``ground.mu0 < ground.mu`` inside a box over both,
    say) gives a row with status ``invalid`` and the reason, which the optimiser scores as failed.
    """
    base, keys, values = task
    try:
        params = base.updated(dict(zip(keys, values, strict=True)))
    except ConfigError as exc:
        row: dict[str, Any] = {name: math.nan for name in COLUMNS}
        row.update(status="invalid", message=f"not a valid config: {exc}", n_steps=0)
        row.update(stick_events=0, slip_events=0, contact_switches=0)
        return row
    return run_fast_metrics(params)


class EvaluationLog:
    """The append-only log ``evaluations.jsonl``: one JSON object per finished evaluation.

    Each line is written whole and flushed to disk before the next; a line torn by a crash is
    cut off when the log is opened again.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.records: dict[int, dict[str, Any]] = {}
        if path.exists():
            raw = path.read_bytes()
            good = raw[: raw.rfind(b"\n") + 1]  # drop a torn last line
            for number, line in enumerate(good.decode("utf-8", errors="replace").splitlines(), start=1):
                if not line.strip():
                    continue
                try:
                    record = json.loads(line)
                    self.records[int(record["eval"])] = record
                except (ValueError, KeyError, TypeError):
                    raise ConfigError(f"{path}: line {number} is not an evaluation record; fix or remove it") from None
            if len(good) != len(raw):
                with open(path, "r+b") as f:
                    f.truncate(len(good))

    def append(self, record: dict[str, Any]) -> None:
        """Append one evaluation's record as a JSON line, flushed to disk before returning."""
        line = json.dumps(record, allow_nan=False) + "\n"
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
        self.records[int(record["eval"])] = record


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return _clean(value.item())
    return value


class _BudgetExhausted(Exception):
    """The optimiser asked for more evaluations than ``max_evals``."""


class ReplayingEvaluator:
    """Answers a search's requests in order, from the log where it can, else by simulation: the evaluation
    numbering and replay that make a deterministic search resumable (Nelder-Mead, CMA-ES, NSGA-II).

    ``keys``, ``base`` and ``from_unit`` place a request; ``describe(row)`` gives the search's own fields of a
    new record (its objective, feasibility, ...), stored before the metrics.
    """

    def __init__(
        self,
        base: Params,
        keys: tuple[str, ...],
        from_unit: Callable[[Sequence[float]], tuple[float, ...]],
        log: EvaluationLog,
        executor: Executor,
        max_evals: int,
        describe: Callable[[Mapping[str, Any]], dict[str, Any]],
    ) -> None:
        self.base, self.keys, self.from_unit = base, keys, from_unit
        self.log = log
        self.executor = executor
        self.max_evals = max_evals
        self.describe = describe
        self.count = 0
        self.computed = 0
        self.progress: Any = None

    def records(self, units: Sequence[Sequence[float]]) -> list[dict[str, Any]]:
        """The records of the evaluations at unit coordinates ``units``, in order.

        Raises
        ------
        ConfigError
            A logged evaluation of the same number was elsewhere (the log is another search's).
        """
        xs = [self.from_unit(u) for u in units]
        if self.count + len(xs) > self.max_evals:
            raise _BudgetExhausted
        numbers = list(range(self.count, self.count + len(xs)))
        self.count += len(xs)
        results: dict[int, dict[str, Any]] = {}
        missing = []
        for n, x in zip(numbers, xs, strict=True):
            record = self.log.records.get(n)
            if record is None:
                missing.append((n, x))
                continue
            logged = tuple(record["params"][k] for k in self.keys)
            if logged != x:
                raise ConfigError(
                    f"{self.log.path}: evaluation {n} was at {logged}, but this run asks for {x}; "
                    "the log belongs to a different search"
                )
            results[n] = record
        tasks = [(self.base, self.keys, x) for _, x in missing]
        for position, row in self.executor.imap_unordered(evaluate_candidate, tasks):
            n, x = missing[position]
            record = {"eval": n, "params": dict(zip(self.keys, x, strict=True)), **self.describe(row)}
            record.update({k: _clean(v) for k, v in row.items()})
            self.log.append(record)
            self.computed += 1
            results[n] = record
            if self.progress is not None:
                self.progress.update()
        return [results[n] for n in numbers]


class _Evaluator(ReplayingEvaluator):
    """The single-objective optimisers' evaluator: records scored (:func:`score`), the best and the closest kept."""

    def __init__(self, problem: Problem, log: EvaluationLog, executor: Executor, out: Path, max_evals: int) -> None:
        super().__init__(problem.base, problem.keys, problem.from_unit, log, executor, max_evals, self._describe)
        self.problem = problem
        self.out = out
        self.best: dict[str, Any] | None = None
        self.closest: dict[str, Any] | None = None
        """The evaluation least far from the constraints (the best's when one meets them all)."""

    def _describe(self, row: Mapping[str, Any]) -> dict[str, Any]:
        problem = self.problem
        violation = total_violation(row, problem.constraints) if row["status"] == "ok" else math.inf
        meets = feasible(row, problem.max_rod_angle) and violation == 0.0
        record: dict[str, Any] = {
            "objective": objective_value(row, problem.objective, problem.max_rod_angle) if meets else None,
            "feasible": meets,
        }
        if problem.constraints:  # how far the evaluation is from each constraint
            record["constraints"] = constraint_record(row, problem.constraints)
            record["violation"] = violation if math.isfinite(violation) else None
        record["score"] = score(row, problem)
        return record

    def __call__(self, units: Sequence[Sequence[float]]) -> list[float]:
        records = self.records(units)
        for record in records:
            self._consider(record)
        return [self._score(record) for record in records]

    def _score(self, record: dict[str, Any]) -> float:
        """The logged score, or (a record logged before scores were) the objective or the penalty."""
        if "score" in record:
            return float(record["score"])
        return PENALTY if record["objective"] is None else float(record["objective"])

    def _consider(self, record: dict[str, Any]) -> None:
        violation = record.get("violation")
        if violation is not None and (self.closest is None or violation < self.closest["violation"]):
            self.closest = record
        if record["objective"] is None:
            return
        if self.best is None or record["objective"] < self.best["objective"]:
            self.best = record
            x = tuple(record["params"][k] for k in self.problem.keys)
            save_config(self.problem.params(x), self.out / BEST_NAME)


@dataclass(frozen=True)
class OptimizationReport:
    """What :func:`run_optimization` found.

    Attributes
    ----------
    best_params : dict or None
        The best varied values (None if every evaluation failed).
    best_objective : float or None
        Mean speed (m/s) or cost of transport at the best point.
    best_eval : int or None
        Its evaluation number.
    evaluations : int
        Evaluations in all (logged before plus computed now).
    computed : int
        Evaluations simulated by this call.
    message : str
        Why the optimiser stopped.
    wall_time_s : float
    best_constraints : dict or None
        With constraints: each one's metric value and violation (0) at the best point.
    closest : dict or None
        With constraints and no evaluation meeting them all: the least violating one's ``eval``, ``params``,
        ``violation`` (relative, summed) and ``constraints``.
    """

    best_params: dict[str, float] | None
    best_objective: float | None
    best_eval: int | None
    evaluations: int
    computed: int
    message: str
    wall_time_s: float
    best_constraints: dict[str, Any] | None = None
    closest: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The report as the JSON object of ``summary.json``."""
        out = {
            "best_params": self.best_params,
            "best_objective": self.best_objective,
            "best_eval": self.best_eval,
            "evaluations": self.evaluations,
            "computed": self.computed,
            "message": self.message,
            "wall_time_s": self.wall_time_s,
        }
        if self.best_constraints is not None or self.closest is not None:
            out["best_constraints"] = self.best_constraints
            out["closest"] = self.closest
        return out


def _nelder_mead(problem: Problem, evaluate: _Evaluator, max_evals: int) -> str:
    """scipy's Nelder-Mead on ``z`` with ``u = (1 - cos z) / 2``, so that the bounds hold smoothly.

    The transform (as in Matlab's fminsearchbnd) lets the simplex approach a bound without
    collapsing onto it, which clipping the points to the box would do.
    """
    from scipy.optimize import minimize

    u0 = problem.to_unit(problem.start)
    z0 = np.arccos(1.0 - 2.0 * np.clip(u0, 0.0, 1.0))
    d = len(u0)
    simplex = np.tile(z0, (d + 1, 1))
    for i in range(d):
        simplex[i + 1, i] += INITIAL_STEP if z0[i] + INITIAL_STEP <= np.pi else -INITIAL_STEP
    try:
        result = minimize(
            lambda z: evaluate([(1.0 - np.cos(z)) / 2.0])[0],
            z0,
            method="Nelder-Mead",
            options={"maxfev": max_evals, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-7},
        )
    except _BudgetExhausted:
        return f"stopped: --max-evals {max_evals} reached"
    return str(result.message)


def _cma(problem: Problem, evaluate: _Evaluator, max_evals: int) -> str:
    import cma

    d = len(problem.keys)
    options: dict[str, Any] = {"bounds": [[0.0] * d, [1.0] * d], "seed": problem.seed, "verbose": -9}
    if problem.popsize is not None:
        options["popsize"] = problem.popsize
    es = cma.CMAEvolutionStrategy(list(problem.to_unit(problem.start)), CMA_SIGMA0, options)
    while not es.stop():
        if evaluate.count + es.popsize > max_evals:  # CMA-ES evaluates whole populations: stop before one too many
            if evaluate.count == max_evals:
                return f"stopped: --max-evals {max_evals} reached"
            return (
                f"stopped early: {evaluate.count} of --max-evals {max_evals} evaluations, as the next population "
                f"of {es.popsize} would exceed it (CMA-ES evaluates whole populations)"
            )
        candidates = es.ask()
        es.tell(candidates, evaluate([list(c) for c in candidates]))
    return "converged: " + ", ".join(f"{k} = {v}" for k, v in es.stop().items())


def _closest(record: dict[str, Any] | None) -> dict[str, Any] | None:
    if record is None:
        return None
    keys = ("eval", "params", "violation", "constraints")
    return {k: record[k] for k in keys}


def prepare_search_folder(out: Path, spec_name: str, spec: dict[str, Any], resume: bool, what: str, same: str) -> None:
    """Check the folder ``out`` of a search (``what``: "an optimisation") against its ``spec`` and ``resume``, then
    create it and write the spec as ``spec_name``; ``same`` names what a resumed search must share.

    Raises
    ------
    ConfigError
        ``out`` is a file; holds this kind of search and ``resume`` is false, or another one (its spec differs);
        holds none and ``resume`` is true; is a non-empty folder of something else.
    """
    kind = what.split(" ", 1)[1]
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} exists and is not a directory")
    spec_path = out / spec_name
    if spec_path.exists():
        if not resume:
            raise ConfigError(
                f"--out {str(out)!r} already holds {what}; add --resume to continue it or choose another --out"
            )
        try:
            old = json.loads(spec_path.read_text("utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{spec_path}: unreadable ({exc})") from None
        if old != spec:
            changed = sorted(k for k in spec if old.get(k) != spec[k])
            raise ConfigError(
                f"--out {str(out)!r} holds a different {kind} ({', '.join(changed)} differ); --resume needs the "
                f"same {same}"
            )
    elif resume:
        raise ConfigError(f"--resume: {str(out)!r} holds no {kind} ({spec_name} is missing)")
    elif out.is_dir() and any(out.iterdir()):
        raise ConfigError(f"--out {str(out)!r} is a non-empty directory; choose a new or empty one")
    out.mkdir(parents=True, exist_ok=True)
    if not spec_path.exists():
        atomic_write_bytes(spec_path, (json.dumps(spec, indent=2) + "\n").encode("utf-8"))


def run_optimization(
    problem: Problem,
    out: str | PathLike[str],
    *,
    max_evals: int = 200,
    resume: bool = False,
    executor: Executor | None = None,
    progress: bool = True,
) -> OptimizationReport:
    """Optimise ``problem``, logging into the directory ``out``.

    Parameters
    ----------
    problem : Problem
    out : path-like
        Gets ``optimize.json`` (the problem), ``evaluations.jsonl`` (every evaluation, as it
        finishes), ``best.toml`` (the best config so far) and ``summary.json`` (at the end).
    max_evals : int
        Budget of evaluations, logged ones included (CMA-ES stops before a population that
        would exceed it).
    resume : bool
        Continue the optimisation logged in ``out`` (it must be the same problem).
    executor : Executor, optional
        Where to simulate (default: this process).  CMA-ES sends each population at once.

    Raises
    ------
    ConfigError
        ``out`` holds another optimisation, or holds one and ``resume`` is false, or holds none
        and ``resume`` is true, or ``max_evals < 1``.
    """
    from wormsim.progress import Progress

    start_time = time.perf_counter()
    if max_evals < 1:
        raise ConfigError(f"--max-evals {max_evals}: must be >= 1")
    out = Path(out)
    prepare_search_folder(
        out,
        SPEC_NAME,
        problem.spec(),
        resume,
        "an optimisation",
        "method, keys, bounds, start, objective, seed and config",
    )
    log = EvaluationLog(out / LOG_NAME)
    own = executor is None
    executor = executor or SerialExecutor()
    evaluate = _Evaluator(problem, log, executor, out, max_evals)
    already = min(len(log.records), max_evals)
    try:
        with Progress(
            max_evals, f"optimize ({problem.method})", "evaluation", initial=already, enabled=progress
        ) as bar:
            evaluate.progress = bar
            if problem.method == "nelder-mead":
                message = _nelder_mead(problem, evaluate, max_evals)
            else:
                message = _cma(problem, evaluate, max_evals)
    finally:
        if own:
            executor.close()
    best = evaluate.best
    sign = -1.0 if problem.objective in MAXIMISED else 1.0
    report = OptimizationReport(
        best_params=None if best is None else dict(best["params"]),
        best_objective=None if best is None else sign * best["objective"],
        best_eval=None if best is None else int(best["eval"]),
        evaluations=evaluate.count,
        computed=evaluate.computed,
        message=message,
        wall_time_s=time.perf_counter() - start_time,
        best_constraints=None if best is None else best.get("constraints"),
        closest=_closest(evaluate.closest) if best is None else None,
    )
    summary = {"objective": problem.objective, "method": problem.method, **report.to_dict()}
    atomic_write_bytes(out / SUMMARY_NAME, (json.dumps(summary, indent=2) + "\n").encode("utf-8"))
    return report
