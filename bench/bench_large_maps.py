"""
Memory and publishing cost of large maps, dense and tiled, and a rolling window's shifts.

python3 bench/bench_large_maps.py drive [--sizes 20,100,200] [--resolutions 0.05,0.02]
    [--stores dense,tiled] [--tile-size 64] [--scene corridor_loop|building] [--no-message]
python3 bench/bench_large_maps.py tiles [--size 200] [--resolutions 0.05,0.02]
    [--tile-sizes 16,32,64,128,256] [--scene building]
python3 bench/bench_large_maps.py shift [--windows 5,10,20] [--resolutions 0.05,0.02]
python3 bench/bench_large_maps.py node [--size 200] [--resolutions 0.05,0.02]
    [--stores dense,tiled] [--seconds 8] [--core DIR]
python3 bench/bench_large_maps.py updates [--size 200] [--resolutions 0.05,0.02]
    [--stores tiled] [--scene corridor_loop|building] [--laps-seconds S] [--map-values trinary]

Every measurement runs in a fresh Python process, so that its peak is its own.

``drive``: the core mapper of a ``size`` x ``size`` m map, and the robot of
config/robot_simulator.yaml (12 sensors: TeraRanger One, 14 m, and VL53L0X, 2 m) driving one
lap of a corridor loop: ``corridor_loop`` is config/scenes/corridor_loop.yaml (16 m x 10 m,
44 m at 0.6 m/s) at the map's centre, the same explored area whatever the map's size;
``building`` is a 2 m wide corridor round a square of 0.8 x ``size`` (a 160 m loop through a
200 m building, 630 m at 1.5 m/s). The map is published at 2 Hz of simulated time: the publish
cache brought up to date (``published_data``) and, unless ``--no-message``, a
``nav_msgs/OccupancyGrid`` built on it and serialised (what rclpy does when it publishes).
Columns: resident memory after building the mapper and its footprint discs (``built``), at
the end (``steady``) and the process's peak (``peak``, ``ru_maxrss``); the map's own arrays
(``map``: log-odds and observed marks; ``pub``: the publish cache and tables); cells touched
(observed) and the map's cells per touched cell (``alloc/touched``); CPU per publish (mean
and largest, ms: conversion plus message) and of one more publish with nothing changed
(``idle``), with the cells it converted; microseconds per reading (``integrate`` only).

``tiles``: the same drive in the tiled store for several tile sizes, without messages.

``shift``: a rolling window of ``w`` x ``w`` m, its publish cache made; time of one shift by
a cell in x and y, with nothing to flush and with one reading's changes to flush, against one
reading of the robot's sensors in the window (mean over a lap of the corridor loop).

``updates``: the ``drive`` of one configuration, and at each publication (2 Hz) both messages
the node can send, built and serialised from the same state: the full ``OccupancyGrid`` and
the ``map_msgs/OccupancyGridUpdate`` of the box of the cells changed since the publication
before (``take_changed_box``). Columns: bytes of each serialised message (mean, largest), CPU
per publication (ms: message built and serialised; the conversion both share, ``conv``, apart),
cells of the update's box (mean), and the mean bytes per publication of the node's mix with
``full_map_period`` 5 s (a full map every tenth publication, updates between; the catch-up
update left out). ``--laps-seconds`` stops the drive after that much simulated time.

``node``: the whole ``ism_mapper`` process on a ``size`` m map with one sensor (the paper's,
15 degrees, 10 m) on a pose topic exploring a few metres (readings at 50 Hz, publish at 2 Hz,
a subscriber on ``map``); its peak and final resident memory (``VmHWM``, ``VmRSS``) and CPU
per map publication. ``--core DIR`` runs the node from another checkout's package (for a
before/after comparison: ``git archive <commit> occgrid_ism | tar -x -C DIR``).
"""

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

from bench_memory import peak_mb, rss_mb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_MB = 1024.0 * 1024.0


def _ring():
    """Return the robot's sensors, as config/robot_simulator.yaml describes them."""
    import yaml
    from occgrid_ism.sim.robot import ring_from_description
    with open(os.path.join(ROOT, 'config', 'robot_simulator.yaml')) as f:
        sensors = yaml.safe_load(f)['/**/robot_simulator']['ros__parameters']['sensors']
    return ring_from_description([dict(sensors[name], name=name) for name in sensors['names']])


def _scene(kind, size):
    """Return the scene, the loop's waypoints, its speed and the centre of the map."""
    from occgrid_ism.sim.scene import load_scene, Scene, scene_file
    if kind == 'corridor_loop':
        scene = load_scene(scene_file('corridor_loop.yaml'))
        path = scene.robot
        return scene, path.waypoints, path.speed, (8.0, 5.0)
    side = 0.8 * size
    mid = side / 2.0
    targets = [{'type': 'box', 'center': [mid, 0.0], 'size': [side + 0.1, 0.1]},
               {'type': 'box', 'center': [mid, side], 'size': [side + 0.1, 0.1]},
               {'type': 'box', 'center': [0.0, mid], 'size': [0.1, side + 0.1]},
               {'type': 'box', 'center': [side, mid], 'size': [0.1, side + 0.1]},
               {'type': 'box', 'center': [mid, mid], 'size': [side - 4.0, side - 4.0]}]
    # Posts against the outer wall every 8 m, off the corridor's middle.
    for k in range(1, int(side // 8.0)):
        targets.append({'type': 'circle', 'center': [8.0 * k, 0.3], 'radius': 0.15})
        targets.append({'type': 'circle', 'center': [side - 0.3, 8.0 * k], 'radius': 0.15})
    scene = Scene({'name': 'building', 'bounds': [-0.5, -0.5, side + 0.5, side + 0.5],
                   'targets': targets})
    waypoints = [[1.0, 1.0], [side - 1.0, 1.0], [side - 1.0, side - 1.0], [1.0, side - 1.0]]
    return scene, waypoints, 1.5, (mid, mid)


def _disc_bytes(mapper):
    """Bytes held by the mapper's footprint discs."""
    import numpy as np
    total = 0
    for disc in mapper._discs.values():
        total += sum(v.nbytes for v in vars(disc).values() if isinstance(v, np.ndarray))
        total += sum(v.nbytes for v in disc._flat.values())
    return total


def _drive_child(a):
    import numpy as np
    from occgrid_ism.grid.cells import GridSpec
    from occgrid_ism.mapping import OccupancyMapper
    from occgrid_ism.sim.robot import BasePose, PathFollower, Robot
    serialize = None
    if a.message:
        from nav_msgs.msg import OccupancyGrid
        from rclpy.serialization import serialize_message
        serialize = serialize_message
    imported = rss_mb()
    scene, waypoints, speed, centre = _scene(a.scene, a.size)
    n = int(round(a.size / a.resolution))
    spec = GridSpec(a.resolution, n, n, centre[0] - a.size / 2.0, centre[1] - a.size / 2.0)
    mapper = OccupancyMapper(spec, storage=a.store, tile_size=a.tile_size)
    ring = _ring()
    for sensor in ring:
        mapper.prepare_discs(sensor.model)
    grid = mapper.grid
    grid.published_data()                       # the node makes its cache at start-up
    if serialize is not None:                   # loads the type support once, untimed
        serialize(OccupancyGrid())
    built = rss_mb()
    robot = Robot(scene, PathFollower(waypoints, speed, 1.5, loop=True, laps=1), ring, rng=0,
                  tf_rate=2.0, ring_width=a.resolution, rays=512)
    models = {s.name: s.model for s in ring}
    readings, integrate_s, publishes = 0, 0.0, []
    converted = []
    for event in robot.events():
        if isinstance(event, BasePose):
            start = time.process_time()
            data = grid.published_data()
            if serialize is not None:
                msg = OccupancyGrid()
                msg.info.width, msg.info.height = spec.width, spec.height
                msg.data = data
                serialize(msg)                  # the bytes rclpy hands to DDS, dropped
                del msg
            publishes.append(time.process_time() - start)
            converted.append(grid.converted_cells)
            continue
        start = time.perf_counter()
        mapper.integrate(models[event.sensor], event.pose, event.z)
        integrate_s += time.perf_counter() - start
        readings += 1
    start = time.process_time()
    grid.published_data()
    idle = time.process_time() - start
    idle_cells = grid.converted_cells
    steady, peak = rss_mb(), peak_mb()
    touched = grid.count_observed()
    memory = grid.memory()
    map_bytes = memory.get('cells', 0)
    pub_bytes = memory.get('cache', 0) + memory.get('tables', 0)
    allocated = map_bytes / 5.0
    print(json.dumps({
        'store': a.store, 'size': a.size, 'resolution': a.resolution, 'cells': spec.size,
        'tile_size': a.tile_size, 'import': imported, 'built': built, 'steady': steady,
        'peak': peak, 'map_mb': map_bytes / _MB, 'pub_mb': pub_bytes / _MB,
        'discs_mb': _disc_bytes(mapper) / _MB, 'touched': touched,
        'alloc_per_touched': allocated / max(touched, 1), 'readings': readings,
        'us_per_reading': 1e6 * integrate_s / max(readings, 1),
        'publish_ms_mean': 1e3 * float(np.mean(publishes)),
        'publish_ms_max': 1e3 * float(np.max(publishes)),
        'converted_mean': float(np.mean(converted)), 'idle_ms': 1e3 * idle,
        'idle_cells': idle_cells, 'publishes': len(publishes)}))


def _updates_child(a):
    import numpy as np
    from occgrid_ism.grid.cells import GridSpec
    from occgrid_ism.mapping import OccupancyMapper
    from occgrid_ism.ros.conversions import occupancy_grid_msg, occupancy_grid_update_msg
    from occgrid_ism.sim.robot import BasePose, PathFollower, Robot
    from rclpy.serialization import serialize_message
    from builtin_interfaces.msg import Time
    scene, waypoints, speed, centre = _scene(a.scene, a.size)
    n = int(round(a.size / a.resolution))
    spec = GridSpec(a.resolution, n, n, centre[0] - a.size / 2.0, centre[1] - a.size / 2.0)
    mapper = OccupancyMapper(spec, storage=a.store, tile_size=a.tile_size,
                             map_values=a.map_values)
    ring = _ring()
    for sensor in ring:
        mapper.prepare_discs(sensor.model)
    grid = mapper.grid
    grid.published_data()
    grid.take_changed_box()
    stamp = Time()
    serialize_message(occupancy_grid_msg(grid.spec, grid.published_data(), stamp))   # warm
    robot = Robot(scene, PathFollower(waypoints, speed, 1.5, loop=True, laps=1), ring, rng=0,
                  tf_rate=2.0, ring_width=a.resolution, rays=512)
    models = {s.name: s.model for s in ring}
    conv, full_ms, full_bytes, upd_ms, upd_bytes, upd_cells = [], [], [], [], [], []
    for event in robot.events():
        if event.stamp > a.laps_seconds:
            break
        if isinstance(event, BasePose):
            start = time.process_time()
            data = grid.published_data()
            box = grid.take_changed_box()
            conv.append(time.process_time() - start)
            start = time.process_time()
            full_bytes.append(len(serialize_message(occupancy_grid_msg(grid.spec, data,
                                                                       stamp))))
            full_ms.append(time.process_time() - start)
            if box is not None:
                start = time.process_time()
                upd_bytes.append(len(serialize_message(occupancy_grid_update_msg(
                    grid.spec, data, box, stamp))))
                upd_ms.append(time.process_time() - start)
                upd_cells.append((box[2] - box[0]) * (box[3] - box[1]))
            continue
        if math.isfinite(event.z):
            mapper.integrate(models[event.sensor], event.pose, event.z)
    mix = (np.mean(full_bytes) + 9 * np.mean(upd_bytes)) / 10
    print(json.dumps({
        'store': a.store, 'size': a.size, 'resolution': a.resolution, 'cells': spec.size,
        'publications': len(conv), 'updates': len(upd_bytes),
        'conv_ms': 1e3 * float(np.mean(conv)),
        'full_bytes': float(np.mean(full_bytes)), 'full_bytes_max': float(np.max(full_bytes)),
        'full_ms': 1e3 * float(np.mean(full_ms)), 'full_ms_max': 1e3 * float(np.max(full_ms)),
        'upd_bytes': float(np.mean(upd_bytes)), 'upd_bytes_max': float(np.max(upd_bytes)),
        'upd_ms': 1e3 * float(np.mean(upd_ms)), 'upd_ms_max': 1e3 * float(np.max(upd_ms)),
        'upd_cells': float(np.mean(upd_cells)), 'mix_bytes': float(mix),
        'peak': peak_mb()}))


def _updates(a):
    print(f'scene {a.scene}, first {a.laps_seconds:g} s of a lap; 12 sensors; publish at 2 Hz; '
          f'map_values {a.map_values}; full map and update serialised at every publication')
    print(f'{"store":<6} {"size":>4} {"res":>5} {"cells":>11} {"pubs":>4} {"conv":>5} '
          f'{"full MB":>7} {"full ms":>7} {"max":>6} {"upd kB":>7} {"max":>7} {"upd ms":>6} '
          f'{"max":>5} {"box cells":>9} {"mix kB":>7} {"peak":>6}')
    for resolution in _floats(a.resolutions):
        for store in a.stores.split(','):
            r = _run_child(['_updates', '--size', str(a.size), '--resolutions', str(resolution),
                            '--stores', store, '--tile-size', str(a.tile_size), '--scene',
                            a.scene, '--laps-seconds', str(a.laps_seconds), '--map-values',
                            a.map_values])
            print(f'{store:<6} {a.size:>4g} {resolution:>5g} {r["cells"]:>11,} '
                  f'{r["publications"]:>4} {r["conv_ms"]:>5.1f} {r["full_bytes"] / _MB:>7.1f} '
                  f'{r["full_ms"]:>7.1f} {r["full_ms_max"]:>6.1f} '
                  f'{r["upd_bytes"] / 1024:>7.1f} {r["upd_bytes_max"] / 1024:>7.1f} '
                  f'{r["upd_ms"]:>6.2f} {r["upd_ms_max"]:>5.1f} {r["upd_cells"]:>9,.0f} '
                  f'{r["mix_bytes"] / 1024:>7.0f} {r["peak"]:>4.0f}MB', flush=True)


def _run_child(argv, env=None):
    done = subprocess.run([sys.executable, os.path.abspath(__file__)] + argv,
                          capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise RuntimeError(f'child {argv} failed:\n{done.stderr[-3000:]}')
    return json.loads(done.stdout.strip().splitlines()[-1])


def _drive_argv(a, size, resolution, store, tile_size, message):
    return ['_drive', '--sizes', str(size), '--resolutions', str(resolution), '--stores', store,
            '--tile-size', str(tile_size), '--scene', a.scene] + ([] if message else
                                                                  ['--no-message'])


def _drive(a):
    print(f'scene {a.scene}; one lap; 12 sensors; publish at 2 Hz '
          f'({"conversion + OccupancyGrid serialised" if a.message else "conversion only"})')
    print(f'{"store":<6} {"size":>4} {"res":>5} {"cells":>11} {"built":>6} {"steady":>6} '
          f'{"peak":>6} {"map":>6} {"pub":>5} {"discs":>5} {"touched":>10} {"alloc/t":>7} '
          f'{"pub ms":>6} {"max":>6} {"idle ms":>7} {"idle c":>6} {"us/r":>5}')
    for size in _floats(a.sizes):
        for resolution in _floats(a.resolutions):
            for store in a.stores.split(','):
                r = _run_child(_drive_argv(a, size, resolution, store, a.tile_size,
                                           a.message))
                print(f'{store:<6} {size:>4g} {resolution:>5g} {r["cells"]:>11,} '
                      f'{r["built"]:>4.0f}MB {r["steady"]:>4.0f}MB {r["peak"]:>4.0f}MB '
                      f'{r["map_mb"]:>4.0f}MB {r["pub_mb"]:>3.0f}MB {r["discs_mb"]:>3.0f}MB '
                      f'{r["touched"]:>10,} {r["alloc_per_touched"]:>7.2f} '
                      f'{r["publish_ms_mean"]:>6.1f} {r["publish_ms_max"]:>6.1f} '
                      f'{r["idle_ms"]:>7.2f} {r["idle_cells"]:>6} {r["us_per_reading"]:>5.0f}',
                      flush=True)


def _tiles(a):
    print(f'scene {a.scene}, {a.size:g} m map, tiled store, conversion only')
    print(f'{"res":>5} {"tile":>4} {"tiles m":>7} {"touched":>10} {"alloc/t":>7} {"map":>7} '
          f'{"tables":>7} {"pub ms":>6} {"conv/pub":>9} {"us/r":>5} {"steady":>6}')
    for resolution in _floats(a.resolutions):
        for tile in (int(v) for v in a.tile_sizes.split(',')):
            r = _run_child(_drive_argv(a, a.size, resolution, 'tiled', tile, False))
            tables = r['pub_mb'] - r['cells'] / _MB
            print(f'{resolution:>5g} {tile:>4} {tile * resolution:>6.2f}m {r["touched"]:>10,} '
                  f'{r["alloc_per_touched"]:>7.2f} {r["map_mb"]:>5.1f}MB {tables:>5.1f}MB '
                  f'{r["publish_ms_mean"]:>6.2f} {r["converted_mean"]:>9,.0f} '
                  f'{r["us_per_reading"]:>5.0f} {r["steady"]:>4.0f}MB', flush=True)


def _shift_child(a):
    import numpy as np
    from occgrid_ism.grid.cells import GridSpec
    from occgrid_ism.mapping import OccupancyMapper
    from occgrid_ism.sim.robot import BasePose, PathFollower, Robot
    window, res = a.window, a.resolutions_one
    n = int(round(window / res))
    scene, waypoints, speed, _ = _scene('corridor_loop', 0)
    ring = _ring()
    models = {s.name: s.model for s in ring}
    mapper = OccupancyMapper(GridSpec(res, n, n, 1.0 - window / 2, 1.0 - window / 2))
    for sensor in ring:
        mapper.prepare_discs(sensor.model)
    mapper.grid.published_data()
    robot = Robot(scene, PathFollower(waypoints, speed, 1.5, loop=True, laps=1), ring, rng=0,
                  tf_rate=20.0, ring_width=res, rays=512)
    reading_s, readings, last = 0.0, 0, None
    for event in robot.events():
        if isinstance(event, BasePose):
            mapper.follow(event.pose[0], event.pose[1], 0.25)
            continue
        start = time.perf_counter()
        mapper.integrate(models[event.sensor], event.pose, event.z)
        reading_s += time.perf_counter() - start
        readings += 1
        last = event
    grid = mapper.grid
    grid.published_data()
    clean = []
    for k in range(200):
        step = 1 if k % 2 == 0 else -1
        start = time.perf_counter()
        grid.shift(step, step)
        clean.append(time.perf_counter() - start)
    with_flush = []
    for k in range(100):
        mapper.integrate(models[last.sensor], last.pose, last.z)
        step = 1 if k % 2 == 0 else -1
        start = time.perf_counter()
        grid.shift(step, step)
        with_flush.append(time.perf_counter() - start)
    print(json.dumps({'window': window, 'resolution': res, 'cells': n * n,
                      'reading_us': 1e6 * reading_s / readings, 'readings': readings,
                      'shift_us': 1e6 * float(np.median(clean)),
                      'shift_flush_us': 1e6 * float(np.median(with_flush)),
                      'bytes': sum(grid.memory().values())}))


def _shift(a):
    print('rolling window, publish cache made; shift by one cell in x and y; readings: the '
          "robot's 12 sensors on a lap of the corridor loop, recentring at 0.25 m")
    print(f'{"window":>6} {"res":>5} {"cells":>9} {"arrays":>7} {"shift us":>8} '
          f'{"+flush us":>9} {"reading us":>10} {"shift/reading":>13}')
    for window in _floats(a.windows):
        for resolution in _floats(a.resolutions):
            r = _run_child(['_shift', '--windows', str(window), '--resolutions',
                            str(resolution)])
            print(f'{window:>5g}m {resolution:>5g} {r["cells"]:>9,} '
                  f'{r["bytes"] / _MB:>5.1f}MB {r["shift_us"]:>8.0f} '
                  f'{r["shift_flush_us"]:>9.0f} {r["reading_us"]:>10.0f} '
                  f'{r["shift_us"] / r["reading_us"]:>13.2f}', flush=True)


def _proc_status(pid):
    values = {}
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            key, _, value = line.partition(':')
            if key in ('VmHWM', 'VmRSS'):
                values[key] = int(value.split()[0]) / 1024.0
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    values['cpu_s'] = (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return values


def _node(a):
    """Run ism_mapper as a process, feed it for a few seconds, report its memory."""
    print(f'ism_mapper process, {a.size:g} m map, one sensor (paper: 15 deg, 10 m) on a pose '
          f'topic moving {0.5 * a.seconds:g} m at 50 Hz, publish at 2 Hz, a map subscriber'
          + (f'; package from {a.core}' if a.core else ''))
    print(f'{"store":<6} {"res":>5} {"cells":>11} {"VmHWM":>7} {"VmRSS":>7} {"maps":>5} '
          f'{"CPU s":>6} {"sent":>5} {"fused":>6}  dropped')
    for resolution in _floats(a.resolutions):
        for store in a.stores.split(','):
            r = _node_once(a, resolution, store)
            print(f'{store:<6} {resolution:>5g} {r["cells"]:>11,} {r["VmHWM"]:>5.0f}MB '
                  f'{r["VmRSS"]:>5.0f}MB {r["maps"]:>5} {r["cpu_s"]:>6.1f} {r["sent"]:>5} '
                  f'{r["fused"]:>6}  {r["dropped"]}',
                  flush=True)


def _node_once(a, resolution, store):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import OccupancyGrid
    from occgrid_ism.ros.qos import MAP_QOS
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Range
    from std_msgs.msg import UInt64
    n = int(round(a.size / resolution))
    params = {'resolution': resolution, 'width': n, 'height': n,
              'origin': [-a.size / 2, -a.size / 2], 'publish_rate': 2.0,
              'sensors.names': ['s'], 'sensors.s.preset': 'paper',
              'sensors.s.topic': 'range', 'sensors.s.pose_topic': 'sensor_pose'}
    if store != 'dense':
        params.update({'storage': store, 'tile_size': a.tile_size})
    argv = [sys.executable, '-m', 'occgrid_ism.nodes.ism_mapper', '--ros-args']
    for key, value in params.items():
        argv += ['-p', f'{key}:={json.dumps(value)}']
    env = dict(os.environ)
    if a.core:
        env['PYTHONPATH'] = a.core + os.pathsep + env.get('PYTHONPATH', '')
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=tempfile.gettempdir())
    rclpy.init()
    node = rclpy.create_node('bench_feeder')
    try:
        maps, received = [], []
        node.create_subscription(OccupancyGrid, 'map', lambda m: maps.append(m.info.width),
                                 MAP_QOS)
        node.create_subscription(UInt64, 'ism_mapper/readings_received',
                                 lambda m: received.append(m.data), MAP_QOS)
        ranges = node.create_publisher(Range, 'range', qos_profile_sensor_data)
        poses = node.create_publisher(PoseStamped, 'sensor_pose', qos_profile_sensor_data)
        end = time.monotonic() + 120.0
        while not maps or ranges.get_subscription_count() == 0:
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() > end or proc.poll() is not None:
                raise RuntimeError(f'the node did not start: {proc.stdout.read()[-3000:]}')
        sent, start = 0, time.monotonic()
        while time.monotonic() - start < a.seconds:
            t = node.get_clock().now().to_msg()
            x = 0.5 * (time.monotonic() - start)
            pose = PoseStamped()
            pose.header.stamp, pose.header.frame_id = t, 'map'
            pose.pose.position.x = x
            yaw = 0.3 * sent
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), \
                math.cos(yaw / 2)
            poses.publish(pose)
            msg = Range(field_of_view=math.radians(15), min_range=0.05, max_range=10.0,
                        range=3.0 + (sent % 7) * 0.5)
            msg.header.stamp = t
            ranges.publish(msg)
            sent += 1
            deadline = time.monotonic() + 0.02
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.005)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and (not received or received[-1] < sent):
            rclpy.spin_once(node, timeout_sec=0.05)
        status = _proc_status(proc.pid)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    # The mapper's last stats line: 'readings: R received, F fused (...), M misses not fused,
    # D dropped (...)'.
    counts = re.findall(r'readings: \d+ received, (\d+) fused .*?, \d+ misses not fused, '
                        r'(\d+) dropped', out)
    drops = [line for line in out.splitlines() if 'dropped a reading (' in line]
    reasons = sorted({line.split('dropped a reading (')[1].split(':')[0].split(')')[0]
                      for line in drops})
    status.update({'cells': n * n, 'maps': len(maps),
                   'fused': counts[-1][0] if counts else '?',
                   'dropped': (counts[-1][1] if counts else '?')
                   + (f' ({", ".join(reasons)})' if reasons else ''), 'sent': sent})
    return status


def _floats(text):
    return [float(v) for v in str(text).split(',')]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('mode', choices=('drive', 'tiles', 'shift', 'node', 'updates',
                                         '_drive', '_shift', '_updates'))
    parser.add_argument('--sizes', default='20,100,200', help='map sides, metres')
    parser.add_argument('--size', type=float, default=200.0, help='map side (tiles, node)')
    parser.add_argument('--resolutions', default='0.05,0.02', help='cell edges, metres')
    parser.add_argument('--stores', default='dense,tiled')
    parser.add_argument('--tile-size', type=int, default=64)
    parser.add_argument('--tile-sizes', default='16,32,64,128,256')
    parser.add_argument('--scene', choices=('corridor_loop', 'building'),
                        default='corridor_loop')
    parser.add_argument('--no-message', dest='message', action='store_false',
                        help='publish = conversion only, no OccupancyGrid serialised')
    parser.add_argument('--windows', default='5,10,20', help='rolling window sides, metres')
    parser.add_argument('--seconds', type=float, default=8.0, help='node: seconds of readings')
    parser.add_argument('--core', default='', help='node: run the package from this directory')
    parser.add_argument('--laps-seconds', type=float, default=math.inf,
                        help='updates: simulated seconds of the lap driven')
    parser.add_argument('--map-values', default='trinary', help='updates: published values')
    a = parser.parse_args()
    if a.mode == '_drive':
        a.size, a.resolution, a.store = float(a.sizes), float(a.resolutions), a.stores
        _drive_child(a)
    elif a.mode == '_updates':
        a.resolution, a.store = float(a.resolutions), a.stores
        _updates_child(a)
    elif a.mode == '_shift':
        a.window, a.resolutions_one = float(a.windows), float(a.resolutions)
        _shift_child(a)
    else:
        if a.mode == 'updates' and a.stores == 'dense,tiled':
            a.stores = 'tiled'
        {'drive': _drive, 'tiles': _tiles, 'shift': _shift, 'node': _node,
         'updates': _updates}[a.mode](a)


if __name__ == '__main__':
    main()
