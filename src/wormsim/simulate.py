"""The driver: parameters in, :class:`~wormsim.result.Result` (or :class:`~wormsim.result.Metrics`) out."""

from __future__ import annotations

import dataclasses
import math
import os
import time
from typing import TYPE_CHECKING

import numpy as np

from wormsim.compilation import announce, ensure_loaded, loading_time
from wormsim.contact import contact_state, ground_spring_energy
from wormsim.control import Controller, check_control, run_controlled, run_controlled_reference
from wormsim.demands import ActuatorDemands
from wormsim.errors import ConfigError
from wormsim.gravity import gravitational_energy
from wormsim.model import N_WORK, POSITIVE_WORK, ControlFunction, RodLengthFunction, WormModel, sample_series
from wormsim.params import Params
from wormsim.progress import Progress
from wormsim.result import LateralSeries, Metrics, Result
from wormsim.solvers.base import Trajectory, run_metrics, window_start
from wormsim.solvers.fast import (
    FastSettings,
    fast_simulation,
    fast_trajectory,
    integrate_fast,
    output_plan,
    sample_steps,
    step_count,
)

if TYPE_CHECKING:
    from wormsim.spatial.worm import SpatialWorm

MEMORY_FRACTION = 0.5
"""Share of the available memory that the time series of one run may take (see :func:`memory_budget`)."""
BYTES_PER_NODE_SAMPLE = 200
"""Bytes the series of one run take per node and sample, about: the state and modes the integrator saves,
the forces, angles, multipliers and prescribed motion derived from them, and a copy when saving."""
SPATIAL_INTEGRATORS: dict[str, tuple[str, ...]] = {"smooth": ("fast", "reference"), "stickslip": ("fast", "reference")}
"""Integrators with the spatial model, by friction law (every one, so far; a new integrator or law starts here)."""
PROGRESS_PROBES = 101
"""States a metrics-only run samples to report its progress (1 % of the run apart), then drops."""
PROGRESS_MIN_STEPS = 1_000_000
"""Steps from which a metrics-only fast run reports its progress (a few seconds of the planar step's 3-6 us)."""
PROGRESS_POLL = 0.2
"""Seconds between two looks at a fast run's progress."""
BYTES_PER_SAMPLE = 320
"""Bytes per sample that do not grow with the number of nodes (time, energies, works)."""


def output_times(t_end: float, dt: float) -> np.ndarray:
    """Uniform output grid ``0, dt, 2 dt, ...`` ending exactly at ``t_end``."""
    steps = max(1, math.ceil(t_end / dt - 1e-9))
    return np.linspace(0.0, t_end, steps + 1)


def memory_budget() -> tuple[int, str]:
    """Bytes one run may take, and where the figure comes from: :data:`MEMORY_FRACTION` of the memory
    available now, or the environment variable ``WORMSIM_MEMORY_BUDGET`` (bytes, > 0).

    Where the available memory cannot be read, there is no limit.

    Raises
    ------
    ConfigError
        ``WORMSIM_MEMORY_BUDGET`` is not a finite positive number.
    """
    override = os.environ.get("WORMSIM_MEMORY_BUDGET")
    if override:
        try:
            value = float(override)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"WORMSIM_MEMORY_BUDGET = {override!r}: must be a number of bytes > 0")
        return int(value), "WORMSIM_MEMORY_BUDGET"
    source = f"{MEMORY_FRACTION:.0%} of the available memory"
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(MEMORY_FRACTION * int(line.split()[1]) * 1024), source
    except OSError:
        pass
    try:
        return int(MEMORY_FRACTION * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")), source
    except (ValueError, OSError, AttributeError):
        return 2**63 - 1, "no limit"


BYTES_PER_NODE = 4096
"""Bytes a run takes per node besides its series, at most: the state, the kernels' workspace, the reference
integrator's banded Jacobian pieces (measured: well under this)."""


def check_run_memory(params: Params) -> None:
    """Refuse a body too large for memory before anything is allocated (any run, series or not).

    Raises
    ------
    ConfigError
        ``body.N`` nodes would take more than the memory budget.
    """
    need = params.body.N * BYTES_PER_NODE
    budget, source = memory_budget()
    if need > budget:
        raise ConfigError(
            f"body.N = {params.body.N}: a body of that many nodes needs about {need / 2**30:.3g} GiB, more than "
            f"the memory budget of {budget / 2**30:.3g} GiB ({source})"
        )


def series_samples(params: Params) -> int:
    """How many samples the time series of a run of ``params`` will have (known before the run)."""
    run = params.run
    if params.solver.integrator == "fast":
        return sample_steps(run.t_end, FastSettings.from_params(params), run.output_dt)[3]
    return int(output_times(run.t_end, run.output_dt).size)


def series_bytes(n_nodes: int, samples: int) -> int:
    """About how many bytes the time series of a run take (see :data:`BYTES_PER_NODE_SAMPLE`)."""
    return samples * (BYTES_PER_NODE_SAMPLE * n_nodes + BYTES_PER_SAMPLE)


def check_series_memory(params: Params) -> int:
    """The sample count of ``params``'s series; raises if they would not fit in :func:`memory_budget`.

    Raises
    ------
    ConfigError
        The series would take more than the memory budget.
    """
    run = params.run
    if run.t_end / run.output_dt > 1e15:  # beyond any memory, and beyond exact integer sample counts
        samples = math.inf
        need = math.inf
    else:
        samples = series_samples(params)
        need = series_bytes(params.body.N, samples)
    budget, source = memory_budget()
    if need > budget:
        raise ConfigError(
            f"run.output_dt = {run.output_dt!r}: {samples:.6g} samples of {params.body.N} nodes over "
            f"run.t_end = {run.t_end!r} s need about {need / 2**30:.3g} GiB, more than the memory budget of "
            f"{budget / 2**30:.3g} GiB ({source}); use a larger run.output_dt "
            "or a shorter run.t_end, or compute the metrics only (no time series)"
        )
    return int(samples)


def check_supported(params: Params, integrator: str | None = None) -> None:
    """Refuse what no integrator can run yet, before anything runs.

    ``integrator`` defaults to ``params.solver.integrator``.

    Raises
    ------
    ConfigError
        A spatial run (see :attr:`Params.is_spatial`) on an integrator without the spatial model.
    """
    integrator = integrator or params.solver.integrator
    able = SPATIAL_INTEGRATORS.get(params.ground.friction, ())
    if not params.is_spatial or integrator in able:
        return
    lateral_drive = params.lateral_wave != (0.0, 0.0) or any(h != 0.0 for h in params.drive_lateral.harmonics)
    what = [
        text
        for text, present in (
            ("a lateral drive", lateral_drive),
            ("body.heading != 0", params.body.heading != 0.0),
            ("direction-dependent friction", not params.ground.isotropic),
        )
        if present
    ]
    verb = "needs" if len(what) == 1 else "need"
    hint = f" (use solver.integrator = {able[0]!r})" if able else ""
    raise ConfigError(
        f"{' and '.join(what)} {verb} the spatial model, which the {integrator} integrator "
        f"with {params.ground.friction} friction does not have yet{hint}"
    )


def build_model(
    params: Params, control: ControlFunction | None = None, rod_lengths: RodLengthFunction | None = None
) -> WormModel | SpatialWorm:
    """The planar :class:`WormModel`, or the :class:`~wormsim.spatial.worm.SpatialWorm` a spatial run needs."""
    if not params.is_spatial:
        return WormModel.from_params(params, control=control, rod_lengths=rod_lengths)
    if control is not None or rod_lengths is not None:
        raise ConfigError("Python control and rod-length functions take the planar model only, so far")
    from wormsim.spatial.worm import SpatialWorm

    return SpatialWorm.from_params(params)


def _initial_state(model: WormModel | SpatialWorm, y0: np.ndarray | None) -> np.ndarray:
    if y0 is None:
        return model.initial_state()
    y_start = np.zeros(model.state_size)
    y_start[: model.quadrature_start] = np.asarray(y0, dtype=float)[: model.quadrature_start]
    return y_start


def _integrate(
    params: Params,
    model: WormModel | SpatialWorm,
    y_start: np.ndarray,
    ws: float,
    series: bool,
    progress: bool,
    controller: Controller | None = None,
    control_dt: float = 0.0,
) -> tuple[Trajectory, float]:
    """Run the integrator ``params`` choose (with ``controller`` every ``control_dt``, if given); returns the
    trajectory and the wall time of the integration, s, less what numba spent loading and compiling in it (the
    first call of each compiled function in a process; :func:`~wormsim.compilation.loading_time`)."""
    import importlib

    # the module a run imports where it uses it (scipy.integrate), imported before the clock
    if params.solver.integrator == "reference":
        importlib.import_module("wormsim.solvers.reference")
    with loading_time() as loading:
        wall = time.perf_counter()
        traj = _run_integrator(params, model, y_start, ws, series, progress, controller, control_dt)
        wall = time.perf_counter() - wall
    return traj, max(0.0, wall - loading.seconds)


def _run_integrator(
    params: Params,
    model: WormModel | SpatialWorm,
    y_start: np.ndarray,
    ws: float,
    series: bool,
    progress: bool,
    controller: Controller | None,
    control_dt: float,
) -> Trajectory:
    """The body of :func:`_integrate`: the trajectory of the integrator ``params`` choose."""
    run = params.run
    solver = params.solver
    if controller is not None and solver.integrator == "reference":
        times = output_times(run.t_end, run.output_dt) if series else np.zeros(0)
        traj, _ = run_controlled_reference(
            model, params.is_spatial, y_start, run.t_end, ws, solver, controller, control_dt, times
        )
    elif controller is not None:
        output_dt = run.output_dt if series else None
        settings = FastSettings.from_params(params)
        traj, _ = run_controlled(
            model, params.is_spatial, y_start, run.t_end, ws, settings, controller, control_dt, output_dt
        )
    elif solver.integrator == "fast":
        output_dt = run.output_dt if series else None
        settings = FastSettings.from_params(params)
        custom = isinstance(model, WormModel) and model.custom  # a Python control or rod-length function
        if progress and not series and not custom and shows_fast_progress(params):
            return _fast_with_progress(model, y_start, run.t_end, ws, settings)
        traj = integrate_fast(model, y_start, run.t_end, ws, settings, output_dt)
    else:
        from wormsim.solvers.reference import integrate  # scipy.integrate: imported where it is used

        if series:
            times = output_times(run.t_end, run.output_dt)
        else:  # metrics only: at most 101 probe states, for the progress report, then dropped
            times = np.linspace(0.0, run.t_end, PROGRESS_PROBES) if progress else np.zeros(0)
        unit = "sample" if series else "checkpoint"
        with Progress(max(times.size, 1), "simulate", unit, enabled=progress) as bar:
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
    return traj


def shows_fast_progress(params: Params) -> bool:
    """Whether a metrics-only fast run of ``params`` is long enough to report its progress: at least
    :data:`PROGRESS_MIN_STEPS` steps (a few seconds)."""
    return step_count(params.run.t_end, params.solver.dt)[0] >= PROGRESS_MIN_STEPS


def _fast_with_progress(
    model: WormModel | SpatialWorm, y_start: np.ndarray, t_end: float, ws: float, settings: FastSettings
) -> Trajectory:
    """:func:`~wormsim.solvers.fast.integrate_fast` of a metrics-only run, with its progress on stderr.

    The run saves :data:`PROGRESS_PROBES` probe states (the metrics do not depend on the samples, nor the steps
    on their spacing: the result is that of the run without them), in a worker thread (the compiled loop releases
    the GIL); the caller's thread counts the probes filled and reports them.  With the step-doubling check the
    finer run fills them, and the coarser run after it (half the steps) is reported at the rate the finer one
    went; the probes are dropped.
    """
    import threading

    plan = output_plan(t_end, settings, t_end / (PROGRESS_PROBES - 1), y_start.size, model.n_nodes)
    plan.out_y[:, 0] = np.nan  # a probe is filled when its first entry is a number
    outcome: list[object] = []

    def work() -> None:
        try:
            outcome.append(fast_simulation(model, y_start, t_end, ws, settings, plan))
        except BaseException as exc:  # re-raised in the caller's thread
            outcome.append(exc)

    probes = plan.out_y.shape[0] - 1
    check = probes // 2 if settings.check else 0  # the coarser run: half the steps of the finer one
    worker = threading.Thread(target=work, name="wormsim-run", daemon=True)  # daemon: an interrupt does not wait
    with Progress(probes + check, "simulate", "checkpoint") as bar:
        start = time.perf_counter()
        finer = math.nan
        worker.start()
        while worker.is_alive():
            worker.join(PROGRESS_POLL)
            done = int(np.count_nonzero(~np.isnan(plan.out_y[:, 0]))) - 1
            if done >= probes and math.isnan(finer):
                finer = time.perf_counter() - start
            if not math.isnan(finer) and check:  # the coarser run: at the finer one's pace
                done += min(check - 1, int(check * (time.perf_counter() - start - finer) / (0.5 * finer)))
            bar.update(max(0, done) - bar.done)
        bar.update(bar.total - bar.done)
    result = outcome[0]
    if isinstance(result, BaseException):
        raise result
    return fast_trajectory(model, result, np.zeros(0), plan.out_y[:0], plan.out_mode[:0], plan.y_end)


def simulate(
    params: Params | None = None,
    *,
    control: ControlFunction | None = None,
    rod_lengths: RodLengthFunction | None = None,
    y0: np.ndarray | None = None,
    progress: bool = False,
    controller: Controller | None = None,
    control_dt: float = 0.05,
) -> Result:
    """Simulate one worm, with its time series.

    Parameters
    ----------
    params : Params, optional
        Defaults to the reference scenario.
    control : callable, optional
        ``psi0 = control(t, i)`` replacing the built-in muscle wave; ``i`` is
        the int array of 1-based joint node indices ``2..N-1``.
    rod_lengths : callable, optional
        ``(L, L', L'') = rod_lengths(t)`` replacing the built-in rod lengths.
    y0 : ndarray, shape (4N,) or longer, optional
        Initial ``[q, q']``; defaults to the straight worm at rest at its
        static sinkage (:meth:`WormModel.initial_state`).
    progress : bool
        Report the run's progress and the time left on stderr: the reference integrator's, and a long metrics-only
        planar run's of the fast one (:func:`shows_fast_progress`; shorter ones take seconds at most).
    controller : callable, optional
        ``commands = controller(state)`` every ``control_dt`` seconds, the commands held in between, in place of
        the waves (:mod:`wormsim.control`; either integrator).
    control_dt : float
        Seconds between the controller's calls.

    Returns
    -------
    Result

    Raises
    ------
    wormsim.errors.ConfigError
        If the time series would not fit in :func:`memory_budget` (checked before the run).
    wormsim.errors.SimulationError
        If the run diverges or the integrator fails.
    """
    params = params or Params()
    check_supported(params)
    check_run_memory(params)
    check_series_memory(params)
    if controller is not None:
        check_control(params, control_dt)
    announce(params, series=True)
    loaded = ensure_loaded(params, series=True)
    with loading_time() as loading:
        model = build_model(params, control, rod_lengths)
        ws = window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
        traj, wall = _integrate(params, model, _initial_state(model, y0), ws, True, progress, controller, control_dt)
        assemble = assemble_spatial_result if params.is_spatial else assemble_result
        result = assemble(params, model, traj, ws, wall)
    metrics = dataclasses.replace(result.metrics, load_time_s=loaded + loading.seconds)
    return dataclasses.replace(result, metrics=metrics)


def simulate_metrics(
    params: Params | None = None,
    *,
    control: ControlFunction | None = None,
    rod_lengths: RodLengthFunction | None = None,
    y0: np.ndarray | None = None,
    progress: bool = False,
    controller: Controller | None = None,
    control_dt: float = 0.05,
) -> Metrics:
    """Simulate one worm for its metrics only: no time series is saved or allocated.

    Takes the arguments of :func:`simulate`; its metrics equal those of :func:`simulate` exactly (every
    metric is computed by the integrator at each step, independent of ``run.output_dt``).

    Raises
    ------
    wormsim.errors.SimulationError
        If the run diverges or the integrator fails.
    """
    params = params or Params()
    check_supported(params)
    check_run_memory(params)
    if controller is not None:
        check_control(params, control_dt)
    announce(params, series=False)
    loaded = ensure_loaded(params, series=False)
    with loading_time() as loading:
        model = build_model(params, control, rod_lengths)
        ws = window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
        traj, wall = _integrate(params, model, _initial_state(model, y0), ws, False, progress, controller, control_dt)
        metrics = run_summary_metrics(params, model, traj, ws, wall)
    return dataclasses.replace(metrics, load_time_s=loaded + loading.seconds)


def run_summary_metrics(
    params: Params, model: WormModel | SpatialWorm, traj: Trajectory, ws: float, wall_time: float
) -> Metrics:
    """The :class:`Metrics` of a run from its integrator's summaries (not from its samples)."""
    m = model.masses
    g = params.run.g
    actuator_work = float(traj.work_end[0])
    mean_speed, distance, cot = run_metrics(
        traj.com_start, traj.com_window_start, traj.com_end, actuator_work, float(m.sum()), g, params.run.t_end, ws
    )
    v_end = model.velocities(traj.y_end)
    span = params.run.t_end - ws
    dy = traj.com_y_end - traj.com_y_window_start
    return Metrics(
        mean_speed=mean_speed,
        window_start=ws,
        window_end=params.run.t_end,
        distance=distance,
        max_constraint_error=traj.max_length_error,
        max_constraint_rate_error=traj.max_rate_error,
        max_rod_angle=traj.max_rod_angle,
        actuator_work=actuator_work,
        actuator_positive_work=float(traj.work_end[POSITIVE_WORK]),
        cost_of_transport=cot,
        final_kinetic_energy=float(0.5 * np.sum(v_end**2, axis=0) @ m),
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
        mean_ground_speed=math.hypot(mean_speed, dy / span),
        mean_lateral_speed=dy / span,
        **run_demands(traj).metrics(),
    )


def run_demands(traj: Trajectory) -> ActuatorDemands:
    """The actuators' demands of a run from its integrator's sums (:mod:`wormsim.demands`)."""
    return ActuatorDemands.from_sums(traj.demand_sums, traj.demand_duration)


def assemble_result(params: Params, model: WormModel, traj: Trajectory, ws: float, wall_time: float) -> Result:
    """Derive forces and energies from a trajectory's samples, and the metrics from its summaries."""
    n = model.n_nodes
    lengths, rates, accels, psi0, psi0_rate = model.prescribed_series(traj.t)
    if traj.commands is not None:  # a controller's held commands in place of the wave
        psi0, psi0_rate = np.ascontiguousarray(traj.commands), np.zeros_like(traj.commands)
    series = sample_series(traj.y, traj.mode, model.masses, lengths, rates, accels, psi0, psi0_rate, model.const)
    q = traj.y[:, : 2 * n]
    qd = traj.y[:, 2 * n : 4 * n]
    m = model.masses
    kinetic = 0.5 * (qd[:, :n] ** 2 + qd[:, n:] ** 2) @ m
    gravitational = gravitational_energy(np.stack([q[:, :n], q[:, n:]], axis=1), m, model.const.gravity)
    z = q[:, n:]
    ground = ground_spring_energy(z, traj.mode, model.const.k_ground)
    work = traj.y[:, 4 * n : 4 * n + N_WORK]
    return Result(
        params=params,
        t=traj.t,
        q=q,
        qd=qd,
        state=contact_state(traj.mode),
        normal_force=series.normal,
        friction_force=series.friction,
        psi=series.psi,
        psi_rate=series.psi_rate,
        psi0=psi0,
        multipliers=series.multipliers,
        actuator_torque=series.actuator_torque,
        kinetic_energy=kinetic,
        gravitational_energy=gravitational,
        spring_energy=series.spring_energy,
        ground_energy=ground,
        work=work,
        metrics=run_summary_metrics(params, model, traj, ws, wall_time),
        demands=run_demands(traj),
    )


def assemble_spatial_result(
    params: Params, model: SpatialWorm, traj: Trajectory, ws: float, wall_time: float
) -> Result:
    """:func:`assemble_result` for a spatial run: the planar series from ``(x, z)``, the rest in ``lateral``."""
    from wormsim.spatial.model import spatial_sample_series

    n = model.n_nodes
    if traj.commands is not None:
        from wormsim.control import controlled_spatial_series

        series = controlled_spatial_series(model, traj)
    else:
        series = spatial_sample_series(traj.y, traj.mode, traj.t, model.body, model.const)
    pos = traj.y[:, : 3 * n].reshape(-1, 3, n)
    vel = traj.y[:, 3 * n : 6 * n].reshape(-1, 3, n)
    m = model.masses
    ground = ground_spring_energy(pos[:, 2], traj.mode, model.const.k_ground)
    q0 = model.quadrature_start
    vertical, lateral = run_demands(traj).split(2)
    return Result(
        params=params,
        t=traj.t,
        q=np.concatenate([pos[:, 0], pos[:, 2]], axis=1),
        qd=np.concatenate([vel[:, 0], vel[:, 2]], axis=1),
        state=contact_state(traj.mode),
        normal_force=series.normal,
        friction_force=series.friction[:, 0],
        psi=series.psi,
        psi_rate=series.psi_rate,
        psi0=series.psi0,
        multipliers=series.multipliers,
        actuator_torque=series.actuator_torque,
        kinetic_energy=0.5 * np.sum(vel**2, axis=1) @ m,
        gravitational_energy=gravitational_energy(pos, m, model.const.gravity),
        spring_energy=series.spring_energy,
        ground_energy=ground,
        work=traj.y[:, q0 : q0 + N_WORK],
        metrics=run_summary_metrics(params, model, traj, ws, wall_time),
        demands=vertical,
        lateral=LateralSeries(
            pos[:, 1],
            vel[:, 1],
            series.friction[:, 1],
            series.psi_lateral,
            series.psi0_lateral,
            series.actuator_torque_lateral,
            series.psi_rate_lateral,
            lateral,
        ),
    )
