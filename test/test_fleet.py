"""Two simulated robots in their own namespaces and frames feed one mapper over DDS and TF."""

import math
import os

import numpy as np
from occgrid_ism.nodes.ism_mapper import IsmMapper
import pytest
from rclpy.parameter import Parameter
from ros_helpers import ros_context, spin_until

pytestmark = pytest.mark.ros

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
CORRIDOR = os.path.join(ROOT, 'config', 'scenes', 'corridor_loop.yaml')
#: Far apart in the corridor loop: a 2 m sensor of one never sees the other's cells.
PATHS = {'robot1': [(1.0, 3.0), (1.0, 1.0)], 'robot2': [(15.0, 9.0), (15.0, 7.0)]}


def _simulator(context, ns):
    from occgrid_ism.nodes.robot_simulator import RobotSimulator
    (x0, y0), (x1, y1) = PATHS[ns]
    values = {'scene_file': CORRIDOR, 'time_scale': 8.0, 'waypoints': [x0, y0, x1, y1],
              'speed': 1.0, 'tf_rate': 20.0, 'frame_prefix': f'{ns}/',
              'sensors.names': ['left'], 'sensors.left.preset': 'vl53l0x',
              'sensors.left.mount': [0.0, 0.12, math.pi / 2], 'sensors.left.rate': 15.0}
    return RobotSimulator(context=context, namespace=ns, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()])


def _distance_to_path(x, y, path):
    (x0, y0), (x1, y1) = path
    ex, ey = x1 - x0, y1 - y0
    t = np.clip(((x - x0) * ex + (y - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
    return np.hypot(x0 + t * ex - x, y0 + t * ey - y)


def test_two_robots_feed_one_mapper_and_their_frames_never_mix(tmp_path):
    params = {'resolution': 0.05, 'width': 340, 'height': 220, 'origin': [-0.5, -0.5],
              'prior': 0.01, 'fuse_misses': True, 'publish_rate': 5.0,
              'map_path': str(tmp_path / 'fleet'),
              'sensors.names': ['r1', 'r2'],
              'sensors.r1.topic': '/robot1/left/range', 'sensors.r1.preset': 'vl53l0x',
              'sensors.r2.topic': '/robot2/left/range', 'sensors.r2.preset': 'vl53l0x'}
    with ros_context() as (context, executor):
        mapper = IsmMapper(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        executor.add_node(mapper)
        sims = {ns: _simulator(context, ns) for ns in PATHS}
        for sim in sims.values():
            executor.add_node(sim)
        assert spin_until(executor, lambda: all(s.done for s in sims.values()), timeout=40.0)
        sent = {ns: s.sent for ns, s in sims.items()}
        assert spin_until(executor, lambda: sum(
            c['accepted'] + sum(c['dropped'].values())
            for c in mapper.stats()['sensors'].values()) >= sum(sent.values()), timeout=10.0)
        counts = mapper.stats()['sensors']
        for name, ns in (('r1', 'robot1'), ('r2', 'robot2')):
            assert sent[ns] > 10
            assert counts[name]['accepted'] >= 0.95 * sent[ns], counts   # both contribute
        observed = mapper.mapper.grid.observed.reshape(220, 340)
        rows, cols = np.nonzero(observed)
        x, y = -0.5 + (cols + 0.5) * 0.05, -0.5 + (rows + 0.5) * 0.05
        near = {ns: _distance_to_path(x, y, path) < 2.3 for ns, path in PATHS.items()}
        # Each reading lands beside its own robot: nowhere else, and beside both robots.
        assert np.all(near['robot1'] | near['robot2'])
        assert near['robot1'].sum() > 200 and near['robot2'].sum() > 200
