"""Gravity: the environment's acceleration in the ground's frame, and its potential energy.

Every integrator takes gravity as a vector of the model (``ChainConstants.gravity``)
in the frame of the ground, whose plane is ``z = 0`` with its normal along ``+z``: the planar model's ``(g_x,
g_z)``, the spatial model's ``(g_x, g_y, g_z)``.  On flat ground it is ``-g`` along the normal (eq. 1's ``m g``
term); a tilted vector is a slope, a horizontal part a uniform push on every node in proportion to its mass.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.jit import PHASE

X, Y, NORMAL = 0, 1, 2
"""Rows of the node arrays (3, N) in the ground's frame: the ground plane's axes and its normal."""


def flat_ground_gravity(g: float, dim: int) -> tuple[float, ...]:
    """Gravity's acceleration on flat ground in ``dim`` dimensions (2: ``(x, z)``, 3: ``(x, y, z)``), m/s^2.

    Parameters
    ----------
    g : float
        The magnitude of gravity's acceleration, m/s^2 (``run.g``).
    dim : int
        2 for the planar model, 3 for the spatial one.

    Returns
    -------
    tuple of float
        ``(0, -g)`` or ``(0, 0, -g)``.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim = {dim!r}: must be 2 or 3")
    return (0.0,) * (dim - 1) + (-float(g),)


def gravitational_energy(positions: np.ndarray, masses: np.ndarray, gravity: tuple[float, ...]) -> np.ndarray:
    """Gravity's potential energy ``V = -sum_i m_i g . P_i`` of the samples, J.

    Parameters
    ----------
    positions : ndarray, shape (T, dim, N)
        Node positions of ``T`` samples, the components in the order of ``gravity``, m.
    masses : ndarray, shape (N,)
        Node masses, kg.
    gravity : tuple of float, length dim
        Gravity's acceleration in the ground's frame, m/s^2.

    Returns
    -------
    ndarray, shape (T,)
    """
    energy = np.zeros(positions.shape[0])
    for d, component in enumerate(gravity):
        energy -= (component * positions[:, d]) @ masses
    return energy


@njit(**PHASE)
def gravity_forces_into(force: np.ndarray, masses: np.ndarray, gravity: tuple[float, ...]) -> None:
    """Gravity's force ``m g`` on every node into ``force``, which the other forces are then added to (the fast
    step's; compiled with its options and inlined into it).

    Parameters
    ----------
    force : ndarray, shape (3, N)
        Written: rows :data:`X`, :data:`Y`, :data:`NORMAL` (y zero where ``gravity`` has two components).
    masses : ndarray, shape (N,)
        Node masses, kg.
    gravity : tuple of float, length 2 or 3
        ``(g_x, g_z)`` or ``(g_x, g_y, g_z)`` in the ground's frame, m/s^2.
    """
    gx, gz = gravity[0], gravity[len(gravity) - 1]  # unpacked once: a tuple indexed in the loop is a branch per access
    gy = gravity[1] if len(gravity) == 3 else 0.0
    for p in range(masses.shape[0]):
        force[X, p] = masses[p] * gx
        force[Y, p] = masses[p] * gy
        force[NORMAL, p] = masses[p] * gz
