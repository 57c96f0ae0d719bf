"""ism_mapper's map modes in process: a rolling window over TF and pose topics, a growing map."""

import math
import os

from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import OccupancyGrid
import numpy as np
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.presets import preset
from occgrid_ism.nodes.ism_mapper import IsmMapper
from occgrid_ism.ros.conversions import pose_msg
from occgrid_ism.ros.mapper_config import build_mapper, declare_mapper
from occgrid_ism.ros.parameter_files import FileParameters
from occgrid_ism.ros.parameters import ParameterError
from occgrid_ism.ros.qos import MAP_QOS, TF_QOS, TF_STATIC_QOS
import pytest
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from ros_helpers import ros_context, spin_until
from sensor_msgs.msg import Range
from std_msgs.msg import UInt64
from tf2_msgs.msg import TFMessage
import yaml

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = preset('generic').model(math.radians(20), 0.1, 4.0)
MOUNT = (0.2, 0.0, 0.0)


def _tf(parent, child, stamp, pose):
    tf = TransformStamped()
    tf.header.frame_id, tf.child_frame_id = parent, child
    tf.header.stamp = stamp
    tf.transform.translation.x, tf.transform.translation.y = pose[0], pose[1]
    tf.transform.rotation.z = math.sin(pose[2] / 2)
    tf.transform.rotation.w = math.cos(pose[2] / 2)
    return tf


def _range(stamp, value, frame='front_link'):
    msg = Range(field_of_view=math.radians(20), min_range=0.1, max_range=4.0, range=value)
    msg.header.stamp, msg.header.frame_id = stamp, frame
    return msg


class _Harness:
    """A mapper and a peer that publishes readings, TF and poses and collects maps."""

    def __init__(self, context, executor, params):
        self.executor = executor
        self.mapper = IsmMapper(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.peer = Node('peer', context=context)
        executor.add_node(self.mapper)
        executor.add_node(self.peer)
        self.ranges = self.peer.create_publisher(Range, 'front_range', qos_profile_sensor_data)
        self.tf = self.peer.create_publisher(TFMessage, '/tf', TF_QOS)
        self.tf_static = self.peer.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
        self.poses = self.peer.create_publisher(PoseStamped, 'robot_pose',
                                                qos_profile_sensor_data)
        self.sensor_poses = self.peer.create_publisher(PoseStamped, 'front_pose',
                                                       qos_profile_sensor_data)
        self.maps, self.received = [], []
        self.peer.create_subscription(OccupancyGrid, 'map', self.maps.append, MAP_QOS)
        self.peer.create_subscription(UInt64, 'ism_mapper/readings_received',
                                      lambda m: self.received.append(m.data), MAP_QOS)
        assert spin_until(executor, lambda: self.ranges.get_subscription_count() > 0 and
                          self.maps)
        self.t0 = self.peer.get_clock().now()

    def stamp(self, seconds):
        return (self.t0 + Duration(nanoseconds=int(seconds * 1e9))).to_msg()

    def wait_origin(self, x, y, timeout=5.0):
        """Wait for a published map with its origin at (x, y); return it."""
        def arrived():
            return self.maps and abs(self.maps[-1].info.origin.position.x - x) < 1e-6 and \
                abs(self.maps[-1].info.origin.position.y - y) < 1e-6
        assert spin_until(self.executor, arrived, timeout), (
            f'origin {self.maps[-1].info.origin.position.x}, '
            f'{self.maps[-1].info.origin.position.y}, not {x}, {y}')
        return self.maps[-1]

    def fused(self, n, timeout=5.0):
        assert spin_until(self.executor, lambda: self.mapper.stats()['fused'] >= n, timeout)


def _window_params(**extra):
    params = {'resolution': 0.05, 'width': 80, 'height': 60, 'origin': [-2.0, -1.5],
              'prior': 0.05, 'publish_rate': 20.0, 'rolling_window': True,
              'recentre_distance': 0.3, 'sensors.names': ['front'],
              'sensors.front.topic': 'front_range', 'sensors.front.preset': 'generic'}
    params.update(extra)
    return params


def _published_matches(msg, big, edge_cells=3):
    """Assert a published window shows what a large fixed grid shows on the same cells."""
    info, res = msg.info, msg.info.resolution
    ox = round((info.origin.position.x - big.spec.origin_x) / res)
    oy = round((info.origin.position.y - big.spec.origin_y) / res)
    whole = big.grid.occupancy_data().reshape(big.spec.height, big.spec.width)
    block = whole[oy:oy + info.height, ox:ox + info.width]
    data = np.array(msg.data, dtype=np.int8).reshape(info.height, info.width)
    differ = (data != block).sum()
    assert differ <= edge_cells, f'{differ} cells differ'
    assert (data >= 0).sum() > 50


def test_a_rolling_window_follows_the_robot_over_tf():
    with ros_context() as (context, executor):
        h = _Harness(context, executor, _window_params())
        h.tf_static.publish(TFMessage(transforms=[
            _tf('base_link', 'front_link', h.stamp(0.0), MOUNT)]))
        big = OccupancyMapper(GridSpec(0.05, 400, 400, -10.0, -10.0), prior=0.05)
        # (robot x, y) and the window origin its documented rule gives: the window moves
        # when the robot is more than 0.3 m from its centre, to centre on the robot.
        steps = [((0.0, 0.0), (-2.0, -1.5)), ((0.5, 0.0), (-1.5, -1.5)),
                 ((1.0, 0.2), (-1.0, -1.3)), ((1.2, 0.2), (-1.0, -1.3)),
                 ((2.5, -0.6), (0.5, -2.1))]
        for k, ((x, y), origin) in enumerate(steps):
            t = h.stamp(0.1 * k)
            h.tf.publish(TFMessage(transforms=[_tf('map', 'base_link', t, (x, y, 0.0))]))
            msg = h.wait_origin(*origin)
            assert (msg.info.width, msg.info.height) == (80, 60)
            if k == 2:
                h.ranges.publish(_range(t, 1.5))
                h.fused(1)
                big.integrate(MODEL, (x + MOUNT[0], y + MOUNT[1], 0.0), 1.5)
                assert spin_until(executor, lambda: h.maps[-1].data.tolist().count(-1) <
                                  80 * 60 - 50)
                _published_matches(h.maps[-1], big)
        assert h.mapper.window.shifts == 3
        # The last window kept the cells of the reading it still covers.
        _published_matches(h.maps[-1], big)


def test_a_rolling_window_follows_the_robot_pose_topic_with_mounted_sensors():
    params = _window_params(**{'sensors.front.mount': list(MOUNT),
                               'robot_pose_type': 'pose_stamped'})
    with ros_context() as (context, executor):
        h = _Harness(context, executor, params)
        assert spin_until(executor, lambda: h.poses.get_subscription_count() > 0)
        for k, ((x, y), origin) in enumerate([((0.6, 0.0), (-1.4, -1.5)),
                                              ((0.6, -1.0), (-1.4, -2.5))]):
            ps = PoseStamped()
            ps.header.stamp, ps.header.frame_id = h.stamp(0.1 * k), 'map'
            ps.pose = pose_msg(x, y, 0.0)
            h.poses.publish(ps)
            h.wait_origin(*origin)


def test_a_rolling_window_with_fixed_sensors_still_follows_the_robot_in_tf():
    params = _window_params(**{'sensors.front.pose': [0.0, 0.0, 0.0]})
    with ros_context() as (context, executor):
        h = _Harness(context, executor, params)
        assert spin_until(executor, lambda: h.tf.get_subscription_count() > 0)
        h.tf.publish(TFMessage(transforms=[_tf('map', 'base_link', h.stamp(0.0),
                                               (-0.5, 0.4, 0.0))]))
        h.wait_origin(-2.5, -1.1)


def _grow_params(**extra):
    params = {'resolution': 0.05, 'width': 40, 'height': 40, 'origin': [0.0, 0.0],
              'prior': 0.05, 'publish_rate': 20.0, 'storage': 'tiled', 'tile_size': 16,
              'grow': True, 'sensors.names': ['front'], 'sensors.front.topic': 'front_range',
              'sensors.front.preset': 'generic', 'sensors.front.pose_topic': 'front_pose'}
    params.update(extra)
    return params


def test_a_growing_map_is_republished_with_its_new_origin_and_size_only_when_changed():
    with ros_context() as (context, executor):
        h = _Harness(context, executor, _grow_params())
        assert spin_until(executor, lambda: h.sensor_poses.get_subscription_count() > 0)
        first = h.maps[-1]
        assert (first.info.width, first.info.height) == (40, 40)
        big = OccupancyMapper(GridSpec(0.05, 400, 400, -10.0, -10.0), prior=0.05)
        ps = PoseStamped()
        ps.header.stamp, ps.header.frame_id = h.stamp(0.0), 'map'
        ps.pose = pose_msg(1.0, 1.0, 0.0)
        h.sensor_poses.publish(ps)
        assert spin_until(executor, lambda: h.mapper.fusion.pose_topics['front_pose'].newest())
        h.ranges.publish(_range(h.stamp(0.01), 1.5, frame='front'))
        h.fused(1)
        big.integrate(MODEL, (1.0, 1.0, 0.0), 1.5)
        # The reach of 4 m around (1, 1): 62 cells below the origin, 63 beyond the far
        # side, so 4 tiles of 16 cells on each side.
        msg = h.wait_origin(-3.2, -3.2)
        assert (msg.info.width, msg.info.height) == (40 + 8 * 16, 40 + 8 * 16)
        _published_matches(msg, big)
        # Nothing changes: no new map. A reading dropped: the count, not the map.
        count = len(h.maps)
        spin_until(executor, lambda: False, 0.4)
        assert len(h.maps) == count, 'an unchanged map is not published again'
        h.ranges.publish(_range(h.stamp(0.02), math.nan, frame='front'))
        assert spin_until(executor, lambda: h.received and h.received[-1] == 2)
        spin_until(executor, lambda: False, 0.2)
        assert len(h.maps) == count
        # A publication forced now converts nothing and sends the same map.
        assert h.mapper.mapper.grid.converted_cells > 0
        h.mapper.publish_map()
        assert h.mapper.mapper.grid.converted_cells == 0
        assert spin_until(executor, lambda: len(h.maps) == count + 1)
        assert h.maps[-1].data == msg.data and h.maps[-1].info.width == msg.info.width


@pytest.mark.parametrize('name', ['rolling.yaml', 'building.yaml'])
def test_the_config_files_of_the_modes_load(name):
    with open(os.path.join(ROOT, 'config', name)) as f:
        values = yaml.safe_load(f)['ism_mapper']['ros__parameters']
    declare = FileParameters(values)
    config = declare_mapper(declare)
    assert declare.unknown() == []
    spec, mapper = build_mapper(config)
    if name == 'rolling.yaml':
        assert config.rolling_window and mapper.storage == 'dense'
        assert config.recentre_distance < 0.5 * spec.width * spec.resolution
    else:
        assert mapper.storage == 'tiled' and mapper.grid.tiles == 0
        assert (spec.width, spec.height, spec.resolution) == (4000, 4000, 0.05)


@pytest.mark.parametrize('values, needle', [
    ({'storage': 'sparse'}, "'storage'"),
    ({'storage': 'tiled', 'tile_size': 48}, "'tile_size'"),
    ({'grow': True}, "'grow'"),
    ({'storage': 'tiled', 'grow': True, 'width': 600, 'grow_max_side': 500}, "'grow_max_side'"),
    ({'rolling_window': True, 'storage': 'tiled'}, "'rolling_window'"),
    ({'rolling_window': True, 'width': 100, 'height': 50, 'recentre_distance': 0.5},
     "'recentre_distance'"),
    ({'robot_frame': '/'}, "'robot_frame'"),
])
def test_bad_mode_parameters_name_the_parameter(values, needle):
    values['sensors'] = {'names': ['a']}
    with pytest.raises(ParameterError, match=needle):
        declare_mapper(FileParameters(values))


def test_bad_mode_parameters_stop_the_node():
    with ros_context() as (context, _):
        with pytest.raises(ParameterError, match='rolling_window'):
            IsmMapper(context=context, parameter_overrides=[
                Parameter(k, value=v) for k, v in _window_params(storage='tiled').items()])
