"""ism_mapper as a nav2 robot runs it: namespaces, parameter files, /diagnostics, sim time."""

import math
import os
import signal
import subprocess
import threading
import time
from types import SimpleNamespace

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid
from occgrid_ism.nodes import ism_mapper
from occgrid_ism.nodes.ism_mapper import IsmMapper
from occgrid_ism.ros.diagnostics import FusionCounters, stats_lines
from occgrid_ism.ros.mapper_config import read_config, RUNTIME_PARAMETERS
from occgrid_ism.ros.parameter_files import load_parameters
from occgrid_ism.ros.parameters import ParameterError
from occgrid_ism.ros.qos import MAP_QOS
from occgrid_ism.tools.map_from_bag import summary
import pytest
from rclpy.parameter import Parameter
from ros_helpers import ros_context, spin_until
from rosgraph_msgs.msg import Clock
from test_mapper_node import _Harness, _params, _pose_stamped, _pose_topic_params, _range, POSE
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAPPER_FILES = ('mapper.yaml', 'robot.yaml', 'rolling.yaml', 'building.yaml')


def _exe(name):
    return os.path.join(get_package_prefix('occgrid_ism'), 'lib', 'occgrid_ism', name)


def _write(path, content):
    path.write_text(yaml.safe_dump(content) if isinstance(content, dict) else content)
    return str(path)


def _run_until(proc, needle, timeout):
    """Read the output of ``proc`` until ``needle`` appears or it exits; return all read so far."""
    if not hasattr(proc, 'lines'):
        proc.lines = []
        threading.Thread(target=lambda: proc.lines.extend(iter(proc.stdout.readline, '')),
                         daemon=True).start()
    end = time.monotonic() + timeout
    while time.monotonic() < end and needle not in ''.join(proc.lines) and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(0.2)
    return ''.join(proc.lines)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.returncode


# -- parameter files in a namespace -----------------------------------------------------------

@pytest.mark.parametrize('name', MAPPER_FILES)
def test_every_shipped_mapper_file_applies_in_a_namespace(name):
    """As rcl reads a key (no leading slash: absolute), a section matches /robot1/ism_mapper."""
    path = os.path.join(ROOT, 'config', name)
    for namespace in ('/', '/robot1', '/fleet/robot2'):
        config = read_config(load_parameters([path], namespace=namespace))
        assert config.sensors, (name, namespace)


def test_nested_namespace_sections_are_read_as_rcl_reads_them(tmp_path):
    """nav2's RewrittenYaml(root_key=namespace) nests the node's section under its namespace."""
    path = _write(tmp_path / 'p.yaml', {'robot1': {'ism_mapper': {'ros__parameters': {
        'resolution': 0.1}}}, 'robot2': {'ism_mapper': {'ros__parameters': {'resolution': 0.2}}}})
    assert load_parameters([path], namespace='/robot1') == {'resolution': 0.1}
    assert load_parameters([path], namespace='/robot2') == {'resolution': 0.2}
    with pytest.raises(ParameterError, match='no section for node /ism_mapper'):
        load_parameters([path])


@pytest.mark.process
def test_the_robot_file_starts_the_mapper_in_a_namespace_and_says_which_section_applied():
    share = get_package_share_directory('occgrid_ism')
    params = os.path.join(share, 'config', 'robot.yaml')
    proc = subprocess.Popen([_exe('ism_mapper'), '--ros-args', '-r', '__ns:=/robot1_ns_test',
                             '--params-file', params], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        output = _run_until(proc, 'sensor(s)', 60)
        assert proc.poll() is None, output
        assert (f'parameter file {params}: section(s) /**/ism_mapper apply to '
                '/robot1_ns_test/ism_mapper') in output, output
        assert '12 sensor(s)' in output, output
    finally:
        assert _stop(proc) == 0


@pytest.mark.process
def test_a_file_whose_sections_do_not_apply_stops_the_node_saying_so(tmp_path):
    params = _write(tmp_path / 'p.yaml', {'ism_mapper': {'ros__parameters': {
        'sensors': {'names': ['a'], 'a': {'pose': [0.0, 0.0, 0.0]}}}}})
    done = subprocess.run([_exe('ism_mapper'), '--ros-args', '-r', '__ns:=/robot1',
                           '--params-file', params], capture_output=True, text=True, timeout=30)
    output = done.stdout + done.stderr
    assert done.returncode == 1, output
    assert 'no section applies to this node, /robot1/ism_mapper' in output, output
    assert 'ism_mapper (= /ism_mapper)' in output and '/**/ism_mapper' in output, output


def test_a_second_file_without_a_section_is_warned_about(tmp_path, capfd):
    good = _write(tmp_path / 'good.yaml', {'/**/ism_mapper': {'ros__parameters': {
        'sensors': {'names': ['a'], 'a': {'pose': [0.0, 0.0, 0.0]}}}}})
    other = _write(tmp_path / 'other.yaml', {'amcl': {'ros__parameters': {'x': 1}}})
    with ros_context() as (context, _):
        node = IsmMapper(context=context, cli_args=['--ros-args', '--params-file', good,
                                                    '--params-file', other])
        node.destroy_node()
    logged = capfd.readouterr().err
    assert f'parameter file {good}: section(s) /**/ism_mapper apply to /ism_mapper' in logged
    assert (f'parameter file {other}: no section applies to /ism_mapper (sections: amcl (= '
            '/amcl)); nothing of it is used') in logged, logged


# -- misspelt parameters ----------------------------------------------------------------------

@pytest.mark.process
def test_a_misspelt_parameter_in_the_file_stops_the_node_naming_it(tmp_path):
    params = _write(tmp_path / 'p.yaml', {'/**/ism_mapper': {'ros__parameters': {
        'resolutoin': 0.05, 'sensors': {'names': ['a'], 'a': {'pose': [0.0, 0.0, 0.0]}}}}})
    done = subprocess.run([_exe('ism_mapper'), '--ros-args', '-r', '__ns:=/robot1',
                           '--params-file', params], capture_output=True, text=True, timeout=30)
    output = done.stdout + done.stderr
    assert done.returncode == 1, output
    assert f'unknown parameter(s) resolutoin (parameter file {params})' in output, output


@pytest.mark.parametrize('extra, needles', [
    ({'publish_rat': 5.0}, ['unknown parameter(s) publish_rat']),
    ({'sensors.front.presett': 'generic'}, ['sensors.front.presett']),
    ({'sensors.back.topic': 'back'}, ['sensors.back.topic', 'sensors.names only']),
])
def test_a_misspelt_override_stops_the_node_naming_it(tmp_path, extra, needles):
    with ros_context() as (context, _):
        with pytest.raises(ParameterError) as raised:
            IsmMapper(context=context, parameter_overrides=_params(tmp_path, **extra))
    for needle in needles:
        assert needle in str(raised.value)


def test_a_misspelling_that_leaves_a_required_parameter_unset_is_named_too(tmp_path):
    params = _write(tmp_path / 'p.yaml', {'/**/ism_mapper': {'ros__parameters': {
        'sensor': {'names': ['a']}}}})
    with ros_context() as (context, _):
        with pytest.raises(ParameterError) as raised:
            IsmMapper(context=context, cli_args=['--ros-args', '--params-file', params])
    assert 'sensors.names' in str(raised.value)
    assert 'unknown parameters: sensor.names' in str(raised.value)


# -- diagnostics ------------------------------------------------------------------------------

def test_diagnostics_go_to_the_absolute_topic_named_by_the_fully_qualified_name(tmp_path):
    import rclpy
    with ros_context() as (context, executor):
        node = IsmMapper(context=context, namespace='robot1',
                         parameter_overrides=_params(tmp_path, diagnostics_period=3600.0))
        peer = rclpy.create_node('diagnostics_listener', context=context)
        executor.add_node(node)
        executor.add_node(peer)
        reports = []
        peer.create_subscription(DiagnosticArray, '/diagnostics', reports.append, 10)
        assert spin_until(executor, lambda: node.diagnostics_pub.get_subscription_count() > 0)
        node.publish_diagnostics()
        assert spin_until(executor, lambda: reports)
    assert [s.name for s in reports[-1].status] == ['/robot1/ism_mapper: fusion']


def test_misses_not_fused_are_counted_apart_from_dropped_readings(tmp_path):
    with ros_context() as (context, executor):
        h = _Harness(context, executor, _params(tmp_path, fuse_misses=False,
                                                diagnostics_period=3600.0))
        reports = []
        h.peer.create_subscription(DiagnosticArray, '/diagnostics', reports.append, 10)
        h.send(_range(math.inf), _range(math.inf), _range(math.nan), _range(2.0))
        stats = h.mapper.stats()
        assert (stats['received'], stats['fused'], stats['misses_not_fused']) == (4, 1, 2)
        assert stats['dropped'] == {'invalid': 1}
        assert stats['sensors']['front']['misses_not_fused'] == 2
        h.mapper.publish_diagnostics()
        assert spin_until(executor, lambda: reports)
    values = {kv.key: kv.value for kv in reports[-1].status[0].values}
    assert values['readings_received'] == '4' and values['readings_fused'] == '1'
    assert values['readings_misses_not_fused'] == '2' and values['readings_dropped'] == '1'
    assert 'dropped_miss_not_fused' not in values
    assert '2 misses not fused, 1 dropped' in reports[-1].status[0].message


def test_map_from_bag_sums_up_misses_apart():
    counters = FusionCounters(['a', 'b'])
    counters.count_fused('a', 0.001, 1, 2)
    counters.count_dropped('a', 'miss_not_fused')         # as the fusion counts a miss
    counters.count_miss('b')
    counters.count_dropped('b', 'no_transform')
    lines = summary(SimpleNamespace(fusion=SimpleNamespace(counters=counters), messages={'r': 4},
                                    seconds=0.1))
    assert lines[1] == ('readings: 4 received, 1 fused, 2 misses not fused, 1 dropped '
                        '(no_transform 1)')
    assert lines[2] == '  a: 1 fused, 1 misses not fused'
    assert lines[3] == '  b: 0 fused, 1 misses not fused, dropped no_transform 1'


def test_the_stats_line_is_short_whatever_the_sensors_and_the_detail_goes_to_debug(tmp_path):
    names = [f'ring_sensor_{k:03d}' for k in range(12)]
    counters = FusionCounters(names)
    expected = {'fused': 0, 'misses': 0, 'no_transform': 0, 'off_map': 0}
    for k, name in enumerate(names):
        for _ in range(100 * k + 7):
            counters.count_fused(name, 1e-4, 1, 2)
            expected['fused'] += 1
        for _ in range(55 * k):
            counters.count_miss(name)
            expected['misses'] += 1
        for reason in ('no_transform', 'off_map')[:k % 3]:
            counters.count_dropped(name, reason)
            expected[reason] += 1
    summary_line, detail = stats_lines(counters.stats())
    assert len(summary_line) < 160, summary_line
    received = sum(expected.values())
    assert summary_line.startswith(f'readings: {received} received, {expected["fused"]} fused')
    assert (f'{expected["misses"]} misses not fused, '
            f'{expected["no_transform"] + expected["off_map"]} dropped (no_transform '
            f'{expected["no_transform"]}, off_map {expected["off_map"]})') in summary_line
    assert all(name in detail for name in names)
    logged = {'info': [], 'debug': []}
    with ros_context() as (context, executor):
        node = IsmMapper(context=context, parameter_overrides=_params(tmp_path))
        node.get_logger = lambda: SimpleNamespace(info=logged['info'].append,
                                                  debug=logged['debug'].append)
        node.log_stats()
        node.destroy_node()
    assert logged['info'] == ['readings: 0 received, 0 fused (0.000 ms each), 0 misses not '
                              'fused, 0 dropped']
    assert logged['debug'] == ['per sensor: front: 0 fused, 0 misses']


# -- read-only parameters ---------------------------------------------------------------------

def test_a_fixed_parameter_is_refused_through_the_parameter_service_with_the_reason(tmp_path):
    """What `ros2 param set /ism_mapper resolution 0.1` sends: the node's reason comes back."""
    from rclpy.parameter_client import AsyncParameterClient
    with ros_context() as (context, executor):
        h = _Harness(context, executor, _params(tmp_path))
        client = AsyncParameterClient(h.peer, '/ism_mapper')
        assert client.wait_for_services(timeout_sec=10.0)
        future = client.set_parameters([Parameter('resolution', value=0.1)])
        assert spin_until(executor, future.done)
        result = future.result().results[0]
        assert not result.successful
        assert 'built from it at start-up' in result.reason, result.reason
        assert ', '.join(RUNTIME_PARAMETERS) in result.reason, result.reason
        assert h.mapper.get_parameter('resolution').value == 0.05
        future = client.describe_parameters(['resolution', 'publish_rate'])
        assert spin_until(executor, future.done)
        fixed, runtime = future.result().descriptors
        assert 'read-only while the node runs' in fixed.additional_constraints
        assert runtime.additional_constraints == ''
        future = client.set_parameters([Parameter('publish_rate', value=4.0)])
        assert spin_until(executor, future.done)
        assert future.result().results[0].successful
        assert h.mapper._periodic['publish'].timer_period_ns == 250_000_000


# -- simulated time ---------------------------------------------------------------------------

def _time(ns):
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def test_with_use_sim_time_readings_wait_and_maps_are_stamped_on_clock(tmp_path, monkeypatch,
                                                                       capfd):
    monkeypatch.setattr(ism_mapper, 'CLOCK_WAIT', 0.3)
    params = _pose_topic_params(tmp_path, use_sim_time=True)
    t0 = 1000 * 10**9
    with ros_context() as (context, executor):
        h = _Harness(context, executor, params)
        clock = h.peer.create_publisher(Clock, '/clock', 10)
        assert spin_until(executor, lambda: clock.get_subscription_count() > 0)

        def tick(ns):
            clock.publish(Clock(clock=_time(ns)))
            assert spin_until(executor, lambda: h.mapper.get_clock().now().nanoseconds == ns)

        tick(t0)
        pose_pub = h.pose_publisher()
        pose_pub.publish(_pose_stamped(_time(t0), POSE[0], POSE[1],
                                       (0.0, 0.0, math.sin(POSE[2] / 2), math.cos(POSE[2] / 2))))
        fusion = h.mapper.fusion
        assert spin_until(executor, lambda: fusion.pose_topics['front_pose'].newest() == t0)
        h.pub.publish(_range(2.0, stamp=_time(t0 + 50_000_000)))    # newer than every pose
        assert spin_until(executor, lambda: fusion.waiting() == 1)
        # The wait is counted on /clock's time: a second of wall time changes nothing.
        spin_until(executor, lambda: False, 1.0)
        assert fusion.waiting() == 1 and h.mapper.stats()['fused'] == 0
        maps = []
        h.peer.create_subscription(OccupancyGrid, 'map', maps.append, MAP_QOS)
        tick(t0 + 300_000_000)                              # past max(pose_tolerance, 0.2 s)
        assert spin_until(executor, lambda: h.mapper.stats()['fused'] == 1)
        ticks = [t0 + 300_000_000 + k * 50_000_000 for k in range(1, 5)]
        for ns in ticks:                                    # the clock runs on: maps go out
            tick(ns)
        assert spin_until(executor, lambda: any(max(m.data) >= 0 for m in maps))
        fused_maps = [m for m in maps if max(m.data) >= 0]
        assert {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in fused_maps} <= \
            {t0 + 300_000_000, *ticks}, 'maps are stamped with /clock, never the wall clock'
    assert 'no /clock message arrived' not in capfd.readouterr().err


@pytest.mark.process
def test_use_sim_time_without_clock_is_warned_about_once():
    proc = subprocess.Popen([_exe('ism_mapper'), '--ros-args', '-r', '__ns:=/sim_time_test',
                             '-p', 'use_sim_time:=true', '-p', 'sensors.names:=[a]',
                             '-p', 'sensors.a.pose:=[0.0, 0.0, 0.0]'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        output = _run_until(proc, 'no /clock message arrived', 30)
        assert 'use_sim_time is true but no /clock message arrived in 3 s' in output, output
        output = _run_until(proc, 'never', 2.5)
        assert output.count('no /clock message arrived') == 1, output
    finally:
        assert _stop(proc) == 0


def test_the_clock_check_waits_for_use_sim_time(tmp_path, monkeypatch):
    """Without use_sim_time nothing is said, however long the node runs."""
    monkeypatch.setattr(ism_mapper, 'CLOCK_WAIT', 0.0)
    with ros_context() as (context, executor):
        node = IsmMapper(context=context, parameter_overrides=_params(tmp_path))
        node._check_clock()
        assert not node._clock_warned
        node.destroy_node()
