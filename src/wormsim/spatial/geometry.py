"""Geometry of the spatial chain: rods, the lateral axis of each rod, and the two bending angles.

Conventions (the planar model of the paper is the special case ``y = 0``):

* Nodes ``P_i = (x_i, y_i, z_i)``, z up, the ground plane ``z = 0``.  Rod ``a`` joins node ``a`` to node
  ``a + 1`` (0-based); joint ``j`` sits at node ``j + 1`` between rods ``j`` and ``j + 1`` (the paper's node
  ``j + 2``).
* Each rod's **lateral axis** is horizontal and normal to it: ``n_a = s_a (z x t_a) / |z x t_a|`` with
  ``t_a = r_a / |r_a|`` — the pitch axis of a yaw-pitch joint that gravity keeps upright.  The sign ``s_a`` is
  the one that keeps ``n_a`` continuous in time: it is read off a **memory** ``m_a`` of the axis (a slowly
  following copy, :func:`memory_rate`), ``s_a = sign(n . m_a)``.  A heading-based axis without the memory
  flips by pi where a rod passes the vertical; with it, a body in the vertical plane keeps ``n = +y`` exactly,
  through vertical rods and folds.  (An axis carried by parallel transport alone — the time-parallel frames of
  discrete elastic rods — rolls about its rod by the solid angle its tangent sweeps, without bound under any
  3-D gait, and makes the bending forces exert a spurious moment about the rod: without a twist degree of
  freedom there is nothing to carry that roll.)  Being a function of the positions (given its sign), the axis
  makes the bending energy invariant under rotations about z: angular momentum about z is conserved in flight.
* The **frame of rod a** is ``(t_a, n_a, b_a)`` with ``b_a = t_a x n_a`` (up, for a body lying flat).  The next
  rod ``r_b`` in that frame has the components ``alpha = r_b . t_a``, ``beta = r_b . n_a``,
  ``gamma = r_b . b_a``, and the joint's two bending angles are

  - vertical: ``psi = atan2(gamma, alpha)`` in ``(-pi, pi]``, the paper's psi (eqs. 7-8) when the body lies in
    the vertical plane (``beta = 0``): the signed angle from rod a to rod b, counter-clockwise in the (x, z)
    plane seen from ``-y``, for any bend, folds included;
  - lateral: ``psi_lat = atan2(beta, hypot(alpha, gamma))`` in ``[-pi/2, pi/2]``, positive towards ``n_a``:
    for a body lying flat, the signed angle between the rods' ground-plane directions, counter-clockwise seen
    from above (+x towards +y).

  Singular configurations: a lateral bend of 90 deg or more (``alpha = gamma = 0``, and beyond it ``psi``
  jumps by 2 pi where ``gamma`` changes sign with ``alpha < 0``), and a rod standing vertical off the vertical
  plane of the body (``z x t = 0``: its lateral axis is undefined).

All functions are numba-compiled; the array forms work on 3-vectors (arrays of shape (3,)), the forms the fast step
inlines (`rod_frame`, `joint_gradients`, `polynomial_atan2`) on scalars, and `bend_joints` on every joint at once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormsim.jit import ARRAY_LAW_OPTIONS, LAW_OPTIONS

MAX_LATERAL_BEND = math.radians(85.0)
"""A lateral bend this large stops a spatial run in either integrator: the two bending angles are singular at 90
deg."""


@njit(**LAW_OPTIONS)
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**ARRAY_LAW_OPTIONS)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors, shape (3,)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(**ARRAY_LAW_OPTIONS)
def lateral_axis(t: np.ndarray, memory: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A rod's lateral axis ``n = s (z x t) / |z x t|`` with the sign of its memory (see the module docstring).

    Parameters
    ----------
    t : ndarray, shape (3,)
        The rod's unit direction.
    memory : ndarray, shape (3,)
        The memory of its axis.

    Returns
    -------
    n : ndarray, shape (3,)
    h : float
        ``|z x t|``, the length of the rod's ground-plane direction (0: a vertical rod; then ``n`` is the
        memory made perpendicular to ``t``, exact for a body in its vertical plane).
    s : float
        The sign, +1 or -1.
    """
    _, _, _, nx, ny, nz, _, h, s, _ = rod_frame(t[0], t[1], t[2], memory[0], memory[1], memory[2])
    n = np.empty(3)
    n[0], n[1], n[2] = nx, ny, nz
    return n, h, s


@njit(**ARRAY_LAW_OPTIONS)
def bending_angles(ra: np.ndarray, rb: np.ndarray, memory: np.ndarray) -> tuple[float, float]:
    """Vertical and lateral bending angles ``(psi, psi_lat)`` of the joint between rods ``ra`` and ``rb``.

    Parameters
    ----------
    ra, rb : ndarray, shape (3,)
        The rod towards the tail (``P_i - P_{i-1}``) and the rod towards the head (``P_{i+1} - P_i``).
    memory : ndarray, shape (3,)
        The memory of rod ``ra``'s lateral axis (it gives the axis's sign only).

    Returns
    -------
    psi, psi_lat : float
        rad; see the module docstring.
    """
    la = math.sqrt(dot(ra, ra))
    t = ra / la
    n, _, _ = lateral_axis(t, memory)
    b = cross(t, n)
    alpha = dot(rb, t)
    beta = dot(rb, n)
    gamma = dot(rb, b)
    return math.atan2(gamma, alpha), math.atan2(beta, math.sqrt(alpha * alpha + gamma * gamma))


@njit(**ARRAY_LAW_OPTIONS)
def bending_gradients(
    ra: np.ndarray, rb: np.ndarray, memory: np.ndarray
) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bending_angles` and their gradients with respect to the two rods (the axis's sign held).

    The lateral axis is a function of ``ra`` (given its sign), so these are the angles' full gradients: the
    joint torques ``-tau dpsi/dq`` derive from the bending energy, which depends on the positions alone.
    (An array-returning form of :func:`joint_bending`, which the integrators call.)

    Returns
    -------
    psi, psi_lat : float
    dpsi_dra, dpsi_drb, dlat_dra, dlat_drb : ndarray, shape (3,)
        Gradients of ``psi`` and ``psi_lat`` with respect to ``ra`` and ``rb``; with respect to the nodes,
        ``d/dP_{i-1} = -d/dra``, ``d/dP_i = d/dra - d/drb``, ``d/dP_{i+1} = d/drb``.
    """
    rods = np.empty((3, 2))
    rods[:, 0] = ra
    rods[:, 1] = rb
    memories = np.empty((3, 1))
    memories[:, 0] = memory
    grad = np.empty((4, 3))
    psi, lat = joint_bending(rods, memories, 0, grad)
    return psi, lat, grad[0].copy(), grad[1].copy(), grad[2].copy(), grad[3].copy()


@njit(**LAW_OPTIONS, inline="always")
def rod_frame(ax: float, ay: float, az: float, mx: float, my: float, mz: float):
    """The frame quantities of the rod ``r = (ax, ay, az)`` with axis memory ``m``: ``(tx, ty, tz, nx, ny, nz,
    inv_len, h, s, f)``.

    ``t = r / |r|``, ``inv_len = 1 / |r|``; the lateral axis ``n = s (z x t) / h`` with ``h = |z x t|`` and the sign
    ``s`` of ``n . m`` (:func:`lateral_axis`); ``f = s / h``, the factor of the axis's gradient in ``t``
    (:func:`joint_gradients`).  A vertical rod (``h = 0``) takes the memory made perpendicular to ``t`` as its
    axis, with ``s = 1`` and ``f = 0`` (its axis does not turn with ``t`` to first order).

    Scalars in and out, and inlined (``inline="always"``: with the caller's flags): the fast step calls it in a
    loop over the rods that the compiler vectorises (:func:`bend_joints`).
    """
    inv_len = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    tx, ty, tz = ax * inv_len, ay * inv_len, az * inv_len
    h = math.sqrt(tx * tx + ty * ty)
    if h > 0.0:  # divided, not multiplied by 1 / h: a rod in the x-z plane has n = (0, +-1, 0) exactly
        nx, ny = -ty / h, tx / h
        s = 1.0 if nx * mx + ny * my >= 0.0 else -1.0
        return tx, ty, tz, s * nx, s * ny, 0.0, inv_len, h, s, s / h
    mt = mx * tx + my * ty + mz * tz  # vertical: the memory made perpendicular to t
    px, py, pz = mx - mt * tx, my - mt * ty, mz - mt * tz
    size = math.sqrt(px * px + py * py + pz * pz)
    return tx, ty, tz, px / size, py / size, pz / size, inv_len, 0.0, 1.0, 0.0


@njit(**LAW_OPTIONS, inline="always")
def joint_gradients(
    tx: float,
    ty: float,
    tz: float,
    nx: float,
    ny: float,
    nz: float,
    inv_len: float,
    f: float,
    bx: float,
    by: float,
    bz: float,
    grad: np.ndarray,
) -> tuple[float, float, float, float]:
    """The arguments of a joint's two bending angles and their gradients, from its first rod's frame
    (:func:`rod_frame`: ``t``, ``n``, ``inv_len``, ``f``) and its second rod ``r_b = (bx, by, bz)``.

    Returns ``(alpha, beta, gamma, rho)``, ``r_b``'s components in the frame ``(t, n, b = t x n)`` and
    ``rho = hypot(alpha, gamma)``: ``psi = atan2(gamma, alpha)``, ``psi_lat = atan2(beta, rho)``.  Writes into
    ``grad`` (shape (4, 3)) ``d psi / d r_a``, ``d psi / d r_b``, ``d psi_lat / d r_a``, ``d psi_lat / d r_b``.

    The lateral axis is a function of ``r_a`` (given its sign): ``d (u . n) / d t = f (u_y - (u . n) n_y, -(u_x - (u
    . n) n_x), 0)`` for a vector ``u`` held, mapped to ``r_a`` by ``(g - (g . t) t) / |r_a|``; with ``u = r_b`` that
    is ``beta``'s gradient, and ``gamma = r_b . (t x n)`` varies by ``dt . (n x r_b) + dn . (r_b x t)``, where
    ``(r_b x t) . n = gamma``.
    """
    ux, uy, uz = ty * nz - tz * ny, tz * nx - tx * nz, tx * ny - ty * nx  # b = t x n
    alpha = bx * tx + by * ty + bz * tz
    beta = bx * nx + by * ny + bz * nz
    gamma = bx * ux + by * uy + bz * uz
    # d alpha / d r_a
    gt = bx * tx + by * ty + bz * tz
    aax, aay, aaz = (bx - gt * tx) * inv_len, (by - gt * ty) * inv_len, (bz - gt * tz) * inv_len
    # d beta / d r_a
    wx, wy = f * (by - beta * ny), -f * (bx - beta * nx)
    gt = wx * tx + wy * ty
    bax, bay, baz = (wx - gt * tx) * inv_len, (wy - gt * ty) * inv_len, -gt * tz * inv_len
    # d gamma / d r_a: the axis's part with c = r_b x t, then n x r_b
    cx, cy = by * tz - bz * ty, bz * tx - bx * tz
    wx = f * (cy - gamma * ny) + ny * bz - nz * by
    wy = -f * (cx - gamma * nx) + nz * bx - nx * bz
    wz = nx * by - ny * bx
    gt = wx * tx + wy * ty + wz * tz
    gax, gay, gaz = (wx - gt * tx) * inv_len, (wy - gt * ty) * inv_len, (wz - gt * tz) * inv_len
    rho2 = alpha * alpha + gamma * gamma
    rho = math.sqrt(rho2)
    inv_rho2 = 1.0 / rho2
    grad[0, 0] = (alpha * gax - gamma * aax) * inv_rho2
    grad[0, 1] = (alpha * gay - gamma * aay) * inv_rho2
    grad[0, 2] = (alpha * gaz - gamma * aaz) * inv_rho2
    grad[1, 0] = (alpha * ux - gamma * tx) * inv_rho2
    grad[1, 1] = (alpha * uy - gamma * ty) * inv_rho2
    grad[1, 2] = (alpha * uz - gamma * tz) * inv_rho2
    # d psi_lat = (rho d beta - beta d rho) / (rho^2 + beta^2), d rho = (alpha d alpha + gamma d gamma) / rho
    inv_den = 1.0 / (rho2 + beta * beta)
    q = beta * inv_rho2 * rho
    grad[2, 0] = (rho * bax - q * (alpha * aax + gamma * gax)) * inv_den
    grad[2, 1] = (rho * bay - q * (alpha * aay + gamma * gay)) * inv_den
    grad[2, 2] = (rho * baz - q * (alpha * aaz + gamma * gaz)) * inv_den
    grad[3, 0] = (rho * nx - q * (alpha * tx + gamma * ux)) * inv_den
    grad[3, 1] = (rho * ny - q * (alpha * ty + gamma * uy)) * inv_den
    grad[3, 2] = (rho * nz - q * (alpha * tz + gamma * uz)) * inv_den
    return alpha, beta, gamma, rho


@njit(**LAW_OPTIONS)
def joint_bending(rods: np.ndarray, memories: np.ndarray, j: int, grad: np.ndarray) -> tuple[float, float]:
    """Bending angles of joint ``j`` (between rods ``j`` and ``j + 1``) and their gradients, without allocating
    (:func:`rod_frame`, :func:`joint_gradients`; :func:`bend_joints` does every joint at once).

    Parameters
    ----------
    rods : ndarray, shape (3, N-1)
        Rod vectors ``P_{a+1} - P_a``.
    memories : ndarray, shape (3, N-1)
        The rods' axis memories (they give the axes' signs only).
    j : int
        Joint index, 0-based (the paper's node ``j + 2``).
    grad : ndarray, shape (4, 3)
        Out: ``d psi / d r_a``, ``d psi / d r_b``, ``d psi_lat / d r_a``, ``d psi_lat / d r_b`` (``a = j``,
        ``b = j + 1``).

    Returns
    -------
    psi, psi_lat : float
        rad; see the module docstring.
    """
    tx, ty, tz, nx, ny, nz, inv_len, _, _, f = rod_frame(
        rods[0, j], rods[1, j], rods[2, j], memories[0, j], memories[1, j], memories[2, j]
    )
    alpha, beta, gamma, rho = joint_gradients(
        tx, ty, tz, nx, ny, nz, inv_len, f, rods[0, j + 1], rods[1, j + 1], rods[2, j + 1], grad
    )
    return math.atan2(gamma, alpha), math.atan2(beta, rho)


ATAN_COEFFICIENTS = (
    -0.01917688711906226,
    0.03923165829558719,
    -0.0508544973794026,
    0.0585814891280221,
    -0.06664511447381948,
    0.07692183190826087,
    -0.09090904578123903,
    0.11111111015256361,
    -0.14285714284666542,
    0.1999999999999552,
    -0.3333333333333333,
)
"""``(atan(z) - z) / z^3`` as a polynomial in ``w = z^2`` on ``0 <= w <= tan(pi/8)^2``, highest power first: the
Chebyshev fit of degree 10 (``mpmath.chebyfit`` at 50 digits; its error 3.2e-17 moves ``atan`` by 5e-18 of its
value), for :func:`polynomial_atan2`."""
TAN_PI_8 = 0.41421356237309503
_PI_4 = (0.7853981633974483, 3.061616997868383e-17)  # pi / 4, pi / 2 and pi as the sums of two doubles
_PI_2 = (1.5707963267948966, 6.123233995736766e-17)
_PI = (3.141592653589793, 1.2246467991473532e-16)


@njit(**LAW_OPTIONS, inline="always")
def polynomial_atan2(y: float, x: float) -> float:
    """``atan2(y, x)`` without a library call, so that a loop of them vectorises (4 at once in AVX2, several times
    faster than libm's calls); within 2.2 units in the last place of the exact value
    (``tests/spatial/test_geometry.py`` checks it against mpmath), where libm is within 1.

    The octant's ratio ``a = min(|x|, |y|) / max(|x|, |y|)``, above ``tan(pi/8)`` taken as ``pi/4 + atan((a - 1) /
    (a + 1))`` (one division either way), then ``atan`` by :data:`ATAN_COEFFICIENTS` and the octant's reflections,
    all as selects.  ``atan2(0, 0) = 0``.
    """
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    reduced = small > TAN_PI_8 * big
    z = (small - big) / (small + big) if reduced else small / big
    w = z * z
    p = ATAN_COEFFICIENTS[0]
    for k in range(1, len(ATAN_COEFFICIENTS)):
        p = p * w + ATAN_COEFFICIENTS[k]
    r = z + z * (w * p)
    if reduced:
        r = _PI_4[0] + (r + _PI_4[1])
    if ay > ax:
        r = _PI_2[0] - (r - _PI_2[1])
    if x < 0.0:
        r = _PI[0] - (r - _PI[1])
    if not big > 0.0:
        r = 0.0
    return math.copysign(r, y)


FRAME_ROWS = 12
"""Rows of :func:`bend_joints`'s scratch: a rod's ``t``, ``n``, ``inv_len``, ``f`` (rows 0..7), then a joint's
``alpha, beta, gamma, rho`` (rows 8..11)."""


@njit(**LAW_OPTIONS, inline="always")
def bend_joints(
    rods: np.ndarray, memories: np.ndarray, frames: np.ndarray, grad: np.ndarray, angles: np.ndarray
) -> None:
    """:func:`joint_bending` of every joint at once, in three loops the compiler can overlap or vectorise: the
    rods' frames, the joints' gradients, the angles (the two ``atan2`` of each joint, by :func:`polynomial_atan2`:
    within 2.2 units in the last place, where :func:`joint_bending`'s libm ``atan2`` is within 1).

    Parameters
    ----------
    rods, memories : ndarray, shape (3, N-1)
    frames : ndarray, shape (FRAME_ROWS, N-1)
        Scratch (:data:`FRAME_ROWS`).
    grad : ndarray, shape (N-2, 4, 3)
        Out: each joint's gradients, as :func:`joint_bending` writes them.
    angles : ndarray, shape (2, N-2)
        Out: ``psi``, ``psi_lat`` of every joint, rad.
    """
    nj = grad.shape[0]
    for a in range(nj):  # the first rod of every joint
        frame = rod_frame(rods[0, a], rods[1, a], rods[2, a], memories[0, a], memories[1, a], memories[2, a])
        for k in range(7):
            frames[k, a] = frame[k]
        frames[7, a] = frame[9]
    for j in range(nj):
        fr = frames[:, j]
        frames[8, j], frames[9, j], frames[10, j], frames[11, j] = joint_gradients(
            fr[0],
            fr[1],
            fr[2],
            fr[3],
            fr[4],
            fr[5],
            fr[6],
            fr[7],
            rods[0, j + 1],
            rods[1, j + 1],
            rods[2, j + 1],
            grad[j],
        )
    for j in range(nj):
        angles[0, j] = polynomial_atan2(frames[10, j], frames[8, j])
        angles[1, j] = polynomial_atan2(frames[9, j], frames[11, j])


MEMORY_RATE = 50.0
"""1/s: how fast a rod's axis memory follows its axis (:func:`memory_rate`).  It only has to keep the sign; a
sign can flip only where an axis turns by 90 deg within about 1 / MEMORY_RATE, i.e. at a vertical rod."""


@njit(**ARRAY_LAW_OPTIONS)
def memory_rate(memory: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Time derivative of a rod's axis memory, ``m' = MEMORY_RATE (n - m)``, shape (3,); zero when they agree."""
    _, _, _, nx, ny, nz, _, _, _, _ = rod_frame(r[0], r[1], r[2], memory[0], memory[1], memory[2])
    out = np.empty(3)
    out[0], out[1], out[2] = nx - memory[0], ny - memory[1], nz - memory[2]
    return MEMORY_RATE * out


@njit(**ARRAY_LAW_OPTIONS)
def start_director(heading: float) -> np.ndarray:
    """The lateral axis of a straight body lying flat along the heading angle ``heading`` (rad from +x towards
    +y): ``z x h = (-sin, cos, 0)``, shape (3,)."""
    out = np.zeros(3)
    out[0] = -math.sin(heading)
    out[1] = math.cos(heading)
    return out
