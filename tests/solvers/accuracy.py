"""Shared by the fast-vs-reference accuracy tests (one file per friction model, so they run in parallel)."""

from __future__ import annotations

from wormsim import Params, SimulationError, simulate
from wormsim.gaits import random_gaits

GAITS = 20
SEED = 2026
SHORT = {"run.t_end": 14.0, "run.t_settle": 4.0}
"""Random gaits run 14 s (window from 4 s) to keep the suite short; the reference scenario runs its 30 s."""
REFERENCE = {"solver.integrator": "reference", "solver.rtol": 1e-4, "solver.atol": 1e-7}
"""Tight enough for a bar of 1 %: on the reference scenario (stick-slip) rtol 1e-4 is within 1.7e-7 (relative) of
rtol 1e-7, and on eight of the random gaits (both friction laws) within 5.7e-6 of rtol 1e-5 (relative to the larger
of the speed and 1e-3 m/s): two thirds of its cost per run, three quarters of the four tests' time."""


def bar(reference: float) -> float:
    """The accuracy bar: 1 % of the reference mean speed or 1e-3 m/s, whichever is larger."""
    return max(0.01 * abs(reference), 1e-3)


PARTS = 2
"""The 21 cases are split in two halves (one test file each), so that the suite's workers share them."""


def cases(part: int) -> list[tuple[int, Params]]:
    """(number, params) of one half: case 0 is the reference scenario, 1..20 the random gaits."""
    every = [Params(), *(p.updated(SHORT) for p in random_gaits(GAITS, seed=SEED))]
    return [(i, p) for i, p in enumerate(every) if i % PARTS == part]


def compare(friction: str, part: int) -> list[tuple[int, float, float | None, str]]:
    """(case, reference speed, fast speed or None, fast status) for one half of the cases."""
    rows = []
    for i, params in cases(part):
        params = params.updated({"ground.friction": friction})
        try:
            ref = simulate(params.updated(REFERENCE)).metrics.mean_speed
        except SimulationError:
            continue  # the bar applies where the reference succeeds
        try:
            fast = simulate(params.updated({"solver.integrator": "fast"})).metrics.mean_speed
            rows.append((i, ref, fast, "ok"))
        except SimulationError as exc:
            rows.append((i, ref, None, exc.cause))
    return rows


def check(rows: list[tuple[int, float, float | None, str]]) -> None:
    assert len(rows) >= (GAITS + 1) // PARTS  # the reference succeeded on (nearly) all of them
    ok = [r for r in rows if r[2] is not None]
    assert len(ok) >= len(rows) - 1  # 'inaccurate' is allowed, but not as a way out
    for gait, ref, fast, status in rows:
        if fast is None:
            assert status.startswith("inaccurate"), (gait, status)
        else:
            assert abs(fast - ref) <= bar(ref), (gait, ref, fast)
