"""The spatial chain's state, its built-in waves and what is derived from it; its equations of motion are the
chain's (:func:`wormsim.dynamics.chain_motion`, in three dimensions).

The first-order state is ``y = [x, y, z, x', y', z', n_x, n_y, n_z, W, W+]`` with shape ``(6N + 3(N-1) + 5,)``:
node positions and velocities (``N`` each per axis), the memories of the rods' lateral axes (``N - 1`` each
per axis; see :mod:`wormsim.spatial.geometry`), the four works of the energy balance and the actuators' positive work.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import AIR, COULOMB, STICK, node_contact_states
from wormsim.dynamics import ChainConstants, ChainInputs, ChainMotion, chain_motion, chain_rates
from wormsim.forces import actuator_torques, spring_energy, travelling_wave
from wormsim.kinematics import rod_length_wave
from wormsim.spatial.geometry import joint_bending

if TYPE_CHECKING:
    from wormsim.chain import ChainBody

N_QUADRATURES = 5
"""Works after the directors: actuator, joint damping, ground normal, friction; actuators' positive work."""
STOP_SPEED = 1e-7
"""m/s: under Coulomb friction a sliding node whose velocity along its slide's direction falls to half this
(:func:`slide_events`) is tried as stuck,
and a released node starts with this speed in its slip direction (the direction of Coulomb friction is that of
the velocity, undefined at rest; its kinetic energy, ~1e-14 J, is far below the integrator's tolerance).  The
friction's stiffness across the slide is mu F_n / |v|: at 1e-9 m/s the reference integrator's Newton
iterations fail step after step while a released node creeps (a 1 s driven gait takes a hundred times as long,
nearly all of it in the releases of the first 0.1 s); at 1e-7 m/s the mean speed is the same to 3e-8 m/s."""


class SpatialSampleSeries(NamedTuple):
    """What :func:`spatial_sample_series` derives at every saved sample (``T`` samples)."""

    normal: np.ndarray
    """shape (T, N), N"""
    friction: np.ndarray
    """Ground-plane friction forces, shape (T, 2, N), N."""
    psi: np.ndarray
    """Vertical bending angles, shape (T, N-2), rad."""
    psi_lateral: np.ndarray
    """Lateral bending angles, shape (T, N-2), rad."""
    psi0: np.ndarray
    """The vertical wave's commands (rest angles, rad, or torques, N m), shape (T, N-2)."""
    psi0_lateral: np.ndarray
    """The lateral wave's commands, shape (T, N-2)."""
    multipliers: np.ndarray
    """shape (T, N-1), N/m"""
    spring_energy: np.ndarray
    """Both bending planes' springs, shape (T,), J."""
    actuator_torque: np.ndarray
    """The actuators' torques along the vertical angles, shape (T, N-2), N m."""
    actuator_torque_lateral: np.ndarray
    """Along the lateral angles, shape (T, N-2), N m."""
    psi_rate: np.ndarray
    """Rates of the vertical angles, shape (T, N-2), rad/s."""
    psi_rate_lateral: np.ndarray
    """Rates of the lateral angles, shape (T, N-2), rad/s."""


@njit(cache=True)
def joint_state(y: np.ndarray, n: int) -> np.ndarray:
    """The vertical and lateral angles of every joint and their rates at the state ``y`` (the layout of
    :func:`unpack_state`), shape (4, N-2): ``psi, psi_lateral, psi', psi_lateral'`` (for a controller,
    :mod:`wormsim.control`; the angles of :func:`~wormsim.dynamics.chain_motion`, without its forces)."""
    pos, vel, directors = unpack_state(y, n)
    out = np.empty((4, max(n - 2, 0)))
    rods = np.empty((3, max(n - 1, 0)))
    for a in range(n - 1):
        for d in range(3):
            rods[d, a] = pos[d, a + 1] - pos[d, a]
    grad = np.empty((4, 3))
    for j in range(n - 2):
        out[0, j], out[1, j] = joint_bending(rods, directors, j, grad)
        rate_v = rate_l = 0.0
        for d in range(3):
            va = vel[d, j + 1] - vel[d, j]
            vb = vel[d, j + 2] - vel[d, j + 1]
            rate_v += grad[0, d] * va + grad[1, d] * vb
            rate_l += grad[2, d] * va + grad[3, d] * vb
        out[2, j], out[3, j] = rate_v, rate_l
    return out


@njit(cache=True)
def spatial_state(y: np.ndarray, n: int, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What a controller sees of the state ``y`` (:class:`wormsim.control.ControlState`), in one compiled call:
    the node positions and velocities (3, N), the joints' angles and rates (4, N-2, :func:`joint_state`) and the
    contact states of the ``modes`` (N,) int8 (:func:`~wormsim.contact.node_contact_states`)."""
    positions = y[: 3 * n].copy().reshape(3, n)
    velocities = y[3 * n : 6 * n].copy().reshape(3, n)
    return positions, velocities, joint_state(y, n), node_contact_states(modes)


@njit(cache=True)
def slide_events(vel: np.ndarray, slide_axes: np.ndarray, mode: np.ndarray, law: int, events: np.ndarray) -> None:
    """The friction events of the sliding nodes under Coulomb friction, into ``events[N:]`` (shape (2N,)).

    A node slides on from the last mode switch along ``u = slide_axes[:, i]``, its unit ground-plane velocity
    there; the slide runs out when ``v . u`` falls to ``STOP_SPEED / 2``.  The function is signed: a velocity
    that passes through zero within one step (as it does where the friction holding a node at rest switches
    sides, a sliding mode in Filippov's sense, or where the rods drive a node to reverse) changes its sign,
    where the speed ``|v|`` would dip and rise again between two step ends unseen.  A slide that turns by
    more than a right angle ends too, with its speed: :meth:`~wormsim.spatial.worm.SpatialWorm.settle` keeps
    it sliding, along its new direction.

    Parameters
    ----------
    vel : ndarray, shape (3, N)
    slide_axes : ndarray, shape (2, N)
    mode : ndarray of int, shape (N,)
    law : int
        :data:`~wormsim.contact.COULOMB` or :data:`~wormsim.contact.SMOOTH` (no friction events).
    events : ndarray, shape (2N,)
        As :func:`~wormsim.dynamics.chain_motion` leaves them; the sliding nodes' entries are overwritten.
    """
    n = mode.shape[0]
    if law != COULOMB:
        return
    for i in range(n):
        if mode[i] != AIR and mode[i] != STICK:
            events[n + i] = vel[0, i] * slide_axes[0, i] + vel[1, i] * slide_axes[1, i] - 0.5 * STOP_SPEED


@njit(cache=True)
def actuator_outputs(
    y: np.ndarray, n: int, psi0: np.ndarray, lat0: np.ndarray, const: ChainConstants
) -> tuple[np.ndarray, np.ndarray]:
    """Each actuator's torque (:func:`~wormsim.forces.actuator_torques`, N m) and rate (rad/s) at the state
    ``y`` with the commands ``psi0``, ``lat0`` (N-2,): the vertical angles' then the lateral's, shapes (2 (N-2),)
    each (:mod:`wormsim.demands`)."""
    angles = joint_state(y, n)
    nj = angles.shape[1]
    torque = np.empty(2 * nj)
    rate = np.empty(2 * nj)
    vertical = actuator_torques(
        angles[0],
        angles[2],
        psi0,
        const.stiffness,
        const.damping,
        const.drive_law,
        const.torque_limit,
        const.inv_speed_limit,
    )
    lateral = actuator_torques(
        angles[1],
        angles[3],
        lat0,
        const.stiffness_lateral,
        const.damping_lateral,
        const.drive_law_lateral,
        const.torque_limit_lateral,
        const.inv_speed_limit_lateral,
    )
    for j in range(nj):
        torque[j], torque[nj + j] = vertical[j], lateral[j]
        rate[j], rate[nj + j] = angles[2, j], angles[3, j]
    return torque, rate


@njit(cache=True)
def actuator_outputs_at(
    times: np.ndarray,
    states: np.ndarray,
    n: int,
    vertical: np.ndarray,
    lateral: np.ndarray,
    const: ChainConstants,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`actuator_outputs` at the times ``times`` (K,) and states ``states`` (K, state_size) of ``n`` nodes
    with the waves ``vertical``, ``lateral`` (the layout of :func:`motion_at`'s): shapes (K, 2 (N-2)) each."""
    nj = max(n - 2, 0)
    torque = np.empty((times.shape[0], 2 * nj))
    rate = np.empty((times.shape[0], 2 * nj))
    for k in range(times.shape[0]):
        t = times[k]
        psi0 = wave_commands(t, n, vertical)[0]
        lat0 = wave_commands(t, n, lateral)[0]
        tau, psi_rate = actuator_outputs(states[k], n, psi0, lat0, const)
        for a in range(2 * nj):
            torque[k, a], rate[k, a] = tau[a], psi_rate[a]
    return torque, rate


@njit(cache=True)
def wave_commands(t: float, n: int, wave: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The commands of the travelling wave ``wave`` (a parameter array, ``WAVE_AMPLITUDE ..`` of
    :mod:`wormsim.chain`) at the ``N - 2`` joints of ``n`` nodes at time ``t``, and their rates
    (:func:`~wormsim.forces.travelling_wave`)."""
    return travelling_wave(t, n, wave[0], wave[1], wave[2], wave[3], wave[4], wave[5], wave[6:])


@njit(cache=True)
def unpack_state(y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views of the state ``y`` (see the module docstring): positions, velocities (3, N), directors (3, N-1)."""
    pos = y[: 3 * n].reshape((3, n))
    vel = y[3 * n : 6 * n].reshape((3, n))
    directors = y[6 * n : 6 * n + 3 * (n - 1)].reshape((3, n - 1))
    return pos, vel, directors


@njit(cache=True)
def spatial_derivative(
    t: float,
    y: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> np.ndarray:
    """``dy/dt`` of the spatial state in one contact mode.

    Parameters
    ----------
    t : float
    y : ndarray, shape (6N + 3(N-1) + 5,)
    body : ChainBody
        The masses, the rods' base lengths, the vertical and the lateral travelling waves (``WAVE_AMPLITUDE ..``
        of :mod:`wormsim.chain`: :func:`wormsim.forces.travelling_wave`'s arguments) and the rod-length wave
        ``[eps, Omega, kappa]`` (:func:`wormsim.kinematics.rod_length_wave`).
    mode : ndarray of int, shape (N,)
    const : ChainConstants
    """
    return chain_rates(y, motion_at(t, y, body, mode, const), mode)


@njit(cache=True)
def motion_at(
    t: float,
    y: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> ChainMotion:
    """:func:`~wormsim.dynamics.chain_motion` at state ``y`` and time ``t`` with the built-in waves (see
    :func:`spatial_derivative`)."""
    n = body.masses.shape[0]
    pos, vel, directors = unpack_state(y, n)
    stretch = body.stretch
    lengths, rates, accels = rod_length_wave(t, body.base_lengths, stretch[0], stretch[1], stretch[2])
    psi0, psi0_rate = wave_commands(t, n, body.vertical)
    lat0, lat0_rate = wave_commands(t, n, body.lateral)
    inputs = ChainInputs(lengths, rates, accels, np.stack((psi0, lat0)), np.stack((psi0_rate, lat0_rate)))
    return chain_motion(
        np.ascontiguousarray(pos),
        np.ascontiguousarray(vel),
        np.ascontiguousarray(directors),
        body.masses,
        inputs,
        mode,
        const,
    )


@njit(cache=True)
def spatial_sample_series(
    y: np.ndarray,
    mode: np.ndarray,
    t: np.ndarray,
    body: ChainBody,
    const: ChainConstants,
) -> SpatialSampleSeries:
    """Forces, angles, the springs' energy and the actuators' torques at every saved sample of a spatial run, in
    one compiled pass."""
    samples = y.shape[0]
    n = body.masses.shape[0]
    normal = np.empty((samples, n))
    friction = np.empty((samples, 2, n))
    psi = np.empty((samples, n - 2))
    lat = np.empty((samples, n - 2))
    psi0 = np.empty((samples, n - 2))
    lat0 = np.empty((samples, n - 2))
    lam = np.empty((samples, n - 1))
    spring = np.empty(samples)
    act = np.empty((samples, n - 2))
    act_lat = np.empty((samples, n - 2))
    rate = np.empty((samples, n - 2))
    rate_lat = np.empty((samples, n - 2))
    for s in range(samples):
        motion = motion_at(t[s], y[s], body, mode[s].astype(np.int64), const)
        p0 = wave_commands(t[s], n, body.vertical)[0]
        l0 = wave_commands(t[s], n, body.lateral)[0]
        normal[s] = motion.normal
        friction[s] = motion.friction
        psi[s] = motion.angles[0]
        lat[s] = motion.angles[1]
        psi0[s] = p0
        lat0[s] = l0
        lam[s] = motion.multipliers
        act[s] = motion.actuator[0]
        act_lat[s] = motion.actuator[1]
        rate[s] = motion.angle_rates[0]
        rate_lat[s] = motion.angle_rates[1]
        spring[s] = spring_energy(motion.angles[0], p0, const.stiffness, const.drive_law) + spring_energy(
            motion.angles[1], l0, const.stiffness_lateral, const.drive_law_lateral
        )
    return SpatialSampleSeries(normal, friction, psi, lat, psi0, lat0, lam, spring, act, act_lat, rate, rate_lat)
