"""Equations of motion of the spatial chain, in descriptor form with Baumgarte stabilisation (eqs. 16-18 in 3-D).

The first-order state is ``y = [x, y, z, x', y', z', n_x, n_y, n_z, W, W+]`` with shape ``(6N + 3(N-1) + 5,)``:
node positions and velocities (``N`` each per axis), the memories of the rods' lateral axes (``N - 1`` each
per axis; see :mod:`wormsim.spatial.geometry`), the four works of the energy balance and the actuators' positive work.

Every law is the spatial one, written once: the bending angles and their gradients
(:func:`~wormsim.spatial.geometry.bending_gradients`), the joints' spring-dampers, the Kelvin-Voigt ground
(eq. 13), the anisotropic friction (:func:`~wormsim.spatial.friction.friction_force`) and the rods (eq. 4),
whose multipliers solve the tridiagonal Schur complement in O(N) as in the planar model.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import AIR, COULOMB, STICK, ground_indicator, kelvin_voigt, node_contact_states
from wormsim.dynamics import solve_tridiagonal
from wormsim.forces import ANGLE, actuator_torques, servo_joint, spring_energy, travelling_wave
from wormsim.kinematics import rod_length_wave
from wormsim.selfcontact import self_contact_forces
from wormsim.spatial.friction import body_tangent, friction_force, static_excess
from wormsim.spatial.geometry import bending_gradients, joint_bending, memory_rate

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


class SpatialConstants(NamedTuple):
    """Scalar constants of the spatial model, in the form the compiled kernels take."""

    stiffness: float
    damping: float
    stiffness_lateral: float
    damping_lateral: float
    gravity: tuple[float, float, float]
    """Gravity's acceleration ``(g_x, g_y, g_z)`` in the ground's frame, m/s^2 (flat ground: ``(0, 0, -g)``)."""
    k_ground: float
    b_ground: float
    mu_forward: float
    mu_backward: float
    mu_lateral: float
    mu0_forward: float
    mu0_backward: float
    mu0_lateral: float
    v_eps: float
    law: int
    """:data:`wormsim.contact.COULOMB` or :data:`~wormsim.contact.SMOOTH`."""
    alpha: float
    beta: float
    compliance: float
    drive_law: int = ANGLE
    """Law of the vertical wave: :data:`~wormsim.forces.ANGLE` (rest angles) or :data:`~wormsim.forces.TORQUE`
    (actuator torques, N m)."""
    drive_law_lateral: int = ANGLE
    """Law of the lateral wave."""
    torque_limit: float = math.inf
    """The vertical bending servos' stall torque, N m (:func:`~wormsim.forces.servo_torque`; inf: no limit)."""
    inv_speed_limit: float = 0.0
    """``1 / omega_0`` of their no-load speed, s/rad (0: none)."""
    torque_limit_lateral: float = math.inf
    """The lateral bending servos' stall torque, N m."""
    inv_speed_limit_lateral: float = 0.0
    """``1 / omega_0`` of theirs, s/rad."""
    contact_radius: float = 0.0
    """The rods' capsule radius, m (:mod:`wormsim.selfcontact`; 0: no self-contact)."""
    contact_stiffness: float = 0.0
    """The self-contact's Kelvin-Voigt stiffness, N/m."""
    contact_damping: float = 0.0
    """Its damping, N s/m."""


class SpatialMotion(NamedTuple):
    """Everything one evaluation of the spatial equations of motion yields."""

    acceleration: np.ndarray
    """Node accelerations, shape (3, N)."""
    director_rates: np.ndarray
    """``m'`` of each rod's axis memory, shape (3, N-1)."""
    multipliers: np.ndarray
    """Rod multipliers, shape (N-1,)."""
    normal: np.ndarray
    """Normal ground forces, shape (N,)."""
    friction: np.ndarray
    """Ground-plane friction forces (kinetic or static), shape (2, N)."""
    psi: np.ndarray
    """Vertical bending angles, shape (N-2,)."""
    psi_lateral: np.ndarray
    """Lateral bending angles, shape (N-2,)."""
    power: np.ndarray
    """``[actuator, joint damping, ground normal, friction, actuators' positive power]``, shape (5,)."""
    events: np.ndarray
    """Mode-validity functions, shape (2N,): contact, then friction; a mode holds while its entry is >= 0."""
    actuator: np.ndarray
    """The torques the joints' actuators deliver along their vertical and lateral angles
    (:func:`~wormsim.forces.actuator_torque`), shape (2, N-2), N m."""
    angle_rates: np.ndarray
    """Rates of the vertical and lateral angles, shape (2, N-2), rad/s."""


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
def node_tangents(pos: np.ndarray) -> tuple[np.ndarray, bool]:
    """Unit ground-plane body tangents at the nodes (see :mod:`wormsim.spatial.friction`), shape (2, N).

    Returns the tangents and whether all are defined (a vertical chord has none).
    """
    n = pos.shape[1]
    out = np.empty((2, n))
    ok = True
    for i in range(n):
        lo = max(i - 1, 0)
        hi = min(i + 1, n - 1)
        tx, ty, good = body_tangent(pos[0, lo], pos[1, lo], pos[0, hi], pos[1, hi])
        out[0, i] = tx
        out[1, i] = ty
        ok = ok and good
    return out, ok


@njit(cache=True)
def schur_complement(
    pos: np.ndarray, inv_mass: np.ndarray, lengths: np.ndarray, compliance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tridiagonal ``S = phi_q W phi_q^T`` of the multipliers' equation (18): ``S_ii = 4 sum_d r_i,d^2 (W_d,i +
    W_d,i+1)`` plus the relative compliance, ``S_i,i+1 = -4 sum_d r_i,d W_d,i+1 r_i+1,d`` (``r_i = P_{i+1} - P_i``,
    eq. 4).

    Parameters
    ----------
    pos, inv_mass : ndarray, shape (dim, N)
        Positions and inverse masses per axis (a zero holds that coordinate); the last axis is the vertical.
    lengths : ndarray, shape (N-1,)
        Prescribed rod lengths ``L_i(t)`` (the compliance is relative to ``4 L_i^2 (W_z,i + W_z,i+1)``).
    compliance : float

    Returns
    -------
    lower, diag, upper : ndarray, shape (N-1,)
        ``lower[i]`` multiplies ``lam[i-1]`` in row ``i``, ``upper[i]`` multiplies ``lam[i+1]``.
    """
    dim, n = pos.shape
    nr = n - 1
    up = dim - 1
    lower = np.zeros(nr)
    diag = np.empty(nr)
    upper = np.zeros(nr)
    for i in range(nr):
        d_ii = 0.0
        off = 0.0
        for d in range(dim):
            r = pos[d, i + 1] - pos[d, i]
            d_ii += r * r * (inv_mass[d, i] + inv_mass[d, i + 1])
            if i + 1 < nr:
                off += r * (pos[d, i + 2] - pos[d, i + 1]) * inv_mass[d, i + 1]
        diag[i] = 4.0 * d_ii + compliance * 4.0 * lengths[i] ** 2 * (inv_mass[up, i] + inv_mass[up, i + 1])
        if i + 1 < nr:
            upper[i] = -4.0 * off
            lower[i + 1] = -4.0 * off
    return lower, diag, upper


@njit(cache=True)
def rod_multipliers(
    pos: np.ndarray,
    vel: np.ndarray,
    force: np.ndarray,
    inv_mass: np.ndarray,
    lengths: np.ndarray,
    length_rates: np.ndarray,
    length_accels: np.ndarray,
    alpha: float,
    beta: float,
    compliance: float,
) -> np.ndarray:
    """Rod multipliers of eq. (18) for the applied forces ``force``, by the tridiagonal Schur complement.

    Parameters
    ----------
    pos, vel, force, inv_mass : ndarray, shape (dim, N)
        Positions, velocities, applied forces and inverse masses per axis (a zero holds that coordinate).
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
    alpha, beta, compliance : float
        Baumgarte parameters (eq. 17) and the relative regularisation of the planar model.

    Returns
    -------
    ndarray, shape (N-1,)
        ``lam``; the constraint force on node ``k`` is ``2 (r_{k-1} lam_{k-1} - r_k lam_k)``.
    """
    dim, n = pos.shape
    nr = n - 1
    lower, diag, upper = schur_complement(pos, inv_mass, lengths, compliance)
    rhs = np.empty(nr)
    for i in range(nr):
        jwf = 0.0
        phi = -(lengths[i] ** 2)
        phid = -2.0 * lengths[i] * length_rates[i]
        bias = -2.0 * (length_rates[i] ** 2 + lengths[i] * length_accels[i])
        for d in range(dim):
            r = pos[d, i + 1] - pos[d, i]
            rd = vel[d, i + 1] - vel[d, i]
            jwf += r * (inv_mass[d, i + 1] * force[d, i + 1] - inv_mass[d, i] * force[d, i])
            phi += r * r
            phid += 2.0 * r * rd
            bias += 2.0 * rd * rd
        eta = -bias - 2.0 * alpha * phid - beta * beta * phi
        rhs[i] = 2.0 * jwf - eta
    return solve_tridiagonal(lower, diag, upper, rhs)


class JointLoads(NamedTuple):
    """What the joints of the spatial chain do at one state (:func:`joint_loads`)."""

    force: np.ndarray
    """Generalized forces of the joint torques on the nodes, shape (3, N), N."""
    psi: np.ndarray
    """Vertical bending angles, shape (N-2,)."""
    psi_lateral: np.ndarray
    """Lateral bending angles, shape (N-2,)."""
    actuator: np.ndarray
    """The actuators' torques along the vertical and lateral angles, shape (2, N-2), N m."""
    angle_rates: np.ndarray
    """Rates of the vertical and lateral angles, shape (2, N-2), rad/s."""
    actuator_power: float
    """Power of the drives, W."""
    positive_power: float
    """Its positive parts summed over the joints' angles, W."""
    damping_power: float
    """Power of the joints' dampers (negative), W."""


@njit(cache=True)
def joint_loads(
    pos: np.ndarray,
    vel: np.ndarray,
    directors: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
    lat0: np.ndarray,
    lat0_rate: np.ndarray,
    const: SpatialConstants,
) -> JointLoads:
    """Each joint's two angles with their gradients and rates, its torques under its law and servo
    (:func:`~wormsim.forces.servo_joint`), as force pairs on the nodes, and the drives' and dampers' powers (the
    arguments as :func:`spatial_motion`'s)."""
    n = pos.shape[1]
    nj = n - 2
    force = np.zeros((3, n))
    psi = np.empty(max(nj, 0))
    lat = np.empty(max(nj, 0))
    p_act = 0.0
    p_pos = 0.0
    p_damp = 0.0
    actuator = np.empty((2, max(nj, 0)))
    angle_rates = np.empty((2, max(nj, 0)))
    for j in range(nj):
        ra = pos[:, j + 1] - pos[:, j]
        rb = pos[:, j + 2] - pos[:, j + 1]
        va = vel[:, j + 1] - vel[:, j]
        vb = vel[:, j + 2] - vel[:, j + 1]
        pv, pl, dva, dvb, dla, dlb = bending_gradients(ra, rb, directors[:, j])
        pv_rate = np.sum(dva * va) + np.sum(dvb * vb)
        pl_rate = np.sum(dla * va) + np.sum(dlb * vb)
        psi[j] = pv
        lat[j] = pl
        angle_rates[0, j] = pv_rate
        angle_rates[1, j] = pl_rate
        tau, power_v, actuator[0, j] = servo_joint(
            pv,
            pv_rate,
            psi0[j],
            psi0_rate[j],
            const.stiffness,
            const.damping,
            const.drive_law,
            const.torque_limit,
            const.inv_speed_limit,
        )
        tau_l, power_l, actuator[1, j] = servo_joint(
            pl,
            pl_rate,
            lat0[j],
            lat0_rate[j],
            const.stiffness_lateral,
            const.damping_lateral,
            const.drive_law_lateral,
            const.torque_limit_lateral,
            const.inv_speed_limit_lateral,
        )
        # generalized force -tau d psi / dq; d/dP_j = -d/dra, d/dP_{j+1} = d/dra - d/drb, d/dP_{j+2} = d/drb
        ga = tau * dva + tau_l * dla
        gb = tau * dvb + tau_l * dlb
        force[:, j] += ga
        force[:, j + 1] -= ga - gb
        force[:, j + 2] -= gb
        p_act += power_v + power_l
        p_pos += max(power_v, 0.0) + max(power_l, 0.0)
        p_damp -= const.damping * pv_rate * pv_rate + const.damping_lateral * pl_rate * pl_rate
    return JointLoads(force, psi, lat, actuator, angle_rates, p_act, p_pos, p_damp)


@njit(cache=True)
def spatial_motion(
    pos: np.ndarray,
    vel: np.ndarray,
    directors: np.ndarray,
    masses: np.ndarray,
    lengths: np.ndarray,
    length_rates: np.ndarray,
    length_accels: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
    lat0: np.ndarray,
    lat0_rate: np.ndarray,
    mode: np.ndarray,
    const: SpatialConstants,
) -> SpatialMotion:
    """The spatial chain's equations of motion in one contact/friction mode.

    Parameters
    ----------
    pos, vel : ndarray, shape (3, N)
    directors : ndarray, shape (3, N-1)
        The memories of the rods' lateral axes (:func:`wormsim.spatial.geometry.lateral_axis`).
    masses : ndarray, shape (N,)
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
    psi0, psi0_rate, lat0, lat0_rate : ndarray, shape (N-2,)
        Vertical and lateral rest angles and their rates.
    mode : ndarray of int, shape (N,)
        :data:`~wormsim.contact.AIR`, :data:`~wormsim.contact.STICK` or sliding (any other value).
    const : SpatialConstants

    Returns
    -------
    SpatialMotion
    """
    joints = joint_loads(pos, vel, directors, psi0, psi0_rate, lat0, lat0_rate, const)
    force = joints.force
    p_contact = add_self_contact(pos, vel, force, const)
    tangents, _ = node_tangents(pos)
    ground = add_ground_loads(pos, vel, masses, mode, tangents, force, const)
    inv_mass = ground.inv_mass
    lam = rod_multipliers(
        pos, vel, force, inv_mass, lengths, length_rates, length_accels, const.alpha, const.beta, const.compliance
    )
    acc = node_accelerations(pos, force, inv_mass, lam, mode, ground.friction)
    power = np.zeros(5)
    power[0] = joints.actuator_power
    power[1] = joints.damping_power
    power[2] = np.sum(ground.normal * vel[2]) + p_contact  # the self-contact's counted with the ground's normal
    power[3] = np.sum(ground.friction[0] * vel[0] + ground.friction[1] * vel[1])
    power[4] = joints.positive_power
    return SpatialMotion(
        acc,
        director_rates(pos, directors),
        lam,
        ground.normal,
        ground.friction,
        joints.psi,
        joints.psi_lateral,
        power,
        mode_events(pos, vel, mode, ground.normal, ground.friction, tangents, const),
        joints.actuator,
        joints.angle_rates,
    )


@njit(cache=True)
def add_self_contact(pos: np.ndarray, vel: np.ndarray, force: np.ndarray, const: SpatialConstants) -> float:
    """Add the self-contact's forces (:func:`~wormsim.selfcontact.self_contact_forces`) to ``force`` (3, N) in
    place, where the body has a contact radius; their power, W (0 without self-contact)."""
    p_contact = 0.0
    if const.contact_radius > 0.0:
        n = pos.shape[1]
        contact = np.zeros((3, n))
        self_contact_forces(pos, vel, const.contact_radius, const.contact_stiffness, const.contact_damping, contact)
        for i in range(n):
            for d in range(3):
                force[d, i] += contact[d, i]
                p_contact += contact[d, i] * vel[d, i]
    return p_contact


class GroundLoads(NamedTuple):
    """What gravity and the ground do at one state in one contact mode (:func:`add_ground_loads`)."""

    normal: np.ndarray
    """Normal ground forces, shape (N,), N (zero in the air)."""
    friction: np.ndarray
    """Kinetic friction on the sliding nodes, shape (2, N), N (zero elsewhere: a stuck node's static friction
    follows from the accelerations, :func:`node_accelerations`)."""
    inv_mass: np.ndarray
    """Inverse masses per axis, shape (3, N), 1/kg: zero in the ground plane where a node is stuck."""


@njit(cache=True)
def inverse_masses(masses: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Diagonal of ``W = M^-1`` per axis, shape (3, N): zero along x and y on stuck nodes (their ground-plane
    velocity is held)."""
    n = masses.shape[0]
    inv_mass = np.empty((3, n))
    for i in range(n):
        w = 1.0 / masses[i]
        held = mode[i] == STICK
        inv_mass[0, i] = 0.0 if held else w
        inv_mass[1, i] = 0.0 if held else w
        inv_mass[2, i] = w
    return inv_mass


@njit(cache=True)
def add_ground_loads(
    pos: np.ndarray,
    vel: np.ndarray,
    masses: np.ndarray,
    mode: np.ndarray,
    tangents: np.ndarray,
    force: np.ndarray,
    const: SpatialConstants,
) -> GroundLoads:
    """Add gravity, the normal ground forces and the sliding nodes' friction to ``force`` (3, N) in place, with the
    body tangents ``tangents`` (2, N) (:func:`node_tangents`); the ground's forces and the inverse masses that
    hold the stuck nodes."""
    n = masses.shape[0]
    normal = np.zeros(n)
    friction = np.zeros((2, n))
    for i in range(n):
        for d in range(3):
            force[d, i] += masses[i] * const.gravity[d]
        if mode[i] == AIR:
            continue
        normal[i] = kelvin_voigt(pos[2, i], vel[2, i], const.k_ground, const.b_ground)
        force[2, i] += normal[i]
        if mode[i] != STICK:
            fx, fy = friction_force(
                vel[0, i],
                vel[1, i],
                tangents[0, i],
                tangents[1, i],
                normal[i],
                const.mu_forward,
                const.mu_backward,
                const.mu_lateral,
                const.law,
                const.v_eps,
            )
            friction[0, i] = fx
            friction[1, i] = fy
            force[0, i] += fx
            force[1, i] += fy
    return GroundLoads(normal, friction, inverse_masses(masses, mode))


@njit(cache=True)
def node_accelerations(
    pos: np.ndarray, force: np.ndarray, inv_mass: np.ndarray, lam: np.ndarray, mode: np.ndarray, friction: np.ndarray
) -> np.ndarray:
    """Node accelerations (3, N) under the applied forces ``force`` and the rods' constraint forces of the
    multipliers ``lam`` (:func:`rod_multipliers`); the static friction that holds each stuck node (the reaction
    its zero inverse mass leaves) is written into ``friction`` (2, N)."""
    n = pos.shape[1]
    nr = n - 1
    acc = np.empty((3, n))
    for k in range(n):
        for d in range(3):
            c = 0.0
            if k > 0:
                c += 2.0 * (pos[d, k] - pos[d, k - 1]) * lam[k - 1]
            if k < nr:
                c -= 2.0 * (pos[d, k + 1] - pos[d, k]) * lam[k]
            reaction = force[d, k] - c
            acc[d, k] = inv_mass[d, k] * reaction
            if d < 2 and mode[k] == STICK:
                friction[d, k] = -reaction  # the static friction that holds the node
    return acc


@njit(cache=True)
def director_rates(pos: np.ndarray, directors: np.ndarray) -> np.ndarray:
    """``m'`` of each rod's axis memory (:func:`~wormsim.spatial.geometry.memory_rate`), shape (3, N-1)."""
    nr = pos.shape[1] - 1
    rates = np.empty((3, nr))
    for a in range(nr):
        rates[:, a] = memory_rate(directors[:, a], pos[:, a + 1] - pos[:, a])
    return rates


@njit(cache=True)
def mode_events(
    pos: np.ndarray,
    vel: np.ndarray,
    mode: np.ndarray,
    normal: np.ndarray,
    friction: np.ndarray,
    tangents: np.ndarray,
    const: SpatialConstants,
) -> np.ndarray:
    """The mode-validity functions (:attr:`SpatialMotion.events`), shape (2N,): each node's contact indicator
    (negated in the air), then a stuck node's margin to its static ellipse (:func:`static_excess`), 1 elsewhere
    (a slide's end needs the slide's start direction: :func:`slide_events` sets it)."""
    n = pos.shape[1]
    events = np.empty(2 * n)
    for i in range(n):
        indicator = ground_indicator(pos[2, i], vel[2, i], const.k_ground, const.b_ground)
        events[i] = -indicator if mode[i] == AIR else indicator
        events[n + i] = 1.0
        if mode[i] == STICK:
            events[n + i] = -static_excess(
                friction[0, i],
                friction[1, i],
                tangents[0, i],
                tangents[1, i],
                normal[i],
                const.mu0_forward,
                const.mu0_backward,
                const.mu0_lateral,
            )
    return events


@njit(cache=True)
def joint_state(y: np.ndarray, n: int) -> np.ndarray:
    """The vertical and lateral angles of every joint and their rates at the state ``y`` (the layout of
    :func:`unpack_state`), shape (4, N-2): ``psi, psi_lateral, psi', psi_lateral'`` (for a controller,
    :mod:`wormsim.control`; the angles of :func:`spatial_motion`, without its forces)."""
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
        As :func:`spatial_motion` leaves them; the sliding nodes' entries are overwritten.
    """
    n = mode.shape[0]
    if law != COULOMB:
        return
    for i in range(n):
        if mode[i] != AIR and mode[i] != STICK:
            events[n + i] = vel[0, i] * slide_axes[0, i] + vel[1, i] * slide_axes[1, i] - 0.5 * STOP_SPEED


@njit(cache=True)
def actuator_outputs(
    y: np.ndarray, n: int, psi0: np.ndarray, lat0: np.ndarray, const: SpatialConstants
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
    const: SpatialConstants,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`actuator_outputs` at the times ``times`` (K,) and states ``states`` (K, state_size) of ``n`` nodes
    with the waves ``vertical``, ``lateral`` (the layout of :func:`motion_at`'s): shapes (K, 2 (N-2)) each."""
    nj = max(n - 2, 0)
    torque = np.empty((times.shape[0], 2 * nj))
    rate = np.empty((times.shape[0], 2 * nj))
    for k in range(times.shape[0]):
        t = times[k]
        psi0, _ = travelling_wave(
            t, n, vertical[0], vertical[1], vertical[2], vertical[3], vertical[4], vertical[5], vertical[6:]
        )
        lat0, _ = travelling_wave(
            t, n, lateral[0], lateral[1], lateral[2], lateral[3], lateral[4], lateral[5], lateral[6:]
        )
        tau, psi_rate = actuator_outputs(states[k], n, psi0, lat0, const)
        for a in range(2 * nj):
            torque[k, a], rate[k, a] = tau[a], psi_rate[a]
    return torque, rate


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
    masses: np.ndarray,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    mode: np.ndarray,
    const: SpatialConstants,
) -> np.ndarray:
    """``dy/dt`` of the spatial state in one contact mode.

    Parameters
    ----------
    t : float
    y : ndarray, shape (6N + 3(N-1) + 5,)
    masses : ndarray, shape (N,)
    base_lengths : ndarray, shape (N-1,)
    vertical, lateral : ndarray, shape (13,)
        The two travelling waves ``[A, omega, theta, phase, c, soft_start]`` and their harmonics
        (:func:`wormsim.forces.travelling_wave`).
    stretch : ndarray, shape (3,)
        The rod-length wave ``[eps, Omega, kappa]`` (:func:`wormsim.kinematics.rod_length_wave`).
    mode : ndarray of int, shape (N,)
    const : SpatialConstants
    """
    motion = motion_at(t, y, masses, base_lengths, vertical, lateral, stretch, mode, const)
    n = masses.shape[0]
    out = np.empty(y.shape[0])
    out[: 3 * n] = y[3 * n : 6 * n]
    for i in range(n):
        if mode[i] == STICK:
            out[i] = 0.0  # held exactly
            out[n + i] = 0.0
    out[3 * n : 6 * n] = motion.acceleration.ravel()
    out[6 * n : 6 * n + 3 * (n - 1)] = motion.director_rates.ravel()
    out[6 * n + 3 * (n - 1) :] = motion.power
    return out


@njit(cache=True)
def motion_at(
    t: float,
    y: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    mode: np.ndarray,
    const: SpatialConstants,
) -> SpatialMotion:
    """:func:`spatial_motion` at state ``y`` and time ``t`` with the built-in waves (see :func:`spatial_derivative`)."""
    n = masses.shape[0]
    pos, vel, directors = unpack_state(y, n)
    lengths, rates, accels = rod_length_wave(t, base_lengths, stretch[0], stretch[1], stretch[2])
    psi0, psi0_rate = travelling_wave(
        t, n, vertical[0], vertical[1], vertical[2], vertical[3], vertical[4], vertical[5], vertical[6:]
    )
    lat0, lat0_rate = travelling_wave(
        t, n, lateral[0], lateral[1], lateral[2], lateral[3], lateral[4], lateral[5], lateral[6:]
    )
    return spatial_motion(
        np.ascontiguousarray(pos),
        np.ascontiguousarray(vel),
        np.ascontiguousarray(directors),
        masses,
        lengths,
        rates,
        accels,
        psi0,
        psi0_rate,
        lat0,
        lat0_rate,
        mode,
        const,
    )


@njit(cache=True)
def spatial_sample_series(
    y: np.ndarray,
    mode: np.ndarray,
    t: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    const: SpatialConstants,
) -> SpatialSampleSeries:
    """Forces, angles, the springs' energy and the actuators' torques at every saved sample of a spatial run, in
    one compiled pass."""
    samples = y.shape[0]
    n = masses.shape[0]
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
        motion = motion_at(
            t[s], y[s], masses, base_lengths, vertical, lateral, stretch, mode[s].astype(np.int64), const
        )
        p0, _ = travelling_wave(
            t[s], n, vertical[0], vertical[1], vertical[2], vertical[3], vertical[4], vertical[5], vertical[6:]
        )
        l0, _ = travelling_wave(
            t[s], n, lateral[0], lateral[1], lateral[2], lateral[3], lateral[4], lateral[5], lateral[6:]
        )
        normal[s] = motion.normal
        friction[s] = motion.friction
        psi[s] = motion.psi
        lat[s] = motion.psi_lateral
        psi0[s] = p0
        lat0[s] = l0
        lam[s] = motion.multipliers
        act[s] = motion.actuator[0]
        act_lat[s] = motion.actuator[1]
        rate[s] = motion.angle_rates[0]
        rate_lat[s] = motion.angle_rates[1]
        spring[s] = spring_energy(motion.psi, p0, const.stiffness, const.drive_law) + spring_energy(
            motion.psi_lateral, l0, const.stiffness_lateral, const.drive_law_lateral
        )
    return SpatialSampleSeries(normal, friction, psi, lat, psi0, lat0, lam, spring, act, act_lat, rate, rate_lat)
