"""Gait search: grid scans into resumable Zarr stores, and optimisers, on local processes or Dask."""

from wormsim.search._executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor, make_executor
from wormsim.search._grid import Axis, Grid, parse_axis
from wormsim.search._optimize import (
    EvaluationLog,
    OptimizationReport,
    Problem,
    make_problem,
    parse_bounds,
    run_optimization,
)
from wormsim.search._scan import ScanReport, evaluate_points, run_scan, scan_grid
from wormsim.search._store import open_scan

__all__ = [
    "Axis",
    "DaskExecutor",
    "EvaluationLog",
    "OptimizationReport",
    "Problem",
    "Executor",
    "Grid",
    "ProcessExecutor",
    "ScanReport",
    "SerialExecutor",
    "evaluate_points",
    "make_executor",
    "make_problem",
    "parse_bounds",
    "run_optimization",
    "open_scan",
    "parse_axis",
    "run_scan",
    "scan_grid",
]
