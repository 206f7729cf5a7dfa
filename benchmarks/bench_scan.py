"""A large scan around the reference scenario against the fast solver's own batch throughput.

Run: ``python benchmarks/bench_scan.py [--shape 10,10,10,10] [--set solver.check=false ...] [--workers N]``.

The grid (default 10 x 10 x 10 x 10 = 10 000 points, each the 30 s reference scenario) spans
k, b, A and omega around Table 1.  Printed, in one run:

* ``simulate_batch`` (threads over the GIL-free kernel, all cores) on every ``--stride``-th grid
  point (a stride that divides an axis length would sample one value of the last axis only),
  the median of ``--repeats`` repeats: the solver's own throughput;
* ``run_scan`` (local worker processes, Zarr store, progress off) over the whole grid:
  wall time including worker start-up, points per second, and the ratio to the batch.

The machine is shared and noisy: the ratio, measured side by side, is the figure to quote.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from wormsim.batch import simulate_batch
from wormsim.config import load_config
from wormsim.search import Axis, Grid, run_scan

RANGES = {
    "joints.k": (250.0, 1000.0),
    "joints.b": (25.0, 100.0),
    "drive.A": (0.8, 1.6),
    "drive.omega": (1.0, 3.0),
}


def grid_of(shape: list[int], overrides: list[str]) -> Grid:
    """The benchmark grid: ``shape`` values over :data:`RANGES` (linear), on the reference scenario."""
    import numpy as np

    axes = [
        Axis(key, tuple(float(v) for v in np.linspace(lo, hi, n)))
        for (key, (lo, hi)), n in zip(RANGES.items(), shape, strict=True)
    ]
    return Grid(axes, load_config(None, overrides))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", default="10,10,10,10", help="values per key of k, b, A, omega")
    parser.add_argument("--set", action="append", default=[], dest="overrides", help="config override (repeatable)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument(
        "--stride",
        type=int,
        default=11,
        help="batch on every STRIDE-th grid point (11: prime to the axis lengths, so the sample spans every axis)",
    )
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    shape = [int(n) for n in args.shape.split(",")]
    grid = grid_of(shape, args.overrides)
    sample = [grid.params(i) for n, i in enumerate(grid.indices()) if n % args.stride == 0]
    print(f"grid {' x '.join(map(str, shape))} = {grid.size} points over {', '.join(grid.keys)}")
    print(
        f"config overrides: {args.overrides or 'none (defaults: fast, BDF2, dt 4e-3, checked)'}; workers {args.workers}"
    )

    simulate_batch(sample[:2], workers=1)  # load the compiled kernels outside the timing

    def batch_rate() -> float:
        rates = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            table = simulate_batch(sample, workers=args.workers)
            rates.append(len(sample) / (time.perf_counter() - start))
        ok = int((table["status"] == "ok").sum())
        rate = statistics.median(rates)
        print(f"simulate_batch, {len(sample)} points ({ok} ok), median of {args.repeats}: {rate:.1f} points/s")
        return rate

    before = batch_rate()
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        report = run_scan(grid, Path(folder) / "bench.zarr", workers=args.workers, progress=False)
        wall = time.perf_counter() - start
    scan_rate = grid.size / wall
    print(
        f"run_scan, {grid.size} points ({grid.size - report.not_ok} ok): {wall:.1f} s wall "
        f"({wall / 60:.2f} min), {scan_rate:.1f} points/s"
    )
    after = batch_rate()  # the batch before and after the scan brackets the machine's load
    print(f"scan / batch throughput: {scan_rate / statistics.mean([before, after]):.3f} (batch before and after: mean)")
    print(f"projected for 10 000 points at the scan's rate: {10_000 / scan_rate / 60:.2f} min")


if __name__ == "__main__":
    main()
