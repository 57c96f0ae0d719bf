"""Pose histories of the fusion: publishers interleaving, late readings, jumps, two parents."""

import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
from occgrid_ism.geometry.planar import compose
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.presets import preset
from occgrid_ism.ros.diagnostics import fusion_status
from occgrid_ism.ros.pose_sources import MAX_POSES, POSE_HISTORY, StampedPoses
from occgrid_ism.ros.range_fusion import RangeFusion
from occgrid_ism.ros.sensor_setup import Sensor
from ros_helpers import assert_maps_match
from sensor_msgs.msg import Range
from tf2_msgs.msg import TFMessage

SPEC = GridSpec(0.05, 120, 100, 0.0, 0.0)
MOUNT = (0.1, 0.0, 0.0)
T0 = 100 * 10 ** 9                                # stamps from 100 s
MS = 10 ** 6


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 10 ** 9)
    return msg


def _odometry(ns, pose):
    msg = _stamp(Odometry(), ns)
    msg.header.frame_id = 'map'
    msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
    msg.pose.pose.orientation.z = math.sin(pose[2] / 2)
    msg.pose.pose.orientation.w = math.cos(pose[2] / 2)
    return msg


def _range(ns, z=2.0, frame='sonar'):
    msg = _stamp(Range(field_of_view=math.radians(20), min_range=0.1, max_range=4.0, range=z),
                 ns)
    msg.header.frame_id = frame
    return msg


def _tf(ns, parent, child, pose):
    tf = _stamp(TransformStamped(), ns)
    tf.header.frame_id, tf.child_frame_id = parent, child
    tf.transform.translation.x, tf.transform.translation.y = pose[0], pose[1]
    tf.transform.rotation.z = math.sin(pose[2] / 2)
    tf.transform.rotation.w = math.cos(pose[2] / 2)
    return TFMessage(transforms=[tf])


def _mounted_fusion(**kwargs):
    sensor = Sensor('front', 'front_range', preset('generic'), 'mount', None, MOUNT)
    logs = []
    fusion = RangeFusion(OccupancyMapper(SPEC, prior=0.05), [sensor], 'map',
                         robot_pose_topic='odom', log=lambda level, text: logs.append(
                             (level, text)), **kwargs)
    return fusion, sensor, logs


def _latest_at_or_before(poses, stamp, tolerance_ns):
    """Return the pose the documented rule gives: the latest at or before the stamp."""
    before = [(t, p) for t, p in poses if t <= stamp]
    if not before:
        return None
    t, pose = max(before, key=lambda item: item[0])
    return pose if stamp - t <= tolerance_ns else None


def _core(sensor, poses):
    """Return a core mapper fed the readings ``(robot pose, z)`` at the sensor's mount."""
    mapper = OccupancyMapper(SPEC, prior=0.05)
    model = sensor.model(math.radians(20), 0.1, 4.0)
    for pose, z in poses:
        mapper.integrate(model, compose(pose, MOUNT), z)
    return mapper


def test_two_publishers_3_ms_apart_on_one_odometry_topic_pose_every_reading():
    # A driver (A) and an EKF (B) both publish on the odometry topic at 50 Hz, B's stamps 3 ms
    # behind A's and arriving just after them; each reading is delivered a pose period late.
    fusion, sensor, logs = _mounted_fusion()
    fusion.publishers = lambda topic: 2
    received, fused_poses = [], []
    now = T0

    def send_poses(k):
        for stamp, pose in ((T0 + 20 * MS * k, (0.5 + 0.02 * k, 1.0, 0.1)),
                            (T0 + 20 * MS * k - 3 * MS, (0.52 + 0.02 * k, 1.01, 0.12))):
            received.append((stamp, pose))
            fusion.on_pose('odom', _odometry(stamp, pose), now)

    send_poses(0)
    for k in range(38):
        send_poses(k + 1)
        stamp = T0 + 20 * MS * k + 10 * MS
        now += 20 * MS
        fusion.on_range(sensor, _range(stamp), now)
        pose = _latest_at_or_before(received, stamp, fusion.pose_topics['odom'].tolerance_ns)
        assert pose is not None
        fused_poses.append((pose, 2.0))
    fusion.expire(now + 10 ** 9)
    assert fusion.counters.fused == 38, fusion.counters.stats()
    np.testing.assert_array_equal(fusion.mapper.grid.log_odds,
                                  _core(sensor, fused_poses).grid.log_odds)
    # Every B pose came after a newer A pose: counted, warned once, reported.
    assert fusion.counters.poses_out_of_order == 39
    warned = [text for level, text in logs if 'out of stamp order' in text]
    assert len(warned) == 1 and 'odom' in warned[0] and '2 publisher(s)' in warned[0]
    status = fusion_status(fusion.counters, 'fusion', 'mapper')
    values = {kv.key: kv.value for kv in status.values}
    assert values['poses_out_of_order'] == '39' and status.level == DiagnosticStatus.WARN
    assert 'out of stamp order' in status.message
    status = fusion_status(fusion.counters, 'fusion', 'mapper')
    assert status.level == DiagnosticStatus.OK, 'nothing out of order since the last report'


def test_readings_0_7_s_late_find_their_pose_on_a_1_khz_topic():
    fusion, sensor, _ = _mounted_fusion()
    received = []
    for k in range(2001):                        # 2 s of poses at 1 kHz
        stamp, pose = T0 + k * MS, (0.5 + 0.0005 * k, 1.0 + 0.0002 * k, 0.1)
        received.append((stamp, pose))
        fusion.on_pose('odom', _odometry(stamp, pose), stamp)
    expected = []
    for k in range(10):                          # stamped 0.7-0.8 s before the newest pose
        stamp = T0 + 1200 * MS + 10 * MS * k + MS // 2
        fusion.on_range(sensor, _range(stamp), T0 + 2000 * MS)
        expected.append((_latest_at_or_before(received, stamp, 10 ** 8), 2.0))
    assert fusion.counters.fused == 10, fusion.counters.stats()
    np.testing.assert_array_equal(fusion.mapper.grid.log_odds,
                                  _core(sensor, expected).grid.log_odds)


def test_a_pose_topic_keeps_10_s_of_poses_and_at_most_max_poses():
    poses = StampedPoses(10 ** 8)
    for k in range(12001):                       # 12 s at 1 kHz
        poses.add(k * MS, (float(k), 0.0, 0.0))
    newest = 12000 * MS
    assert POSE_HISTORY == 10.0 and len(poses) == 10001
    assert poses.pose_at(newest - 9_900 * MS) == (2100.0, 0.0, 0.0)
    assert poses.pose_at(newest - 10_500 * MS) == 'no_pose', 'older than the history kept'
    # A flood at 100 kHz: the newest MAX_POSES poses, 32 bytes each.
    flood = StampedPoses(10 ** 8)
    for k in range(MAX_POSES + 50_000):
        flood.add(k * 10_000, (float(k), 0.0, 0.0))
    assert len(flood) == MAX_POSES
    assert flood.pose_at(50_000 * 10_000) == (50_000.0, 0.0, 0.0)
    assert flood.pose_at(49_999 * 10_000) == 'no_pose'
    assert flood._stamps.itemsize * len(flood._stamps) <= 2 * 8 * MAX_POSES


def test_a_pose_out_of_order_is_inserted_and_a_jump_back_clears():
    poses = StampedPoses(10 ** 8)
    assert [poses.add(t * MS, (float(t), 0.0, 0.0)) for t in (0, 20, 40, 37, 40)] == \
        ['in_order', 'in_order', 'in_order', 'out_of_order', 'in_order']
    assert len(poses) == 4 and poses.out_of_order == 1
    assert poses.pose_at(38 * MS) == (37.0, 0.0, 0.0)
    assert poses.pose_at(25 * MS) == (20.0, 0.0, 0.0)
    assert poses.add(1000 * MS, (1.0, 1.0, 0.0)) == 'in_order'
    assert poses.add(10 * MS, (2.0, 2.0, 0.0)) == 'out_of_order', 'within a second: kept'
    assert poses.add(2500 * MS, (3.0, 3.0, 0.0)) == 'in_order'
    assert poses.add(1400 * MS, (4.0, 4.0, 0.0)) == 'jump_back', 'more than a second back'
    assert len(poses) == 1 and poses.jumps_back == 1
    assert poses.newest() == 1400 * MS and poses.latest() == (4.0, 4.0, 0.0)
    fusion, _, logs = _mounted_fusion()
    fusion.on_pose('odom', _odometry(T0 + 5 * 10 ** 9, (1.0, 1.0, 0.0)), T0)
    fusion.on_pose('odom', _odometry(T0, (1.0, 1.0, 0.0)), T0)
    assert fusion.counters.pose_jumps_back == 1
    assert any('back in time' in text and 'odom' in text for _, text in logs)


def _tf_fusion():
    sensor = Sensor('front', 'front_range', preset('generic'), 'tf', 'sonar')
    logs = []
    fusion = RangeFusion(OccupancyMapper(SPEC, prior=0.05), [sensor], 'map',
                         log=lambda level, text: logs.append((level, text)))
    return fusion, sensor, logs


def test_a_frame_with_two_parents_from_two_publishers_still_poses_every_reading():
    # Publisher A gives base_link in map, publisher B in odom (map -> odom static): the same
    # robot, B's stamps 10 ms after A's. The robot moves on a line, so either parent's history
    # interpolates to its true pose.
    fusion, sensor, logs = _tf_fusion()
    odom = (1.0, 0.5, 0.0)
    fusion.on_tf(_tf(0, 'map', 'odom', odom), T0, static=True)
    fusion.on_tf(_tf(0, 'base_link', 'sonar', MOUNT), T0, static=True)

    def robot(ns):
        t = (ns - T0) * 1e-9
        return (1.2 + 0.5 * t, 1.0 + 0.2 * t, 0.3)

    def send(k):
        a, b = T0 + 20 * MS * k, T0 + 20 * MS * k + 10 * MS
        fusion.on_tf(_tf(a, 'map', 'base_link', robot(a)), a)
        x, y, yaw = robot(b)
        fusion.on_tf(_tf(b, 'odom', 'base_link', (x - odom[0], y - odom[1], yaw)), b)

    send(0)
    send(1)
    expected = []
    for k in range(1, 39):                       # from where both histories hold the stamp
        send(k + 1)
        stamp = T0 + 20 * MS * k + 5 * MS
        fusion.on_range(sensor, _range(stamp), T0 + 20 * MS * (k + 1) + 10 * MS)
        expected.append((robot(stamp), 2.0))
    fusion.expire(T0 + 10 ** 10)
    assert fusion.counters.fused == 38, fusion.counters.stats()
    assert_maps_match(fusion.mapper.grid.log_odds, _core(sensor, expected).grid.log_odds)
    assert fusion.counters.tf_parent_switches > 70
    warned = [text for _, text in logs if 'two parents' in text]
    assert len(warned) == 1 and "'base_link'" in warned[0]
    assert "'map'" in warned[0] and "'odom'" in warned[0]
    status = fusion_status(fusion.counters, 'fusion', 'mapper')
    assert status.level == DiagnosticStatus.WARN and 'TF parent switch' in status.message


def test_a_growing_map_refuses_a_far_pose_with_a_count():
    sensor = Sensor('front', 'front_range', preset('generic'), 'topic', 'front_pose')
    mapper = OccupancyMapper(GridSpec(0.05, 64, 64), prior=0.05, storage='tiled', tile_size=32,
                             grow=True, grow_max_cells=256 * 256)
    fusion = RangeFusion(mapper, [sensor], 'map')
    fusion.on_pose('front_pose', _odometry(T0, (1000.0, -1000.0, 0.0)), T0)
    fusion.on_range(sensor, _range(T0, frame='front'), T0)
    assert fusion.counters.stats()['dropped'] == {'grow_limit': 1}
    assert (mapper.spec.width, mapper.spec.height) == (64, 64)


def test_a_bag_with_two_pose_publishers_interleaving_is_mapped_whole(tmp_path):
    from occgrid_ism.tools import map_from_bag
    from test_map_from_bag import (_core_map, _params_file, _pose, _range, _types, _write_bag,
                                   T0_NS)
    ts = _types()
    messages, received, expected = [], [], []
    for k in range(40):                          # two publishers, 3 ms apart, 50 Hz each
        for stamp, pose in ((T0_NS + 20 * MS * k, (0.02 * k, 0.5, 0.1)),
                            (T0_NS + 20 * MS * k - 3 * MS, (0.02 * k + 0.01, 0.52, 0.12))):
            messages.append(('/sensor_pose', T0_NS + 20 * MS * k + MS, _pose(ts, stamp, pose)))
            received.append((stamp, pose))
        if k >= 2:                               # each reading logged a pose period late
            stamp = T0_NS + 20 * MS * (k - 2) + 10 * MS
            messages.append(('/range', T0_NS + 20 * MS * k + 2 * MS,
                             _range(ts, stamp, 1.5 + 0.05 * (k % 7))))
            expected.append((_latest_at_or_before(received, stamp, 10 ** 8),
                             1.5 + 0.05 * (k % 7)))
    bag = _write_bag(tmp_path / 'bag', messages)
    params = _params_file(tmp_path / 'p.yaml', {'topic': 'range', 'pose_topic': 'sensor_pose'})
    config = map_from_bag.read_config(map_from_bag.load_parameters([params]))
    logs = []
    result = map_from_bag.map_bag(bag, config, log=lambda level, text: logs.append(text))
    assert result.fusion.counters.fused == 38, result.fusion.counters.stats()
    assert_maps_match(result.mapper.grid.log_odds, _core_map(expected).grid.log_odds)
    assert result.fusion.counters.poses_out_of_order == 40
    assert any('out of stamp order' in line for line in logs)
    assert any('poses out of stamp order 40' in line for line in map_from_bag.summary(result))
