"""Kinematics against finite differences and closed forms."""

from __future__ import annotations

import numpy as np
from conftest import random_chain

from wormsim.kinematics import (
    constraint_bias,
    constraint_jacobian,
    constraint_rates,
    constraint_violation,
    joint_angle_rates,
    joint_angles,
    rod_angles,
    rod_angular_velocities,
    rod_length_wave,
)


def test_constraint_jacobian_matches_finite_differences(rng):
    n = 7
    q = random_chain(rng, n) + rng.normal(0, 0.01, 2 * n)  # off the constraint manifold too
    lengths = np.full(n - 1, 0.1)
    jac = constraint_jacobian(q)
    h = 1e-6
    fd = np.empty_like(jac)
    for j in range(2 * n):
        e = np.zeros(2 * n)
        e[j] = h
        fd[:, j] = (constraint_violation(q + e, lengths) - constraint_violation(q - e, lengths)) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-9)


def test_constraint_rates_and_bias_match_second_derivative_along_a_path(rng):
    """phi(t) along q(t) = q0 + v t + a t^2/2 with rheonomic rods: phi' and phi'' by finite differences."""
    n = 6
    q0 = random_chain(rng, n)
    v = rng.normal(0, 0.3, 2 * n)
    a = rng.normal(0, 2.0, 2 * n)
    base = np.full(n - 1, 0.1)
    wave = (0.2, 3.0, 0.7)

    def phi(t: float) -> np.ndarray:
        return constraint_violation(q0 + v * t + 0.5 * a * t * t, rod_length_wave(t, base, *wave)[0])

    t, h = 0.3, 1e-4
    q = q0 + v * t + 0.5 * a * t * t
    qd = v + a * t
    lengths, rates, accels = rod_length_wave(t, base, *wave)
    fd1 = (phi(t + h) - phi(t - h)) / (2 * h)
    fd2 = (phi(t + h) - 2 * phi(t) + phi(t - h)) / h**2
    np.testing.assert_allclose(constraint_rates(q, qd, lengths, rates), fd1, rtol=1e-6, atol=1e-10)
    second = constraint_jacobian(q) @ a + constraint_bias(qd, lengths, rates, accels)
    np.testing.assert_allclose(second, fd2, rtol=1e-5, atol=1e-7)


def test_rod_length_wave_is_the_travelling_wave_with_one_based_rod_index():
    base = np.array([0.1, 0.2, 0.3])
    t, eps, om, kappa = 0.7, 0.1, 2.0, 0.5
    lengths, rates, accels = rod_length_wave(t, base, eps, om, kappa)
    i = np.arange(1, 4)
    np.testing.assert_allclose(lengths, base * (1 + eps * np.sin(om * t + kappa * i)), rtol=1e-14)
    h = 1e-5
    fd = (rod_length_wave(t + h, base, eps, om, kappa)[0] - rod_length_wave(t - h, base, eps, om, kappa)[0]) / (2 * h)
    np.testing.assert_allclose(rates, fd, rtol=1e-8)
    np.testing.assert_allclose(accels, -base * eps * om**2 * np.sin(om * t + kappa * i), rtol=1e-14)


def test_joint_angles_of_known_shapes():
    # a square corner up, then a corner down: +90 deg, then -90 deg; a straight joint is 0
    x = np.array([0.0, 1.0, 1.0, 2.0, 3.0])
    z = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    psi = joint_angles(np.concatenate([x, z]))
    np.testing.assert_allclose(psi, [np.pi / 2, -np.pi / 2, 0.0], atol=1e-15)
    np.testing.assert_allclose(rod_angles(np.concatenate([x, z])), [0.0, np.pi / 2, 0.0, 0.0], atol=1e-15)
    # a fold back of 170 degrees stays in (-pi, pi] without wrap-around trouble
    ang = np.deg2rad(170.0)
    q = np.array([0.0, 1.0, 1.0 + np.cos(ang), 0.0, 0.0, np.sin(ang)])
    np.testing.assert_allclose(joint_angles(q), [ang], atol=1e-14)


def test_angular_velocities_match_finite_differences(rng):
    n = 8
    q = random_chain(rng, n, bend=1.0)
    v = rng.normal(0, 0.5, 2 * n)  # includes stretching of rods (rheonomic case)
    h = 1e-6
    fd_rod = np.unwrap([rod_angles(q + s * h * v) for s in (-1, 1)], axis=0)
    fd_rod = (fd_rod[1] - fd_rod[0]) / (2 * h)
    np.testing.assert_allclose(rod_angular_velocities(q, v), fd_rod, rtol=1e-7, atol=1e-9)
    fd_joint = (joint_angles(q + h * v) - joint_angles(q - h * v)) / (2 * h)
    np.testing.assert_allclose(joint_angle_rates(q, v), fd_joint, rtol=1e-7, atol=1e-9)
