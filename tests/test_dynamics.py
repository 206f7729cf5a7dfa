"""The chain's equations of motion (eq. 18): the O(N) Schur-complement solve against a dense solve of the
hyper-matrix system, in two and three dimensions, and the planar chain as the spatial chain's special case."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import random_chain

from wormsim.contact import AIR, COULOMB, SLIP_BACKWARD, SLIP_FORWARD, SMOOTH, STICK
from wormsim.dynamics import ChainConstants, ChainInputs, chain_motion, node_accelerations
from wormsim.forces import ANGLE, joint_forces, joint_torques
from wormsim.kinematics import (
    constraint_bias,
    constraint_jacobian,
    constraint_rates,
    constraint_violation,
    joint_angle_rates,
    joint_angles,
)
from wormsim.model import DEFAULT_COMPLIANCE, planar_inputs, planar_motion
from wormsim.rods import rod_multipliers, solve_tridiagonal
from wormsim.selfcontact import WITH_SELF_CONTACT
from wormsim.spatial.geometry import start_director

CONST = ChainConstants(
    stiffness=500.0,
    damping=50.0,
    stiffness_lateral=500.0,
    damping_lateral=50.0,
    gravity=(0.0, -9.81),
    k_ground=1e5,
    b_ground=1e3,
    mu_forward=0.5,
    mu_backward=0.5,
    mu_lateral=0.5,
    mu0_forward=0.6,
    mu0_backward=0.6,
    mu0_lateral=0.6,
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


def _rod_jacobian(pos: np.ndarray) -> np.ndarray:
    """The rods' constraint Jacobian ``d phi / d q`` of node arrays (dim, N), the coordinates ordered as
    ``pos.ravel()``: row ``i`` is ``2 r_i`` at node ``i+1`` and ``-2 r_i`` at node ``i``."""
    dim, n = pos.shape
    jac = np.zeros((n - 1, dim * n))
    for i in range(n - 1):
        r = pos[:, i + 1] - pos[:, i]
        for d in range(dim):
            jac[i, d * n + i + 1] = 2.0 * r[d]
            jac[i, d * n + i] = -2.0 * r[d]
    return jac


def _dense_kkt(pos, vel, force, inv_mass, lengths, rates, accels, alpha, beta, extra_rows=()):
    """Eq. (18) with ``M``, the rods' rows and ``extra_rows`` (coordinates held at zero acceleration) solved
    densely; every array over ``ravel()``'s coordinate order."""
    size = pos.size
    jac = _rod_jacobian(pos)
    big_j = np.vstack([jac] + [np.eye(size)[[j]] for j in extra_rows])
    nc = big_j.shape[0]
    kkt = np.block([[np.diag(1.0 / inv_mass.ravel()), big_j.T], [big_j, np.zeros((nc, nc))]])
    r = np.diff(pos, axis=1)
    rd = np.diff(vel, axis=1)
    phi = np.sum(r * r, axis=0) - lengths**2
    phid = 2 * np.sum(r * rd, axis=0) - 2 * lengths * rates
    bias = 2 * np.sum(rd * rd, axis=0) - 2 * (rates**2 + lengths * accels)
    eta = -bias - 2 * alpha * phid - beta**2 * phi
    sol = np.linalg.solve(kkt, np.concatenate([force.ravel(), eta, np.zeros(len(extra_rows))]))
    return sol[:size].reshape(pos.shape), sol[size:]


@pytest.mark.parametrize("dim", [2, 3])
def test_rod_multipliers_and_accelerations_match_dense_hypermatrix_solve(rng, dim):
    n = 8
    pos = rng.normal(0, 0.01, (dim, n))
    pos[0] += 0.1 * np.arange(n)  # roughly along x, the constraints a little violated (Baumgarte at work)
    vel = rng.normal(0, 0.5, (dim, n))
    force = rng.normal(0, 10, (dim, n))
    masses = rng.uniform(1, 3, n)
    inv_mass = np.tile(1 / masses, (dim, 1))
    lengths = rng.uniform(0.09, 0.11, n - 1)
    rates = rng.normal(0, 0.01, n - 1)
    accels = rng.normal(0, 0.1, n - 1)
    inputs = ChainInputs(lengths, rates, accels, np.zeros((1, n - 2)), np.zeros((1, n - 2)))
    lam = rod_multipliers(pos, vel, force, inv_mass, inputs, CONST._replace(alpha=10.0, beta=7.0))
    acc = node_accelerations(pos, force, inv_mass, lam, np.full(n, SLIP_FORWARD), np.zeros((dim - 1, n)))
    acc_ref, lam_ref = _dense_kkt(pos, vel, force, inv_mass, lengths, rates, accels, 10.0, 7.0)
    np.testing.assert_allclose(acc, acc_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-9, atol=1e-9)
    # the accelerations satisfy the Baumgarte-stabilised constraint of eq. (17)
    if dim == 2:
        q, v = pos.ravel(), vel.ravel()
        phidd = constraint_jacobian(q) @ acc.ravel() + constraint_bias(v, lengths, rates, accels)
        target = -2 * 10.0 * constraint_rates(q, v, lengths, rates) - 49.0 * constraint_violation(q, lengths)
        np.testing.assert_allclose(phidd, target, rtol=1e-8, atol=1e-8)


def test_rod_forces_are_the_jacobian_transpose_times_the_multipliers(rng):
    n = 5
    pos = random_chain(rng, n).reshape(2, n)
    lam = rng.normal(size=n - 1)
    acc = node_accelerations(pos, np.zeros((2, n)), np.ones((2, n)), lam, np.full(n, AIR), np.zeros((1, n)))
    np.testing.assert_allclose(-acc.ravel(), constraint_jacobian(pos.ravel()).T @ lam, rtol=1e-14)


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
    motion = planar_motion(q, v, masses, planar_inputs(lengths, zeros, zeros, psi0, np.zeros(n - 2)), mode, CONST)
    # independent assembly of the applied forces, then a dense solve with x'' = 0 rows for stuck nodes
    z, zd = q[n:], v[n:]
    normal = np.where(mode != AIR, -CONST.k_ground * z - CONST.b_ground * zd, 0.0)
    sliding = np.where((mode == SLIP_FORWARD) | (mode == SLIP_BACKWARD), -CONST.mu_forward * normal * mode, 0.0)
    tau = joint_torques(
        joint_angles(q), joint_angle_rates(q, v), psi0, CONST.stiffness, CONST.damping, ANGLE, math.inf, 0.0
    )
    force = joint_forces(q, tau) + np.concatenate([sliding, normal + masses * CONST.gravity[1]])
    inv_mass = np.tile(1 / masses, (2, 1))
    acc_ref, mult = _dense_kkt(
        q.reshape(2, n), v.reshape(2, n), force.reshape(2, n), inv_mass, lengths, zeros, zeros, 10.0, 10.0, stuck
    )
    np.testing.assert_allclose(motion.acceleration, acc_ref, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(motion.friction[0, stuck], -mult[n - 1 :], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(motion.friction[0, [0, 3, 5]], sliding[[0, 3, 5]], rtol=1e-14)
    np.testing.assert_allclose(motion.normal, normal, rtol=1e-14)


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
    inputs = planar_inputs(lengths, zeros, zeros, np.zeros(n - 2), np.zeros(n - 2))
    motion = planar_motion(q, v, masses, inputs, mode, const)
    assert np.all(np.isfinite(motion.acceleration))
    assert np.max(np.abs(motion.acceleration)) < 1e-9
    # the split is indeterminate; rounding noise in phi, amplified by the tiny compliance, is all that is left
    assert np.max(np.abs(motion.friction)) < 1e-4 * 2.0 * 9.81
    np.testing.assert_allclose(motion.normal, masses * 9.81, rtol=1e-12)


@pytest.mark.parametrize(
    ("law", "radius"), [(COULOMB, 0.0), (SMOOTH, 0.0), (COULOMB, 0.03)], ids=["coulomb", "smooth", "self-contact"]
)
def test_the_planar_chain_is_the_spatial_chain_in_its_vertical_plane(rng, law, radius):
    """The planar chain's equations (rows x, z; one angle per joint; friction along x) against the spatial chain's
    (rows x, y, z; two angles per joint; friction in the ground plane) at a state in the plane y = 0 with isotropic
    friction: the same forces, accelerations, multipliers, powers and events, and nothing out of the plane."""
    n = 9
    q = random_chain(rng, n, bend=0.9)
    q[n:] += -1e-4 - 0.02 * (rng.uniform(size=n) < 0.3)  # most nodes below ground, some lifted clear
    if radius > 0:  # folded back over itself, 4 cm above: the capsules (6 cm apart at contact) press
        q[:n] = [0.0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.3, 0.2, 0.1]
        q[n:] = [-1e-4] * 5 + [0.04] * 4
    v = rng.normal(0, 0.2, 2 * n)
    z = q[n:]
    mode = np.where(z < -5e-5, np.where(v[:n] > 0, SLIP_FORWARD, SLIP_BACKWARD), AIR)
    if law == COULOMB:
        mode[np.flatnonzero(mode != AIR)[::3]] = STICK
    v[:n][mode == STICK] = 0.0
    masses = rng.uniform(1, 3, n)
    lengths = np.full(n - 1, 0.1) * rng.uniform(0.98, 1.02, n - 1)
    rates, accels = rng.normal(0, 0.01, n - 1), rng.normal(0, 0.1, n - 1)
    commands, command_rates = rng.uniform(-1, 1, (2, n - 2)), rng.normal(0, 1, (2, n - 2))
    contact = {"contact_radius": radius, "contact_stiffness": 1e4, "contact_damping": 10.0}
    contact["self_contact"] = WITH_SELF_CONTACT if radius > 0 else ()
    planar_const = CONST._replace(law=law, compliance=DEFAULT_COMPLIANCE, **contact)  # stuck nodes make rods redundant
    spatial_const = planar_const._replace(gravity=(0.0, 0.0, -9.81))
    inputs = planar_inputs(lengths, rates, accels, commands[0], command_rates[0])
    planar = planar_motion(q, v, masses, inputs, mode, planar_const)
    pos, vel = np.zeros((3, n)), np.zeros((3, n))
    pos[[0, 2]], vel[[0, 2]] = q.reshape(2, n), v.reshape(2, n)
    directors = np.tile(start_director(0.0)[:, None], (1, n - 1))
    commands[1] = command_rates[1] = 0.0  # the lateral springs at rest in the plane
    inputs = ChainInputs(lengths, rates, accels, commands, command_rates)
    spatial = chain_motion(pos, vel, directors, masses, inputs, mode, spatial_const)
    tol = {"rtol": 1e-10, "atol": 1e-10}
    np.testing.assert_allclose(spatial.acceleration[[0, 2]], planar.acceleration, **tol)
    np.testing.assert_allclose(spatial.acceleration[1], 0.0, atol=1e-10)
    np.testing.assert_allclose(spatial.multipliers, planar.multipliers, **tol)
    np.testing.assert_allclose(spatial.normal, planar.normal, **tol)
    np.testing.assert_allclose(spatial.friction[0], planar.friction[0], **tol)
    np.testing.assert_allclose(spatial.friction[1], 0.0, atol=1e-10)
    np.testing.assert_allclose(spatial.angles[0], planar.angles[0], **tol)
    np.testing.assert_allclose(spatial.angles[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(spatial.actuator[0], planar.actuator[0], **tol)
    np.testing.assert_allclose(spatial.power, planar.power, **tol)
    # contact events alike; a stuck node's margin in the planar scale |F| - mu0 F_n, the spatial |F| / mu0 - F_n
    np.testing.assert_allclose(spatial.events[:n], planar.events[:n], **tol)
    held = np.flatnonzero(mode == STICK)
    np.testing.assert_allclose(spatial.events[n + held] * CONST.mu0_forward, planar.events[n + held], **tol)
    assert law == SMOOTH or held.size > 0
    if radius > 0:  # the capsules press: the normal power is more than the ground's
        assert abs(planar.power[2] - np.sum(planar.normal * v[n:])) > 1e-3
