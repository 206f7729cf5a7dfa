"""Grid scans: every point of a full-factorial grid with the fast integrator, saved as it goes."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from wormsim.params import Params
from wormsim.progress import Progress
from wormsim.search._executors import Executor, make_executor
from wormsim.search._grid import Grid
from wormsim.search._optimize import evaluate_candidate
from wormsim.search._store import UnitWriter, done_mask, open_or_create, open_scan, units

MAX_CHUNK_POINTS = 32
"""Default upper bound of points per task (and per store chunk): ~1-3 s of work on the reference worm."""


def evaluate_points(task: tuple[Params, tuple[str, ...], list[tuple[Any, ...]]]) -> list[dict[str, Any]]:
    """Run the fast integrator at each point of ``task = (base, keys, [values, ...])``: one row each.

    The unit of work sent to a worker; module-level so that it pickles by reference.
    """
    base, keys, points = task
    return [evaluate_candidate((base, keys, values)) for values in points]


def default_chunk_points(size: int, workers: int) -> int:
    """Points per task: at most :data:`MAX_CHUNK_POINTS`, and at least eight tasks per worker."""
    return max(1, min(MAX_CHUNK_POINTS, math.ceil(size / (8 * max(1, workers)))))


@dataclass(frozen=True)
class ScanReport:
    """What a call of :func:`run_scan` did.

    Attributes
    ----------
    path : Path
        The store.
    total : int
        Points in the grid.
    done_before : int
        Points already in the store when it started (a resumed scan).
    computed : int
        Points computed and written by this call (results received, not tasks sent).
    not_ok : int
        Points of the whole grid whose status is not ``ok``.
    wall_time_s : float
        Seconds spent.
    """

    path: Path
    total: int
    done_before: int
    computed: int
    not_ok: int
    wall_time_s: float


def run_scan(
    grid: Grid,
    out: str | PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: Executor | None = None,
    chunk_points: int | None = None,
    progress: bool = True,
) -> ScanReport:
    """Simulate every point of ``grid`` into the Zarr store ``out``, resuming it if it exists.

    Parameters
    ----------
    grid : Grid
        The axes and the base config (``solver.integrator`` is taken as ``"fast"``).
    out : path-like
        The store.  If it holds the same scan, only its missing points are computed; if it holds
        another one, nothing is run.
    workers, scheduler : optional
        Local processes (default: one per core; 1: this process) or a Dask scheduler address.
    executor : Executor, optional
        Use this one instead (it stays open).
    chunk_points : int, optional
        Points per task and per store chunk, for a new store (default: :func:`default_chunk_points`).
    progress : bool
        Report progress on stderr.

    Raises
    ------
    ConfigError
        An invalid grid point, a store of another scan, bad ``workers`` or an unreachable scheduler;
        all before any simulation runs.
    """
    start = time.perf_counter()
    grid = Grid(grid.axes, grid.base.updated({"solver.integrator": "fast"}))
    grid.check()
    own = executor is None
    executor = executor or make_executor(workers, scheduler)
    try:
        if chunk_points is None:
            chunk_points = default_chunk_points(grid.size, executor.workers)
        path, chunks = open_or_create(out, grid, chunk_points)
        done = done_mask(path)
        todo = [u for u in units(grid.shape, chunks) if not done[u.region].all()]
        todo_points = sum(u.size for u in todo)
        done_before = grid.size - todo_points
        tasks = [(grid.base, grid.keys, [tuple(grid.point(i).values()) for i in u.indices()]) for u in todo]
        writer = UnitWriter(path)
        written = 0
        with Progress(grid.size, "scan", "point", initial=done_before, enabled=progress) as bar:
            for position, rows in executor.imap_unordered(evaluate_points, tasks):
                writer.write(todo[position], rows)
                written += len(rows)
                bar.update(len(rows))
    finally:
        if own:
            executor.close()
    not_ok = int((open_scan(path)["status"].values != "ok").sum())
    return ScanReport(path, grid.size, done_before, written, not_ok, time.perf_counter() - start)


def scan_grid(axes: Sequence[Any], base: Params | None = None) -> Grid:
    """A :class:`Grid` from ``Axis`` objects or ``"KEY=SPEC"`` strings over ``base`` (default: reference)."""
    from wormsim.search._grid import Axis, parse_axis

    parsed = [a if isinstance(a, Axis) else parse_axis(a) for a in axes]
    return Grid(parsed, base or Params())
