"""The scalar laws both planar integrators call (contact, kinematics, forces) against closed forms and finite
differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wormsim.contact import (
    COULOMB,
    SMOOTH,
    contact_indicator,
    kelvin_voigt,
    slide_speed,
    sliding_friction,
    smooth_sign,
    static_friction_excess,
    touches,
)
from wormsim.forces import ANGLE, TORQUE, joint_torque, muscle_power, spring_rest
from wormsim.kinematics import rod_angle_gradient, rod_turn, wrap_angle


@pytest.mark.parametrize("angle", [0.0, 1e-9, -0.05, 0.0996, -0.0996, 0.1003, -0.5, 1.2, 2.9, -3.1, math.pi])
def test_rod_turn_is_the_angle_between_two_rods_to_the_last_bits(angle):
    """Both sides of the series' range (|tan| <= 0.1) and of the fold (|angle| > pi/2): atan2 of cross and dot."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        base = rng.uniform(-math.pi, math.pi)
        la, lb = rng.uniform(0.05, 0.2, size=2)
        ax, az = la * math.cos(base), la * math.sin(base)
        bx, bz = lb * math.cos(base + angle), lb * math.sin(base + angle)
        expected = math.atan2(ax * bz - az * bx, ax * bx + az * bz)
        assert rod_turn(ax, az, bx, bz) == pytest.approx(expected, rel=4e-16, abs=1e-16)  # the series: 1e-16
        assert rod_turn(ax, az, bx, bz) == pytest.approx(wrap_angle(angle), abs=1e-13)


def test_wrap_angle_lands_in_the_half_open_interval():
    for angle in (0.0, math.pi, -math.pi, 3 * math.pi, -7.5, 12.0, 1e3):
        wrapped = wrap_angle(angle)
        assert -math.pi < wrapped <= math.pi
        assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-12)
        assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-12)


def test_rod_angle_gradient_is_the_derivative_of_the_rod_s_angle():
    """Central differences of atan2(r_z, r_x) with respect to the rod's head node."""
    h = 1e-7
    for rx, rz in ((0.1, 0.0), (0.07, -0.03), (-0.02, 0.09), (-0.1, -0.01)):
        gx, gz = rod_angle_gradient(rx, rz)
        dx = (math.atan2(rz, rx + h) - math.atan2(rz, rx - h)) / (2 * h)
        dz = (math.atan2(rz + h, rx) - math.atan2(rz - h, rx)) / (2 * h)
        assert gx == pytest.approx(dx, rel=1e-7) and gz == pytest.approx(dz, rel=1e-7)


def test_kelvin_voigt_and_contact_are_eq_13():
    k, b = 1e5, 1e3
    z = np.array([-1e-3, -1e-3, 1e-4, -2e-4, 0.0])
    zd = np.array([0.0, 0.2, -0.01, -0.1, -0.1])
    indicator = contact_indicator(z, zd, k, b)
    for i in range(z.size):
        force = kelvin_voigt(z[i], zd[i], k, b)
        assert force == -k * z[i] - b * zd[i]
        assert touches(z[i], force) == (indicator[i] > 0.0)
    assert touches(-1e-3, 100.0) and not touches(-1e-3, -1.0) and not touches(1e-4, 50.0)


def test_friction_laws_are_coulomb_and_its_tanh_regularisation():
    mu, normal, v_eps = 0.3, 20.0, 1e-3
    assert sliding_friction(0.5, normal, mu, COULOMB, v_eps, 1) == -mu * normal
    assert sliding_friction(-0.5, normal, mu, COULOMB, v_eps, -1) == mu * normal
    for v in (-0.3, -2e-3, -1e-4, 0.0, 5e-4, 0.02, 1.0):
        assert sliding_friction(v, normal, mu, SMOOTH, v_eps, 1) == pytest.approx(-mu * normal * math.tanh(v / v_eps))
        th, dth = smooth_sign(v / v_eps)
        u, h = v / v_eps, 1e-6
        assert dth == pytest.approx((math.tanh(u + h) - math.tanh(u - h)) / (2 * h), rel=1e-6, abs=1e-12)
        assert th == pytest.approx(math.tanh(u), rel=1e-15, abs=1e-300)
    assert static_friction_excess(-13.0, normal, 0.6) == pytest.approx(1.0)
    assert static_friction_excess(11.0, normal, 0.6) == pytest.approx(-1.0)
    assert slide_speed(-1, -0.2) == 0.2 and slide_speed(1, -0.2) == -0.2


def test_joint_torque_and_muscle_power():
    """tau = k (psi - psi0) + b psi' (eqs. 5, 11); the muscle's power is the spring energy's explicit time
    derivative, d/dt [k/2 (psi - psi0(t))^2] at fixed psi."""
    k, b = 500.0, 50.0
    assert joint_torque(0.3, -0.2, 0.1, k, b, ANGLE) == pytest.approx(k * 0.2 - b * 0.2)
    psi, psi0, rate, dt = 0.3, 0.1, 0.7, 1e-7
    energy = lambda p0: 0.5 * k * (psi - p0) ** 2  # noqa: E731
    explicit = (energy(psi0 + rate * dt) - energy(psi0 - rate * dt)) / (2 * dt)
    assert muscle_power(psi, -0.4, psi0, rate, k, ANGLE) == pytest.approx(explicit, rel=1e-7)


def test_the_torque_law_is_a_passive_joint_plus_the_actuator_torque():
    """Under the torque law the command is an actuator torque on a passive spring-damper: tau = k psi + b psi' -
    tau_act (k may be 0), its power tau_act psi' (the torque times the joint's rate), its spring at rest at 0; with
    tau_act = k psi0 the torque is the angle law's."""
    k, b, psi, psi_rate, tau_act = 500.0, 50.0, 0.3, -0.2, 40.0
    assert joint_torque(psi, psi_rate, tau_act, k, b, TORQUE) == pytest.approx(k * psi + b * psi_rate - tau_act)
    assert joint_torque(psi, psi_rate, tau_act, 0.0, b, TORQUE) == pytest.approx(b * psi_rate - tau_act)
    psi0 = 0.1
    assert joint_torque(psi, psi_rate, k * psi0, k, b, TORQUE) == pytest.approx(
        joint_torque(psi, psi_rate, psi0, k, b, ANGLE), rel=1e-14
    )
    assert muscle_power(psi, psi_rate, tau_act, 123.0, k, TORQUE) == tau_act * psi_rate
    assert spring_rest(tau_act, TORQUE) == 0.0 and spring_rest(psi0, ANGLE) == psi0
