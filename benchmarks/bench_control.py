"""Closed-loop control's cost per call (issue 12 item 4): what a controller call adds to the compiled loop.

Not a test.  The reference worm (N = 20) and the reference snake under a controller that returns a fixed,
preallocated array (so the controller itself costs nothing) every ``--control-dt`` seconds, pinned to one core;
each round runs the open-loop gait and the controlled one interleaved.  Printed per run: the calls, the time in the
compiled loop, the overhead per call outside the controller and the loop (building the state the controller sees,
checking its commands, the held tables, the pieces' bookkeeping), and the whole run against the open-loop run.
The medians and the fastest of ``--rounds`` rounds.

    python benchmarks/bench_control.py [--rounds 5] [--control-dt 0.05]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from wormsim import Params
from wormsim.config import load_config
from wormsim.control import run_controlled
from wormsim.simulate import build_model, simulate_metrics
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings


def _pin() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--control-dt", type=float, default=0.05)
    args = parser.parse_args()
    _pin()
    cases = {
        "worm N=20": Params().updated({"solver.check": False}),
        "snake N=20": load_config("examples/snake.toml").updated({"solver.check": False}),
    }
    print(f"controller every {args.control_dt:g} s, core 0, {args.rounds} rounds (median / fastest)")
    print(
        f"{'case':12s} {'calls':>6s} {'open loop s':>12s} {'controlled s':>13s} {'loop s':>8s} {'overhead/call':>14s}"
    )
    for name, params in cases.items():
        model = build_model(params)
        ws = window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
        settings = FastSettings.from_params(params)
        shape = (2, params.body.N - 2) if params.is_spatial else (params.body.N - 2,)
        commands = np.zeros(shape)
        controller = lambda state, c=commands: c  # noqa: E731
        run_controlled(model, params.is_spatial, model.initial_state(), 1.0, ws, settings, controller, 0.5, None)
        simulate_metrics(params)
        opens, totals, loops, overheads = [], [], [], []
        calls = 0
        for _ in range(args.rounds):
            start = time.perf_counter()
            simulate_metrics(params)
            opens.append(time.perf_counter() - start)
            start = time.perf_counter()
            _, stats = run_controlled(
                model,
                params.is_spatial,
                model.initial_state(),
                params.run.t_end,
                ws,
                settings,
                controller,
                args.control_dt,
                None,
            )
            totals.append(time.perf_counter() - start)
            loops.append(stats.compiled_seconds)
            overheads.append(stats.overhead_seconds / stats.calls)
            calls = stats.calls
        med, low = statistics.median, min
        print(
            f"{name:12s} {calls:6d} {med(opens):6.4f}/{low(opens):.4f} {med(totals):6.4f}/{low(totals):.4f} "
            f"{med(loops):.4f} {med(overheads) * 1e6:7.1f}/{low(overheads) * 1e6:.1f} us"
        )


if __name__ == "__main__":
    main()
