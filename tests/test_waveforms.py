"""Travelling waves of any periodic shape: Fourier coefficients per harmonic as config keys.

The law itself (the series and its rate) is tested in ``tests/test_forces.py``; here both integrators run it."""

from __future__ import annotations

import pytest

from wormsim import Params
from wormsim.config import load_config
from wormsim.forces import HARMONIC_KEYS
from wormsim.simulate import simulate_metrics

PLANAR = {
    "drive.cos1": 0.3,
    "drive.sin2": 0.25,
    "drive.cos3": -0.1,
    "body.N": 10,
    "run.t_end": 8.0,
    "run.t_settle": 2.0,
}


def _close(a: float, b: float) -> bool:
    """Fast against reference: within 1 % or 1e-3 m/s."""
    return abs(a - b) <= max(0.01 * abs(b), 1e-3)


def test_a_planar_wave_with_harmonics_in_both_integrators():
    base = Params().updated(PLANAR)
    fast = simulate_metrics(base.updated({"solver.integrator": "fast"}))
    reference = simulate_metrics(base.updated({"solver.integrator": "reference"}))
    plain = simulate_metrics(Params().updated({k: v for k, v in PLANAR.items() if not k.startswith("drive.")}))
    assert reference.mean_speed > 0.03
    assert _close(fast.mean_speed, reference.mean_speed)
    assert abs(fast.mean_speed - plain.mean_speed) > 1e-3  # the harmonics change the gait


def test_a_lateral_wave_with_harmonics_in_both_integrators():
    base = load_config("examples/snake.toml").updated(
        {"drive_lateral.sin2": 0.05, "drive_lateral.cos1": 0.1, "run.t_end": 3.0, "run.t_settle": 1.0}
    )
    fast = simulate_metrics(base.updated({"solver.integrator": "fast"}))
    reference = simulate_metrics(base.updated({"solver.integrator": "reference"}))
    assert reference.mean_ground_speed > 0.03
    assert _close(fast.mean_ground_speed, reference.mean_ground_speed)
    assert _close(fast.mean_speed, reference.mean_speed)


def test_harmonics_under_the_torque_law_are_torques():
    """The same wave as actuator torques, every coefficient times k, gives the angle law's motion."""
    angle = Params().updated(PLANAR)
    k = angle.joints.k
    torque = angle.updated(
        {
            "drive.law": "torque",
            "drive.torque": k * angle.drive.A,
            **{f"drive.{key}": k * value for key, value in zip(HARMONIC_KEYS, angle.drive.harmonics, strict=True)},
        }
    )
    a, b = simulate_metrics(angle), simulate_metrics(torque)
    assert b.mean_speed == pytest.approx(a.mean_speed, rel=1e-9)
    assert (b.stick_events, b.slip_events) == (a.stick_events, a.slip_events)


def test_a_lateral_harmonic_alone_makes_the_run_spatial():
    assert not Params().updated({"drive.sin2": 0.2}).is_spatial
    assert Params().updated({"drive_lateral.cos4": 0.01}).is_spatial
