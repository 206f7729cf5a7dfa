"""Closed-loop control from Python at a control rate, in both integrators.

Every ``control_dt`` the compiled loop returns to Python with the state (:class:`ControlState`), the controller
returns the joints' commands (rest angles, or torques under ``drive.law = "torque"``), and the loop runs on with
those commands held until the next call.  The commands replace the travelling waves (and their soft start); the
law, the joints' springs and dampers and the servos' limits apply to them as to the waves.  In the fast integrator
each piece between two calls is a run of the compiled loop (:func:`~wormsim.solvers.fast_step.chain_run`) that
resumes the contact modes of the one before; its first
step is an implicit Euler step (the commands jump: BDF2's history does not hold across the jump).  In the reference
integrator each piece is an event-driven run (:func:`run_controlled_reference`).  A rest angle
that jumps does work on its spring at once: that work, ``k/2 ((psi - psi0_new)^2 - (psi - psi0_old)^2)`` per joint,
is added to the actuator's, so the energy balance closes across the calls.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numba import njit

from wormsim import chain
from wormsim.contact import AIR, node_contact_states
from wormsim.demands import N_SUMS, merge_sums, seed_demands
from wormsim.errors import ConfigError, SimulationError
from wormsim.forces import HARMONIC_TERMS, TORQUE
from wormsim.kinematics import joint_angle_rates, joint_angles
from wormsim.solvers import fast, fast_step
from wormsim.solvers.base import Trajectory

if TYPE_CHECKING:
    from wormsim.model import WormModel
    from wormsim.params import Params, Solver
    from wormsim.spatial.worm import SpatialWorm


_NO_TIMES = np.zeros(0)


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
    if not np.isfinite(commands).all():
        raise SimulationError(t, "the controller returned a command that is not finite")
    return commands


def check_control(params: Params, control_dt: float) -> None:
    """Raise :class:`ConfigError` unless a controller can run with ``params`` at ``control_dt`` (s)."""
    if not (isinstance(control_dt, (int, float)) and math.isfinite(control_dt) and control_dt > 0):
        raise ConfigError(f"control_dt = {control_dt!r}: must be a number of seconds > 0")
    solver = params.solver
    if solver.integrator == "fast" and control_dt < solver.dt:
        raise ConfigError(f"control_dt = {control_dt!r}: must be at least one step, solver.dt = {solver.dt!r}")


class Piece(NamedTuple):
    """What one :meth:`ControlSession.advance` yields."""

    summary: object
    """The compiled loop's run summary of the piece (:class:`~wormsim.solvers.fast_step.RunSummary`)."""
    times: np.ndarray
    """The times of its saved samples, shape (S,) (its first sample, the piece's start, is left out after the
    first piece: it is the end of the piece before)."""
    states: np.ndarray
    """Its saved states, shape (S, state size)."""
    modes: np.ndarray
    """Their contact modes, shape (S, N)."""


class ControlSession:
    """One controlled run, piece by piece: :meth:`state` for the controller, :meth:`advance` with its commands.

    The step is ``control_dt`` divided into whole steps no longer than ``settings.dt``.  Samples are saved every
    ``output_dt`` (rounded to whole steps) within each piece and at its end; ``None`` saves none.
    """

    def __init__(
        self,
        model: WormModel | SpatialWorm,
        spatial: bool,
        y0: np.ndarray,
        settings: fast.FastSettings,
        control_dt: float,
        window_start: float = math.inf,
        output_dt: float | None = None,
    ) -> None:
        self.model, self.spatial, self.settings = model, spatial, settings
        n = model.n_nodes
        self.per_call = max(1, math.ceil(control_dt / settings.dt - 1e-9))
        self.dt = control_dt / self.per_call
        self.every = 0 if output_dt is None else max(1, round(output_dt / self.dt))
        self.window_start = window_start
        self.y = np.asarray(y0, dtype=float).copy()
        self.work_row = model.quadrature_start
        self.shape: tuple[int, ...] = (2, max(n - 2, 0)) if spatial else (max(n - 2, 0),)
        self.held: np.ndarray | None = None
        self.t = 0.0
        self.pieces = 0
        self.compiled_seconds = 0.0
        """Wall time spent in the compiled loop so far, s."""
        # the held commands' waves, made once and refilled in place for each piece
        self._waves = held_waves(model, np.zeros(self.shape))
        self._chain = chain.chain_model(model, *self._waves)
        self.ws = fast_step.chain_workspace(self._chain)
        self._y_end = np.empty_like(self.y)
        self._entries: dict[Any, Any] = {}
        self._no_samples = (np.empty((0, self.y.size)), np.empty((0, n), dtype=np.int64))
        # a run of no steps loads the state and its contact modes into the workspace, for the first state()
        start = fast_step.RunPlan(dt=self.dt, n_steps=0, order=settings.order, window_start=window_start)
        self._run(start, fast_step.Samples(0, *self._no_samples))
        self.modes = self.ws.modes[fast_step.MODE]
        seed_demands(self.ws.demands, *fast.start_demands(model, self.y))  # the demands' first sample, at t = 0
        joints = self.shape[-1]
        self._constant = slice(chain.WAVE_SHAPE + HARMONIC_TERMS + 4 + 3 * joints, None)  # the tables' constants

    def _call(self, dispatcher: Any, args: tuple) -> Any:
        """``dispatcher(*args)``; from the second piece on, straight into the machine code compiled for these
        arguments' types (the session's pieces all pass the same types), skipping numba's type dispatch (7 of the
        12 us a call into the loop costs)."""
        entry = self._entries.get(dispatcher)
        if entry is not None:
            return entry(*args)
        result = dispatcher(*args)
        try:
            from numba import typeof

            self._entries[dispatcher] = dispatcher.overloads[tuple(typeof(a) for a in args)].entry_point
        except (KeyError, AttributeError, TypeError, ValueError):  # another numba: keep dispatching
            self._entries[dispatcher] = dispatcher
        return result

    def _run(self, plan: fast_step.RunPlan, samples: fast_step.Samples) -> fast_step.RunSummary:
        """The compiled run of ``plan`` from the session's state, whose end becomes the session's state."""
        args = (self.ws, self.y, self._chain.body, self._chain.const, plan, samples, self._y_end)
        summary = self._call(fast_step.chain_run, args)
        self.y, self._y_end = self._y_end, self.y
        return summary

    def state(self) -> ControlState:
        """The :class:`ControlState` now."""
        return _state(self.model, self.spatial, self.t, self.y, self.modes)

    def advance(self, raw_commands: object, steps: int | None = None, state: ControlState | None = None) -> Piece:
        """Hold ``raw_commands`` (checked: shape :attr:`shape`, finite) over the next piece of ``steps`` steps
        (default: ``control_dt``); ``state``, if given, is :meth:`state` now (saves computing it again for the
        spring's jump).

        Raises
        ------
        SimulationError
            The commands are of the wrong shape or not finite (at the piece's start).
        """
        model, n = self.model, self.model.n_nodes
        steps = self.per_call if steps is None else steps
        commands = _commands(raw_commands, self.shape, self.t).copy()
        if self.held is not None and (commands != self.held).any():
            _spring_jump(model, self.spatial, state or self.state(), self.held, commands, self.y[self.work_row :])
        self.held = commands
        every = self.every
        if every:
            out_y = np.empty((steps // every + 2, self.y.size))
            out_mode = np.empty((out_y.shape[0], n), dtype=np.int64)
        else:
            out_y, out_mode = self._no_samples
        t0 = self.t
        plan = fast_step.RunPlan(
            dt=self.dt,
            n_steps=steps,
            order=self.settings.order,
            window_start=self.window_start,
            t0=t0,
            resume=self.pieces > 0,
        )
        entered = time.perf_counter()
        vertical, lateral = self._waves
        if self.spatial:
            vertical[self._constant] = commands[0]
            lateral[self._constant] = commands[1]
        else:
            vertical[self._constant] = commands
        summary = self._run(plan, fast_step.Samples(every, out_y, out_mode))
        self.compiled_seconds += time.perf_counter() - entered
        times = _NO_TIMES
        if every:
            filled = min(out_y.shape[0], steps // every + (1 if steps % every == 0 else 2))
            first = 0 if self.pieces == 0 else 1
            times = t0 + np.minimum(np.arange(filled) * every * self.dt, steps * self.dt)
            times[filled - 1] = t0 + steps * self.dt
            times, out_y, out_mode = times[first:filled], out_y[first:filled], out_mode[first:filled]
        self.t = t0 + steps * self.dt
        self.pieces += 1
        return Piece(summary, times, out_y, out_mode)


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
    """Integrate with ``controller`` called every ``control_dt`` (see the module's text and
    :class:`ControlSession`).  No step-doubling check (the controller would see other states at the half step).

    Raises
    ------
    SimulationError
        The run diverged, or the controller returned commands of the wrong shape or not finite (at that time).
    """
    session = ControlSession(model, spatial, y0, settings, control_dt, window_start, output_dt)
    calls = max(1, math.ceil(t_end / control_dt - 1e-9))
    pieces: list[Piece] = []
    commands: list[np.ndarray] = []
    in_controller = in_compiled = overhead = 0.0
    for call in range(calls):
        tick = time.perf_counter()
        steps = session.per_call if call < calls - 1 else max(1, round((t_end - session.t) / session.dt))
        state = session.state()
        before = time.perf_counter()
        raw = controller(state)
        after = time.perf_counter()
        piece = session.advance(raw, steps, state)
        done = time.perf_counter()
        in_controller += after - before
        pieces.append(piece)
        if session.every:
            commands.append(np.repeat(session.held[None], piece.times.size, axis=0))
        overhead += done - tick - (after - before)
        if piece.summary.status != fast_step.STATUS_OK:
            break
    summaries = [p.summary for p in pieces]
    in_compiled = session.compiled_seconds
    overhead -= in_compiled
    y = session.y
    run = _combined(summaries, y[session.work_row :])
    outcome = fast.FastOutcome(
        status=run.status,
        run=run,
        linear_solves=run.linear_solves,
        n_steps=int(round(session.t / session.dt)),
        dt=session.dt,
        speed_error_estimate=math.nan,
        max_rod_angle=fast.largest_rod_angle(run),
        demand_sums=session.ws.demands[:N_SUMS].copy(),
    )
    n = model.n_nodes
    if session.every:
        out = tuple(np.concatenate([getattr(p, name) for p in pieces]) for name in ("times", "states", "modes"))
    else:
        out = (np.zeros(0), np.zeros((0, y.size)), np.zeros((0, n), dtype=np.int64))
    traj = fast.fast_trajectory(model, outcome, *out, y)
    traj.commands = np.concatenate(commands) if session.every else np.zeros((0, *session.shape))
    return traj, ControlledRun(len(pieces), in_controller, in_compiled, overhead)


def run_controlled_reference(
    model: WormModel | SpatialWorm,
    spatial: bool,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    solver: Solver,
    controller: Controller,
    control_dt: float,
    t_eval: np.ndarray,
) -> tuple[Trajectory, ControlledRun]:
    """:func:`run_controlled` in the event-driven reference integrator: each piece between two calls is a run of
    :func:`wormsim.solvers.reference.integrate` on the model with the commands held (constant tables), resumed
    from the piece before (its state and contact modes, settled again at the call: a command that jumps may
    release a stuck node); ``solver`` is ``params.solver`` (``rtol``, ``atol``, ``method``)."""
    import dataclasses

    from wormsim.solvers.reference import integrate

    n = model.n_nodes
    joints = max(n - 2, 0)
    shape = (2, joints) if spatial else (joints,)
    calls = max(1, math.ceil(t_end / control_dt - 1e-9))
    y = np.asarray(y0, dtype=float).copy()
    work_row = model.quadrature_start
    mode = model.settle(0.0, y, np.full(n, AIR, dtype=np.int64))[0]
    held: np.ndarray | None = None
    pieces: list[Trajectory] = []
    commands_at: list[np.ndarray] = []
    t0, in_controller, in_integrator, wall = 0.0, 0.0, 0.0, time.perf_counter()
    for call in range(calls):
        t1 = t_end if call == calls - 1 else (call + 1) * control_dt
        state = _state(model, spatial, t0, y, mode)
        before = time.perf_counter()
        raw = controller(state)
        in_controller += time.perf_counter() - before
        commands = _commands(raw, shape, t0).copy()
        if held is not None and np.any(commands != held):
            _spring_jump(model, spatial, state, held, commands, y[work_row:])
        held = commands
        if spatial:
            vertical, lateral = held_waves(model, commands)
            piece_model = dataclasses.replace(model, vertical=vertical, lateral=lateral)
        else:
            pres = model.prescribed._replace(amplitude=0.0, offset=0.0, soft_start=0.0, harmonics=_held(commands))
            piece_model = dataclasses.replace(model, prescribed=pres)
        inside = t_eval[(t_eval >= t0) & (t_eval <= t1)] if call == 0 else t_eval[(t_eval > t0) & (t_eval <= t1)]
        entered = time.perf_counter()
        piece = integrate(
            piece_model,
            y,
            t1,
            inside,
            window_start=min(max(window_start, t0), t1),
            rtol=solver.rtol,
            atol=solver.atol,
            method=solver.method,
            t_start=t0,
            initial_mode=mode,
        )
        in_integrator += time.perf_counter() - entered
        pieces.append(piece)
        commands_at.append(np.repeat(commands[None], piece.t.size, axis=0))
        y, mode, t0 = piece.y_end.copy(), piece.mode_end, t1
    traj = _merged(pieces, model, y0, window_start, control_dt)
    traj.commands = np.concatenate(commands_at) if t_eval.size else np.zeros((0, *shape))
    overhead = time.perf_counter() - wall - in_controller - in_integrator
    return traj, ControlledRun(calls, in_controller, in_integrator, overhead)


def _merged(
    pieces: list[Trajectory], model: WormModel | SpatialWorm, y0: np.ndarray, window_start: float, control_dt: float
) -> Trajectory:
    """One trajectory of the reference integrator's pieces: samples concatenated, the centre of mass at the start
    (``y0``), at the window's start (from the piece it falls in) and at the end, summed counts, largest errors."""
    first, last = pieces[0], pieces[-1]
    k = min(len(pieces) - 1, max(0, math.ceil(window_start / control_dt - 1e-9) - 1))
    traj = Trajectory(
        np.concatenate([p.t for p in pieces]),
        np.concatenate([p.y for p in pieces]),
        np.concatenate([p.mode for p in pieces]),
    )
    traj.com_start, traj.com_y_start = first.com_start, first.com_y_start
    traj.com_window_start, traj.com_y_window_start = pieces[k].com_window_start, pieces[k].com_y_window_start
    traj.com_end, traj.com_y_end = last.com_end, last.com_y_end
    traj.y_end, traj.work_end, traj.mode_end = last.y_end, last.work_end, last.mode_end
    traj.max_length_error = max(p.max_length_error for p in pieces)
    traj.max_rate_error = max(p.max_rate_error for p in pieces)
    traj.max_rod_angle = max(p.max_rod_angle for p in pieces)
    traj.switches = [s for p in pieces for s in p.switches]
    traj.demand_sums = functools.reduce(merge_sums, (p.demand_sums for p in pieces))
    traj.demand_duration = sum(p.demand_duration for p in pieces)
    for name in ("stick_events", "slip_events", "contact_switches", "n_steps", "n_rhs"):
        setattr(traj, name, sum(getattr(p, name) for p in pieces))
    return traj


def held_waves(model: WormModel | SpatialWorm, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wave parameter arrays of the compiled step (:func:`~wormsim.chain.chain_model`) that hold
    ``commands`` (shape (2, J) in space, (J,) in the plane): no amplitude, offset or soft start, the commands as
    constant tables (the planar worm's lateral wave holds nothing)."""
    if commands.ndim == 1:
        pres = model.prescribed._replace(amplitude=0.0, offset=0.0, soft_start=0.0)
        vertical = chain.planar_wave(pres, _held(commands))
        return vertical, np.zeros_like(vertical)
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
                model.body._replace(vertical=vertical, lateral=lateral),
                model.const,
            )
        )
    return SpatialSampleSeries(*(np.concatenate(fields) for fields in zip(*pieces, strict=True)))


def _state(model: WormModel | SpatialWorm, spatial: bool, t: float, y: np.ndarray, modes: np.ndarray) -> ControlState:
    """The :class:`ControlState` at ``t`` of the state ``y`` in the contact ``modes``."""
    n = model.n_nodes
    if spatial:
        from wormsim.spatial.model import spatial_state

        positions, velocities, angles, contact = spatial_state(y, n, modes)
        return ControlState(t, positions, velocities, angles[0], angles[2], angles[1], angles[3], contact)
    positions, velocities, angles, contact = planar_state(y, n, modes)
    return ControlState(t, positions, velocities, angles[0], angles[1], angles[2], angles[3], contact)


@njit(cache=True)
def planar_state(y: np.ndarray, n: int, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A planar state's node positions and velocities as (3, N) (``y`` zero), its joint angles, their rates
    and the (zero) lateral ones, (4, N-2), and the contact states of the ``modes`` (N,) int8: what
    :class:`ControlState` holds, in one compiled call (:func:`~wormsim.kinematics.joint_angles`,
    :func:`~wormsim.kinematics.joint_angle_rates`, :func:`~wormsim.contact.contact_state`)."""
    q, v = y[: 2 * n], y[2 * n : 4 * n]
    positions = np.zeros((3, n))
    velocities = np.zeros((3, n))
    for p in range(n):
        positions[0, p], positions[2, p] = q[p], q[n + p]
        velocities[0, p], velocities[2, p] = v[p], v[n + p]
    angles = np.zeros((4, max(n - 2, 0)))
    angles[0] = joint_angles(q)
    angles[1] = joint_angle_rates(q, v)
    return positions, velocities, angles, node_contact_states(modes)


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


def _combined(summaries: list, works: np.ndarray) -> fast_step.RunSummary:
    """One run summary of the pieces: the first's start, the window's start where it fell, the last's end;
    the largest errors, the summed events and solves, the works of the final state."""
    first, last = summaries[0], summaries[-1]
    window = next((s.com_window_start for s in summaries if np.all(np.isfinite(s.com_window_start))), first.com_start)
    total = lambda name: sum(getattr(s, name) for s in summaries)  # noqa: E731
    return fast_step.RunSummary(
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
        min_heading_cos=min(s.min_heading_cos for s in summaries),
    )
