"""Environment steps per second of wormsim's Gymnasium environments on one core (issue 12 item 5).

Not a test.  ``gymnasium.make`` of ``wormsim/Worm-v0`` and ``wormsim/Snake-v0`` (N = 20, control_dt = 0.05 s:
12.5 simulated steps of 4 ms per environment step, 13 of 3.85 ms), pinned to core 0, stepped with Table 1's wave
(the worm) or the snake's lateral wave as actions for ``--steps`` steps per round (episodes of 30 s reset as they
end); the median and the fastest of ``--rounds`` rounds.  Also the same through the unwrapped environment
(without gymnasium's checking wrappers).

    python benchmarks/bench_gym.py [--rounds 5] [--steps 3000]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import gymnasium
import numpy as np

import wormsim.gym  # noqa: F401  (registers the environments)
from wormsim.forces import NO_HARMONICS, travelling_wave


def _actions(env: gymnasium.Env, steps: int) -> np.ndarray:
    params = env.unwrapped.params
    n, dt = params.body.N, env.unwrapped.control_dt
    waves = [travelling_wave(k * dt, n, 1.3, 2.0, 5.25, 0.0, 0.0, 1.0, NO_HARMONICS)[0] for k in range(steps)]
    if env.unwrapped.spatial:
        lateral = [
            travelling_wave(k * dt, n, 0.37, math.pi, 0.33, 0.0, 0.0, 1.0, NO_HARMONICS)[0] for k in range(steps)
        ]
        return np.stack([np.stack([np.zeros(n - 2), lat]) for lat in lateral])
    return np.array(waves)


def _rate(env: gymnasium.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})
    print(f"environment steps per second, core 0, {args.rounds} rounds of {args.steps} steps (median / fastest)")
    for name in ("wormsim/Worm-v0", "wormsim/Snake-v0"):
        env = gymnasium.make(name)
        actions = _actions(env, args.steps)
        _rate(env, actions[:50])  # compile
        wrapped, bare = [], []
        for _ in range(args.rounds):
            wrapped.append(_rate(env, actions))
            bare.append(_rate(env.unwrapped, actions))
        print(
            f"{name:18s} gymnasium.make: {statistics.median(wrapped):7.0f} / {max(wrapped):7.0f}   "
            f"unwrapped: {statistics.median(bare):7.0f} / {max(bare):7.0f}"
        )


if __name__ == "__main__":
    main()
