"""
Sensor calibration on a simulated robot with a known SM: what comes back, and how fast.

The robot drives the apartment scene (config/scenes/apartment.yaml) with a ring of nearest-target
sensors whose SM is none of the vl53l0x preset's (FOV 20 deg, pd_max 0.8, sigma0 0.03 m, slope
0.01), a reading in ten replaced by a uniform range (false alarms). The calibration starts from
the preset and fits on the scene's 2 cm raster (occgrid_ism.calibration).

Table 1: the parameters recovered from ``--seconds`` of a 4-sensor ring (pooled) for each
``--max-readings``, against the truth, with the time of the footprints and of the fit.

Table 2: the maps of the recording's detections made with the preset and with the calibrated SM
of the last fit of table 1 (the log-odds sectoral ISM B3, and EM with the fusion defaults or the
fitted false-alarm rate and miss_blocks), scored against the scene's raster at
``--map-resolution`` as bench/em_fusion.py scores (on the cells the preset's footprints saw).

Table 3: the stages of ``calibrate_sensor`` on a bag of ``--bag-seconds`` of a ``--ring``-sensor
ring (TF, mounts on /tf_static): reading the bag (the mapper's per-reading path), footprints, fit
and files, for one pooled fit of the ring (the default) and for ``--per-sensor-fits`` sensors
fitted alone; the reading time scaled to ``--target-seconds`` (it grows with the bag; the
footprints and the fit are bounded by ``--max-readings``, whatever the bag's length).

python3 bench/calibration.py [--seconds 60] [--max-readings 500 1000 2000 3000]
                             [--bag-seconds 60] [--ring 12] [--target-seconds 600]
                             [--fit-readings 3000] [--per-sensor-fits 2] [--map-resolution 0.05]
                             [--skip-maps] [--skip-bag]
"""

import argparse
import math
import os
import sys
import tempfile
import time

import numpy as np
from occgrid_ism.calibration import calibrate, KnownMap, prepare
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.ros.mapper_config import read_config
from occgrid_ism.ros.parameter_files import load_parameters
from occgrid_ism.sim.robot import BasePose, PathFollower, Reading, ring_from_description, Robot
from occgrid_ism.sim.scene import load_scene
from occgrid_ism.tools import calibrate_sensor
from occgrid_ism.tools.map_from_bag import TopicNames
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, 'config', 'scenes', 'apartment.yaml')
TRUE = {'fov': math.radians(20.0), 'pd_max': 0.8, 'sigma0': 0.03, 'sigma_slope': 0.01}
FALSE_ALARM = 0.1
RATE = 25.0
T0_NS = 1_700_000_000_000_000_000


def ring(count, rate=RATE):
    """``count`` sensors of the true SM, 0.15 m out, facing outwards, evenly phased."""
    return ring_from_description([
        dict(TRUE, name=f's{i}', preset='vl53l0x',
             mount=[0.15 * math.cos(2 * math.pi * i / count),
                    0.15 * math.sin(2 * math.pi * i / count), 2 * math.pi * i / count],
             rate=rate, phase=i / count / rate) for i in range(count)])


def events(seconds, count, seed=3):
    """Yield ``seconds`` of what the robot does on laps of its path, a reading in ten false."""
    scene = load_scene(SCENE)
    sensors = ring(count)
    laps = max(1, int(math.ceil(seconds / 60.0)))             # a lap lasts more than 60 s
    robot = Robot(scene, PathFollower.from_path(scene.robot, laps), sensors,
                  np.random.default_rng(seed), 50.0, 0.02, True, None, 512)
    rng = np.random.default_rng(seed + 1)
    model = sensors[0].model
    for event in robot.events():
        if event.stamp > seconds:
            return
        if isinstance(event, Reading) and rng.random() < FALSE_ALARM:
            event = Reading(event.sensor, 0, event.stamp,
                            float(rng.uniform(model.r_min, model.r_max)), True, event.pose,
                            event.r_star, event.pd)
        yield event


def known_map(resolution=0.02):
    """Return the scene's raster as a KnownMap."""
    scene = load_scene(SCENE)
    x0, y0, x1, y1 = scene.bounds
    spec = GridSpec(resolution, int(math.ceil((x1 - x0) / resolution)),
                    int(math.ceil((y1 - y0) / resolution)), x0, y0)
    return KnownMap(spec, scene.occupancy(spec))


def sigma_star(fov, pd_max):
    """Return the chi profile's sigma* (eq 12, 14), radians."""
    from scipy.special import ndtri
    return (fov / 2.0) / float(ndtri((1.0 + pd_max) / 2.0))


def row(cells):
    """Return one markdown table row."""
    return '| ' + ' | '.join(str(c) for c in cells) + ' |'


def _pct(value, true):
    return f'{value:.4g} ({100.0 * (value - true) / true:+.0f} %)'


def recovery_table(args, known):
    """Print the parameters recovered for each ``--max-readings``."""
    start = ring_from_description([{'name': 'preset', 'preset': 'vl53l0x'}])[0].model
    clock = time.perf_counter()
    readings = [(start, e.pose, e.z) for e in events(args.seconds, 4)
                if isinstance(e, Reading)]
    print(f'{args.seconds:g} s of 4 sensors: {len(readings)} readings, simulated in '
          f'{time.perf_counter() - clock:.1f} s', file=sys.stderr)
    true_star = sigma_star(TRUE['fov'], TRUE['pd_max'])
    header = ['readings', 'FOV deg', 'sigma* deg', 'pd_max', 'sigma0 m', 'slope',
              'sigma(r_med) m', 'false alarm', 'footprints s', 'fit s']
    print(row(header))
    print(row(['---'] * len(header)))
    r_med = None
    results = []
    for n in args.max_readings:
        clock = time.perf_counter()
        data = prepare(readings, known, 'ring', max_readings=n)
        footprints = time.perf_counter() - clock
        fit = calibrate(data, false_alarm=0.01, miss_blocks=0.6)
        v = fit.values
        detected = np.isfinite(data.z) & np.isfinite(data.near_range)
        r_med = float(np.median(data.near_range[detected]))
        true_sigma = TRUE['sigma0'] + TRUE['sigma_slope'] * r_med
        results.append((n, r_med, true_sigma))
        print(row([len(data),
                   f'{math.degrees(v["fov"]):.2f} ({math.degrees(v["fov"] - TRUE["fov"]):+.2f})',
                   f'{math.degrees(v["sigma_star"]):.2f} '
                   f'({math.degrees(v["sigma_star"] - true_star):+.2f})',
                   _pct(v['pd_max'], TRUE['pd_max']), _pct(v['sigma0'], TRUE['sigma0']),
                   _pct(v['sigma_slope'], TRUE['sigma_slope']),
                   _pct(float(fit.model.sigma(r_med)), true_sigma),
                   _pct(v['false_alarm'], FALSE_ALARM), f'{footprints:.1f}',
                   f'{fit.seconds:.1f}']), flush=True)
    print(row(['true', f'{math.degrees(TRUE["fov"]):.2f}', f'{math.degrees(true_star):.2f}',
               TRUE['pd_max'], TRUE['sigma0'], TRUE['sigma_slope'],
               f'{results[-1][2]:.4g} at {results[-1][1]:.2f} m', FALSE_ALARM, '', '']))
    return start, fit


#: Metrics of table 2: ``(key of navigation_metrics, column, better)``.
METRICS = (('false_occupied', 'false occ', 'lower'),
           ('false_occupied_beyond_2', 'false occ > 2 cells', 'lower'),
           ('occupied_hit', 'walls found', 'higher'),
           ('unsafe_free', 'unsafe free', 'lower'),
           ('free_recall', 'free recall', 'higher'),
           ('path_blocked', 'path blocked', 'lower'))


def map_table(args, preset_model, fit):
    """Print the maps of the recording's detections with the preset and the calibrated SM."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from em_fusion import score, seen_cells
    from occgrid_ism.em_fusion import EmMapper
    from occgrid_ism.mapping import OccupancyMapper
    from occgrid_ism.model.prior import prior_for_resolution
    path, detections = [], []
    for event in events(args.seconds, 4):
        if isinstance(event, BasePose):
            path.append(event.pose)
        elif math.isfinite(event.z):
            detections.append((event.stamp, event.pose, event.z))
    truth_map = known_map(args.map_resolution)
    spec = truth_map.spec
    truth = truth_map.belief.reshape(spec.height, spec.width) > 0.5
    seen = seen_cells(spec, [(t, preset_model, p, z) for t, p, z in detections])
    prior = prior_for_resolution(args.map_resolution)
    header = ['method', 'SM'] + [m[1] for m in METRICS]
    print(row(header))
    print(row(['---'] * len(header)))
    for method in ('B3', 'em'):
        scores = []
        for model, fa, mu in ((preset_model, 0.01, 0.6),
                              (fit.model, fit.values['false_alarm'], fit.values['miss_blocks'])):
            if method == 'B3':
                mapper = OccupancyMapper(spec, ism='sectoral', sectors=3, prior=prior)
            else:
                mapper = EmMapper(spec, prior=prior, false_alarm=fa, miss_blocks=mu)
            mapper.prepare_discs(model)
            for _, pose, z in detections:
                try:
                    mapper.integrate(model, pose, z)
                except ValueError:
                    pass
            if method == 'em':
                mapper.settle()
            scores.append(score(mapper, truth, seen, path))
        for label, q in zip(('preset', 'calibrated'), scores):
            print(row([method, label] + [f'{q[k]:.4f}' for k, _, _ in METRICS]))
        changes = [_change(scores[0][k], scores[1][k], b) for k, _, b in METRICS]
        print(row([method, 'change'] + changes), flush=True)


def _change(preset, calibrated, better):
    diff = calibrated - preset
    if abs(diff) < 1e-12:
        return '='
    good = diff < 0 if better == 'lower' else diff > 0
    return f'{diff:+.4f} ({"better" if good else "worse"})'


def write_bag(path, seconds, count):
    """Write ``seconds`` of the ring's ranges, /tf and /tf_static, with the rosbags writer."""
    sys.path.insert(0, os.path.join(ROOT, 'test'))
    from test_map_from_bag import _header, _tf, _types, _write_bag
    ts = _types()
    sensors = {s.name: s for s in ring(count)}
    messages = [('/tf_static', T0_NS - 10**8, _tf(ts, T0_NS, 'base_link', s.name, s.mount))
                for s in sensors.values()]
    for event in events(seconds, count):
        stamp = T0_NS + int(event.stamp * 1e9)
        if isinstance(event, BasePose):
            messages.append(('/tf', stamp, _tf(ts, stamp, 'map', 'base_link', event.pose)))
            continue
        sensor = sensors[event.sensor]
        msg = ts.types['sensor_msgs/msg/Range'](
            header=_header(ts, stamp, sensor.name), radiation_type=1,
            field_of_view=float(sensor.device.fov), min_range=float(sensor.model.r_min),
            max_range=float(sensor.model.r_max), range=float(event.z), variance=0.0)
        messages.append((f'/range_{sensor.name}', stamp + 1_000_000, msg))
    messages.sort(key=lambda m: m[1])
    return _write_bag(path, messages)


def timing_table(args, known, tmp):
    """Print the stages of calibrate_sensor on a bag of the ring."""
    clock = time.perf_counter()
    bag = write_bag(os.path.join(tmp, 'bag'), args.bag_seconds, args.ring)
    print(f'bag of {args.bag_seconds:g} s, {args.ring} sensors written in '
          f'{time.perf_counter() - clock:.1f} s', file=sys.stderr)
    names = [f's{i}' for i in range(args.ring)]
    sensors = {n: {'preset': 'vl53l0x', 'topic': f'range_{n}'} for n in names}
    sensors['names'] = names
    params = os.path.join(tmp, 'params.yaml')
    with open(params, 'w') as f:
        yaml.safe_dump({'ism_mapper': {'ros__parameters': {
            'resolution': 0.05, 'width': 280, 'height': 200, 'origin': [-0.5, -0.5],
            'map_path': os.path.join(tmp, 'unused'), 'sensors': sensors}}}, f)
    config = read_config(load_parameters([params], [], 'ism_mapper', '/'))
    clock = time.perf_counter()
    readings = calibrate_sensor.record_readings(bag, config, TopicNames('ism_mapper'))
    read = time.perf_counter() - clock
    total = sum(len(r) for r in readings.values())
    scale = args.target_seconds / args.bag_seconds
    header = ['fits', 'readings in the bag', f'read the bag s ({args.bag_seconds:g} s bag)',
              f'read, scaled to {args.target_seconds:g} s', 'footprints s', 'fit s', 'files s',
              f'total for {args.target_seconds:g} s']
    print(row(header))
    print(row(['---'] * len(header)))
    groups = calibrate_sensor.sensor_groups(readings)
    alone = calibrate_sensor.sensor_groups(readings, per_sensor=True)[:args.per_sensor_fits]
    variants = [('pooled ring (default)', groups, 1.0)]
    if alone:
        variants.append((f'per sensor, {len(alone)} measured x {args.ring / len(alone):g}',
                         alone, args.ring / len(alone)))
    for label, chosen, factor in variants:
        footprints = fitting = 0.0
        fits = []
        for group, group_readings in chosen:
            clock = time.perf_counter()
            data = prepare(group_readings, known, group[0], max_readings=args.fit_readings)
            footprints += time.perf_counter() - clock
            fit = calibrate(data, config.em_false_alarm, config.em_miss_blocks)
            fit.sensors = list(group)
            fitting += fit.seconds
            fits.append(fit)
        clock = time.perf_counter()
        calibrate_sensor.write_outputs(fits, os.path.join(tmp, 'out'))
        files = time.perf_counter() - clock
        footprints, fitting, files = footprints * factor, fitting * factor, files * factor
        print(row([label, total, f'{read:.1f}', f'{read * scale:.1f}', f'{footprints:.1f}',
                   f'{fitting:.1f}', f'{files:.1f}',
                   f'{read * scale + footprints + fitting + files:.1f}']), flush=True)


def parse_args(argv):
    """Return the parsed command line."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0, help='recording of table 1')
    parser.add_argument('--max-readings', type=int, nargs='+', default=[500, 1000, 2000, 3000])
    parser.add_argument('--resolution', type=float, default=0.02, help='raster, m')
    parser.add_argument('--bag-seconds', type=float, default=60.0, help='bag of table 3')
    parser.add_argument('--ring', type=int, default=12, help="sensors on the bag's robot")
    parser.add_argument('--target-seconds', type=float, default=600.0,
                        help='bag length the reading time is scaled to')
    parser.add_argument('--fit-readings', type=int, default=3000,
                        help="--max-readings of table 3 (the tool's default)")
    parser.add_argument('--per-sensor-fits', type=int, default=2,
                        help='sensors fitted alone in table 3 (their time scaled to the ring)')
    parser.add_argument('--map-resolution', type=float, default=0.05, help='table 2 maps, m')
    parser.add_argument('--skip-maps', action='store_true', help='no table 2')
    parser.add_argument('--skip-bag', action='store_true', help='no table 3')
    return parser.parse_args(argv)


def main(argv=None):
    """Print the tables."""
    args = parse_args(argv)
    known = known_map(args.resolution)
    preset_model, fit = recovery_table(args, known)
    if not args.skip_maps:
        print()
        map_table(args, preset_model, fit)
    if not args.skip_bag:
        print()
        with tempfile.TemporaryDirectory() as tmp:
            timing_table(args, known, tmp)
    return 0


if __name__ == '__main__':
    sys.exit(main())
