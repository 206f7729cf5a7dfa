"""The direct torque drive (``drive.law = "torque"``) in both integrators, planar and spatial."""

from __future__ import annotations

import numpy as np
import pytest

from wormsim import ConfigError, Params, simulate
from wormsim.config import load_config
from wormsim.simulate import simulate_metrics


def _as_torque(params: Params) -> Params:
    """The same gait under the torque law: ``T = k A``, ``T_c = k c`` for both waves."""
    k, k_lat = params.joints.k, params.joints.stiffness_lateral
    d, lat = params.drive, params.drive_lateral
    return params.updated(
        {
            "drive.law": "torque",
            "drive.torque": k * d.A,
            "drive.torque_offset": k * d.c,
            "drive_lateral.torque": k_lat * lat.A,
            "drive_lateral.torque_offset": k_lat * lat.c,
            "drive_lateral.A": 0.0,
            "drive_lateral.c": 0.0,
        }
    )


PLANAR = {"drive.c": 0.2}
SNAKE = {"drive.A": 0.3, "drive.theta": 0.5, "drive.c": 0.05, "drive_lateral.c": 0.02}


@pytest.mark.parametrize(
    "kind, integrator, rel",
    [
        ("planar", "fast", 1e-9),
        ("planar", "reference", 1e-7),
        ("spatial", "fast", 1e-9),
        ("spatial", "reference", 1e-6),
    ],
)
def test_the_torque_law_with_t_equal_to_k_a_gives_the_angle_laws_numbers(kind, integrator, rel):
    """tau = k psi + b psi' - tau_act with tau_act = k psi0 is tau = k (psi - psi0) + b psi': the same motion.
    Mean speed and distance agree to rounding (the two laws round differently; the reference integrator's
    adaptive steps then differ a little), the stick, slip and contact events are the same."""
    if kind == "planar":
        angle = Params().updated({**PLANAR, "solver.integrator": integrator})
        if integrator == "reference":
            angle = angle.updated({"body.N": 10, "run.t_end": 5.0, "run.t_settle": 1.0})
    else:
        angle = load_config("examples/snake.toml").updated({**SNAKE, "solver.integrator": integrator})
        if integrator == "reference":
            angle = angle.updated({"run.t_end": 2.0, "run.t_settle": 0.5})
    torque = _as_torque(angle)
    assert torque.is_spatial == angle.is_spatial == (kind == "spatial")
    a, b = simulate_metrics(angle), simulate_metrics(torque)
    assert a.mean_ground_speed > 0.05
    assert b.mean_speed == pytest.approx(a.mean_speed, rel=rel)
    assert b.distance == pytest.approx(a.distance, rel=rel)
    assert b.mean_ground_speed == pytest.approx(a.mean_ground_speed, rel=rel)
    assert (b.stick_events, b.slip_events, b.contact_switches) == (a.stick_events, a.slip_events, a.contact_switches)


PURE_TORQUE = {"joints.k": 0.0, "drive.law": "torque", "drive.torque": 100.0, "body.N": 10}
"""Passive dampers only (no springs), driven by the actuators' torques."""


def test_a_pure_torque_drive_closes_the_energy_balance_in_the_reference_integrator():
    """k = 0: the change of T + V_gravity (no spring energy) equals the work of the actuators (the integral of
    tau_act psi') and of the dampers, ground and friction; the actuators feed energy, the dampers take it."""
    p = Params().updated(
        {
            **PURE_TORQUE,
            "drive.torque": 300.0,
            "drive.torque_offset": 20.0,
            "solver.integrator": "reference",
            "run.t_end": 6.0,
            "run.t_settle": 1.0,
            "solver.rtol": 1e-9,
            "solver.atol": 1e-12,
        }
    )
    r = simulate(p)
    assert np.all(r.spring_energy == 0.0)
    mech = r.kinetic_energy + r.gravitational_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert r.work[-1, 0] > 100.0 and r.work[-1, 1] < 0.0
    assert np.abs(residual).max() < 1e-6 * np.abs(r.work[:, 0]).max()
    assert abs(r.metrics.distance) > 0.01  # it moves


def test_the_fast_kernels_actuator_work_is_the_integral_of_torque_times_joint_rate():
    """The fast kernel sums tau_act psi' at its steps; the same integral taken independently from the saved
    series (the joint angles differentiated in time, the torques as saved, the trapezoidal rule) agrees."""
    p = (
        Params()
        .updated({**PURE_TORQUE, "run.t_end": 6.0, "run.t_settle": 1.0, "solver.check": False, "solver.dt": 1e-3})
        .updated({"run.output_dt": 1e-3})
    )
    r = simulate(p)
    rate = np.gradient(np.asarray(r.psi), r.t, axis=0)
    power = np.sum(np.asarray(r.psi0) * rate, axis=1)  # the saved commands are the actuator torques
    integral = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(r.t))
    assert r.work[-1, 0] > 1000.0
    assert r.work[-1, 0] == pytest.approx(integral, rel=1e-4)


def test_fast_against_reference_under_a_pure_torque_drive():
    """The checked fast run against the reference integrator: mean speed within 1 % or 1e-3 m/s."""
    base = Params().updated({**PURE_TORQUE, "run.t_end": 8.0, "run.t_settle": 2.0})
    fast = simulate_metrics(base.updated({"solver.integrator": "fast"}))
    reference = simulate_metrics(base.updated({"solver.integrator": "reference"}))
    assert reference.mean_speed > 0.03
    assert abs(fast.mean_speed - reference.mean_speed) <= max(0.01 * abs(reference.mean_speed), 1e-3)


def test_the_torque_laws_passive_springs_hold_the_spring_energy_in_the_balance():
    """k > 0 under the torque law: the springs are passive (at rest at psi = 0), their energy k/2 psi^2; with it the
    reference integrator's balance closes (change of T + V_gravity + V_springs = the works), and the actuator power
    tau_act psi' differs from the angle law's on the same motion by exactly the change of the two spring energies."""
    angle = Params().updated(
        {
            "solver.integrator": "reference",
            "body.N": 8,
            "run.t_end": 4.0,
            "run.t_settle": 0.0,
            "solver.rtol": 1e-9,
            "solver.atol": 1e-12,
        }
    )
    torque = _as_torque(angle)
    a, r = simulate(angle), simulate(torque)
    psi = np.asarray(r.psi)
    np.testing.assert_allclose(r.spring_energy, 0.5 * angle.joints.k * np.sum(psi**2, axis=1), rtol=1e-12)
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert np.abs(residual).max() < 1e-6 * np.abs(r.work[:, 0]).max()
    # the same motion, another split of it: W_torque - W_angle = dV_torque - dV_angle
    np.testing.assert_allclose(r.kinetic_energy, a.kinetic_energy, rtol=1e-6, atol=1e-6)
    extra_work = r.work[:, 0] - a.work[:, 0]
    extra_spring = (r.spring_energy - r.spring_energy[0]) - (a.spring_energy - a.spring_energy[0])
    np.testing.assert_allclose(extra_work, extra_spring, atol=1e-5 * np.abs(r.work[:, 0]).max())


def test_mixed_laws_drive_each_wave_by_its_own():
    """The vertical wave as rest angles and the lateral as torques (and the reverse): the all-angle motion."""
    angle = load_config("examples/snake.toml").updated({**SNAKE, "run.t_end": 6.0, "run.t_settle": 2.0})
    k, k_lat = angle.joints.k, angle.joints.stiffness_lateral
    lat = angle.drive_lateral
    lateral_torque = angle.updated(
        {
            "drive_lateral.law": "torque",
            "drive_lateral.torque": k_lat * lat.A,
            "drive_lateral.torque_offset": k_lat * lat.c,
            "drive_lateral.A": 0.0,
            "drive_lateral.c": 0.0,
        }
    )
    vertical_torque = angle.updated(
        {
            "drive.law": "torque",
            "drive.torque": k * angle.drive.A,
            "drive.torque_offset": k * angle.drive.c,
            "drive_lateral.law": "angle",
        }
    )
    base = simulate_metrics(angle)
    for p in (lateral_torque, vertical_torque):
        m = simulate_metrics(p)
        assert m.mean_ground_speed == pytest.approx(base.mean_ground_speed, rel=1e-9)
        assert m.mean_lateral_speed == pytest.approx(base.mean_lateral_speed, rel=1e-9, abs=1e-12)


def test_an_actuator_torque_under_the_angle_law_is_refused():
    for key in ("drive.torque", "drive.torque_offset", "drive_lateral.torque"):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.") + ".*law = 'torque'"):
            Params().updated({key: 10.0})
    with pytest.raises(ConfigError, match="drive.law"):
        Params().updated({"drive.law": "force"})
    # the lateral wave follows the vertical one's law unless it has its own
    p = Params().updated({"drive.law": "torque", "drive_lateral.torque": 5.0})
    assert p.lateral_law == "torque" and p.is_spatial
    assert Params().updated({"drive.law": "torque", "drive_lateral.law": "angle"}).lateral_law == "angle"
    # a lateral rest-angle wave under a lateral torque law (following drive.law) would be dropped: refused
    snake = {"drive_lateral.A": 0.3, "drive.law": "torque"}
    with pytest.raises(ConfigError, match=r"drive_lateral\.A = 0\.3: a rest angle is not read under the torque law"):
        Params().updated(snake)
