"""Is Table 1 a local optimum of the mean speed? Each of the five parameters moved by +-5 % and +-1 %.

Run: ``python examples/table1_sensitivity.py``.  Prints the mean speed at Table 1 (the reference
scenario, soft start on) and at each one-at-a-time neighbour, with the fast integrator (checked),
and marks with ``*`` the neighbours whose body folds over (a rod beyond 90 degrees of +x).
"""

from __future__ import annotations

import math

from wormsim import Params
from wormsim.batch import simulate_batch
from wormsim.params import key_value

KEYS = ("joints.k", "joints.b", "drive.A", "drive.omega", "drive.theta")
STEPS = (-0.05, -0.01, 0.01, 0.05)


def main() -> None:
    base = Params()
    points = [base] + [base.updated({key: key_value(base, key) * (1.0 + step)}) for key in KEYS for step in STEPS]
    table = simulate_batch(points)
    v0 = table["mean_speed"].iloc[0]
    print(f"Table 1: mean speed {v0:.6f} m/s, rods within {math.degrees(table['max_rod_angle'].iloc[0]):.1f} deg of +x")
    faster = feasible_faster = 0
    for n, key in enumerate(KEYS):
        rows = table.iloc[1 + len(STEPS) * n : 1 + len(STEPS) * (n + 1)]
        cells = []
        for step, (_, row) in zip(STEPS, rows.iterrows(), strict=True):
            folded = row["max_rod_angle"] > math.pi / 2
            cells.append(f"{step:+.0%}: {row['mean_speed']:.6f}{'*' if folded else ' '}")
            faster += row["mean_speed"] > v0
            feasible_faster += row["mean_speed"] > v0 and not folded
        print(f"  {key:<12} {'  '.join(cells)}")
    total = len(KEYS) * len(STEPS)
    verdict = "is" if feasible_faster == 0 else "is not"
    print(f"{faster} of {total} neighbours are faster, {feasible_faster} of them without folding (*: folded):")
    print(f"Table 1 {verdict} a local optimum of this model (our ground and rod length)")


if __name__ == "__main__":
    main()
