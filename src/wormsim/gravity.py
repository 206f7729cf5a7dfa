"""Gravity: the environment's acceleration in the ground's frame, and its potential energy.

Every integrator takes gravity as a vector of the model (``ModelConstants.gravity``, ``SpatialConstants.gravity``)
in the frame of the ground, whose plane is ``z = 0`` with its normal along ``+z``: the planar model's ``(g_x,
g_z)``, the spatial model's ``(g_x, g_y, g_z)``.  On flat ground it is ``-g`` along the normal (eq. 1's ``m g``
term); a tilted vector is a slope, a horizontal part a uniform push on every node in proportion to its mass.
"""

from __future__ import annotations

import numpy as np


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
