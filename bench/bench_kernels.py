"""
The mapper's kernels, numpy against numba, on the robot demo mapped from its bag; their start-up.

python3 bench/bench_kernels.py [--rounds 3] [--startup-rounds 2] [--time-scale 4] [--keep DIR]

The robot demo is recorded into a bag (rosbag2, sqlite3, written with ``rosbags``) as
``robot_simulator`` of config/robot_simulator.yaml publishes it: one lap of the apartment scene's
path with the 12-sensor ring (seed 1, 512 rays, ring width 0.05 m, misses as +Inf), ``/tf``
``map -> odom -> base_link`` at 50 Hz of simulated time, ``/tf_static`` ``base_link -> <sensor>``
and each sensor's ``<sensor>/range``, built by the node's own message conversions and stamped
in simulated time; each message's log time is its simulated time divided by ``--time-scale``
(what ``record_bag`` logs of the live demo at its time_scale); ``odom`` and ``scene_map``,
which the mapper does not subscribe to, are left out. The mapper's parameters are
config/robot.yaml with the grid over the scene's bounds (as scripts/bringup.sh computes it).

``map``: ``map_from_bag``'s :func:`~occgrid_ism.tools.map_from_bag.map_bag` of that bag with
``kernels: numpy`` and ``kernels: numba``, each in a fresh Python process (so no compiled state
leaks from one to the other), alternating, ``--rounds`` rounds; the best round of each is
reported (by the wall seconds of ``map_bag``): its wall and CPU seconds (its start-up, the
kernels' included, and the bag), the seconds of the bag alone (``map_bag``'s own ``seconds``),
the readings fused, the busy time of one reading (the fusion's ``busy_s / fused``, the figure
the live node's diagnostics give; the mean, the mean without the footprint discs built on a
first reading, which the node builds before it subscribes, and the median), the largest
busy times, and the largest difference of the two maps' probabilities. One process with
``kernels: auto`` says which path it chose and that its map is that path's. The numba
processes share a numba cache that the start-up measurement warmed.

``startup``: :func:`occgrid_ism.mapping.enable_kernels` in a fresh process with an empty numba
cache (``NUMBA_CACHE_DIR`` a new directory), then in another process with that cache warm;
``--startup-rounds`` times each. Reported: ``kernels.enable()`` (importing numba and the
kernels' module), the warm-up readings (compiling or loading every kernel), their sum, and the
resident memory (``VmRSS``) before and after; and once, with an empty cache, the warm-up's
readings timed one ISM and storage at a time.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0_NS = 1_700_000_000_000_000_000
KINDS = ('numpy', 'numba')


def vm_rss_mb():
    """Resident memory of this process now (``VmRSS`` of /proc/self/status), MB."""
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return math.nan


def _yaml(path):
    import yaml
    with open(path) as f:
        return yaml.safe_load(f)


def _simulator_parameters():
    return _yaml(os.path.join(ROOT, 'config', 'robot_simulator.yaml'))[
        '/**/robot_simulator']['ros__parameters']


def _transform(stamp, parent, child, pose):
    from occgrid_ism.ros.conversions import transform_msg
    return transform_msg(stamp, parent, child, pose)


def record(bag, time_scale):
    """Write the robot demo's bag; return the scene, the messages a topic and the seconds."""
    import numpy as np
    from occgrid_ism.ros.conversions import range_msg
    from occgrid_ism.sim.robot import BasePose, PathFollower, ring_from_description, Robot
    from occgrid_ism.sim.scene import load_scene
    from rclpy.serialization import serialize_message
    from rclpy.time import Time
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import get_typestore, Stores
    from tf2_msgs.msg import TFMessage

    start = time.perf_counter()
    p = _simulator_parameters()
    scene = load_scene(os.path.join(ROOT, 'config', 'scenes', 'apartment.yaml'))
    sensors = p['sensors']
    ring = ring_from_description([dict(sensors[n], name=n) for n in sensors['names']])
    robot = Robot(scene, PathFollower.from_path(scene.robot, p['laps'], p['reverse']), ring,
                  np.random.default_rng(p['seed']), p['tf_rate'], p['ring_width'],
                  p['miss_as_inf'], None, p['rays'])
    models = {s.name: (s.model, s.device.radiation_type) for s in ring}

    def stamp(t):
        return Time(nanoseconds=T0_NS + round(t * 1e9)).to_msg()

    def log_time(t):
        return T0_NS + round(t / time_scale * 1e9)

    typestore = get_typestore(Stores.ROS2_JAZZY)
    counts = {}
    with Writer(bag, version=9) as writer:
        connections = {}

        def write(topic, t, msg):
            if topic not in connections:
                connections[topic] = writer.add_connection(
                    topic, type(msg).__module__.split('.')[0] + '/msg/' + type(msg).__name__,
                    typestore=typestore)
            writer.write(connections[topic], log_time(t), serialize_message(msg))
            counts[topic] = counts.get(topic, 0) + 1

        write('/tf_static', 0.0, TFMessage(transforms=[
            _transform(stamp(0.0), p['base_frame'], s.name, s.mount) for s in ring]))
        for event in robot.events():
            if isinstance(event, BasePose):
                write('/tf', event.stamp, TFMessage(transforms=[
                    _transform(stamp(event.stamp), p['map_frame'], p['odom_frame'],
                               event.map_to_odom),
                    _transform(stamp(event.stamp), p['odom_frame'], p['base_frame'],
                               event.odom)]))
            else:
                model, radiation = models[event.sensor]
                write(f'/{event.sensor}/range', event.stamp, range_msg(
                    model, event.z, stamp(event.stamp), event.sensor, radiation))
    return scene, robot.duration, counts, time.perf_counter() - start


def mapper_parameters(scene, path, kernels):
    """Write config/robot.yaml with the grid over the scene's bounds and ``kernels``."""
    import yaml
    doc = _yaml(os.path.join(ROOT, 'config', 'robot.yaml'))
    values = doc['ism_mapper']['ros__parameters']
    x0, y0, x1, y1 = scene.bounds
    res = values.get('resolution', 0.02)
    values.update(origin=[float(x0), float(y0)], width=math.ceil((x1 - x0) / res),
                  height=math.ceil((y1 - y0) / res), kernels=kernels,
                  map_path=os.path.join(os.path.dirname(path), 'unused'))
    with open(path, 'w') as f:
        yaml.safe_dump(doc, f)
    return path


def child_map(bag, params, out):
    """Map ``bag`` with the parameter file ``params``; write the figures and the log-odds."""
    import numpy as np
    from occgrid_ism import mapping
    from occgrid_ism.ros.diagnostics import FusionCounters
    from occgrid_ism.tools.map_from_bag import load_parameters, map_bag, read_config

    busy, discs = [], []
    count_fused = FusionCounters.count_fused
    footprint_disc = mapping.FootprintDisc

    def counted(self, sensor_name, busy_s, stamp, now_ns):
        busy.append(busy_s)
        count_fused(self, sensor_name, busy_s, stamp, now_ns)

    class TimedDisc(footprint_disc):
        def __init__(self, *args, **kwargs):
            start = time.perf_counter()
            super().__init__(*args, **kwargs)
            discs.append(time.perf_counter() - start)

    FusionCounters.count_fused = counted
    mapping.FootprintDisc = TimedDisc           # the node builds the discs before it subscribes
    rss = vm_rss_mb()
    config = read_config(load_parameters([params]))
    start, cpu = time.perf_counter(), time.process_time()
    result = map_bag(bag, config, log=lambda level, text: None)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    counters = result.fusion.counters
    np.save(out + '.npy', result.mapper.grid.log_odds)
    fused = max(counters.fused, 1)
    busy = np.sort(np.asarray(busy))
    figures = {'wall_s': wall, 'cpu_s': cpu, 'bag_s': result.seconds,
               'kernels_s': config.kernels_seconds, 'kernels_used': config.kernels_used,
               'fused': counters.fused, 'received': counters.received,
               'dropped': counters.drops_by_reason(),
               'busy_ms': 1e3 * counters.busy_s / fused,
               'discs': len(discs), 'discs_s': sum(discs),
               'busy_no_discs_ms': 1e3 * (counters.busy_s - sum(discs)) / fused,
               'median_busy_ms': 1e3 * float(np.median(busy)) if busy.size else 0.0,
               'largest_busy_ms': [round(1e3 * b, 2) for b in busy[-6:][::-1]],
               'rss_before_mb': rss, 'rss_after_mb': vm_rss_mb()}
    with open(out + '.json', 'w') as f:
        json.dump(figures, f)


def child_startup(out):
    """Enable the kernels with their warm-up; write the seconds and the resident memory."""
    from occgrid_ism import kernels
    from occgrid_ism.mapping import enable_kernels
    import occgrid_ism.ros.mapper_config  # noqa: F401 - what the node has imported by then
    rss, cpu = vm_rss_mb(), time.process_time()
    enable_s = kernels.enable()
    warm_s = enable_kernels()
    with open(out, 'w') as f:
        json.dump({'enable_s': enable_s, 'warm_up_s': warm_s, 'total_s': enable_s + warm_s,
                   'cpu_s': time.process_time() - cpu, 'rss_before_mb': rss,
                   'rss_after_mb': vm_rss_mb()}, f)


def child_stages(out):
    """
    Time the warm-up of enable_kernels stage by stage (its readings, an ISM and storage at a time).

    With an empty cache a stage compiles what the stages before it did not: the seconds say
    what a warm-up of only the configured ISM and storage would cost.
    """
    from occgrid_ism import kernels
    from occgrid_ism.grid.cells import GridSpec
    from occgrid_ism.mapping import ISM_KINDS, OccupancyMapper, STORAGE_KINDS
    from occgrid_ism.model.sensor_model import SensorModel
    cpu = time.process_time()
    stages = [('enable', kernels.enable(), time.process_time() - cpu)]
    model = SensorModel(0.5, 0.9, 0.02, 0.01, 1.2, 0.05, 0.05, 1.0)
    for ism in ISM_KINDS:
        for storage in STORAGE_KINDS:
            start, cpu = time.perf_counter(), time.process_time()
            mapper = OccupancyMapper(GridSpec(0.05, 64, 64, -1.6, -1.6), ism=ism, prior=0.01,
                                     storage=storage, tile_size=16)
            for yaw in (0.3, math.pi - 0.1):
                mapper.integrate(model, (0.01, 0.02, yaw), 0.6)
                mapper.integrate(model, (0.01, 0.02, yaw), math.inf)
            stages.append((f'{ism} {storage}', time.perf_counter() - start,
                           time.process_time() - cpu))
    with open(out, 'w') as f:
        json.dump(stages, f)


def _run_child(args, cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    env.pop('OCCGRID_ISM_KERNELS', None)
    subprocess.run([sys.executable, os.path.abspath(__file__), *args], check=True, env=env,
                   timeout=300)


def _load(path):
    with open(path) as f:
        return json.load(f)


def startup(tmp, rounds):
    """Print and return the start-up figures, cold and warm; return the last (warm) cache."""
    rows = {'cold': [], 'warm': []}
    cache = None
    for k in range(rounds):
        cache = tempfile.mkdtemp(prefix='numba-cache-', dir=tmp)
        for state in ('cold', 'warm'):
            out = os.path.join(tmp, f'startup-{k}-{state}.json')
            _run_child(['--child', 'startup', '--out', out], cache)
            rows[state].append(_load(out))
    out = os.path.join(tmp, 'stages.json')
    _run_child(['--child', 'stages', '--out', out], tempfile.mkdtemp(dir=tmp))
    stages = _load(out)
    print('start-up of kernels: numba (enable_kernels in a fresh process), seconds; VmRSS MB')
    for state, runs in rows.items():
        for r in runs:
            before, after = r['rss_before_mb'], r['rss_after_mb']
            print(f'  {state}: enable {r["enable_s"]:.2f} + warm-up {r["warm_up_s"]:.2f} = '
                  f'{r["total_s"]:.2f} s wall, {r["cpu_s"]:.2f} s CPU; VmRSS {before:.0f} -> '
                  f'{after:.0f} MB (+{after - before:.0f})', flush=True)
    timed = ', '.join(f'{name} {wall:.2f}/{cpu:.2f}' for name, wall, cpu in stages)
    print(f'  cold, stage by stage (each compiles what the ones before did not), wall/CPU s: '
          f'{timed}')
    return cache


def _probability(log_odds):
    import numpy as np
    return 1.0 / (1.0 + np.exp(-log_odds.astype(np.float64)))


def compare(bag, params, tmp, rounds, cache):
    """Map the bag with each kernel path in alternating fresh processes; print the best."""
    import numpy as np
    best = {}
    for k in range(rounds):
        for kind in (KINDS if k % 2 == 0 else KINDS[::-1]):
            out = os.path.join(tmp, f'map-{kind}-{k}')
            _run_child(['--child', 'map', '--bag', bag, '--params', params[kind],
                        '--out', out], cache)
            r = _load(out + '.json')
            print(f'  round {k + 1} {kind:<5}: map_bag {r["wall_s"]:6.2f} s wall, '
                  f'{r["cpu_s"]:6.2f} s CPU (kernels {r["kernels_s"]:.2f} s), busy '
                  f'{r["busy_no_discs_ms"]:.3f} ms a reading', flush=True)
            if kind not in best or r['wall_s'] < best[kind]['wall_s']:
                best[kind] = dict(r, out=out)
    out = os.path.join(tmp, 'map-auto')
    _run_child(['--child', 'map', '--bag', bag, '--params', params['auto'], '--out', out],
               cache)
    auto = _load(out + '.json')
    maps = {kind: _probability(np.load(best[kind]['out'] + '.npy')) for kind in KINDS}
    auto_map = _probability(np.load(out + '.npy'))
    print(f'map_from_bag of the robot demo, best of {rounds} rounds (by wall of map_bag)')
    print('  kernels  wall s  CPU s  bag s  start-up s  fused  discs s  busy ms/reading '
          '(without discs, median)  largest ms   VmRSS MB')
    for kind in KINDS:
        r = best[kind]
        print(f'  {kind:<7} {r["wall_s"]:7.2f} {r["cpu_s"]:6.2f} {r["bag_s"]:6.2f} '
              f'{r["kernels_s"]:11.2f} {r["fused"]:6d} {r["discs_s"]:8.2f} {r["busy_ms"]:8.3f} '
              f'({r["busy_no_discs_ms"]:.3f}, {r["median_busy_ms"]:.3f})  '
              f'{r["largest_busy_ms"][:4]} {r["rss_after_mb"]:.0f}')
    a, b = best['numpy'], best['numba']
    print(f'  numpy / numba: map_bag wall {a["wall_s"] / b["wall_s"]:.2f}x, CPU '
          f'{a["cpu_s"] / b["cpu_s"]:.2f}x, bag {a["bag_s"] / b["bag_s"]:.2f}x, busy per '
          f'reading {a["busy_ms"] / b["busy_ms"]:.2f}x (without discs '
          f'{a["busy_no_discs_ms"] / b["busy_no_discs_ms"]:.2f}x, median '
          f'{a["median_busy_ms"] / b["median_busy_ms"]:.2f}x)')
    print(f'  readings: {a["received"]} received, fused numpy {a["fused"]} numba {b["fused"]}; '
          f'dropped {a["dropped"]} / {b["dropped"]}')
    print(f'  max |dP| numba - numpy: {np.max(np.abs(maps["numba"] - maps["numpy"])):.2e}; '
          f'auto chose {auto["kernels_used"]} (map_bag {auto["wall_s"]:.2f} s, max |dP| to '
          f'{auto["kernels_used"]} {np.max(np.abs(auto_map - maps[auto["kernels_used"]])):.2e})')


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--startup-rounds', type=int, default=2)
    parser.add_argument('--time-scale', type=float, default=4.0,
                        help='simulated seconds per logged second (robot_simulator.yaml: 4)')
    parser.add_argument('--keep', help='directory to keep the bag and parameter files in (a '
                        'bag already there is mapped again)')
    parser.add_argument('--child', choices=('map', 'startup', 'stages'), help=argparse.SUPPRESS)
    parser.add_argument('--bag', help=argparse.SUPPRESS)
    parser.add_argument('--params', help=argparse.SUPPRESS)
    parser.add_argument('--out', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child == 'map':
        return child_map(args.bag, args.params, args.out)
    if args.child == 'startup':
        return child_startup(args.out)
    if args.child == 'stages':
        return child_stages(args.out)
    print(f'load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} '
          f'{os.getloadavg()[2]:.2f} on {os.cpu_count()} cores', flush=True)
    with tempfile.TemporaryDirectory(prefix='bench-kernels-') as tmp:
        where = args.keep or tmp
        os.makedirs(where, exist_ok=True)
        bag = os.path.join(where, 'robot_demo')
        if os.path.exists(bag):
            from occgrid_ism.sim.scene import load_scene
            scene = load_scene(os.path.join(ROOT, 'config', 'scenes', 'apartment.yaml'))
            print(f'kept {bag}', flush=True)
        else:
            scene, duration, counts, seconds = record(bag, args.time_scale)
            ranges = sum(v for k, v in counts.items() if k.endswith('/range'))
            print(f'recorded {bag}: {duration:.1f} s of the apartment path, {ranges} readings, '
                  f'{counts["/tf"]} /tf, {counts["/tf_static"]} /tf_static ({seconds:.1f} s)',
                  flush=True)
        params = {kind: mapper_parameters(scene, os.path.join(where, f'robot-{kind}.yaml'),
                                          kind) for kind in (*KINDS, 'auto')}
        cache = startup(tmp, args.startup_rounds)
        compare(bag, params, tmp, args.rounds, cache)
    print(f'load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} '
          f'{os.getloadavg()[2]:.2f}')


if __name__ == '__main__':
    sys.exit(main())
