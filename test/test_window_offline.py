"""A rolling window mapped from a bag equals the live node's, far poses and missing frames too."""

import math
import time

import numpy as np
from occgrid_ism.ros.mapper_config import read_config
from occgrid_ism.ros.window import MAX_COORDINATE
from occgrid_ism.tools import map_from_bag
import pytest
from rclpy.serialization import serialize_message
from ros_helpers import ros_context, spin_until
from test_map_from_bag import _write_bag
from test_map_modes_node import _Harness, _range, _tf, _window_params, MOUNT
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.ros

#: Robot x, y of each step: it drives, jumps 1e307 m away for one TF message, and comes back.
STEPS = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.2), (1e307, 0.0), (1.2, 0.2), (2.5, -0.6)]


def _live_run(tmp_path, params):
    """Drive the node over DDS; return it and the bag of what it was sent (log times: sends)."""
    sent = []

    def send(publisher, topic, msg):
        publisher.publish(msg)
        sent.append((topic, time.time_ns(), (_TYPES[topic], serialize_message(msg))))

    with ros_context() as (context, executor):
        h = _Harness(context, executor, params)
        send(h.tf_static, '/tf_static', TFMessage(transforms=[
            _tf('base_link', 'front_link', h.stamp(0.0), MOUNT)]))
        for k, (x, y) in enumerate(STEPS):
            t = h.stamp(0.1 * k)
            send(h.tf, '/tf', TFMessage(transforms=[_tf('map', 'base_link', t, (x, y, 0.3))]))
            spin_until(executor, lambda: False, 0.3)      # the window follows (every 50 ms)
            for z in (1.2, 2.0):
                send(h.ranges, '/front_range', _range(t, z))
            spin_until(executor, lambda: False, 0.3)
        assert spin_until(executor, lambda: h.mapper.fusion.counters.received == 2 * len(STEPS))
        mapper = h.mapper
        live = (mapper.spec, mapper.mapper.grid.log_odds.copy(), mapper.window.shifts,
                mapper.window.refused, mapper.stats())
    return live, _write_bag(tmp_path / 'run', sent)


_TYPES = {'/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage',
          '/front_range': 'sensor_msgs/msg/Range'}


def test_a_rolling_window_bag_gives_the_live_map_and_origin(tmp_path):
    params = _window_params(recentre_distance=0.25)
    (spec, log_odds, shifts, refused, stats), bag = _live_run(tmp_path, params)
    assert refused == 1                      # the far pose: counted, the node still running
    assert shifts >= 3 and stats['fused'] == 2 * (len(STEPS) - 1)
    assert stats['dropped']['off_map'] == 2  # the readings taken 1e307 m away
    result = map_from_bag.map_bag(bag, read_config(params))
    assert (result.spec.origin_x, result.spec.origin_y) == (spec.origin_x, spec.origin_y)
    assert (result.spec.origin_x, result.spec.origin_y) != (-2.0, -1.5)   # it did move
    assert result.fusion.counters.stats()['fused'] == stats['fused']
    offline = result.mapper.grid.log_odds
    assert np.array_equal(offline, log_odds), f'{(offline != log_odds).sum()} cells differ'
    assert (np.abs(offline) > 0.01).sum() > 100


def test_a_window_that_follows_tf_reads_tf_though_no_sensor_does():
    config = read_config(_window_params(**{'sensors.front.pose': [0.0, 0.0, 0.0]}))
    fusion, names, window = _fusion_and_window(config, [])
    routes = map_from_bag._routes({'/front_range': {'sensor_msgs/msg/Range'},
                                   '/tf': {'tf2_msgs/msg/TFMessage'}}, config, fusion, names,
                                  window)
    assert set(routes) == {'/front_range', '/tf'}
    with pytest.raises(map_from_bag.BagInputError, match='the rolling window'):
        map_from_bag._routes({'/front_range': {'sensor_msgs/msg/Range'}}, config, fusion,
                             names, window)


def _fusion_and_window(config, logged):
    from occgrid_ism.ros.mapper_config import build_mapper
    from occgrid_ism.ros.range_fusion import RangeFusion
    from occgrid_ism.ros.window import WindowFollower
    _, mapper = build_mapper(config)
    fusion = RangeFusion.from_config(mapper, config)
    return fusion, map_from_bag.TopicNames(), WindowFollower(fusion, config,
                                                             lambda *a: logged.append(a))


def test_the_follower_names_a_missing_robot_frame_once_and_refuses_far_positions():
    from test_map_from_bag import _tf as bag_tf, _types
    logged = []
    config = read_config(_window_params(robot_frame='base_footprint'))
    fusion, _, window = _fusion_and_window(config, logged)
    assert not window.follow() and logged == []           # no TF yet: nothing to say
    ts = _types()
    fusion.on_tf(bag_tf(ts, 10**9, 'map', 'base_link', (1.0, 0.0, 0.0)), 10**9)
    for _ in range(3):
        assert not window.follow()
    assert len(logged) == 1, logged
    level, text = logged[0]
    assert level == 'warning' and "'base_footprint'" in text and 'base_link' in text
    # The frame appears, far away: refused, counted, said once, the window unchanged.
    logged.clear()
    origin = (fusion.mapper.spec.origin_x, fusion.mapper.spec.origin_y)
    for k, x in enumerate([1e307, 2 * MAX_COORDINATE, math.inf]):
        stamp = (k + 2) * 10**9
        tf = bag_tf(ts, stamp, 'map', 'base_footprint', (x, 0.0, 0.0))
        fusion.on_tf(tf, stamp)
        assert not window.follow()
    assert window.refused >= 2 and len(logged) == 1 and 'not moved' in logged[0][1]
    assert (fusion.mapper.spec.origin_x, fusion.mapper.spec.origin_y) == origin
    fusion.on_tf(bag_tf(ts, 9 * 10**9, 'map', 'base_footprint', (3.0, 0.0, 0.0)), 9 * 10**9)
    assert window.follow() and fusion.mapper.spec.origin_x == pytest.approx(1.0)
