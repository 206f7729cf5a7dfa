"""Self-contact (wormsim.selfcontact, body.radius): the laws (closest points against a brute-force search and
closed forms, the sweep against all pairs, the forces as the energy's gradient, momentum and angular momentum
kept, the fast integrators' linearly implicit form) and runs (an elastic and a damped bounce, gaits that pass
through themselves at radius 0 and not at 2 cm, the energy balance) of the reference integrator and of the fast
ones against it."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np
import pytest

from wormsim import Params, simulate
from wormsim.cli import main
from wormsim.forces import NO_HARMONICS, travelling_wave
from wormsim.selfcontact import (
    TOUCH_ROWS,
    add_self_contact,
    candidate_pairs,
    correct_self_contact,
    pair_capacity,
    rod_bounds,
    segment_closest_points,
    self_contact_forces,
    sort_along,
    sweep_axis,
)
from wormsim.simulate import simulate_metrics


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
        energy, power, closest, _ = self_contact_forces(pos, vel, radius, k, b, force)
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
    energy, power, closest, touching = self_contact_forces(pos, vel, 0.004, k, b, force)
    assert touching == 1
    push = k * 0.003 + b * 0.1
    assert closest == pytest.approx(0.005, abs=1e-15)
    np.testing.assert_allclose(force[2], [-push / 2, -push / 2, push / 2, push / 2], rtol=1e-12)
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-12)
    assert energy == pytest.approx(0.5 * k * 0.003**2) and power == pytest.approx(-b * 0.1**2)
    assert math.isfinite(energy)


def test_the_fast_form_is_the_pairs_own_implicit_step_and_keeps_no_state_but_the_order(rng):
    """With the step's ``c`` the push is ``(k d + b v) / (1 + c (b + c k) w)`` (the crossing rods above, ``w =
    4 (1/2)^2 / m``): the Kelvin-Voigt force at the depth and the rate it leaves the pair with, ``g'+ = g' + c w F``
    and ``g+ = g + c (g'+ - g')``.  The broad phase's order, stale or reversed, is sorted back, and the forces do
    not depend on it."""
    a0, a1 = np.array([-0.05, 0.0, 0.0]), np.array([0.05, 0.0, 0.0])
    b0, b1 = np.array([0.0, -0.05, 0.005]), np.array([0.0, 0.05, 0.005])
    pos = np.stack([a0, a1, b0, b1], axis=1)
    vel = np.zeros_like(pos)
    vel[2, 2] = vel[2, 3] = -0.1
    k, b, c, m = 2e4, 30.0, 2e-3, 0.2
    inv_mass = np.full(4, 1 / m)
    force = np.zeros_like(pos)
    bounds, order, pairs = np.empty((6, 3)), np.array([2, 1, 0]), np.empty((2, pair_capacity(4)), dtype=np.int64)
    touching = np.empty((TOUCH_ROWS, pair_capacity(4)))
    sums = add_self_contact(pos, vel, inv_mass, 0.004, k, b, c, bounds, order, np.full(1, -1), pairs, touching, force)
    assert sums.touching == 1
    push = (k * 0.003 + b * 0.1) / (1 + c * (b + c * k) * 1 / m)
    np.testing.assert_allclose(force[2], [-push / 2, -push / 2, push / 2, push / 2], rtol=1e-12)
    rate_after = -0.1 + c * push / m  # the gap's rate: the approach slowed by the push on w
    depth_after = 0.003 - c * (rate_after + 0.1)  # the depth at the rate the push leaves
    assert push == pytest.approx(k * depth_after - b * rate_after, rel=1e-12)
    for _ in range(20):
        pos = _folded_chain(rng, 15)
        order = rng.permutation(14)
        fresh = np.zeros_like(pos)
        stale = np.zeros_like(pos)
        vel = rng.normal(0.0, 0.5, pos.shape)
        self_contact_forces(pos, vel, 0.04, 5e3, 20.0, fresh)
        bounds = np.empty((6, 14))
        pairs = np.empty((2, pair_capacity(15)), dtype=np.int64)
        axis = np.array([rng.integers(-1, 2)])
        touching = np.empty((TOUCH_ROWS, pair_capacity(15)))
        add_self_contact(pos, vel, np.ones(15), 0.04, 5e3, 20.0, 0.0, bounds, order, axis, pairs, touching, stale)
        np.testing.assert_allclose(stale, fresh, rtol=1e-13, atol=1e-13)
        rod_bounds(pos, bounds)
        assert np.all(np.diff(bounds[axis[0], order]) >= 0)
        reversed_order = order[::-1].copy()
        sort_along(bounds, 1 - axis[0], reversed_order)
        assert np.all(np.diff(bounds[1 - axis[0], reversed_order]) >= 0)


@pytest.mark.parametrize("heavier", [1.0, 3.0])
def test_corrections_at_the_solved_state_converge_to_the_implicit_push(heavier):
    """The crossing rods' four nodes free, of mass ``heavier`` times the mass the push was made with: a step's
    solve (``v+ = vh + c F / m``, ``q+ = qh + c v+``) and corrections (:func:`correct_self_contact`) repeated
    converge to the push implicit with the true inertia, ``(k d + b v) / (1 + c (b + c k) w_true)``, from below and
    without overshoot; with the inertia the push was made with it is that push at once."""
    a0, a1 = np.array([-0.05, 0.0, 0.0]), np.array([0.05, 0.0, 0.0])
    b0, b1 = np.array([0.0, -0.05, 0.005]), np.array([0.0, 0.05, 0.005])
    pos = np.stack([a0, a1, b0, b1], axis=1)  # the step's landing without forces, qh + c vh
    vel = np.zeros_like(pos)
    vel[2, 2] = vel[2, 3] = -0.1  # vh
    k, b, c, m, radius = 2e4, 30.0, 2e-3, 0.2, 0.004
    force = np.zeros_like(pos)
    bounds, pairs = np.empty((6, 3)), np.empty((2, pair_capacity(4)), dtype=np.int64)
    touching = np.empty((TOUCH_ROWS, pair_capacity(4)))
    add_self_contact(
        pos, vel, np.full(4, 1 / m), radius, k, b, c, bounds, np.arange(3), np.full(1, -1), pairs, touching, force
    )
    true_mass = heavier * m
    exact = (k * 0.003 + b * 0.1) / (1 + c * (b + c * k) * 1 / true_mass)
    pushes = [touching[3, 0]]
    for _ in range(60):
        v_new = vel + c * force / true_mass
        change = correct_self_contact(pos + c * (v_new - vel), v_new, radius, k, b, c, pairs, touching, 1, force)
        pushes.append(touching[3, 0])
        if change < 1e-12:
            break
    assert pushes[-1] == pytest.approx(exact, rel=1e-10)
    assert np.all(np.diff(pushes) >= -1e-12 * exact)  # heavier: the push rises to it monotonically, from below
    assert max(pushes) <= exact * (1 + 1e-12)
    assert len(pushes) <= (2 if heavier == 1.0 else 60)


def test_the_sweep_runs_along_the_body_s_longer_extent_with_hysteresis(rng):
    """A chain turned by 90 degrees about z is swept along y and finds the same pairs; the axis changes only when
    the other spread is 1.25 times the current one's."""
    for _ in range(10):
        pos = _folded_chain(rng, 20)
        pos[0] *= 3.0  # longer along x
        turned = np.stack([-pos[1], pos[0], pos[2]])
        bounds = np.empty((6, 19))
        rod_bounds(pos, bounds)
        assert sweep_axis(bounds, -1) == 0
        rod_bounds(turned, bounds)
        assert sweep_axis(bounds, -1) == 1
        assert {tuple(p) for p in candidate_pairs(turned, 0.06)} == {tuple(p) for p in candidate_pairs(pos, 0.06)}
    straight = np.zeros((3, 5))
    for ratio, stays in ((1.2, True), (1.3, False)):
        straight[0], straight[1] = np.arange(5.0), ratio * np.arange(5.0)
        rod_bounds(straight, bounds[:, :4])
        assert sweep_axis(bounds[:, :4], 0) == (0 if stays else 1)
        assert sweep_axis(bounds[:, :4], -1) == 1


# ---- runs: the reference integrator, and the fast ones against it ----


RADIUS = 0.02


def _min_distance(result) -> float:
    """The smallest distance between rods that share no node over the saved samples (all pairs)."""
    n = result.n_nodes
    y = result.lateral.y if result.lateral is not None else np.zeros_like(result.x)
    best = math.inf
    for k in range(result.t.size):
        pos = np.stack([result.x[k], y[k], result.z[k]])
        for a in range(n - 1):
            for b in range(a + 2, n - 1):
                best = min(best, segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])[2])
    return best


def _scissors(damping: float, integrator: str = "reference", stiffness: float = 2e4, dt: float = 4e-3):
    """A free chain of 8 nodes in flight (no gravity, no joints) bent into a C whose halves turn about the middle
    node towards each other: its ends meet and bounce."""
    n, length = 8, 0.1
    phi = np.linspace(0.6, 2 * np.pi - 0.6, n)
    arc = length / (2 * np.sin((phi[1] - phi[0]) / 2))
    x, z = arc * np.cos(phi), 1.0 + arc * np.sin(phi)
    mid, spin = n // 2, 3.0
    sense = np.sign(np.arange(n) - mid)
    vx, vz = sense * spin * (z - z[mid]), -sense * spin * (x - x[mid])
    params = Params().updated(
        {
            "body.N": n,
            "body.L": length,
            "body.m": 0.5,
            "body.radius": RADIUS,
            "body.contact_stiffness": stiffness,
            "body.contact_damping": damping,
            "joints.k": 0.0,
            "joints.b": 0.0,
            "drive.A": 0.0,
            "run.g": 0.0,
            "run.t_end": 1.0,
            "run.t_settle": 0.5,
            "run.output_dt": 0.002,
            "solver.integrator": integrator,
            "solver.rtol": 1e-10,
            "solver.atol": 1e-13,
            "solver.dt": dt,
            "solver.check": False,
        }
    )
    return simulate(params, y0=np.concatenate([x, z, vx, vz]))


def _momentum(r, m: float = 0.5) -> np.ndarray:
    n = r.n_nodes
    return m * np.stack([r.qd[:, :n].sum(axis=1), r.qd[:, n:].sum(axis=1)])


def test_a_free_chain_whose_ends_meet_bounces_elastically_and_keeps_its_momentum():
    r = _scissors(damping=0.0)
    kinetic = r.kinetic_energy
    assert kinetic.min() < 0.9 * kinetic[0]  # the ends met: a sixth of the energy was in the contact
    assert kinetic[-1] == pytest.approx(kinetic[0], rel=1e-6)  # and came back
    assert 0.8 * 2 * RADIUS < _min_distance(r) < 2 * RADIUS
    momentum = _momentum(r)
    np.testing.assert_allclose(momentum - momentum[:, :1], 0.0, atol=1e-12)
    n = r.n_nodes
    spin = 0.5 * (r.z * r.qd[:, :n] - r.x * r.qd[:, n:]).sum(axis=1)  # about y
    np.testing.assert_allclose(spin, spin[0], rtol=1e-8)


def test_the_fast_integrator_s_bounce_is_stable_far_past_the_explicit_limit_and_converges_at_first_order():
    """At 50 times the stiffness (``h sqrt(k / m) = 5.7`` at 4 ms, where an explicit contact force blows up) the
    fast step's bounce stays bounded, keeps the momentum and the capsules apart; at the stiffness above the
    elastic bounce's energy error falls as the step (first order: the contact force is explicit but for its own
    pair's implicit part, :func:`wormsim.selfcontact.add_self_contact`)."""
    stiff = _scissors(0.0, "fast", stiffness=1e6)
    kinetic = stiff.kinetic_energy
    # bounded (an explicit force would grow by h sqrt(k / m) per step); measured: up to 1.042, 0.75 at the end
    assert kinetic.min() < 0.9 * kinetic[0] and kinetic.max() < 1.1 * kinetic[0] and kinetic[-1] < kinetic[0]
    momentum = _momentum(stiff)
    np.testing.assert_allclose(momentum - momentum[:, :1], 0.0, atol=1e-12)
    assert 0.9 * 2 * RADIUS < _min_distance(stiff) < 2 * RADIUS
    errors = []
    for dt in (1e-3, 2.5e-4):
        kinetic = _scissors(0.0, "fast", dt=dt).kinetic_energy
        errors.append(abs(kinetic[-1] / kinetic[0] - 1.0))
    assert errors[1] < 0.01 and errors[0] / errors[1] > 3.0  # measured: 2.2 %, 0.56 %


def test_a_damped_bounce_loses_the_work_of_the_contact_s_dampers():
    r = _scissors(damping=40.0)
    lost = r.kinetic_energy[0] - r.kinetic_energy[-1]
    contact_work = r.work[-1, 2]  # the contact forces' work, counted with the ground's
    assert lost > 0.01 * r.kinetic_energy[0]
    assert contact_work == pytest.approx(-lost, rel=1e-6)


GAITS = [
    {"body.N": 10, "drive.theta": 5.75, "run.t_end": 6.0, "run.t_settle": 2.0},
    {
        "body.N": 10,
        "drive.A": 0.0,
        "drive.omega": 3.0,
        "drive_lateral.A": 1.5,
        "drive_lateral.theta": 0.6,
        "run.t_end": 3.0,
        "run.t_settle": 1.0,
    },
]


@pytest.mark.parametrize("updates", GAITS, ids=["planar folding worm", "spatial curling snake"])
def test_a_gait_that_passes_through_itself_does_not_with_a_radius(updates):
    """At radius 0 the chain's rods cross (distance 0); at 2 cm they stay at least 0.8 of 2r apart (the
    Kelvin-Voigt contact yields a few mm at the ground's stiffness), and the energy balance closes."""
    base = Params().updated({**updates, "run.output_dt": 0.01, "solver.integrator": "reference"})
    assert _min_distance(simulate(base)) < 1e-3
    thick = _thick_run(tuple(updates.items()), "reference")
    assert _min_distance(thick) > 0.8 * 2 * RADIUS
    assert _balance_residual(thick) < 1e-4


@functools.cache
def _thick_run(updates: tuple, integrator: str, dt: float = 4e-3):
    """A gait at radius 2 cm (cached: the reference runs serve two tests)."""
    params = Params().updated(
        {**dict(updates), "run.output_dt": 0.01, "body.radius": RADIUS, "solver.integrator": integrator}
    )
    return simulate(params.updated({"solver.dt": dt}) if integrator == "fast" else params)


def _balance_residual(r) -> float:
    """The energy balance's largest residual over the run, relative to the largest work."""
    work = r.work[:, 0] + r.work[:, 1] + r.work[:, 2] + r.work[:, 3]
    energy = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    return float(np.abs(work - (energy - energy[0])).max() / np.abs(r.work).max())


@pytest.mark.parametrize("updates", GAITS, ids=["planar folding worm", "spatial curling snake"])
def test_the_fast_integrators_keep_a_thick_body_apart_and_approach_the_reference(updates):
    """The fast integrators (planar, spatial) on the gaits above: the capsules kept apart, the mean speed within
    1e-3 m/s of the reference integrator's at the default check of its step (measured: 1.6e-4 and 4.7e-4 m/s),
    the error falling to under a fifth at a sixteenth of the step (measured: 0.096 and 0.125, near the first
    order's 1/16), the smallest distance within 0.5 mm of the reference's (measured: 0.04 mm), and the energy
    balance closing to the steps' own error."""
    key = tuple(updates.items())
    reference = _thick_run(key, "reference").metrics.mean_speed
    fast = _thick_run(key, "fast")
    assert _min_distance(fast) > 0.8 * 2 * RADIUS
    error = abs(fast.metrics.mean_speed - reference)
    assert error < 1e-3
    fine = _thick_run(key, "fast", 2.5e-4)
    assert abs(fine.metrics.mean_speed - reference) < 0.2 * error  # measured: 0.096 (worm), 0.125 (snake)
    # the contact implicit with the rest of the step: the capsules as deep in each other as in the reference
    assert _min_distance(fast) == pytest.approx(_min_distance(_thick_run(key, "reference")), abs=5e-4)
    assert _balance_residual(fast) < 3e-4  # measured: 6e-5, 1.0e-4


def test_a_negative_radius_is_refused_with_one_line_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--set", "body.radius=-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "body.radius = -1.0: must be >= 0" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_controlled_run_carries_the_broad_phase_across_the_controller_s_calls():
    """The folding worm at 2 cm, its wave given by a controller called at every step (implicit Euler, the step
    each call restarts with): the open-loop run to rounding, so the sweep's order and the contact carry over from
    call to call (:mod:`wormsim.control`); the contact changes the run (against radius 0)."""
    base = Params().updated({**GAITS[0], "body.radius": RADIUS, "solver.order": 1, "solver.check": False})
    h, d = base.solver.dt, base.drive

    def ahead(state):
        return travelling_wave(state.t + h, 10, d.A, d.omega, d.theta, 0.0, d.c, d.soft_start, NO_HARMONICS)[0]

    open_loop = simulate_metrics(base)
    closed = simulate_metrics(base, controller=ahead, control_dt=h)
    assert closed.mean_speed == pytest.approx(open_loop.mean_speed, rel=1e-11)
    assert (closed.stick_events, closed.slip_events) == (open_loop.stick_events, open_loop.slip_events)
    assert abs(simulate_metrics(base.updated({"body.radius": 0.0})).mean_speed - open_loop.mean_speed) > 0.01


def test_only_a_body_with_a_radius_carries_the_self_contact_in_its_constants_type():
    """The planar model's constants say by their type whether the self-contact's code is compiled: a body with a
    contact radius carries ``WITH_SELF_CONTACT``, one without carries nothing (and its forces are those of a body
    whose radius is zero, to the last bit)."""
    from wormsim.model import WormModel
    from wormsim.selfcontact import WITH_SELF_CONTACT

    thick = WormModel.from_params(Params().updated({"body.N": 6, "body.radius": 0.02}))
    thin = WormModel.from_params(Params().updated({"body.N": 6}))
    assert thick.const.self_contact == WITH_SELF_CONTACT and thin.const.self_contact == ()
    y = thin.initial_state()
    mode = np.zeros(6, dtype=np.int64)
    carried = thin.const._replace(self_contact=WITH_SELF_CONTACT)  # the code compiled, the radius still zero
    a = thin.motion(0.3, y, mode).acceleration
    b = dataclasses.replace(thin, const=carried).motion(0.3, y, mode).acceleration
    np.testing.assert_array_equal(a, b)
