"""Message conversions: poses, quaternions, OccupancyGrid; no rclpy.init."""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
import numpy as np
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.ros.conversions import occupancy_grid_msg, planar_pose, pose_msg, pose_xyyaw
import pytest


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


def _pose(x=0.0, y=0.0, q=(0.0, 0.0, 0.0, 1.0)):
    msg = Pose()
    msg.position.x, msg.position.y = x, y
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = q
    return msg


def test_quaternions_are_normalised():
    # (0, 0, 1, 1) is 90 degrees about z once normalised (116.6 degrees if taken as unit).
    _, _, yaw = pose_xyyaw(_pose(q=(0.0, 0.0, 1.0, 1.0)))
    assert yaw == pytest.approx(math.pi / 2)


@pytest.mark.parametrize('q', [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, math.nan, 1.0),
                               (math.inf, 0.0, 0.0, 1.0)])
def test_zero_and_non_finite_quaternions_are_bad_poses(q):
    with pytest.raises(ValueError):
        pose_xyyaw(_pose(q=q))


@pytest.mark.parametrize('x', [math.nan, math.inf])
def test_non_finite_positions_are_bad_poses(x):
    with pytest.raises(ValueError):
        pose_xyyaw(_pose(x=x))


def test_yaw_comes_from_the_full_rotation_of_a_tilted_frame():
    # Yaw 0.7 then roll 0.4 about the new x axis: the x axis keeps its heading 0.7.
    yaw, roll = 0.7, 0.4
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    q = (cy * sr, sy * sr, sy * cr, cy * cr)          # q_yaw * q_roll
    x, y, got, tilt = planar_pose(_pose().position, _pose(q=q).orientation)
    assert got == pytest.approx(yaw) and tilt == pytest.approx(roll)
