"""Message conversions: REP 117 classification, poses, OccupancyGrid; no rclpy.init."""

import math

from builtin_interfaces.msg import Time
import numpy as np
from occgrid_ism.grid import GridSpec
from occgrid_ism.nodes.conversions import (classify_range, occupancy_grid_msg, pose_msg,
                                           pose_xyyaw)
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


@pytest.mark.parametrize('yaw', [0.0, 0.5, -2.0, math.pi - 1e-9])
def test_pose_round_trip(yaw):
    x, y, got = pose_xyyaw(pose_msg(1.5, -2.0, yaw))
    assert (x, y) == (1.5, -2.0)
    assert math.isclose(math.remainder(got - yaw, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_occupancy_grid_message():
    spec = GridSpec(0.05, 4, 3, -1.0, 2.0, 'odom')
    data = np.array([-1, 0, 50, 100] * 3, dtype=np.int8)
    msg = occupancy_grid_msg(spec, data, Time(sec=3))
    assert msg.header.frame_id == 'odom' and msg.header.stamp.sec == 3
    assert (msg.info.width, msg.info.height) == (4, 3)
    assert msg.info.resolution == pytest.approx(0.05)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-1.0, 2.0)
    assert list(msg.data) == list(data)
