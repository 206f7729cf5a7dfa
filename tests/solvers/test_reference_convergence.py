"""The reference integrator's mean speed converges as its tolerance tightens (full reference scenario)."""

from __future__ import annotations

import pytest

from wormsim import Params, simulate

pytestmark = pytest.mark.slow


def test_mean_speed_converges_with_tolerance():
    def speed(rtol: float) -> float:
        p = Params().updated({"solver.integrator": "reference", "solver.rtol": rtol, "solver.atol": rtol * 1e-3})
        return simulate(p).metrics.mean_speed

    finest = speed(1e-7)
    errors = [abs(speed(rtol) - finest) for rtol in (1e-3, 1e-4, 1e-5)]
    assert errors[0] > 3 * errors[1] > 9 * errors[2]
    assert errors[0] < 1e-4 * finest  # even rtol = 1e-3 is within 0.01 %
    assert errors[2] < 1e-7 * finest
