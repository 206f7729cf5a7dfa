"""The Gymnasium environments: wormsim/Worm-v0 and wormsim/Snake-v0."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra (gymnasium) is not installed")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import wormsim.gym  # noqa: E402, F401  (registers the environments)
from wormsim import Params, simulate, simulate_metrics  # noqa: E402
from wormsim.forces import NO_HARMONICS, travelling_wave  # noqa: E402
from wormsim.gym import WormEnv  # noqa: E402


@pytest.mark.parametrize("name", ["wormsim/Worm-v0", "wormsim/Snake-v0"])
def test_the_registered_environments_pass_gymnasium_s_checker(name):
    env = gymnasium.make(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # its advice on unbounded observations and unnormalised actions
        check_env(env.unwrapped, skip_render_check=True)
    observation, info = env.reset(seed=1)
    n = env.unwrapped.params.body.N
    assert observation.shape == (6 * n + 4 * (n - 2) + n,) and info["t"] == 0.0
    assert env.action_space.shape == ((2, n - 2) if "Snake" in name else (n - 2,))


def _table1_actions(params: Params, t: float) -> np.ndarray:
    d = params.drive
    return travelling_wave(t, params.body.N, d.A, d.omega, d.theta, 0.0, d.c, d.soft_start, NO_HARMONICS)[0]


def test_an_episode_s_rewards_are_the_centre_of_mass_speed_of_the_controlled_run():
    """Table 1's wave as the actions, 4 s: the rewards times control_dt add up to the distance the centre of mass
    moves in simulate() with the same commands from a controller (the same machinery: to 1e-12), and an episode
    is truncated at its length, never terminated."""
    params = Params().updated({"body.N": 10, "run.t_end": 4.0, "run.t_settle": 1.0})
    env = WormEnv(params, control_dt=0.05, episode_seconds=4.0)
    observation, _ = env.reset(seed=0)
    rewards, t = [], 0.0
    while True:
        observation, reward, terminated, truncated, info = env.step(_table1_actions(params, t))
        rewards.append(reward)
        t = info["t"]
        assert not terminated
        if truncated:
            break
    assert len(rewards) == 80 and t == pytest.approx(4.0)
    r = simulate(params, controller=lambda s: _table1_actions(params, s.t), control_dt=0.05)
    assert sum(rewards) * 0.05 == pytest.approx(r.com_x[-1] - r.com_x[0], rel=1e-12)
    assert sum(rewards) * 0.05 > 0.05  # it crawls


def test_the_control_cost_and_the_action_limits():
    """The reward less control_cost times the mean square command; actions beyond the limit are clipped to it
    (the same step as the limit itself); a non-finite action is refused."""
    params = Params().updated({"body.N": 6})
    plain, costly = WormEnv(params), WormEnv(params, control_cost=0.1)
    action = np.array([0.5, -0.2, 0.3, 0.1])
    plain.reset(seed=0)
    costly.reset(seed=0)
    r0 = plain.step(action)[1]
    r1 = costly.step(action)[1]
    assert r1 == pytest.approx(r0 - 0.1 * np.mean(action**2), rel=1e-12)
    a, b = WormEnv(params), WormEnv(params)
    a.reset()
    b.reset()
    clipped = a.step(np.array([9.0, -9.0, 0.0, 0.0]))[0]
    limit = b.step(np.array([1.6, -1.6, 0.0, 0.0]))[0]
    np.testing.assert_array_equal(clipped, limit)
    with pytest.raises(ValueError, match="not finite"):
        a.step(np.array([math.nan, 0.0, 0.0, 0.0]))


def _snake_episode(env, actions: np.ndarray) -> tuple[np.ndarray, bool, bool, float]:
    """The observations of one episode under ``actions`` (one per step, up to the episode's end: a diverged
    episode ends early), whether its last step terminated or truncated it, and the time it ended at, s."""
    env.reset(seed=3)
    observations = []
    for action in actions:
        observation, _, terminated, truncated, info = env.step(action)
        observations.append(observation)
        if terminated or truncated:
            break
    return np.array(observations), terminated, truncated, info["t"]


def test_episodes_are_deterministic():
    """The same actions give the same observations, bit for bit, over the whole episode: 20 steps of 0.05 s, the
    last one truncating it at 1 s (none diverges); other actions give another episode, and every step moves the
    body (an environment that ignored its actions or stood still would pass the first check alone)."""
    env = gymnasium.make("wormsim/Snake-v0", episode_seconds=1.0)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-0.6, 0.6, size=(20, *env.action_space.shape))
    first, second = _snake_episode(env, actions), _snake_episode(env, actions)
    observations, terminated, truncated, t_end = first
    assert observations.shape == (20, env.observation_space.shape[0])
    assert truncated and not terminated and t_end == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(observations, second[0])
    assert (second[1], second[2], second[3]) == (terminated, truncated, t_end)
    assert np.all(np.abs(np.diff(observations, axis=0)).max(axis=1) > 1e-6)  # each step changes the state
    other = _snake_episode(env, actions[::-1])[0]  # (it diverges within a few steps: the first one differs)
    assert np.abs(other[0] - observations[0]).max() > 1e-3


def test_the_cpg_example_trains_and_its_speed_is_the_controlled_run_s(tmp_path):
    """examples/train_cpg.py on a tiny budget: its trained policy within the bounds, and its reported 30 s speeds
    (the mean reward over the last 20 s) equal to the centre of mass's speed in simulate() with the same CPG as a
    controller, to 1e-9: Table 1's parameters always, the trained ones unless they fold (scored -1); and the
    open-loop speed it reports, Table 1's run's, to rounding."""
    import json
    import subprocess
    import sys

    out = tmp_path / "cpg.json"
    argv = [sys.executable, "examples/train_cpg.py", "--generations", "1", "--popsize", "4", "--episode", "2"]
    done = subprocess.run([*argv, "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    policy = result["trained_policy"]
    assert 0 <= policy["A"] <= 1.6 and 0.5 <= policy["omega"] <= 6.0
    joints = np.arange(2, 20)
    params = Params().updated({"run.output_dt": 0.05})

    def windowed_speed(a: float, omega: float, theta: float, c: float) -> float:
        r = simulate(params, controller=lambda state: a * np.sin(omega * state.t + theta * joints) + c, control_dt=0.05)
        k10, k30 = int(np.argmin(np.abs(r.t - 10.0))), len(r.t) - 1
        return (r.com_x[k30] - r.com_x[k10]) / (r.t[k30] - r.t[k10])

    assert result["table1_policy_speed"] == pytest.approx(windowed_speed(1.3, 2.0, 5.25, 0.0), rel=1e-9)
    if result["trained_speed"] != -1.0:
        assert result["trained_speed"] == pytest.approx(windowed_speed(*policy.values()), rel=1e-9)
    # the open-loop speed it reports beside them is Table 1's run, computed here (the fast integrator's, which the
    # accuracy tests in tests/solvers hold to the reference integrator's); Table 1's policy, held at 20 Hz, crawls
    # within 5 % of it (measured: 2.1 % slower)
    open_loop = simulate_metrics(Params()).mean_speed
    assert result["table1_open_loop_speed"] == pytest.approx(open_loop, rel=1e-12)
    assert result["table1_policy_speed"] == pytest.approx(open_loop, rel=5e-2)
