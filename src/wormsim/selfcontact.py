"""Self-contact of a body with thickness: the rods as capsules of radius ``r`` that may not pass through each
other (issue 13, item 2; the laws, not yet wired into the integrators).

Rod ``a`` is the segment ``P_a + s (P_{a+1} - P_a)``, ``s in [0, 1]``; its capsule is every point within ``r`` of
it.  Two rods that share no node (``|a - b| >= 2``) touch where the distance ``d`` between their closest points
(:func:`segment_closest_points`) is below ``2 r``; the gap ``g = d - 2 r`` then takes the ground's Kelvin-Voigt
law (:func:`wormsim.contact.kelvin_voigt`, :func:`~wormsim.contact.touches`: the same law, written once), a
force ``F = -k g - b g'`` along the line between the closest points, ``n = (X_a - X_b) / d``, pushing the two
apart while ``F > 0``.  Each rod's share goes to its two nodes in the proportions of its closest point,
``(1 - s, s)``, so the pair's forces sum to zero and, being along one line, have no moment: momentum and angular
momentum are kept.  With ``b = 0`` the forces are ``-dV/dP`` of ``V = k/2 sum g^2`` over the touching pairs (at
fixed ``s, t``, which is exact: the closest points are stationary in them).

Candidate pairs come from a sweep along the x axis (:func:`candidate_pairs`): rods sorted by their lowest x, each
paired only with the rods whose x-ranges, widened by ``2 r``, overlap its own, and whose y and z ranges do too;
O(N log N + K) per call for K candidates, against all ``(N - 2)(N - 3) / 2`` pairs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormsim.contact import kelvin_voigt, touches
from wormsim.jit import LAW_OPTIONS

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


@njit(cache=True)
def candidate_pairs(pos: np.ndarray, reach: float) -> np.ndarray:
    """Pairs of rods ``(a, b)``, ``b >= a + 2``, whose bounding boxes widened by ``reach`` (``2 r``) overlap: a
    sweep along x over the rods sorted by their lowest x (``pos`` shape (3, N)); shape (K, 2), int64, each pair
    with ``a < b``."""
    n_rods = pos.shape[1] - 1
    lo = np.empty((3, n_rods))
    hi = np.empty((3, n_rods))
    for a in range(n_rods):
        for k in range(3):
            lo[k, a] = min(pos[k, a], pos[k, a + 1])
            hi[k, a] = max(pos[k, a], pos[k, a + 1])
    order = np.argsort(lo[0])
    out = np.empty((max(n_rods * (n_rods - 1) // 2, 1), 2), dtype=np.int64)
    count = 0
    for i in range(n_rods):
        a = order[i]
        for m in range(i + 1, n_rods):
            b = order[m]
            if lo[0, b] > hi[0, a] + reach:
                break  # sorted by their lowest x: no later rod reaches back either
            if abs(a - b) < 2:
                continue
            if lo[1, b] > hi[1, a] + reach or lo[1, a] > hi[1, b] + reach:
                continue
            if lo[2, b] > hi[2, a] + reach or lo[2, a] > hi[2, b] + reach:
                continue
            out[count, 0], out[count, 1] = min(a, b), max(a, b)
            count += 1
    return out[:count]


@njit(cache=True)
def self_contact_forces(
    pos: np.ndarray, vel: np.ndarray, radius: float, stiffness: float, damping: float, force: np.ndarray
) -> tuple[float, float, float]:
    """The capsules' contact forces added into ``force`` (shape (3, N), as ``pos`` and ``vel``), and the contact's
    elastic energy ``k/2 sum g^2`` (J), the power of its dampers ``-sum b g'^2`` (W, over the touching pairs) and
    the smallest distance between the candidate rods (m; the smallest of all rods that share no node wherever that
    is below ``2 r``; inf without candidates).

    Raises nothing; a pair at zero distance (two rods through each other, which a radius > 0 prevents) is
    skipped: its direction is undefined.
    """
    energy = 0.0
    power = 0.0
    closest = math.inf
    for pair in candidate_pairs(pos, 2.0 * radius):
        a, b = pair[0], pair[1]
        s, t, distance = segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])
        closest = min(closest, distance)
        gap = distance - 2.0 * radius
        if gap >= 0.0 or distance == 0.0:
            continue
        normal = np.empty(3)
        gap_rate = 0.0
        for k in range(3):
            x_a = pos[k, a] + s * (pos[k, a + 1] - pos[k, a])
            x_b = pos[k, b] + t * (pos[k, b + 1] - pos[k, b])
            normal[k] = (x_a - x_b) / distance
            v_a = (1.0 - s) * vel[k, a] + s * vel[k, a + 1]
            v_b = (1.0 - t) * vel[k, b] + t * vel[k, b + 1]
            gap_rate += normal[k] * (v_a - v_b)
        push = kelvin_voigt(gap, gap_rate, stiffness, damping)
        if not touches(gap, push):
            continue
        energy += 0.5 * stiffness * gap * gap
        power -= damping * gap_rate * gap_rate
        for k in range(3):
            f = push * normal[k]
            force[k, a] += (1.0 - s) * f
            force[k, a + 1] += s * f
            force[k, b] -= (1.0 - t) * f
            force[k, b + 1] -= t * f
    return energy, power, closest
