"""Is Table 1 a local optimum of the mean speed? Each of the five parameters moved by +-5 % and +-1 %.

Run: ``python examples/table1_sensitivity.py``.  Prints the mean speed at Table 1 (the reference
scenario, soft start on) and at each one-at-a-time neighbour, with the fast integrator (checked).
"""

from __future__ import annotations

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
    print(f"Table 1: mean speed {v0:.6f} m/s")
    better = 0
    for n, key in enumerate(KEYS):
        row = [table["mean_speed"].iloc[1 + 4 * n + j] for j in range(len(STEPS))]
        cells = "  ".join(f"{step:+.0%}: {v:.6f}" for step, v in zip(STEPS, row, strict=True))
        print(f"  {key:<12} {cells}")
        better += sum(v > v0 for v in row)
    verdict = "is" if better == 0 else "is not"
    print(f"{better} of {len(KEYS) * len(STEPS)} neighbours are faster: Table 1 {verdict} a local optimum here")


if __name__ == "__main__":
    main()
