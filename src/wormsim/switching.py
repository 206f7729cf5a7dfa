"""The contact-mode rules of the event-driven reference integrator, written once for the planar and the spatial model.

At a switching state every node takes a mode again (:func:`settle_contact`): contact follows the sign of its
contact indicator; under smooth friction every contact slides; under Coulomb friction a node landing at rest, a
stuck node and a node whose slide ran out are tried as stuck, with their ground-plane velocity held at zero, and
then, while any stuck node's holding force lies outside its static cone (planar) or ellipse (spatial), the worst one
is released and the others are checked again.  What differs between the two models comes in as data: the nodes'
ground-plane velocities, which slides ran out, the mode a sliding node takes, the static test and the release.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from wormsim.contact import AIR, SLIP_FORWARD, SMOOTH, STICK

SLIP_TOLERANCE = 1e-12
"""m/s by which a slipping node's velocity may overshoot zero before the slip ends."""
STICK_TOLERANCE = 1e-10
"""N by which a stuck node's friction demand may exceed static friction (``mu0 F_n``) before it slips."""

Motion = TypeVar("Motion")


def settle_contact(
    indicator: np.ndarray,
    mode: np.ndarray,
    law: int,
    ground_velocity: np.ndarray,
    slide_ended: np.ndarray,
    slide_mode: np.ndarray | int,
    motion_of: Callable[[np.ndarray], Motion],
    static_excess_of: Callable[[Motion, int], float],
    release: Callable[[Motion, int], int],
    dtype: Any = np.int64,
) -> np.ndarray:
    """Consistent contact modes at a switching state; stuck nodes' velocities set to zero in place.

    Parameters
    ----------
    indicator : ndarray, shape (N,)
        Each node's contact indicator, N (:func:`~wormsim.contact.contact_indicator`): in contact where positive.
    mode : ndarray of int, shape (N,)
        The modes before the switch.
    law : int
        :data:`~wormsim.contact.COULOMB` or :data:`~wormsim.contact.SMOOTH`.
    ground_velocity : ndarray, shape (D, N)
        A view of the state's ground-plane velocities (``D = 1``: ``x'``; ``D = 2``: ``(x', y')``), m/s: a node
        with every component zero is at rest; the stuck nodes' are set to zero through it.
    slide_ended : ndarray of bool, shape (N,)
        Whether a node's slide ran out (the model's test: the planar ``mode x' <= SLIP_TOLERANCE`` of a sliding
        node, the spatial ``|v| <= STOP_SPEED``): such a node is tried as stuck.
    slide_mode : ndarray of int, shape (N,), or int
        The mode a node in contact takes where it is not tried as stuck.
    motion_of : callable
        ``motion_of(modes)``: the forces at the switching state in the trial ``modes``.
    static_excess_of : callable
        ``static_excess_of(motion, i)``: how far the force holding the stuck node ``i`` lies outside its static
        cone or ellipse, N (it slips above :data:`STICK_TOLERANCE`).
    release : callable
        ``release(motion, j)``: the mode the released node ``j`` slips in (it may also set the node's velocity in
        the state).
    dtype : numpy dtype
        Of the returned modes.

    Returns
    -------
    ndarray of ``dtype``, shape (N,)
    """
    contact = indicator > 0.0
    if law == SMOOTH:
        return np.where(contact, SLIP_FORWARD, AIR).astype(dtype)
    at_rest = np.all(ground_velocity == 0.0, axis=0)
    try_stick = (mode == AIR) & at_rest | (mode == STICK) | slide_ended
    new = np.where(contact, np.where(try_stick, STICK, slide_mode), AIR).astype(dtype)
    ground_velocity[:, new == STICK] = 0.0
    release_overloaded(new, motion_of, static_excess_of, release)
    return new


def release_overloaded(
    new: np.ndarray,
    motion_of: Callable[[np.ndarray], Motion],
    static_excess_of: Callable[[Motion, int], float],
    release: Callable[[Motion, int], int],
) -> None:
    """Release stuck nodes of ``new`` (in place), the worst first, until every stuck node's static excess is at most
    :data:`STICK_TOLERANCE` (at most ``2 N`` rounds); the arguments as in :func:`settle_contact`."""
    n = new.shape[0]
    for _ in range(2 * n):
        motion = motion_of(new)
        excess = np.full(n, -np.inf)
        for i in np.flatnonzero(new == STICK):
            excess[i] = static_excess_of(motion, i)
        j = int(np.argmax(excess))
        if excess[j] <= STICK_TOLERANCE:
            break
        new[j] = release(motion, j)
