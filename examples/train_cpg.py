"""Train a central pattern generator for wormsim/Worm-v0 with CMA-ES, and compare it with Table 1's open-loop gait.

The policy is a CPG: an oscillator of phase phi (advanced by omega * control_dt each step) whose joints' commands
are ``A sin(phi + theta j) + c`` (j the joint's node index), four parameters ``(A, omega, theta, c)``, started from
Table 1's ``(1.3, 2, 5.25, 0)``.  CMA-ES (the cma package) maximises the mean reward of a training episode (the
centre of mass's speed, no control cost), counting an episode in which a rod turns more than ``--max-rod-angle``
from the heading (the body folding over or rolling, as the fastest unconstrained gaits do) as a failure.  The
trained policy and Table 1's are then run for 30 s and their mean speeds taken over the last 20 s (Table 1's
metric window); Table 1's open-loop run is given beside them.

    python examples/train_cpg.py [--generations 15] [--popsize 8] [--episode 10] [--seed 1] [--out cpg.json]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cma
import gymnasium
import numpy as np

import wormsim.gym  # noqa: F401  (registers the environments)
from wormsim import Params
from wormsim.simulate import simulate_metrics

TABLE1 = (1.3, 2.0, 5.25, 0.0)
LOWER = (0.0, 0.5, 0.0, -0.5)
UPPER = (1.6, 6.0, 2 * math.pi, 0.5)


def episode(
    env: gymnasium.Env,
    policy: tuple[float, float, float, float],
    seconds: float,
    settle: float = 0.0,
    max_rod_angle: float = math.pi / 2,
) -> float:
    """Mean centre-of-mass speed of one episode of ``seconds`` under the CPG ``policy``, after ``settle`` s; -1 if
    the run diverged or a rod turned more than ``max_rod_angle`` (rad) from the heading."""
    amplitude, omega, theta, offset = policy
    control_dt = env.unwrapped.control_dt
    n = env.unwrapped.params.body.N
    joints = np.arange(2, n)
    env.reset(seed=0)
    phase, speeds = 0.0, []
    for step in range(round(seconds / control_dt)):
        action = amplitude * np.sin(phase + theta * joints) + offset
        observation, _, terminated, _, info = env.step(action)
        x, z = observation[:n], observation[2 * n : 3 * n]  # positions relative to the centre of mass
        if terminated or np.any(np.abs(np.arctan2(np.diff(z), np.diff(x))) > max_rod_angle):
            return -1.0  # a diverged or folded gait
        phase += omega * control_dt
        if (step + 1) * control_dt > settle:
            speeds.append(info["speed"])
    return float(np.mean(speeds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=15)
    parser.add_argument("--popsize", type=int, default=8)
    parser.add_argument("--episode", type=float, default=10.0, help="training episode, s")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-rod-angle", type=float, default=90.0, help="deg; the feasibility limit")
    parser.add_argument("--out", type=Path, default=None, help="write the results here as JSON")
    args = parser.parse_args()
    limit = math.radians(args.max_rod_angle)
    env = gymnasium.make("wormsim/Worm-v0", episode_seconds=max(args.episode, 30.0))
    scale = np.subtract(UPPER, LOWER)

    def unscale(x: np.ndarray) -> tuple[float, ...]:
        return tuple(float(v) for v in np.clip(LOWER + scale * x, LOWER, UPPER))

    start = (np.array(TABLE1) - LOWER) / scale
    options = {"bounds": [0.0, 1.0], "popsize": args.popsize, "seed": args.seed, "verbose": -9}
    es = cma.CMAEvolutionStrategy(start, 0.15, options)
    for generation in range(args.generations):
        candidates = es.ask()
        es.tell(candidates, [-episode(env, unscale(x), args.episode, max_rod_angle=limit) for x in candidates])
        print(f"generation {generation + 1:2d}: best training speed {-es.result.fbest:.4f} m/s")
    trained = unscale(es.result.xbest)
    results = {
        "trained_policy": dict(zip(("A", "omega", "theta", "c"), trained, strict=True)),
        "trained_speed": episode(env, trained, 30.0, settle=10.0, max_rod_angle=limit),
        "table1_policy_speed": episode(env, TABLE1, 30.0, settle=10.0, max_rod_angle=limit),
        "max_rod_angle_deg": args.max_rod_angle,
        "table1_open_loop_speed": simulate_metrics(Params()).mean_speed,
        "episodes": args.generations * args.popsize,
    }
    print(json.dumps(results, indent=2))
    if args.out is not None:
        args.out.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
