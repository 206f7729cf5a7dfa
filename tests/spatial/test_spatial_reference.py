"""The spatial model in the reference integrator: the planar special case, symmetries, the energy balance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import assert_metrics_match_samples, pushed

from wormsim import Params, simulate, simulate_metrics
from wormsim.model import WormModel
from wormsim.solvers.base import window_start
from wormsim.solvers.reference import integrate
from wormsim.spatial.model import STOP_SPEED
from wormsim.spatial.worm import SpatialWorm

TIGHT = {"solver.integrator": "reference", "solver.rtol": 1e-9, "solver.atol": 1e-12}
SNAKE = {
    "body.N": 8,
    "drive.A": 0.0,
    "drive.omega": math.pi,
    "drive_lateral.A": 0.6,
    "drive_lateral.theta": 2 * math.pi / 7,
    "joints.k_lateral": 800.0,
    "joints.b_lateral": 5.0,
    "ground.mu": 0.11,
    "ground.mu0": 0.11,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "ground.friction": "smooth",
    "ground.v_eps": 1e-3,
    "run.t_end": 2.0,
    "run.t_settle": 1.0,
    "solver.integrator": "reference",
}


def _run(model, params: Params):
    run = params.run
    ws = window_start(run.t_end, run.settling_time, params.drive.omega)
    s = params.solver
    return integrate(model, model.initial_state(), run.t_end, np.zeros(0), ws, rtol=s.rtol, atol=s.atol), ws


def test_the_planar_worm_is_the_spatial_model_s_special_case():
    """A planar gait run through the spatial model stays in its plane and moves as the planar model does."""
    p = Params().updated({"body.N": 8, "ground.friction": "smooth", "run.t_end": 2.0, "run.t_settle": 0.5, **TIGHT})
    planar, ws = _run(WormModel.from_params(p), p)
    spatial, _ = _run(SpatialWorm.from_params(p), p)
    n = 8
    assert np.all(spatial.y_end[n : 2 * n] == 0.0) and np.all(spatial.y_end[4 * n : 5 * n] == 0.0)  # y, y'
    span = p.run.t_end - ws
    v_planar = (planar.com_end - planar.com_window_start) / span
    v_spatial = (spatial.com_end - spatial.com_window_start) / span
    assert abs(v_planar) > 0.01
    assert v_spatial == pytest.approx(v_planar, rel=1e-7)
    assert spatial.contact_switches == planar.contact_switches
    np.testing.assert_allclose(spatial.work_end, planar.work_end, rtol=1e-6, atol=1e-9)


def test_a_rotated_start_heading_rotates_the_motion_and_nothing_else():
    base = Params().updated({**SNAKE, **TIGHT})
    heading = 0.7
    straight = simulate(base)
    turned = simulate(base.updated({"body.heading": heading}))
    m0, m1 = straight.metrics, turned.metrics
    assert m1.mean_ground_speed == pytest.approx(m0.mean_ground_speed, rel=1e-7)
    assert m1.actuator_work == pytest.approx(m0.actuator_work, rel=1e-7)
    c, s = math.cos(heading), math.sin(heading)
    x0, y0 = straight.x[-1], straight.lateral.y[-1]
    np.testing.assert_allclose(turned.x[-1], c * x0 - s * y0, atol=1e-8)
    np.testing.assert_allclose(turned.lateral.y[-1], s * x0 + c * y0, atol=1e-8)
    np.testing.assert_allclose(turned.z, straight.z, atol=1e-9)


def test_a_mirrored_lateral_wave_mirrors_the_motion_in_y():
    base = Params().updated(SNAKE)
    right = simulate(base)
    left = simulate(base.updated({"drive_lateral.A": -SNAKE["drive_lateral.A"]}))
    assert abs(right.metrics.mean_lateral_speed) > 1e-4  # it does drift sideways
    assert left.metrics.mean_lateral_speed == pytest.approx(-right.metrics.mean_lateral_speed, rel=1e-6)
    assert left.metrics.mean_speed == pytest.approx(right.metrics.mean_speed, rel=1e-6)
    np.testing.assert_allclose(left.lateral.y, -right.lateral.y, atol=1e-8)
    np.testing.assert_allclose(left.lateral.psi_lateral, -right.lateral.psi_lateral, atol=1e-7)


def test_the_energy_balance_closes_in_three_dimensions():
    """Change of T + V_gravity + V_springs (both bending planes) = work of muscles, dampers, ground and friction.

    The run's metrics against its samples (every 1 ms): the window's speeds to rounding; the actuators' net and
    positive works, integrated with the state, within 1e-5 of the sampled powers' trapezoidal integrals
    (measured: 1.5e-6), and the negative work they leave (0.73 J) within 1e-4 (measured: 2e-6)."""
    params = Params().updated({**SNAKE, "drive.A": 0.2, "drive.theta": 1.0, "run.t_end": 1.5, **TIGHT})
    r = simulate(params.updated({"run.output_dt": 1e-3}))
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert r.work[-1, 0] > 1.0 and np.abs(r.lateral.y).max() > 0.01
    assert np.abs(residual).max() < 1e-6 * np.abs(r.work).max()
    assert_metrics_match_samples(r, work_rtol=1e-5, negative_rtol=1e-4, negative_floor=0.1)
    bare = simulate_metrics(params)
    untimed = {"wall_time_s": 0.0, "load_time_s": 0.0}
    assert dataclasses.replace(bare, **untimed) == dataclasses.replace(r.metrics, **untimed)


SLIDE = {
    "body.N": 6,
    "drive.A": 0.0,
    "ground.mu": 0.3,
    "ground.mu0": 0.4,
    "ground.mu_backward": 0.5,
    "ground.mu_lateral": 0.6,
    "ground.friction": "stickslip",
    "run.t_end": 1.0,
    "run.t_settle": 0.0,
    **TIGHT,
}


@pytest.mark.parametrize(
    "direction, kinetic, static",
    [((1.0, 0.0), 0.3, 0.4), ((-1.0, 0.0), 0.5, 0.5 * 0.4 / 0.3), ((0.0, 1.0), 0.6, 0.6 * 0.4 / 0.3)],
    ids=["forward", "backward", "across"],
)
def test_a_straight_body_pushed_sticks_below_its_static_threshold_and_slides_as_the_closed_form_above(
    direction, kinetic, static
):
    """A uniform force F on every node: at rest below mu0 M g; above, T = t^2 / (2M) (|F| - mu_k M g)^2 (from the
    release speed STOP_SPEED: T = M (STOP_SPEED + a t)^2 / 2 with a = |F| / M - mu_k g)."""
    p = Params().updated(SLIDE)
    n, m, g = 6, 2.0, 9.81
    for share, moves in ((0.97 * static, False), (1.03 * static, True)):
        push = (share * m * g * direction[0], share * m * g * direction[1])
        worm = pushed(SpatialWorm.from_params(p), push)
        traj = integrate(worm, worm.initial_state(), 1.0, np.linspace(0.0, 1.0, 11), 0.0, rtol=1e-10, atol=1e-12)
        v = traj.y[:, 3 * n : 5 * n]
        kinetic_energy = 0.5 * m * np.sum(v**2, axis=1)
        if not moves:
            assert np.all(v == 0.0)  # held exactly
            continue
        total_mass, force = n * m, share * m * g * n
        # released at STOP_SPEED in the slip direction, then a constant acceleration
        acceleration = (force - kinetic * total_mass * g) / total_mass
        expected = 0.5 * total_mass * (STOP_SPEED + acceleration * traj.t) ** 2
        np.testing.assert_allclose(kinetic_energy, expected, rtol=1e-6, atol=1e-12)
        # it slides straight along the push, in its plane
        assert np.all(np.abs(traj.y[-1, 2 * n : 3 * n] - traj.y[0, 2 * n : 3 * n]) < 1e-9)


def test_in_flight_the_bending_forces_conserve_angular_momentum_about_z_and_energy():
    """No ground or gravity, no damping, a spinning straight body bending to constant rest angles in both planes:
    L_z and the mechanical energy stay put (the bending forces derive from an energy of the positions alone)."""
    from scipy.integrate import solve_ivp

    p = Params().updated(
        {
            **SNAKE,
            "drive_lateral.A": 0.0,
            "drive_lateral.c": 0.15,
            "drive.c": 0.05,
            "drive.soft_start": 0.0,
            "joints.b": 0.0,
            "joints.b_lateral": 0.0,
            "run.g": 0.0,
        }
    )
    worm = SpatialWorm.from_params(p, compliance=0.0)
    n = worm.n_nodes
    y0 = worm.initial_state()
    pos = y0[: 3 * n].reshape(3, n)
    pos[2] += 1.0  # well above the ground
    spin = 0.8  # rad/s about z through the centre
    cx = pos[0].mean()
    y0[3 * n : 4 * n] = -spin * pos[1]
    y0[4 * n : 5 * n] = spin * (pos[0] - cx)
    mode = np.zeros(n, dtype=np.int64)  # all in the air

    def lz(y):
        q, v = y[: 3 * n].reshape(3, n), y[3 * n : 6 * n].reshape(3, n)
        return float(np.sum(worm.masses * (q[0] * v[1] - q[1] * v[0])))

    def energy(y, t):
        motion = worm.motion(t, y, mode)
        v = y[3 * n : 6 * n].reshape(3, n)
        kinetic = 0.5 * np.sum(worm.masses * np.sum(v**2, axis=0))
        vertical, lateral = motion.angles
        spring = 0.5 * 800.0 * np.sum((lateral - 0.15) ** 2) + 0.5 * 500.0 * np.sum((vertical - 0.05) ** 2)
        return kinetic + spring

    sol = solve_ivp(lambda t, y: worm.derivative(t, y, mode), (0.0, 0.5), y0, method="Radau", rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    lz_t = np.array([lz(y) for y in sol.y.T])
    e_t = np.array([energy(y, t) for t, y in zip(sol.t, sol.y.T, strict=True)])
    assert abs(lz_t[0]) > 0.1 and np.ptp(sol.y[n : 2 * n, -1]) > 0.01  # it spins and bends sideways
    assert np.abs(lz_t - lz_t[0]).max() < 1e-8 * abs(lz_t[0])
    assert np.abs(e_t - e_t[0]).max() < 1e-6 * e_t[0]


def test_a_lateral_bend_near_90_degrees_stops_the_run_with_its_time_and_cause():
    from wormsim.errors import SimulationError

    p = Params().updated(
        {
            **SNAKE,
            "drive_lateral.A": 0.0,
            "drive_lateral.c": 1.6,
            "drive.soft_start": 3.0,
            "run.t_end": 2.0,
            "run.t_settle": 0.0,
        }
    )
    with pytest.raises(SimulationError, match=r"bends (8[5-9]|9\d) deg laterally: .*singular") as caught:
        simulate_metrics(p)
    assert 0.0 < caught.value.time < 2.0
