"""The O(N) Schur-complement solve against a dense solve of the hyper-matrix system (eq. 18)."""

from __future__ import annotations

import math

import numpy as np
from conftest import random_chain

from wormsim.contact import AIR, COULOMB, SLIP_BACKWARD, SLIP_FORWARD, STICK
from wormsim.dynamics import (
    ModelConstants,
    constrained_accelerations,
    constraint_forces,
    equations_of_motion,
    solve_tridiagonal,
)
from wormsim.forces import ANGLE, joint_forces, joint_torques
from wormsim.kinematics import (
    constraint_bias,
    constraint_jacobian,
    constraint_rates,
    constraint_violation,
    joint_angle_rates,
    joint_angles,
)
from wormsim.model import DEFAULT_COMPLIANCE

CONST = ModelConstants(
    stiffness=500.0,
    damping=50.0,
    gravity=(0.0, -9.81),
    k_ground=1e5,
    b_ground=1e3,
    mu=0.5,
    mu0=0.6,
    v_eps=1e-3,
    alpha=10.0,
    beta=10.0,
    law=COULOMB,
    compliance=0.0,
)


def test_thomas_solve_matches_dense(rng):
    n = 30
    diag = rng.uniform(2, 3, n)
    off = rng.uniform(-0.9, 0.9, n - 1)
    lower = np.concatenate([[0.0], off])
    upper = np.concatenate([off, [0.0]])
    rhs = rng.normal(size=n)
    dense = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
    np.testing.assert_allclose(solve_tridiagonal(lower, diag, upper, rhs), np.linalg.solve(dense, rhs), rtol=1e-12)


def _dense_kkt(q, v, force, inv_mass, lengths, rates, accels, alpha, beta, extra_rows=()):
    n2 = q.size
    jac = constraint_jacobian(q)
    rows = [jac] + [np.eye(n2)[[j]] for j in extra_rows]
    big_j = np.vstack(rows)
    m = np.diag(1.0 / inv_mass)
    nc = big_j.shape[0]
    kkt = np.block([[m, big_j.T], [big_j, np.zeros((nc, nc))]])
    eta = (
        -constraint_bias(v, lengths, rates, accels)
        - 2 * alpha * constraint_rates(q, v, lengths, rates)
        - beta**2 * constraint_violation(q, lengths)
    )
    rhs = np.concatenate([force, eta, np.zeros(len(extra_rows))])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:n2], sol[n2:]


def test_constrained_accelerations_match_dense_hypermatrix_solve(rng):
    n = 8
    q = random_chain(rng, n) + rng.normal(0, 1e-3, 2 * n)  # violated constraints exercise Baumgarte
    v = rng.normal(0, 0.5, 2 * n)
    force = rng.normal(0, 10, 2 * n)
    masses = rng.uniform(1, 3, n)
    inv_mass = np.concatenate([1 / masses, 1 / masses])
    lengths = rng.uniform(0.09, 0.11, n - 1)
    rates = rng.normal(0, 0.01, n - 1)
    accels = rng.normal(0, 0.1, n - 1)
    acc, lam = constrained_accelerations(q, v, force, inv_mass, lengths, rates, accels, 10.0, 7.0, 0.0)
    acc_ref, lam_ref = _dense_kkt(q, v, force, inv_mass, lengths, rates, accels, 10.0, 7.0)
    np.testing.assert_allclose(acc, acc_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-9, atol=1e-9)
    # the accelerations satisfy the Baumgarte-stabilised constraint of eq. (17)
    phidd = constraint_jacobian(q) @ acc + constraint_bias(v, lengths, rates, accels)
    target = -2 * 10.0 * constraint_rates(q, v, lengths, rates) - 49.0 * constraint_violation(q, lengths)
    np.testing.assert_allclose(phidd, target, rtol=1e-8, atol=1e-8)


def test_static_friction_of_stuck_nodes_is_the_multiplier_of_the_hold(rng):
    n = 6
    q = random_chain(rng, n)
    q[n:] += -2e-4  # below ground
    v = rng.normal(0, 0.2, 2 * n)
    stuck = [1, 4]
    for j in stuck:
        v[j] = 0.0
    mode = np.array([SLIP_FORWARD, STICK, AIR, SLIP_BACKWARD, STICK, SLIP_FORWARD])
    masses = np.full(n, 2.0)
    lengths = np.full(n - 1, 0.1)
    zeros = np.zeros(n - 1)
    psi0 = rng.uniform(-1, 1, n - 2)
    motion = equations_of_motion(q, v, masses, lengths, zeros, zeros, psi0, np.zeros(n - 2), mode, CONST)
    # independent assembly of the applied forces, then a dense solve with x'' = 0 rows for stuck nodes
    z, zd = q[n:], v[n:]
    normal = np.where(mode != AIR, -CONST.k_ground * z - CONST.b_ground * zd, 0.0)
    sliding = np.where((mode == SLIP_FORWARD) | (mode == SLIP_BACKWARD), -CONST.mu * normal * mode, 0.0)
    tau = joint_torques(
        joint_angles(q), joint_angle_rates(q, v), psi0, CONST.stiffness, CONST.damping, ANGLE, math.inf, 0.0
    )
    force = joint_forces(q, tau) + np.concatenate([sliding, normal + masses * CONST.gravity[1]])
    inv_mass = np.concatenate([1 / masses, 1 / masses])
    acc_ref, mult = _dense_kkt(q, v, force, inv_mass, lengths, zeros, zeros, CONST.alpha, CONST.beta, stuck)
    np.testing.assert_allclose(motion.acceleration, acc_ref, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(motion.friction[stuck], -mult[n - 1 :], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(motion.friction[[0, 3, 5]], sliding[[0, 3, 5]], rtol=1e-14)
    np.testing.assert_allclose(motion.normal, normal, rtol=1e-14)


def test_constraint_forces_are_jacobian_transpose_times_multipliers(rng):
    n = 5
    q = random_chain(rng, n)
    lam = rng.normal(size=n - 1)
    np.testing.assert_allclose(constraint_forces(q, lam), constraint_jacobian(q).T @ lam, rtol=1e-14)


def test_flat_worm_fully_stuck_is_solved_as_least_squares_not_singular():
    """Rods redundant with the stick constraints: finite, minimal friction, no vertical acceleration."""
    n = 20
    q = np.concatenate([0.1 * np.arange(n), np.full(n, -2.0 * 9.81 / 1e5)])
    v = np.zeros(2 * n)
    masses = np.full(n, 2.0)
    lengths = np.full(n - 1, 0.1)
    zeros = np.zeros(n - 1)
    const = CONST._replace(compliance=DEFAULT_COMPLIANCE)
    mode = np.full(n, STICK)
    motion = equations_of_motion(q, v, masses, lengths, zeros, zeros, np.zeros(n - 2), np.zeros(n - 2), mode, const)
    assert np.all(np.isfinite(motion.acceleration))
    assert np.max(np.abs(motion.acceleration)) < 1e-9
    # the split is indeterminate; rounding noise in phi, amplified by the tiny compliance, is all that is left
    assert np.max(np.abs(motion.friction)) < 1e-4 * 2.0 * 9.81
    np.testing.assert_allclose(motion.normal, masses * 9.81, rtol=1e-12)
