"""
Map quality of each ISM and the nav2 baseline on simulated sweeps (writes EVALUATION numbers).

python3 bench/evaluate.py [--seeds 3] [--priors P ...] [--ring-widths W ...] [--methods M ...]
"""

import argparse
import math
import os
import time

import numpy as np
from occgrid_ism.evaluation import map_quality, Nav2RangeBaseline, target_errors
from occgrid_ism.grid import GridSpec, KNOWN_LOG_ODDS
from occgrid_ism.mapping import DEFAULT_PRIOR, OccupancyMapper
from occgrid_ism.scene import load_scene, Scene
from occgrid_ism.sensors import preset
from occgrid_ism.simulator import sample_reading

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


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--priors', type=float, nargs='+', default=[DEFAULT_PRIOR])
    parser.add_argument('--ring-widths', type=float, nargs='+', default=[0.02])
    parser.add_argument('--methods', nargs='+', default=['exact', 'B1', 'B3', 'B8', 'nav2'])
    args = parser.parse_args()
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
