"""The mobile robot core: path following, firing schedule, readings, odometry, scene robots."""

import cmath
import math
import os

import numpy as np
from occgrid_ism.model.presets import segment_yaws
from occgrid_ism.sim.robot import (BasePose, OdometryDrift, PathFollower, Reading,
                                   ring_from_description, Robot, uniform_ring)
from occgrid_ism.sim.scene import load_scene, Scene, SceneError
from occgrid_ism.sim.simulator import sample_reading
import pytest
import yaml

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
SCENES = ('apartment', 'corridor_loop')


def _scene_path(name):
    return os.path.join(ROOT, 'config', 'scenes', f'{name}.yaml')


def _corridor():
    return load_scene(_scene_path('corridor_loop'))


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _leg_times(waypoints, speed, turn_rate, loop):
    """Arrival time at each waypoint, summed leg by leg and turn by turn (independently)."""
    pts = [complex(*p) for p in waypoints] + ([complex(*waypoints[0])] if loop else [])
    times, t, heading = [0.0], 0.0, None
    for a, b in zip(pts[:-1], pts[1:]):
        new = cmath.phase(b - a)
        if heading is not None:
            t += abs(_wrap(new - heading)) / turn_rate
        t += abs(b - a) / speed
        times.append(t)
        heading = new
    return times


def _on_polyline(point, waypoints, loop):
    pts = [complex(*p) for p in waypoints] + ([complex(*waypoints[0])] if loop else [])
    z, best = complex(*point[:2]), math.inf
    for a, b in zip(pts[:-1], pts[1:]):
        u = min(max(((z - a) / (b - a)).real, 0.0), 1.0)
        best = min(best, abs(a + u * (b - a) - z))
    return best


def test_path_reaches_each_waypoint_at_its_time_and_stays_on_the_legs():
    wps = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (-1.0, 3.0)]
    path = PathFollower(wps, speed=0.5, turn_rate=1.0)
    times = _leg_times(wps, 0.5, 1.0, False)
    assert path.duration == pytest.approx(times[-1], abs=1e-12)
    for t, (x, y) in zip(times, wps):
        px, py, _ = path.pose_at(t)
        assert (px, py) == pytest.approx((x, y), abs=1e-9)
    for k, (a, b) in enumerate(zip(wps[:-1], wps[1:])):
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        leg_start = times[k + 1] - math.dist(a, b) / 0.5
        for f in (0.1, 0.5, 0.9):                   # driving: on the leg, facing along it
            t = leg_start + f * (times[k + 1] - leg_start)
            x, y, yaw = path.pose_at(t)
            assert (x, y) == pytest.approx((a[0] + f * (b[0] - a[0]),
                                            a[1] + f * (b[1] - a[1])), abs=1e-9)
            assert _wrap(yaw - heading) == pytest.approx(0.0, abs=1e-12)
            assert path.velocity_at(t) == (0.5, 0.0)
    assert path.pose_at(-1.0) == pytest.approx((0.0, 0.0, 0.0))
    assert path.pose_at(1e9)[:2] == pytest.approx(wps[-1], abs=1e-9)


def test_turns_are_in_place_and_the_shorter_way():
    wps = [(0.0, 0.0), (1.0, 0.0), (0.0, -1.0)]     # then a right turn of 135 degrees
    path = PathFollower(wps, speed=1.0, turn_rate=0.5)
    turn = 3 * math.pi / 4
    assert path.duration == pytest.approx(1.0 + turn / 0.5 + math.sqrt(2))
    for f in (0.25, 0.5, 0.75):
        t = 1.0 + f * turn / 0.5
        x, y, yaw = path.pose_at(t)
        assert (x, y) == pytest.approx((1.0, 0.0), abs=1e-12)
        assert yaw == pytest.approx(-f * turn)
        assert path.velocity_at(t) == (0.0, -0.5)


@pytest.mark.parametrize('name', SCENES)
def test_scene_paths_loop_through_their_waypoints(name):
    robot = load_scene(_scene_path(name)).robot
    assert robot.loop
    path = PathFollower.from_path(robot)
    times = _leg_times(robot.waypoints, robot.speed, robot.turn_rate, True)
    assert path.duration == pytest.approx(times[-1])
    for t, (x, y) in zip(times, list(robot.waypoints) + [robot.waypoints[0]]):
        assert path.pose_at(t)[:2] == pytest.approx((x, y), abs=1e-9)
    # Two laps: the second begins with the turn at the first waypoint towards the second.
    two = PathFollower.from_path(robot, laps=2)
    w0, w1, w_last = (complex(*robot.waypoints[i]) for i in (0, 1, -1))
    turn = abs(_wrap(cmath.phase(w1 - w0) - cmath.phase(w0 - w_last))) / robot.turn_rate
    assert two.duration == pytest.approx(2 * times[-1] + turn)
    t = times[-1] + turn + 0.5 * (times[1] - 0.0)
    assert two.pose_at(t)[:2] == pytest.approx(path.pose_at(0.5 * times[1])[:2], abs=1e-9)
    assert two.pose_at(two.duration)[:2] == pytest.approx(robot.waypoints[0], abs=1e-9)
    back = PathFollower.from_path(robot, reverse=True)
    assert back.pose_at(0.0)[:2] == pytest.approx(robot.waypoints[0])
    first = math.dist(robot.waypoints[0], robot.waypoints[-1]) / robot.speed
    assert back.pose_at(first)[:2] == pytest.approx(robot.waypoints[-1], abs=1e-9)


@pytest.mark.parametrize('name', SCENES)
def test_scene_paths_keep_clear_of_every_target(name):
    """The path keeps 0.45 m from every target: 0.25 m of room for a robot of 0.2 m radius."""
    scene = load_scene(_scene_path(name))
    path = PathFollower.from_path(scene.robot)
    xmin, ymin, xmax, ymax = scene.bounds
    around = np.linspace(-math.pi, math.pi, 1440, endpoint=False)
    for t in np.linspace(0.0, path.duration, 400):
        x, y, _ = path.pose_at(t)
        assert xmin < x < xmax and ymin < y < ymax
        assert scene.ray_distances((x, y), around).min() >= 0.45 - 1e-9


def _ring():
    return ring_from_description([
        {'name': 'a', 'preset': 'vl53l0x', 'mount': [0.1, 0.0, 0.0], 'rate': 7.0},
        {'name': 'b', 'preset': 'teraranger_one', 'mount': [0.0, 0.1, math.pi / 2],
         'rate': 10.0, 'phase': 0.03},
        {'name': 'c', 'preset': 'leddar_vu8_20', 'mount': [-0.1, -0.05, math.pi],
         'rate': 13.0, 'phase': 0.05},
    ])


def _quiet_ring():
    """One sensor firing every 10 s: for tests of the base alone."""
    return ring_from_description([{'name': 'q', 'rate': 0.1}])


def _straight_robot(rng=5, **kwargs):
    scene = _corridor()
    path = PathFollower([(1.0, 1.0), (3.0, 1.0)], speed=0.8, turn_rate=1.0)
    return Robot(scene, path, _ring(), rng=rng, tf_rate=20.0, **kwargs)


def test_sensors_fire_at_their_own_rates_and_phases_in_time_order():
    robot = _straight_robot()
    events = list(robot.events())
    stamps = [e.stamp for e in events]
    assert stamps == sorted(stamps)
    duration = 2.0 / 0.8
    for sensor in robot.ring:
        got = sorted({e.stamp for e in events if isinstance(e, Reading)
                      and e.sensor == sensor.name})
        n = math.floor((duration - sensor.phase) * sensor.rate + 1e-9) + 1
        assert got == pytest.approx([sensor.phase + k / sensor.rate for k in range(n)])
    segments = [e.segment for e in events if isinstance(e, Reading) and e.sensor == 'c']
    assert segments == list(range(8)) * (len(segments) // 8)
    tf = [e.stamp for e in events if isinstance(e, BasePose)]
    assert tf == pytest.approx([k / 20.0 for k in range(51)])    # 2.5 s: the end is on the grid
    short = Robot(robot.scene, PathFollower([(1.0, 1.0), (2.01, 1.0)], 1.0, 1.0), robot.ring,
                  tf_rate=20.0)
    tf = [e.stamp for e in short.events() if isinstance(e, BasePose)]
    assert tf[-1] == pytest.approx(1.01) and tf[-2] == pytest.approx(1.0)


def test_a_uniform_ring_fires_evenly_and_faces_out():
    ring = ring_from_description(uniform_ring(8, 'vl53l0x', radius=0.2, rate=10.0))
    assert [s.name for s in ring] == [f'range_{i}' for i in range(8)]
    for i, sensor in enumerate(ring):
        x, y, yaw = sensor.mount
        assert math.hypot(x, y) == pytest.approx(0.2)
        assert _wrap(math.atan2(y, x) - yaw) == pytest.approx(0.0, abs=1e-12)
        assert _wrap(yaw - i * math.pi / 4) == pytest.approx(0.0, abs=1e-12)
    scene = _corridor()
    robot = Robot(scene, PathFollower([(1.0, 1.0), (3.0, 1.0)], 0.5, 1.0), ring)
    stamps = [e.stamp for e in robot.events() if isinstance(e, Reading)]
    assert np.diff(stamps) == pytest.approx(np.full(len(stamps) - 1, 1.0 / 80.0))


def test_readings_are_sample_reading_at_the_true_sensor_pose_with_the_same_rng():
    robot = _straight_robot(rng=11)
    rng = np.random.default_rng(11)
    mounts = {s.name: s for s in robot.ring}
    readings = [e for e in robot.events() if isinstance(e, Reading)]
    assert len(readings) > 50 and any(r.detected for r in readings)
    for r in readings:
        sensor = mounts[r.sensor]
        mx, my, myaw = sensor.mount
        base = complex(1.0 + 0.8 * r.stamp, 1.0)          # the straight leg, facing +x
        yaw = myaw + (segment_yaws(sensor.device.fov, 8)[r.segment] if r.sensor == 'c' else 0)
        assert r.pose[0] == pytest.approx(base.real + mx, abs=1e-9)
        assert r.pose[1] == pytest.approx(base.imag + my, abs=1e-9)
        assert _wrap(r.pose[2] - yaw) == pytest.approx(0.0, abs=1e-9)
        z, detected, r_star, pd = sample_reading(robot.scene, sensor.model, r.pose, rng,
                                                 robot.ring_width, True)
        model = sensor.model
        expect = min(max(z, model.r_min), model.r_max) if detected else math.inf
        assert (r.z, r.detected, r.r_star, r.pd) == (expect, detected, r_star, pd)


def test_without_drift_map_to_odom_is_the_identity():
    scene = load_scene(_scene_path('apartment'))
    robot = Robot(scene, PathFollower.from_path(scene.robot), _quiet_ring(), tf_rate=5.0)
    poses = [e for e in robot.events() if isinstance(e, BasePose)]
    assert len(poses) > 100
    for e in poses:
        assert e.odom[:2] == pytest.approx(e.pose[:2], abs=1e-9)
        assert _wrap(e.odom[2] - e.pose[2]) == pytest.approx(0.0, abs=1e-9)
        assert e.map_to_odom == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def _compose_complex(a, b):
    z = complex(a[0], a[1]) + cmath.exp(1j * a[2]) * complex(b[0], b[1])
    return z.real, z.imag, _wrap(a[2] + b[2])


def test_odometry_drift_follows_the_error_model():
    scene = _corridor()
    straight = PathFollower([(1.0, 1.0), (15.0, 1.0)], speed=1.0, turn_rate=1.0)
    scaled = Robot(scene, straight, _ring(), drift=OdometryDrift(scale_error=0.05))
    assert scaled.odom_at(14.0) == pytest.approx((1.0 + 14.0 * 1.05, 1.0, 0.0))
    delta = 0.02
    curved = Robot(scene, straight, _ring(), drift=OdometryDrift(yaw_per_metre=delta))
    radius, angle = 1.0 / delta, delta * 14.0                 # an arc of 14 m to the left
    assert curved.odom_at(14.0) == pytest.approx(
        (1.0 + radius * math.sin(angle), 1.0 + radius * (1 - math.cos(angle)), angle))
    turn = Robot(scene, PathFollower([(1, 1), (2, 1), (2, 2)], 1.0, 1.0), _ring(),
                 drift=OdometryDrift(0.1, 0.05))
    x, y, yaw = turn.odom_at(1.0 + math.pi / 2)               # 1 m, then a quarter turn
    assert (x, y) == pytest.approx((1.0 + 1.1 * math.sin(0.05) / 0.05,
                                    1.0 + 1.1 * (1 - math.cos(0.05)) / 0.05))
    assert yaw == pytest.approx(0.05 + math.pi / 2)


@pytest.mark.parametrize('drift', [OdometryDrift(0.03, 0.01), OdometryDrift(-0.04, -0.02)])
def test_with_drift_map_to_odom_after_odom_is_the_true_pose(drift):
    scene = load_scene(_scene_path('apartment'))
    path = PathFollower.from_path(scene.robot)
    robot = Robot(scene, path, _quiet_ring(), tf_rate=4.0, drift=drift)
    poses = [e for e in robot.events() if isinstance(e, BasePose)]
    for e in poses:
        assert e.pose == pytest.approx(path.pose_at(e.stamp), abs=1e-12)
        assert e.odom == pytest.approx(robot.odom_at(e.stamp), abs=1e-9)
        x, y, yaw = _compose_complex(e.map_to_odom, e.odom)
        assert (x, y) == pytest.approx(e.pose[:2], abs=1e-9)
        assert _wrap(yaw - e.pose[2]) == pytest.approx(0.0, abs=1e-9)
    assert math.hypot(*poses[-1].map_to_odom[:2]) > 0.05      # it did drift
    v, w = path.velocity_at(1.0)
    moving = next(e for e in poses if e.stamp == 1.0)
    assert (moving.linear, moving.angular) == pytest.approx(
        (v * (1 + drift.scale_error), w + v * drift.yaw_per_metre))


def test_packaged_ring_config_is_a_valid_ring():
    with open(os.path.join(ROOT, 'config', 'robot_simulator.yaml')) as f:
        params = next(iter(yaml.safe_load(f).values()))['ros__parameters']
    sensors = params['sensors']
    ring = ring_from_description([dict(sensors[n], name=n) for n in sensors['names']])
    assert len(ring) == 12
    yaws = sorted(s.mount[2] % (2 * math.pi) for s in ring)
    assert np.diff(yaws) == pytest.approx(np.full(11, math.pi / 6), abs=1e-3)
    for sensor in ring:
        x, y, yaw = sensor.mount
        assert math.hypot(x, y) == pytest.approx(0.15, abs=1e-3)
        assert _wrap(math.atan2(y, x) - yaw) == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize('text, needle', [
    ('robot: {speed: 1, turn_rate: 1}', 'robot.waypoints'),
    ('robot: {waypoints: [[0, 0]], speed: 1, turn_rate: 1}', 'robot.waypoints'),
    ('robot: {waypoints: [[0, 0], [9, 0]], speed: 1, turn_rate: 1}', r'robot.waypoints\[1\]'),
    ('robot: {waypoints: [[0, 0], [0, 0], [1, 1]], speed: 1, turn_rate: 1}',
     r'robot.waypoints\[1\]'),
    ('robot: {waypoints: [[0, 0], [1, 1], [0, 0]], speed: 1, turn_rate: 1, loop: true}',
     r'robot.waypoints\[0\]'),
    ('robot: {waypoints: [[0, 0], [1, 1]], speed: -1, turn_rate: 1}', 'robot.speed'),
    ('robot: {waypoints: [[0, 0], [1, 1]], speed: fast, turn_rate: 1}', 'robot.speed'),
    ('robot: {waypoints: [[0, 0], [1, 1]], speed: 1, turn_rate: 0}', 'robot.turn_rate'),
    ('robot: {waypoints: [[0, 0], [1, 1]], speed: 1}', 'robot.turn_rate'),
    ('robot: {waypoints: [[0, 0], [1, 1]], speed: 1, turn_rate: 1, loop: yes please}',
     'robot.loop'),
    ('robot: {waypoints: [[0, 0], [1, 1]], sped: 1, turn_rate: 1}', 'robot.sped'),
    ('robot: [[0, 0], [1, 1]]', 'robot'),
])
def test_bad_robot_sections_name_the_file_and_key(tmp_path, text, needle):
    path = tmp_path / 'bad_robot.yaml'
    path.write_text('bounds: [-1, -1, 2, 2]\ntargets: [{type: circle, center: [0, 0], '
                    'radius: 0.1}]\n' + text)
    with pytest.raises(SceneError, match=needle) as info:
        load_scene(path)
    assert 'bad_robot.yaml' in str(info.value)


def test_a_good_robot_section_is_parsed():
    target = {'type': 'circle', 'center': [0, 0], 'radius': 0.1}
    scene = Scene({'bounds': [-1, -1, 2, 2], 'targets': [target],
                   'robot': {'waypoints': [[0, 0.5], [1, 1]], 'speed': 0.3, 'turn_rate': 2}})
    assert scene.robot.waypoints == ((0.0, 0.5), (1.0, 1.0))
    assert (scene.robot.speed, scene.robot.turn_rate, scene.robot.loop) == (0.3, 2.0, False)
    assert Scene({'bounds': [-1, -1, 2, 2], 'targets': [target]}).robot is None


@pytest.mark.parametrize('sensors, needle', [
    ([{'name': 'a', 'preset': 'nope'}], 'sensors.a.preset'),
    ([{'name': 'a', 'preset': 'generic'}], 'sensors.a.preset'),
    ([{'name': 'a', 'mount': [0, 0]}], 'sensors.a.mount'),
    ([{'name': 'a', 'rate': 0}], 'sensors.a.rate'),
    ([{'name': 'a', 'rate': 10, 'phase': 0.1}], 'sensors.a.phase'),
    ([{'name': 'a', 'fov': -1.0}], 'sensors.a'),
    ([{'name': 'a', 'colour': 'red'}], 'sensors.a.colour'),
    ([{'name': '2a'}], r'sensors\[0\].name'),
    ([{'name': 'a'}, {'name': 'a'}], 'sensors.a'),
    ([], 'sensors'),
])
def test_bad_ring_descriptions_name_the_sensor_and_key(sensors, needle):
    with pytest.raises(ValueError, match=needle):
        ring_from_description(sensors)


@pytest.mark.parametrize('kwargs, needle', [
    ({'waypoints': [(0, 0)]}, 'waypoints'),
    ({'waypoints': [(0, 0), (0, 0)]}, 'waypoints'),
    ({'speed': 0.0}, 'speed'),
    ({'turn_rate': math.nan}, 'turn_rate'),
    ({'laps': 2}, 'laps'),
    ({'laps': -1, 'loop': True}, 'laps'),
])
def test_bad_paths_name_the_argument(kwargs, needle):
    args = dict({'waypoints': [(0, 0), (1, 0)], 'speed': 1.0, 'turn_rate': 1.0}, **kwargs)
    with pytest.raises(ValueError, match=needle):
        PathFollower(**args)
