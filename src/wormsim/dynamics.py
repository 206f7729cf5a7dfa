"""Constrained equations of motion in hyper-matrix form with Baumgarte stabilisation.

Solves eq. (18) of the paper,

    [ M      phi_q^T ] [ q'' ]   [ Q - C                                    ]
    [ phi_q  0       ] [ lam ] = [ -bias - 2 alpha phi' - beta^2 phi        ]

without forming the matrix: ``M`` is diagonal, so ``lam`` solves the
tridiagonal Schur complement ``phi_q M^-1 phi_q^T`` in O(N).  A stuck node's
``x`` is held by giving it zero inverse mass along x; its static friction
force is the multiplier of that hold.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from wormsim.contact import (
    AIR,
    SMOOTH,
    STICK,
    contact_indicator,
    ground_forces,
    normal_forces,
    slide_speed,
    static_friction_excess,
)
from wormsim.forces import ANGLE, actuator_power, joint_forces, joint_torques
from wormsim.kinematics import (
    constraint_bias,
    constraint_rates,
    constraint_violation,
    joint_angle_rates,
    joint_angles,
    rod_vectors,
)
from wormsim.selfcontact import carries_self_contact, self_contact_forces


class ModelConstants(NamedTuple):
    """Scalar constants of the model, in the form the compiled kernels take."""

    stiffness: float
    damping: float
    gravity: tuple[float, float]
    """Gravity's acceleration ``(g_x, g_z)`` in the ground's frame, m/s^2 (flat ground: ``(0, -g)``)."""
    k_ground: float
    b_ground: float
    mu: float
    mu0: float
    v_eps: float
    alpha: float
    beta: float
    law: int
    """Friction law: :data:`~wormsim.contact.COULOMB` or :data:`~wormsim.contact.SMOOTH`."""
    compliance: float
    """Relative Tikhonov regularisation of the Schur complement (rod compliance)."""
    drive_law: int = ANGLE
    """Drive law: :data:`~wormsim.forces.ANGLE` (the prescribed ``psi0`` are rest angles) or
    :data:`~wormsim.forces.TORQUE` (they are actuator torques, N m)."""
    torque_limit: float = math.inf
    """The servos' stall torque, N m (:func:`~wormsim.forces.servo_torque`; inf: no limit)."""
    inv_speed_limit: float = 0.0
    """``1 / omega_0`` of the servos' no-load speed, s/rad (0: none)."""
    contact_radius: float = 0.0
    """The rods' capsule radius, m (:mod:`wormsim.selfcontact`; 0: no self-contact)."""
    contact_stiffness: float = 0.0
    """The self-contact's Kelvin-Voigt stiffness, N/m."""
    contact_damping: float = 0.0
    """Its damping, N s/m."""
    self_contact: tuple[bool, ...] = ()
    """:data:`~wormsim.selfcontact.WITH_SELF_CONTACT` where the body has a contact radius, else ``()``: part of the
    constants' type, so that the forces of a body without one compile none of the self-contact's code
    (:func:`add_self_contact`)."""


class Motion(NamedTuple):
    """Everything one evaluation of the equations of motion yields."""

    acceleration: np.ndarray
    """``q''``, shape (2N,)."""
    multipliers: np.ndarray
    """Rod multipliers ``lam``, shape (N-1,); rod tension is ``-2 |r| lam``."""
    normal: np.ndarray
    """Normal ground forces, shape (N,)."""
    friction: np.ndarray
    """Tangential ground forces (kinetic or static), shape (N,)."""
    psi: np.ndarray
    """Joint angles, shape (N-2,)."""
    psi_rate: np.ndarray
    """Joint angle rates, shape (N-2,)."""
    power: np.ndarray
    """Powers ``[actuator, joint damping, ground normal, friction, actuator positive part]``, shape (5,).

    The first four add up to the rate of change of the mechanical energy; the fifth is
    ``sum_i max(P_i, 0)`` over the joints' actuator powers ``P_i`` (what motors must deliver when
    they cannot recover energy)."""
    events: np.ndarray
    """Mode-validity functions, shape (2N,): contact then friction; a mode
    holds while its entry is >= 0."""


@njit(cache=True)
def solve_tridiagonal(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a tridiagonal system by the Thomas algorithm, O(n).

    ``lower[i]`` multiplies ``x[i-1]`` in row ``i`` (``lower[0]`` unused);
    ``upper[i]`` multiplies ``x[i+1]`` (``upper[-1]`` unused).  No pivoting:
    meant for the symmetric positive definite Schur complement.
    """
    n = diag.shape[0]
    cp = np.empty(n)
    dp = np.empty(n)
    cp[0] = upper[0] / diag[0]
    dp[0] = rhs[0] / diag[0]
    for i in range(1, n):
        den = diag[i] - lower[i] * cp[i - 1]
        cp[i] = upper[i] / den
        dp[i] = (rhs[i] - lower[i] * dp[i - 1]) / den
    x = np.empty(n)
    x[n - 1] = dp[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = dp[i] - cp[i] * x[i + 1]
    return x


@njit(cache=True)
def inverse_masses(masses: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Diagonal of ``W = M^-1``, shape (2N,): zero along x on stuck nodes (the hold of their static friction)."""
    n = masses.shape[0]
    inv_mass = np.empty(2 * n)
    for i in range(n):
        inv_mass[i] = 0.0 if mode[i] == STICK else 1.0 / masses[i]
        inv_mass[n + i] = 1.0 / masses[i]
    return inv_mass


@njit(cache=True)
def schur_complement(
    r: np.ndarray, inv_mass: np.ndarray, lengths: np.ndarray, compliance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tridiagonal ``S = phi_q W phi_q^T`` (eq. 18's multipliers' matrix) with the relative compliance.

    Parameters
    ----------
    r : ndarray, shape (N-1, 2)
        Rod vectors (:func:`~wormsim.kinematics.rod_vectors`).
    inv_mass : ndarray, shape (2N,)
        Diagonal of ``W`` (:func:`inverse_masses`).
    lengths : ndarray, shape (N-1,)
    compliance : float
        Relative regularisation added to the diagonal (see :func:`constrained_accelerations`).

    Returns
    -------
    lower, diag, upper : ndarray, shape (N-1,)
        ``lower[i]`` multiplies ``lam[i-1]`` in row ``i``, ``upper[i]`` multiplies ``lam[i+1]``.
    """
    nr = r.shape[0]
    n = nr + 1
    lower = np.zeros(nr)
    diag = np.empty(nr)
    upper = np.zeros(nr)
    for i in range(nr):
        wxa, wxb = inv_mass[i], inv_mass[i + 1]
        wza, wzb = inv_mass[n + i], inv_mass[n + i + 1]
        rx, rz = r[i, 0], r[i, 1]
        diag[i] = 4.0 * (rx * rx * (wxa + wxb) + rz * rz * (wza + wzb))
        diag[i] += compliance * 4.0 * lengths[i] ** 2 * (wza + wzb)
        if i + 1 < nr:
            off = -4.0 * (rx * r[i + 1, 0] * wxb + rz * r[i + 1, 1] * wzb)
            upper[i] = off
            lower[i + 1] = off
    return lower, diag, upper


@njit(cache=True)
def multiplier_rhs(
    q: np.ndarray,
    v: np.ndarray,
    r: np.ndarray,
    force: np.ndarray,
    inv_mass: np.ndarray,
    lengths: np.ndarray,
    length_rates: np.ndarray,
    length_accels: np.ndarray,
    alpha: float,
    beta: float,
) -> np.ndarray:
    """Right-hand side ``phi_q W F + eta`` of the multipliers' equation ``S lam = phi_q W F + eta`` (eq. 18 with
    ``q''`` eliminated; ``eta = bias + 2 alpha phi' + beta^2 phi``, eq. 17), shape (N-1,); ``r`` the rod vectors
    of ``q``."""
    n = q.shape[0] // 2
    nr = n - 1
    phi = constraint_violation(q, lengths)
    phid = constraint_rates(q, v, lengths, length_rates)
    bias = constraint_bias(v, lengths, length_rates, length_accels)
    rhs = np.empty(nr)
    for i in range(nr):
        wxa, wxb = inv_mass[i], inv_mass[i + 1]
        wza, wzb = inv_mass[n + i], inv_mass[n + i + 1]
        rx, rz = r[i, 0], r[i, 1]
        jwf = 2.0 * (rx * (wxb * force[i + 1] - wxa * force[i]) + rz * (wzb * force[n + i + 1] - wza * force[n + i]))
        eta = -bias[i] - 2.0 * alpha * phid[i] - beta * beta * phi[i]
        rhs[i] = jwf - eta
    return rhs


@njit(cache=True)
def constrained_accelerations(
    q: np.ndarray,
    v: np.ndarray,
    force: np.ndarray,
    inv_mass: np.ndarray,
    lengths: np.ndarray,
    length_rates: np.ndarray,
    length_accels: np.ndarray,
    alpha: float,
    beta: float,
    compliance: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations and multipliers of eq. (18) for applied forces ``force``.

    Parameters
    ----------
    q, v : ndarray, shape (2N,)
        Coordinates and velocities.
    force : ndarray, shape (2N,)
        Applied generalized forces ``Q - C``.
    inv_mass : ndarray, shape (2N,)
        Diagonal of ``M^-1``; zero entries hold a coordinate fixed.
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
        ``L_i(t)`` and its first two time derivatives.
    alpha, beta : float
        Baumgarte parameters of eq. (17).
    compliance : float
        Relative regularisation added to the Schur complement's diagonal; it
        makes the statically indeterminate case (rods redundant with stuck
        nodes) a minimum-norm least-squares solve instead of a singular one.

    Returns
    -------
    acceleration : ndarray, shape (2N,)
    multipliers : ndarray, shape (N-1,)
    """
    n = q.shape[0] // 2
    nr = n - 1
    r = rod_vectors(q)
    lower, diag, upper = schur_complement(r, inv_mass, lengths, compliance)
    rhs = multiplier_rhs(q, v, r, force, inv_mass, lengths, length_rates, length_accels, alpha, beta)
    lam = solve_tridiagonal(lower, diag, upper, rhs)
    acc = np.empty(2 * n)
    for k in range(n):
        cx = 0.0
        cz = 0.0
        if k > 0:
            cx += 2.0 * r[k - 1, 0] * lam[k - 1]
            cz += 2.0 * r[k - 1, 1] * lam[k - 1]
        if k < nr:
            cx -= 2.0 * r[k, 0] * lam[k]
            cz -= 2.0 * r[k, 1] * lam[k]
        acc[k] = inv_mass[k] * (force[k] - cx)
        acc[n + k] = inv_mass[n + k] * (force[n + k] - cz)
    return acc, lam


@njit(cache=True)
def constraint_forces(q: np.ndarray, multipliers: np.ndarray) -> np.ndarray:
    """Generalized constraint forces ``phi_q^T lam``, shape (2N,)."""
    n = q.shape[0] // 2
    r = rod_vectors(q)
    out = np.zeros(2 * n)
    for i in range(n - 1):
        out[i] -= 2.0 * r[i, 0] * multipliers[i]
        out[i + 1] += 2.0 * r[i, 0] * multipliers[i]
        out[n + i] -= 2.0 * r[i, 1] * multipliers[i]
        out[n + i + 1] += 2.0 * r[i, 1] * multipliers[i]
    return out


class AppliedForces(NamedTuple):
    """The applied generalized forces of a state in one contact mode, and the quantities they are made of."""

    force: np.ndarray
    """``Q - C``: the joints' torques as force pairs, the self-contact's forces, gravity, the ground's normal and
    kinetic friction forces (2N,), N."""
    psi: np.ndarray
    """Joint angles (N-2,), rad."""
    psi_rate: np.ndarray
    """Their rates (N-2,), rad/s."""
    normal: np.ndarray
    """Normal ground forces (N,), N (eq. 13; zero in the air)."""
    friction: np.ndarray
    """Kinetic friction forces along x (N,), N (zero in the air and on stuck nodes)."""
    contact_power: float
    """The self-contact's power, W (0 without it)."""


@njit(cache=True)
def applied_forces(
    q: np.ndarray,
    v: np.ndarray,
    masses: np.ndarray,
    psi0: np.ndarray,
    mode: np.ndarray,
    const: ModelConstants,
    self_contact: bool,
) -> AppliedForces:
    """The applied forces of eq. (18)'s right-hand side in one contact/friction mode.

    Parameters
    ----------
    q, v : ndarray, shape (2N,)
    masses : ndarray, shape (N,)
    psi0 : ndarray, shape (N-2,)
        Muscle rest angles (or torque commands) at this instant.
    mode : ndarray of int, shape (N,)
    const : ModelConstants
    self_contact : bool
        Whether the self-contact's forces (:func:`add_self_contact`) count, where the body has a contact radius
        (without one, or with ``False``, nothing is computed or allocated for them).
    """
    n = masses.shape[0]
    psi = joint_angles(q)
    psi_rate = joint_angle_rates(q, v)
    tau = joint_torques(
        psi, psi_rate, psi0, const.stiffness, const.damping, const.drive_law, const.torque_limit, const.inv_speed_limit
    )
    force = joint_forces(q, tau)
    contact_power = add_self_contact(force, q, v, const) if self_contact else 0.0
    normal = normal_forces(q[n:], v[n:], mode, const.k_ground, const.b_ground)
    friction = ground_forces(v[:n], normal, mode, const.mu, const.v_eps, const.law)
    for i in range(n):
        force[i] += friction[i]
        force[i] += masses[i] * const.gravity[0]
        force[n + i] += normal[i] + masses[i] * const.gravity[1]
    return AppliedForces(force, psi, psi_rate, normal, friction, contact_power)


def add_self_contact(force: np.ndarray, q: np.ndarray, v: np.ndarray, const: ModelConstants) -> float:
    """The self-contact's forces at the planar state ``q, v`` added to ``force`` (2N,), and their power, W
    (:func:`self_contact_state`); compiled, it compiles the self-contact only for constants with
    :data:`~wormsim.selfcontact.WITH_SELF_CONTACT`, and adds nothing for the others."""
    return _added_self_contact(force, q, v, const) if const.self_contact else 0.0


@njit(cache=True)
def _added_self_contact(force: np.ndarray, q: np.ndarray, v: np.ndarray, const: ModelConstants) -> float:
    """:func:`add_self_contact` of a body with a contact radius."""
    n = q.shape[0] // 2
    contact, power = self_contact_state(q, v, const)
    for i in range(n):
        force[i] += contact[0, i]
        force[n + i] += contact[2, i]
    return power


@overload(add_self_contact, inline="always")
def _compiled_add_self_contact(force, q, v, const):  # noqa: ANN001, ANN202 - numba's types
    if not carries_self_contact(const):
        return lambda force, q, v, const: 0.0
    return lambda force, q, v, const: _added_self_contact(force, q, v, const)


@njit(cache=True)
def self_contact_state(q: np.ndarray, v: np.ndarray, const: ModelConstants) -> tuple[np.ndarray, float]:
    """The self-contact's forces (3, N) at the planar state ``q, v`` (in the plane ``y = 0``) and their power, W;
    zeros and 0 without self-contact (``const.contact_radius == 0``)."""
    n = q.shape[0] // 2
    contact = np.zeros((3, n))
    power = 0.0
    if const.contact_radius > 0.0:
        pos = np.zeros((3, n))
        vel = np.zeros((3, n))
        for i in range(n):
            pos[0, i], pos[2, i] = q[i], q[n + i]
            vel[0, i], vel[2, i] = v[i], v[n + i]
        self_contact_forces(pos, vel, const.contact_radius, const.contact_stiffness, const.contact_damping, contact)
        for i in range(n):
            power += contact[0, i] * v[i] + contact[2, i] * v[n + i]
    return contact, power


@njit(cache=True)
def equations_of_motion(
    q: np.ndarray,
    v: np.ndarray,
    masses: np.ndarray,
    lengths: np.ndarray,
    length_rates: np.ndarray,
    length_accels: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
    mode: np.ndarray,
    const: ModelConstants,
) -> Motion:
    """Evaluate the worm's equations of motion in one contact/friction mode.

    Assembles the joint torques (eq. 11) as force pairs, gravity, the ground's
    normal (eq. 13) and friction forces, and solves eq. (18).

    Parameters
    ----------
    q, v : ndarray, shape (2N,)
    masses : ndarray, shape (N,)
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
    psi0, psi0_rate : ndarray, shape (N-2,)
        Muscle rest angles and their rates at this instant.
    mode : ndarray of int, shape (N,)
        Contact mode per node (see :mod:`wormsim.contact`).
    const : ModelConstants

    Returns
    -------
    Motion
    """
    n = masses.shape[0]
    x_rate = v[:n]
    z = q[n:]
    z_rate = v[n:]
    applied = applied_forces(q, v, masses, psi0, mode, const, True)
    force, psi, psi_rate = applied.force, applied.psi, applied.psi_rate
    normal, friction = applied.normal, applied.friction
    inv_mass = inverse_masses(masses, mode)
    acc, lam = constrained_accelerations(
        q, v, force, inv_mass, lengths, length_rates, length_accels, const.alpha, const.beta, const.compliance
    )
    # static friction of stuck nodes: the force that keeps x'' = 0
    reaction = constraint_forces(q, lam)
    for i in range(n):
        if mode[i] == STICK:
            friction[i] = reaction[i] - force[i]
    power = np.zeros(5)
    joint_power = actuator_power(
        psi,
        psi_rate,
        psi0,
        psi0_rate,
        const.stiffness,
        const.damping,
        const.drive_law,
        const.torque_limit,
        const.inv_speed_limit,
    )
    power[0] = np.sum(joint_power)
    power[4] = np.sum(np.maximum(joint_power, 0.0))
    power[1] = -const.damping * np.sum(psi_rate**2)
    # the self-contact's power is counted with the ground's normal forces' (both contact forces)
    power[2] = np.sum(normal * z_rate) + applied.contact_power
    power[3] = np.sum(friction * x_rate)
    # mode validity functions: a mode holds while its entry is >= 0
    c = contact_indicator(z, z_rate, const.k_ground, const.b_ground)
    events = np.empty(2 * n)
    for i in range(n):
        if mode[i] == AIR:
            events[i] = -c[i]
            events[n + i] = 1.0
        else:
            events[i] = c[i]
            if const.law == SMOOTH:
                events[n + i] = 1.0
            elif mode[i] == STICK:
                events[n + i] = -static_friction_excess(friction[i], normal[i], const.mu0)
            else:
                events[n + i] = slide_speed(mode[i], x_rate[i])
    return Motion(acc, lam, normal, friction, psi, psi_rate, power, events)
