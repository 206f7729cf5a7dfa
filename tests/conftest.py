from __future__ import annotations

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
