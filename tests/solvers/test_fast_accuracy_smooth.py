"""Fast against reference, smooth friction: the reference scenario and 20 random gaits."""

import pytest
from accuracy import check, compare

pytestmark = pytest.mark.slow


def test_fast_mean_speed_is_within_the_bar_of_the_reference_smooth():
    check(compare("smooth"))
