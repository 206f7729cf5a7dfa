from __future__ import annotations

import math

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_chain(rng: np.random.Generator, n: int, length: float = 0.1, bend: float = 0.6) -> np.ndarray:
    """Coordinates of a randomly bent chain with rods of length ``length``, shape (2N,)."""
    angles = np.cumsum(rng.uniform(-bend, bend, n - 1))
    x = np.concatenate([[0.0], np.cumsum(length * np.cos(angles))])
    z = np.concatenate([[0.0], np.cumsum(length * np.sin(angles))])
    return np.concatenate([x, z])


SNAKE = {
    "body.N": 8,
    "drive.A": 0.0,
    "drive.omega": math.pi,
    "drive_lateral.A": 0.6,
    "drive_lateral.theta": 2 * math.pi / 7,
    "joints.k_lateral": 800.0,
    "joints.b_lateral": 5.0,
    "ground.mu": 0.11,
    "ground.mu0": 0.15,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "run.t_end": 4.0,
    "run.t_settle": 1.0,
}
"""The spatial tests' snake: 8 nodes, a lateral wave alone, direction-dependent stick-slip friction, 4 s."""


def pushed(worm, push: tuple[float, float]):
    """``worm`` (a :class:`~wormsim.spatial.worm.SpatialWorm` of equal node masses) with a uniform horizontal force
    ``push`` (N) on every node, as a horizontal part of gravity's acceleration (``push / m``)."""
    import dataclasses

    m = float(worm.masses[0])
    assert np.all(worm.masses == m)
    gravity = (push[0] / m, push[1] / m, worm.const.gravity[2])
    return dataclasses.replace(worm, const=worm.const._replace(gravity=gravity))
