"""Wall time per simulated second of the spatial reference integrator on the reference snake at several N.

A measurement, not a test.  Every body is the reference snake of ``compare.py`` (``snake_overrides(n)``: 1.9 m,
40 kg, one lateral wave per body, Hu et al.'s cloth coefficients, smooth friction), run from rest for
``--t-end`` seconds with the reference integrator (metrics only).  The numba kernels are compiled (or loaded)
first by a tiny run, outside the timing.  Time it with single-threaded BLAS (``OPENBLAS_NUM_THREADS=1``): on
this shared 2-core machine threaded BLAS made the dense LU factorisations of earlier versions up to 15x slower.

    OPENBLAS_NUM_THREADS=1 nice -n 10 python studies/kinematic_snake/bench_spatial_reference.py --nodes 20 40 80

Prints one line per N: wall seconds, wall and CPU seconds per simulated second (on a loaded machine the process's
CPU time is the steadier figure), steps, right-hand sides, and the mean ground speed over the run (a check that
before/after runs agree).

It measures the reference integrator as wormsim ships it: since the spatial model supplies its own Newton solves
(``SpatialWorm.newton_solvers``: :func:`wormsim.spatial.jacobian.factor_newton` and ``solve_newton``, the banded
augmented system, handed to the structured Radau by ``wormsim.solvers._structured.with_newton``), every Newton
system is factored and solved in O(N); the Jacobian comes from its banded pieces (54 right-hand sides).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from compare import snake_overrides  # noqa: E402


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--t-end", type=float, default=2.0, help="simulated seconds per run (default 2)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    args = parser.parse_args(argv)

    import wormsim

    rows = []
    for n in args.nodes:
        params = wormsim.Params().updated(
            {**snake_overrides(n), "solver.integrator": "reference", "run.t_end": args.t_end, "run.t_settle": 0.0}
        )
        wormsim.simulate_metrics(params.updated({"run.t_end": 0.01}))  # compile or load the kernels
        start, cpu_start = time.perf_counter(), time.process_time()
        metrics = wormsim.simulate_metrics(params)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        row = {
            "N": n,
            "t_end_s": args.t_end,
            "wall_s": wall,
            "wall_per_simulated_s": wall / args.t_end,
            "cpu_s": cpu,
            "cpu_per_simulated_s": cpu / args.t_end,
            "n_steps": metrics.n_steps,
            "n_rhs": metrics.n_rhs,
            "mean_ground_speed": metrics.mean_ground_speed,
        }
        rows.append(row)
        print(
            f"N = {n:3d}: {wall:8.2f} s wall, {wall / args.t_end:8.3f} s per simulated s "
            f"(CPU {cpu / args.t_end:8.3f} s), {metrics.n_steps} steps, "
            f"{metrics.n_rhs} rhs, mean ground speed {metrics.mean_ground_speed:.10f} m/s",
            flush=True,
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
