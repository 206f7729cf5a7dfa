"""Joint forces are the gradient of the spring potential; the drive follows eqs. (12, 19)."""

from __future__ import annotations

import math

import numpy as np
from conftest import random_chain

from wormsim.forces import (
    ANGLE,
    HARMONIC_KEYS,
    HARMONICS,
    NO_HARMONICS,
    actuator_power,
    drive_angles,
    joint_forces,
    joint_torques,
    soft_start_factor,
    spring_energy,
    travelling_wave,
)
from wormsim.kinematics import joint_angle_rates, joint_angles


def test_spring_forces_are_minus_gradient_of_potential(rng):
    n, k = 9, 500.0
    q = random_chain(rng, n, bend=0.9)
    psi0 = rng.uniform(-1, 1, n - 2)

    def potential(qq: np.ndarray) -> float:
        return spring_energy(joint_angles(qq), psi0, k, ANGLE)

    forces = joint_forces(q, joint_torques(joint_angles(q), np.zeros(n - 2), psi0, k, 0.0, ANGLE, math.inf, 0.0))
    h = 1e-7
    grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(2 * n)])
    np.testing.assert_allclose(forces, -grad, rtol=1e-6, atol=1e-6)


def test_damping_forces_are_minus_velocity_gradient_of_dissipation(rng):
    """Rayleigh: F = -dD/dq' with D = b/2 sum psi'^2."""
    n, b = 7, 50.0
    q = random_chain(rng, n)
    v = rng.normal(0, 0.4, 2 * n)

    def dissipation(vv: np.ndarray) -> float:
        return 0.5 * b * np.sum(joint_angle_rates(q, vv) ** 2)

    forces = joint_forces(
        q, joint_torques(np.zeros(n - 2), joint_angle_rates(q, v), np.zeros(n - 2), 0.0, b, ANGLE, math.inf, 0.0)
    )
    h = 1e-6
    grad = np.array([(dissipation(v + h * e) - dissipation(v - h * e)) / (2 * h) for e in np.eye(2 * n)])
    np.testing.assert_allclose(forces, -grad, rtol=1e-6, atol=1e-6)


def test_joint_forces_have_no_net_force_or_moment(rng):
    n = 10
    q = random_chain(rng, n, bend=1.0)
    f = joint_forces(q, rng.normal(0, 100, n - 2))
    fx, fz = f[:n], f[n:]
    x, z = q[:n], q[n:]
    assert abs(fx.sum()) < 1e-9 and abs(fz.sum()) < 1e-9
    assert abs(np.sum(x * fz - z * fx)) < 1e-9


def test_pure_torque_pair_magnitudes_match_fig3():
    """One joint, rods along x then along z: forces tau/|r| normal to each rod at its far node."""
    L1, L2, tau = 0.2, 0.5, 3.0
    q = np.array([-L1, 0.0, 0.0, 0.0, 0.0, L2])  # P1=(-L1,0), P2=(0,0), P3=(0,L2)
    f = joint_forces(q, np.array([tau]))
    n = 3
    p1 = np.array([f[0], f[n]])
    p3 = np.array([f[2], f[n + 2]])
    np.testing.assert_allclose(np.linalg.norm(p1), tau / L1, rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(p3), tau / L2, rtol=1e-14)
    assert abs(p1[0]) < 1e-14 and abs(p3[1]) < 1e-14  # normal to the rods


def test_drive_angles_follow_eq12_with_one_based_node_index_and_soft_start():
    n, A, om, th, c, a, t = 20, 1.3, 2.0, 5.25, 0.1, 1.0, 0.8
    psi0, rate = drive_angles(t, n, A, om, th, c, a, NO_HARMONICS)
    i = np.arange(2, n)
    expected = (A * np.sin(om * t + th * i) + c) * (1 - np.exp(-a * t))
    # the joints' phases follow by a rotation recurrence, whose rounding grows as the node index times 1 ulp
    np.testing.assert_allclose(psi0, expected, rtol=1e-14, atol=n * A * 2.3e-16)
    h = 1e-6
    args = (n, A, om, th, c, a, NO_HARMONICS)
    fd = (drive_angles(t + h, *args)[0] - drive_angles(t - h, *args)[0]) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-7, atol=1e-9)
    assert soft_start_factor(0.0, 1.0) == (0.0, 1.0)
    assert soft_start_factor(5.0, 0.0) == (1.0, 0.0)  # 0 switches the soft start off


def test_a_wave_with_harmonics_is_its_fourier_series_and_its_rate_the_series_derivative(rng):
    """w(phi) = A sin phi + sum_h (s_h sin h phi + c_h cos h phi) with phi = omega t + theta i + phase, summed
    directly; its rate against a central difference.  A second harmonic alone is the fundamental of twice the
    frequency and twice the phase step."""
    n, A, om, th, ph, c, a, t = 15, 0.9, 2.0, 0.7, 0.3, 0.05, 1.0, 1.7
    harmonics = rng.normal(0, 0.2, len(HARMONIC_KEYS))
    psi0, rate = travelling_wave(t, n, A, om, th, ph, c, a, harmonics)
    phi = om * t + th * np.arange(2, n) + ph
    shape = A * np.sin(phi) + harmonics[0] * np.cos(phi)
    for h in range(2, HARMONICS + 1):
        shape += harmonics[2 * h - 3] * np.sin(h * phi) + harmonics[2 * h - 2] * np.cos(h * phi)
    np.testing.assert_allclose(psi0, (shape + c) * (1 - np.exp(-a * t)), rtol=1e-13, atol=1e-14)
    h = 1e-6
    fd = (
        travelling_wave(t + h, n, A, om, th, ph, c, a, harmonics)[0]
        - travelling_wave(t - h, n, A, om, th, ph, c, a, harmonics)[0]
    ) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-7, atol=1e-8)
    second = np.zeros(len(HARMONIC_KEYS))
    second[HARMONIC_KEYS.index("sin2")] = A
    a2, r2 = travelling_wave(t, n, 0.0, om, th, ph, 0.0, a, second)
    b2, q2 = travelling_wave(t, n, A, 2 * om, 2 * th, 2 * ph, 0.0, a, NO_HARMONICS)
    np.testing.assert_allclose(a2, b2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r2, q2, rtol=1e-12, atol=1e-13)


def test_actuator_power_is_explicit_time_derivative_of_spring_energy(rng):
    n, k, t = 12, 500.0, 1.1
    q = random_chain(rng, n)
    psi = joint_angles(q)
    args = (n, 1.3, 2.0, 5.25, 0.0, 1.0, NO_HARMONICS)
    psi0, rate = drive_angles(t, *args)
    h = 1e-6
    dv_dt = spring_energy(psi, drive_angles(t + h, *args)[0], k, ANGLE) - spring_energy(
        psi, drive_angles(t - h, *args)[0], k, ANGLE
    )
    psi_rate = rng.normal(size=n - 2)  # the angle law's power does not depend on the joint's rate
    np.testing.assert_allclose(
        np.sum(actuator_power(psi, psi_rate, psi0, rate, k, 0.0, ANGLE, math.inf, 0.0)), dv_dt / (2 * h), rtol=1e-6
    )
