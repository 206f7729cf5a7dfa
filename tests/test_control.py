"""Closed-loop control from Python at a control rate, in the fast integrator."""

from __future__ import annotations

import numpy as np
import pytest

from wormsim import ConfigError, Params, SimulationError, simulate
from wormsim.config import load_config
from wormsim.forces import NO_HARMONICS, travelling_wave
from wormsim.simulate import simulate_metrics

SHORT = {"body.N": 10, "run.t_end": 8.0, "run.t_settle": 3.0}


def test_one_call_of_constant_commands_is_the_open_loop_run_exactly():
    """A controller called once (control_dt = t_end) that holds c on every joint: the same run as the open-loop
    wave with A = 0 and offset c, no soft start (the held table is the constant c, its rate 0)."""
    base = Params().updated({**SHORT, "drive.A": 0.0, "drive.c": 0.2, "drive.soft_start": 0.0})
    open_loop = simulate_metrics(base)
    calls = []

    def hold(state):
        calls.append(state.t)
        return np.full(base.body.N - 2, 0.2)

    closed = simulate_metrics(base, controller=hold, control_dt=base.run.t_end)
    assert calls == [0.0]
    assert closed.mean_speed == pytest.approx(open_loop.mean_speed, rel=1e-12, abs=1e-15)
    assert closed.distance == pytest.approx(open_loop.distance, rel=1e-12, abs=1e-15)
    assert (closed.stick_events, closed.slip_events) == (open_loop.stick_events, open_loop.slip_events)
    assert closed.actuator_work == pytest.approx(open_loop.actuator_work, rel=1e-12, abs=1e-9)


def _wave(params: Params):
    d = params.drive

    def controller(state):
        return travelling_wave(state.t, params.body.N, d.A, d.omega, d.theta, 0.0, d.c, d.soft_start, NO_HARMONICS)[0]

    return controller


def test_the_wave_held_over_each_step_is_the_open_loop_gait_of_the_same_steps():
    """Implicit Euler steps (solver.order = 1, the step every call restarts with): a controller called at every
    step with Table 1's wave at the step's end gives the commands the open-loop step takes, and the same run to
    rounding (mean speed to 1e-11, the same events); held for 0.05 s the gait lags visibly (sampled at the call)."""
    base = Params().updated({**SHORT, "solver.order": 1, "solver.check": False})
    h = base.solver.dt
    d = base.drive

    def ahead(state):
        return travelling_wave(state.t + h, 10, d.A, d.omega, d.theta, 0.0, d.c, d.soft_start, NO_HARMONICS)[0]

    open_loop = simulate_metrics(base)
    closed = simulate_metrics(base, controller=ahead, control_dt=h)
    assert closed.mean_speed == pytest.approx(open_loop.mean_speed, rel=1e-11)
    assert (closed.stick_events, closed.slip_events) == (open_loop.stick_events, open_loop.slip_events)
    coarse = simulate_metrics(Params().updated(SHORT), controller=_wave(base), control_dt=0.05)
    assert abs(coarse.mean_speed / open_loop.mean_speed - 1) > 1e-3


def test_the_controller_sees_the_saved_state_and_the_energy_balance_closes_across_its_jumps():
    """With output at the control instants, each ControlState equals the saved sample at its time (positions,
    velocities, angles, rates, contact); the rest angles' jumps do work on the springs, counted as the actuator's,
    so the balance closes: to 0.6 % of the actuator work (measured: 0.49 %), each jump ringing the stiff joints,
    whose vibration the step damps numerically, a residual that falls with the step at its first order (at 2 ms
    below 0.6 of the 4 ms one; measured: 0.42); without jumps, pieces close as an open-loop run does."""
    base = Params().updated({**SHORT, "run.output_dt": 0.05, "solver.check": False})
    seen = []
    wave = _wave(base)

    def controller(state):
        seen.append(state)
        return wave(state)

    r = simulate(base, controller=controller, control_dt=0.05)
    for state in seen[1::10]:
        k = int(np.argmin(np.abs(r.t - state.t)))
        assert r.t[k] == pytest.approx(state.t, abs=1e-12)
        np.testing.assert_allclose(state.positions[0], r.x[k], rtol=0, atol=1e-15)
        np.testing.assert_allclose(state.positions[2], r.z[k], rtol=0, atol=1e-15)
        np.testing.assert_allclose(state.velocities[0], r.qd[k, : base.body.N], rtol=0, atol=1e-15)
        np.testing.assert_allclose(state.psi, r.psi[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.psi_rate, r.psi_rate[k], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(state.contact, r.state[k])
        assert np.all(state.positions[1] == 0.0) and np.all(state.psi_lateral == 0.0)
    residual = _balance_residual(r)
    k = base.joints.k
    jumps = sum(
        abs(np.sum(0.5 * k * ((a.psi - wave(b)) ** 2 - (a.psi - wave(a)) ** 2)))
        for a, b in zip(seen[:-1], seen[1:], strict=True)
    )
    assert residual < 6e-3 * np.abs(r.work[:, 0]).max()  # each jump rings the joints, which the step damps
    assert jumps > 100 * residual
    half = simulate(base.updated({"solver.dt": base.solver.dt / 2}), controller=wave, control_dt=0.05)
    assert _balance_residual(half) < 0.6 * residual


def _balance_residual(r) -> float:
    """The energy balance's largest residual over a run, J."""
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    return float(np.abs((mech - mech[0]) - r.work.sum(axis=1)).max())


def test_a_snake_takes_vertical_and_lateral_commands():
    """The snake (N = 8) with its lateral wave sampled and held at each 4 ms step: ground speed within 1 % of the
    open-loop one; the commands are (2, J): vertical, then lateral."""
    snake = load_config("examples/snake.toml").updated({"body.N": 8, "run.t_end": 6.0, "run.t_settle": 2.0})
    lat, d = snake.drive_lateral, snake.drive
    n = snake.body.N

    def controller(state):
        assert state.positions.shape == (3, n) and state.psi_lateral.shape == (n - 2,)
        lateral = travelling_wave(state.t, n, lat.A, d.omega, lat.theta, lat.phase, lat.c, d.soft_start, NO_HARMONICS)
        return np.stack([np.zeros(n - 2), lateral[0]])

    open_loop = simulate_metrics(snake)
    closed = simulate_metrics(snake, controller=controller, control_dt=0.004)
    assert closed.mean_ground_speed == pytest.approx(open_loop.mean_ground_speed, rel=1e-2)
    assert closed.mean_ground_speed > 0.005


def test_a_snake_veers_off_its_course_on_a_lateral_bias_the_open_loop_wave_does_not_command():
    """The controller's lateral command differs from the open-loop wave: the wave (one along the body, N = 8) plus
    a bias of 0.1 rad on every lateral joint, sampled and held at each 4 ms step.  The snake then veers off the
    course the wave alone keeps (sideways at 58 % of its ground speed, measured, against 1.4 % without the bias),
    and moves as the open-loop wave given the same bias does (``drive_lateral.c``): ground and sideways speeds
    within 1 % of that ground speed (measured: 0.3 %).  A controller whose lateral commands were replaced by the
    open-loop wave, or lost their bias, would keep the straight course."""
    snake = load_config("examples/snake.toml").updated(
        {"body.N": 8, "drive_lateral.theta": 2 * np.pi / 7, "run.t_end": 6.0, "run.t_settle": 2.0}
    )
    lat, d = snake.drive_lateral, snake.drive
    bias = 0.1

    def steer(state):
        wave = travelling_wave(state.t, 8, lat.A, d.omega, lat.theta, lat.phase, lat.c, d.soft_start, NO_HARMONICS)
        return np.stack([np.zeros(6), wave[0] + bias])

    closed = simulate_metrics(snake, controller=steer, control_dt=0.004)
    biased = simulate_metrics(snake.updated({"drive_lateral.c": bias}))
    straight = simulate_metrics(snake)
    assert abs(straight.mean_lateral_speed) < 0.05 * straight.mean_ground_speed  # the wave alone: straight on
    assert closed.mean_lateral_speed < -0.3 * closed.mean_ground_speed  # the bias: off to the side
    scale = biased.mean_ground_speed
    assert closed.mean_ground_speed == pytest.approx(scale, rel=1e-2)
    assert abs(closed.mean_lateral_speed - biased.mean_lateral_speed) < 1e-2 * scale
    assert closed.mean_ground_speed > 0.005


@pytest.mark.parametrize(
    "returned, words",
    [
        (np.zeros(3), r"shape \(3,\), expected \(8,\)"),
        (np.full(8, np.nan), "not finite"),
        ("left", "not numbers"),
    ],
)
def test_a_controller_s_bad_commands_stop_the_run_at_their_time(returned, words):
    params = Params().updated(SHORT)
    calls = []

    def controller(state):
        calls.append(state.t)
        return np.zeros(8) if len(calls) < 4 else returned

    with pytest.raises(SimulationError, match=words) as caught:
        simulate_metrics(params, controller=controller, control_dt=0.1)
    assert caught.value.time == pytest.approx(0.3)


@pytest.mark.parametrize(
    "updates, control_dt, words",
    [
        ({}, 0.0, "control_dt = 0.0: must be a number of seconds > 0"),
        ({}, 1e-4, "must be at least one step"),
    ],
)
def test_bad_control_settings_are_refused_before_the_run(updates, control_dt, words):
    with pytest.raises(ConfigError, match=words):
        simulate_metrics(
            Params().updated({**SHORT, **updates}), controller=lambda s: np.zeros(8), control_dt=control_dt
        )


def test_the_reference_integrator_takes_a_controller_and_closes_its_energy_balance_exactly():
    """Table 1's wave held for 0.05 s (N = 8, 4 s) in the reference integrator: the mean speed within 0.5 % of the
    fast integrator's at a 0.25 ms step with the same controller (at 4 ms, 1.9 % off: each jump starts a transient
    the fast step resolves least), and the energy balance, the springs' jumps counted, closed to 1e-6 of the
    actuator work (the reference resolves the ringing each jump starts, which the fast step damps)."""
    base = Params().updated({"body.N": 8, "run.t_end": 4.0, "run.t_settle": 2.0, "run.output_dt": 0.05})
    d = base.drive

    def wave(state):
        return travelling_wave(state.t, 8, d.A, d.omega, d.theta, 0.0, d.c, d.soft_start, NO_HARMONICS)[0]

    ref = simulate(base.updated({"solver.integrator": "reference"}), controller=wave, control_dt=0.05)
    fast = simulate_metrics(base.updated({"solver.dt": 2.5e-4}), controller=wave, control_dt=0.05)
    assert ref.metrics.mean_speed == pytest.approx(fast.mean_speed, rel=5e-3)
    assert _balance_residual(ref) < 1e-6 * np.abs(ref.work[:, 0]).max()
    np.testing.assert_array_equal(ref.psi0[1:], [wave(_call_before(t)) for t in ref.t[1:]])


def _call_before(t: float):
    """A stand-in state at the call whose commands a sample at ``t`` (> 0) holds: the last call before ``t``,
    or at ``t`` itself only at 0 (a piece's end sample holds its own commands)."""
    from types import SimpleNamespace

    return SimpleNamespace(t=0.05 * (np.ceil(t / 0.05 - 1e-9) - 1))


def test_a_controlled_snake_agrees_between_the_integrators_as_the_fast_step_shrinks():
    """A damped snake (N = 6) with its lateral wave held for 0.05 s: the commands jump, and the stiff lateral
    joints' response to each jump is what the fast step resolves least; at a 0.25 ms step its ground speed is
    within 1 % of the reference integrator's (at 4 ms it is 19 % off)."""
    snake = load_config("examples/snake.toml").updated(
        {
            "body.N": 6,
            "run.t_end": 3.0,
            "run.t_settle": 1.0,
            "joints.k_lateral": 1000.0,
            "joints.b_lateral": 50.0,
            "drive_lateral.theta": 1.0,
        }
    )
    lat, d = snake.drive_lateral, snake.drive

    def controller(state):
        lateral = travelling_wave(state.t, 6, lat.A, d.omega, lat.theta, lat.phase, lat.c, d.soft_start, NO_HARMONICS)
        return np.stack([np.zeros(4), lateral[0]])

    ref = simulate_metrics(snake.updated({"solver.integrator": "reference"}), controller=controller, control_dt=0.05)
    fine = simulate_metrics(snake.updated({"solver.dt": 2.5e-4}), controller=controller, control_dt=0.05)
    assert fine.mean_ground_speed == pytest.approx(ref.mean_ground_speed, rel=1e-2)
    assert ref.mean_ground_speed > 1e-4
