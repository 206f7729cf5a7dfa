"""Wall time of the reference scenario (30 s simulated), median of repeats, per friction model.

Run: ``python benchmarks/bench_simulate.py [--repeats 3] [--t-end 30]``.
The first call compiles (or loads from numba's cache) the kernels; it is
reported separately and not counted in the medians.
"""

from __future__ import annotations

import argparse
import statistics
import time

from wormsim import Params, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--t-end", type=float, default=30.0)
    args = parser.parse_args()

    start = time.perf_counter()
    simulate(Params().updated({"body.N": 3, "run.t_end": 0.1, "run.t_settle": 0.0}))
    print(f"first call (compile or cache load): {time.perf_counter() - start:.2f} s")

    rows = []
    for friction in ("stickslip", "smooth"):
        params = Params().updated({"ground.friction": friction, "run.t_end": args.t_end})
        walls, result = [], None
        for _ in range(args.repeats):
            result = simulate(params)
            walls.append(result.metrics.wall_time_s)
        m = result.metrics
        median = statistics.median(walls)
        rows.append(
            (
                friction,
                median,
                args.t_end / median,
                m.mean_speed,
                m.n_steps,
                m.n_rhs,
                m.stick_events,
                m.slip_events,
                m.contact_switches,
            )
        )
    print(
        f"{'integrator':<10} {'friction':<10} {'median s':>9} {'x realtime':>10} {'mean speed':>11} "
        f"{'steps':>7} {'rhs':>8} {'stick':>6} {'slip':>6} {'contact':>7}"
    )
    for friction, median, rt, speed, steps, rhs, stick, slip, contact in rows:
        print(
            f"{'reference':<10} {friction:<10} {median:9.2f} {rt:10.2f} {speed:11.7f} {steps:7d} {rhs:8d} "
            f"{stick:6d} {slip:6d} {contact:7d}"
        )
    print(f"ratio smooth / stickslip wall time: {rows[1][1] / rows[0][1]:.2f}")


if __name__ == "__main__":
    main()
