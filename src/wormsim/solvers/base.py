"""What every integrator returns, and the mean-speed window they share."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Switch:
    """One node's change of contact mode (recorded by the reference integrator)."""

    time: float
    node: int
    old: int
    new: int


@dataclass
class Trajectory:
    """Output of an integrator: sampled states and run-wide summaries.

    Every summary is taken by the integrator at each of its steps (or integrated with the state), so none
    depends on the output spacing; a metrics-only run has no samples (``T = 0``).
    """

    t: np.ndarray
    """Output times, shape (T,)."""
    y: np.ndarray
    """States at ``t``, shape (T, 4N+5)."""
    mode: np.ndarray
    """Contact mode of each node at ``t``, shape (T, N)."""
    com_start: float = math.nan
    """Centre-of-mass x at ``t = 0``."""
    com_window_start: float = math.nan
    """Centre-of-mass x at the start of the mean-speed window."""
    com_end: float = math.nan
    """Centre-of-mass x at the end of the run."""
    com_y_start: float = 0.0
    """Centre-of-mass y at ``t = 0`` (0 for planar runs, as the two below)."""
    com_y_window_start: float = 0.0
    """Centre-of-mass y at the start of the mean-speed window."""
    com_y_end: float = 0.0
    """Centre-of-mass y at the end of the run."""
    y_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The state at the end of the run, shape (4N+5,)."""
    mode_end: np.ndarray | None = None
    """The contact modes at the end of the run, shape (N,) (the reference integrator's, for a run to resume)."""
    work_end: np.ndarray = field(default_factory=lambda: np.zeros(5))
    """Work of each force over the whole run and the actuators' positive work
    (:data:`wormsim.model.WORK_NAMES`, then :data:`wormsim.model.POSITIVE_WORK`), shape (5,), J."""
    max_length_error: float = 0.0
    """Largest relative rod-length error seen at the end of any step."""
    max_rate_error: float = 0.0
    """Largest rod stretching-rate error (m/s) seen at the end of any step."""
    stick_events: int = 0
    slip_events: int = 0
    contact_switches: int = 0
    n_steps: int = 0
    n_rhs: int = 0
    """Right-hand-side evaluations (reference) or linear solves (fast)."""
    switches: list[Switch] = field(default_factory=list)
    commands: np.ndarray | None = None
    """The commands a controller held at each sample (:mod:`wormsim.control`), shape (T, N-2) in the planar model,
    (T, 2, N-2) in the spatial one; None without a controller (the waves give them)."""
    dt: float = math.nan
    """Fixed step used (fast integrator)."""
    speed_error_estimate: float = math.nan
    """Step-doubling estimate of the mean speed's error, m/s (fast integrator with the check)."""
    max_rod_angle: float = math.nan
    """Largest angle of a rod from +x at the end of any step, rad."""


def window_start(t_end: float, t_settle: float, omega: float) -> float:
    """Start of the mean-speed window: the most whole drive periods ``2 pi / omega`` in
    ``[t_settle, t_end]`` ending at ``t_end``; ``t_settle`` itself when none fits or ``omega = 0``."""
    if omega <= 0.0:
        return t_settle
    period = 2.0 * math.pi / omega
    periods = math.floor((t_end - t_settle) / period * (1 + 1e-12))
    return t_end - periods * period if periods >= 1 else t_settle


def run_metrics(
    com_start: float,
    com_window_start: float,
    com_end: float,
    actuator_work: float,
    total_mass: float,
    gravity: float,
    t_end: float,
    window_start: float,
) -> tuple[float, float, float]:
    """Mean speed (m/s), distance (m) and cost of transport of a run, from its centre-of-mass record.

    One formula for every integrator and for batches, so that their numbers agree to the last bit.
    """
    mean_speed = (com_end - com_window_start) / (t_end - window_start)
    distance = com_end - com_start
    denominator = total_mass * gravity * abs(distance)
    cot = actuator_work / denominator if denominator > 0 else math.inf
    return mean_speed, distance, cot
