"""Applied forces of the body: artificial muscles, torsional spring-dampers, gravity.

Conventions as in :mod:`wormsim.kinematics`: generalized force vectors have
shape ``(2N,)`` and are ordered like ``q`` (all x components, then all z).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormsim.jit import LAW_OPTIONS
from wormsim.kinematics import rod_angle_gradient, rod_vectors


@njit(**LAW_OPTIONS)
def soft_start_factor(t: float, rate: float) -> tuple[float, float]:
    """Soft start ``f = 1 - exp(-a t)`` of eq. (19) and its time derivative.

    ``rate = a``; ``rate <= 0`` switches the soft start off (``f = 1``).
    """
    if rate <= 0.0:
        return 1.0, 0.0
    e = math.exp(-rate * t)
    return 1.0 - e, rate * e


HARMONICS = 4
"""Highest harmonic a travelling wave may have (:func:`travelling_wave`)."""
HARMONIC_KEYS = ("cos1", "sin2", "cos2", "sin3", "cos3", "sin4", "cos4")
"""The config keys of a wave's Fourier coefficients beyond its amplitude ``A`` (the fundamental's sine), in the
order of the ``harmonics`` arrays the wave laws take."""
HARMONIC_TERMS = 7
"""How many coefficients the harmonics of a wave's shape array hold (``len(HARMONIC_KEYS)``)."""
NO_HARMONICS = np.zeros(HARMONIC_TERMS)
"""The coefficients of the paper's pure sine wave."""


@njit(cache=True)
def travelling_wave(
    t: float,
    n_nodes: int,
    amplitude: float,
    omega: float,
    theta: float,
    phase: float,
    offset: float,
    rate: float,
    harmonics: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Rest angles ``psi0_i = (w(omega t + theta i + phase) + c)(1 - e^{-a t})`` (eqs. 12, 19), with the periodic
    shape ``w(phi) = A sin phi + sum_h (s_h sin h phi + c_h cos h phi)`` (``h = 1..HARMONICS``, ``s_1 = 0``: the
    fundamental's sine is ``A``); the paper's wave is ``A sin phi`` (all harmonics zero).

    ``i`` is the paper's 1-based node index of the joint, ``i = 2..N-1``; the vertical wave has ``phase = 0``,
    the lateral wave ``[drive_lateral]`` its own phase.  ``harmonics`` (shape (7,)) holds ``c_1, s_2, c_2, s_3,
    c_3, s_4, c_4`` (:data:`HARMONIC_KEYS`), in the unit of ``A``.  Under the torque law the same wave is the
    actuator torque (N m).

    Returns
    -------
    psi0, psi0_rate : ndarray, shape (N-2,)
        The rest angles and their time derivatives.
    """
    psi0 = np.empty(n_nodes - 2)
    psi0_rate = np.empty(n_nodes - 2)
    travelling_wave_into(t, amplitude, omega, theta, phase, offset, rate, harmonics, psi0, psi0_rate)
    return psi0, psi0_rate


@njit(**LAW_OPTIONS)
def travelling_wave_into(
    t: float,
    amplitude: float,
    omega: float,
    theta: float,
    phase: float,
    offset: float,
    rate: float,
    harmonics: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
) -> None:
    """:func:`travelling_wave` into ``psi0`` and ``psi0_rate`` (shape (N-2,)), without allocating.

    The phases ``omega t + theta i + phase`` of successive joints differ by ``theta``: their sines and cosines
    follow by a rotation recurrence from the first joint's (two sines and two cosines per call instead of two
    per joint; the recurrence's rounding grows as ``i`` times the double precision), and those of the harmonics
    from the fundamental's by the angle-addition formulas.
    """
    travelling_wave_rotation_into(
        t, amplitude, omega, theta, math.sin(theta), math.cos(theta), phase, offset, rate, harmonics, psi0, psi0_rate
    )


@njit(**LAW_OPTIONS)
def travelling_wave_rotation_into(
    t: float,
    amplitude: float,
    omega: float,
    theta: float,
    sin_theta: float,
    cos_theta: float,
    phase: float,
    offset: float,
    rate: float,
    harmonics: np.ndarray,
    psi0: np.ndarray,
    psi0_rate: np.ndarray,
) -> None:
    """:func:`travelling_wave_into` with the rotation from joint to joint, ``sin(theta)`` and ``cos(theta)``,
    given: a fixed-step kernel computes them once per run instead of once per step.

    ``harmonics`` longer than :data:`HARMONIC_KEYS` carries a per-joint table after them (:mod:`wormsim.tables`),
    which then gives the commands in place of the wave (:func:`table_wave_into`)."""
    if harmonics.shape[0] > HARMONIC_TERMS:
        table_wave_into(t, omega, rate, harmonics[HARMONIC_TERMS:], psi0, psi0_rate)
        return
    pure = True
    for k in range(harmonics.shape[0]):
        if harmonics[k] != 0.0:
            pure = False
    if pure and amplitude == 0.0 and offset == 0.0:  # no wave (the snake's vertical one, a planar worm's lateral)
        for j in range(psi0.shape[0]):
            psi0[j] = 0.0
            psi0_rate[j] = 0.0
        return
    f, fd = soft_start_factor(t, rate)
    arg = omega * t + theta * 2.0 + phase
    s, c = math.sin(arg), math.cos(arg)  # math, not np: the same libm calls, less to compile
    ds, dc = sin_theta, cos_theta
    for j in range(psi0.shape[0]):
        if pure:  # the paper's sine, in the order of operations it always had
            wave = amplitude * s + offset
            psi0[j] = wave * f
            psi0_rate[j] = amplitude * omega * c * f + wave * fd
        else:
            wave = amplitude * s + harmonics[0] * c + offset
            slope = amplitude * c - harmonics[0] * s  # d w / d phi
            sk, ck = s, c
            for h in range(2, HARMONICS + 1):  # sin(h phi), cos(h phi) from those of (h - 1) phi
                sk, ck = sk * c + ck * s, ck * c - sk * s
                a_sin, a_cos = harmonics[2 * h - 3], harmonics[2 * h - 2]
                wave += a_sin * sk + a_cos * ck
                slope += h * (a_sin * ck - a_cos * sk)
            psi0[j] = wave * f
            psi0_rate[j] = omega * slope * f + wave * fd
        s, c = s * dc + c * ds, c * dc - s * ds


@njit(**LAW_OPTIONS)
def table_wave_into(
    t: float, omega: float, rate: float, table: np.ndarray, psi0: np.ndarray, psi0_rate: np.ndarray
) -> None:
    """Each joint's command from its periodic spline table (:mod:`wormsim.tables`; ``table`` the flat layout
    ``[K, J, breaks (K+1), coefficients (4 K J)]``) at the phase ``frac(omega t / 2 pi)``, times the soft start
    ``1 - e^{-a t}`` (``rate = a``), into ``psi0`` and its time derivative into ``psi0_rate`` (shape (J,))."""
    k = int(table[0])
    joints = int(table[1])
    f, fd = soft_start_factor(t, rate)
    cycles = omega * t / (2.0 * math.pi)
    phase = cycles - math.floor(cycles)
    lo, hi = 0, k - 1  # the last break at or below the phase
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if table[2 + mid] <= phase:
            lo = mid
        else:
            hi = mid - 1
    x = phase - table[2 + lo]
    base = 3 + k + lo * joints
    stride = k * joints
    for j in range(psi0.shape[0]):
        c0 = table[base + j]
        c1 = table[base + stride + j]
        c2 = table[base + 2 * stride + j]
        c3 = table[base + 3 * stride + j]
        value = ((c0 * x + c1) * x + c2) * x + c3
        slope = (3.0 * c0 * x + 2.0 * c1) * x + c2  # d value / d phase
        psi0[j] = value * f
        psi0_rate[j] = slope * omega / (2.0 * math.pi) * f + value * fd


@njit(cache=True)
def drive_angles(
    t: float,
    n_nodes: int,
    amplitude: float,
    omega: float,
    theta: float,
    offset: float,
    rate: float,
    harmonics: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's muscle wave ``psi0_i = (A sin(omega t + theta i) + c)(1 - e^{-a t})`` (eqs. 12, 19), with the
    wave's harmonics (:func:`travelling_wave`, no phase).  Returns ``psi0, psi0_rate``, shape (N-2,)."""
    return travelling_wave(t, n_nodes, amplitude, omega, theta, 0.0, offset, rate, harmonics)


ANGLE = 0
"""Drive law ``angle`` (``drive.law``): the wave is the spring's rest angle, ``tau = k (psi - psi0) + b psi'`` (eqs.
11-12, the paper's law: a muscle that moves the rest of its spring)."""
TORQUE = 1
"""Drive law ``torque``: the wave is an actuator torque on a passive spring-damper, ``tau = k psi + b psi' - tau_act``
(``k`` may be 0).  With ``tau_act = k psi0`` it is the angle law."""
DRIVE_LAWS = {"angle": ANGLE, "torque": TORQUE}
"""The drive laws by their config names."""


@njit(**LAW_OPTIONS)
def joint_torque(psi: float, psi_rate: float, command: float, stiffness: float, damping: float, law: int) -> float:
    """A joint's torque (eqs. 5, 11), N m: ``k (psi - psi0) + b psi'`` under the angle law (``command = psi0``),
    ``k psi + b psi' - tau_act`` under the torque law (``command = tau_act``).  The fast steps take its explicit part
    at the linearisation angle with ``psi' = 0`` (the damper and ``G v+`` are implicit)."""
    if law == TORQUE:
        return stiffness * psi - command + damping * psi_rate
    return stiffness * (psi - command) + damping * psi_rate


@njit(**LAW_OPTIONS)
def servo_torque(demand: float, rate: float, stall: float, inv_no_load: float) -> float:
    """The torque a servo delivers along ``+psi`` when ``demand`` is asked of it at the joint rate ``rate``, N m.

    ``demand`` clipped to ``[lo, hi]``, ``hi = T_s min(1, 1 - psi' / omega_0)``, ``lo = -T_s min(1, 1 + psi' /
    omega_0)``: a DC motor under its supply voltage (the line from the stall torque ``T_s`` at rest down to 0 at the
    no-load speed ``omega_0``, for a torque along the motion) and its current limit (``T_s``, for a torque against
    the motion).  Past twice the no-load speed the two lines cross and the current limit holds (``lo``).
    ``stall = inf`` and ``inv_no_load = 1 / omega_0 = 0``: no limits, ``demand`` itself.
    """
    return servo_branch(demand, 0.0, rate, stall, inv_no_load)[0]


@njit(**LAW_OPTIONS)
def servo_branch(
    demand: float, demand_slope: float, rate: float, stall: float, inv_no_load: float
) -> tuple[float, float]:
    """:func:`servo_torque` and its derivative in the rate on the branch active at ``rate``: ``demand_slope``
    (the demand's own) within the limits, ``-T_s / omega_0`` on the motor's line, 0 on the current limit."""
    if stall == math.inf and inv_no_load == 0.0:  # no limits (what the lines below give then, without their work)
        return demand, demand_slope
    hi = stall * min(1.0, 1.0 - rate * inv_no_load)
    hi_slope = -stall * inv_no_load if rate > 0.0 else 0.0
    if hi < -stall:  # past twice the no-load speed: the current limit
        hi, hi_slope = -stall, 0.0
    lo = -stall * min(1.0, 1.0 + rate * inv_no_load)
    lo_slope = -stall * inv_no_load if rate < 0.0 else 0.0
    if lo > stall:
        lo, lo_slope = stall, 0.0
    if demand > hi:
        return hi, hi_slope
    if demand < lo:
        return lo, lo_slope
    return demand, demand_slope


@njit(**LAW_OPTIONS)
def servo_linearisation(
    explicit: float, coefficient: float, rate: float, command: float, law: int, stall: float, inv_no_load: float
) -> tuple[float, float, float, float]:
    """A fixed step's joint torque ``tau(psi') = explicit + coefficient psi'`` (the unlimited law linearised in the
    joint's rate, as the fast steps take it) with the servo's limits, linearised on the branch active at the
    predicted rate ``rate`` (:func:`servo_branch`): its new ``explicit`` and ``coefficient``, and the excess
    ``E(psi') = excess + excess_slope psi'`` that the limits add (:func:`servo_excess`).  Exact on the branch, so
    a step whose rate stays on it applies the limited law itself.

    The servo is asked for ``-tau(psi')`` under the angle law and for ``command = tau_act`` under the torque law.

    Returns
    -------
    explicit, coefficient, excess, excess_slope : float
    """
    if law == TORQUE:
        demand, demand_slope = command, 0.0
    else:
        demand, demand_slope = -(explicit + coefficient * rate), -coefficient
    delivered, slope = servo_branch(demand, demand_slope, rate, stall, inv_no_load)
    excess_slope = demand_slope - slope
    excess = demand - delivered - excess_slope * rate
    return explicit + excess, coefficient + excess_slope, excess, excess_slope


@njit(**LAW_OPTIONS)
def servo_excess(
    psi: float,
    psi_rate: float,
    command: float,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> float:
    """What a servo's limits add to a joint's torque (:func:`joint_torque`), N m; exactly 0 within them.

    The servo is asked for ``-(k (psi - psi0) + b psi')`` under the angle law (the whole spring-damper is the
    servo, as in a position-controlled hobby servo) and for ``tau_act`` under the torque law (the spring-damper
    stays passive); it delivers :func:`servo_torque` of that, and the joint's torque grows by the shortfall.
    """
    demand = servo_demand(psi, psi_rate, command, stiffness, damping, law)
    return demand - servo_torque(demand, psi_rate, stall, inv_no_load)


@njit(**LAW_OPTIONS)
def servo_demand(psi: float, psi_rate: float, command: float, stiffness: float, damping: float, law: int) -> float:
    """The torque a joint's actuator is asked for along ``+psi``, N m: ``-(k (psi - psi0) + b psi')`` under the angle
    law (the whole spring-damper is the servo), ``tau_act`` under the torque law (the spring-damper is passive)."""
    if law == TORQUE:
        return command
    return -(stiffness * (psi - command) + damping * psi_rate)


@njit(**LAW_OPTIONS)
def actuator_torque(
    psi: float,
    psi_rate: float,
    command: float,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> float:
    """The torque a joint's actuator delivers along ``+psi``, N m: its servo's (:func:`servo_torque`) of its demand
    (:func:`servo_demand`); the demand itself without limits."""
    return servo_torque(servo_demand(psi, psi_rate, command, stiffness, damping, law), psi_rate, stall, inv_no_load)


@njit(**LAW_OPTIONS)
def muscle_power(psi: float, psi_rate: float, command: float, command_rate: float, stiffness: float, law: int) -> float:
    """Power a joint's drive feeds into the body, W: ``-k (psi - psi0) psi0'`` under the angle law (the work of
    moving the spring's rest, :func:`actuator_power`), ``tau_act psi'`` under the torque law (the actuator's torque
    times the joint's rate).  Each closes the energy balance with its own spring energy (:func:`spring_energy`)."""
    if law == TORQUE:
        return command * psi_rate
    return -stiffness * (psi - command) * command_rate


@njit(**LAW_OPTIONS)
def servo_joint(
    psi: float,
    psi_rate: float,
    command: float,
    command_rate: float,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> tuple[float, float, float]:
    """A joint's torque (N m), its drive's power (W) and its actuator's torque along ``+psi`` (N m) with its servo's
    limits: :func:`joint_torque` plus the excess (:func:`servo_excess`), :func:`muscle_power` less the excess times
    the rate (the servo's torque falls short of the law's by the excess, and so does its power), and what the servo
    delivers (:func:`servo_torque` of :func:`servo_demand`).  Without limits, the laws exactly (the excess is 0)."""
    demand = servo_demand(psi, psi_rate, command, stiffness, damping, law)
    delivered = servo_torque(demand, psi_rate, stall, inv_no_load)
    excess = demand - delivered  # servo_excess, with the delivered torque kept
    torque = joint_torque(psi, psi_rate, command, stiffness, damping, law) + excess
    power = muscle_power(psi, psi_rate, command, command_rate, stiffness, law) - excess * psi_rate
    return torque, power, delivered


@njit(**LAW_OPTIONS)
def spring_rest(command: float, law: int) -> float:
    """The rest angle of a joint's spring: the command under the angle law, 0 under the torque law (rad)."""
    return 0.0 if law == TORQUE else command


@njit(cache=True)
def joint_torques(
    psi: np.ndarray,
    psi_rate: np.ndarray,
    command: np.ndarray,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> np.ndarray:
    """Joint torques (eqs. 5, 11; :func:`joint_torque`): ``tau_i = k (psi_i - psi0_i) + b psi_i'`` under the angle
    law, ``k psi_i + b psi_i' - tau_act,i`` under the torque law (``command`` the rest angles or the torques), with
    what the servos' limits add (:func:`servo_excess`; ``stall = inf``, ``inv_no_load = 0``: none).

    Returns
    -------
    ndarray, shape (N-2,)
    """
    out = np.empty(psi.shape[0])
    for j in range(psi.shape[0]):
        out[j] = servo_joint(psi[j], psi_rate[j], command[j], 0.0, stiffness, damping, law, stall, inv_no_load)[0]
    return out


@njit(cache=True)
def actuator_torques(
    psi: np.ndarray,
    psi_rate: np.ndarray,
    command: np.ndarray,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> np.ndarray:
    """The torque each joint's actuator delivers along ``+psi`` (:func:`actuator_torque`), shape (N-2,), N m."""
    out = np.empty(psi.shape[0])
    for j in range(psi.shape[0]):
        out[j] = actuator_torque(psi[j], psi_rate[j], command[j], stiffness, damping, law, stall, inv_no_load)
    return out


@njit(cache=True)
def joint_forces(q: np.ndarray, torques: np.ndarray) -> np.ndarray:
    """Generalized forces of the joint torques, applied as force pairs on the rods (Fig. 3).

    Torque ``tau`` at a joint acts on each of its two rods as a force
    ``|F| = tau / |r|`` normal to the rod at the rod's far node, balanced at
    the joint node.  This equals ``-tau * d psi / d q``, so for
    ``tau = k (psi - psi0)`` it is ``-dV/dq`` of ``V = k/2 sum (psi - psi0)^2``.

    Parameters
    ----------
    q : ndarray, shape (2N,)
    torques : ndarray, shape (N-2,)

    Returns
    -------
    ndarray, shape (2N,)
    """
    n = q.shape[0] // 2
    r = rod_vectors(q)
    f = np.zeros(2 * n)
    for j in range(n - 2):
        tau = torques[j]
        # tau times d varphi / d P_end of rod a (j) and rod b (j + 1)
        gax, gaz = rod_angle_gradient(r[j, 0], r[j, 1])
        gbx, gbz = rod_angle_gradient(r[j + 1, 0], r[j + 1, 1])
        gax, gaz, gbx, gbz = tau * gax, tau * gaz, tau * gbx, tau * gbz
        # psi_j = varphi_{j+1} - varphi_j; force = -tau d psi / d q
        f[j] -= gax
        f[n + j] -= gaz
        f[j + 1] += gax + gbx
        f[n + j + 1] += gaz + gbz
        f[j + 2] -= gbx
        f[n + j + 2] -= gbz
    return f


@njit(cache=True)
def spring_energy(psi: np.ndarray, command: np.ndarray, stiffness: float, law: int) -> float:
    """Elastic energy ``V = k/2 sum (psi_i - psi0_i)^2`` of the torsional springs (``psi0 = 0`` under the torque
    law: the springs are passive, :func:`spring_rest`)."""
    total = 0.0
    for j in range(psi.shape[0]):
        total += (psi[j] - spring_rest(command[j], law)) ** 2
    return 0.5 * stiffness * total


@njit(cache=True)
def actuator_power(
    psi: np.ndarray,
    psi_rate: np.ndarray,
    command: np.ndarray,
    command_rate: np.ndarray,
    stiffness: float,
    damping: float,
    law: int,
    stall: float,
    inv_no_load: float,
) -> np.ndarray:
    """Power each joint's drive feeds into the body (:func:`muscle_power`): ``-k (psi - psi0) psi0'`` under the
    angle law, ``tau_act psi'`` under the torque law; a servo held to its limits feeds ``-excess psi'`` more
    (:func:`servo_excess`: its torque falls short of the law's by the excess).

    Either way ``d/dt (T + V_gravity + V_spring) = actuator power + power of the non-conservative forces``, with
    the spring energy of :func:`spring_energy` (under the angle law the power is the explicit time derivative of
    ``V`` at fixed ``q``).

    Returns
    -------
    ndarray, shape (N-2,)
    """
    out = np.empty(psi.shape[0])
    for j in range(psi.shape[0]):
        out[j] = servo_joint(
            psi[j], psi_rate[j], command[j], command_rate[j], stiffness, damping, law, stall, inv_no_load
        )[1]
    return out
