"""
A rolling window kept centred on the robot: one follower for the node and the bag mapper.

The node calls :meth:`WindowFollower.follow` every :data:`FOLLOW_PERIOD` seconds and before
each publication; ``map_from_bag`` calls :meth:`WindowFollower.tick` with each message's log
time, which follows at the same period of the bag's clock. Both read the robot's position from
the fusion's own pose sources, so a bag recentres the window where the node did.
"""

from occgrid_ism.geometry.transforms import TransformError

__all__ = ['WindowFollower', 'FOLLOW_PERIOD', 'MAX_COORDINATE']

#: Seconds between checks of the window's centre against the robot's position.
FOLLOW_PERIOD = 0.05

#: Largest |x| or |y| of a robot position the window follows, metres: beyond any map frame
#: (10^6 km), and still resolved to 0.2 um by a float. A position beyond it is refused.
MAX_COORDINATE = 1e9


class WindowFollower:
    """
    Recentre a rolling window on the robot when it moved beyond ``recentre_distance``.

    Parameters
    ----------
    fusion : RangeFusion
        The per-reading path: its pose topics and TF hold the robot's poses.
    config : SimpleNamespace
        From ``declare_mapper``: ``robot_frame``, ``robot_pose_topic``, ``frame_id``,
        ``recentre_distance``; the window follows ``robot_pose_topic`` when a sensor has a
        ``mount``, else ``robot_frame`` in TF.
    log : callable
        ``log(level, text)``: what stops the window from following is said once.

    """

    def __init__(self, fusion, config, log=lambda level, text: None):
        self.fusion = fusion
        self.mapper = fusion.mapper
        self.log = log
        self.frame_id = config.frame_id
        self.robot_frame = config.robot_frame
        self.robot_pose_topic = config.robot_pose_topic
        self.recentre_distance = float(config.recentre_distance)
        self.follows_pose_topic = any(s.pose_kind == 'mount' for s in fusion.sensors)
        self.shifts = 0
        self.refused = 0
        self._next_ns = None
        self._refused_position = None
        self._said = set()

    def describe(self):
        """Say what the window follows, for the start-up line."""
        follows = (self.robot_pose_topic if self.follows_pose_topic else
                   f'TF frame {self.robot_frame}')
        return f'rolling window following {follows}, recentred beyond {self.recentre_distance} m'

    @property
    def needs_tf(self):
        """Whether the window reads the robot's position from TF."""
        return not self.follows_pose_topic

    def robot_position(self):
        """
        Return the robot's ``(x, y)`` in ``frame_id`` now, or None while it is not known.

        From the newest pose on ``robot_pose_topic`` when a sensor has a mount, else from TF:
        ``robot_frame`` at the latest time its transforms have in common.
        """
        if self.follows_pose_topic:
            poses = self.fusion.pose_topics.get(self.robot_pose_topic)
            latest = None if poses is None else poses.latest()
            return None if latest is None else latest[:2]
        buffer = self.fusion.tf.buffer
        try:
            transform = buffer.lookup(self.frame_id, self.robot_frame, 0)
        except (TransformError, ValueError):
            self._say_why_not(buffer.frames())
            return None
        x, y, _, _ = transform.planar()
        return x, y

    def _say_why_not(self, frames):
        """Say once why TF gives no robot position, when TF has frames but not the robot's."""
        if not frames:
            return                              # no TF yet: nothing to say
        known = ', '.join(frames)
        if self.robot_frame not in frames:
            self._say('frame', f'rolling window: robot_frame {self.robot_frame!r} is not in TF '
                      f'(its frames: {known}); the window does not follow the robot until it '
                      'is (set robot_frame)')
        elif self.frame_id not in frames:
            self._say('map', f'rolling window: frame_id {self.frame_id!r} is not in TF (its '
                      f'frames: {known}); the window does not follow the robot until it is')

    def _say(self, key, text):
        if key not in self._said:
            self._said.add(key)
            self.log('warning', text)

    def follow(self):
        """
        Recentre the window if the robot moved far enough; return whether it shifted.

        A position the window cannot follow (not finite, or beyond :data:`MAX_COORDINATE`)
        is counted in ``refused`` (once however often it is checked), said once, and leaves
        the window where it is.
        """
        position = self.robot_position()
        if position is None:
            return False
        x, y = position
        try:
            if not (abs(x) <= MAX_COORDINATE and abs(y) <= MAX_COORDINATE):
                raise ValueError(f'robot position ({x!r}, {y!r}) is not finite or beyond '
                                 f'{MAX_COORDINATE:g} m')
            shifted = self.mapper.follow(x, y, self.recentre_distance)
        except (ValueError, ArithmeticError) as exc:
            if position != self._refused_position:       # each position counts once
                self._refused_position = position
                self.refused += 1
            self._say('refused', f'rolling window not moved: {exc} (positions refused are '
                      'counted in window_positions_refused)')
            return False
        if shifted == (0, 0):
            return False
        self.shifts += 1
        self.fusion.dirty = True
        return True

    def tick(self, now_ns):
        """Follow at :data:`FOLLOW_PERIOD` of the clock ``now_ns`` (a bag's log time)."""
        if self._next_ns is not None and now_ns < self._next_ns:
            return False
        self._next_ns = now_ns + int(FOLLOW_PERIOD * 1e9)
        return self.follow()
