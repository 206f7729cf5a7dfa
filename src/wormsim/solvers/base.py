"""What every integrator returns, the contract of the models the reference integrator runs, and the mean-speed
window they share."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np


class EventModel(Protocol):
    """What the event-driven reference integrator (:func:`wormsim.solvers.reference.integrate`) asks of a model:
    :class:`wormsim.model.WormModel` (planar) and :class:`wormsim.spatial.worm.SpatialWorm` keep it.

    The state ``y`` (shape (:attr:`state_size`,)) holds positions, velocities (and any memory of the model's own),
    then the works from :attr:`quadrature_start` on; ``mode`` (shape (N,), int) is each node's contact mode.  The
    integrator calls :meth:`settle` at the start and at every switching instant, then integrates :meth:`derivative`
    in that mode until one of :meth:`motion`'s ``events`` turns negative.  A model may keep what :meth:`settle`
    found for the events of the piece that follows (the spatial worm keeps each sliding node's direction there:
    its events are signed along it), so :meth:`motion`'s events hold for the mode last settled.
    """

    masses: np.ndarray
    const: Any
    structured_jacobian: ClassVar[bool]
    """Whether :meth:`jacobian_blocks` exists (the integrator then solves its Newton systems in O(N))."""

    @property
    def n_nodes(self) -> int: ...

    @property
    def state_size(self) -> int: ...

    @property
    def quadrature_start(self) -> int: ...

    @property
    def n_actuators(self) -> int:
        """Actuators of the body (``A``: one per joint and bending plane)."""
        ...

    def actuator_outputs(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each actuator's torque (N m) and rate (rad/s) at the times ``times`` (K,) and states ``states``
        (K, :attr:`state_size`), shapes (K, A) each (:mod:`wormsim.demands`)."""
        ...

    def settle(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consistent modes at ``(t, y)`` coming from ``mode``, and the state with stuck nodes held."""
        ...

    def motion(self, t: float, y: np.ndarray, mode: np.ndarray) -> Any:
        """Everything one evaluation yields, its ``events`` (a mode holds while each is >= 0) among it."""
        ...

    def derivative(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray: ...

    def jacobian(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray: ...

    def jacobian_blocks(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, ...]: ...

    def constraint_errors(self, t: float, y: np.ndarray) -> tuple[float, float]: ...

    def check_state(self, t: float, y: np.ndarray) -> None:
        """Raise :class:`~wormsim.errors.SimulationError` at a configuration the model cannot go on from."""
        ...

    def max_rod_angle(self, y: np.ndarray) -> float: ...

    def com_lateral(self, rows: np.ndarray) -> np.ndarray: ...

    def prescribed_at(self, t: float) -> tuple[np.ndarray, ...]: ...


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
    demand_sums: np.ndarray = field(default_factory=lambda: np.zeros((4, 0)))
    """The actuators' raw demand sums (:mod:`wormsim.demands`: peak torque, integral of its square, peak power,
    positive work), shape (4, A), ``A`` the actuators (:attr:`EventModel.n_actuators`)."""
    demand_duration: float = 0.0
    """Time the demand integrals span, s (the RMS torque's averaging time)."""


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
