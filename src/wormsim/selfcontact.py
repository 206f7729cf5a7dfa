"""Self-contact of a body with thickness: the rods as capsules of radius ``r`` that may not pass through each
other.

Rod ``a`` is the segment ``P_a + s (P_{a+1} - P_a)``, ``s in [0, 1]``; its capsule is every point within ``r`` of
it.  Two rods that share no node (``|a - b| >= 2``) touch where the distance ``d`` between their closest points
(:func:`segment_closest_points`) is below ``2 r``; the gap ``g = d - 2 r`` then takes the ground's Kelvin-Voigt
law (:func:`wormsim.contact.kelvin_voigt`, :func:`~wormsim.contact.touches`: the same law, written once), a
force ``F = -k g - b g'`` along the line between the closest points, ``n = (X_a - X_b) / d``, pushing the two
apart while ``F > 0``.  Each rod's share goes to its two nodes in the proportions of its closest point,
``(1 - s, s)``, so the pair's forces sum to zero and, being along one line, have no moment: momentum and angular
momentum are kept.  With ``b = 0`` the forces are ``-dV/dP`` of ``V = k/2 sum g^2`` over the touching pairs (at
fixed ``s, t``, which is exact: the closest points are stationary in them).

Candidate pairs come from a sweep along x or y, whichever the body spans more (:func:`sweep_axis`,
:func:`sweep_pairs`): rods sorted by their lowest coordinate along it, each paired only with the rods whose ranges
along it, widened by ``2 r``, overlap its own, and whose ranges along the other two axes do too; against all
``(N - 2)(N - 3) / 2`` pairs.  The fast integrators keep the order and the axis from step to step and re-sort the
order by insertion (:func:`sort_along`), so a step costs O(N + K) for K candidates and allocates nothing
(:func:`add_self_contact`); the reference integrator sorts afresh (O(N log N + K)).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from wormsim.contact import kelvin_voigt, touches
from wormsim.jit import LAW_OPTIONS, PHASE
from wormsim.kinematics import node_axes

if TYPE_CHECKING:
    from wormsim.dynamics import ChainConstants
    from wormsim.solvers.fast_step import Workspace

PARALLEL = 1e-12
"""Relative size of ``|d1 x d2|^2`` below which two rods count as parallel: their stationary point is not tried."""


@njit(**LAW_OPTIONS)
def _clamp(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(**LAW_OPTIONS)
def _distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray, s: float, t: float) -> float:
    squared = 0.0
    for k in range(3):
        gap = p0[k] + s * (p1[k] - p0[k]) - q0[k] - t * (q1[k] - q0[k])
        squared += gap * gap
    return math.sqrt(squared)


@njit(**LAW_OPTIONS)
def segment_closest_points(
    p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
) -> tuple[float, float, float]:
    """The parameters ``s, t`` (in [0, 1]) of the closest points of the segments ``p0 p1`` and ``q0 q1`` (shape
    (3,) each, of positive lengths) and their distance.

    ``|p(s) - q(t)|^2`` is convex on the unit square, so its minimum is the stationary point where that lies
    inside the square (the segments not parallel), else on an edge: one parameter at 0 or 1 and the other the
    nearest for it.  All five candidates are compared (exact to rounding, parallel and nearly parallel segments
    included, where the stationary point is ill-conditioned).
    """
    a = b = c = e = f = 0.0
    for k in range(3):
        d1 = p1[k] - p0[k]
        d2 = q1[k] - q0[k]
        r = p0[k] - q0[k]
        a += d1 * d1
        b += d1 * d2
        c += d1 * r
        e += d2 * d2
        f += d2 * r
    best_s, best_t = 0.0, _clamp(f / e)
    best = _distance(p0, p1, q0, q1, best_s, best_t)
    for s, t in ((1.0, _clamp((b + f) / e)), (_clamp(-c / a), 0.0), (_clamp((b - c) / a), 1.0)):
        d = _distance(p0, p1, q0, q1, s, t)
        if d < best:
            best, best_s, best_t = d, s, t
    denominator = a * e - b * b
    if denominator > PARALLEL * a * e:
        s = (b * f - c * e) / denominator
        t = (a * f - b * c) / denominator
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            d = _distance(p0, p1, q0, q1, s, t)
            if d < best:
                best, best_s, best_t = d, s, t
    return best_s, best_t, best


class ContactSums(NamedTuple):
    """What one evaluation of the self-contact (:func:`add_self_contact`) yields besides its forces."""

    energy: float
    """Elastic energy of the touching pairs, ``k/2 sum g^2``, J."""
    damper_power: float
    """Power of their dampers at the state, ``-b sum g'^2``, W."""
    closest: float
    """Smallest distance between the candidate rods, m (inf without candidates)."""
    touching: int
    """How many pairs touch (their records in ``touching``'s first columns, :func:`add_self_contact`)."""


TOUCH_ROWS = 8
"""Rows of a touching pair's record (:func:`add_self_contact`, :func:`correct_self_contact`): its closest points'
``s, t``, its weight ``w``, its push ``F``, the normal (3 rows), and its column in ``pairs``."""
S_ROW, T_ROW, WEIGHT_ROW, PUSH_ROW, NORMAL_ROW, PAIR_ROW = 0, 1, 2, 3, 4, 7


@njit(**LAW_OPTIONS)
def rod_bounds(pos: np.ndarray, bounds: np.ndarray) -> None:
    """Each rod's bounding box: lowest x, y, z into ``bounds[0:3]``, highest into ``bounds[3:6]`` (shape (6, N-1)
    of ``pos`` (3, N))."""
    for a in range(pos.shape[1] - 1):
        for k in range(3):
            lo, hi = pos[k, a], pos[k, a + 1]
            if hi < lo:
                lo, hi = hi, lo
            bounds[k, a] = lo
            bounds[3 + k, a] = hi


SWITCH_SPREAD = 1.25
"""The sweep changes its axis (x or y) when the rods' spread along the other is this many times its own: the
hysteresis spares a body near 45 degrees a re-sort from scratch at every step."""


@njit(**LAW_OPTIONS)
def sweep_axis(bounds: np.ndarray, current: int) -> int:
    """The axis to sweep along, 0 (x) or 1 (y): ``current`` unless the spread of the rods' lowest coordinates
    along the other axis is :data:`SWITCH_SPREAD` times its own (``current`` -1: the larger spread).  Along the
    body's longer ground-plane extent few rods overlap, so the sweep stays O(N + K) at any heading."""
    lo_x = lo_y = math.inf
    hi_x = hi_y = -math.inf
    for a in range(bounds.shape[1]):
        lo_x, hi_x = min(lo_x, bounds[0, a]), max(hi_x, bounds[0, a])
        lo_y, hi_y = min(lo_y, bounds[1, a]), max(hi_y, bounds[1, a])
    spread_x, spread_y = hi_x - lo_x, hi_y - lo_y
    if current == 0:
        return 1 if spread_y > SWITCH_SPREAD * spread_x else 0
    if current == 1:
        return 0 if spread_x > SWITCH_SPREAD * spread_y else 1
    return 0 if spread_x >= spread_y else 1


@njit(**LAW_OPTIONS)
def sort_along(bounds: np.ndarray, axis: int, order: np.ndarray) -> None:
    """``order`` (a permutation of the rods, shape (N-1,)) sorted in place by the rods' lowest coordinate along
    ``axis``, by insertion: O(N) when it is nearly sorted already, as the order of the step before is (rods move
    little per step)."""
    for i in range(1, order.shape[0]):
        rod = order[i]
        key = bounds[axis, rod]
        m = i - 1
        while m >= 0 and bounds[axis, order[m]] > key:
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = rod


@njit(**LAW_OPTIONS)
def sweep_pairs(bounds: np.ndarray, order: np.ndarray, axis: int, reach: float, pairs: np.ndarray) -> int:
    """The pairs of rods that share no node and whose bounding boxes, widened by ``reach``, overlap, into
    ``pairs`` (shape (2, P), P at least ``(N-2)(N-3)/2``; each ``a < b``): a sweep along ``axis`` over ``order``,
    sorted by the rods' lowest coordinate along it (:func:`sort_along`); returns their number K.  O(N + K)."""
    n_rods = order.shape[0]
    count = 0
    for i in range(n_rods):
        a = order[i]
        for m in range(i + 1, n_rods):
            b = order[m]
            if bounds[axis, b] > bounds[3 + axis, a] + reach:
                break  # sorted by their lowest coordinate: no later rod reaches back either
            if abs(a - b) < 2:
                continue
            apart = False
            for k in range(3):
                if bounds[k, b] > bounds[3 + k, a] + reach or bounds[k, a] > bounds[3 + k, b] + reach:
                    apart = True
            if apart:
                continue
            pairs[0, count], pairs[1, count] = min(a, b), max(a, b)
            count += 1
    return count


@njit(**LAW_OPTIONS)
def add_self_contact(
    pos: np.ndarray,
    vel: np.ndarray,
    inv_mass: np.ndarray,
    radius: float,
    stiffness: float,
    damping: float,
    implicit_c: float,
    bounds: np.ndarray,
    order: np.ndarray,
    axis: np.ndarray,
    pairs: np.ndarray,
    touching: np.ndarray,
    force: np.ndarray,
) -> ContactSums:
    """The capsules' contact forces at ``pos, vel`` (shape (3, N)) added into ``force`` (3, N); allocates
    nothing: ``bounds`` (6, N-1), ``order`` (N-1,) int, ``axis`` (1,) int and ``pairs`` (2, P) int are the broad
    phase's (:func:`sweep_pairs`; ``order`` a permutation of the rods and ``axis`` the sweep's, kept from call to
    call: -1 at first); each touching pair's record goes into a column of ``touching`` (:data:`TOUCH_ROWS`, P), for
    :func:`correct_self_contact`.

    Each touching pair pushes with ``F = (-k g - b g') / (1 + c (b + c k) w)``, ``w = sum_i w_i^2 / m_i`` over its
    four nodes (``inv_mass`` (N,), the weights ``1 - s, s, 1 - t, t``): with ``implicit_c = 0`` (the reference
    integrator) the Kelvin-Voigt law itself.  The fast integrators pass the step's ``c`` (``q+ = qh + c v+``) and
    the state the step lands on without forces, ``qh + c vh`` and ``vh``: the force is then the pair's linearly
    implicit one, ``F = -k g(q+) - b g'(v+)`` with ``g'(v+) = g'(vh) + c w F``, exact for a pair on its own and
    stable at any step (the rods and the other forces, which the node also feels, are left out of ``w``).  A pair
    touches while ``g < 0`` and ``F > 0`` (:func:`~wormsim.contact.touches`); one at zero distance (the rods
    through each other, which a radius > 0 prevents) is skipped: its direction is undefined.
    """
    rod_bounds(pos, bounds)
    axis[0] = sweep_axis(bounds, axis[0])
    sort_along(bounds, axis[0], order)
    count = sweep_pairs(bounds, order, axis[0], 2.0 * radius, pairs)
    energy = 0.0
    power = 0.0
    closest = math.inf
    count_touching = 0
    implicit = implicit_c * (damping + implicit_c * stiffness)
    for m in range(count):
        a, b = pairs[0, m], pairs[1, m]
        s, t, distance = segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])
        closest = min(closest, distance)
        gap = distance - 2.0 * radius
        if gap >= 0.0 or distance == 0.0:
            continue
        record = touching[:, count_touching]  # filled here, kept only if the pair touches
        gap_rate = 0.0
        for k in range(3):
            x_a = pos[k, a] + s * (pos[k, a + 1] - pos[k, a])
            x_b = pos[k, b] + t * (pos[k, b + 1] - pos[k, b])
            v_a = (1.0 - s) * vel[k, a] + s * vel[k, a + 1]
            v_b = (1.0 - t) * vel[k, b] + t * vel[k, b + 1]
            record[NORMAL_ROW + k] = (x_a - x_b) / distance
            gap_rate += record[NORMAL_ROW + k] * (v_a - v_b)
        weight = (1.0 - s) ** 2 * inv_mass[a] + s * s * inv_mass[a + 1]
        weight += (1.0 - t) ** 2 * inv_mass[b] + t * t * inv_mass[b + 1]
        push = kelvin_voigt(gap, gap_rate, stiffness, damping) / (1.0 + implicit * weight)
        if not touches(gap, push):
            continue
        energy += 0.5 * stiffness * gap * gap
        power -= damping * gap_rate * gap_rate
        record[S_ROW], record[T_ROW], record[WEIGHT_ROW], record[PUSH_ROW], record[PAIR_ROW] = s, t, weight, push, m
        _push_pair(force, a, b, s, t, push, record)
        count_touching += 1
    return ContactSums(energy, power, closest, count_touching)


@njit(**LAW_OPTIONS)
def _push_pair(force: np.ndarray, a: int, b: int, s: float, t: float, push: float, record: np.ndarray) -> None:
    """A push ``push`` along the record's normal, shared by rod ``a``'s nodes as ``1 - s, s`` and (against it) rod
    ``b``'s as ``1 - t, t``, added into ``force`` (3, N)."""
    for k in range(3):
        f = push * record[NORMAL_ROW + k]
        force[k, a] += (1.0 - s) * f
        force[k, a + 1] += s * f
        force[k, b] -= (1.0 - t) * f
        force[k, b + 1] -= t * f


@njit(**LAW_OPTIONS)
def correct_self_contact(
    pos: np.ndarray,
    vel: np.ndarray,
    radius: float,
    stiffness: float,
    damping: float,
    implicit_c: float,
    pairs: np.ndarray,
    touching: np.ndarray,
    count: int,
    force: np.ndarray,
) -> float:
    """One correction of the touching pairs' pushes (records from :func:`add_self_contact`) at the state the step
    reached, ``pos, vel`` (3, N): each push moves by its residual against the Kelvin-Voigt law there, ``F +=
    (-k g - b g' - F) / (1 + c (b + c k) w)``, with the gap and its rate along the pair's normal at its closest
    points (both linear in the state, as the step's other laws are), and never below zero (a pair that lets go);
    the change goes into ``force`` (3, N).  The step's solve and this correction repeated converge to the contact
    taken implicitly with everything else (each correction a Newton step whose slope counts the pair's own
    inertia only, so it undershoots and never overshoots on a pair alone); returns the largest change relative to
    the largest push (0 without pairs)."""
    implicit = implicit_c * (damping + implicit_c * stiffness)
    largest_change = 0.0
    largest_push = 0.0
    for m in range(count):
        record = touching[:, m]
        column = int(record[PAIR_ROW])
        a, b = pairs[0, column], pairs[1, column]
        s, t = record[S_ROW], record[T_ROW]
        gap = -2.0 * radius
        gap_rate = 0.0
        for k in range(3):
            n_k = record[NORMAL_ROW + k]
            gap += n_k * (pos[k, a] + s * (pos[k, a + 1] - pos[k, a]) - pos[k, b] - t * (pos[k, b + 1] - pos[k, b]))
            gap_rate += n_k * ((1.0 - s) * vel[k, a] + s * vel[k, a + 1] - (1.0 - t) * vel[k, b] - t * vel[k, b + 1])
        push = record[PUSH_ROW]
        new = push + (kelvin_voigt(gap, gap_rate, stiffness, damping) - push) / (1.0 + implicit * record[WEIGHT_ROW])
        new = max(new, 0.0)
        record[PUSH_ROW] = new
        _push_pair(force, a, b, s, t, new - push, record)
        largest_change = max(largest_change, abs(new - push))
        largest_push = max(largest_push, new, push)
    return largest_change / largest_push if largest_push > 0.0 else 0.0


@njit(cache=True)
def sorted_rods(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rods' bounding boxes (6, N-1), the sweep's axis (1,) int (:func:`sweep_axis`, afresh) and the rods'
    order along it (N-1,) int, freshly made."""
    bounds = np.empty((6, pos.shape[1] - 1))
    rod_bounds(pos, bounds)
    axis = np.full(1, sweep_axis(bounds, -1))
    return bounds, axis, np.argsort(bounds[axis[0]])


@njit(**LAW_OPTIONS)
def pair_capacity(n: int) -> int:
    """How many candidate pairs a chain of ``n`` nodes can have at most: ``(N-2)(N-3)/2``, at least 1."""
    return max((n - 2) * (n - 3) // 2, 1)


SWEEP_ORDER, SWEEP_PAIRS, SWEEP_AXIS, SWEEP_ROWS = 0, 1, 3, 4
"""Rows of :func:`sweep_block`: the rods in their order along the sweep's axis, the candidate pairs (two rows),
the sweep's axis (first cell)."""


def sweep_block(n: int, self_contact: bool) -> np.ndarray:
    """The fast workspaces' broad-phase block for ``n`` nodes (:func:`add_self_contact`'s ``order``, ``pairs``,
    ``axis``): row ``SWEEP_ORDER`` the rods in order (the identity at first), rows ``SWEEP_PAIRS`` and the next the
    pairs, row ``SWEEP_AXIS``'s first cell the sweep's axis (-1: none yet); (4, max(N-1, P)) int, or (4, 1)
    without self-contact."""
    rods = n - 1 if self_contact else 1
    block = np.zeros((SWEEP_ROWS, max(rods, pair_capacity(n)) if self_contact else 1), dtype=np.int64)
    block[SWEEP_ORDER, :rods] = np.arange(rods)
    block[SWEEP_AXIS, 0] = -1
    return block


def touch_block(n: int, self_contact: bool) -> np.ndarray:
    """The fast workspaces' block of touching pairs' records for ``n`` nodes (:data:`TOUCH_ROWS`, P), or
    (:data:`TOUCH_ROWS`, 1) without self-contact."""
    return np.zeros((TOUCH_ROWS, pair_capacity(n) if self_contact else 1))


@njit(cache=True)
def candidate_pairs(pos: np.ndarray, reach: float) -> np.ndarray:
    """Pairs of rods ``(a, b)``, ``b >= a + 2``, whose bounding boxes widened by ``reach`` (``2 r``) overlap
    (:func:`sweep_pairs` on ``pos`` (3, N)); shape (K, 2), int64, each pair with ``a < b``."""
    bounds, axis, order = sorted_rods(pos)
    n = pos.shape[1]
    pairs = np.empty((2, pair_capacity(n)), dtype=np.int64)
    count = sweep_pairs(bounds, order, axis[0], reach, pairs)
    return pairs[:, :count].T.copy()


@njit(cache=True)
def self_contact_forces(
    pos: np.ndarray, vel: np.ndarray, radius: float, stiffness: float, damping: float, force: np.ndarray
) -> ContactSums:
    """The Kelvin-Voigt self-contact at ``pos, vel`` (shape (3, N)) added into ``force`` (3, N), as the reference
    integrator takes it (:func:`add_self_contact` with ``implicit_c = 0``, scratch made here)."""
    bounds, axis, order = sorted_rods(pos)
    n = pos.shape[1]
    pairs = np.empty((2, pair_capacity(n)), dtype=np.int64)
    touching = np.empty((TOUCH_ROWS, pair_capacity(n)))
    return add_self_contact(
        pos, vel, np.zeros(n), radius, stiffness, damping, 0.0, bounds, order, axis, pairs, touching, force
    )


@njit(cache=True)
def smallest_distance(positions: np.ndarray) -> tuple[float, int]:
    """The smallest distance between two rods that share no node over a series of states ``positions`` (shape
    (T, 3, N)), all pairs at every state, and the index of the state where it is (m; inf and -1 below 4 nodes):
    how thick the modules could be before they touched (``2 r`` at most), or whether capsules of radius ``r``
    touched (below ``2 r``)."""
    best, where = math.inf, -1
    n = positions.shape[2]
    for k in range(positions.shape[0]):
        pos = positions[k]
        for a in range(n - 1):
            for b in range(a + 2, n - 1):
                d = segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])[2]
                if d < best:
                    best, where = d, k
    return best, where


# The self-contact in the fast step (:mod:`wormsim.solvers.fast_step`): its functions take the step's workspace
# (:class:`~wormsim.solvers.fast_step.Workspace`) by its fields, compiled with the step's options and inlined
# into it.

WITH_SELF_CONTACT = (True,)
"""The ``self_contact`` field of a record whose code compiles the self-contact (the fast step's workspace with the
self-contact's blocks, the planar model's constants of a body with a contact radius); ``()`` compiles none of it."""
CONTACT_TOL = 1e-2
"""Largest change of a touching pair's push, relative to the largest push, at which the corrections of the
self-contact (:func:`correct_contact`) stop: the contact is then implicit with the rest of the step."""

CONTACT_POS, CONTACT_FORCE, CONTACT_BOUNDS, CONTACT_CHANGE, CONTACT_ROWS = 0, 3, 6, 12, 15
"""First rows of ``ws.contact``'s blocks: the positions the self-contact is taken at (3 rows), its forces (3),
the rods' bounding boxes (6), a correction's change of its forces (3)."""


@njit(**PHASE)
def contact_positions(ws: Workspace, c: float, vel: np.ndarray, cleared: int) -> None:
    """The positions the self-contact is taken at, ``Ph + c vel`` (``vel``: ``vh``, the landing without forces,
    or ``v+``, the solved state), into ``ws.contact``'s rows from ``CONTACT_POS``; its three rows from ``cleared``
    zeroed."""
    for d in node_axes(ws):
        for p in range(ws.pos.shape[1]):
            ws.contact[CONTACT_POS + d, p] = ws.pos_h[d, p] + c * vel[d, p]
            ws.contact[cleared + d, p] = 0.0


@njit(**PHASE)
def self_contact(ws: Workspace, inv_mass: np.ndarray, const: ChainConstants, c: float) -> int:
    """The capsules' contact forces (:func:`add_self_contact`, linearly implicit per pair) at
    the state the step lands on without forces, ``Ph + c vh`` and ``vh``, into ``ws.momentum``'s force part and
    ``ws.contact``'s rows from ``CONTACT_FORCE`` (whose power :func:`~wormsim.solvers.fast_step.advance` counts
    with the ground's); returns how many pairs touch (their records in ``ws.touching``, for
    :func:`correct_contact`)."""
    sc = ws.contact
    n = ws.pos.shape[1]
    contact_positions(ws, c, ws.vel_h, CONTACT_FORCE)
    sums = add_self_contact(
        sc[CONTACT_POS : CONTACT_POS + 3],
        ws.vel_h,
        inv_mass,
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        sc[CONTACT_BOUNDS : CONTACT_BOUNDS + 6],
        ws.sweep[SWEEP_ORDER, : n - 1],
        ws.sweep[SWEEP_AXIS, :1],
        ws.sweep[SWEEP_PAIRS : SWEEP_PAIRS + 2],
        ws.touching,
        sc[CONTACT_FORCE : CONTACT_FORCE + 3],
    )
    for d in node_axes(ws):
        for p in range(n):
            ws.momentum[d, p] += sc[CONTACT_FORCE + d, p]
    return sums.touching


@njit(**PHASE)
def correct_contact(ws: Workspace, const: ChainConstants, c: float, touching: int) -> bool:
    """The touching pairs' pushes corrected at the state the solve reached, ``Ph + c v+`` and ``v+``
    (:func:`~wormsim.selfcontact.correct_self_contact`), the change added to ``ws.momentum`` and to
    ``ws.contact``'s rows from ``CONTACT_FORCE``;
    True while a push changed by more than :data:`CONTACT_TOL` (solve again)."""
    sc = ws.contact
    n = ws.pos.shape[1]
    contact_positions(ws, c, ws.vel_new, CONTACT_CHANGE)
    change = correct_self_contact(
        sc[CONTACT_POS : CONTACT_POS + 3],
        ws.vel_new,
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        ws.sweep[SWEEP_PAIRS : SWEEP_PAIRS + 2],
        ws.touching,
        touching,
        sc[CONTACT_CHANGE : CONTACT_CHANGE + 3],
    )
    for d in node_axes(ws):
        for p in range(n):
            sc[CONTACT_FORCE + d, p] += sc[CONTACT_CHANGE + d, p]
            ws.momentum[d, p] += sc[CONTACT_CHANGE + d, p]
    return change > CONTACT_TOL


def carries_self_contact(record: types.Type) -> bool:
    """Whether ``record`` (numba's type of a record with a ``self_contact`` field: the fast step's workspace, the
    planar model's constants) carries :data:`WITH_SELF_CONTACT`, so that the code compiled for it has the
    self-contact's."""
    return len(record.types[record.fields.index("self_contact")]) > 0


def self_contact_pushes(ws: Workspace, inv_mass: np.ndarray, const: ChainConstants, c: float) -> int:
    """:func:`self_contact` where the body has a contact radius, else 0 (no pair touches); compiled, it compiles
    :func:`self_contact` only for a workspace with the self-contact's blocks."""
    if ws.self_contact and const.contact_radius > 0.0:
        return self_contact(ws, inv_mass, const, c)
    return 0


def corrected_self_contact(ws: Workspace, const: ChainConstants, c: float, touching: int) -> bool:
    """:func:`correct_contact` where a pair touches, else False; compiled, it compiles :func:`correct_contact`
    only for a workspace with the self-contact's blocks."""
    return bool(ws.self_contact) and touching > 0 and correct_contact(ws, const, c, touching)


@overload(self_contact_pushes, inline="always")
def _compiled_self_contact_pushes(ws, inv_mass, const, c):  # noqa: ANN001, ANN202 - numba's types
    if not carries_self_contact(ws):
        return lambda ws, inv_mass, const, c: 0

    def pushes(ws, inv_mass, const, c):  # noqa: ANN001, ANN202
        return self_contact(ws, inv_mass, const, c) if const.contact_radius > 0.0 else 0

    return pushes


@overload(corrected_self_contact, inline="always")
def _compiled_corrected_self_contact(ws, const, c, touching):  # noqa: ANN001, ANN202 - numba's types
    if not carries_self_contact(ws):
        return lambda ws, const, c, touching: False
    return lambda ws, const, c, touching: touching > 0 and correct_contact(ws, const, c, touching)
