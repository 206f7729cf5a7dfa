"""Many simulations at once: the fast integrator on all cores, metrics only."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence

import numba
import numpy as np
import pandas as pd
from numba import njit, prange

from wormsim.dynamics import ModelConstants
from wormsim.model import Prescribed, WormModel
from wormsim.params import Params
from wormsim.solvers.base import run_metrics, window_start
from wormsim.solvers.fast import CAUSES, MAX_LENGTH_ERROR, STATUS_NAMES, STATUS_OK, fast_simulation, step_count

COLUMNS = (
    "mean_speed",
    "distance",
    "cost_of_transport",
    "max_constraint_error",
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


@njit(parallel=True, cache=True)
def _batch_kernel(
    y0: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    pres: np.ndarray,
    const: np.ndarray,
    ints: np.ndarray,
    floats: np.ndarray,
    out: np.ndarray,
) -> None:
    """Run :func:`fast_simulation` for every row; parameters and results are packed row-wise."""
    empty_y = np.empty((0, y0.shape[1]))
    empty_mode = np.empty((0, masses.shape[1]), dtype=np.int64)
    for i in prange(y0.shape[0]):
        pr = Prescribed(pres[i, 0], pres[i, 1], pres[i, 2], pres[i, 3], pres[i, 4], pres[i, 5], pres[i, 6], pres[i, 7])
        co = ModelConstants(
            const[i, 0],
            const[i, 1],
            const[i, 2],
            const[i, 3],
            const[i, 4],
            const[i, 5],
            const[i, 6],
            const[i, 7],
            const[i, 8],
            const[i, 9],
            const[i, 10] != 0.0,
            const[i, 11],
        )
        res = fast_simulation(
            y0[i],
            masses[i],
            base_lengths[i],
            pr,
            co,
            ints[i, 0],
            floats[i, 0],
            floats[i, 1],
            0,
            ints[i, 1] != 0,
            floats[i, 2],
            floats[i, 3],
            ints[i, 2],
            empty_y,
            empty_mode,
        )
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6] = res[:7]
        out[i, 7], out[i, 8], out[i, 9], out[i, 10], out[i, 11], out[i, 12], out[i, 13] = res[7:]


@contextlib.contextmanager
def _threads(workers: int | None) -> Iterator[None]:
    previous = numba.get_num_threads()
    numba.set_num_threads(min(workers or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS))
    old_chunk = numba.get_parallel_chunksize()
    numba.set_parallel_chunksize(1)  # gaits differ in cost: hand them out one by one
    try:
        yield
    finally:
        numba.set_num_threads(previous)
        numba.set_parallel_chunksize(old_chunk)


def simulate_batch(params_list: Sequence[Params], workers: int | None = None) -> pd.DataFrame:
    """Simulate every parameter set with the fast integrator, in parallel, and tabulate the metrics.

    Parameters
    ----------
    params_list : sequence of Params
        Any mix of parameter sets; ``solver.integrator`` is ignored (always
        the fast integrator), every other key applies.
    workers : int, optional
        Threads to use; default all cores.

    Returns
    -------
    pandas.DataFrame
        One row per parameter set, in order, with the columns :data:`COLUMNS`.
        ``status`` is "ok", "diverged" or "inaccurate"; ``message`` says when
        and why for the others.  The numbers equal those of
        :func:`wormsim.simulate` with ``solver.integrator = "fast"`` exactly.
    """
    rows: list[dict | None] = [None] * len(params_list)
    groups: dict[int, list[int]] = {}
    for i, p in enumerate(params_list):
        groups.setdefault(p.body.N, []).append(i)
    with _threads(workers):
        for idx in groups.values():
            models = [WormModel.from_params(params_list[i]) for i in idx]
            count = len(idx)
            y0 = np.stack([m.initial_state() for m in models])
            masses = np.stack([m.masses for m in models])
            base = np.stack([m.base_lengths for m in models])
            pres = np.array([tuple(m.prescribed) for m in models], dtype=float)
            const = np.array([tuple(float(v) for v in m.const) for m in models], dtype=float)
            ints = np.empty((count, 3), dtype=np.int64)
            floats = np.empty((count, 4))
            for r, i in enumerate(idx):
                p = params_list[i]
                ints[r, 0], floats[r, 0] = step_count(p.run.t_end, p.solver.dt)
                ints[r, 1], ints[r, 2] = int(p.solver.check), p.solver.max_refinements
                floats[r, 1] = window_start(p.run.t_end, p.run.t_settle, p.drive.omega)
                floats[r, 2], floats[r, 3] = p.solver.check_rtol, p.solver.check_atol
            out = np.empty((count, 14))
            _batch_kernel(y0, masses, base, pres, const, ints, floats, out)
            for r, i in enumerate(idx):
                rows[i] = _row(params_list[i], models[r], out[r], floats[r, 1])
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _row(params: Params, model: WormModel, res: np.ndarray, ws: float) -> dict:
    status = int(res[0])
    mean_speed, distance, cot = run_metrics(
        res[3], res[2], res[4], res[6], float(model.masses.sum()), params.run.g, params.run.t_end, ws
    )
    message = ""
    if status != STATUS_OK:
        message = f"stopped at t = {res[1]:.6g} s: " + CAUSES[status].format(MAX_LENGTH_ERROR)
        mean_speed = distance = cot = math.nan
    return {
        "mean_speed": mean_speed,
        "distance": distance,
        "cost_of_transport": cot,
        "max_constraint_error": res[5],
        "status": STATUS_NAMES[status],
        "message": message,
        "actuator_work": res[6],
        "stick_events": int(res[7]),
        "slip_events": int(res[8]),
        "contact_switches": int(res[9]),
        "dt": res[12],
        "speed_error_estimate": res[13],
        "n_steps": int(res[11]),
    }
