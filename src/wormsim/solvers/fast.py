"""The fast integrator: fixed steps of the compiled step (:mod:`wormsim.solvers.fast_step`), with a check of
their accuracy.

A run is the compiled loop (:func:`~wormsim.solvers.fast_step.chain_run`) over a fixed step that divides
``t_end`` into an even number of steps, for the planar worm (:class:`~wormsim.model.WormModel`, the chain of two
node axes) and the spatial one (:class:`~wormsim.spatial.worm.SpatialWorm`) alike.  The check repeats the run at
twice the step and halves the step while the two runs' mean velocities differ by more than the tolerance
(:func:`step_doubling`); everything around the compiled loop is plain Python, which costs microseconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from wormsim.chain import chain_model
from wormsim.demands import N_SUMS, seed_demands
from wormsim.errors import InaccurateError, SimulationError
from wormsim.model import WormModel
from wormsim.params import Params
from wormsim.solvers.base import Trajectory
from wormsim.solvers.fast_step import (
    CAUSES,
    MAX_LENGTH_ERROR,
    STATUS_DIVERGED,
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_SINGULAR_CONFIGURATION,
    RunPlan,
    RunSummary,
    Samples,
    Workspace,
    chain_run,
    chain_workspace,
)

if TYPE_CHECKING:
    from wormsim.spatial.worm import SpatialWorm

STATUS_INACCURATE = 3
"""The run finished, but the step-doubling error estimate of its mean speed stayed above tolerance at the finest
step tried (see :func:`speed_tolerance`)."""
CAUSES = {**CAUSES, STATUS_INACCURATE: "inaccurate: the mean speed's error estimate stays above tolerance"}
"""Why a run did not end well, by status."""
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_DIVERGED: "diverged",
    STATUS_SINGULAR: "diverged",
    STATUS_SINGULAR_CONFIGURATION: "diverged",
    STATUS_INACCURATE: "inaccurate",
}
"""Status names as the batch tables give them (a singular configuration stops a run as a divergence does)."""


class FastOutcome(NamedTuple):
    """How a checked run ended (:func:`fast_simulation`) and its finest run's summary."""

    status: int
    """The finest run's status, or :data:`STATUS_INACCURATE` if its check failed."""
    run: RunSummary
    """The finest run (the one whose samples were saved)."""
    linear_solves: int
    """Linear solves of every run, the check's included."""
    n_steps: int
    """Steps of the finest run."""
    dt: float
    """Step of the finest run, s."""
    speed_error_estimate: float
    """Step-doubling estimate of the error of the mean ground velocity (its norm), m/s; NaN unchecked."""
    max_rod_angle: float
    """Largest angle of a rod from the start heading over the finest run (from +x in the plane), rad."""
    demand_sums: np.ndarray
    """The actuators' raw demand sums over the finest run (:mod:`wormsim.demands`), shape (4, K (N-2)) for ``K``
    bending angles per joint."""


SPEED_FLOOR = 1e-9
"""m/s: mean speeds and error estimates below this are zero to the integrator's resolution (30 nm over 30 s)."""


def speed_tolerance(speed: float, speed_rtol: float, speed_atol: float) -> float:
    """What the step-doubling check accepts as the mean speed's error, m/s:
    ``max(rtol |v|, min(atol, |v| / 2), SPEED_FLOOR)``.

    The absolute part is capped at half the speed, so an estimate larger than the speed is never accepted
    (with ``check_rtol < 1``), except where both are below :data:`SPEED_FLOOR`: a worm that does not move.
    """
    return max(speed_rtol * abs(speed), min(speed_atol, 0.5 * abs(speed)), SPEED_FLOOR)


class CheckedRun(NamedTuple):
    """What :func:`step_doubling` yields."""

    status: int
    """The finest run's status, or :data:`STATUS_INACCURATE` if its check failed."""
    run: Any
    """The finest run's summary (the one whose samples were saved)."""
    linear_solves: int
    """Linear solves of every run, the check's included."""
    n_steps: int
    """Steps of the finest run."""
    dt: float
    """Step of the finest run, s."""
    speed_error_estimate: float
    """Step-doubling estimate of the mean velocity's error (its norm), m/s; NaN without the check."""


def step_doubling(
    run: Callable[[float, int, int, np.ndarray, np.ndarray, np.ndarray], Any],
    velocity: Callable[[Any], tuple[float, ...]],
    plan: OutputPlan,
    settings: FastSettings,
) -> CheckedRun:
    """A fixed-step run of ``plan`` (its steps, its step, its sampling and the arrays its samples and end state go
    into) with an optional step-doubling check of its mean velocity.

    ``run(dt, n_steps, out_every, out_y, out_mode, y_end)`` runs the kernel and returns its summary (with
    ``status`` and ``linear_solves``); ``velocity(summary)`` is its mean ground velocity over the window.  With
    ``settings.check``, the run is repeated at twice the step; the norm of the difference of the two velocities
    estimates the error of the finer one (it equals that error at first order and is three times it at second:
    safe either way).  While it exceeds :func:`speed_tolerance` of the velocity's norm the step is halved, up to
    ``settings.max_refinements`` times; samples and ``y_end`` are those of the finest run.
    """
    n_steps, dt, out_every = plan.n_steps, plan.dt, plan.out_every
    out_y, out_mode, y_end = plan.out_y, plan.out_mode, plan.y_end
    res = run(dt, n_steps, out_every, out_y, out_mode, y_end)
    solves = res.linear_solves
    status = res.status
    estimate = math.nan
    if settings.check and status == STATUS_OK:
        coarse = run(2.0 * dt, n_steps // 2, 0, out_y[:0], out_mode[:0], np.empty_like(y_end))
        solves += coarse.linear_solves
        v_coarse = velocity(coarse) if coarse.status == STATUS_OK else None
        level = 0
        while True:
            v = velocity(res)
            if v_coarse is None:
                estimate = math.inf
            else:
                estimate = math.hypot(*(a - b for a, b in zip(v, v_coarse, strict=True)))
            if estimate <= speed_tolerance(math.hypot(*v), settings.speed_rtol, settings.speed_atol):
                break
            if level == settings.max_refinements:
                status = STATUS_INACCURATE
                break
            level += 1
            v_coarse = v
            n_steps *= 2
            dt *= 0.5
            out_every *= 2
            res = run(dt, n_steps, out_every, out_y, out_mode, y_end)
            solves += res.linear_solves
            if res.status != STATUS_OK:
                status = res.status
                break
    return CheckedRun(
        status=status, run=res, linear_solves=solves, n_steps=n_steps, dt=dt, speed_error_estimate=estimate
    )


def step_count(t_end: float, dt: float) -> tuple[int, float]:
    """An even number of fixed steps, and the step dividing ``t_end`` exactly (at most ``dt``).

    Even, so that the step-doubling check can run at twice the step.
    """
    n_steps = max(2, math.ceil(t_end / dt - 1e-9))
    n_steps += n_steps % 2
    return n_steps, t_end / n_steps


@dataclass(frozen=True)
class FastSettings:
    """Settings of the fast integrator (the ``[solver]`` keys it reads)."""

    dt: float = 4e-3
    """Largest step, s (the step used divides ``t_end`` into an even number of steps)."""
    order: int = 2
    """2: BDF2 (an Euler step after each mode change); 1: implicit Euler throughout."""
    check: bool = True
    """Estimate the mean speed's error by step doubling and refine the step while it is too large."""
    speed_rtol: float = 0.01
    speed_atol: float = 1e-3
    """m/s; see :func:`speed_tolerance`."""
    max_refinements: int = 4

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"the fast integrator's order must be 1 (implicit Euler) or 2 (BDF2), not {self.order}")

    @classmethod
    def from_params(cls, params: Params) -> FastSettings:
        s = params.solver
        return cls(s.dt, s.order, s.check, s.check_rtol, s.check_atol, s.max_refinements)


def sample_steps(t_end: float, settings: FastSettings, output_dt: float) -> tuple[int, float, int, int]:
    """Steps, step size, sampling stride and number of samples of a run with samples every ``output_dt``.

    Samples are taken at step times, every ``round(output_dt / step)`` steps and at ``t_end``; known before the
    run (refinements of the check halve the step and double the stride, so the count stays).
    """
    n_steps, h = step_count(t_end, settings.dt)
    out_every = max(1, min(n_steps, round(output_dt / h)))
    samples = n_steps // out_every + 1 + (1 if n_steps % out_every else 0)
    return n_steps, h, out_every, samples


class OutputPlan(NamedTuple):
    """The steps of a fast run and the arrays its samples and end state go into (:func:`output_plan`)."""

    n_steps: int
    dt: float
    """s."""
    out_every: int
    """A sample every ``out_every`` steps (0: metrics only)."""
    samples: int
    out_y: np.ndarray
    """(samples, state size)."""
    out_mode: np.ndarray
    """(samples, N) int."""
    y_end: np.ndarray
    """(state size,)."""


def output_plan(
    t_end: float, settings: FastSettings, output_dt: float | None, state_size: int, n_nodes: int
) -> OutputPlan:
    """Steps and sample arrays of a fast run of ``t_end``: samples every ``output_dt`` (:func:`sample_steps`), or
    none at all without it (metrics only: no series is allocated)."""
    if output_dt is None:
        n_steps, dt = step_count(t_end, settings.dt)
        out_every, samples = 0, 0
    else:
        n_steps, dt, out_every, samples = sample_steps(t_end, settings, output_dt)
    return OutputPlan(
        n_steps,
        dt,
        out_every,
        samples,
        np.empty((samples, state_size)),
        np.empty((samples, n_nodes), dtype=np.int64),
        np.empty(state_size),
    )


def start_demands(model: WormModel | SpatialWorm, y0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The actuators' torques and rates at the start state ``y0``, shape (A,) each: the demands' first sample, which
    :func:`~wormsim.demands.seed_demands` puts into a fresh workspace."""
    torque, rate = model.actuator_outputs(np.zeros(1), np.asarray(y0, dtype=float)[None, :])
    return torque[0], rate[0]


def largest_rod_angle(run: RunSummary) -> float:
    """Largest angle of a rod from the start heading over ``run`` (from +x in the plane), rad."""
    return math.acos(max(-1.0, min(1.0, run.min_heading_cos)))


def window_velocity(run: RunSummary, span: float) -> np.ndarray:
    """Mean centre-of-mass ground velocity ``(x, y)`` over the mean-speed window of length ``span``, m/s."""
    return (np.asarray(run.com_end) - np.asarray(run.com_window_start)) / span


def fast_simulation(
    model: WormModel | SpatialWorm,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    plan: OutputPlan,
) -> FastOutcome:
    """:func:`run_fast` into the arrays of ``plan`` (:func:`output_plan`), which the caller owns: it may watch them
    fill from another thread (the compiled run releases the GIL), as a progress report does."""
    span = t_end - window_start
    workspaces: dict[float, Workspace] = {}  # by step: the finest run's holds the demands
    chain = chain_model(model)
    seeds = start_demands(model, y0)

    def run(step: float, steps: int, every: int, into_y: np.ndarray, into_mode: np.ndarray, end: np.ndarray):
        workspaces[step] = ws = chain_workspace(chain)
        seed_demands(ws.demands, *seeds)
        run_plan = RunPlan(dt=step, n_steps=steps, order=settings.order, window_start=window_start)
        return chain_run(ws, y0, chain.body, chain.const, run_plan, Samples(every, into_y, into_mode), end)

    velocity = lambda res: tuple(window_velocity(res, span))  # noqa: E731
    checked = step_doubling(run, velocity, plan, settings)
    res = checked.run
    return FastOutcome(
        status=checked.status,
        run=res,
        linear_solves=checked.linear_solves,
        n_steps=checked.n_steps,
        dt=checked.dt,
        speed_error_estimate=checked.speed_error_estimate,
        max_rod_angle=largest_rod_angle(res),
        demand_sums=workspaces[checked.dt].demands[:N_SUMS].copy(),
    )


def run_fast(
    model: WormModel | SpatialWorm,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> tuple[FastOutcome, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run the compiled loop on ``model`` with the step-doubling check of its mean ground velocity (the vector,
    :func:`step_doubling`); raises nothing about the run, the outcome's status says how it ended.

    Parameters
    ----------
    model : WormModel or SpatialWorm
        A planar worm with the built-in drive and rod lengths, or a spatial one.
    y0 : ndarray, shape (state_size,)
    t_end, window_start : float
        Duration and start of the mean-speed window, s.
    settings : FastSettings
    output_dt : float, optional
        Spacing of the saved samples; ``None`` saves none (metrics only: no series is allocated).

    Returns
    -------
    outcome : FastOutcome
    t : ndarray, shape (S,)
        Sample times (empty without ``output_dt``).
    y : ndarray, shape (S, state_size)
    mode : ndarray of int64, shape (S, N)
    y_end : ndarray, shape (state_size,)
        The state where the run stopped.

    Raises
    ------
    ValueError
        For Python control or rod-length functions, which only the reference integrator takes.
    """
    if isinstance(model, WormModel) and model.custom:
        raise ValueError("the fast integrator takes the built-in drive and rod lengths only; use 'reference'")
    y0 = np.asarray(y0, dtype=float)
    plan = output_plan(t_end, settings, output_dt, y0.size, model.n_nodes)
    outcome = fast_simulation(model, y0, t_end, window_start, settings, plan)
    times = sample_times(plan.samples, plan.out_every * plan.dt, t_end)
    return outcome, times, plan.out_y, plan.out_mode, plan.y_end


def sample_times(samples: int, spacing: float, t_end: float) -> np.ndarray:
    """Times of ``samples`` samples ``spacing`` apart from 0, the last at ``t_end``, shape (samples,)."""
    t = np.minimum(np.arange(samples, dtype=float) * spacing, t_end)
    if samples:
        t[-1] = t_end
    return t


def failure_cause(outcome: FastOutcome) -> str:
    """Why a run did not end with :data:`STATUS_OK`, in one line (without the time)."""
    cause = CAUSES[outcome.status].format(MAX_LENGTH_ERROR)
    if outcome.status == STATUS_INACCURATE:
        cause += f" ({outcome.speed_error_estimate:.3g} m/s at dt = {outcome.dt:.3g} s)"
    return cause


def fast_trajectory(
    model: WormModel | SpatialWorm,
    outcome: FastOutcome,
    t: np.ndarray,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    y_end: np.ndarray,
) -> Trajectory:
    """A fast run's samples and outcome as a :class:`~wormsim.solvers.base.Trajectory`.

    Raises
    ------
    InaccurateError, SimulationError
        If the run did not end with :data:`STATUS_OK` (:func:`failure_cause` says why).
    """
    run = outcome.run
    if outcome.status == STATUS_INACCURATE:
        raise InaccurateError(run.t_stop, failure_cause(outcome))
    if outcome.status != STATUS_OK:
        raise SimulationError(run.t_stop, failure_cause(outcome))
    traj = Trajectory(t, out_y, out_mode.astype(np.int8))
    traj.y_end = y_end
    traj.com_start, traj.com_y_start = run.com_start
    traj.com_window_start, traj.com_y_window_start = run.com_window_start
    traj.com_end, traj.com_y_end = run.com_end
    traj.work_end = y_end[model.quadrature_start :].copy()
    traj.max_length_error, traj.max_rate_error = run.max_length_error, run.max_rate_error
    traj.stick_events, traj.slip_events, traj.contact_switches = run.stick_events, run.slip_events, run.contact_switches
    traj.n_steps, traj.n_rhs = outcome.n_steps, outcome.linear_solves
    traj.dt, traj.speed_error_estimate = outcome.dt, outcome.speed_error_estimate
    traj.max_rod_angle = outcome.max_rod_angle
    traj.demand_sums, traj.demand_duration = outcome.demand_sums, run.t_stop
    return traj


def integrate_fast(
    model: WormModel | SpatialWorm,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> Trajectory:
    """:func:`run_fast`, packaged as a :class:`~wormsim.solvers.base.Trajectory`.

    Raises
    ------
    SimulationError
        If the run diverges, reaches a singular configuration, or (with the check) its error estimate stays above
        tolerance.
    ValueError
        For Python control or rod-length functions, which only the reference integrator takes.
    """
    outcome, t, out_y, out_mode, y_end = run_fast(model, y0, t_end, window_start, settings, output_dt)
    return fast_trajectory(model, outcome, t, out_y, out_mode, y_end)
