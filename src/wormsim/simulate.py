"""The driver: parameters in, :class:`~wormsim.result.Result` out."""

from __future__ import annotations

import math
import time

import numpy as np

from wormsim.contact import AIR, contact_state
from wormsim.model import N_WORK, ControlFunction, RodLengthFunction, WormModel, sample_series
from wormsim.params import Params
from wormsim.progress import Progress
from wormsim.result import Metrics, Result
from wormsim.solvers.base import Trajectory, run_metrics, window_start
from wormsim.solvers.fast import integrate_fast
from wormsim.solvers.reference import integrate


def output_times(t_end: float, dt: float) -> np.ndarray:
    """Uniform output grid ``0, dt, 2 dt, ...`` ending exactly at ``t_end``."""
    steps = max(1, math.ceil(t_end / dt - 1e-9))
    return np.linspace(0.0, t_end, steps + 1)


def simulate(
    params: Params | None = None,
    *,
    control: ControlFunction | None = None,
    rod_lengths: RodLengthFunction | None = None,
    y0: np.ndarray | None = None,
    progress: bool = False,
) -> Result:
    """Simulate one worm.

    Parameters
    ----------
    params : Params, optional
        Defaults to the reference scenario.
    control : callable, optional
        ``psi0 = control(t, i)`` replacing the built-in muscle wave; ``i`` is
        the int array of 1-based joint node indices ``2..N-1``.
    rod_lengths : callable, optional
        ``(L, L', L'') = rod_lengths(t)`` replacing the built-in rod lengths.
    y0 : ndarray, shape (4N+4,) or (4N,), optional
        Initial ``[q, q']``; defaults to the straight worm at rest at its
        static sinkage (:meth:`WormModel.initial_state`).
    progress : bool
        Report the reference integrator's progress on stderr (the fast one takes well under a second).

    Returns
    -------
    Result

    Raises
    ------
    wormsim.errors.SimulationError
        If the run diverges or the integrator fails.
    """
    params = params or Params()
    model = WormModel.from_params(params, control=control, rod_lengths=rod_lengths)
    if y0 is None:
        y_start = model.initial_state()
    else:
        y_start = np.zeros(model.state_size)
        y_start[: 4 * model.n_nodes] = np.asarray(y0, dtype=float)[: 4 * model.n_nodes]
    run = params.run
    ws = window_start(run.t_end, run.t_settle, params.drive.omega)
    solver = params.solver
    wall = time.perf_counter()
    if solver.integrator == "fast":
        traj = integrate_fast(
            model,
            y_start,
            run.t_end,
            solver.dt,
            run.output_dt,
            ws,
            check=solver.check,
            speed_rtol=solver.check_rtol,
            speed_atol=solver.check_atol,
            max_refinements=solver.max_refinements,
            order=solver.order,
        )
        wall = time.perf_counter() - wall
    else:
        times = output_times(run.t_end, run.output_dt)
        with Progress(times.size, "simulate", "sample", enabled=progress) as bar:
            traj = integrate(
                model,
                y_start,
                run.t_end,
                times,
                window_start=ws,
                rtol=solver.rtol,
                atol=solver.atol,
                method=solver.method,
                on_output=lambda filled: bar.update(filled - bar.done),
            )
        wall = time.perf_counter() - wall
    return assemble_result(params, model, traj, ws, wall)


def assemble_result(params: Params, model: WormModel, traj: Trajectory, ws: float, wall_time: float) -> Result:
    """Derive forces, energies and metrics from a trajectory."""
    n = model.n_nodes
    lengths, rates, accels, psi0, psi0_rate = model.prescribed_series(traj.t)
    normal, friction, psi, lam, spring, power_pos, rate_err = sample_series(
        traj.y, traj.mode, model.masses, lengths, rates, accels, psi0, psi0_rate, model.const
    )
    if params.solver.integrator == "fast":  # the reference integrator checks every step itself
        traj.max_rate_error = float(rate_err.max())
    q = traj.y[:, : 2 * n]
    qd = traj.y[:, 2 * n : 4 * n]
    m = model.masses
    g = model.const.gravity
    kinetic = 0.5 * (qd[:, :n] ** 2 + qd[:, n:] ** 2) @ m
    gravitational = g * q[:, n:] @ m
    z = q[:, n:]
    ground = np.where(traj.mode != AIR, 0.5 * model.const.k_ground * z**2, 0.0).sum(axis=1)
    work = traj.y[:, 4 * n : 4 * n + N_WORK]

    rod_angle = traj.max_rod_angle
    if not np.isfinite(rod_angle):  # the reference integrator: from the samples
        rod_angle = float(np.abs(np.arctan2(np.diff(q[:, n:], axis=1), np.diff(q[:, :n], axis=1))).max())
    actuator_work = float(traj.work_end[0])
    mean_speed, distance, cot = run_metrics(
        traj.com_start, traj.com_window_start, traj.com_end, actuator_work, float(m.sum()), g, params.run.t_end, ws
    )
    metrics = Metrics(
        mean_speed=mean_speed,
        window_start=ws,
        window_end=params.run.t_end,
        distance=distance,
        max_constraint_error=traj.max_length_error,
        max_constraint_rate_error=traj.max_rate_error,
        max_rod_angle=rod_angle,
        actuator_work=actuator_work,
        actuator_positive_work=float(np.trapezoid(power_pos, traj.t)),
        cost_of_transport=cot,
        final_kinetic_energy=float(kinetic[-1]),
        contact_switches=traj.contact_switches,
        stick_events=traj.stick_events,
        slip_events=traj.slip_events,
        friction=params.ground.friction,
        integrator=params.solver.integrator,
        dt=traj.dt,
        speed_error_estimate=traj.speed_error_estimate,
        wall_time_s=wall_time,
        n_steps=traj.n_steps,
        n_rhs=traj.n_rhs,
    )
    return Result(
        params=params,
        t=traj.t,
        q=q,
        qd=qd,
        state=contact_state(traj.mode),
        normal_force=normal,
        friction_force=friction,
        psi=psi,
        psi0=psi0,
        multipliers=lam,
        kinetic_energy=kinetic,
        gravitational_energy=gravitational,
        spring_energy=spring,
        ground_energy=ground,
        work=work,
        metrics=metrics,
    )
