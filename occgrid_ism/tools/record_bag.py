r"""
record_bag: record topics into a rosbag2 bag (sqlite3 or mcap) with the ``rosbags`` writer.

For tests, and for users without ``ros2 bag``::

    ros2 run occgrid_ism record_bag -o run1 range sensor_pose /tf /tf_static
    ros2 run occgrid_ism record_bag -o run1 --storage mcap --duration 30 \
        range:sensor_msgs/msg/Range sensor_pose:geometry_msgs/msg/PoseStamped

A topic's type is given after a colon, or taken from the graph once a publisher appears (the
recorder subscribes then). Each topic is subscribed with a QoS its publishers can serve:
reliable only if every publisher is, transient local (so latched messages such as
``/tf_static`` and ``map`` arrive) only if every publisher is; a topic with no publisher yet is
subscribed best effort and volatile, which any publisher matches, except ``/tf_static`` and
``map`` topics, which are reliable and transient local by convention (nodes/qos.py). The
offered QoS written to the bag is that subscription's, so a player republishes alike.

A message's log time is its arrival on the recorder's clock, made strictly increasing, so the
bag's order is the order of arrival in either storage. The bag is written under a temporary
name beside OUTPUT and renamed when it is closed (on SIGINT, SIGTERM or after --duration):
OUTPUT is absent or a complete bag, never half of one.
"""

import argparse
import importlib
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

from occgrid_ism.ros.qos import MAP_QOS, TF_STATIC_QOS
from occgrid_ism.ros.spin import run_node
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from rclpy.utilities import remove_ros_args

__all__ = ['BagRecorder', 'subscription_qos', 'parse_topic', 'main']

#: Storage plugins of the writer.
STORAGES = ('sqlite3', 'mcap')


def parse_topic(text):
    """
    Return ``(topic, type or None)`` of ``TOPIC`` or ``TOPIC:pkg/msg/Type`` (``pkg/Type`` too).

    Raises ValueError for an empty topic or a malformed type.
    """
    topic, _, msgtype = text.partition(':')
    if not topic:
        raise ValueError(f'topic {text!r}: empty name')
    if not msgtype:
        return topic, None
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise ValueError(f'topic {text!r}: type {msgtype!r} is not pkg/msg/Type')
    return topic, '/'.join(parts)


def _is_latched_by_convention(topic):
    return topic == '/tf_static' or topic.rsplit('/', 1)[-1] == 'map'


def subscription_qos(topic, publishers, depth):
    """
    Return the QoS to record ``topic`` with, given its publishers' QoS profiles.

    Parameters
    ----------
    topic : str
        Absolute topic name.
    publishers : list of QoSProfile
        Profiles of the publishers seen in the graph (may be empty).
    depth : int
        Queue depth of the subscription.

    Returns
    -------
    QoSProfile
        Reliable if every publisher is reliable, transient local if every one is (with no
        publisher: best effort and volatile, except ``/tf_static`` and ``map`` topics).

    """
    if publishers:
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in publishers)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in publishers)
    else:
        reliable = latched = _is_latched_by_convention(topic)
    convention = TF_STATIC_QOS if topic == '/tf_static' else MAP_QOS
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=int(depth),
        reliability=convention.reliability if reliable else qos_profile_sensor_data.reliability,
        durability=convention.durability if latched else qos_profile_sensor_data.durability)


def _bag_qos(profile):
    """Return the rosbags Qos of an rclpy QoSProfile (deadlines and leases: the defaults)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    default = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, profile.depth,
               QosReliability[profile.reliability.name.upper()],
               QosDurability[profile.durability.name.upper()], default, default,
               QosLiveliness.AUTOMATIC, default, False)


def _message_class(msgtype):
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class _AtomicBag:
    """A rosbags Writer on a temporary directory beside ``output``, renamed when closed."""

    def __init__(self, output, storage):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.output = Path(output).absolute()
        self.output.parent.mkdir(parents=True, exist_ok=True)
        self.temp = Path(tempfile.mkdtemp(prefix=f'.{self.output.name}.',
                                          suffix='.tmp', dir=self.output.parent))
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.writer = Writer(self.temp / self.output.name, version=9, storage_plugin=plugin)
        self.writer.open()
        self.closed = False

    def close(self):
        """Finish the bag and rename it to ``output``; return the path."""
        if self.closed:
            return self.output
        self.closed = True
        try:
            self.writer.close()
            os.rename(self.temp / self.output.name, self.output)
        finally:
            shutil.rmtree(self.temp, ignore_errors=True)
        return self.output


class BagRecorder(Node):
    """Record the given topics into a rosbag2 bag, each with a QoS its publishers serve."""

    def __init__(self, options, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        from rosbags.typesys import get_typestore, Stores
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.depth = options.qos_depth
        self.duration = options.duration
        self.wanted = {}                          # absolute topic -> type or None
        for topic, msgtype in options.topics:
            self.wanted[self.resolve_topic_name(topic)] = msgtype
        self.bag = _AtomicBag(options.output, options.storage)
        self.counts = {}
        self._recorded = {}
        self._last_ns = 0
        self._start = time.monotonic()
        self._warned_waiting = False
        self._timer = self.create_timer(0.1, self._discover)
        self._discover()
        self.get_logger().info(f'recording {", ".join(self.wanted)} into {self.bag.output}')

    def _discover(self):
        """Timer: subscribe to each wanted topic whose type is given or now in the graph."""
        graph = dict(self.get_topic_names_and_types())
        for topic, msgtype in self.wanted.items():
            if topic in self._recorded:
                continue
            if msgtype is None:
                known = [t for t in graph.get(topic, []) if t in self.typestore.types]
                if not known:
                    continue
                msgtype = known[0]
            self._subscribe(topic, msgtype)
        missing = [t for t in self.wanted if t not in self._recorded]
        if not missing:
            self._timer.cancel()
        elif not self._warned_waiting and time.monotonic() - self._start > 5.0:
            self._warned_waiting = True
            self.get_logger().warning(f'waiting for a publisher of {", ".join(missing)}')

    def _subscribe(self, topic, msgtype):
        publishers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        qos = subscription_qos(topic, publishers, self.depth)
        connection = self.bag.writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=[_bag_qos(qos)])
        self.counts[topic] = 0
        self._recorded[topic] = self.create_subscription(
            _message_class(msgtype), topic, lambda data: self._write(topic, connection, data),
            qos, raw=True)
        self.get_logger().info(f'{topic}: {msgtype}, {qos.reliability.name.lower()}, '
                               f'{qos.durability.name.lower()}')

    def _write(self, topic, connection, data):
        now = max(self.get_clock().now().nanoseconds, self._last_ns + 1)
        self._last_ns = now
        self.bag.writer.write(connection, now, bytes(data))
        self.counts[topic] += 1

    def finished(self):
        """Whether the --duration is over."""
        return self.duration > 0 and time.monotonic() - self._start >= self.duration

    def close(self):
        """Close the bag (renamed into place); return its path."""
        return self.bag.close()

    def destroy_node(self):
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def _parser():
    parser = argparse.ArgumentParser(
        prog='record_bag', allow_abbrev=False,
        description='Record topics into a rosbag2 bag with the rosbags writer (written under a '
        'temporary name and renamed when complete). Stops on SIGINT, SIGTERM or --duration.')
    parser.add_argument('topics', nargs='+', metavar='TOPIC[:TYPE]',
                        help='topic, optionally with its type (pkg/msg/Type); without one the '
                        'type comes from the graph once a publisher appears')
    parser.add_argument('-o', '--output', required=True,
                        help='bag directory to create (must not exist)')
    parser.add_argument('--storage', choices=STORAGES, default='sqlite3')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds (0: until SIGINT/SIGTERM)')
    parser.add_argument('--qos-depth', type=int, default=1000,
                        help='queue depth of each subscription (default %(default)s)')
    return parser


def parse_args(argv):
    """Parse the command line (without the program name or ``--ros-args``); exit 2 if bad."""
    from rosbags.typesys import get_typestore, Stores
    parser = _parser()
    options = parser.parse_args(argv)
    try:
        options.topics = [parse_topic(t) for t in options.topics]
    except ValueError as exc:
        parser.error(str(exc))
    store = get_typestore(Stores.ROS2_JAZZY).types
    for topic, msgtype in options.topics:
        if msgtype is None:
            continue
        if msgtype not in store:
            parser.error(f'topic {topic}: type {msgtype} is not in the ROS 2 Jazzy typestore')
        try:
            _message_class(msgtype)
        except (ImportError, AttributeError):
            parser.error(f'topic {topic}: type {msgtype} cannot be imported')
    if os.path.lexists(options.output):
        parser.error(f'output {options.output} exists; the recorder only creates new bags')
    if options.duration < 0 or options.qos_depth < 1:
        parser.error('--duration must be >= 0 and --qos-depth >= 1')
    return options


def _finish(node, executor, interrupted):
    path = node.close()
    total = sum(node.counts.values())
    counts = ', '.join(f'{t} {n}' for t, n in node.counts.items())
    node.get_logger().info(f'wrote {path}: {total} messages ({counts})')


def main(args=None):
    """Record until SIGINT, SIGTERM or --duration; exit 0 (2 for a bad command line)."""
    argv = sys.argv if args is None else list(args)
    options = parse_args(remove_ros_args(argv)[1:])
    return run_node(lambda: BagRecorder(options), 'bag_recorder', argv,
                    done=lambda node: node.finished(), finish=_finish)


if __name__ == '__main__':
    sys.exit(main())
