"""Random gaits: parameter sets drawn from the ranges the fast solver is validated on."""

from __future__ import annotations

import math

import numpy as np

from wormsim.params import Params

GAIT_RANGES: dict[str, tuple[float, float]] = {
    "drive.A": (0.2, 1.6),
    "drive.omega": (0.5, 6.0),
    "drive.theta": (0.0, 2.0 * math.pi),
    "joints.k": (50.0, 2000.0),
    "joints.b": (5.0, 200.0),
}
"""Uniform ranges of the five gait parameters (rad, rad/s, rad, N m/rad, N m s/rad)."""


def random_gaits(count: int, seed: int = 0, base: Params | None = None) -> list[Params]:
    """``count`` parameter sets with the five gait parameters drawn uniformly from :data:`GAIT_RANGES`.

    The other parameters are those of ``base`` (default: the reference scenario).
    """
    rng = np.random.default_rng(seed)
    base = base or Params()
    gaits = []
    for _ in range(count):
        updates = {key: float(rng.uniform(lo, hi)) for key, (lo, hi) in GAIT_RANGES.items()}
        gaits.append(base.updated(updates))
    return gaits
