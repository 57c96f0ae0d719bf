"""Which Range readings carry evidence (REP 117, FOV checks with float32 tolerance); no ROS."""

import math

import numpy as np
from occgrid_ism.model.readings import classify_range, classify_reading
import pytest


@pytest.mark.parametrize('value, expected', [
    (1.0, ('hit', 1.0)), (0.2, ('hit', 0.2)), (5.0, ('hit', 5.0)),
    (math.inf, ('miss', None)), (-math.inf, ('drop', 'too_close')),
    (math.nan, ('drop', 'invalid')), (0.1, ('drop', 'out_of_range')),
    (5.01, ('drop', 'out_of_range')), (-1.0, ('drop', 'out_of_range')),
])
def test_classify_range_follows_rep_117(value, expected):
    assert classify_range(value, 0.2, 5.0) == expected


@pytest.mark.parametrize('lo, hi', [(math.nan, 5.0), (0.2, math.inf), (3.0, 1.0), (-1.0, 2.0)])
def test_bad_limits_are_dropped(lo, hi):
    assert classify_range(1.0, lo, hi) == ('drop', 'bad_limits')


def test_a_180_degree_fov_as_float32_is_accepted_and_modelled_at_pi():
    fov32 = float(np.float32(math.pi))
    assert fov32 > math.pi                          # what a Range message carries
    reading = classify_reading(1.0, fov32, 0.1, 4.0)
    assert reading.kind == 'hit' and reading.fov == math.pi


@pytest.mark.parametrize('fov', [0.0, -0.1, math.nan, math.inf, 3.2, math.pi * (1 + 1e-6)])
def test_fovs_outside_the_half_plane_are_dropped(fov):
    reading = classify_reading(1.0, fov, 0.1, 4.0)
    assert (reading.kind, reading.reason) == ('drop', 'bad_fov')


def test_a_configured_fov_wins_over_the_message_and_is_split_by_segment():
    reading = classify_reading(1.0, math.nan, 0.1, 4.0, configured_fov=math.radians(48),
                               segments=8)
    assert reading.kind == 'hit' and reading.fov == pytest.approx(math.radians(6))


def test_a_miss_is_fused_at_infinity_and_drops_say_why():
    assert classify_reading(math.inf, 0.3, 0.1, 4.0)[:2] == ('miss', math.inf)
    drop = classify_reading(9.0, 0.3, 0.1, 4.0)
    assert drop.kind == 'drop' and drop.reason == 'out_of_range' and '9.0' in drop.detail
