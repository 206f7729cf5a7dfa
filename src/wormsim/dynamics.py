"""The chain's equations of motion, planar or spatial: one forward pass from a state to the accelerations.

Solves eq. (18) of the paper,

    [ M      phi_q^T ] [ q'' ]   [ Q - C                                    ]
    [ phi_q  0       ] [ lam ] = [ -bias - 2 alpha phi' - beta^2 phi        ]

without forming the matrix: ``M`` is diagonal, so ``lam`` solves the tridiagonal Schur complement
``phi_q M^-1 phi_q^T`` in O(N) (:mod:`wormsim.rods`).  A stuck node's ground-plane coordinates are held by giving
it zero inverse mass along them; its static friction is the reaction of that hold.

The node arrays are (dim, N): the planar chain's rows are x and z (``dim = 2``), the spatial chain's x, y and z
(``dim = 3``); the last row is the ground's normal, the others span the ground plane.  :func:`chain_motion` sums
the forces of every law, each written once in its own module: the joints' bending angles (planar:
:mod:`wormsim.kinematics`; spatial: :mod:`wormsim.spatial.geometry`), their spring-dampers, drives and servos
(:mod:`wormsim.forces`), gravity (:mod:`wormsim.gravity`), the Kelvin-Voigt ground (:mod:`wormsim.contact`), the
friction laws (:mod:`wormsim.spatial.friction`), the self-contact (:mod:`wormsim.selfcontact`) and the rods
(:mod:`wormsim.rods`).  Where a law has a planar and a spatial form, the chain's constants choose it when the code
compiles (:func:`wormsim.jit.by_dimension`): the planar chain's code has neither y nor the lateral angles.  The
reference integrator's models (:class:`wormsim.model.WormModel`, :class:`wormsim.spatial.worm.SpatialWorm`) call
it; the fast step (:mod:`wormsim.solvers.fast_step`) calls the same laws for their values and linearisations.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from wormsim.contact import AIR, COULOMB, STICK, ground_indicator, kelvin_voigt
from wormsim.forces import ANGLE, joint_forces, servo_joint
from wormsim.jit import ARRAY_LAW_OPTIONS, LAW_OPTIONS, by_dimension
from wormsim.kinematics import joint_angle_rates, joint_angles
from wormsim.rods import rod_multipliers
from wormsim.selfcontact import carries_self_contact, self_contact_forces
from wormsim.spatial.friction import (
    body_tangent,
    friction_force,
    slide_speed,
    sliding_friction,
    static_excess,
    static_friction_excess,
)
from wormsim.spatial.geometry import bending_gradients, memory_rate


class ChainConstants(NamedTuple):
    """Every law's coefficients and the environment, fixed for a run, in the form the compiled code takes.

    The planar chain's friction is the same in every direction (``mu_forward == mu_backward == mu_lateral``) and
    its lateral terms are unused; its gravity has two components, which makes its code the planar one.
    """

    stiffness: float
    """The vertical bending springs' stiffness ``k``, N m/rad."""
    damping: float
    """Their damping ``b``, N m s/rad."""
    stiffness_lateral: float
    damping_lateral: float
    gravity: tuple[float, ...]
    """Gravity's acceleration in the ground's frame, m/s^2: ``(g_x, g_z)`` for the planar chain, ``(g_x, g_y, g_z)``
    for the spatial one (flat ground: ``g`` along ``-z``)."""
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
    """Friction law: :data:`wormsim.contact.COULOMB` or :data:`~wormsim.contact.SMOOTH`."""
    alpha: float
    beta: float
    compliance: float
    """Relative Tikhonov regularisation of the Schur complement (rod compliance)."""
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
    self_contact: tuple[bool, ...] = ()
    """:data:`~wormsim.selfcontact.WITH_SELF_CONTACT` where the body has a contact radius, else ``()``: part of the
    constants' type, so that the forces of a body without one compile none of the self-contact's code
    (:func:`add_self_contact`)."""


class AngleLaw(NamedTuple):
    """The law of one kind of bending angle (the vertical or the lateral) from the constants: its spring's
    stiffness and damper, drive law, and servo limits."""

    stiffness: float
    damping: float
    drive_law: int
    torque_limit: float
    inv_speed_limit: float


@njit(**LAW_OPTIONS, inline="always")
def angle_law(const: ChainConstants, angle: int) -> AngleLaw:
    """The :class:`AngleLaw` of angle ``angle`` (0 vertical, 1 lateral)."""
    if angle == 0:
        return AngleLaw(const.stiffness, const.damping, const.drive_law, const.torque_limit, const.inv_speed_limit)
    return AngleLaw(
        const.stiffness_lateral,
        const.damping_lateral,
        const.drive_law_lateral,
        const.torque_limit_lateral,
        const.inv_speed_limit_lateral,
    )


NO_DIRECTORS = np.zeros((0, 0))
"""The planar chain's rods' axis memories: none (what it passes for ``directors``)."""


class ChainInputs(NamedTuple):
    """What the drives prescribe at one instant: the rods' lengths and the joints' commands."""

    lengths: np.ndarray
    """``L_i(t)``, shape (N-1,), m."""
    length_rates: np.ndarray
    """``L_i'``, shape (N-1,), m/s."""
    length_accels: np.ndarray
    """``L_i''``, shape (N-1,), m/s^2."""
    commands: np.ndarray
    """Each bending angle's command (rest angle, rad, or torque, N m), shape (A, N-2): ``A = 1`` (the vertical
    angle) for the planar chain, 2 (vertical, lateral) for the spatial one."""
    command_rates: np.ndarray
    """Their rates, shape (A, N-2)."""


class JointLoads(NamedTuple):
    """What the joints do at one state (:func:`joint_loads`)."""

    force: np.ndarray
    """Generalized forces of the joint torques on the nodes, shape (dim, N), N."""
    angles: np.ndarray
    """The bending angles, shape (A, N-2), rad."""
    angle_rates: np.ndarray
    """Their rates, shape (A, N-2), rad/s."""
    actuator: np.ndarray
    """The torques the actuators deliver along the angles (:func:`~wormsim.forces.actuator_torque`), shape
    (A, N-2), N m."""
    actuator_power: float
    """Power of the drives, W."""
    positive_power: float
    """Its positive parts summed over the joints' angles, W."""
    damping_power: float
    """Power of the joints' dampers (negative), W."""


class GroundLoads(NamedTuple):
    """What the ground does at one state in one contact mode (:func:`add_ground_loads`)."""

    normal: np.ndarray
    """Normal ground forces, shape (N,), N (eq. 13; zero in the air)."""
    friction: np.ndarray
    """Kinetic friction on the sliding nodes, shape (dim-1, N), N (zero elsewhere: a stuck node's static friction
    follows from the accelerations, :func:`node_accelerations`)."""
    inv_mass: np.ndarray
    """Inverse masses per axis, shape (dim, N), 1/kg: zero in the ground plane where a node is stuck."""
    tangents: np.ndarray
    """The unit ground-plane body tangents of the spatial chain (:func:`body_tangents`), shape (2, N); the planar
    chain's, along +x, are not stored (shape (0, N))."""


class AppliedForces(NamedTuple):
    """The applied generalized forces ``Q - C`` of a state in one contact mode and what they are made of."""

    force: np.ndarray
    """The joints' torques as force pairs, the self-contact's forces, gravity, the ground's normal and kinetic
    friction forces, shape (dim, N), N."""
    joints: JointLoads
    ground: GroundLoads
    contact_power: float
    """The self-contact's power, W (0 without it)."""


class ChainMotion(NamedTuple):
    """Everything one evaluation of the equations of motion yields (:func:`chain_motion`)."""

    acceleration: np.ndarray
    """Node accelerations, shape (dim, N), m/s^2."""
    director_rates: np.ndarray
    """``m'`` of the spatial chain's rods' axis memories, shape (3, N-1) (the planar chain's: (0, N-1))."""
    multipliers: np.ndarray
    """Rod multipliers ``lam``, shape (N-1,), N/m; rod tension is ``-2 |r| lam``."""
    normal: np.ndarray
    """Normal ground forces, shape (N,), N."""
    friction: np.ndarray
    """Ground-plane friction forces (kinetic or static), shape (dim-1, N), N."""
    angles: np.ndarray
    """Bending angles, shape (A, N-2), rad (the planar chain's one row is ``psi``)."""
    angle_rates: np.ndarray
    """Their rates, shape (A, N-2), rad/s."""
    actuator: np.ndarray
    """The actuators' torques along the angles, shape (A, N-2), N m."""
    power: np.ndarray
    """Powers ``[actuator, joint damping, ground normal (with the self-contact's), friction, actuators' positive
    part]``, shape (5,), W: the first four add up to the rate of change of the mechanical energy; the fifth is
    ``sum_i max(P_i, 0)`` over the joints' actuator powers ``P_i`` (what motors must deliver when they cannot
    recover energy)."""
    events: np.ndarray
    """Mode-validity functions, shape (2N,): contact, then friction; a mode holds while its entry is >= 0."""


def planar_joint_loads(
    const: ChainConstants, pos: np.ndarray, vel: np.ndarray, directors: np.ndarray, inputs: ChainInputs
) -> JointLoads:
    """The planar chain's :func:`joint_loads`: one angle per joint (:func:`~wormsim.kinematics.joint_angles`)."""
    n = pos.shape[1]
    q = np.ascontiguousarray(pos).reshape(2 * n)
    v = np.ascontiguousarray(vel).reshape(2 * n)
    psi = joint_angles(q)
    psi_rate = joint_angle_rates(q, v)
    nj = psi.shape[0]
    tau = np.empty(nj)
    joint_power = np.empty(nj)
    actuator = np.empty(nj)
    for j in range(nj):
        tau[j], joint_power[j], actuator[j] = angle_servo(const, 0, psi[j], psi_rate[j], inputs, j)
    force = joint_forces(q, tau).reshape((2, n))
    return JointLoads(
        force,
        psi.reshape((1, nj)),
        psi_rate.reshape((1, nj)),
        actuator.reshape((1, nj)),
        np.sum(joint_power),
        np.sum(np.maximum(joint_power, 0.0)),
        -const.damping * np.sum(psi_rate**2),
    )


@njit(**LAW_OPTIONS, inline="always")
def angle_servo(
    const: ChainConstants, angle: int, value: float, rate: float, inputs: ChainInputs, j: int
) -> tuple[float, float, float]:
    """Joint ``j``'s torque, drive power and actuator torque along its bending angle ``angle`` (0 vertical, 1
    lateral) of value ``value`` and rate ``rate``, under that angle's law (:func:`angle_law`,
    :func:`~wormsim.forces.servo_joint`) with its command of ``inputs``."""
    law = angle_law(const, angle)
    return servo_joint(
        value,
        rate,
        inputs.commands[angle, j],
        inputs.command_rates[angle, j],
        law.stiffness,
        law.damping,
        law.drive_law,
        law.torque_limit,
        law.inv_speed_limit,
    )


def spatial_joint_loads(
    const: ChainConstants, pos: np.ndarray, vel: np.ndarray, directors: np.ndarray, inputs: ChainInputs
) -> JointLoads:
    """Each joint's two bending angles with their gradients and rates
    (:func:`~wormsim.spatial.geometry.bending_gradients`), its torques under its law and servo
    (:func:`~wormsim.forces.servo_joint`) as force pairs on the nodes, and the drives' and dampers' powers.

    Parameters
    ----------
    const : ChainConstants
    pos, vel : ndarray, shape (dim, N)
    directors : ndarray, shape (3, N-1)
        The memories of the spatial chain's rods' lateral axes (:func:`wormsim.spatial.geometry.lateral_axis`;
        the planar chain has none).
    inputs : ChainInputs
    """
    n = pos.shape[1]
    nj = n - 2
    force = np.zeros((3, n))
    angles = np.empty((2, max(nj, 0)))
    angle_rates = np.empty((2, max(nj, 0)))
    actuator = np.empty((2, max(nj, 0)))
    p_act = 0.0
    p_pos = 0.0
    p_damp = 0.0
    for j in range(nj):
        ra = pos[:, j + 1] - pos[:, j]
        rb = pos[:, j + 2] - pos[:, j + 1]
        va = vel[:, j + 1] - vel[:, j]
        vb = vel[:, j + 2] - vel[:, j + 1]
        pv, pl, dva, dvb, dla, dlb = bending_gradients(ra, rb, directors[:, j])
        pv_rate = np.sum(dva * va) + np.sum(dvb * vb)
        pl_rate = np.sum(dla * va) + np.sum(dlb * vb)
        angles[0, j], angles[1, j] = pv, pl
        angle_rates[0, j], angle_rates[1, j] = pv_rate, pl_rate
        tau, power_v, actuator[0, j] = angle_servo(const, 0, pv, pv_rate, inputs, j)
        tau_l, power_l, actuator[1, j] = angle_servo(const, 1, pl, pl_rate, inputs, j)
        # generalized force -tau d psi / dq; d/dP_j = -d/dra, d/dP_{j+1} = d/dra - d/drb, d/dP_{j+2} = d/drb
        ga = tau * dva + tau_l * dla
        gb = tau * dvb + tau_l * dlb
        force[:, j] += ga
        force[:, j + 1] -= ga - gb
        force[:, j + 2] -= gb
        p_act += power_v + power_l
        p_pos += max(power_v, 0.0) + max(power_l, 0.0)
        p_damp -= const.damping * pv_rate * pv_rate + const.damping_lateral * pl_rate * pl_rate
    return JointLoads(force, angles, angle_rates, actuator, p_act, p_pos, p_damp)


joint_loads = by_dimension(planar_joint_loads, spatial_joint_loads, **ARRAY_LAW_OPTIONS)


def planar_body_tangents(const: ChainConstants, pos: np.ndarray) -> tuple[np.ndarray, bool]:
    """The planar chain's body tangents: along +x at every node, not stored (shape (0, N))."""
    return np.zeros((0, pos.shape[1])), True


def spatial_body_tangents(const: ChainConstants, pos: np.ndarray) -> tuple[np.ndarray, bool]:
    """Unit ground-plane body tangents at the nodes (:func:`~wormsim.spatial.friction.body_tangent`), shape (2, N),
    and whether all are defined (a vertical chord has none)."""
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


body_tangents = by_dimension(planar_body_tangents, spatial_body_tangents, **ARRAY_LAW_OPTIONS)


def planar_kinetic_friction(
    const: ChainConstants, vel: np.ndarray, tangents: np.ndarray, i: int, normal: float, slide: int
) -> tuple[float, float]:
    """The planar chain's kinetic friction along x (:func:`~wormsim.spatial.friction.sliding_friction`: its sign
    under Coulomb's law that of the slip mode ``slide``), and 0."""
    return sliding_friction(vel[0, i], normal, const.mu_forward, const.law, const.v_eps, slide), 0.0


def spatial_kinetic_friction(
    const: ChainConstants, vel: np.ndarray, tangents: np.ndarray, i: int, normal: float, slide: int
) -> tuple[float, float]:
    """Kinetic friction on sliding node ``i`` under the normal force ``normal``, N, in the ground plane
    (:func:`~wormsim.spatial.friction.friction_force`, anisotropic along the body tangent)."""
    return friction_force(
        vel[0, i],
        vel[1, i],
        tangents[0, i],
        tangents[1, i],
        normal,
        const.mu_forward,
        const.mu_backward,
        const.mu_lateral,
        const.law,
        const.v_eps,
    )


kinetic_friction = by_dimension(planar_kinetic_friction, spatial_kinetic_friction, **ARRAY_LAW_OPTIONS)


def planar_hold_excess(
    const: ChainConstants, friction: np.ndarray, tangents: np.ndarray, i: int, normal: float
) -> float:
    """The planar chain's :func:`hold_excess`, ``|F| - mu0 F_n``
    (:func:`~wormsim.spatial.friction.static_friction_excess`)."""
    return static_friction_excess(friction[0, i], normal, const.mu0_forward)


def spatial_hold_excess(
    const: ChainConstants, friction: np.ndarray, tangents: np.ndarray, i: int, normal: float
) -> float:
    """How far the force holding stuck node ``i`` exceeds its static friction (positive: it must slip); the spatial
    chain's static ellipse (:func:`~wormsim.spatial.friction.static_excess`)."""
    return static_excess(
        friction[0, i],
        friction[1, i],
        tangents[0, i],
        tangents[1, i],
        normal,
        const.mu0_forward,
        const.mu0_backward,
        const.mu0_lateral,
    )


hold_excess = by_dimension(planar_hold_excess, spatial_hold_excess, **ARRAY_LAW_OPTIONS)


def planar_slide_event(const: ChainConstants, vel: np.ndarray, i: int, slide: int) -> float:
    """The planar chain's :func:`slide_event`: under Coulomb's law the speed in the slip mode's direction
    (:func:`~wormsim.spatial.friction.slide_speed`), whose zero ends the slide; 1 under the smooth law."""
    return slide_speed(slide, vel[0, i]) if const.law == COULOMB else 1.0


def spatial_slide_event(const: ChainConstants, vel: np.ndarray, i: int, slide: int) -> float:
    """The friction event of sliding node ``i``: 1 here for the spatial chain, whose slides run out along the
    direction they had at the last mode switch (:func:`wormsim.spatial.model.slide_events` sets them)."""
    return 1.0


slide_event = by_dimension(planar_slide_event, spatial_slide_event, **ARRAY_LAW_OPTIONS)


def planar_director_rates(const: ChainConstants, pos: np.ndarray, directors: np.ndarray) -> np.ndarray:
    """The planar chain has no axis memories: shape (0, N-1)."""
    return np.zeros((0, pos.shape[1] - 1))


def spatial_director_rates(const: ChainConstants, pos: np.ndarray, directors: np.ndarray) -> np.ndarray:
    """``m'`` of each rod's axis memory (:func:`~wormsim.spatial.geometry.memory_rate`), shape (3, N-1)."""
    nr = pos.shape[1] - 1
    rates = np.empty((3, nr))
    for a in range(nr):
        rates[:, a] = memory_rate(directors[:, a], pos[:, a + 1] - pos[:, a])
    return rates


director_rates = by_dimension(planar_director_rates, spatial_director_rates, **ARRAY_LAW_OPTIONS)


def add_self_contact(pos: np.ndarray, vel: np.ndarray, force: np.ndarray, const: ChainConstants) -> float:
    """Add the self-contact's forces (:func:`~wormsim.selfcontact.self_contact_forces`) to ``force`` (dim, N) in
    place, and return their power, W; compiled, it compiles the self-contact only for constants with
    :data:`~wormsim.selfcontact.WITH_SELF_CONTACT`, and adds nothing for the others."""
    return _added_self_contact(pos, vel, force, const) if const.self_contact else 0.0


@njit(**ARRAY_LAW_OPTIONS)
def _added_self_contact(pos: np.ndarray, vel: np.ndarray, force: np.ndarray, const: ChainConstants) -> float:
    """:func:`add_self_contact` of a body with constants that carry the self-contact: the capsules live in space,
    so a planar chain's nodes are placed in the plane ``y = 0``."""
    dim, n = pos.shape
    if const.contact_radius <= 0.0:
        return 0.0
    pos3 = np.zeros((3, n))
    vel3 = np.zeros((3, n))
    for d in range(dim):
        row = d if dim == 3 else 2 * d  # the planar chain's rows are x and z
        for i in range(n):
            pos3[row, i], vel3[row, i] = pos[d, i], vel[d, i]
    contact = np.zeros((3, n))
    self_contact_forces(pos3, vel3, const.contact_radius, const.contact_stiffness, const.contact_damping, contact)
    power = 0.0
    for i in range(n):
        for d in range(dim):
            row = d if dim == 3 else 2 * d
            force[d, i] += contact[row, i]
            power += contact[row, i] * vel[d, i]
    return power


@overload(add_self_contact)
def _compiled_add_self_contact(pos, vel, force, const):  # noqa: ANN001, ANN202 - numba's types
    if not carries_self_contact(const):
        return lambda pos, vel, force, const: 0.0
    return lambda pos, vel, force, const: _added_self_contact(pos, vel, force, const)


@njit(**ARRAY_LAW_OPTIONS)
def inverse_masses(masses: np.ndarray, mode: np.ndarray, dim: int) -> np.ndarray:
    """Diagonal of ``W = M^-1`` per axis, shape (dim, N), 1/kg: zero in the ground plane (every row but the last)
    on stuck nodes, whose ground-plane velocity is held."""
    n = masses.shape[0]
    inv_mass = np.empty((dim, n))
    for i in range(n):
        w = 1.0 / masses[i]
        held = mode[i] == STICK
        for d in range(dim - 1):
            inv_mass[d, i] = 0.0 if held else w
        inv_mass[dim - 1, i] = w
    return inv_mass


@njit(**ARRAY_LAW_OPTIONS)
def add_ground_loads(
    pos: np.ndarray, vel: np.ndarray, masses: np.ndarray, mode: np.ndarray, force: np.ndarray, const: ChainConstants
) -> GroundLoads:
    """Add gravity (:attr:`ChainConstants.gravity`), the normal ground forces (eq. 13,
    :func:`~wormsim.contact.kelvin_voigt`) and the sliding nodes' kinetic friction (:func:`kinetic_friction`) to
    ``force`` (dim, N) in place; the ground's forces, the inverse masses that hold the stuck nodes and the body
    tangents the friction was taken along."""
    dim, n = pos.shape
    up = dim - 1
    tangents, _ = body_tangents(const, pos)
    normal = np.zeros(n)
    friction = np.zeros((dim - 1, n))
    for i in range(n):
        for d in range(dim):
            force[d, i] += masses[i] * const.gravity[d]
        if mode[i] == AIR:
            continue
        normal[i] = kelvin_voigt(pos[up, i], vel[up, i], const.k_ground, const.b_ground)
        force[up, i] += normal[i]
        if mode[i] != STICK:
            fx, fy = kinetic_friction(const, vel, tangents, i, normal[i], mode[i])
            friction[0, i] = fx
            force[0, i] += fx
            if dim == 3:
                friction[1, i] = fy
                force[1, i] += fy
    return GroundLoads(normal, friction, inverse_masses(masses, mode, dim), tangents)


@njit(**ARRAY_LAW_OPTIONS)
def applied_forces(
    pos: np.ndarray,
    vel: np.ndarray,
    directors: np.ndarray,
    masses: np.ndarray,
    inputs: ChainInputs,
    mode: np.ndarray,
    const: ChainConstants,
    with_self_contact: bool,
) -> AppliedForces:
    """The applied forces ``Q - C`` of eq. (18)'s right-hand side in one contact mode: the joints'
    (:func:`joint_loads`), the self-contact's where ``with_self_contact`` (:func:`add_self_contact`), gravity's
    and the ground's (:func:`add_ground_loads`), summed in that order (arrays as :func:`chain_motion` takes them)."""
    joints = joint_loads(const, pos, vel, directors, inputs)
    force = joints.force
    contact_power = add_self_contact(pos, vel, force, const) if with_self_contact else 0.0
    ground = add_ground_loads(pos, vel, masses, mode, force, const)
    return AppliedForces(force, joints, ground, contact_power)


@njit(**ARRAY_LAW_OPTIONS)
def node_accelerations(
    pos: np.ndarray, force: np.ndarray, inv_mass: np.ndarray, lam: np.ndarray, mode: np.ndarray, friction: np.ndarray
) -> np.ndarray:
    """Node accelerations (dim, N) under the applied forces ``force`` and the rods' constraint forces of the
    multipliers ``lam`` (:func:`~wormsim.rods.rod_multipliers`, eq. 16); the static friction that holds each stuck
    node (the reaction its zero inverse mass leaves) is written into ``friction`` (dim-1, N)."""
    dim, n = pos.shape
    nr = n - 1
    acc = np.empty((dim, n))
    for k in range(n):
        for d in range(dim):
            c = 0.0
            if k > 0:
                c += 2.0 * (pos[d, k] - pos[d, k - 1]) * lam[k - 1]
            if k < nr:
                c -= 2.0 * (pos[d, k + 1] - pos[d, k]) * lam[k]
            reaction = force[d, k] - c
            acc[d, k] = inv_mass[d, k] * reaction
            if d < dim - 1 and mode[k] == STICK:
                friction[d, k] = -reaction  # the static friction that holds the node
    return acc


@njit(**ARRAY_LAW_OPTIONS)
def mode_events(
    pos: np.ndarray, vel: np.ndarray, mode: np.ndarray, ground: GroundLoads, const: ChainConstants
) -> np.ndarray:
    """The mode-validity functions (:attr:`ChainMotion.events`), shape (2N,): each node's contact indicator
    (:func:`~wormsim.contact.ground_indicator`, negated in the air), then a stuck node's margin to its static
    friction (:func:`hold_excess`, negated), a sliding node's :func:`slide_event`, 1 in the air."""
    dim, n = pos.shape
    up = dim - 1
    events = np.empty(2 * n)
    for i in range(n):
        indicator = ground_indicator(pos[up, i], vel[up, i], const.k_ground, const.b_ground)
        events[i] = -indicator if mode[i] == AIR else indicator
        events[n + i] = 1.0
        if mode[i] == STICK:
            events[n + i] = -hold_excess(const, ground.friction, ground.tangents, i, ground.normal[i])
        elif mode[i] != AIR:
            events[n + i] = slide_event(const, vel, i, mode[i])
    return events


@njit(**ARRAY_LAW_OPTIONS)
def chain_motion(
    pos: np.ndarray,
    vel: np.ndarray,
    directors: np.ndarray,
    masses: np.ndarray,
    inputs: ChainInputs,
    mode: np.ndarray,
    const: ChainConstants,
) -> ChainMotion:
    """The chain's equations of motion in one contact/friction mode (eq. 18).

    Parameters
    ----------
    pos, vel : ndarray, shape (dim, N)
        Node positions and velocities, C-contiguous (the planar chain's rows x and z, the spatial one's x, y, z).
    directors : ndarray, shape (3, N-1)
        The spatial chain's rods' axis memories (:func:`wormsim.spatial.geometry.lateral_axis`); any array for
        the planar chain, which reads none.
    masses : ndarray, shape (N,)
    inputs : ChainInputs
        The rods' lengths and the joints' commands at this instant.
    mode : ndarray of int, shape (N,)
        :data:`~wormsim.contact.AIR`, :data:`~wormsim.contact.STICK` or a slip mode per node.
    const : ChainConstants

    Returns
    -------
    ChainMotion
    """
    dim, n = pos.shape
    up = dim - 1
    applied = applied_forces(pos, vel, directors, masses, inputs, mode, const, True)
    force, joints, ground = applied.force, applied.joints, applied.ground
    lam = rod_multipliers(pos, vel, force, ground.inv_mass, inputs, const)
    acc = node_accelerations(pos, force, ground.inv_mass, lam, mode, ground.friction)
    normal_power = 0.0
    friction_power = 0.0
    for i in range(n):
        normal_power += ground.normal[i] * vel[up, i]
        along = ground.friction[0, i] * vel[0, i]
        for d in range(1, dim - 1):
            along += ground.friction[d, i] * vel[d, i]
        friction_power += along
    power = np.empty(5)
    power[0] = joints.actuator_power
    power[1] = joints.damping_power
    power[2] = normal_power + applied.contact_power  # the self-contact's counted with the ground's normal
    power[3] = friction_power
    power[4] = joints.positive_power
    return ChainMotion(
        acc,
        director_rates(const, pos, directors),
        lam,
        ground.normal,
        ground.friction,
        joints.angles,
        joints.angle_rates,
        joints.actuator,
        power,
        mode_events(pos, vel, mode, ground, const),
    )


@njit(**ARRAY_LAW_OPTIONS)
def chain_rates(y: np.ndarray, motion: ChainMotion, mode: np.ndarray) -> np.ndarray:
    """``dy/dt`` of a chain's first-order state ``y = [positions, velocities, axis memories, works]`` (the node
    arrays (dim, N) row by row, the spatial chain's memories (3, N-1), then the five works of
    :attr:`ChainMotion.power`) from its motion in the contact mode ``mode``: a stuck node's ground-plane
    coordinates are held exactly."""
    dim, n = motion.acceleration.shape
    size = dim * n
    memories = motion.director_rates.size
    out = np.empty(y.shape[0])
    out[:size] = y[size : 2 * size]
    for i in range(n):
        if mode[i] == STICK:
            for d in range(dim - 1):
                out[d * n + i] = 0.0
    out[size : 2 * size] = motion.acceleration.ravel()
    out[2 * size : 2 * size + memories] = motion.director_rates.ravel()
    out[2 * size + memories :] = motion.power
    return out
