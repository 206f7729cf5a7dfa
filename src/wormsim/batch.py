"""Many simulations at once: the fast integrator on all cores, metrics only."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import pandas as pd

from wormsim.demands import METRIC_NAMES, ActuatorDemands
from wormsim.model import WormModel
from wormsim.params import Params
from wormsim.simulate import check_run_memory, check_supported
from wormsim.solvers.base import run_metrics, window_start
from wormsim.solvers.fast import (
    STATUS_INACCURATE,
    STATUS_NAMES,
    STATUS_OK,
    FastSettings,
    failure_cause,
    run_fast,
)

COLUMNS = (
    "mean_speed",
    "mean_ground_speed",
    "mean_lateral_speed",
    "distance",
    "cost_of_transport",
    "max_constraint_error",
    "max_rod_angle",
    "status",
    "message",
    "actuator_work",
    "actuator_positive_work",
    *METRIC_NAMES,
    "stick_events",
    "slip_events",
    "contact_switches",
    "dt",
    "speed_error_estimate",
    "n_steps",
)


class FastRun(NamedTuple):
    """What :func:`run_fast_metrics` needs of one fast run, planar or spatial."""

    outcome: Any
    """:class:`~wormsim.solvers.fast.FastOutcome` or :class:`~wormsim.solvers.fast_spatial.SpatialOutcome`."""
    cause: Callable[[Any], str]
    """The kernel's ``failure_cause``."""
    status_names: dict[int, str]
    total_mass: float
    """kg."""
    com_start: tuple[float, float]
    """Centre of mass ``(x, y)`` at the start, m."""
    com_window_start: tuple[float, float]
    com_end: tuple[float, float]


def _fast_run(params: Params, ws: float) -> FastRun:
    """The fast integrator on ``params`` (planar or spatial), metrics only."""
    run = params.run
    settings = FastSettings.from_params(params)
    if params.is_spatial:
        from wormsim.solvers import fast_spatial
        from wormsim.spatial.worm import SpatialWorm

        spatial = SpatialWorm.from_params(params)
        outcome = fast_spatial.run_fast_spatial(spatial, spatial.initial_state(), run.t_end, ws, settings)[0]
        s = outcome.run
        return FastRun(
            outcome,
            fast_spatial.failure_cause,
            fast_spatial.SPATIAL_STATUS_NAMES,
            float(spatial.masses.sum()),
            s.com_start,
            s.com_window_start,
            s.com_end,
        )
    model = WormModel.from_params(params)
    outcome = run_fast(model, model.initial_state(), run.t_end, ws, settings)[0]
    s = outcome.run
    return FastRun(
        outcome,
        failure_cause,
        STATUS_NAMES,
        float(model.masses.sum()),
        (s.com_start, 0.0),
        (s.com_window_start, 0.0),
        (s.com_end, 0.0),
    )


def run_fast_metrics(params: Params) -> dict:
    """One fast simulation without time series: the row of :func:`simulate_batch` for ``params``.

    Planar or spatial (:attr:`Params.is_spatial`); the compiled kernels release the GIL, so threads running
    this run in parallel.
    """
    check_supported(params, "fast")
    check_run_memory(params)
    run = params.run
    ws = window_start(run.t_end, run.settling_time, params.motion_omega)
    fast = _fast_run(params, ws)
    outcome, summary = fast.outcome, fast.outcome.run
    work = summary.actuator_work
    mean_speed, distance, cot = run_metrics(
        fast.com_start[0], fast.com_window_start[0], fast.com_end[0], work, fast.total_mass, run.g, run.t_end, ws
    )
    lateral = (fast.com_end[1] - fast.com_window_start[1]) / (run.t_end - ws)
    message = ""
    if outcome.status == STATUS_INACCURATE:
        message = f"finished, but {fast.cause(outcome)}"
        mean_speed = distance = cot = lateral = math.nan
    elif outcome.status != STATUS_OK:
        message = f"stopped at t = {summary.t_stop:.6g} s: {fast.cause(outcome)}"
        mean_speed = distance = cot = lateral = math.nan
    return {
        "mean_speed": mean_speed,
        "mean_ground_speed": math.hypot(mean_speed, lateral),
        "mean_lateral_speed": lateral,
        "distance": distance,
        "cost_of_transport": cot,
        "max_constraint_error": summary.max_length_error,
        "max_rod_angle": outcome.max_rod_angle,
        "status": fast.status_names[outcome.status],
        "message": message,
        "actuator_work": work,
        "actuator_positive_work": summary.actuator_positive_work,
        **ActuatorDemands.from_sums(outcome.demand_sums, summary.t_stop).metrics(),
        "stick_events": summary.stick_events,
        "slip_events": summary.slip_events,
        "contact_switches": summary.contact_switches,
        "dt": outcome.dt,
        "speed_error_estimate": outcome.speed_error_estimate,
        "n_steps": outcome.n_steps,
    }


def simulate_batch(params_list: Sequence[Params], workers: int | None = None) -> pd.DataFrame:
    """Simulate every parameter set with the fast integrator, in parallel, and tabulate the metrics.

    Parameters
    ----------
    params_list : sequence of Params
        Any mix of parameter sets; ``solver.integrator`` is ignored (always
        the fast integrator), every other key applies.
    workers : int, optional
        Threads to use; default: one per core.

    Returns
    -------
    pandas.DataFrame
        One row per parameter set, in order, with the columns :data:`COLUMNS`.
        ``status`` is "ok", "diverged" or "inaccurate"; ``message`` says when
        and why for the others.  The numbers equal those of
        :func:`wormsim.simulate` with ``solver.integrator = "fast"`` exactly:
        both call the same compiled kernel.
    """
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(params_list) <= 1:
        rows = [run_fast_metrics(p) for p in params_list]
    else:
        with ThreadPoolExecutor(workers) as pool:
            rows = list(pool.map(run_fast_metrics, params_list))
    return pd.DataFrame(rows, columns=list(COLUMNS))
