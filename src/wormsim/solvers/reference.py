"""The reference integrator: adaptive stiff integration with event location at every mode switch.

Between events the equations of motion are smooth in each node's contact mode
(air, slip forward, slip backward, stick), so a high-order stiff method
(scipy's Radau by default) integrates them to the requested tolerance.  After
every accepted step one compiled evaluation yields all mode-validity
functions; the earliest sign change is located on the step's dense output, the
modes are switched consistently (:func:`settle_modes`) and the integrator is
restarted from the switching state.

Radau and BDF get the Jacobian in structured form (:meth:`WormModel.jacobian_blocks`) and solve their
Newton systems in O(N) through a banded system with the rod multipliers among the unknowns
(:mod:`wormsim.solvers._structured`); LSODA differences its own dense Jacobian.

The tolerances of the mode switches, :data:`~wormsim.switching.SLIP_TOLERANCE` and
:data:`~wormsim.switching.STICK_TOLERANCE`, are importable from here too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.integrate import BDF, LSODA, Radau
from scipy.optimize import brentq

from wormsim.contact import AIR, SLIP_BACKWARD, SLIP_FORWARD, STICK, contact_indicator
from wormsim.demands import DemandMeter
from wormsim.dynamics import hold_excess
from wormsim.errors import SimulationError
from wormsim.kinematics import rod_vectors
from wormsim.model import WormModel
from wormsim.solvers._structured import StructuredBDF, StructuredJacobian, StructuredRadau, with_newton
from wormsim.solvers.base import Switch, Trajectory
from wormsim.switching import SLIP_TOLERANCE, STICK_TOLERANCE, settle_contact

_METHODS = {"Radau": Radau, "BDF": BDF, "LSODA": LSODA}
_STRUCTURED = {"Radau": StructuredRadau, "BDF": StructuredBDF}
JACOBIANS = ("structured", "dense")
"""Jacobian handling of :func:`integrate`: banded pieces with O(N) Newton solves, or scipy's dense LU of
the forward-difference matrix (the former code, kept for comparison).  LSODA always keeps its own."""

MAX_LENGTH_ERROR = 0.05
"""Relative rod-length error beyond which a run is stopped as diverged."""
ZENO_WINDOW = 1e-9
"""s: more than :data:`ZENO_EVENTS` switches within this time stop the run."""
ZENO_EVENTS = 200


def settle_modes(model: WormModel, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Choose consistent contact modes at a switching state (the rules of :func:`wormsim.switching.settle_contact`).

    Contact follows the sign of :func:`~wormsim.contact.contact_indicator`.  Under stick-slip friction a node whose
    slip has run out (``x'`` reached zero, to :data:`~wormsim.switching.SLIP_TOLERANCE`), a stuck node and a node
    landing at rest are tried as stuck; a node landing with a speed slides in its direction.  Then, while any stuck
    node needs more static friction than ``mu0 F_n``, the worst one is released to slip in the direction of the net
    force on it, and the others are checked again.

    Returns
    -------
    mode : ndarray of int, shape (N,)
    y : ndarray, shape (4N+4,)
        The state, with ``x' = 0`` set exactly on stuck nodes.
    """
    n = model.n_nodes
    const = model.const
    y = y.copy()
    z, z_rate, x_rate = y[n : 2 * n], y[3 * n : 4 * n], y[2 * n : 3 * n]
    along_x = np.zeros((0, n))  # the planar chain's body tangents, not stored
    new = settle_contact(
        contact_indicator(z, z_rate, const.k_ground, const.b_ground),
        mode,
        const.law,
        ground_velocity=x_rate[None, :],
        slide_ended=(mode != AIR) & (mode * x_rate <= SLIP_TOLERANCE),
        # a node landing while sliding slides in its direction; a sliding one keeps its mode
        slide_mode=np.where(mode == AIR, np.where(x_rate > 0, SLIP_FORWARD, SLIP_BACKWARD), mode),
        motion_of=lambda trial: model.motion(t, y, trial),
        static_excess_of=lambda motion, i: hold_excess(const, motion.friction, along_x, i, motion.normal[i]),
        # released towards the net force on it: against the friction that held it
        release=lambda motion, j: SLIP_BACKWARD if motion.friction[0, j] > 0 else SLIP_FORWARD,
        dtype=mode.dtype,
    )
    return new, y


def _event_tolerances(mode: np.ndarray) -> np.ndarray:
    tol = np.zeros(2 * mode.shape[0])
    n = mode.shape[0]
    tol[n:] = np.where(mode == STICK, STICK_TOLERANCE, np.where(mode == AIR, 0.0, SLIP_TOLERANCE))
    return tol


def constraint_errors(model: WormModel, t: float, y: np.ndarray) -> tuple[float, float]:
    """Largest relative rod-length error and largest stretching-rate error (m/s) at state ``y``."""
    n = model.n_nodes
    lengths, rates = model.prescribed_at(t)[:2]
    r = rod_vectors(y[: 2 * n])
    rd = rod_vectors(y[2 * n : 4 * n])
    norm = np.hypot(r[:, 0], r[:, 1])
    stretch = (r[:, 0] * rd[:, 0] + r[:, 1] * rd[:, 1]) / norm
    return float(np.max(np.abs(norm - lengths) / lengths)), float(np.max(np.abs(stretch - rates)))


def max_rod_angle(n_nodes: int, y: np.ndarray) -> float:
    """Largest angle of a rod from +x at state ``y``, rad (``arccos`` of the smallest ``(x_{i+1} - x_i) / |r_i|``)."""
    dx = np.diff(y[:n_nodes])
    dz = np.diff(y[n_nodes : 2 * n_nodes])
    return float(np.arccos(np.clip(np.min(dx / np.hypot(dx, dz)), -1.0, 1.0)))


def integrate(
    model: WormModel,
    y0: np.ndarray,
    t_end: float,
    t_eval: np.ndarray,
    window_start: float = 0.0,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    method: str = "Radau",
    on_output: Callable[[int], None] | None = None,
    jacobian: str = "structured",
    stats: dict[str, int] | None = None,
    t_start: float = 0.0,
    initial_mode: np.ndarray | None = None,
) -> Trajectory:
    """Integrate from ``t_start`` (0) to ``t_end`` with event-driven mode switching.

    Parameters
    ----------
    model : WormModel or SpatialWorm
        Any model with the contract of :class:`wormsim.solvers.base.EventModel`.
    y0 : ndarray, shape (model.state_size,)
        Initial state; initial modes are found by ``model.settle``.
    t_end : float
    t_eval : ndarray, shape (T,)
        Sorted output times in ``[0, t_end]``; empty for metrics only (every metric is taken at each step or
        integrated with the state, so none depends on ``t_eval``).
    window_start : float
        Start of the mean-speed window, where the centre of mass is recorded.
    rtol, atol : float
        Tolerances of the stiff integrator.
    method : {"Radau", "BDF", "LSODA"}
    on_output : callable, optional
        Called with the number of output samples filled so far after each step that filled one
        (for progress reports).
    jacobian : {"structured", "dense"}
        Radau and BDF: ``"structured"`` gives them the Jacobian's banded pieces
        (:meth:`WormModel.jacobian_blocks`) and solves their Newton systems in O(N)
        (:mod:`wormsim.solvers._structured`); ``"dense"`` the dense forward-difference Jacobian and
        scipy's dense LU, O(N^2) per Jacobian and O(N^3) per factorisation.  LSODA ignores it and
        differences its own dense Jacobian.
    stats : dict, optional
        Filled with the counts ``rhs``, ``jac`` (Jacobian evaluations), ``lu`` (factorisations) and
        ``restarts`` (integrator starts: the first and one per switching instant).
    t_start, initial_mode : float, ndarray of int (N,), optional
        Where a run resumes (a piece of a controlled run, :mod:`wormsim.control`): its start time and the contact
        modes it left off with (settled again at ``t_start``; ``None``: every node starts in the air).

    Raises
    ------
    SimulationError
        The state became non-finite, a rod's length error passed
        :data:`MAX_LENGTH_ERROR`, the integrator failed, or modes chattered.
    """
    n = model.n_nodes
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {JACOBIANS}, got {jacobian!r}")
    solver_cls, structured = _solver_class(model, method, jacobian)
    samples = _Samples(np.asarray(t_eval, dtype=float), np.array([window_start, t_end]), y0.size, n)
    traj = Trajectory(samples.t, samples.y, samples.mode)
    run = _Run(
        model=model,
        method=method,
        solver_cls=solver_cls,
        structured=structured,
        rtol=rtol,
        atol=atol,
        t_end=t_end,
        traj=traj,
        samples=samples,
        meter=DemandMeter(model.n_actuators, model.actuator_outputs),
        counters={"rhs": 0, "jac": 0, "lu": 0, "restarts": 0},
        on_output=on_output,
    )

    t = float(t_start)
    start_mode = np.full(n, AIR, dtype=np.int64) if initial_mode is None else np.asarray(initial_mode, np.int64)
    mode, y = model.settle(t, np.asarray(y0, dtype=float), start_mode)
    _record_switches(traj, t, start_mode, mode)
    samples.fill(t, lambda _: y, mode)
    traj.max_rod_angle = model.max_rod_angle(y)
    run.meter.point(t, y)
    start = _Start(t, y, mode)
    recent: list[float] = []
    while start.t < t_end:
        start, switched = _integrate_piece(run, start)
        if switched:
            recent = [s for s in recent if s > start.t - ZENO_WINDOW] + [start.t]
            if len(recent) > ZENO_EVENTS:
                raise SimulationError(start.t, f"{ZENO_EVENTS} mode switches within {ZENO_WINDOW:g} s (chattering)")
    samples.fill(math.inf, lambda _: start.y, start.mode)  # t_eval[-1] == t_end up to rounding
    traj.mode_end = start.mode.copy()
    traj.n_rhs = run.counters["rhs"]
    traj.demand_sums, traj.demand_duration = run.meter.sums, t_end - float(t_start)
    if stats is not None:
        stats.update(run.counters)
    _summarise(model, traj, np.asarray(y0, dtype=float), samples.probe_y)
    return traj


def _solver_class(model: WormModel, method: str, jacobian: str) -> tuple[type, bool]:
    """The stiff integrator's class for ``method`` and ``jacobian`` (:func:`integrate`), and whether it takes the
    Jacobian in structured form."""
    structured = jacobian == "structured" and method in _STRUCTURED and model.structured_jacobian
    solver_cls = _STRUCTURED[method] if structured else _METHODS[method]
    if structured and getattr(model, "newton_solvers", None) is not None:  # blocks of another layout
        solver_cls = with_newton(solver_cls, *model.newton_solvers)
    return solver_cls, structured


@dataclass(frozen=True)
class _Start:
    """Where a piece of the integration starts: its time, state and contact modes, and the first step to try
    (``None``: the integrator's choice)."""

    t: float
    y: np.ndarray
    mode: np.ndarray
    first_step: float | None = None


class _Step(NamedTuple):
    """One accepted step: the validity functions at its end (plus their tolerances), the time of the earliest
    mode switch within it (``None``: none), and its dense output."""

    events: np.ndarray
    switch_time: float | None
    dense: Callable[[float], np.ndarray]


@dataclass(frozen=True)
class _Run:
    """What every piece of one integration shares: the model, the integrator's settings and the records it fills
    (the trajectory, the samples, the demands, the counts of ``integrate``'s ``stats``)."""

    model: WormModel
    method: str
    solver_cls: type
    structured: bool
    rtol: float
    atol: float
    t_end: float
    traj: Trajectory
    samples: _Samples
    meter: DemandMeter
    counters: dict[str, int]
    on_output: Callable[[int], None] | None

    def new_solver(self, start: _Start, mode: np.ndarray) -> Any:
        """A stiff integrator started at ``start`` in the contact ``mode``."""
        fun, jac = _mode_functions(self.model, mode, self.structured, self.counters)
        kwargs = {"rtol": self.rtol, "atol": self.atol, "first_step": start.first_step}
        if self.method != "LSODA":
            kwargs["jac"] = jac
        solver = self.solver_cls(fun, start.t, start.y, self.t_end, **kwargs)
        self.counters["restarts"] += 1
        return solver


def _integrate_piece(run: _Run, start: _Start) -> tuple[_Start, bool]:
    """Integrate in ``start``'s modes up to the first mode switch or the end; where the next piece starts, and
    whether the modes switched."""
    mode = start.mode.copy()
    solver = run.new_solver(start, mode)
    tol = _event_tolerances(mode)
    events = run.model.motion(start.t, start.y, mode).events + tol
    while solver.status == "running":
        step = _step(run, solver, mode, tol, events)
        if step.switch_time is not None:
            run.counters["lu"] += solver.nlu
            return _switch(run, solver, step, mode), True
        events = step.events
    run.counters["lu"] += solver.nlu
    return _Start(solver.t, solver.y, start.mode), False


def _step(run: _Run, solver: Any, mode: np.ndarray, tol: np.ndarray, events: np.ndarray) -> _Step:
    """Take one step of ``solver`` in ``mode``, ``events`` the validity functions (plus ``tol``) at its start:
    check it, locate the earliest switch within it, and record its demands, samples and rod angles up to there."""
    model, traj = run.model, run.traj
    message = solver.step()
    if solver.status == "failed":
        raise SimulationError(solver.t, f"the {run.method} integrator failed: {message}")
    traj.n_steps += 1
    t_old, t_new, y_new = solver.t_old, solver.t, solver.y
    _check_step(model, traj, t_new, y_new)
    events_new = model.motion(t_new, y_new, mode).events + tol
    crossed = np.flatnonzero((events >= 0.0) & (events_new < 0.0))
    sol = solver.dense_output()
    t_stop = _locate(model, sol, mode, crossed, tol[crossed], t_old, t_new) if crossed.size else t_new
    run.meter.interval(sol, t_old, t_stop)
    if run.samples.fill(t_stop, sol, mode) and run.on_output is not None:
        run.on_output(run.samples.filled)
    if not crossed.size:
        traj.max_rod_angle = max(traj.max_rod_angle, model.max_rod_angle(y_new))
        return _Step(events_new, None, sol)
    return _Step(events_new, t_stop, sol)


def _switch(run: _Run, solver: Any, step: _Step, mode: np.ndarray) -> _Start:
    """Settle the modes at ``step``'s switching time: where the next piece starts."""
    model, traj, t_end = run.model, run.traj, run.t_end
    t_stop = step.switch_time
    y_stop = step.dense(t_stop)
    traj.max_rod_angle = max(traj.max_rod_angle, model.max_rod_angle(y_stop))
    new_mode, y = model.settle(t_stop, y_stop, mode)
    _record_switches(traj, t_stop, mode, new_mode)
    t = t_stop
    remaining = t_end - t
    if remaining <= 1e-12 * max(1.0, t_end):  # a switch at the very end: nothing left to integrate
        t = t_end
    first_step = min(solver.step_size or 1e-4, remaining) if t < t_end else None
    return _Start(t, y, new_mode, first_step)


def _mode_functions(
    model: WormModel, mode: np.ndarray, structured: bool, counters: dict[str, int]
) -> tuple[Callable[[float, np.ndarray], np.ndarray], Callable[[float, np.ndarray], Any]]:
    """The vector field and Jacobian the stiff integrator takes in one contact ``mode``, counting their calls
    (``counters["rhs"]``, ``["jac"]``); the field stops the run where the state or its derivative is not finite.
    ``structured``: the Jacobian as banded pieces (:class:`StructuredJacobian`), else dense."""

    def fun(tt: float, yy: np.ndarray) -> np.ndarray:
        counters["rhs"] += 1
        out = model.derivative(tt, yy, mode)
        if not np.all(np.isfinite(out)):
            bad = "state" if not np.all(np.isfinite(yy)) else "equations of motion"
            raise SimulationError(tt, f"the {bad} became non-finite")
        return out

    def jac(tt: float, yy: np.ndarray) -> np.ndarray | StructuredJacobian:
        counters["jac"] += 1
        if structured:
            return StructuredJacobian(model.jacobian_blocks(tt, yy, mode), yy.size)
        return model.jacobian(tt, yy, mode)

    return fun, jac


class _Samples:
    """The states saved at the output times ``t`` and at the probe times (window start, end of the run)."""

    def __init__(self, t: np.ndarray, probes: np.ndarray, size: int, n_nodes: int) -> None:
        self.t, self.probes = t, probes
        self.y = np.empty((t.size, size))
        self.mode = np.empty((t.size, n_nodes), dtype=np.int8)
        self.probe_y = np.empty((probes.size, size))
        self.filled = 0
        self.probed = 0

    def fill(self, until: float, state_at: Callable[[float], np.ndarray], mode: np.ndarray) -> bool:
        """Save ``state_at(time)`` at every output and probe time up to ``until``; whether an output was saved."""
        before = self.filled
        while self.filled < self.t.size and self.t[self.filled] <= until:
            self.y[self.filled], self.mode[self.filled] = state_at(self.t[self.filled]), mode
            self.filled += 1
        while self.probed < self.probes.size and self.probes[self.probed] <= until:
            self.probe_y[self.probed] = state_at(self.probes[self.probed])
            self.probed += 1
        return self.filled > before


def _check_step(model: WormModel, traj: Trajectory, t: float, y: np.ndarray) -> None:
    """Record an accepted step's constraint errors, and stop on a non-finite, diverged or singular state."""
    if not np.all(np.isfinite(y)):
        raise SimulationError(t, "the state became non-finite")
    err, rate_err = model.constraint_errors(t, y)
    traj.max_length_error = max(traj.max_length_error, err)
    traj.max_rate_error = max(traj.max_rate_error, rate_err)
    if err > MAX_LENGTH_ERROR:
        raise SimulationError(t, f"rod length error {err:.3g} (relative) exceeds {MAX_LENGTH_ERROR}")
    model.check_state(t, y)


def _summarise(model: WormModel, traj: Trajectory, y0: np.ndarray, probe_y: np.ndarray) -> None:
    """The run-wide figures of ``traj``: centre of mass at the start, window start and end; works; event counts."""
    n = model.n_nodes
    com = probe_y[:, :n] @ model.masses / model.masses.sum()
    traj.com_window_start, traj.com_end = float(com[0]), float(com[1])
    traj.com_start = float(y0[:n] @ model.masses / model.masses.sum())
    com_y = model.com_lateral(probe_y)
    traj.com_y_window_start, traj.com_y_end = float(com_y[0]), float(com_y[1])
    traj.com_y_start = float(model.com_lateral(y0[None])[0])
    traj.y_end = probe_y[1].copy()
    traj.work_end = probe_y[1, model.quadrature_start :].copy()
    later = [s for s in traj.switches if s.time > 0.0]
    traj.contact_switches = sum((s.old == AIR) != (s.new == AIR) for s in later)
    traj.stick_events = sum(s.new == STICK for s in later)
    traj.slip_events = sum(s.old == STICK and s.new not in (STICK, AIR) for s in later)


def _locate(
    model: WormModel, sol, mode: np.ndarray, ks: np.ndarray, tol: np.ndarray, t_old: float, t_new: float
) -> float:
    """Earliest time in (t_old, t_new] at which one of the validity functions ``ks`` is below ``-tol``.

    One root search on their minimum (each evaluation yields every validity function): its first root is
    the earliest of theirs, at the cost of one search however many of them the step crossed (a step may
    cross a hundred at once, e.g. every node settling onto the ground at the start).
    """

    def g(tt: float) -> float:
        return float(np.min(model.motion(tt, sol(tt), mode).events[ks] + tol))

    if g(t_old) < 0.0:
        return t_old
    root = brentq(g, t_old, t_new, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    # step just past the root, onto the side where the old mode no longer holds
    delta = 4 * np.finfo(float).eps * max(1.0, abs(root))
    te = root
    while g(te) >= 0.0 and te < t_new:
        te = min(te + delta, t_new)
        delta *= 2.0
    return te


def _record_switches(traj: Trajectory, t: float, old: np.ndarray, new: np.ndarray) -> None:
    for i in np.flatnonzero(old != new):
        traj.switches.append(Switch(t, int(i), int(old[i]), int(new[i])))
