"""Ground contact: a Kelvin-Voigt normal force and Coulomb friction on the plane ``z = 0``.

The friction laws themselves (Coulomb's and the smooth one, planar and anisotropic) live in
:mod:`wormsim.spatial.friction`; the planar ones are importable from here.

Each node is in one of four contact modes (:data:`AIR`, :data:`SLIP_FORWARD`,
:data:`SLIP_BACKWARD`, :data:`STICK`).  Within a mode every force is a smooth
function of the state; the solvers switch modes at events.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.jit import INTERNAL_KERNEL, LAW_OPTIONS
from wormsim.spatial.friction import (  # the planar friction law: the ground plane's special case, re-exported
    COULOMB,
    FRICTION_LAWS,
    SMOOTH,
    slide_speed,
    sliding_friction,
    smooth_sign,
    static_friction_excess,
)

__all__ = [
    "AIR",
    "COULOMB",
    "FRICTION_LAWS",
    "SLIP_BACKWARD",
    "SLIP_FORWARD",
    "SMOOTH",
    "STATE_NAMES",
    "STICK",
    "contact_indicator",
    "contact_state",
    "count_mode_changes",
    "ground_forces",
    "ground_indicator",
    "ground_spring_energy",
    "kelvin_voigt",
    "node_contact_states",
    "normal_forces",
    "slide_speed",
    "sliding_friction",
    "smooth_sign",
    "static_friction_excess",
    "touches",
]

AIR = 0
"""No contact: no ground force."""
SLIP_FORWARD = 1
"""In contact and sliding towards +x (kinetic friction -mu F_n).  Also used for
every contact node under smooth friction."""
SLIP_BACKWARD = -1
"""In contact and sliding towards -x (kinetic friction +mu F_n)."""
STICK = 2
"""In contact and stuck: ``x'`` is held at zero by static friction."""

STATE_NAMES = ("air", "slip", "stick")
"""Labels of the reported contact state codes 0, 1, 2 (see :func:`contact_state`)."""


@njit(**LAW_OPTIONS)
def kelvin_voigt(z: float, z_rate: float, k_ground: float, b_ground: float) -> float:
    """The ground's Kelvin-Voigt force on a node, ``-k_g z - b_g z'`` in newtons (eq. 13), not clipped.

    The fast integrator's implicit form ``-k_g (zh + c z'+) - b_g z'+`` is this law with ``z = zh`` and the
    damping ``b_g + c k_g``.
    """
    return -k_ground * z - b_ground * z_rate


@njit(**LAW_OPTIONS)
def ground_indicator(z: float, z_rate: float, k_ground: float, b_ground: float) -> float:
    """A node's contact indicator ``c = min(-k_g z, -k_g z - b_g z')`` in newtons (eq. 13): positive exactly where
    the node is below the surface and the Kelvin-Voigt force pushes (the ground never pulls)."""
    return min(-k_ground * z, kelvin_voigt(z, z_rate, k_ground, b_ground))


def ground_spring_energy(z: np.ndarray, mode: np.ndarray, k_ground: float) -> np.ndarray:
    """The energy stored in the ground's springs, ``sum_i k_g z_i^2 / 2`` over the nodes in contact, J.

    Parameters
    ----------
    z : ndarray, shape (T, N)
        Node heights of ``T`` samples, m.
    mode : ndarray of int, shape (T, N)
        Their contact modes (:data:`AIR`: no spring).
    k_ground : float
        The ground's stiffness, N/m.

    Returns
    -------
    ndarray, shape (T,)
    """
    return np.where(mode != AIR, 0.5 * k_ground * z**2, 0.0).sum(axis=1)


@njit(**LAW_OPTIONS)
def touches(z: float, normal: float) -> bool:
    """Whether a node is in contact: below the surface and pushed by the ground (``z < 0``, ``F_n > 0``), the
    sign of eq. (13)'s contact indicator."""
    return z < 0.0 and normal > 0.0


@njit(cache=True)
def contact_indicator(z: np.ndarray, z_rate: np.ndarray, k_ground: float, b_ground: float) -> np.ndarray:
    """Contact indicator ``c = min(-k_g z, -k_g z - b_g z')`` in newtons.

    A node touches the ground exactly when ``c > 0``: it is below the surface
    and the Kelvin-Voigt force of eq. (13) pushes (the ground never pulls).

    Returns
    -------
    ndarray, shape (N,)
    """
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = ground_indicator(z[i], z_rate[i], k_ground, b_ground)
    return out


@njit(cache=True)
def normal_forces(z: np.ndarray, z_rate: np.ndarray, mode: np.ndarray, k_ground: float, b_ground: float) -> np.ndarray:
    """Normal ground forces ``F_n = -k_g z - b_g z'`` on the nodes in contact (eq. 13).

    Nodes in :data:`AIR` get zero.  The formula is not clipped inside a
    contact mode: the event that ends contact is where it reaches zero.

    Returns
    -------
    ndarray, shape (N,)
    """
    out = np.zeros(z.shape[0])
    for i in range(z.shape[0]):
        if mode[i] != AIR:
            out[i] = kelvin_voigt(z[i], z_rate[i], k_ground, b_ground)
    return out


@njit(cache=True)
def ground_forces(
    x_rate: np.ndarray, normal: np.ndarray, mode: np.ndarray, mu: float, v_eps: float, law: int
) -> np.ndarray:
    """Friction forces along x on the sliding nodes.

    Coulomb (``law`` :data:`COULOMB`) ``F_t = -mu F_n sgn(x')`` with the sign fixed by the slip mode, or
    (:data:`SMOOTH`) ``F_t = -mu F_n tanh(x' / v_eps)``.  Stuck and airborne
    nodes get zero here (a stuck node's friction is a constraint force).

    Returns
    -------
    ndarray, shape (N,)
    """
    out = np.zeros(x_rate.shape[0])
    for i in range(x_rate.shape[0]):
        if mode[i] == AIR or mode[i] == STICK:
            continue
        out[i] = sliding_friction(x_rate[i], normal[i], mu, law, v_eps, mode[i])
    return out


def contact_state(mode: np.ndarray) -> np.ndarray:
    """Reported contact state codes: 0 air, 1 slip, 2 stick (see :data:`STATE_NAMES`)."""
    mode = np.asarray(mode)
    return np.where(mode == STICK, 2, np.abs(mode)).astype(np.int8)


@njit(cache=True)
def node_contact_states(modes: np.ndarray) -> np.ndarray:
    """:func:`contact_state` of one state's ``modes`` (N,) int, compiled (for compiled callers): shape (N,) int8."""
    states = np.empty(modes.shape[0], dtype=np.int8)
    for p in range(modes.shape[0]):
        states[p] = 2 if modes[p] == STICK else abs(modes[p])
    return states


@njit(**INTERNAL_KERNEL)
def count_mode_changes(before: np.ndarray, after: np.ndarray) -> tuple[bool, int, int, int]:
    """The mode changes from the modes ``before`` to ``after`` (N,) of a fast step: whether any node changed, and
    the contact switches, stick events and slip events among them (compiled with the fast step's options)."""
    changed = False
    contacts = sticks = slips = 0
    for p in range(before.shape[0]):
        if after[p] != before[p]:
            changed = True
        if (after[p] == AIR) != (before[p] == AIR):
            contacts += 1
        if after[p] == STICK and before[p] != STICK:
            sticks += 1
        elif before[p] == STICK and after[p] != STICK and after[p] != AIR:
            slips += 1
    return changed, contacts, sticks, slips
