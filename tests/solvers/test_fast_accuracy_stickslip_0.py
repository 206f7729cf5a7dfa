"""Fast against reference, stick-slip friction: the reference scenario and random gaits 2, 4, ..., 20."""

import pytest
from accuracy import check, compare

pytestmark = pytest.mark.slow


def test_fast_mean_speed_is_within_the_bar_of_the_reference_stickslip_part_0():
    check(compare("stickslip", 0))
