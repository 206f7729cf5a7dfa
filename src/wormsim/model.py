"""The numeric worm model built from :class:`~wormsim.params.Params`.

The first-order state is ``y = [q, q', W, W+]`` with shape ``(4N + 5,)``:
coordinates ``q`` (2N), velocities (2N), the work done so far by the
actuators, the joint dampers, the ground's normal forces and friction (4, the
energy balance), and the actuators' positive work ``W+`` (1: each joint's
positive power only, integrated with the state so that it does not depend on
the output spacing).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import FRICTION_LAWS
from wormsim.dynamics import NO_DIRECTORS, ChainConstants, ChainInputs, ChainMotion, chain_motion, chain_rates
from wormsim.forces import DRIVE_LAWS, actuator_torques, drive_angles, spring_energy
from wormsim.gravity import flat_ground_gravity
from wormsim.jit import interpreted
from wormsim.kinematics import (
    constraint_jacobian,
    joint_angle_rates,
    joint_angles,
    rod_length_wave,
    rod_length_wave_into,
)
from wormsim.params import Params
from wormsim.selfcontact import WITH_SELF_CONTACT

N_WORK = 4
"""Works of the energy balance in the state, after ``[q, q']``."""
WORK_NAMES = ("actuator", "joint_damping", "ground_normal", "friction")
POSITIVE_WORK = N_WORK
"""Index (after ``[q, q']``) of the actuators' positive work, the last quadrature of the state."""
N_QUADRATURES = N_WORK + 1
"""Integrals carried in the state after ``[q, q']``: the four works and the positive actuator work."""

DEFAULT_COMPLIANCE = 1e-8
"""Relative regularisation of the rods' Schur complement (:func:`wormsim.rods.schur_complement`): it makes the
statically indeterminate case (rods redundant with stuck nodes) a minimum-norm least-squares solve instead of a
singular one."""

ControlFunction = Callable[[float, np.ndarray], np.ndarray]
"""``psi0 = control(t, i)`` with ``i`` the 1-based node indices ``2..N-1`` (an int array)."""
RodLengthFunction = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``(L, L', L'') = rod_lengths(t)``, each of shape ``(N-1,)``."""


class Prescribed(NamedTuple):
    """Parameters of the built-in prescribed motions: muscle wave and rod-length wave."""

    amplitude: float
    omega: float
    theta: float
    offset: float
    soft_start: float
    stretch: float
    stretch_omega: float
    stretch_phase: float
    harmonics: np.ndarray
    """The muscle wave's shape: its Fourier coefficients beyond ``amplitude`` (:data:`wormsim.forces.HARMONIC_KEYS`),
    (7,), then a per-joint command table if any (:mod:`wormsim.tables`)."""


@njit(cache=True)
def prescribed_motion(
    t: float, base_lengths: np.ndarray, pres: Prescribed
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rod lengths (eq. 10) and muscle rest angles (eqs. 12, 19) at time ``t``.

    Returns
    -------
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
    psi0, psi0_rate : ndarray, shape (N-2,)
    """
    lengths, rates, accels = rod_length_wave(t, base_lengths, pres.stretch, pres.stretch_omega, pres.stretch_phase)
    psi0, psi0_rate = drive_angles(
        t,
        base_lengths.shape[0] + 1,
        pres.amplitude,
        pres.omega,
        pres.theta,
        pres.offset,
        pres.soft_start,
        pres.harmonics,
    )
    return lengths, rates, accels, psi0, psi0_rate


@njit(cache=True)
def planar_inputs(
    lengths: np.ndarray, length_rates: np.ndarray, length_accels: np.ndarray, psi0: np.ndarray, psi0_rate: np.ndarray
) -> ChainInputs:
    """The planar chain's :class:`~wormsim.dynamics.ChainInputs`: the rods' lengths (N-1,) each, the muscles'
    commands ``psi0`` and their rates (N-2,) as the one row of the vertical angles'."""
    nj = psi0.shape[0]
    return ChainInputs(lengths, length_rates, length_accels, psi0.reshape((1, nj)), psi0_rate.reshape((1, nj)))


@njit(cache=True)
def planar_motion(
    q: np.ndarray, v: np.ndarray, masses: np.ndarray, inputs: ChainInputs, mode: np.ndarray, const: ChainConstants
) -> ChainMotion:
    """:func:`~wormsim.dynamics.chain_motion` of the planar chain at the coordinates ``q`` and velocities ``v``
    (2N,) each, with the inputs of this instant (:func:`planar_inputs`)."""
    n = masses.shape[0]
    pos = np.ascontiguousarray(q).reshape((2, n))
    vel = np.ascontiguousarray(v).reshape((2, n))
    return chain_motion(pos, vel, NO_DIRECTORS, masses, inputs, mode, const)


@njit(cache=True)
def motion_at(
    t: float,
    y: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    pres: Prescribed,
    mode: np.ndarray,
    const: ChainConstants,
) -> ChainMotion:
    """:func:`planar_motion` at state ``y`` (shape (4N+5,)) with the built-in drive."""
    n = masses.shape[0]
    inputs = planar_inputs(*prescribed_motion(t, base_lengths, pres))
    return planar_motion(y[: 2 * n], y[2 * n : 4 * n], masses, inputs, mode, const)


@njit(cache=True)
def state_derivative(
    t: float,
    y: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    pres: Prescribed,
    mode: np.ndarray,
    const: ChainConstants,
) -> np.ndarray:
    """``dy/dt`` of the first-order state in one contact mode, shape (4N+5,)."""
    return chain_rates(y, motion_at(t, y, masses, base_lengths, pres, mode, const), mode)


@njit(cache=True)
def state_jacobian(
    t: float,
    y: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    pres: Prescribed,
    mode: np.ndarray,
    const: ChainConstants,
) -> np.ndarray:
    """Forward-difference Jacobian ``d(dy/dt)/dy``, shape (4N+5, 4N+5).

    Only the Newton iterations of implicit integrators use it, so its
    truncation error does not affect the solution's accuracy.
    """
    f0 = state_derivative(t, y, masses, base_lengths, pres, mode, const)
    size = y.shape[0]
    jac = np.zeros((size, size))
    yp = y.copy()
    for j in range(size - N_QUADRATURES):  # nothing depends on the work integrals
        h = 1e-8 * max(1.0, abs(y[j]))
        yp[j] = y[j] + h
        f1 = state_derivative(t, yp, masses, base_lengths, pres, mode, const)
        yp[j] = y[j]
        for i in range(size):
            jac[i, j] = (f1[i] - f0[i]) / h
    return jac


@dataclass(frozen=True)
class WormModel:
    """Arrays and constants of one worm, ready for the solvers.

    Build it with :meth:`from_params`.  ``control`` and ``rod_lengths``
    replace the built-in muscle wave and rod-length wave by Python functions.
    """

    masses: np.ndarray
    base_lengths: np.ndarray
    prescribed: Prescribed
    const: ChainConstants
    control: ControlFunction | None = None
    rod_lengths: RodLengthFunction | None = None

    @classmethod
    def from_params(
        cls,
        params: Params,
        control: ControlFunction | None = None,
        rod_lengths: RodLengthFunction | None = None,
        compliance: float | None = None,
    ) -> WormModel:
        b, j, d, g, s = params.body, params.joints, params.drive, params.ground, params.solver
        const = ChainConstants(
            stiffness=j.k,
            damping=j.b,
            stiffness_lateral=j.k,
            damping_lateral=j.b,
            gravity=flat_ground_gravity(params.run.g, 2),
            k_ground=g.k_g,
            b_ground=g.b_g,
            mu_forward=g.mu,
            mu_backward=g.mu,
            mu_lateral=g.mu,
            mu0_forward=g.mu0,
            mu0_backward=g.mu0,
            mu0_lateral=g.mu0,
            v_eps=g.v_eps,
            alpha=s.alpha,
            beta=s.beta,
            law=FRICTION_LAWS[g.friction],
            compliance=DEFAULT_COMPLIANCE if compliance is None else compliance,
            drive_law=DRIVE_LAWS[d.law],
            torque_limit=j.servo[0],
            inv_speed_limit=j.servo[1],
            contact_radius=b.contact_law(g)[0],
            contact_stiffness=b.contact_law(g)[1],
            contact_damping=b.contact_law(g)[2],
            self_contact=WITH_SELF_CONTACT if b.contact_law(g)[0] > 0.0 else (),
        )
        pres = Prescribed(
            amplitude=d.wave_amplitude,
            omega=d.omega,
            theta=d.theta,
            offset=d.wave_offset,
            soft_start=d.soft_start,
            stretch=b.peristalsis_amplitude,
            stretch_omega=b.peristalsis_omega,
            stretch_phase=b.peristalsis_phase,
            harmonics=d.shape_array(),
        )
        masses = np.asarray(b.masses(), dtype=float)
        return cls(masses, np.full(b.N - 1, b.L), pres, const, control, rod_lengths)

    structured_jacobian: ClassVar[bool] = True
    """:meth:`jacobian_blocks` exists: the reference integrator's O(N) Newton solves apply."""

    @property
    def n_nodes(self) -> int:
        return int(self.masses.shape[0])

    @property
    def quadrature_start(self) -> int:
        """Index of the first work quadrature in the state (after ``[q, q']``)."""
        return 4 * self.n_nodes

    def settle(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consistent contact modes at a switching state: :func:`wormsim.solvers.reference.settle_modes`."""
        from wormsim.solvers.reference import settle_modes

        return settle_modes(self, t, y, mode)

    def constraint_errors(self, t: float, y: np.ndarray) -> tuple[float, float]:
        """Largest relative rod-length error and stretching-rate error (m/s) at ``y``."""
        from wormsim.solvers.reference import constraint_errors

        return constraint_errors(self, t, y)

    def velocities(self, y: np.ndarray) -> np.ndarray:
        """Node velocities of the state ``y``, shape (2, N): ``x'`` and ``z'``."""
        n = self.n_nodes
        return y[2 * n : 4 * n].reshape(2, n)

    def check_state(self, t: float, y: np.ndarray) -> None:
        """Nothing to check: every configuration of the planar chain is regular."""

    def com_lateral(self, rows: np.ndarray) -> np.ndarray:
        """Centre-of-mass y of each state row (shape (K, state_size)): zeros, the planar worm stays at y = 0."""
        return np.zeros(rows.shape[0])

    def max_rod_angle(self, y: np.ndarray) -> float:
        """Largest angle of a rod from +x at ``y``, rad."""
        from wormsim.solvers.reference import max_rod_angle

        return max_rod_angle(self.n_nodes, y)

    @property
    def state_size(self) -> int:
        return 4 * self.n_nodes + N_QUADRATURES

    @property
    def n_actuators(self) -> int:
        """Actuators of the body: one per joint, ``N - 2``."""
        return max(self.n_nodes - 2, 0)

    def actuator_outputs(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each joint actuator's torque (:func:`~wormsim.forces.actuator_torque`, N m) and rate (the joint's,
        rad/s) at the times ``times`` (K,) and states ``states`` (K, 4N+5), shapes (K, N-2) each
        (:mod:`wormsim.demands`)."""
        if not self.custom:
            return actuator_outputs_at(times, states, self.base_lengths, self.prescribed, self.const)
        n = self.n_nodes
        torque, rate = np.empty((len(times), n - 2)), np.empty((len(times), n - 2))
        for k, t in enumerate(times):
            y = states[k]
            torque[k], rate[k] = actuator_outputs(y[: 2 * n], y[2 * n : 4 * n], self.prescribed_at(t)[3], self.const)
        return torque, rate

    @property
    def custom(self) -> bool:
        """Whether a Python control or rod-length function is in use."""
        return self.control is not None or self.rod_lengths is not None

    def prescribed_series(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`prescribed_at` at every time of ``t``: ``L, L', L''`` (T, N-1), ``psi0, psi0'`` (T, N-2)."""
        if not self.custom:
            return prescribed_series(np.asarray(t, dtype=float), self.base_lengths, self.prescribed)
        rows = [self.prescribed_at(float(tt)) for tt in t]
        return tuple(np.array([row[k] for row in rows]) for k in range(5))

    def prescribed_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(L, L', L'', psi0, psi0')`` at time ``t``."""
        lengths, rates, accels, psi0, psi0_rate = prescribed_motion(t, self.base_lengths, self.prescribed)
        if self.rod_lengths is not None:
            lengths, rates, accels = (np.asarray(a, dtype=float) for a in self.rod_lengths(t))
        if self.control is not None:
            idx = np.arange(2, self.n_nodes)
            h = 1e-6
            psi0 = np.asarray(self.control(t, idx), dtype=float) * np.ones(self.n_nodes - 2)
            psi0_rate = (np.asarray(self.control(t + h, idx)) - np.asarray(self.control(t - h, idx))) / (2 * h)
            psi0_rate = psi0_rate * np.ones(self.n_nodes - 2)
        return lengths, rates, accels, psi0, psi0_rate

    def initial_state(self) -> np.ndarray:
        """Straight along +x from ``x_1 = 0``, each node at its static sinkage ``z = -m g / k_g``.

        At rest, unless the rods change length at ``t = 0``: then the nodes get
        the smallest-kinetic-energy velocities that satisfy the rheonomic rod
        constraints (``phi' = 0``), which carry no net momentum.
        """
        n = self.n_nodes
        if self.rod_lengths is None:
            # the interpreted form of the compiled law, once: a fast run need not compile the sampling functions
            # (nor rod_length_wave_into, which interpreted(rod_length_wave) would call compiled)
            pres = self.prescribed
            nr = self.base_lengths.shape[0]
            lengths, rates, accels = np.empty(nr), np.empty(nr), np.empty(nr)
            interpreted(rod_length_wave_into)(
                0.0, self.base_lengths, pres.stretch, pres.stretch_omega, pres.stretch_phase, lengths, rates, accels
            )
        else:
            lengths, rates = self.prescribed_at(0.0)[:2]
        y = np.zeros(self.state_size)
        y[1:n] = np.cumsum(lengths)
        y[n : 2 * n] = self.masses * self.const.gravity[1] / self.const.k_ground
        if np.any(rates != 0.0):
            jac = interpreted(constraint_jacobian)(y[: 2 * n])
            inv_mass = np.concatenate([1.0 / self.masses, 1.0 / self.masses])
            schur = (jac * inv_mass) @ jac.T  # tridiagonal and tiny; solved once
            y[2 * n : 4 * n] = inv_mass * (jac.T @ np.linalg.solve(schur, 2.0 * lengths * rates))
        return y

    def motion(self, t: float, y: np.ndarray, mode: np.ndarray) -> ChainMotion:
        """Evaluate the equations of motion at state ``y`` in contact mode ``mode``."""
        if not self.custom:
            return motion_at(t, y, self.masses, self.base_lengths, self.prescribed, mode, self.const)
        n = self.n_nodes
        inputs = planar_inputs(*self.prescribed_at(t))
        return planar_motion(y[: 2 * n], y[2 * n : 4 * n], self.masses, inputs, mode, self.const)

    def derivative(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """``dy/dt`` in contact mode ``mode``, shape (4N+5,)."""
        if not self.custom:
            return state_derivative(t, y, self.masses, self.base_lengths, self.prescribed, mode, self.const)
        return chain_rates(y, self.motion(t, y, mode), mode)

    def jacobian_blocks(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, ...]:
        """The banded pieces of ``d(dy/dt)/dy`` (:func:`wormsim.jacobians.banded_blocks`), O(N).

        The implicit integrators solve their Newton systems with these (:mod:`wormsim.solvers._structured`);
        :func:`wormsim.jacobians.dense_state_jacobian` makes the dense matrix of them.
        """
        from wormsim.jacobians import banded_blocks  # compiled on first use: fast runs never need it

        inputs = planar_inputs(*self.prescribed_at(t))
        lam = self.motion(t, y, mode).multipliers
        return banded_blocks(y, lam, self.masses, inputs, mode, self.const)

    def jacobian(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """``d(dy/dt)/dy`` by forward differences, dense, shape (4N+5, 4N+5): O(N^2) work and memory.

        The reference integrator uses :meth:`jacobian_blocks` instead (with ``jacobian="structured"``).
        """
        if not self.custom:
            return state_jacobian(t, y, self.masses, self.base_lengths, self.prescribed, mode, self.const)
        f0 = self.derivative(t, y, mode)
        jac = np.zeros((y.size, y.size))
        for j in range(y.size - N_QUADRATURES):
            yp = y.copy()
            h = 1e-8 * max(1.0, abs(y[j]))
            yp[j] += h
            jac[:, j] = (self.derivative(t, yp, mode) - f0) / h
        return jac


@njit(cache=True)
def actuator_outputs(
    q: np.ndarray, v: np.ndarray, psi0: np.ndarray, const: ChainConstants
) -> tuple[np.ndarray, np.ndarray]:
    """The joints' actuator torques (:func:`~wormsim.forces.actuator_torques`) and angle rates at ``q, v``
    (shape (2N,) each) with the commands ``psi0`` (N-2,): shapes (N-2,) each."""
    psi = joint_angles(q)
    psi_rate = joint_angle_rates(q, v)
    torque = actuator_torques(
        psi,
        psi_rate,
        psi0,
        const.stiffness,
        const.damping,
        const.drive_law,
        const.torque_limit,
        const.inv_speed_limit,
    )
    return torque, psi_rate


@njit(cache=True)
def actuator_outputs_at(
    times: np.ndarray, states: np.ndarray, base_lengths: np.ndarray, pres: Prescribed, const: ChainConstants
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`actuator_outputs` at the times ``times`` (K,) and states ``states`` (K, 4N+5) with the built-in
    drive: shapes (K, N-2) each."""
    n = base_lengths.shape[0] + 1
    torque = np.empty((times.shape[0], n - 2))
    rate = np.empty((times.shape[0], n - 2))
    for k in range(times.shape[0]):
        psi0, _ = drive_angles(
            times[k], n, pres.amplitude, pres.omega, pres.theta, pres.offset, pres.soft_start, pres.harmonics
        )
        y = states[k]
        tau, psi_rate = actuator_outputs(y[: 2 * n], y[2 * n : 4 * n], psi0, const)
        for j in range(n - 2):
            torque[k, j], rate[k, j] = tau[j], psi_rate[j]
    return torque, rate


@njit(cache=True)
def prescribed_series(
    t: np.ndarray, base_lengths: np.ndarray, pres: Prescribed
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`prescribed_motion` at every time of ``t`` (shape (T,)); arrays of shape (T, N-1) and (T, N-2)."""
    nr = base_lengths.shape[0]
    out = (
        np.empty((t.shape[0], nr)),
        np.empty((t.shape[0], nr)),
        np.empty((t.shape[0], nr)),
        np.empty((t.shape[0], nr - 1)),
        np.empty((t.shape[0], nr - 1)),
    )
    for s in range(t.shape[0]):
        lengths, rates, accels, psi0, psi0_rate = prescribed_motion(t[s], base_lengths, pres)
        # loops, not row assignments: those compile numba's shape-mismatch message (about 1 s of the first run)
        for a in range(nr):
            out[0][s, a], out[1][s, a], out[2][s, a] = lengths[a], rates[a], accels[a]
        for j in range(nr - 1):
            out[3][s, j], out[4][s, j] = psi0[j], psi0_rate[j]
    return out


class SampleSeries(NamedTuple):
    """What :func:`sample_series` derives at every saved sample (``T`` samples)."""

    normal: np.ndarray
    """Normal ground forces, shape (T, N), N."""
    friction: np.ndarray
    """Friction forces (kinetic or static), shape (T, N), N."""
    psi: np.ndarray
    """Joint angles, shape (T, N-2), rad."""
    multipliers: np.ndarray
    """Rod multipliers, shape (T, N-1), N/m."""
    spring_energy: np.ndarray
    """Energy of the torsional springs, shape (T,), J."""
    actuator_torque: np.ndarray
    """The torque each joint's actuator delivers along ``+psi`` (:func:`~wormsim.forces.actuator_torque`), shape
    (T, N-2), N m."""
    psi_rate: np.ndarray
    """Joint angle rates, shape (T, N-2), rad/s."""


@njit(cache=True)
def sample_series(
    y: np.ndarray,
    mode: np.ndarray,
    masses: np.ndarray,
    lengths: np.ndarray,
    rates: np.ndarray,
    accels: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
    const: ChainConstants,
) -> SampleSeries:
    """Forces, angles, spring energy and actuator torques at every saved sample, in one compiled pass.

    Parameters
    ----------
    y : ndarray, shape (T, 4N+5)
    mode : ndarray of int, shape (T, N)
    lengths, rates, accels : ndarray, shape (T, N-1)
        Rod lengths and their derivatives at the samples.
    psi0, psi0_rate : ndarray, shape (T, N-2)
        Muscle rest angles and their rates at the samples.

    Returns
    -------
    SampleSeries
    """
    samples = y.shape[0]
    n = masses.shape[0]
    normal = np.empty((samples, n))
    friction = np.empty((samples, n))
    psi = np.empty((samples, n - 2))
    actuator = np.empty((samples, n - 2))
    psi_rate = np.empty((samples, n - 2))
    lam = np.empty((samples, n - 1))
    spring = np.empty(samples)
    for s in range(samples):
        inputs = planar_inputs(lengths[s], rates[s], accels[s], psi0[s], psi0_rate[s])
        motion = planar_motion(y[s, : 2 * n], y[s, 2 * n : 4 * n], masses, inputs, mode[s].astype(np.int64), const)
        for p in range(n):  # loops, not row assignments (those compile numba's shape-mismatch message)
            normal[s, p] = motion.normal[p]
            friction[s, p] = motion.friction[0, p]
        for j in range(n - 2):
            psi[s, j] = motion.angles[0, j]
            psi_rate[s, j] = motion.angle_rates[0, j]
            actuator[s, j] = motion.actuator[0, j]
        for a in range(n - 1):
            lam[s, a] = motion.multipliers[a]
        spring[s] = spring_energy(motion.angles[0], psi0[s], const.stiffness, const.drive_law)
    return SampleSeries(normal, friction, psi, lam, spring, actuator, psi_rate)
