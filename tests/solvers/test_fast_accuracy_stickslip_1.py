"""Fast against reference, stick-slip friction: random gaits 1, 3, ..., 19."""

import pytest
from accuracy import check, compare

pytestmark = pytest.mark.slow


def test_fast_mean_speed_is_within_the_bar_of_the_reference_stickslip_part_1():
    check(compare("stickslip", 1))
