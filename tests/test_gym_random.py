"""The Gymnasium environments under uniformly random actions: the first policy every reinforcement-learning user runs.

The suite runs short episodes (5 s of the 30 s); the README gives the survival counts of whole episodes.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import wormsim.gym  # noqa: E402,F401  (registers the environments)
from wormsim.gym import SNAKE_COMMAND_RATE, WormEnv, snake_params  # noqa: E402


def _random_episode(env, seed: int) -> tuple[bool, dict, list[np.ndarray]]:
    """One episode of uniformly random actions (seeded): whether it terminated, its last info, its commands."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    commands = []
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if "commands" in info:
            commands.append(info["commands"])
        if terminated or truncated:
            return terminated, info, commands


def _make(name: str, seconds: float):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gymnasium's advice on unbounded observations
        return gymnasium.make(name, episode_seconds=seconds).unwrapped


@pytest.mark.parametrize(("name", "seeds"), [("wormsim/Snake-v0", 40), ("wormsim/Worm-v0", 20)])
def test_random_actions_run_whole_episodes(name, seeds):
    env = _make(name, 5.0)
    ended = [
        (seed, info) for seed in range(seeds) for terminated, info, _ in [_random_episode(env, seed)] if terminated
    ]
    assert not ended, f"{len(ended)} of {seeds} random episodes diverged: {ended[:3]}"


def test_the_snake_s_commands_move_at_the_command_rate_at_most():
    """The held commands (info) move towards the action by at most command_rate * control_dt per step, and reach an
    action within that reach exactly."""
    env = _make("wormsim/Snake-v0", 2.0)
    _, _, commands = _random_episode(env, 7)
    step = SNAKE_COMMAND_RATE * env.control_dt
    changes = np.abs(np.diff([np.zeros_like(commands[0]), *commands], axis=0))
    assert changes.max() <= step * (1 + 1e-12) and changes.max() == pytest.approx(step, rel=1e-12)
    env.reset(seed=0)
    near = np.full(env.action_space.shape, 0.5 * step)
    assert np.array_equal(env.step(near)[4]["commands"], near)


def test_a_divergence_ends_the_episode_with_its_cause_and_time_and_no_step_after_it():
    """Without the rate limit the snake's random commands jump and whip its stiff, lightly damped lateral joints
    until the run diverges: the episode then terminates with the cause and the time, and a further step says so."""
    env = WormEnv(snake_params(), action_limit=0.6, episode_seconds=30.0)
    terminated, info, _ = _random_episode(env, 0)
    assert terminated and info["diverged"] is True
    assert info["cause"].startswith(("diverged", "singular configuration")) and 0.0 < info["t"] < 30.0
    with pytest.raises(RuntimeError, match=r"the episode has ended \(it diverged at t = .*call reset\(\)"):
        env.step(env.action_space.sample())
    env.reset(seed=1)
    assert not env.step(np.zeros(env.action_space.shape))[2]  # reset() starts the next episode
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        WormEnv(snake_params()).step(np.zeros((2, 18)))
    with pytest.raises(ValueError, match="command_rate"):
        WormEnv(snake_params(), command_rate=0.0)
