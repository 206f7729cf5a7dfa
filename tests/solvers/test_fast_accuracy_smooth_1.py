"""Fast against reference, smooth friction: random gaits 1, 3, ..., 19."""

import pytest
from accuracy import check, compare

pytestmark = pytest.mark.slow


def test_fast_mean_speed_is_within_the_bar_of_the_reference_smooth_part_1():
    check(compare("smooth", 1))
