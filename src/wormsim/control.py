"""Closed-loop control from Python at a control rate, in the fast integrator (issue 12 item 4).

Every ``control_dt`` the compiled loop returns to Python with the state (:class:`ControlState`), the controller
returns the joints' commands (rest angles, or torques under ``drive.law = "torque"``), and the loop runs on with
those commands held until the next call.  The commands replace the travelling waves (and their soft start); the
law, the joints' springs and dampers and the servos' limits apply to them as to the waves.  Each piece between
two calls is a run of the compiled loop (:func:`~wormsim.solvers.fast.planar_run`,
:func:`~wormsim.solvers.fast_spatial.spatial_run`) that resumes the contact modes of the one before; its first
step is an implicit Euler step (the commands jump: BDF2's history does not hold across the jump).  A rest angle
that jumps does work on its spring at once: that work, ``k/2 ((psi - psi0_new)^2 - (psi - psi0_old)^2)`` per joint,
is added to the actuator's, so the energy balance closes across the calls.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from wormsim.contact import STICK
from wormsim.errors import ConfigError, SimulationError
from wormsim.forces import HARMONIC_TERMS, TORQUE
from wormsim.kinematics import joint_angle_rates, joint_angles
from wormsim.solvers import fast
from wormsim.solvers.base import Trajectory

if TYPE_CHECKING:
    from wormsim.model import WormModel
    from wormsim.spatial.worm import SpatialWorm


class ControlState(NamedTuple):
    """What a controller sees at each call (``N`` nodes, ``J = N - 2`` joints)."""

    t: float
    """Simulated time, s."""
    positions: np.ndarray
    """Node positions ``(x, y, z)``, shape (3, N), m (``y`` 0 in the planar model)."""
    velocities: np.ndarray
    """Node velocities, shape (3, N), m/s."""
    psi: np.ndarray
    """Vertical joint angles, shape (J,), rad."""
    psi_rate: np.ndarray
    """Their rates, shape (J,), rad/s."""
    psi_lateral: np.ndarray
    """Lateral joint angles, shape (J,), rad (0 in the planar model)."""
    psi_rate_lateral: np.ndarray
    """Their rates, shape (J,), rad/s."""
    contact: np.ndarray
    """Each node's contact state, shape (N,), int8: 0 air, 1 slip, 2 stick."""


Controller = Callable[[ControlState], "np.ndarray | list[float]"]
"""A controller: the state in, the commands out: shape (J,) in the planar model (vertical joints), (2, J) in the
spatial one (vertical, then lateral)."""


class ControlledRun(NamedTuple):
    """What :func:`run_controlled` yields besides the trajectory."""

    calls: int
    """Calls of the controller."""
    controller_seconds: float
    """Wall time spent in the controller itself, s."""
    compiled_seconds: float
    """Wall time spent in the compiled loop, s."""
    overhead_seconds: float
    """Wall time spent between the compiled pieces outside the controller (states, commands, bookkeeping), s."""


def _held(commands: np.ndarray) -> np.ndarray:
    """A wave's shape array whose table holds ``commands`` (shape (J,)) at every phase: one interval, constant
    cubics (:func:`wormsim.forces.table_wave_into`)."""
    joints = commands.shape[0]
    tail = np.zeros(2 + 2 + 4 * joints)
    tail[0], tail[1] = 1.0, joints
    tail[3] = 1.0  # breaks 0 and 1
    tail[4 + 3 * joints :] = commands  # c[3, 0, j]: the constant term
    return np.concatenate([np.zeros(HARMONIC_TERMS), tail])


def _commands(raw: object, shape: tuple[int, ...], t: float) -> np.ndarray:
    """The controller's output as a float array of ``shape``; a :class:`SimulationError` at ``t`` if it is not."""
    try:
        commands = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(t, f"the controller returned {type(raw).__name__}, not numbers") from None
    if commands.shape != shape:
        raise SimulationError(t, f"the controller returned commands of shape {commands.shape}, expected {shape}")
    if not np.all(np.isfinite(commands)):
        raise SimulationError(t, "the controller returned a command that is not finite")
    return commands


def check_control(params: object, control_dt: float) -> None:
    """Raise :class:`ConfigError` unless a controller can run with ``params`` at ``control_dt`` (s)."""
    if not (isinstance(control_dt, (int, float)) and math.isfinite(control_dt) and control_dt > 0):
        raise ConfigError(f"control_dt = {control_dt!r}: must be a number of seconds > 0")
    solver = params.solver  # type: ignore[attr-defined]
    if solver.integrator != "fast":
        raise ConfigError("a controller takes the fast integrator only, so far (solver.integrator = 'fast')")
    if control_dt < solver.dt:
        raise ConfigError(f"control_dt = {control_dt!r}: must be at least one step, solver.dt = {solver.dt!r}")


def run_controlled(
    model: WormModel | SpatialWorm,
    spatial: bool,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: fast.FastSettings,
    controller: Controller,
    control_dt: float,
    output_dt: float | None,
) -> tuple[Trajectory, ControlledRun]:
    """Integrate with ``controller`` called every ``control_dt`` (see the module's text).

    The step is ``control_dt`` divided into whole steps no longer than ``settings.dt``; samples are saved every
    ``output_dt`` (rounded to whole steps) within each piece, and at each call.  No step-doubling check (the
    controller would see other states at the half step).

    Raises
    ------
    SimulationError
        The run diverged, or the controller returned commands of the wrong shape or not finite (at that time).
    """
    import time

    n = model.n_nodes
    joints = max(n - 2, 0)
    per_call = max(1, math.ceil(control_dt / settings.dt - 1e-9))
    dt = control_dt / per_call
    calls = max(1, math.ceil(t_end / control_dt - 1e-9))
    every = 0 if output_dt is None else max(1, round(output_dt / dt))
    y = np.asarray(y0, dtype=float).copy()
    work_row = model.quadrature_start
    shape = (2, joints) if spatial else (joints,)
    held: np.ndarray | None = None
    samples_t: list[np.ndarray] = []
    samples_commands: list[np.ndarray] = []
    samples_y: list[np.ndarray] = []
    samples_mode: list[np.ndarray] = []
    if spatial:
        from wormsim.solvers import fast_spatial as kernel

        ws = kernel.make_workspace(n)
        kernel.load_state(ws, y)
        kernel.initial_modes(ws, model.const)
        modes = ws.modes[0]
    else:
        kernel = fast
        ws = fast.make_workspace(n)
        fast.python_load(ws, y, model.masses, model.const, dt)
        modes = ws.modes[fast.MODE]
    summaries = []
    in_controller = in_compiled = overhead = 0.0
    t0 = 0.0
    for call in range(calls):
        tick = time.perf_counter()
        steps = per_call if call < calls - 1 else max(1, round((t_end - t0) / dt))
        state = _state(model, spatial, t0, y, modes)
        before = time.perf_counter()
        commands = _commands(controller(state), shape, t0)
        after = time.perf_counter()
        in_controller += after - before
        if held is not None:
            _spring_jump(model, spatial, state, held, commands, y[work_row:])
        held = commands
        out_y = np.empty((0 if every == 0 else steps // every + 2, y.size))
        out_mode = np.empty((out_y.shape[0], n), dtype=np.int64)
        resume = call > 0
        compiled = time.perf_counter()
        if spatial:
            kernel.load_state(ws, y)
            vertical, lateral = held_waves(model, commands)
            args = (model.masses, model.base_lengths, vertical, lateral, model.stretch, model.const)
            summary = kernel.spatial_run(
                ws, *args, dt, steps, settings.order, window_start, model.heading, every, out_y, out_mode, t0, resume
            )
            kernel.store_state(ws, y)
        else:
            pres = model.prescribed._replace(amplitude=0.0, offset=0.0, soft_start=0.0, harmonics=_held(commands))
            y_end = np.empty_like(y)
            summary = fast.planar_run(
                ws,
                y,
                model.masses,
                model.base_lengths,
                pres,
                model.const,
                dt,
                steps,
                settings.order,
                window_start,
                every,
                out_y,
                out_mode,
                y_end,
                t0,
                resume,
            )
            y = y_end
        compiled = time.perf_counter() - compiled
        in_compiled += compiled
        summaries.append(summary)
        if every:
            filled = min(out_y.shape[0], steps // every + (1 if steps % every == 0 else 2))
            first = 0 if call == 0 else 1  # a piece's first sample is the last one's end
            times = t0 + np.minimum(np.arange(filled) * every * dt, steps * dt)
            times[filled - 1] = t0 + steps * dt
            samples_t.append(times[first:filled])
            samples_y.append(out_y[first:filled].copy())
            samples_mode.append(out_mode[first:filled].copy())
            samples_commands.append(np.repeat(commands[None], filled - first, axis=0))
        t0 += steps * dt
        overhead += time.perf_counter() - tick - (after - before) - compiled
        if summary.status != fast.STATUS_OK:
            break
    run = _combined(summaries, spatial, y[work_row:])
    outcome = fast.FastOutcome(
        run.status,
        run,
        run.linear_solves,
        int(round(t0 / dt)),
        dt,
        math.nan,
        math.acos(max(-1.0, min(1.0, run.min_heading_cos if spatial else run.min_rod_cos))),
    )
    if every:
        t = np.concatenate(samples_t)
        out = (t, np.concatenate(samples_y), np.concatenate(samples_mode))
    else:
        out = (np.zeros(0), np.zeros((0, y.size)), np.zeros((0, n), dtype=np.int64))
    if spatial:
        coms = (run.com_start, run.com_window_start, run.com_end)
        causes = kernel.CAUSES
    else:
        coms = ((run.com_start, 0.0), (run.com_window_start, 0.0), (run.com_end, 0.0))
        causes = fast.CAUSES
    traj = fast.fast_trajectory(outcome, *out, y, work_row, coms, causes)
    traj.commands = np.concatenate(samples_commands) if every else np.zeros((0, *shape))
    return traj, ControlledRun(len(summaries), in_controller, in_compiled, overhead)


def held_waves(model: SpatialWorm, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spatial model's vertical and lateral wave arrays that hold ``commands`` (shape (2, J)): no amplitude,
    offset or soft start, the commands as constant tables."""
    vertical = np.concatenate([[0.0, model.vertical[1], model.vertical[2], 0.0, 0.0, 0.0], _held(commands[0])])
    lateral = np.concatenate([[0.0, model.lateral[1], model.lateral[2], 0.0, 0.0, 0.0], _held(commands[1])])
    return vertical, lateral


def controlled_spatial_series(model: SpatialWorm, traj: Trajectory):
    """:func:`~wormsim.spatial.model.spatial_sample_series` of a controlled run: each stretch of samples with the
    same held commands evaluated with those commands."""
    from wormsim.spatial.model import SpatialSampleSeries, spatial_sample_series

    commands = traj.commands
    changes = np.flatnonzero(np.any(commands[1:] != commands[:-1], axis=(1, 2))) + 1
    pieces = []
    for start, stop in zip([0, *changes], [*changes, len(commands)], strict=True):
        vertical, lateral = held_waves(model, commands[start])
        pieces.append(
            spatial_sample_series(
                traj.y[start:stop],
                traj.mode[start:stop],
                traj.t[start:stop],
                model.masses,
                model.base_lengths,
                vertical,
                lateral,
                model.stretch,
                model.const,
            )
        )
    return SpatialSampleSeries(*(np.concatenate(fields) for fields in zip(*pieces, strict=True)))


def _state(model: WormModel | SpatialWorm, spatial: bool, t: float, y: np.ndarray, modes: np.ndarray) -> ControlState:
    """The :class:`ControlState` at ``t`` of the state ``y`` in the contact ``modes``."""
    n = model.n_nodes
    contact = np.where(modes == STICK, 2, np.abs(modes)).astype(np.int8)
    if spatial:
        from wormsim.spatial.model import joint_state

        angles = joint_state(y, n)
        positions = y[: 3 * n].reshape(3, n).copy()
        velocities = y[3 * n : 6 * n].reshape(3, n).copy()
        return ControlState(t, positions, velocities, angles[0], angles[2], angles[1], angles[3], contact)
    q, v = y[: 2 * n], y[2 * n : 4 * n]
    positions = np.zeros((3, n))
    velocities = np.zeros((3, n))
    positions[0], positions[2] = q[:n], q[n:]
    velocities[0], velocities[2] = v[:n], v[n:]
    flat = np.zeros(n - 2)
    return ControlState(t, positions, velocities, joint_angles(q), joint_angle_rates(q, v), flat, flat.copy(), contact)


def _spring_jump(
    model: WormModel | SpatialWorm,
    spatial: bool,
    state: ControlState,
    old: np.ndarray,
    new: np.ndarray,
    works: np.ndarray,
) -> None:
    """Add to the actuator's works (``works[0]``, and its positive part ``works[4]``) what rest angles that jump
    from ``old`` to ``new`` do on their springs at once (nothing under the torque law)."""
    const = model.const
    planes = [(state.psi, const.stiffness, const.drive_law, 0)]
    if spatial:
        planes.append((state.psi_lateral, const.stiffness_lateral, const.drive_law_lateral, 1))
    for psi, k, law, row in planes:
        if law == TORQUE or k == 0.0:
            continue
        before = old[row] if spatial else old
        after = new[row] if spatial else new
        jump = 0.5 * k * ((psi - after) ** 2 - (psi - before) ** 2)
        works[0] += float(np.sum(jump))
        works[4] += float(np.sum(np.maximum(jump, 0.0)))


def _combined(summaries: list, spatial: bool, works: np.ndarray):
    """One run summary of the pieces: the first's start, the window's start where it fell, the last's end;
    the largest errors, the summed events and solves, the works of the final state."""
    first, last = summaries[0], summaries[-1]
    window = next((s.com_window_start for s in summaries if np.all(np.isfinite(s.com_window_start))), first.com_start)
    total = lambda name: sum(getattr(s, name) for s in summaries)  # noqa: E731
    common = dict(
        status=last.status,
        t_stop=last.t_stop,
        com_window_start=window,
        com_start=first.com_start,
        com_end=last.com_end,
        max_length_error=max(s.max_length_error for s in summaries),
        max_rate_error=max(s.max_rate_error for s in summaries),
        actuator_work=float(works[0]),
        actuator_positive_work=float(works[4]),
        stick_events=total("stick_events"),
        slip_events=total("slip_events"),
        contact_switches=total("contact_switches"),
        unsettled_steps=total("unsettled_steps"),
        linear_solves=total("linear_solves"),
    )
    if spatial:
        return type(first)(**common, min_heading_cos=min(s.min_heading_cos for s in summaries))
    return type(first)(**common, min_rod_cos=min(s.min_rod_cos for s in summaries))
