"""
Where a reading's sensor pose comes from: a fixed pose, a pose topic, a robot pose, or TF.

Each source answers :meth:`pose_at` with a pose ``(x, y, yaw)`` in the map frame at a reading's
stamp, or with why it has none: :data:`WAIT` (it may still arrive, so the reading waits in the
mapper's pending queue) or a drop reason. Sources hold plain numbers; the node and the offline
bag mapper feed them messages.
"""

from collections import deque
import math

from occgrid_ism.geometry.transforms import TransformBuffer, TransformError
from occgrid_ism.ros.conversions import planar_pose, stamp_ns

__all__ = ['WAIT', 'StaticPose', 'StampedPoses', 'TfPoses', 'pose_of_message',
           'ROBOT_POSE_TYPES']

#: The answer of a source whose pose for a reading may still arrive.
WAIT = 'wait'

#: Message types a robot pose topic may carry, by parameter value, with their ROS type names.
ROBOT_POSE_TYPES = {
    'pose_stamped': 'geometry_msgs/msg/PoseStamped',
    'odometry': 'nav_msgs/msg/Odometry',
    'pose_with_covariance_stamped': 'geometry_msgs/msg/PoseWithCovarianceStamped',
}


def pose_of_message(msg):
    """
    Return ``(stamp_ns, frame_id, x, y, yaw)`` of a PoseStamped, Odometry or PoseWithCovariance.

    Odometry and PoseWithCovarianceStamped nest the pose one level deeper (``pose.pose``).
    Raises ValueError for a zero or non-finite quaternion, or a non-finite position.
    """
    pose = msg.pose.pose if hasattr(msg.pose, 'pose') else msg.pose
    x, y, yaw, _ = planar_pose(pose.position, pose.orientation)
    return stamp_ns(msg.header.stamp), msg.header.frame_id, x, y, yaw


class StaticPose:
    """A sensor fixed in the map frame (parameter ``pose``)."""

    reason = 'no_pose'

    def __init__(self, pose):
        self.pose = tuple(pose)

    def pose_at(self, stamp, frame_id='', final=False):
        """Return the fixed pose, whatever the stamp."""
        return self.pose


class StampedPoses:
    """
    Poses of one topic (a sensor's PoseStamped, or the robot's pose), kept for pairing.

    A reading takes the latest pose at or before its stamp, if at most ``tolerance_ns`` older.
    A reading newer than every pose waits for the next one.
    """

    reason = 'no_pose'

    def __init__(self, tolerance_ns, size=512):
        self.tolerance_ns = int(tolerance_ns)
        self.poses = deque(maxlen=size)          # (stamp_ns, (x, y, yaw)), ascending stamps

    def add(self, stamp, pose):
        """Store a pose; a stamp older than the newest (bag loop, sim reset) clears history."""
        if self.poses and stamp < self.poses[-1][0]:
            self.poses.clear()
        self.poses.append((int(stamp), tuple(pose)))

    def newest(self):
        """Stamp of the newest pose, or None."""
        return self.poses[-1][0] if self.poses else None

    def latest(self):
        """Return the newest pose ``(x, y, yaw)``, or None."""
        return self.poses[-1][1] if self.poses else None

    def pose_at(self, stamp, frame_id='', final=False):
        """
        Return the pose for a reading at ``stamp``, :data:`WAIT`, or ``'no_pose'``.

        A reading newer than every pose waits for the next one (which may be closer to its
        stamp), unless this is its ``final`` try.
        """
        newest = self.newest()
        if newest is None or (stamp > newest and not final):
            return WAIT
        for t, pose in reversed(self.poses):
            if t <= stamp:
                return pose if stamp - t <= self.tolerance_ns else self.reason
        return self.reason


class TfPoses:
    """
    Sensor poses from TF: the pose of a reading's frame in the map frame at its stamp.

    Lookups never extrapolate: a reading whose transform is not there yet waits (the node
    drops it as ``no_transform`` after ``transform_tolerance``); one older than the history
    kept is dropped at once. Roll and pitch are projected
    out; a frame tilted more than ``max_tilt`` is reported once through ``on_tilt``.
    """

    reason = 'no_transform'

    def __init__(self, map_frame, max_tilt=math.pi, on_tilt=None, cache_time=10.0):
        self.map_frame = map_frame
        self.max_tilt = float(max_tilt)
        self.on_tilt = on_tilt
        self.buffer = TransformBuffer(cache_time=cache_time)
        self._tilt_reported = set()

    def add_message(self, msg, static=False):
        """
        Store every transform of a tf2_msgs/TFMessage.

        Returns ``(stored, bad, jumped)``: transforms kept, transforms refused (a bad
        quaternion, a non-finite value, a frame that is its own parent), and whether one of
        them went back in time so that the dynamic history was cleared.
        """
        stored = bad = 0
        jumped = False
        for tf in msg.transforms:
            t = tf.transform
            try:
                cleared = self.buffer.set_transform(
                    tf.header.frame_id, tf.child_frame_id, stamp_ns(tf.header.stamp),
                    (t.translation.x, t.translation.y, t.translation.z),
                    (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w), static=static)
            except ValueError:
                bad += 1
                continue
            stored += 1
            jumped = jumped or bool(cleared)
        return stored, bad, jumped

    def pose_at(self, stamp, frame_id, final=False):
        """Return the pose of ``frame_id`` in the map frame at ``stamp``, or :data:`WAIT`."""
        if not frame_id:
            return self.reason
        try:
            transform = self.buffer.lookup(self.map_frame, frame_id, stamp)
        except TransformError as exc:
            # Older than the history kept: that transform never comes back.
            return self.reason if exc.future is False else WAIT
        x, y, yaw, tilt = transform.planar()
        if tilt > self.max_tilt and frame_id not in self._tilt_reported:
            self._tilt_reported.add(frame_id)
            if self.on_tilt is not None:
                self.on_tilt(frame_id, tilt)
        return x, y, yaw
