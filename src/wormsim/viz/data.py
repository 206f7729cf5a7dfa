"""Reading what the figures show: run directories, scan stores, optimisation logs.

Every reader raises :class:`~wormsim.errors.ConfigError` with a one-line message for input it
cannot use, so the command line reports it and exits with status 2 before writing anything.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr

from wormsim.errors import ConfigError
from wormsim.params import Params
from wormsim.result import RESULT_FILE

SCAN_ATTR = "wormsim_scan"
EVALUATIONS_FILE = "evaluations.jsonl"
OPTIMIZE_FILE = "optimize.json"
PARETO_FILE = "pareto.json"

Kind = Literal["run", "scan", "optimisation", "pareto"]

_RUN_VARIABLES = ("x", "z", "contact_state", "normal_force", "friction_force", "com_x")


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0] if lines else ''}"


def classify(path: Path) -> Kind:
    """What ``path`` holds: ``"run"`` (a directory with ``result.nc``), ``"scan"`` (a Zarr store
    with the ``wormsim_scan`` attribute), ``"pareto"`` (a directory with ``pareto.json`` and
    ``evaluations.jsonl``) or ``"optimisation"`` (a directory with ``evaluations.jsonl``).

    Raises
    ------
    ConfigError
        ``path`` does not exist or is none of these.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{str(path)!r} does not exist")
    if path.is_dir():
        if (path / RESULT_FILE).is_file():
            return "run"
        if (path / PARETO_FILE).is_file() and (path / EVALUATIONS_FILE).is_file():
            return "pareto"
        if (path / EVALUATIONS_FILE).is_file():
            return "optimisation"
        if _looks_like_zarr(path):
            open_scan(path)  # raises when it is a Zarr store but not a scan
            return "scan"
    raise ConfigError(f"{str(path)!r} is not a run directory, scan store or optimisation log")


def _looks_like_zarr(path: Path) -> bool:
    return any((path / name).is_file() for name in ("zarr.json", ".zgroup", ".zmetadata", ".zattrs"))


def open_run(path: Path) -> xr.Dataset:
    """The Dataset of a run directory written by ``wormsim simulate --out`` (loaded into memory).

    Raises
    ------
    ConfigError
        No such directory, no ``result.nc`` in it, or a file that is not a wormsim result.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"run directory {str(path)!r} does not exist")
    nc = path / RESULT_FILE if path.is_dir() else path
    if not nc.is_file():
        raise ConfigError(f"{str(path)!r} is not a run directory (no {RESULT_FILE} in it)")
    try:
        with xr.open_dataset(nc, engine="netcdf4") as ds:
            ds = ds.load()
    except Exception as exc:  # netCDF4/h5py raise many kinds
        raise ConfigError(f"{str(nc)!r} cannot be read as NetCDF: {_first_line(exc)}") from None
    missing = [name for name in _RUN_VARIABLES if name not in ds]
    if missing or "config_toml" not in ds.attrs or ds.sizes.get("time", 0) < 2:
        raise ConfigError(f"{str(nc)!r} is not a wormsim result (missing {', '.join(missing) or 'attributes'})")
    return ds


def run_params(ds: xr.Dataset) -> Params:
    """The :class:`~wormsim.params.Params` of a run, from its ``config_toml`` attribute."""
    try:
        return Params.from_dict(tomllib.loads(ds.attrs["config_toml"]))
    except (KeyError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"the run's config cannot be read: {_first_line(exc)}") from None


def run_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """The run's metrics (``metrics_json`` attribute) as a dict."""
    try:
        return dict(json.loads(ds.attrs["metrics_json"]))
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"the run's metrics cannot be read: {_first_line(exc)}") from None


def open_scan(path: Path) -> xr.Dataset:
    """A scan store (Zarr, with the ``wormsim_scan`` attribute), loaded into memory.

    Uses :func:`wormsim.search.open_scan` when the search package provides it.

    Raises
    ------
    ConfigError
        Not a Zarr store, or a store that is not a wormsim scan.
    """
    try:
        from wormsim.search import open_scan as search_open_scan  # type: ignore[attr-defined]
    except ImportError:
        search_open_scan = None
    if search_open_scan is not None:
        ds = search_open_scan(path)
    else:
        path = Path(path)
        if not path.exists():
            raise ConfigError(f"scan store {str(path)!r} does not exist")
        try:
            ds = xr.open_zarr(path)
        except Exception as exc:  # zarr raises many kinds
            raise ConfigError(f"{str(path)!r} is not a Zarr store: {_first_line(exc)}") from None
        if SCAN_ATTR not in ds.attrs:
            raise ConfigError(f"{str(path)!r} is a Zarr store but not a wormsim scan (no {SCAN_ATTR} attribute)")
    if "mean_speed" not in ds or not ds["mean_speed"].dims:
        raise ConfigError(f"scan store {str(path)!r} has no mean_speed over scanned keys")
    return ds.load()


FAILED_SCORE = 1e6
"""What the optimiser scores a failed evaluation with (``wormsim optimize``)."""


def _objective_value(row: dict[str, Any], name: str) -> float:
    """The objective metric of one logged evaluation, NaN if it failed.

    The log's ``objective`` is the value the optimiser minimised (minus the mean speed when that
    is maximised, 10^6 for a failure), so the metric's own column is preferred.
    """
    status = str(row.get("status", "ok"))
    if status not in ("ok", "") or row.get("feasible") is False or ("objective" in row and row["objective"] is None):
        return math.nan  # failed, or infeasible (the optimiser scored it as a failure)
    value = row.get(name)
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        value = row.get("objective")
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return math.nan
    value = float(value)
    return value if math.isfinite(value) and abs(value) < FAILED_SCORE else math.nan


@dataclass(frozen=True)
class OptimisationLog:
    """An optimisation's evaluations, in order.

    Attributes
    ----------
    evaluation : ndarray, shape (E,)
        Evaluation numbers.
    objective : ndarray, shape (E,)
        The objective metric, e.g. the mean speed in m/s (NaN where the evaluation failed).
    status : list of str, length E
    params : list of dict
        The parameters of each evaluation.
    objective_name : str
        ``"mean_speed"`` (maximised) or ``"cost_of_transport"`` (minimised) or another metric.
    maximise : bool
    method : str
    """

    evaluation: np.ndarray
    objective: np.ndarray
    status: list[str]
    params: list[dict[str, Any]]
    objective_name: str
    maximise: bool
    method: str


def read_optimisation_log(path: Path) -> OptimisationLog:
    """Read ``evaluations.jsonl`` (and ``optimize.json``, if present) of an optimisation directory.

    Raises
    ------
    ConfigError
        Missing file, a line that is not a JSON object with ``eval`` and ``objective``, or no evaluations.
    """
    path = Path(path)
    log = path / EVALUATIONS_FILE
    if not log.is_file():
        raise ConfigError(f"{str(path)!r} is not an optimisation log (no {EVALUATIONS_FILE} in it)")
    spec: dict[str, Any] = {}
    spec_file = path / OPTIMIZE_FILE
    if spec_file.is_file():
        try:
            spec = dict(json.loads(spec_file.read_text(encoding="utf-8")))
        except (OSError, ValueError, TypeError) as exc:
            raise ConfigError(f"{str(spec_file)!r} is not valid JSON: {_first_line(exc)}") from None
    rows = []
    try:
        lines = log.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{str(log)!r} cannot be read: {_first_line(exc)}") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            if not isinstance(row, dict) or "eval" not in row or "objective" not in row:
                raise ValueError("expected an object with 'eval' and 'objective'")
        except ValueError as exc:
            raise ConfigError(f"{str(log)!r}, line {number}: {_first_line(exc)}") from None
        rows.append(row)
    if not rows:
        raise ConfigError(f"{str(log)!r} holds no evaluations")
    name = str(spec.get("objective", "mean_speed"))
    objective = np.array([_objective_value(r, name) for r in rows])
    return OptimisationLog(
        evaluation=np.array([int(r["eval"]) for r in rows]),
        objective=objective,
        status=[str(r.get("status", "")) for r in rows],
        params=[dict(r.get("params") or {}) for r in rows],
        objective_name=name,
        maximise=name != "cost_of_transport",
        method=str(spec.get("method", "")),
    )


@dataclass(frozen=True)
class ParetoLog:
    """A Pareto search's evaluations and front.

    Attributes
    ----------
    objectives : tuple of str
    senses : tuple of str
        ``"max"`` or ``"min"`` per objective.
    values : ndarray, shape (E, k)
        Each evaluation's objectives (NaN where it failed).
    feasible : ndarray of bool, shape (E,)
        Whether it met every constraint.
    front : ndarray of int
        Rows of ``values`` on the front (the non-dominated feasible ones), sorted by the first objective.
    constraints : tuple of str
    """

    objectives: tuple[str, ...]
    senses: tuple[str, ...]
    values: np.ndarray
    feasible: np.ndarray
    front: np.ndarray
    constraints: tuple[str, ...]


def read_pareto_log(path: Path) -> ParetoLog:
    """Read ``pareto.json`` and ``evaluations.jsonl`` of a Pareto search directory.

    Raises
    ------
    ConfigError
        A missing or unreadable file, or no evaluations.
    """
    from wormsim.search._pareto import non_dominated

    path = Path(path)
    try:
        spec = dict(json.loads((path / PARETO_FILE).read_text(encoding="utf-8")))
        objectives = tuple(spec["objectives"])
        senses = tuple(spec["senses"])
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"{str(path / PARETO_FILE)!r} is not a Pareto search's: {_first_line(exc)}") from None
    rows = []
    try:
        lines = (path / EVALUATIONS_FILE).read_text(encoding="utf-8").splitlines()
        for line in lines:
            if line.strip():
                rows.append(dict(json.loads(line)))
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(f"{str(path / EVALUATIONS_FILE)!r} cannot be read: {_first_line(exc)}") from None
    if not rows:
        raise ConfigError(f"{str(path / EVALUATIONS_FILE)!r} holds no evaluations")
    values = np.array([[(r.get("objectives") or {}).get(o, math.nan) for o in objectives] for r in rows], dtype=float)
    feasible = np.array([bool(r.get("feasible")) for r in rows])
    rows_ok = np.flatnonzero(feasible & np.all(np.isfinite(values), axis=1))
    signs = np.array([-1.0 if s == "max" else 1.0 for s in senses])
    front = rows_ok[non_dominated(values[rows_ok] * signs)] if rows_ok.size else rows_ok
    front = front[np.argsort(values[front, 0] * signs[0], kind="stable")]
    return ParetoLog(objectives, senses, values, feasible, front, tuple(spec.get("constraints") or ()))
