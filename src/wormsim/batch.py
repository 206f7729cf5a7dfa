"""Many simulations at once: the fast integrator on all cores, metrics only."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import pandas as pd

from wormsim.model import WormModel
from wormsim.params import Params
from wormsim.solvers.base import run_metrics, window_start
from wormsim.solvers.fast import CAUSES, MAX_LENGTH_ERROR, STATUS_NAMES, STATUS_OK, simulate_metrics_only

COLUMNS = (
    "mean_speed",
    "distance",
    "cost_of_transport",
    "max_constraint_error",
    "max_rod_angle",
    "status",
    "message",
    "actuator_work",
    "stick_events",
    "slip_events",
    "contact_switches",
    "dt",
    "speed_error_estimate",
    "n_steps",
)


def run_fast_metrics(params: Params) -> dict:
    """One fast simulation without time series: the row of :func:`simulate_batch` for ``params``.

    The compiled kernel releases the GIL, so threads running this run in parallel.
    """
    model = WormModel.from_params(params)
    run, solver = params.run, params.solver
    ws = window_start(run.t_end, run.t_settle, params.drive.omega)
    res = simulate_metrics_only(
        model,
        model.initial_state(),
        run.t_end,
        solver.dt,
        ws,
        solver.check,
        solver.check_rtol,
        solver.check_atol,
        solver.max_refinements,
        solver.order,
    )
    status, t_stop, com_ws, com0, com_end, max_err, work, stick, slip, contact, _solves, steps, dt, estimate, angle = (
        res
    )
    mean_speed, distance, cot = run_metrics(
        com0, com_ws, com_end, work, float(model.masses.sum()), run.g, run.t_end, ws
    )
    message = ""
    if status != STATUS_OK:
        message = f"stopped at t = {t_stop:.6g} s: " + CAUSES[status].format(MAX_LENGTH_ERROR)
        if math.isfinite(estimate):
            message += f" ({estimate:.3g} m/s at dt = {dt:.3g} s)"
        mean_speed = distance = cot = math.nan
    return {
        "mean_speed": mean_speed,
        "distance": distance,
        "cost_of_transport": cot,
        "max_constraint_error": max_err,
        "max_rod_angle": angle,
        "status": STATUS_NAMES[status],
        "message": message,
        "actuator_work": work,
        "stick_events": stick,
        "slip_events": slip,
        "contact_switches": contact,
        "dt": dt,
        "speed_error_estimate": estimate,
        "n_steps": steps,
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
