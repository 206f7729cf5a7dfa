"""Kinematics of the planar chain: rods, rod-length constraints and joint angles.

Descriptor coordinates follow eq. (1) of the paper: ``q = [x_1..x_N, z_1..z_N]``
(shape ``(2N,)``), ``x`` horizontal and ``z`` vertical.  Rod ``i`` (0-based,
``i = 0..N-2``) joins node ``i`` to node ``i + 1``; joint ``j`` (0-based,
``j = 0..N-3``) sits at node ``j + 1`` between rods ``j`` and ``j + 1``, i.e. at
the paper's 1-based node index ``j + 2``.

Every function is a pure numba-compiled function on arrays; all are callable
from Python as well.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import STICK
from wormsim.gravity import NORMAL, X, Y
from wormsim.jit import INTERNAL_KERNEL, LAW_OPTIONS


@njit(cache=True)
def rod_vectors(q: np.ndarray) -> np.ndarray:
    """Rod vectors ``r_i = P_{i+1} - P_i``.

    Parameters
    ----------
    q : ndarray, shape (2N,)
        Descriptor coordinates (or their time derivative, giving rod velocities).

    Returns
    -------
    ndarray, shape (N-1, 2)
        Columns are the x and z components.
    """
    n = q.shape[0] // 2
    r = np.empty((n - 1, 2))
    for i in range(n - 1):
        r[i, 0] = q[i + 1] - q[i]
        r[i, 1] = q[n + i + 1] - q[n + i]
    return r


@njit(cache=True)
def constraint_violation(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Geometric constraints ``phi_i = |P_{i+1} - P_i|^2 - L_i^2`` (eq. 4).

    Returns
    -------
    ndarray, shape (N-1,)
    """
    r = rod_vectors(q)
    out = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        out[i] = r[i, 0] ** 2 + r[i, 1] ** 2 - lengths[i] ** 2
    return out


@njit(cache=True)
def constraint_jacobian(q: np.ndarray) -> np.ndarray:
    """Closed-form constraint Jacobian ``phi_q = d phi / d q`` of eq. (4).

    Dense, for inspection and tests; the solvers use its two-band structure
    directly and never build this matrix.

    Returns
    -------
    ndarray, shape (N-1, 2N)
    """
    n = q.shape[0] // 2
    r = rod_vectors(q)
    jac = np.zeros((n - 1, 2 * n))
    for i in range(n - 1):
        jac[i, i] = -2.0 * r[i, 0]
        jac[i, i + 1] = 2.0 * r[i, 0]
        jac[i, n + i] = -2.0 * r[i, 1]
        jac[i, n + i + 1] = 2.0 * r[i, 1]
    return jac


@njit(cache=True)
def constraint_rates(q: np.ndarray, v: np.ndarray, lengths: np.ndarray, length_rates: np.ndarray) -> np.ndarray:
    """Velocity-level constraints ``d phi / dt = phi_q q' - 2 L L'`` (eq. 14).

    The ``-2 L L'`` term is the explicit time derivative of rheonomic rods.

    Returns
    -------
    ndarray, shape (N-1,)
    """
    r = rod_vectors(q)
    rd = rod_vectors(v)
    out = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        out[i] = 2.0 * (r[i, 0] * rd[i, 0] + r[i, 1] * rd[i, 1]) - 2.0 * lengths[i] * length_rates[i]
    return out


@njit(cache=True)
def constraint_bias(
    v: np.ndarray, lengths: np.ndarray, length_rates: np.ndarray, length_accels: np.ndarray
) -> np.ndarray:
    """The part of ``d^2 phi / dt^2`` that does not contain ``q''`` (eq. 15).

    ``phi'' = phi_q q'' + bias`` with ``bias = 2 |r_i'|^2 - 2 (L_i'^2 + L_i L_i'')``;
    for constant rods this is ``(phi_q)' q'`` of the paper.

    Returns
    -------
    ndarray, shape (N-1,)
    """
    rd = rod_vectors(v)
    out = np.empty(rd.shape[0])
    for i in range(rd.shape[0]):
        out[i] = 2.0 * (rd[i, 0] ** 2 + rd[i, 1] ** 2) - 2.0 * (length_rates[i] ** 2 + lengths[i] * length_accels[i])
    return out


@njit(cache=True)
def rod_angles(q: np.ndarray) -> np.ndarray:
    """Absolute rod angles ``varphi_i`` from the +x axis towards +z (Fig. 3).

    Returns
    -------
    ndarray, shape (N-1,)
    """
    r = rod_vectors(q)
    out = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        out[i] = np.arctan2(r[i, 1], r[i, 0])
    return out


@njit(cache=True)
def rod_angular_velocities(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rod angular velocities ``varphi_i' = (r_i x r_i') / |r_i|^2`` (eqs. 9-10).

    The cross product removes the stretching term ``(d|r_i|/dt) e_i`` of the
    rheonomic form (eq. 10), so the same formula serves rods of varying length.

    Returns
    -------
    ndarray, shape (N-1,)
    """
    r = rod_vectors(q)
    rd = rod_vectors(v)
    out = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        out[i] = (r[i, 0] * rd[i, 1] - r[i, 1] * rd[i, 0]) / (r[i, 0] ** 2 + r[i, 1] ** 2)
    return out


@njit(**LAW_OPTIONS)
def rod_turn(ax: float, az: float, bx: float, bz: float) -> float:
    """The signed angle from rod ``a`` to rod ``b``, ``atan2(a x b, a . b)`` in ``(-pi, pi]`` (eqs. 7-8: the joint
    angle between consecutive rods, and the turn of one rod within a step).

    Where the angle is small (``|a x b| <= 0.1 a . b``) the arctangent's Taylor series to ``t^13`` replaces the
    call (its error is below 1e-16 there, absolute: up to 8e-16 relative at the range's edge).
    """
    cross = ax * bz - az * bx
    dot = ax * bx + az * bz
    if dot > 0.0 and abs(cross) <= 0.1 * dot:
        t = cross / dot
        t2 = t * t
        return t * (
            1.0
            - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 * (1.0 / 11.0 - t2 / 13.0)))))
        )
    return math.atan2(cross, dot)


@njit(**LAW_OPTIONS)
def wrap_angle(angle: float) -> float:
    """``angle`` shifted by a multiple of ``2 pi`` into ``(-pi, pi]``: a joint angle from rod angles followed
    continuously."""
    if -math.pi < angle <= math.pi:
        return angle
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@njit(**LAW_OPTIONS)
def rod_angle_gradient(rx: float, rz: float) -> tuple[float, float]:
    """Gradient of a rod's angle from +x with respect to its head node, ``(-r_z, r_x) / |r|^2`` (its tail node's
    is the negative): the joint angle's gradients follow (eqs. 7-9)."""
    inv = 1.0 / (rx * rx + rz * rz)
    return -rz * inv, rx * inv


ROD_ANGLE, LAST_X, LAST_Z = range(3)
"""Rows of a planar chain's orientation memory (3, N-1) (:func:`bend_planar_joints`): each rod's angle from +x,
followed continuously, and the rod ``(x, z)`` it was last taken at."""


@njit(**INTERNAL_KERNEL)
def bend_planar_joints(
    rods: np.ndarray, memory: np.ndarray, rod_gradients: np.ndarray, grad: np.ndarray, angles: np.ndarray
) -> None:
    """Every joint's angle and its gradients in its two rods at the rods ``rods`` of a planar chain, for the fast
    step (the planar case of :func:`~wormsim.spatial.geometry.bend_joints`).

    Each rod's angle from +x is followed continuously in ``memory``: it turns by :func:`rod_turn` from the rod it
    was last taken at to this one, a small turn whose arctangent is a short series, and a joint's angle is the
    difference of its rods' (eqs. 7-8, :func:`wrap_angle`).  The gradients: ``d psi / d r_a = -g(r_a)``, ``d psi /
    d r_b = g(r_b)`` (:func:`rod_angle_gradient` ``g``, each rod's once).  Compiled on its own with the fast step's
    options: inlined into the step, its calls of the laws cost three times as much.

    Parameters
    ----------
    rods : ndarray, shape (3, N-1)
        The rods ``(x, y, z)`` (y unused).
    memory : ndarray, shape (3, N-1)
        The orientation memory (rows :data:`ROD_ANGLE`, :data:`LAST_X`, :data:`LAST_Z`), updated.
    rod_gradients : ndarray, shape (2, N-1)
        Scratch: each rod's ``g``.
    grad : ndarray, shape (N-2, 4, 3)
        Each joint's gradients (rows 0 and 1: in its first and its second rod; columns x, y, z), written in x and z.
    angles : ndarray, shape (N-2,)
        The joints' angles, written.
    """
    for a in range(rods.shape[1]):
        rx, rz = rods[X, a], rods[NORMAL, a]
        rod_gradients[0, a], rod_gradients[1, a] = rod_angle_gradient(rx, rz)
        memory[ROD_ANGLE, a] += rod_turn(memory[LAST_X, a], memory[LAST_Z, a], rx, rz)
        memory[LAST_X, a] = rx
        memory[LAST_Z, a] = rz
    for j in range(grad.shape[0]):
        angles[j] = wrap_angle(memory[ROD_ANGLE, j + 1] - memory[ROD_ANGLE, j])
        grad[j, 0, X] = -rod_gradients[0, j]
        grad[j, 0, NORMAL] = -rod_gradients[1, j]
        grad[j, 1, X] = rod_gradients[0, j + 1]
        grad[j, 1, NORMAL] = rod_gradients[1, j + 1]


@njit(cache=True)
def joint_angles(q: np.ndarray) -> np.ndarray:
    """Signed joint angles ``psi`` from rod ``P_{i-1}P_i`` to rod ``P_iP_{i+1}`` (eqs. 7-8).

    Computed as ``atan2`` of the next rod's components in the frame
    ``[e_i, n_i]`` of the previous rod (:func:`rod_turn`), so it holds for any bend in (-pi, pi] (to 1e-16).

    Returns
    -------
    ndarray, shape (N-2,)
        Entry ``j`` is the angle at the paper's node ``j + 2``.
    """
    r = rod_vectors(q)
    out = np.empty(r.shape[0] - 1)
    for j in range(r.shape[0] - 1):
        out[j] = rod_turn(r[j, 0], r[j, 1], r[j + 1, 0], r[j + 1, 1])
    return out


@njit(cache=True)
def joint_angle_rates(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Relative angular velocities ``psi_i' = varphi_i' - varphi_{i-1}'`` (eqs. 9-10).

    Returns
    -------
    ndarray, shape (N-2,)
    """
    w = rod_angular_velocities(q, v)
    out = np.empty(w.shape[0] - 1)
    for j in range(w.shape[0] - 1):
        out[j] = w[j + 1] - w[j]
    return out


@njit(cache=True)
def rod_length_wave(
    t: float, base_lengths: np.ndarray, amplitude: float, omega: float, phase: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rheonomic rod lengths ``L_i(t) = L_i (1 + eps sin(Omega t + kappa i))`` (eq. 10).

    ``i`` is the 1-based rod index; ``amplitude = eps``, ``omega = Omega``,
    ``phase = kappa``.  ``eps = 0`` gives constant rods.

    Returns
    -------
    lengths, length_rates, length_accels : ndarray, shape (N-1,)
    """
    nr = base_lengths.shape[0]
    lengths = np.empty(nr)
    rates = np.empty(nr)
    accels = np.empty(nr)
    rod_length_wave_into(t, base_lengths, amplitude, omega, phase, lengths, rates, accels)
    return lengths, rates, accels


@njit(**LAW_OPTIONS)
def rod_length_wave_into(
    t: float,
    base_lengths: np.ndarray,
    amplitude: float,
    omega: float,
    phase: float,
    lengths: np.ndarray,
    rates: np.ndarray,
    accels: np.ndarray,
) -> None:
    """:func:`rod_length_wave` into ``lengths``, ``rates``, ``accels`` (shape (N-1,)), without allocating."""
    for i in range(base_lengths.shape[0]):
        arg = omega * t + phase * (i + 1)
        s = math.sin(arg)
        c = math.cos(arg)
        lengths[i] = base_lengths[i] * (1.0 + amplitude * s)
        rates[i] = base_lengths[i] * amplitude * omega * c
        accels[i] = -base_lengths[i] * amplitude * omega * omega * s


class RodArrays(NamedTuple):
    """The arrays :func:`project_rods` works on: a chain's node state, its rods' lengths and scratch."""

    axes: tuple[int, ...]
    """The node axes the chain moves along (``(0, 2)`` in the plane, ``(0, 1, 2)`` in space)."""
    pos: np.ndarray
    """Node positions (3, N), m; projected in place."""
    vel: np.ndarray
    """Node velocities (3, N), m/s; projected in place."""
    modes: np.ndarray
    """Node contact modes (N,) (:data:`~wormsim.contact.STICK`: held in the ground plane)."""
    lengths: np.ndarray
    """Rod lengths ``L_a`` (N-1,), m."""
    length_rates: np.ndarray
    """Their rates ``L_a'`` (N-1,), m/s."""
    inv_2l2: np.ndarray
    """``1 / (2 L_a^2)`` (N-1,), 1/m^2."""
    rods: np.ndarray
    """Scratch (3, N-1): the rods at the new positions."""
    projection: np.ndarray
    """Scratch (PROJECTION_ROWS, N-1) (rows :data:`LAM` ..)."""


LAM, LAM_RATE, DIAG, OFF_DIAG, PROJECTION_ROWS = range(5)
"""Rows of :attr:`RodArrays.projection`: the position and the velocity projection's multipliers, and the inverted
diagonal and the off-diagonal of their tridiagonal system."""


@njit(**INTERNAL_KERNEL, inline="always")
def node_axes(chain: Any) -> range:
    """The rows of a chain's node arrays (3, N) it moves along, ``chain.axes`` as a range of constant bounds (x, z
    in the plane; x, y, z in space), so that loops over it compile to straight code."""
    return range(0, 3, 4 - len(chain.axes))


@njit(**INTERNAL_KERNEL)
def project_rods(
    rods: RodArrays, inv_mass: np.ndarray, compliance: float, cos_heading: float, sin_heading: float
) -> tuple[float, float, float]:
    """Project positions onto ``|r_a| = L_a`` and velocities onto ``d|r_a|/dt = L_a'`` (stuck nodes held in the
    ground plane): one mass-weighted Gauss-Newton step each, through the tridiagonal ``J W J^T``, as RATTLE (the
    fast step's; ``compliance`` the rods' compliance of eq. 11, ``inv_mass`` (N,) the nodes' inverse masses).
    Compiled on its own: inlined into the step, the step takes a fifth longer in the plane.

    Returns the largest relative length error ``|phi_a| / (2 L_a^2)`` and stretching-rate error (m/s) after it, and
    the smallest cosine of a rod's angle from the start heading ``(cos_heading, sin_heading)`` (its ground-plane
    part over ``L_a``, which equals ``|r_a|`` within the length error: no square root).
    """
    pos, vel, mode = rods.pos, rods.vel, rods.modes
    lengths, rates, inv_2l2 = rods.lengths, rods.length_rates, rods.inv_2l2
    lam, lam_v = rods.projection[LAM], rods.projection[LAM_RATE]
    diag, off = rods.projection[DIAG], rods.projection[OFF_DIAG]
    r = rods.rods
    nr = lengths.shape[0]
    for a in range(nr):
        for d in node_axes(rods):
            r[d, a] = pos[d, a + 1] - pos[d, a]
    for a in range(nr):
        wa, wb = inv_mass[a], inv_mass[a + 1]
        ha = 0.0 if mode[a] == STICK else wa  # the ground-plane weights
        hb = 0.0 if mode[a + 1] == STICK else wb
        plane2 = r[X, a] * r[X, a] + r[Y, a] * r[Y, a]
        normal2 = r[NORMAL, a] * r[NORMAL, a]
        diag[a] = 4.0 * (plane2 * (ha + hb) + normal2 * (wa + wb) + compliance * lengths[a] ** 2 * (wa + wb))
        if a + 1 < nr:
            plane = r[X, a] * r[X, a + 1] + r[Y, a] * r[Y, a + 1]
            off[a] = -4.0 * (plane * hb + r[NORMAL, a] * r[NORMAL, a + 1] * wb)
        phi = -lengths[a] * lengths[a]
        phid = -lengths[a] * rates[a]
        for d in node_axes(rods):
            phi += r[d, a] * r[d, a]
            phid += r[d, a] * (vel[d, a + 1] - vel[d, a])
        lam[a] = phi
        lam_v[a] = 2.0 * phid
    diag[0] = 1.0 / diag[0]
    for a in range(1, nr):  # Thomas algorithm; diag holds inverses
        f = off[a - 1] * diag[a - 1]
        diag[a] = 1.0 / (diag[a] - f * off[a - 1])
        lam[a] -= f * lam[a - 1]
        lam_v[a] -= f * lam_v[a - 1]
    lam[nr - 1] *= diag[nr - 1]
    lam_v[nr - 1] *= diag[nr - 1]
    for a in range(nr - 2, -1, -1):
        lam[a] = (lam[a] - off[a] * lam[a + 1]) * diag[a]
        lam_v[a] = (lam_v[a] - off[a] * lam_v[a + 1]) * diag[a]
    for p in range(inv_mass.shape[0]):
        w = 2.0 * inv_mass[p]
        for d in node_axes(rods):
            cp = 0.0
            cv = 0.0
            if p > 0:
                cp += r[d, p - 1] * lam[p - 1]
                cv += r[d, p - 1] * lam_v[p - 1]
            if p < nr:
                cp -= r[d, p] * lam[p]
                cv -= r[d, p] * lam_v[p]
            if d == NORMAL or mode[p] != STICK:
                pos[d, p] -= cp * w
                vel[d, p] -= cv * w
    err = 0.0
    rate_err = 0.0
    min_cos = 1.0
    for a in range(nr):
        size2 = 0.0
        stretch = 0.0
        for d in node_axes(rods):
            dd = pos[d, a + 1] - pos[d, a]
            size2 += dd * dd
            stretch += dd * (vel[d, a + 1] - vel[d, a])
        e = abs(size2 - lengths[a] * lengths[a]) * inv_2l2[a]
        if not e <= err:  # also catches NaN
            err = e
        inv_length = 2.0 * lengths[a] * inv_2l2[a]  # 1 / L_a without a division
        er = abs(stretch * inv_length - rates[a])
        if er > rate_err:
            rate_err = er
        along = cos_heading * (pos[X, a + 1] - pos[X, a]) + sin_heading * (pos[Y, a + 1] - pos[Y, a])
        min_cos = min(min_cos, along * inv_length)
    return err, rate_err, min_cos


@njit(**INTERNAL_KERNEL, inline="always")
def heading_cosine(pos: np.ndarray, cos_heading: float, sin_heading: float) -> float:
    """The smallest cosine of a rod's angle from the heading ``(cos_heading, sin_heading)`` in the ground plane, of
    the positions ``pos`` (3, N)."""
    least = 1.0
    for a in range(pos.shape[1] - 1):
        rx, ry, rz = pos[X, a + 1] - pos[X, a], pos[Y, a + 1] - pos[Y, a], pos[NORMAL, a + 1] - pos[NORMAL, a]
        least = min(least, (cos_heading * rx + sin_heading * ry) / math.sqrt(rx * rx + ry * ry + rz * rz))
    return least


@njit(**INTERNAL_KERNEL)
def centre_of_mass(pos: np.ndarray, masses: np.ndarray) -> tuple[float, float]:
    """The centre of mass's ground-plane position ``(x, y)`` of the positions ``pos`` (3, N) and ``masses`` (N,)."""
    cx = 0.0
    cy = 0.0
    for p in range(masses.shape[0]):
        cx += masses[p] * pos[X, p]
        cy += masses[p] * pos[Y, p]
    total = masses.sum()
    return cx / total, cy / total
