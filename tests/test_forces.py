"""Joint forces are the gradient of the spring potential; the drive follows eqs. (12, 19)."""

from __future__ import annotations

import numpy as np
from conftest import random_chain

from wormsim.forces import (
    ANGLE,
    actuator_power,
    drive_angles,
    joint_forces,
    joint_torques,
    soft_start_factor,
    spring_energy,
)
from wormsim.kinematics import joint_angle_rates, joint_angles


def test_spring_forces_are_minus_gradient_of_potential(rng):
    n, k = 9, 500.0
    q = random_chain(rng, n, bend=0.9)
    psi0 = rng.uniform(-1, 1, n - 2)

    def potential(qq: np.ndarray) -> float:
        return spring_energy(joint_angles(qq), psi0, k, ANGLE)

    forces = joint_forces(q, joint_torques(joint_angles(q), np.zeros(n - 2), psi0, k, 0.0, ANGLE))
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

    forces = joint_forces(q, joint_torques(np.zeros(n - 2), joint_angle_rates(q, v), np.zeros(n - 2), 0.0, b, ANGLE))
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
    psi0, rate = drive_angles(t, n, A, om, th, c, a)
    i = np.arange(2, n)
    expected = (A * np.sin(om * t + th * i) + c) * (1 - np.exp(-a * t))
    # the joints' phases follow by a rotation recurrence, whose rounding grows as the node index times 1 ulp
    np.testing.assert_allclose(psi0, expected, rtol=1e-14, atol=n * A * 2.3e-16)
    h = 1e-6
    fd = (drive_angles(t + h, n, A, om, th, c, a)[0] - drive_angles(t - h, n, A, om, th, c, a)[0]) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-7, atol=1e-9)
    assert soft_start_factor(0.0, 1.0) == (0.0, 1.0)
    assert soft_start_factor(5.0, 0.0) == (1.0, 0.0)  # 0 switches the soft start off


def test_actuator_power_is_explicit_time_derivative_of_spring_energy(rng):
    n, k, t = 12, 500.0, 1.1
    q = random_chain(rng, n)
    psi = joint_angles(q)
    args = (n, 1.3, 2.0, 5.25, 0.0, 1.0)
    psi0, rate = drive_angles(t, *args)
    h = 1e-6
    dv_dt = spring_energy(psi, drive_angles(t + h, *args)[0], k, ANGLE) - spring_energy(
        psi, drive_angles(t - h, *args)[0], k, ANGLE
    )
    psi_rate = rng.normal(size=n - 2)  # the angle law's power does not depend on the joint's rate
    np.testing.assert_allclose(np.sum(actuator_power(psi, psi_rate, psi0, rate, k, ANGLE)), dv_dt / (2 * h), rtol=1e-6)
