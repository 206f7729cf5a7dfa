"""Regression pins: short runs of the reference worm, its variants, the snake, the sidewinder, the earthworm and
spatial gaits, against the metrics a release computed for them (``data/release_pins.json``, written by
``data/make_release_pins.py`` in that release's own environment).

These are not validations (the physics is validated against closed forms, second solvers and published models
elsewhere): they guard the rewrites that must not change a result.  A pin moves only with a change that is meant
to move results, and then the pins are written anew from the release that has the change, with the reason in the
changelog.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from wormsim import Params, simulate_metrics

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
from make_release_pins import METRICS, runs  # noqa: E402

PINS = json.loads((DATA / "release_pins.json").read_text())
RTOL = 1e-9
"""Relative tolerance of a pinned float: the last bits may move where operations are reordered (a sum taken in
another order), nothing more."""
ROUNDING_FLOOR = {"max_constraint_error": 1e-13}
"""Absolute tolerances of the metrics that are rounding errors themselves: the rods' relative length error after
the projection is a few units in the last place (1e-14), and a reordered sum changes it by as much again; 1e-13 is
still a thousand times below what any step error would show."""


def test_the_pins_are_the_runs_of_this_tree():
    assert set(PINS["runs"]) == set(runs())


@pytest.mark.parametrize("name", sorted(runs()))
def test_a_pinned_run_keeps_its_metrics(name):
    metrics = simulate_metrics(Params().updated(runs()[name]))
    pinned = PINS["runs"][name]
    for key in METRICS:
        value, expected = getattr(metrics, key), pinned[key]
        if isinstance(expected, int) or not math.isfinite(expected):
            assert value == expected, key
        else:
            bound = max(RTOL * abs(expected), ROUNDING_FLOOR.get(key, 0.0))
            assert abs(value - expected) <= bound, (key, value, expected)
