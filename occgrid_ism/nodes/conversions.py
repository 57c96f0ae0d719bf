"""Message <-> core conversions: Range readings (REP 117), poses, OccupancyGrid."""

from array import array
import math

from geometry_msgs.msg import Pose
from nav_msgs.msg import OccupancyGrid

__all__ = ['classify_range', 'yaw_of', 'pose_xyyaw', 'occupancy_grid_msg', 'stamp_ns',
           'DROP_REASONS']

DROP_REASONS = ('too_close', 'invalid', 'out_of_range', 'bad_limits', 'bad_fov', 'no_pose',
                'rejected')


def classify_range(value, min_range, max_range):
    """
    Classify a Range reading per REP 117.

    Parameters
    ----------
    value, min_range, max_range : float
        ``range``, ``min_range`` and ``max_range`` of the message.

    Returns
    -------
    tuple
        ``('hit', z)`` for a valid in-range value, ``('miss', None)`` for ``+Inf`` (no return
        within range: free-space evidence), else ``('drop', reason)`` with reason
        ``too_close`` (-Inf), ``invalid`` (NaN), ``bad_limits`` or ``out_of_range``.

    """
    if not (math.isfinite(min_range) and math.isfinite(max_range)
            and 0.0 <= min_range < max_range):
        return 'drop', 'bad_limits'
    if min_range <= value <= max_range:            # False for NaN and +-Inf
        return 'hit', float(value)
    if value == -math.inf:
        return 'drop', 'too_close'
    if value == math.inf:
        return 'miss', None
    if math.isnan(value):
        return 'drop', 'invalid'
    return 'drop', 'out_of_range'


def yaw_of(q):
    """Yaw (rotation about z) of a geometry_msgs/Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_xyyaw(pose):
    """``(x, y, yaw)`` of a geometry_msgs/Pose."""
    return float(pose.position.x), float(pose.position.y), yaw_of(pose.orientation)


def pose_msg(x, y, yaw):
    """geometry_msgs/Pose of a planar pose."""
    msg = Pose()
    msg.position.x, msg.position.y = float(x), float(y)
    msg.orientation.z, msg.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
    return msg


def stamp_ns(stamp):
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def occupancy_grid_msg(spec, data, stamp):
    """nav_msgs/OccupancyGrid of a grid spec and its int8 ``data`` (-1 unknown, 0..100)."""
    msg = OccupancyGrid()
    msg.header.frame_id = spec.frame_id
    msg.header.stamp = stamp
    msg.info.map_load_time = stamp
    msg.info.resolution = float(spec.resolution)
    msg.info.width = spec.width
    msg.info.height = spec.height
    msg.info.origin = pose_msg(spec.origin_x, spec.origin_y, 0.0)
    msg.data = array('b', data.tobytes())
    return msg
