"""Many simulations at once: the fast integrator on all cores, metrics only."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import pandas as pd

from wormsim.demands import METRIC_NAMES, ActuatorDemands
from wormsim.params import Params
from wormsim.simulate import build_model, check_run_memory, check_supported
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


def run_fast_metrics(params: Params) -> dict:
    """One fast simulation without time series: the row of :func:`simulate_batch` for ``params``.

    Planar or spatial (:attr:`Params.is_spatial`); the compiled kernels release the GIL, so threads running
    this run in parallel.
    """
    check_supported(params, "fast")
    check_run_memory(params)
    run = params.run
    ws = window_start(run.t_end, run.settling_time, params.motion_omega)
    model = build_model(params)
    outcome = run_fast(model, model.initial_state(), run.t_end, ws, FastSettings.from_params(params))[0]
    summary = outcome.run
    work = summary.actuator_work
    com_start, com_window_start, com_end = summary.com_start, summary.com_window_start, summary.com_end
    total_mass = float(model.masses.sum())
    mean_speed, distance, cot = run_metrics(
        com_start[0], com_window_start[0], com_end[0], work, total_mass, run.g, run.t_end, ws
    )
    lateral = (com_end[1] - com_window_start[1]) / (run.t_end - ws)
    message = ""
    if outcome.status == STATUS_INACCURATE:
        message = f"finished, but {failure_cause(outcome)}"
        mean_speed = distance = cot = lateral = math.nan
    elif outcome.status != STATUS_OK:
        message = f"stopped at t = {summary.t_stop:.6g} s: {failure_cause(outcome)}"
        mean_speed = distance = cot = lateral = math.nan
    return {
        "mean_speed": mean_speed,
        "mean_ground_speed": math.hypot(mean_speed, lateral),
        "mean_lateral_speed": lateral,
        "distance": distance,
        "cost_of_transport": cot,
        "max_constraint_error": summary.max_length_error,
        "max_rod_angle": outcome.max_rod_angle,
        "status": STATUS_NAMES[outcome.status],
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
