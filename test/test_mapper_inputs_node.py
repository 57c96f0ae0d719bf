"""ism_mapper in process: pose inputs the graph gets wrong, TF before readings, confined saves."""

import contextlib
import math
import os
import time

from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from occgrid_ism.nodes.ism_mapper import IsmMapper
from occgrid_ism.ros.mapper_config import declare_mapper, GROW_MAX_CELLS
from occgrid_ism.ros.parameter_files import FileParameters
from occgrid_ism.ros.parameters import ParameterError
from occgrid_ism.ros.qos import TF_QOS, TF_STATIC_QOS
import pytest
import rclpy
from rclpy.context import Context
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from ros_helpers import ros_context, spin_until
from sensor_msgs.msg import Range
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.ros


def _params(tmp_path, **extra):
    values = {'resolution': 0.05, 'width': 60, 'height': 60, 'origin': [-1.5, -1.5],
              'prior': 0.05, 'publish_rate': 20.0, 'map_path': str(tmp_path / 'maps' / 'saved'),
              'sensors.names': ['front'], 'sensors.front.topic': 'front_range',
              'sensors.front.preset': 'generic'}
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.fixture
def warnings(monkeypatch):
    """Record every warning a logger gives."""
    texts = []
    original = RcutilsLogger.warning

    def record(self, message, **kwargs):
        texts.append(message)
        return original(self, message, **kwargs)

    monkeypatch.setattr(RcutilsLogger, 'warning', record)
    return texts


@contextlib.contextmanager
def _other_participant(name='other_peer'):
    """Yield a node of another DDS participant (one participant holds one type a topic)."""
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    node = Node(name, context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_auto_with_two_pose_types_on_the_topic_says_so_once_naming_them(tmp_path, warnings):
    with ros_context() as (context, executor), _other_participant('driver') as driver, \
            _other_participant('ekf') as ekf:
        publishers = [driver.create_publisher(Odometry, 'robot_pose', qos_profile_sensor_data),
                      ekf.create_publisher(PoseStamped, 'robot_pose', qos_profile_sensor_data)]
        peer = Node('peer', context=context)
        executor.add_node(peer)
        assert spin_until(executor, lambda: len(dict(peer.get_topic_names_and_types()).get(
            '/robot_pose', [])) == 2), 'both types on the topic before the mapper starts'
        mapper = IsmMapper(context=context, parameter_overrides=_params(
            tmp_path, **{'sensors.front.mount': [0.0, 0.0, 0.0]}))
        executor.add_node(mapper)

        def said():
            return [w for w in warnings if 'robot_pose_type' in w]
        assert spin_until(executor, said, timeout=5.0)
        spin_until(executor, lambda: False, 0.5)              # several checks later: still once
        text, = said()
        assert 'nav_msgs/msg/Odometry' in text and 'geometry_msgs/msg/PoseStamped' in text
        assert '/robot_pose' in text and 'odometry' in text and 'pose_stamped' in text
        assert mapper._robot_pose_subscribed is None
        del publishers


def test_a_pose_type_beside_the_one_subscribed_is_warned_about(tmp_path, warnings):
    with ros_context() as (context, executor), _other_participant() as peer:
        mapper = IsmMapper(context=context, parameter_overrides=_params(
            tmp_path, **{'sensors.front.mount': [0.0, 0.0, 0.0],
                         'robot_pose_type': 'odometry'}))
        executor.add_node(mapper)
        other = peer.create_publisher(PoseStamped, 'robot_pose', qos_profile_sensor_data)
        assert spin_until(executor, lambda: any('also carries' in w for w in warnings), 5.0)
        text, = [w for w in warnings if 'also carries' in w]
        assert 'geometry_msgs/msg/PoseStamped' in text and 'nav_msgs/msg/Odometry' in text
        del other


def _tf(parent, child, stamp, x):
    tf = TransformStamped()
    tf.header.frame_id, tf.child_frame_id, tf.header.stamp = parent, child, stamp
    tf.transform.translation.x = x
    tf.transform.rotation.w = 1.0
    return TFMessage(transforms=[tf])


def test_a_reading_whose_transform_sits_in_the_tf_queue_is_fused_not_expired(tmp_path):
    with ros_context() as (context, executor):
        mapper = IsmMapper(context=context, parameter_overrides=_params(tmp_path))
        peer = Node('peer', context=context)
        executor.add_node(mapper)
        executor.add_node(peer)
        tf = peer.create_publisher(TFMessage, '/tf', TF_QOS)
        tf_static = peer.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
        assert spin_until(executor, lambda: tf.get_subscription_count() > 0)
        now = peer.get_clock().now()
        tf_static.publish(_tf('base_link', 'sonar', now.to_msg(), 0.1))
        assert spin_until(executor, lambda: 'sonar' in mapper.fusion.tf.buffer.frames())
        # The transforms around the reading's stamp reach the node's /tf queue, but the
        # executor has not handled them (a busy node) when the reading comes and expires.
        stamp = now.nanoseconds
        for dt in (0, 100_000_000):
            t = now.__class__(nanoseconds=stamp + dt, clock_type=now.clock_type).to_msg()
            tf.publish(_tf('map', 'base_link', t, 0.2))
        time.sleep(1.0)                          # delivered to the node's queue meanwhile
        reading = Range(field_of_view=math.radians(20), min_range=0.1, max_range=4.0,
                        range=1.0)
        reading.header.frame_id = 'sonar'
        reading.header.stamp = now.__class__(nanoseconds=stamp + 50_000_000,
                                             clock_type=now.clock_type).to_msg()
        sensor = mapper.sensors[0]
        arrival = mapper._now_ns()
        mapper.fusion.on_range(sensor, reading, arrival)
        mapper.fusion.expire(arrival + 10 ** 9)
        assert mapper.stats()['fused'] == 1, mapper.stats()


def _service(executor, peer, name):
    client = peer.create_client(Trigger, f'ism_mapper/{name}')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, future.done)
    return future.result()


def test_saves_stay_in_the_map_directory_fixed_at_start_up(tmp_path):
    outside = tmp_path / 'outside'
    outside.mkdir()
    (tmp_path / 'maps').mkdir()
    os.symlink(outside, tmp_path / 'maps' / 'link')
    with ros_context() as (context, executor):
        mapper = IsmMapper(context=context, parameter_overrides=_params(tmp_path))
        peer = Node('peer', context=context)
        executor.add_node(mapper)
        executor.add_node(peer)
        for path in (str(tmp_path / 'maps' / '..' / 'outside' / 'map'),
                     str(tmp_path / 'maps' / 'link' / 'map'), '/tmp/map', 'map'):
            result, = mapper.set_parameters([Parameter('map_path', value=path)])
            assert not result.successful and 'outside the map directory' in result.reason
            assert str(tmp_path / 'maps') in result.reason
        assert mapper.get_parameter('map_path').value == str(tmp_path / 'maps' / 'saved')
        assert mapper.get_parameter('map_directory').value == ''
        result, = mapper.set_parameters([Parameter('map_directory', value='/')])
        assert not result.successful and 'read-only' in result.reason
        # Inside it, at any depth: accepted and saved there.
        inside = tmp_path / 'maps' / 'floor' / '..' / 'floor1' / 'map'
        assert mapper.set_parameters([Parameter('map_path', value=str(inside))])[0].successful
        assert _service(executor, peer, 'save_map').success
        assert (tmp_path / 'maps' / 'floor1' / 'map.yaml').exists()
        # A directory swapped for a link outside after the check: refused at the save.
        assert mapper.set_parameters([Parameter(
            'map_path', value=str(tmp_path / 'maps' / 'later' / 'map'))])[0].successful
        os.symlink(outside, tmp_path / 'maps' / 'later')
        response = _service(executor, peer, 'save_map')
        assert not response.success and 'outside the map directory' in response.message
        assert list(outside.iterdir()) == [], 'nothing written outside'


def test_a_map_path_outside_a_given_map_directory_stops_the_node(tmp_path):
    with ros_context() as (context, _):
        with pytest.raises(ParameterError, match="'map_directory'"):
            IsmMapper(context=context, parameter_overrides=_params(
                tmp_path, map_directory=str(tmp_path / 'elsewhere')))


@pytest.mark.parametrize('values, needle', [
    ({'storage': 'tiled', 'grow': True, 'width': 600, 'height': 600, 'grow_max_cells': 1000},
     "'grow_max_cells'"),
    ({'grow_max_cells': 0}, 'grow_max_cells'),
])
def test_a_cell_budget_below_the_map_is_refused(values, needle):
    values['sensors'] = {'names': ['a']}
    with pytest.raises(ParameterError, match=needle):
        declare_mapper(FileParameters(values))


def test_the_default_cell_budget_bounds_a_growing_map():
    config = declare_mapper(FileParameters({'storage': 'tiled', 'grow': True,
                                            'sensors': {'names': ['a']}}))
    assert config.grow_max_cells == GROW_MAX_CELLS == 32_000_000
