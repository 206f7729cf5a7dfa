"""Grid specs: the three forms, exact bounds, and every kind of bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wormsim import ConfigError, Params
from wormsim.search import Grid, parse_axis
from wormsim.search._store import chunk_shape, units


def test_linear_range_includes_both_bounds():
    axis = parse_axis("joints.k=100:1000:10")
    assert axis.key == "joints.k"
    assert axis.values == tuple(np.linspace(100, 1000, 10))
    assert axis.values[0] == 100.0 and axis.values[-1] == 1000.0


def test_log_range_is_geometric_with_exact_ends():
    axis = parse_axis("joints.b=log:5:500:3")
    assert axis.values[0] == 5.0 and axis.values[-1] == 500.0
    assert math.isclose(axis.values[1], 50.0, rel_tol=1e-12)


def test_explicit_list_keeps_order_and_single_value():
    assert parse_axis("drive.omega=4,1,2").values == (4.0, 1.0, 2.0)
    assert parse_axis("drive.A=0.5").values == (0.5,)
    assert parse_axis("drive.A=0.5:0.5:1").values == (0.5,)


def test_integer_keys_take_integers():
    assert parse_axis("body.N=5:20:4").values == (5, 10, 15, 20)
    assert parse_axis("body.N=log:3:48:5").values == (3, 6, 12, 24, 48)  # geomspace round-off forgiven
    assert all(isinstance(v, int) for v in parse_axis("body.N=5,10").values)


BAD = [
    ("joints.stiff=1:2:3", "unknown key joints.stiff"),
    ("muscle.A=1,2", "unknown table [muscle]"),
    ("ground.friction=1,2", "only numeric keys can be scanned"),
    ("joints.k=1000:100:10", "inverted range"),
    ("joints.k=100:100:5", "empty range"),
    ("joints.k=100:1000:0", "empty range"),
    ("drive.A=1:2:1", "one step needs LO = HI"),
    ("joints.k=100:1000:ten", "is not an integer"),
    ("joints.k=100:1000:2.5", "is not an integer"),
    ("joints.k=a:1000:3", "is not a number"),
    ("joints.k=100:1000", "three fields"),
    ("joints.b=log:0:10:3", "needs LO > 0"),
    ("joints.k=1,,2", "empty entry"),
    ("joints.k=1,2,1", "repeated values"),
    ("joints.k=nan,1", "not finite"),
    ("body.N=5:20:3", "takes integers"),
    ("joints.k", "expected KEY=LO:HI:N"),
]


@pytest.mark.parametrize(("spec", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_specs_name_the_problem(spec, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_axis(spec)


def test_grid_points_are_c_ordered_and_checked():
    grid = Grid([parse_axis("joints.k=1,2"), parse_axis("drive.A=0.1,0.2,0.3")], Params())
    assert grid.shape == (2, 3) and grid.size == 6
    assert [grid.point(i) for i in grid.indices()][1] == {"joints.k": 1.0, "drive.A": 0.2}
    with pytest.raises(ConfigError, match="more than once"):
        Grid([parse_axis("joints.k=1,2"), parse_axis("joints.k=3")], Params())
    with pytest.raises(ConfigError, match="joints.k = -1.0: must be >= 0"):
        Grid([parse_axis("joints.k=-1,2")], Params()).check()
    # a combination that only fails together: mu0 < mu at one grid point
    coupled = Grid([parse_axis("ground.mu=0.3,0.5"), parse_axis("ground.mu0=0.4,0.6")], Params())
    with pytest.raises(ConfigError, match="grid point ground.mu=0.5, ground.mu0=0.4"):
        coupled.check()


@pytest.mark.parametrize("shape", [(10, 10, 10, 10, 10), (3, 7), (1,), (5, 1, 2), (40,)])
@pytest.mark.parametrize("points", [1, 7, 32])
def test_units_tile_the_grid_exactly_once(shape, points):
    chunks = chunk_shape(shape, points)
    assert 1 <= math.prod(chunks) <= max(points, 1)
    seen = np.zeros(shape, dtype=int)
    for unit in units(shape, chunks):
        seen[unit.region] += 1
        assert len(unit.indices()) == unit.size
    assert (seen == 1).all()
