"""Self-contact laws (wormsim.selfcontact): closest points against a brute-force search and closed forms, the
sweep against all pairs, the forces as the energy's gradient, and momentum and angular momentum kept."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from wormsim.selfcontact import candidate_pairs, segment_closest_points, self_contact_forces


def _brute_distance(p0, p1, q0, q1, samples: int = 801) -> float:
    s = np.linspace(0.0, 1.0, samples)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)))


def test_closest_points_of_known_pairs():
    x, y, z = np.eye(3)
    # crossing at right angles, 0.3 apart: the crossing points
    s, t, d = segment_closest_points(-x, x, 0.3 * z - y, 0.3 * z + y)
    assert (s, t, d) == pytest.approx((0.5, 0.5, 0.3), abs=1e-15)
    # parallel, offset by 0.2 and overlapping over half their length: any overlap point, at 0.2
    s, t, d = segment_closest_points(0 * x, x, 0.5 * x + 0.2 * y, 1.5 * x + 0.2 * y)
    assert d == pytest.approx(0.2, abs=1e-15) and 0.5 <= s <= 1.0
    # collinear and apart: end to end
    assert segment_closest_points(0 * x, x, 3 * x, 4 * x) == pytest.approx((1.0, 0.0, 2.0), abs=1e-15)
    # one end nearest the other's interior
    s, t, d = segment_closest_points(0.5 * x + 0.1 * y, 0.5 * x + 2 * y, 0 * x, x)
    assert (s, t, d) == pytest.approx((0.0, 0.5, 0.1), abs=1e-15)


def test_closest_distance_equals_a_brute_force_search(rng):
    for _ in range(200):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        if rng.random() < 0.2:  # nearly parallel ones too
            q1 = q0 + (p1 - p0) * rng.uniform(0.5, 2.0) + 1e-7 * rng.normal(size=3)
        s, t, d = segment_closest_points(p0, p1, q0, q1)
        gap = p0 + s * (p1 - p0) - q0 - t * (q1 - q0)
        assert d == pytest.approx(np.linalg.norm(gap), rel=1e-12)
        brute = _brute_distance(p0, p1, q0, q1)
        assert d <= brute + 1e-12
        assert d >= brute - 2e-3 * (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0))  # the grid's resolution


def _folded_chain(rng, n: int) -> np.ndarray:
    """A chain of ``n`` nodes curled on itself in 3-D (pos shape (3, n)), 0.1 m rods."""
    turn = np.cumsum(rng.normal(0.9, 0.4, n - 1))
    lift = rng.normal(0.0, 0.15, n - 1)
    steps = 0.1 * np.stack([np.cos(turn) * np.cos(lift), np.sin(turn) * np.cos(lift), np.sin(lift)])
    return np.concatenate([np.zeros((3, 1)), np.cumsum(steps, axis=1)], axis=1)


def test_the_sweep_finds_every_pair_within_reach_that_all_pairs_find(rng):
    for n in (5, 12, 40):
        for _ in range(10):
            pos = _folded_chain(rng, n)
            reach = 0.06
            found = {tuple(p) for p in candidate_pairs(pos, reach)}
            assert all(b >= a + 2 for a, b in found)
            for a, b in itertools.combinations(range(n - 1), 2):
                if b - a < 2:
                    continue
                d = segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])[2]
                if d <= reach:
                    assert (a, b) in found, (n, a, b, d)


def test_without_damping_the_forces_are_minus_the_gradient_of_the_contact_energy(rng):
    radius, k = 0.04, 5e3
    for _ in range(20):
        pos = _folded_chain(rng, 10)
        vel = np.zeros_like(pos)
        force = np.zeros_like(pos)
        energy = self_contact_forces(pos, vel, radius, k, 0.0, force)[0]
        if energy == 0.0:
            continue
        h = 1e-7
        numeric = np.zeros_like(pos)
        for k_dim, p in itertools.product(range(3), range(pos.shape[1])):
            for sign in (1.0, -1.0):
                moved = pos.copy()
                moved[k_dim, p] += sign * h
                numeric[k_dim, p] -= sign * self_contact_forces(moved, vel, radius, k, 0.0, np.zeros_like(pos))[0]
        numeric /= 2 * h
        np.testing.assert_allclose(force, numeric, atol=1e-6 * np.abs(force).max())


def test_contact_forces_keep_momentum_and_angular_momentum_and_damp_the_approach(rng):
    radius, k, b = 0.04, 5e3, 20.0
    touching = 0
    for _ in range(30):
        pos = _folded_chain(rng, 12)
        vel = rng.normal(0.0, 0.5, pos.shape)
        force = np.zeros_like(pos)
        energy, power, closest = self_contact_forces(pos, vel, radius, k, b, force)
        if energy == 0.0:
            assert np.all(force == 0.0)
            continue
        touching += 1
        assert closest < 2 * radius and power <= 0.0
        np.testing.assert_allclose(force.sum(axis=1), 0.0, atol=1e-9 * np.abs(force).max())
        moment = np.cross(pos.T, force.T).sum(axis=0)
        np.testing.assert_allclose(moment, 0.0, atol=1e-9 * np.abs(force).max())
    assert touching >= 10


def test_two_crossing_rods_pushed_together_feel_the_kelvin_voigt_force():
    """Rods 0 and 2 of a four-node chain (rod 1 links them) cross at right angles 5 mm apart (radius 4 mm: 3 mm
    deep) and close at 0.1 m/s: ``F = k 0.003 + b 0.1`` along z, half on each of their nodes."""
    a0, a1 = np.array([-0.05, 0.0, 0.0]), np.array([0.05, 0.0, 0.0])
    b0, b1 = np.array([0.0, -0.05, 0.005]), np.array([0.0, 0.05, 0.005])
    pos = np.stack([a0, a1, b0, b1], axis=1)  # rods 0 (a0 a1), 1 (a1 b0, the link), 2 (b0 b1)
    vel = np.zeros_like(pos)
    vel[2, 2] = vel[2, 3] = -0.1
    force = np.zeros_like(pos)
    k, b = 2e4, 30.0
    energy, power, closest = self_contact_forces(pos, vel, 0.004, k, b, force)
    push = k * 0.003 + b * 0.1
    assert closest == pytest.approx(0.005, abs=1e-15)
    np.testing.assert_allclose(force[2], [-push / 2, -push / 2, push / 2, push / 2], rtol=1e-12)
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-12)
    assert energy == pytest.approx(0.5 * k * 0.003**2) and power == pytest.approx(-b * 0.1**2)
    assert math.isfinite(energy)
