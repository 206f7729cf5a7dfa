"""Cost per step of the fast integrator: the planar worm (the step compiled for two node axes), the same worm as a
spatial chain (three axes, its lateral quantities zero), and the reference snake, at N = 20, 50, 100, 200.  Not a
test.

Every case runs 10 s of simulated time at a fixed step of 4 ms without the step-doubling check and without
output (the checked run of a 30 s scenario costs 1.5x its finest run), pinned to one core; the cases are
interleaved round by round so that a noisy neighbour weighs on all alike; the fastest and the median of the
rounds are printed, as microseconds of CPU time per step and per node-step (CPU time: on a loaded machine the
wall time also counts the time slices given to others), with the linear solves per step::

    python benchmarks/bench_spatial.py [--rounds 7] [--core 0] [--nodes 20 50 100 200]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable

from wormsim import Params
from wormsim.model import WormModel
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings, run_fast
from wormsim.spatial.worm import SpatialWorm

T_END = 10.0
SETTINGS = FastSettings(dt=4e-3, check=False)


def snake(n: int) -> Params:
    """The reference snake (examples/snake.toml) on ``n`` nodes: the same body length, mass and curvature wave."""
    rod = 1.9 / (n - 1)
    scale = 0.1 / rod  # the continuous bending stiffness and damping k L, b L of the 20-node snake
    return Params().updated(
        {
            "body.N": n,
            "body.m": 40.0 / n,
            "body.L": rod,
            "drive.A": 0.0,
            "drive.omega": math.pi,
            "drive_lateral.A": 7.0 / (n - 1),
            "drive_lateral.theta": 2 * math.pi / (n - 1),
            "joints.k": 500.0 * scale,
            "joints.b": 50.0 * scale,
            "joints.k_lateral": 5000.0 * scale,
            "joints.b_lateral": 5.0 * scale,
            "ground.mu": 0.11,
            "ground.mu_backward": 0.14,
            "ground.mu_lateral": 0.19,
            "ground.friction": "smooth",
            "ground.v_eps": 1e-4,
            "run.t_end": T_END,
            "run.t_settle": 2.0,
        }
    )


def planar(n: int) -> Params:
    """The reference worm (the paper's scenario) on ``n`` nodes."""
    return Params().updated({"body.N": n, "run.t_end": T_END, "run.t_settle": 2.0})


def runner(params: Params, spatial: bool) -> Callable[[], tuple[int, int]]:
    """A function running ``params`` once; it returns the steps and linear solves."""
    ws = window_start(T_END, params.run.settling_time, params.drive.omega)
    model = SpatialWorm.from_params(params) if spatial else WormModel.from_params(params)

    def run() -> tuple[int, int]:
        outcome = run_fast(model, model.initial_state(), T_END, ws, SETTINGS)[0]
        assert outcome.status == 0, outcome.status
        return outcome.n_steps, outcome.linear_solves

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--core", type=int, default=0, help="the core to pin to (default 0)")
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 50, 100, 200])
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    cases: dict[tuple[str, int], Callable[[], tuple[int, int]]] = {}
    for n in args.nodes:
        cases[("planar worm, two axes", n)] = runner(planar(n), spatial=False)
        cases[("planar worm, three axes", n)] = runner(planar(n), spatial=True)
        cases[("reference snake", n)] = runner(snake(n), spatial=True)
    counts = {key: run() for key, run in cases.items()}  # compile / load, and the step counts
    walls: dict[tuple[str, int], list[float]] = {key: [] for key in cases}
    for _ in range(args.rounds):
        for key, run in cases.items():
            start = time.process_time()
            run()
            walls[key].append(time.process_time() - start)
    print(f"fast integrator, {T_END:g} s at dt = {SETTINGS.dt:g} s unchecked, core {args.core}, {args.rounds} rounds")
    print(f"{'case':<28} {'N':>4} {'CPU us/step fastest':>20} {'median':>8} {'ns/node-step':>13} {'solves/step':>12}")
    per_step: dict[tuple[str, int], float] = {}
    for (name, n), times in walls.items():
        steps, solves = counts[(name, n)]
        fastest, median = min(times) / steps * 1e6, statistics.median(times) / steps * 1e6
        per_step[(name, n)] = median
        print(f"{name:<28} {n:>4} {fastest:>20.2f} {median:>8.2f} {median / n * 1e3:>13.0f} {solves / steps:>12.2f}")
    print("\nratios of the medians per step:")
    for n in args.nodes:
        base = per_step[("planar worm, two axes", n)]
        print(
            f"  N = {n:>3}: snake / planar worm {per_step[('reference snake', n)] / base:.2f}, "
            f"planar worm three / two axes {per_step[('planar worm, three axes', n)] / base:.2f}"
        )
    first = args.nodes[0]
    for name in ("planar worm, two axes", "reference snake"):
        growth = [per_step[(name, n)] / per_step[(name, first)] / (n / first) for n in args.nodes]
        print(f"  cost per node-step relative to N = {first}, {name}: " + ", ".join(f"{g:.2f}" for g in growth))


if __name__ == "__main__":
    main()
