"""
The real logs of bench/realdata.py read more often, and with other ways of fusing a miss.

A Radish log has one laser scan every 0.2-0.5 m of path, so each virtual sensor reads about
twice a metre; a robot's ring reads at 10-50 Hz, 20-100 times a metre at 0.5 m/s. With
``--repeat N`` every scan is read N times by its ring (new noise and, with ``--detection
model``, new detection draws each time; the same pose), so a log gets a robot's reading rate
where it has its scans. ``--fusion`` names how misses are fused (bench/miss_fusion.py), one
table row each. Every other argument goes to bench/realdata.py.

``--hazard`` instead estimates, for the logs' virtual sensors and the robot ring, the density
that the ISM's prior would need to predict the ranges the sensors read (see hazard_density).

python3 bench/prior_study.py [--repeat 1 10] [--fusion fuse drop density:40 ...] REALDATA_ARGS
python3 bench/prior_study.py --hazard
"""

import argparse
import contextlib
import glob
import io
import math
import os
import sys

from miss_fusion import fusion, parse_variant
import numpy as np
from occgrid_ism.datasets.virtual_sensors import VirtualRing
from occgrid_ism.sim.scene import load_scene, scene_file
import realdata


def hazard_density(r_star, fov, r_min, r_max):
    """
    Maximum-likelihood density of the ISM's prior given the nearest-target ranges read.

    The prior scatters obstacle points at ``rho`` per square metre, so the wedge of a FOV
    ``fov`` from ``r_min`` to ``r`` (area ``fov (r^2 - r_min^2) / 2``) holds none with
    probability ``exp(-rho area)``. Given the distance ``r*`` of the nearest target in each
    reading's FOV (``inf`` for none within ``r_max``: censored there), the likelihood is
    largest at ``rho = (readings with a target) / (sum of the areas up to r* or r_max)``.

    Returns
    -------
    tuple
        ``(rho, share of readings with a target in range)``.

    """
    r = np.asarray(r_star, dtype=float)
    r = r[r >= r_min]                                # too close: no range to read
    target = np.isfinite(r) & (r <= r_max)
    area = fov / 2.0 * (np.where(target, r, r_max) ** 2 - r_min ** 2)
    return float(target.sum() / area.sum()), float(target.mean())


def hazard_table(seed=1):
    """Print the hazard densities of the logs' virtual rings and of the robot's sensors."""
    from evaluate import robot_config, RobotRun
    print(realdata.row(['source', 'sensor', 'FOV (deg)', 'range (m)', 'readings',
                        'target in range', 'rho /m2']))
    print(realdata.row(['---'] * 7))
    for path in sorted(glob.glob(os.path.join(realdata.ROOT, 'data', '*.log.gz'))):
        case = realdata.log_case(path, 0.05, 1, 10.0)
        for fov in (15.0, 25.0):
            model = realdata.sensor_model('paper', fov, 4.0)
            ring = VirtualRing(model)
            r = np.concatenate([ring.nearest(s.angles, s.ranges)[0] for s in case.scans])
            rho, share = hazard_density(r, model.fov, model.r_min, model.r_max)
            print(realdata.row([case.name, 'virtual (laser returns)', f'{fov:g}', '4',
                                f'{r.size:,}', f'{share:.2f}', f'{rho:.2f}']), flush=True)
    ring, ring_width, rays = robot_config()
    for name in ('apartment', 'corridor_loop'):
        run = RobotRun(load_scene(scene_file(name + '.yaml')), seed, ring, ring_width, rays)
        groups = {}
        for i, _, _, _, r_star in run.readings:
            groups.setdefault(run.devices[i], (run.models[i], []))[1].append(r_star)
        for kind, (model, r) in groups.items():
            rho, share = hazard_density(r, model.fov, model.r_min, model.r_max)
            print(realdata.row([f'{name} (robot sim)', kind, f'{math.degrees(model.fov):.0f}',
                                f'{model.r_max:g}', f'{len(r):,}', f'{share:.2f}',
                                f'{rho:.2f}']), flush=True)


def repeated(virtual_readings, repeat):
    """Wrap realdata.virtual_readings: each scan's ring read ``repeat`` times, in scan order."""
    def readings(case, model, seed, detection):
        runs, too_close = [], 0
        for k in range(repeat):
            r, t = virtual_readings(case, model, seed * 1000 + k, detection)
            runs.append(r)
            too_close += t
        per_scan = len(runs[0]) // max(len(case.scans), 1)
        if repeat == 1 or per_scan * len(case.scans) != len(runs[0]):
            return [x for run in runs for x in run], too_close
        out = []
        for i in range(len(case.scans)):
            for run in runs:
                out.extend(run[i * per_scan:(i + 1) * per_scan])
        return out, too_close
    return readings


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeat', type=int, nargs='+', default=[1],
                        help='readings of each scan by its ring')
    parser.add_argument('--fusion', nargs='+', default=['fuse'],
                        help='how misses are fused: fuse, drop, density:R, spacing:D, '
                        'bound:B, octomap')
    parser.add_argument('--hazard', action='store_true',
                        help="the prior densities the sensors' ranges imply, and stop")
    args, rest = parser.parse_known_args(argv)
    if args.hazard:
        hazard_table()
        return 0
    for variant in args.fusion:
        try:
            parse_variant(variant)
        except ValueError as exc:
            parser.error(str(exc))
    if any(n < 1 for n in args.repeat):
        parser.error(f'--repeat {args.repeat} must be positive integers')
    header = ['fusion', 'readings a scan'] + realdata.HEADER
    print(realdata.row(header))
    print(realdata.row(['---'] * len(header)))
    virtual_readings, result_row = realdata.virtual_readings, realdata.result_row
    try:
        for repeat in args.repeat:
            realdata.virtual_readings = repeated(virtual_readings, repeat)
            for variant in args.fusion:
                def row(case, resolution, fov, method, prior, q, rate, variant=variant,
                        repeat=repeat):
                    line = result_row(case, resolution, fov, method, prior, q, rate)
                    shown = '-' if method == 'nav2' else variant
                    return f'| {shown} | {repeat} ' + line
                realdata.result_row = row
                out = io.StringIO()
                with fusion(variant), contextlib.redirect_stdout(out):
                    realdata.main(rest)
                for line in out.getvalue().splitlines()[2:]:
                    if not (line.startswith('| - |') and variant != args.fusion[0]):
                        print(line, flush=True)
    finally:
        realdata.virtual_readings, realdata.result_row = virtual_readings, result_row
    return 0


if __name__ == '__main__':
    sys.exit(main())
