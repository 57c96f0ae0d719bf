"""
Map quality of each ISM and the nav2 baseline against scene ground truth (EVALUATION.md).

Sweeps (the paper's demo, a room, clutter; one sensor turning on the spot):

python3 bench/evaluate.py [--seeds 3] [--priors P ...] [--ring-widths W ...] [--methods M ...]

Moving robots (the apartment and the corridor loop with the 12-sensor ring of
config/robot_simulator.yaml, on the 5 cm cells of config/robot.yaml):

python3 bench/evaluate.py --robot [--seeds 3] [--scenes apartment corridor_loop]
                          [--methods exact B1 B3 B8 nav2] [--densities RHO ...]
                          [--detection model always] [--fusion fuse drop density:R ...]

Each seed's readings are simulated once (occgrid_ism.sim.robot, ``rays`` of the ring's config) and
fused by every method, density and fusion variant (bench/miss_fusion.py).
"""

import argparse
import math
import os
import sys
import time

from miss_fusion import fusion, parse_variant
import numpy as np
from occgrid_ism.evaluation.metrics import (map_quality, Nav2RangeBaseline, navigation_metrics,
                                            near_cells, robot_map_summary, target_errors)
from occgrid_ism.grid.cells import GridSpec, KNOWN_LOG_ODDS
from occgrid_ism.mapping import DEFAULT_PRIOR, OccupancyMapper
from occgrid_ism.model.presets import preset
from occgrid_ism.model.prior import DEFAULT_PRIOR_DENSITY, prior_for_resolution
from occgrid_ism.sim.robot import BasePose, PathFollower, ring_from_description, Robot
from occgrid_ism.sim.scene import load_scene, Scene, scene_file
from occgrid_ism.sim.simulator import sample_reading
from realdata import saved_thresholds
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

ROOM = {'name': 'room', 'bounds': [-5, 0, 5, 10], 'targets': [
    {'type': 'polyline', 'points': [[-3, 1], [-3, 8], [3, 8], [3, 1]]},
    {'type': 'box', 'center': [1.0, 5.0], 'size': [0.6, 0.6], 'yaw': 0.3},
    {'type': 'circle', 'center': [-1.2, 3.5], 'radius': 0.25}]}


def clutter(seed):
    """Make a scene of seeded random boxes and circles in front of the sensor."""
    rng = np.random.default_rng(seed)
    targets = []
    for _ in range(6):
        r, b = rng.uniform(2.0, 8.0), math.pi / 2 + rng.uniform(-0.5, 0.5)
        c = [r * math.cos(b), r * math.sin(b)]
        if rng.random() < 0.5:
            targets.append({'type': 'circle', 'center': c, 'radius': float(rng.uniform(0.1, 0.4))})
        else:
            targets.append({'type': 'box', 'center': c, 'size': list(rng.uniform(0.2, 0.8, 2)),
                            'yaw': float(rng.uniform(0, math.pi))})
    return {'name': f'clutter-{seed}', 'bounds': [-5, 0, 5, 10], 'targets': targets}


def sweep_poses(scene_name):
    """Return the paper's sweep for the demo; a wider one (-40..+40 deg, 2 deg) elsewhere."""
    if scene_name == 'paper_two_targets':
        yaws = [math.pi / 2 - math.radians(k) for k in range(16)] * 4
    else:
        yaws = [math.pi / 2 + math.radians(a) for a in range(-40, 41, 2)] * 2
    return [(0.0, 0.05, y) for y in yaws]


def run(scene, method, prior, ring_width, seed, spec):
    model = preset('paper').model(math.radians(15), 0.05, 10.0)
    rng = np.random.default_rng(seed)
    readings = [(pose, sample_reading(scene, model, pose, rng, 0.02)[0])
                for pose in sweep_poses(scene.name)]
    if method == 'nav2':
        mapper = OccupancyMapper(spec, prior=prior, ring_width=ring_width)
        baseline = Nav2RangeBaseline(spec)
        mapper.prepare(model, readings[0][0])      # build the footprint disc untimed
        start = time.perf_counter()
        for pose, z in readings:
            baseline.integrate(mapper.footprint(model, pose), model.fov, z)
        elapsed = time.perf_counter() - start
        p, observed = baseline.probability().reshape(-1), baseline.observed
        log_odds = baseline.log_odds
    else:
        ism, sectors = ('exact', 1) if method == 'exact' else ('sectoral', int(method[1:]))
        mapper = OccupancyMapper(spec, ism=ism, sectors=sectors, prior=prior,
                                 ring_width=ring_width)
        mapper.prepare(model, readings[0][0])      # build the footprint disc untimed
        start = time.perf_counter()
        for pose, z in readings:
            mapper.integrate(model, pose, z)
        elapsed = time.perf_counter() - start
        p, observed = mapper.grid.probability().reshape(-1), mapper.grid.observed
        log_odds = mapper.grid.log_odds
    q = map_quality(p, observed, scene.occupancy(spec).reshape(-1))
    q['target_err'] = float(np.median(target_errors(p.reshape(spec.height, spec.width),
                                                    spec, scene)))
    q['ms_per_reading'] = 1e3 * elapsed / len(readings)
    # The map's own rule for "learnt something" (LogOddsGrid.known), applied to both methods.
    known = np.abs(log_odds[observed]) >= KNOWN_LOG_ODDS
    q['known'] = float(known.mean()) if known.size else 0.0
    return q


ROBOT_SCENES = ('apartment', 'corridor_loop')
ROBOT_METHODS = ('exact', 'B1', 'B3', 'B8', 'nav2')


def robot_config():
    """Return the ring descriptions, ``ring_width`` and ``rays`` of config/robot_simulator.yaml."""
    with open(os.path.join(ROOT, 'config', 'robot_simulator.yaml')) as f:
        params = yaml.safe_load(f)['/**/robot_simulator']['ros__parameters']
    sensors = params['sensors']
    ring = [dict(sensors[name], name=name) for name in sensors['names']]
    return ring, float(params['ring_width']), int(params['rays'])


def robot_resolution():
    """Return the cell size of config/robot.yaml (the robot demo's mapper)."""
    with open(os.path.join(ROOT, 'config', 'robot.yaml')) as f:
        return float(yaml.safe_load(f)['/**/ism_mapper']['ros__parameters']['resolution'])


def scene_grid(scene, resolution):
    """Return the grid over the scene's bounds, as scripts/bringup.sh sizes the robot's map."""
    x0, y0, x1, y1 = scene.bounds
    return GridSpec(resolution, math.ceil((x1 - x0) / resolution),
                    math.ceil((y1 - y0) / resolution), x0, y0)


class RobotRun:
    """One seed of a robot driving its scene's path: the base's path and every reading."""

    def __init__(self, scene, seed, ring_description, ring_width, rays):
        ring = ring_from_description(ring_description)
        robot = Robot(scene, PathFollower.from_path(scene.robot), ring,
                      np.random.default_rng(seed), ring_width=ring_width, rays=rays)
        self.models = [s.model for s in ring]
        self.devices = [s.device.name for s in ring]
        index = {s.name: i for i, s in enumerate(ring)}
        self.path, self.readings = [], []
        for event in robot.events():
            if isinstance(event, BasePose):
                self.path.append(event.pose)
            else:
                self.readings.append((index[event.sensor], event.pose, event.z, event.detected,
                                      event.r_star))
        self.seed = seed

    def fused(self, detection):
        """
        Return ``[(model, pose, z, reach)]``: as simulated (``model``), or every target detected.

        With ``detection='always'`` a missed detection of a target in range becomes the
        detection the sensor would have made, ``N(r*, sigma(r*))`` within the sensor's range;
        misses with nothing in range stay ``+Inf``. ``reach`` is how far the sensor could see:
        ``r* + 2 sigma(r*)`` from the nearest target in its FOV, ``r_max`` with none.
        """
        rng = np.random.default_rng([self.seed, 1])
        out = []
        for i, pose, z, detected, r_star in self.readings:
            model = self.models[i]
            if math.isfinite(r_star):
                reach = r_star + 2.0 * float(model.sigma(r_star))
                if detection == 'always' and not detected:
                    z = r_star + float(model.sigma(r_star)) * rng.standard_normal()
                    z = min(max(z, model.r_min), model.r_max)
            else:
                reach = model.r_max
            out.append((model, pose, z, reach))
        return out


def footprint_pass(spec, readings, with_nav2):
    """
    One pass over every reading's footprint: seen cells, nav2's map, and the floor.

    A reading saw the cells of its footprint no farther than its ``reach``, the nearest target
    in its FOV (whether detected or missed) plus two sigma: what lies behind it was in no
    sensor's sight, for any method. The floor is
    bench/bench_core.py's: one add of a float32 vector into a float32 grid at the footprint's
    cells, timed alone, over the same footprints.
    """
    mapper = OccupancyMapper(spec)                   # footprints only, as the ISMs place them
    seen = np.zeros(spec.size, dtype=bool)
    floor_grid = np.zeros(spec.size, np.float32)
    vector = np.random.default_rng(0).standard_normal(1 << 16).astype(np.float32)
    nav2 = Nav2RangeBaseline(spec) if with_nav2 else None
    floor_time = nav2_time = 0.0
    cells = 0
    for model, pose, z, reach in readings:
        fp = mapper.footprint(model, pose)
        n = fp.cells.size
        if n > vector.size:
            vector = np.resize(vector, n)
        llr = vector[:n]
        start = time.perf_counter()
        floor_grid[fp.cells] += llr
        floor_time += time.perf_counter() - start
        cells += n
        seen[fp.cells[fp.ring_range[fp.ring] <= reach]] = True
        if nav2 is not None:
            start = time.perf_counter()
            nav2.integrate(fp, model.fov, z)
            nav2_time += time.perf_counter() - start
    shape = (spec.height, spec.width)
    result = {'seen': seen.reshape(shape), 'floor_rate': len(readings) / floor_time,
              'cells_per_reading': cells / max(len(readings), 1)}
    if nav2 is not None:
        known = nav2.observed & (np.abs(nav2.log_odds) >= KNOWN_LOG_ODDS)
        result['nav2'] = (nav2.probability(), known.reshape(shape),
                          len(readings) / max(nav2_time, 1e-12))
    return result


def fuse_ism(spec, readings, method, prior):
    """Fuse with one ISM; return ``(probability, known, readings/s)``, discs built untimed."""
    ism, sectors = ('exact', 1) if method == 'exact' else ('sectoral', int(method[1:]))
    mapper = OccupancyMapper(spec, ism=ism, sectors=sectors, prior=prior)
    for model in {id(r[0]): r[0] for r in readings}.values():
        mapper.prepare_discs(model)
    start = time.perf_counter()
    for model, pose, z, _ in readings:
        mapper.integrate(model, pose, z)
    elapsed = time.perf_counter() - start
    shape = (spec.height, spec.width)
    return mapper.probability(), mapper.grid.known().reshape(shape), len(readings) / elapsed


def robot_scores(spec, truth, probability, known, seen, path, thresholds):
    """
    Every number of one robot map.

    The navigation metrics and AUC, Brier score the cells some sensor saw (footprint_pass):
    truly free ones, and the faces of obstacles, truly occupied cells with a seen truly free
    cell among their 8 neighbours (what a laser's truth holds; the inside of a wall or a bed
    is not scored).
    ``walls found``, ``path free`` and ``unsafe free (bring-up)`` are the bring-up's summary
    (robot_map_summary), on the cells the map knows, insides included.
    """
    faces = truth & near_cells(seen & ~truth)
    q = navigation_metrics(probability, known, faces, ~truth, seen, *thresholds)
    summary = robot_map_summary(probability, known, truth, spec, path, *thresholds)
    quality = map_quality(probability, seen & (faces | ~truth), truth)
    return {'free_recall': q['free_recall'], 'false_occupied': q['false_occupied'],
            'occupied_hit': q['occupied_hit'], 'unsafe_free': q['unsafe_free'],
            'unsafe_known': summary['unsafe_free'],
            'walls_found': summary['walls_found'], 'path_free': summary['path_free'],
            'auc': quality['auc'], 'brier': quality['brier']}


ROBOT_HEADER = ['scene', 'detection', 'fusion', 'method', 'rho /m2', 'prior', 'free recall',
                'false occ', 'occ hit', 'unsafe free', 'unsafe free (bring-up)',
                'walls found', 'path free', 'AUC', 'Brier',
                'readings/s', 'floor r/s']


def robot_row(key, scores):
    """Return the table row of one configuration, averaged over its seeds."""
    scene, detection, variant, method, density = key
    m = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
    prior = ['-', '-'] if density is None else [
        f'{density:.3g}', f'{prior_for_resolution(m["resolution"], density):.3g}']
    cells = [scene, detection, '-' if method == 'nav2' else variant, method] + prior + [
        f'{m["free_recall"]:.3f}', f'{m["false_occupied"]:.4f}', f'{m["occupied_hit"]:.3f}',
        f'{m["unsafe_free"]:.4f}', f'{m["unsafe_known"]:.4f}',
        f'{m["walls_found"]:.3f}', f'{m["path_free"]:.3f}', f'{m["auc"]:.3f}',
        f'{m["brier"]:.3f}', f'{m["rate"]:,.0f}', f'{m["floor_rate"]:,.0f}']
    return '| ' + ' | '.join(cells) + ' |'


def robot_table(args):
    """Print the moving-robot table (rows averaged over the seeds)."""
    ring, ring_width, rays = robot_config()
    resolution = args.resolution or robot_resolution()
    thresholds = saved_thresholds()
    densities = args.densities or [DEFAULT_PRIOR_DENSITY]
    print(f'robot: {len(ring)} sensors, ring_width {ring_width}, rays {rays}, {resolution} m '
          f'cells; saved map thresholds occupied > {thresholds[0]}, free < {thresholds[1]}',
          file=sys.stderr)
    print('| ' + ' | '.join(ROBOT_HEADER) + ' |')
    print('|' + '---|' * len(ROBOT_HEADER))
    total = time.perf_counter()
    for name in args.scenes:
        scene = load_scene(scene_file(name + '.yaml'))
        spec = scene_grid(scene, resolution)
        truth = scene.occupancy(spec)
        rows = {}
        for seed in range(1, args.seeds + 1):
            start = time.perf_counter()
            run = RobotRun(scene, seed, ring, ring_width, rays)
            print(f'{name} seed {seed}: {len(run.readings)} readings, '
                  f'{sum(not math.isfinite(r[2]) for r in run.readings)} misses (+Inf), '
                  f'simulated in {time.perf_counter() - start:.1f} s', file=sys.stderr)
            for detection in args.detection:
                readings = run.fused(detection)
                fp = footprint_pass(spec, readings, 'nav2' in args.methods)
                print(f'  {detection}: {fp["cells_per_reading"]:.0f} cells a reading, floor '
                      f'{fp["floor_rate"]:,.0f} readings/s', file=sys.stderr)
                common = {'floor_rate': fp['floor_rate'], 'resolution': resolution}
                for method in args.methods:
                    if method == 'nav2':
                        p, known, rate = fp['nav2']
                        s = robot_scores(spec, truth, p, known, fp['seen'], run.path,
                                         thresholds)
                        rows.setdefault((name, detection, '-', method, None), []).append(
                            dict(s, rate=rate, **common))
                        continue
                    for variant in args.fusion:
                        for density in densities:
                            with fusion(variant):
                                p, known, rate = fuse_ism(
                                    spec, readings, method,
                                    prior_for_resolution(resolution, density))
                            s = robot_scores(spec, truth, p, known, fp['seen'], run.path,
                                             thresholds)
                            rows.setdefault((name, detection, variant, method, density),
                                            []).append(dict(s, rate=rate, **common))
        for key, scores in rows.items():
            print(robot_row(key, scores), flush=True)
    print(f'total {time.perf_counter() - total:.0f} s', file=sys.stderr)


def parse_args(argv=None):
    """Return the parsed command line."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--priors', type=float, nargs='+', default=[DEFAULT_PRIOR],
                        help='sweeps: ISM priors per 2 cm cell')
    parser.add_argument('--ring-widths', type=float, nargs='+', default=[0.02])
    parser.add_argument('--methods', nargs='+', default=list(ROBOT_METHODS))
    parser.add_argument('--robot', action='store_true', help='the moving-robot table')
    parser.add_argument('--scenes', nargs='+', default=list(ROBOT_SCENES),
                        help='robot: scenes of config/scenes/ with a robot section')
    parser.add_argument('--densities', type=float, nargs='+', default=None,
                        help='robot: ISM priors as densities per square metre (default '
                        "occgrid_ism.model.prior's)")
    parser.add_argument('--detection', nargs='+', default=['model'],
                        choices=('model', 'always'),
                        help="robot: misses drawn from the SM's PD (as simulated), or every "
                        'target in range detected')
    parser.add_argument('--fusion', nargs='+', default=['fuse'],
                        help='robot: how misses are fused (bench/miss_fusion.py): fuse, drop, '
                        'density:R, bound:B, octomap')
    parser.add_argument('--resolution', type=float, default=None,
                        help="robot: cell size (default config/robot.yaml's)")
    args = parser.parse_args(argv)
    for method in args.methods:
        if method not in ('exact', 'nav2') and not (method[:1] == 'B' and method[1:].isdigit()):
            parser.error(f'method {method!r} is not exact, nav2 or B<sectors>')
    for variant in args.fusion:
        try:
            parse_variant(variant)
        except ValueError as exc:
            parser.error(str(exc))
    if args.seeds < 1:
        parser.error(f'--seeds {args.seeds} must be at least 1')
    return args


def main(argv=None):
    args = parse_args(argv)
    if args.robot:
        robot_table(args)
        return
    spec = GridSpec(0.02, 500, 500, -5.0, 0.0)
    scenes = [load_scene(os.path.join(ROOT, 'config/scenes/paper_two_targets.yaml')),
              Scene(ROOM, 'room')] + [Scene(clutter(s), f'clutter-{s}') for s in range(2)]
    print('| scene | method | prior | ring | AUC | Brier | free recall | false occ | '
          'target err (m, median) | known | ms/reading |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for scene in scenes:
        for prior in args.priors:
            for ring in args.ring_widths:
                for method in args.methods:
                    qs = [run(scene, method, prior, ring, seed, spec)
                          for seed in range(args.seeds)]
                    m = {k: float(np.mean([q[k] for q in qs])) for k in qs[0]}
                    print(f'| {scene.name} | {method} | {prior} | {ring} | {m["auc"]:.3f} | '
                          f'{m["brier"]:.3f} | {m["free_recall"]:.3f} | '
                          f'{m["false_occupied"]:.4f} | {m["target_err"]:.3f} | '
                          f'{m["known"]:.2f} | {m["ms_per_reading"]:.2f} |', flush=True)


if __name__ == '__main__':
    main()
