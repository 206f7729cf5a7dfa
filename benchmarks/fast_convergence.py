"""Convergence study of the fast integrator against the reference integrator.

For the reference scenario and ``--gaits`` random gaits (``wormsim.gaits``),
under both friction models, it runs the reference integrator at a tight
tolerance and the fast integrator at several steps, and prints the relative
error of the mean speed per step size, for each of the fast integrator's
formulas (``solver.order``, 2 = BDF2 and 1 = implicit Euler): the basis of the
defaults.  Run: ``python benchmarks/fast_convergence.py [--gaits 20] [--jobs 2] [--orders 2,1]``.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor

from wormsim import Params, SimulationError, simulate
from wormsim.gaits import random_gaits

STEPS = (0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3)


def run_case(case: tuple[int, str, dict, tuple[int, ...]]) -> dict:
    index, friction, data, orders = case
    params = Params.from_dict(data).updated({"ground.friction": friction})
    row: dict = {
        "gait": index,
        "friction": friction,
        "A": params.drive.A,
        "omega": params.drive.omega,
        "theta": params.drive.theta,
        "k": params.joints.k,
        "b": params.joints.b,
    }
    try:
        ref = simulate(params.updated({"solver.integrator": "reference", "solver.rtol": 1e-7, "solver.atol": 1e-10}))
        row["reference"] = ref.metrics.mean_speed
        row["reference_wall"] = ref.metrics.wall_time_s
    except SimulationError as exc:
        row["reference"] = math.nan
        row["error"] = str(exc)
        return row
    for order in orders:
        for dt in STEPS:
            settings = {"solver.integrator": "fast", "solver.dt": dt, "solver.check": False, "solver.order": order}
            try:
                row[f"fast{order}_{dt:g}"] = simulate(params.updated(settings)).metrics.mean_speed
            except SimulationError:
                row[f"fast{order}_{dt:g}"] = math.nan
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--gaits", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--orders", default="2,1", help="the solver.order values to compare")
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args()
    orders = tuple(int(o) for o in args.orders.split(","))
    gaits = [Params(), *random_gaits(args.gaits, seed=args.seed)]
    cases = [(i, fr, g.to_dict(), orders) for i, g in enumerate(gaits) for fr in ("stickslip", "smooth")]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(run_case, cases))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    for order in orders:
        report(rows, order)


def report(rows: list[dict], order: int) -> None:
    """Print the error table of one formula, and its worst and second-worst error per step."""
    print(f"solver.order = {order}: error of the mean speed, as a fraction of max(|v_ref|, 0.1 m/s) (the bar: 1 %)")
    print(
        f"{'gait':>4} {'friction':<9} {'omega':>5} {'k':>6} {'b':>5} {'reference':>10} "
        + " ".join(f"{'dt=' + format(dt, 'g'):>10}" for dt in STEPS)
    )
    errors: dict[float, list[float]] = {dt: [] for dt in STEPS}
    for row in rows:
        ref = row["reference"]
        if not math.isfinite(ref):
            print(f"{row['gait']:>4} {row['friction']:<9} reference failed: {row.get('error')}")
            continue
        errs = []
        for dt in STEPS:
            v = row[f"fast{order}_{dt:g}"]
            err = abs(v - ref) / max(abs(ref), 0.1) if math.isfinite(v) else math.inf  # 1 % or 1e-3 m/s
            errors[dt].append(err)
            errs.append(err)
        print(
            f"{row['gait']:>4} {row['friction']:<9} {row['omega']:5.2f} {row['k']:6.0f} {row['b']:5.0f} "
            f"{ref:10.6f} " + " ".join(f"{100 * e:9.3f}%" for e in errs)
        )
    for label, rank in (("worst", -1), ("second worst", -2)):
        print(f"  {label}: " + "  ".join(f"dt={dt:g}: {100 * sorted(e)[rank]:.3f}%" for dt, e in errors.items()))


if __name__ == "__main__":
    main()
