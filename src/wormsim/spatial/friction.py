"""Anisotropic Coulomb friction on the ground plane (Hu, Nirody, Scott & Shelley 2009, PNAS 106:10081, eq. 8).

At node i the body's **tangent** ``t`` is the unit ground-plane projection of ``P_{i+1} - P_{i-1}``
(``P_2 - P_1`` at the tail node, ``P_N - P_{N-1}`` at the head node), pointing from the tail towards the head;
the **normal** is ``n = z x t``.  A node sliding with the ground-plane velocity ``v`` feels

    F = -F_n [mu_dir (v . t) t + mu_lat (v . n) n] / |v|,    mu_dir = mu_forward if v . t >= 0 else mu_backward,

(Coulomb), or the same with ``1 / |v|`` replaced by ``tanh(|v| / v_eps) / |v|`` (``smooth``).  With equal
coefficients it is the isotropic law ``-mu F_n v / |v|``, exactly, and needs no tangent.  The kinetic force lies
on the ellipse with semi-axes ``mu_dir F_n`` (along t) and ``mu_lat F_n`` (along n); a stuck node stays stuck
while the force that holds it lies inside the **static** ellipse of the static coefficients (:func:`static_excess`).

Vectors here are ground-plane 2-vectors ``(x, y)`` (arrays of shape (2,)).

The fast step takes the law linearised about a velocity into a node's record (:func:`linearise_friction`, rows
``LIN_VX ..``), checks the linearisation against the law at the solved velocity (:func:`linearisation_off`), and
compiles the law on the line for a planar chain and in the plane for a spatial one (:func:`friction_by_dimension`).

The planar model's friction (:func:`sliding_friction`, :func:`smooth_sign`, :func:`static_friction_excess`,
:func:`slide_speed`, also importable from :mod:`wormsim.contact`) is this law's special case: isotropic, along x,
the tangent ``(1, 0)``.  Its kinetic force is :func:`kinetic_force` with the direction ``(1, 0)`` and ``phi = tanh(x'
/ v_eps)`` (smooth) or the direction of the slip mode and ``phi = 1`` (Coulomb), to the last bit; it is not
:func:`friction_force` of ``(x', 0)``, which takes the direction from the velocity (the planar reference integrator
lets a slide's ``x'`` overshoot zero by its tolerance, in the slip mode's direction still) and ``|x'|`` as
``sqrt(x'^2)`` (which underflows below 1.5e-154 m/s).  The static tests differ in scale: the planar
``|F| - mu0 F_n`` against the ellipse's ``|F| / mu0 - F_n``, each compared with the integrators' tolerance as it
is.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit
from numba.extending import overload

from wormsim.gravity import X, Y
from wormsim.jit import INTERNAL_KERNEL, LAW_OPTIONS, NO_FASTMATH_INTERNAL_KERNEL, PHASE, is_planar_type

if TYPE_CHECKING:
    from wormsim.dynamics import ChainConstants

COULOMB = 0
"""Friction law: Coulomb, set-valued at rest (sticking); ``ground.friction = "stickslip"``."""
SMOOTH = 1
"""Friction law: Coulomb regularised by ``tanh(|v| / v_eps)``; ``ground.friction = "smooth"``."""
FRICTION_LAWS = {"stickslip": COULOMB, "smooth": SMOOTH}
"""The friction law of each ``ground.friction`` value."""

SATURATION = 20.0
"""``|v| / v_eps`` from which the smooth law takes ``tanh`` as 1 (``tanh(20) = 1 - 8.5e-18``, 1 to the last bit)."""


@njit(**LAW_OPTIONS, inline="always")
def saturated_tanh(u: float) -> tuple[float, float]:
    """``tanh(u)`` and its derivative ``1 - tanh(u)^2``, without the call where ``tanh`` is 1 to double precision
    (``|u| >`` :data:`SATURATION`): the smooth law's regularisation, written once.

    Inlined (``inline="always"``), so that it takes the flags of the function that calls it: :func:`smooth_sign`'s
    (the laws') for the planar law, the fast kernel's for :func:`sliding` inlined there.
    """
    if u > SATURATION:
        return 1.0, 0.0
    if u < -SATURATION:
        return -1.0, 0.0
    th = math.tanh(u)
    return th, 1.0 - th * th


@njit(**LAW_OPTIONS)
def smooth_sign(u: float) -> tuple[float, float]:
    """The smooth friction law's sign ``tanh(u)`` (``u = x' / v_eps``) and its derivative ``1 - tanh(u)^2``
    (:func:`saturated_tanh`)."""
    return saturated_tanh(u)


@njit(**LAW_OPTIONS)
def body_tangent(prev_x: float, prev_y: float, next_x: float, next_y: float) -> tuple[float, float, bool]:
    """Unit ground-plane direction from ``(prev_x, prev_y)`` to ``(next_x, next_y)``; ``ok`` is False if they coincide.

    Returns
    -------
    tx, ty : float
    ok : bool
    """
    dx = next_x - prev_x
    dy = next_y - prev_y
    size = math.sqrt(dx * dx + dy * dy)
    if not size > 0.0:
        return 1.0, 0.0, False
    return dx / size, dy / size, True


@njit(**LAW_OPTIONS, inline="always")
def sliding(vx: float, vy: float, law: int, v_eps: float) -> tuple[float, float, float, float, float, float]:
    """What both the force and its damping take of a sliding velocity ``(vx, vy)``: ``(speed, ux, uy, phi, slope,
    g)``, the speed ``|v|``, the unit velocity (0 at rest), ``phi(|v|) = tanh(|v| / v_eps)`` (smooth; 1 from
    ``|v| / v_eps = 20`` on, where tanh is 1 to the last bit) or 1 (Coulomb), ``phi'`` and ``g = phi / |v|`` (at rest:
    ``phi'`` for the smooth law, ``|v|`` taken at least 1e-12 m/s for Coulomb's).  ``phi`` and ``phi'`` are
    :func:`saturated_tanh`'s, the planar law's regularisation.

    Inlined (``inline="always"``, with the caller's flags), as are :func:`kinetic_force` and
    :func:`damping_matrix`: the fast step takes force and damping at once (:func:`friction_linearised`).
    """
    speed = math.sqrt(vx * vx + vy * vy)
    ux, uy = (vx / speed, vy / speed) if speed > 0.0 else (0.0, 0.0)
    if law == SMOOTH:
        phi, dphi = saturated_tanh(speed / v_eps)
        slope = dphi / v_eps
        return speed, ux, uy, phi, slope, phi / speed if speed > 0.0 else slope
    return speed, ux, uy, 1.0, 0.0, 1.0 / max(speed, 1e-12)


@njit(**LAW_OPTIONS, inline="always")
def kinetic_force(
    ux: float,
    uy: float,
    phi: float,
    tx: float,
    ty: float,
    normal: float,
    mu_forward: float,
    mu_backward: float,
    mu_lateral: float,
) -> tuple[float, float]:
    """The law of :func:`friction_force` for the unit sliding direction ``(ux, uy)`` and ``phi`` (:func:`sliding`)."""
    if mu_forward == mu_backward and mu_forward == mu_lateral:
        # in this order, along x it is the planar law to the last bit: -mu F_n tanh(x'/v_eps) or -mu F_n sgn(x')
        return -mu_forward * normal * (phi * ux), -mu_forward * normal * (phi * uy)
    along = ux * tx + uy * ty
    across = -ux * ty + uy * tx  # u . n with n = z x t = (-ty, tx)
    mu_dir = mu_forward if along >= 0.0 else mu_backward
    f_along = -mu_dir * normal * (phi * along)
    f_across = -mu_lateral * normal * (phi * across)
    return f_along * tx - f_across * ty, f_along * ty + f_across * tx


@njit(**LAW_OPTIONS, inline="always")
def friction_force(
    vx: float,
    vy: float,
    tx: float,
    ty: float,
    normal: float,
    mu_forward: float,
    mu_backward: float,
    mu_lateral: float,
    law: int,
    v_eps: float,
) -> tuple[float, float]:
    """Kinetic friction ``F`` (N, ground-plane components) on a node sliding at ``(vx, vy)`` under the normal force
    ``normal``, with the body tangent ``(tx, ty)``; zero at rest (a stuck node's friction is a constraint force).

    Parameters
    ----------
    vx, vy : float
        Ground-plane velocity, m/s.
    tx, ty : float
        Unit body tangent at the node (ignored when the coefficients are equal).
    normal : float
        Normal ground force ``F_n >= 0``, N.
    mu_forward, mu_backward, mu_lateral : float
        Kinetic coefficients along +t, along -t and across.
    law : int
        :data:`wormsim.contact.COULOMB` or :data:`wormsim.contact.SMOOTH`.
    v_eps : float
        Velocity scale of the smooth law, m/s.
    """
    speed, ux, uy, phi, _, _ = sliding(vx, vy, law, v_eps)
    if speed == 0.0:
        return 0.0, 0.0
    return kinetic_force(ux, uy, phi, tx, ty, normal, mu_forward, mu_backward, mu_lateral)


@njit(**LAW_OPTIONS)
def sliding_friction(x_rate: float, normal: float, mu: float, law: int, v_eps: float, slide: int) -> float:
    """Kinetic friction along x on a sliding node of the planar model, N: ``-mu F_n sgn`` with ``sgn`` the slip mode
    ``slide`` (:data:`COULOMB`) or ``tanh(x' / v_eps)`` (:data:`SMOOTH`, :func:`smooth_sign`): :func:`kinetic_force`
    along x, isotropic.

    Parameters
    ----------
    x_rate : float
        The node's ``x'``, m/s (only the smooth law reads it).
    normal : float
        Normal ground force ``F_n >= 0``, N.
    mu : float
        Kinetic coefficient.
    law : int
        :data:`COULOMB` or :data:`SMOOTH`.
    v_eps : float
        Velocity scale of the smooth law, m/s.
    slide : int
        Slip mode, ``+1`` (forward) or ``-1`` (backward) (only Coulomb's law reads it).
    """
    if law == SMOOTH:
        phi, direction = smooth_sign(x_rate / v_eps)[0], 1.0
    else:
        phi, direction = 1.0, float(slide)
    return kinetic_force(direction, 0.0, phi, 1.0, 0.0, normal, mu, mu, mu)[0]


@njit(**LAW_OPTIONS)
def slide_speed(slide: int, x_rate: float) -> float:
    """A planar sliding node's speed in its slip mode's direction, ``slide x'``: its slide runs out where this
    reaches zero (then it sticks, under Coulomb friction)."""
    return slide * x_rate


@njit(**LAW_OPTIONS)
def static_friction_excess(friction: float, normal: float, mu0: float) -> float:
    """How far the force holding a stuck node of the planar model exceeds static friction, ``|F| - mu0 F_n`` (N): it
    slips above 0.  (:func:`static_excess` is the ground plane's, in another scale.)"""
    return abs(friction) - mu0 * normal


@njit(**LAW_OPTIONS)
def static_excess(
    fx: float,
    fy: float,
    tx: float,
    ty: float,
    normal: float,
    mu0_forward: float,
    mu0_backward: float,
    mu0_lateral: float,
) -> float:
    """How far the holding force ``(fx, fy)`` of a stuck node lies outside its static ellipse, in newtons.

    The ellipse has the semi-axes ``mu0_dir F_n`` along the tangent (``mu0_dir = mu0_forward`` where the holding
    force points backwards, i.e. it resists a forward slide, else ``mu0_backward``) and ``mu0_lateral F_n``
    across.  Returns ``|f|_ellipse - F_n``, where ``|f|_ellipse = sqrt((f_t / mu0_dir)^2 + (f_n / mu0_lat)^2)``:
    negative while the node holds, positive once it must slip; for isotropic coefficients ``|f| / mu0 - F_n``
    (the planar rule ``|F| <= mu0 F_n`` up to the factor ``mu0``).
    """
    if mu0_forward == mu0_backward and mu0_forward == mu0_lateral:
        return math.sqrt(fx * fx + fy * fy) / mu0_forward - normal
    f_along = fx * tx + fy * ty
    f_across = -fx * ty + fy * tx
    mu_dir = mu0_forward if f_along <= 0.0 else mu0_backward
    return math.sqrt((f_along / mu_dir) ** 2 + (f_across / mu0_lateral) ** 2) - normal


@njit(**LAW_OPTIONS)
def slip_direction(
    fx: float, fy: float, tx: float, ty: float, mu_forward: float, mu_backward: float, mu_lateral: float
) -> tuple[float, float]:
    """Direction a released node starts to slide in, under the force ``(fx, fy)`` that was needed to hold it.

    The principle: the friction force is continuous at the onset of slip.  The kinetic forces of all sliding
    directions ``u`` make up the ellipse ``-F_n M u`` (``M = diag(mu_dir, mu_lat)`` in the (t, n) frame); the one
    that opposes the demand ``f`` exactly, as the static force did at the threshold, has ``u`` along
    ``M^-1 f``.  Isotropic coefficients give ``f / |f|``.  Returns a unit 2-vector (``(0, 0)`` if ``f = 0``).
    """
    size = math.sqrt(fx * fx + fy * fy)
    if size == 0.0:
        return 0.0, 0.0
    if mu_forward == mu_backward and mu_forward == mu_lateral:
        return fx / size, fy / size
    f_along = fx * tx + fy * ty
    f_across = -fx * ty + fy * tx
    mu_dir = mu_forward if f_along >= 0.0 else mu_backward
    ua = f_along / mu_dir
    un = f_across / mu_lateral
    s = math.sqrt(ua * ua + un * un)
    ua /= s
    un /= s
    return ua * tx - un * ty, ua * ty + un * tx


@njit(**LAW_OPTIONS)
def friction_damping(
    vx: float,
    vy: float,
    tx: float,
    ty: float,
    normal: float,
    mu_forward: float,
    mu_backward: float,
    mu_lateral: float,
    law: int,
    v_eps: float,
) -> tuple[float, float, float]:
    """The damping ``D`` (N s/m, symmetric, positive semi-definite) of friction linearised about ``v``:
    ``F(v + dv) ~ F(v) - D dv``, for an implicit step.  Returns ``(D_xx, D_xy, D_yy)``.

    With ``u = v / |v|``, ``phi(s) = tanh(s / v_eps)`` (smooth) or 1 (Coulomb), ``g = phi(|v|) / |v|`` and
    ``M = mu_dir t t^T + mu_lat n n^T``, the Jacobian is ``-dF/dv = F_n [g M + (phi' - g) M u u^T]``: stiff
    across the motion (``g``), ``phi'`` along it.  It is not symmetric where the coefficients differ; ``D`` is
    its symmetric part with a negative eigenvalue set to zero, exact for isotropic friction (then Newton steps on
    it converge quadratically, otherwise linearly).  At rest (smooth law) ``D = F_n M / v_eps``; a Coulomb node
    at rest has no linearisation (it sticks), and ``|v|`` is taken at least 1e-12 m/s there.
    """
    speed, ux, uy, _, slope, g = sliding(vx, vy, law, v_eps)
    ua, un = rest_direction(speed, ux, uy, tx, ty, law)
    return damping_matrix(ua, un, g, slope, tx, ty, normal, mu_forward, mu_backward, mu_lateral)


@njit(**LAW_OPTIONS, inline="always")
def rest_direction(speed: float, ux: float, uy: float, tx: float, ty: float, law: int) -> tuple[float, float]:
    """The sliding direction in the body's frame, ``(u . t, u . n)``; at rest ``(1, 0)`` under the smooth law (its
    damping is then ``F_n M / v_eps`` in every direction) and ``(0, 0)`` under Coulomb's."""
    if speed > 0.0:
        return ux * tx + uy * ty, -ux * ty + uy * tx
    return (1.0, 0.0) if law == SMOOTH else (0.0, 0.0)


@njit(**LAW_OPTIONS, inline="always")
def damping_matrix(
    ua: float,
    un: float,
    g: float,
    slope: float,
    tx: float,
    ty: float,
    normal: float,
    mu_forward: float,
    mu_backward: float,
    mu_lateral: float,
) -> tuple[float, float, float]:
    """The damping of :func:`friction_damping` for the sliding direction ``(ua, un)`` in the body's frame
    (:func:`rest_direction`) and ``g``, ``phi'`` (:func:`sliding`)."""
    md = mu_forward if ua >= 0.0 else mu_backward
    ml = mu_lateral
    # in the (t, n) frame
    # g M + (phi' - g) M u u^T with 1 - ua^2 = un^2 written out: no cancellation where g is large (slow slides)
    s_tt = normal * md * (g * un * un + slope * ua * ua)
    s_nn = normal * ml * (g * ua * ua + slope * un * un)
    s_tn = normal * (slope - g) * ua * un * 0.5 * (md + ml)
    if s_tt * s_nn < s_tn * s_tn:  # indefinite: keep the positive eigenvalue's part
        half = 0.5 * (s_tt + s_nn)
        lam = half + math.sqrt(0.25 * (s_tt - s_nn) ** 2 + s_tn * s_tn)
        ex, ey = (s_tn, lam - s_tt) if abs(lam - s_tt) >= abs(lam - s_nn) else (lam - s_nn, s_tn)
        size2 = ex * ex + ey * ey
        s_tt, s_tn, s_nn = lam * ex * ex / size2, lam * ex * ey / size2, lam * ey * ey / size2
    # back to (x, y): D = R S R^T with R = [t n], n = (-ty, tx)
    d_xx = s_tt * tx * tx - 2.0 * s_tn * tx * ty + s_nn * ty * ty
    d_xy = s_tt * tx * ty + s_tn * (tx * tx - ty * ty) - s_nn * tx * ty
    d_yy = s_tt * ty * ty + 2.0 * s_tn * tx * ty + s_nn * tx * tx
    return d_xx, d_xy, d_yy


@njit(**LAW_OPTIONS, inline="always")
def line_friction(
    vx: float, tx: float, normal: float, mu_forward: float, mu_backward: float, law: int, v_eps: float
) -> tuple[float, float]:
    """The law on a line (the planar chain's x axis) linearised for an implicit step: the force on a node sliding at
    ``vx`` with the body's tangent ``tx`` (+1 or -1) and its damping, ``(f, d)`` with ``f(vx + dv) ~ f - d dv``.

    :func:`friction_linearised` with ``vy = ty = 0``: ``f = -mu F_n phi(|vx|) sgn(vx)`` (``mu`` the forward
    coefficient where the node slides along the tangent, else the backward one; ``phi`` :func:`saturated_tanh` of
    ``|vx| / v_eps`` under the smooth law, 1 under Coulomb's) and ``d = mu F_n phi'`` (0 under Coulomb's; at rest
    under the smooth law ``F_n mu_forward / v_eps``).  Inlined, with the fast step's flags.
    """
    speed = abs(vx)
    if law == SMOOTH:
        phi, slope = saturated_tanh(speed / v_eps)
        slope /= v_eps
    else:
        phi, slope = 1.0, 0.0
    mu = mu_forward if vx * tx >= 0.0 else mu_backward
    if speed == 0.0:
        return 0.0, normal * mu_forward * slope
    return -normal * mu * phi * (1.0 if vx > 0.0 else -1.0), normal * mu * slope


@njit(**LAW_OPTIONS, inline="always")
def friction_linearised(
    vx: float,
    vy: float,
    tx: float,
    ty: float,
    normal: float,
    mu_forward: float,
    mu_backward: float,
    mu_lateral: float,
    law: int,
    v_eps: float,
) -> tuple[float, float, float, float, float]:
    """:func:`friction_force` and :func:`friction_damping` at once, ``(fx, fy, D_xx, D_xy, D_yy)``, from one
    :func:`sliding` (the fast step's linearisation)."""
    speed, ux, uy, phi, slope, g = sliding(vx, vy, law, v_eps)
    fx, fy = (
        (0.0, 0.0) if speed == 0.0 else kinetic_force(ux, uy, phi, tx, ty, normal, mu_forward, mu_backward, mu_lateral)
    )
    ua, un = rest_direction(speed, ux, uy, tx, ty, law)
    dxx, dxy, dyy = damping_matrix(ua, un, g, slope, tx, ty, normal, mu_forward, mu_backward, mu_lateral)
    return fx, fy, dxx, dxy, dyy


# The law linearised into a node's record: the fast step's (:mod:`wormsim.solvers.fast_step`), compiled with its
# options and inlined into it.

LIN_VX, LIN_VY, LIN_FX, LIN_FY, LIN_DXX, LIN_DXY, LIN_DYY, LIN_START_X, LIN_START_Y, LIN_ROWS = range(10)
"""Rows of ``ws.lin``: the point ``v_lin`` the friction is linearised about, its force there, its damping
``D`` (symmetric), and the point at the step's start."""
NEWTON_TOL = 0.1
"""Error of the linearised tanh(x'/v_eps) law (relative to mu F_n) that triggers a Newton step.  Against 0.01 it
moves the mean speed by at most 1.2e-5 m/s on the reference worm and 6 random gaits (smooth friction, at 4e-3 and
1e-3 s; 1e-4 of the reference worm's speed), under 2 % of the step's own error at 4e-3, and takes about 10 % off
the smooth run (1.17 instead of 1.30 solves per step on the reference worm)."""


@njit(**INTERNAL_KERNEL, inline="always")
def is_planar(const: ChainConstants) -> bool:
    """Whether ``const`` is a planar chain's (gravity in x and z): a constant of each compiled step, as
    :func:`~wormsim.solvers.fast_step.bends`."""
    return len(const.gravity) == 2


@njit(**PHASE)
def linearise_friction(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: ChainConstants
) -> None:
    """Node ``p``'s friction linearised about ``(vx, vy)`` into ``lin[:, p]`` (``ws.lin``; the workspace's
    arrays are passed one by one to the functions called per node, and these are inlined).

    Parameters
    ----------
    lin : ndarray, shape (9, N)
    tangent : ndarray, shape (2, N)
    normal : ndarray, shape (N,)
    """
    linearise_friction_with_law(lin, tangent, normal, p, vx, vy, const, const.law)


def line_friction_into(
    lin: np.ndarray,
    tangent: np.ndarray,
    normal: np.ndarray,
    p: int,
    vx: float,
    vy: float,
    const: ChainConstants,
    law: int,
) -> None:
    """:func:`linearise_friction` of a planar chain by the friction law ``law`` (:data:`~wormsim.contact.COULOMB`
    or ``SMOOTH``): the law on the line (``vy`` unused)."""
    fx, dxx = line_friction(vx, tangent[X, p], normal[p], const.mu_forward, const.mu_backward, law, const.v_eps)
    lin[LIN_VX, p] = vx
    lin[LIN_FX, p] = fx
    lin[LIN_DXX, p] = dxx


def plane_friction_into(
    lin: np.ndarray,
    tangent: np.ndarray,
    normal: np.ndarray,
    p: int,
    vx: float,
    vy: float,
    const: ChainConstants,
    law: int,
) -> None:
    """:func:`linearise_friction` of a spatial chain by the friction law ``law``: the anisotropic law in the ground
    plane."""
    fx, fy, dxx, dxy, dyy = friction_linearised(
        vx,
        vy,
        tangent[X, p],
        tangent[Y, p],
        normal[p],
        const.mu_forward,
        const.mu_backward,
        const.mu_lateral,
        law,
        const.v_eps,
    )
    lin[LIN_VX, p] = vx
    lin[LIN_VY, p] = vy
    lin[LIN_FX, p] = fx
    lin[LIN_FY, p] = fy
    lin[LIN_DXX, p] = dxx
    lin[LIN_DXY, p] = dxy
    lin[LIN_DYY, p] = dyy


def friction_by_dimension(options: dict[str, Any]) -> Callable[..., None]:
    """:func:`line_friction_into` for a planar chain and :func:`plane_friction_into` for a spatial one, compiled
    with ``options`` each; compiled, the call compiles only the law of its chain's dimension (the other, typed
    for nothing, would lengthen the first run's compile)."""
    on_line = njit(**options)(line_friction_into)
    in_plane = njit(**options)(plane_friction_into)

    def friction_into(
        lin: np.ndarray,
        tangent: np.ndarray,
        normal: np.ndarray,
        p: int,
        vx: float,
        vy: float,
        const: ChainConstants,
        law: int,
    ) -> None:
        """:func:`linearise_friction` by the friction law ``law`` (:data:`~wormsim.contact.COULOMB` or
        ``SMOOTH``)."""
        law_into = line_friction_into if len(const.gravity) == 2 else plane_friction_into
        law_into(lin, tangent, normal, p, vx, vy, const, law)

    @overload(friction_into, inline="always")
    def _compiled(lin, tangent, normal, p, vx, vy, const, law):  # noqa: ANN001, ANN202 - numba's types
        law_into = on_line if is_planar_type(const) else in_plane
        return lambda lin, tangent, normal, p, vx, vy, const, law: law_into(lin, tangent, normal, p, vx, vy, const, law)

    return friction_into


linearise_friction_with_law = friction_by_dimension(PHASE)


@njit(**INTERNAL_KERNEL)
def relinearise_friction(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: ChainConstants
) -> None:
    """:func:`linearise_friction` as a call of its own, for the mode rules' rarer cases (a landing, a Newton step, a
    release): inlined at each of them, the law's code made the step's compile 60 % longer."""
    linearise_friction(lin, tangent, normal, p, vx, vy, const)


linearise_friction_exactly = friction_by_dimension({**PHASE, "fastmath": False})
""":func:`linearise_friction_with_law` compiled without fastmath, for :func:`linearise_smooth_friction`."""


@njit(**NO_FASTMATH_INTERNAL_KERNEL)
def linearise_smooth_friction(
    lin: np.ndarray, velocity: np.ndarray, tangent: np.ndarray, normal: np.ndarray, const: ChainConstants
) -> None:
    """Every node's smooth friction linearised about its ground-plane velocity, into ``lin[:7]`` (as
    :func:`linearise_friction`), in two passes: all nodes by the saturated law, then the nodes slower than the
    saturation (``|v| < SATURATION v_eps``) again by the full one.

    Saturated (``tanh(|v| / v_eps) = 1`` to the last bit), the smooth law is Coulomb's: the same force, ``phi' = 0``
    and ``g = 1 / |v|``.  Without tanh and the law's branches the first pass vectorises (the nodes mostly slide
    fast, and the two passes cost less than half of a pass node by node).  Coulomb's ``g``
    takes ``|v|`` at least 1e-12 m/s, hence the second pass from at least that speed.  Compiled on its own, without
    fastmath (:data:`~wormsim.jit.NO_FASTMATH_INTERNAL_KERNEL`).

    Parameters
    ----------
    lin : ndarray, shape (9, N)
    velocity : ndarray, shape (3, N)
    tangent : ndarray, shape (2, N)
    normal : ndarray, shape (N,)
    """
    for p in range(normal.shape[0]):
        linearise_friction_exactly(lin, tangent, normal, p, velocity[X, p], velocity[Y, p], const, COULOMB)
    slow = max(SATURATION * const.v_eps, 1e-12)
    for p in range(normal.shape[0]):
        vx, vy = velocity[X, p], velocity[Y, p]
        if vx * vx + vy * vy < slow * slow:
            linearise_friction_exactly(lin, tangent, normal, p, vx, vy, const, SMOOTH)


@njit(**PHASE)
def linearisation_off(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: ChainConstants
) -> bool:
    """Whether the friction the step applied to node ``p`` (linearised in ``lin[:, p]``) is off the law at its new
    velocity ``(vx, vy)`` by more than :data:`NEWTON_TOL` of ``mu F_n`` (``mu`` the largest
    coefficient; arrays as :func:`linearise_friction` takes them).  Compared squared: no square root and no division
    per node."""
    if is_planar(const):
        f, _ = line_friction(vx, tangent[X, p], normal[p], const.mu_forward, const.mu_backward, const.law, const.v_eps)
        scale = max(const.mu_forward, const.mu_backward) * normal[p]
        off = f - (lin[LIN_FX, p] - lin[LIN_DXX, p] * (vx - lin[LIN_VX, p]))
        return scale > 0.0 and abs(off) > NEWTON_TOL * scale
    ex = vx - lin[LIN_VX, p]
    ey = vy - lin[LIN_VY, p]
    applied_x = lin[LIN_FX, p] - lin[LIN_DXX, p] * ex - lin[LIN_DXY, p] * ey
    applied_y = lin[LIN_FY, p] - lin[LIN_DXY, p] * ex - lin[LIN_DYY, p] * ey
    fx, fy = friction_force(
        vx,
        vy,
        tangent[X, p],
        tangent[Y, p],
        normal[p],
        const.mu_forward,
        const.mu_backward,
        const.mu_lateral,
        const.law,
        const.v_eps,
    )
    scale = max(const.mu_forward, const.mu_backward, const.mu_lateral) * normal[p]
    bound = NEWTON_TOL * scale
    return scale > 0.0 and (fx - applied_x) ** 2 + (fy - applied_y) ** 2 > bound * bound
