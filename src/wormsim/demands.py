"""What each joint's actuator must deliver: its peak and RMS torque, its peak power and its positive work.

A builder sizes a servo by these four figures (a servo's stall torque bounds the peak torque, its continuous
rating the RMS torque, its motor the peak power, its battery the positive work).  They are taken by the
integrators at every step, not from the saved samples, so they do not depend on ``run.output_dt``.

The actuator of a joint is the servo at that joint (in the spatial model each joint has two: the vertical and
the lateral bending's): it delivers the torque ``tau`` of :func:`~wormsim.forces.actuator_torque` along the
joint's angle (under the angle law the whole spring-damper is the servo, ``tau = -(k (psi - psi0) + b psi')``;
under the torque law ``tau_act``; either clipped by the servo's limits) and turns at the joint's rate ``psi'``,
so its output power is ``P = tau psi'``.  Per actuator, over the whole run (the soft start included):

- ``peak_torque = max_t |tau|``, N m;
- ``rms_torque = sqrt(1/T int_0^T tau^2 dt)``, N m;
- ``peak_power = max_t |tau psi'|``, W;
- ``positive_work = int_0^T max(tau psi', 0) dt``, J (what a servo that cannot recover energy delivers).

(Not the drive law's power of the energy balance, :func:`~wormsim.forces.muscle_power`: under the angle law
that is the work of moving the spring's rest, a series-elastic actuator's, and the run's ``actuator_work`` and
``actuator_positive_work`` count it.  Under the torque law the two agree.)

The fast kernels sample ``tau`` and ``P`` once per step and integrate by the trapezoidal rule
(:func:`record_demands`, :func:`close_demands`, on a :data:`SUM_ROWS`-row block); the reference integrator
(:class:`DemandMeter`) evaluates them on each accepted step's dense output at three Gauss-Legendre nodes and its
end.  Both end in the same raw sums (:data:`PEAK_TORQUE` .. :data:`POSITIVE_WORK`), which
:meth:`ActuatorDemands.from_sums` turns into the four figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from wormsim.jit import LAW_OPTIONS

# rows of a demand block, one column per actuator: the raw sums, then the last sample's integrands
PEAK_TORQUE, TORQUE_SQUARED, PEAK_POWER, POSITIVE_WORK, LAST_TORQUE_SQUARED, LAST_POSITIVE_POWER = range(6)
N_SUMS = 4
"""Rows of the raw sums: ``max |tau|``, ``int tau^2 dt``, ``max |P|``, ``int max(P, 0) dt``."""
SUM_ROWS = 6
"""Rows of a kernel's demand block: the sums and the two integrands at the last sample."""

METRIC_NAMES = ("peak_joint_torque", "rms_joint_torque", "peak_joint_power", "joint_positive_work")
"""The run's metrics of the demands: each the largest over the actuators."""


@njit(**LAW_OPTIONS)
def record_demand(block: np.ndarray, column: int, torque: float, power: float, half_span: float) -> None:
    """One sample of an actuator's torque ``tau`` (N m) and power ``P`` (W) into its column of ``block`` (shape
    (:data:`SUM_ROWS`, A)): the peaks, and the integrals by the trapezoidal rule over ``2 half_span`` seconds
    since its last sample (``half_span = 0`` at a run's first)."""
    magnitude = abs(torque)
    if magnitude > block[PEAK_TORQUE, column]:
        block[PEAK_TORQUE, column] = magnitude
    if abs(power) > block[PEAK_POWER, column]:
        block[PEAK_POWER, column] = abs(power)
    squared = torque * torque
    positive = max(power, 0.0)
    block[TORQUE_SQUARED, column] += half_span * (squared + block[LAST_TORQUE_SQUARED, column])
    block[POSITIVE_WORK, column] += half_span * (positive + block[LAST_POSITIVE_POWER, column])
    block[LAST_TORQUE_SQUARED, column] = squared
    block[LAST_POSITIVE_POWER, column] = positive


@njit(**LAW_OPTIONS)
def record_demands(
    block: np.ndarray, torques: np.ndarray, powers: np.ndarray, half_span: float, first_column: int
) -> None:
    """:func:`record_demand` for the actuators ``first_column ..`` of ``block``, one per entry of ``torques``
    and ``powers`` (shape (J,) each, or longer: the first ``J = len(torques)`` are taken)."""
    for j in range(torques.shape[0]):
        record_demand(block, first_column + j, torques[j], powers[j], half_span)


@njit(**LAW_OPTIONS)
def close_demands(block: np.ndarray, tail: float) -> None:
    """The integrals' tail, ``tail`` seconds from the last sample to the run's end at the last sample's
    integrands (as the kernels close their works)."""
    for column in range(block.shape[1]):
        block[TORQUE_SQUARED, column] += tail * block[LAST_TORQUE_SQUARED, column]
        block[POSITIVE_WORK, column] += tail * block[LAST_POSITIVE_POWER, column]


def seed_demands(block: np.ndarray, torque: np.ndarray, rate: np.ndarray) -> None:
    """A run's first sample (its start state's actuator torques and rates, shape (A,) each) into a fresh kernel
    block: its peaks, and the integrands the first step's trapezoid starts from."""
    torque = np.ascontiguousarray(torque, dtype=float)
    record_demands(block, torque, torque * np.asarray(rate, dtype=float), 0.0, 0)


def merge_sums(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The raw sums (shape (:data:`N_SUMS`, A)) of two consecutive pieces of a run as one: peaks the larger,
    integrals added."""
    out = np.array(first[:N_SUMS], dtype=float)
    out[PEAK_TORQUE] = np.maximum(out[PEAK_TORQUE], second[PEAK_TORQUE])
    out[PEAK_POWER] = np.maximum(out[PEAK_POWER], second[PEAK_POWER])
    out[TORQUE_SQUARED] += second[TORQUE_SQUARED]
    out[POSITIVE_WORK] += second[POSITIVE_WORK]
    return out


class ActuatorDemands(NamedTuple):
    """Per actuator (``A`` of them: the joints ``i = 2..N-1`` in order; in the spatial model the vertical
    bending's, then the lateral's), what it must deliver over the run (the module's definitions)."""

    peak_torque: np.ndarray
    """``max |tau|``, shape (A,), N m."""
    rms_torque: np.ndarray
    """``sqrt(mean tau^2)``, shape (A,), N m."""
    peak_power: np.ndarray
    """``max |tau psi'|``, shape (A,), W."""
    positive_work: np.ndarray
    """``int max(tau psi', 0) dt``, shape (A,), J."""

    @classmethod
    def from_sums(cls, sums: np.ndarray, duration: float) -> ActuatorDemands:
        """From the raw sums (shape (>= :data:`N_SUMS`, A)) of a run of ``duration`` seconds."""
        sums = np.asarray(sums, dtype=float)
        mean_square = sums[TORQUE_SQUARED] / duration if duration > 0 else np.zeros(sums.shape[1])
        return cls(
            sums[PEAK_TORQUE].copy(),
            np.sqrt(np.maximum(mean_square, 0.0)),
            sums[PEAK_POWER].copy(),
            sums[POSITIVE_WORK].copy(),
        )

    def split(self, parts: int) -> tuple[ActuatorDemands, ...]:
        """The demands in ``parts`` equal groups of actuators (the spatial model's vertical and lateral)."""
        fields = [np.split(np.asarray(a), parts) for a in self]
        return tuple(ActuatorDemands(*(f[k] for f in fields)) for k in range(parts))

    def metrics(self) -> dict[str, float]:
        """The run's metrics (:data:`METRIC_NAMES`): each figure's largest over the actuators (0 without any)."""
        return {name: float(np.max(a)) if a.size else 0.0 for name, a in zip(METRIC_NAMES, self, strict=True)}


GAUSS_NODES = np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0, 1.0])
"""Where :class:`DemandMeter` evaluates a step on ``[0, 1]``: the three-point Gauss-Legendre nodes (exact for
polynomials of degree 5), then the step's end (for the peaks only)."""
GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0, 0.0]) / 18.0
"""The quadrature's weights at :data:`GAUSS_NODES` (0 at the end)."""

Outputs = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``torque, rate = outputs(times, states)``: every actuator's torque (N m) and rate (rad/s) at the times (K,)
and states (K, state size), shapes (K, A) each (:meth:`wormsim.solvers.base.EventModel.actuator_outputs`)."""


@njit(cache=True)
def accumulate(sums: np.ndarray, torque: np.ndarray, rate: np.ndarray, weights: np.ndarray) -> None:
    """Samples of the actuators' torques and rates (shapes (K, A)) into the raw sums (shape (:data:`N_SUMS`,
    A)): the peaks over all of them, the integrals with the quadrature weights ``weights`` (K,), s."""
    for k in range(torque.shape[0]):
        for a in range(torque.shape[1]):
            tau = torque[k, a]
            power = tau * rate[k, a]
            sums[PEAK_TORQUE, a] = max(sums[PEAK_TORQUE, a], abs(tau))
            sums[PEAK_POWER, a] = max(sums[PEAK_POWER, a], abs(power))
            sums[TORQUE_SQUARED, a] += weights[k] * tau * tau
            sums[POSITIVE_WORK, a] += weights[k] * max(power, 0.0)


class DemandMeter:
    """The reference integrator's account of the demands: each accepted step's integrals by three-point
    Gauss-Legendre quadrature on its dense output, its peaks at those nodes and at its end (and at the run's
    start).  (Where a step holds a kink of ``max(P, 0)`` the rule's error there is second order in the step.)"""

    def __init__(self, actuators: int, outputs: Outputs) -> None:
        self.sums = np.zeros((N_SUMS, actuators))
        self.outputs = outputs
        self.evaluations = 0
        """States evaluated so far."""

    def point(self, t: float, y: np.ndarray) -> None:
        """The peaks at one state (a run's start)."""
        torque, rate = self.outputs(np.array([t]), y[None, :])
        accumulate(self.sums, torque, rate, np.zeros(1))
        self.evaluations += 1

    def interval(self, state_at: Callable[[np.ndarray], np.ndarray], t_old: float, t_new: float) -> None:
        """One step ``[t_old, t_new]`` with its dense output ``state_at`` (states as columns, scipy's)."""
        span = t_new - t_old
        if span <= 0.0:
            return
        times = t_old + GAUSS_NODES * span
        times[-1] = t_new
        torque, rate = self.outputs(times, np.ascontiguousarray(state_at(times).T))
        accumulate(self.sums, torque, rate, GAUSS_WEIGHTS * span)
        self.evaluations += times.size
