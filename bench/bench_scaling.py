"""
Time per reading as cells per reading grow, and as the number of sectors grows.

python3 bench/bench_scaling.py [--seconds 1.0] [--kernels numpy|numba]

Fixed sensor, 15 degree FOV, paper noise model. N grows from about 2,000 to about 130,000 cells
per reading (resolution 4 -> 1 cm, range 5 -> 10 m); the exponent is the slope of log(time)
against log(N), fitted by least squares. Then B = 1..16 at the paper setup (2 cm, 5 m).
"""

import argparse
import math

from bench_core import rate
import numpy as np
from occgrid_ism import kernels
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.sensor_model import SensorModel

SETUPS = ((0.04, 5.0), (0.03, 5.0), (0.02, 5.0), (0.02, 7.0), (0.015, 8.0), (0.01, 8.0),
          (0.01, 10.0))


def _setup(resolution, r_max):
    size = int(math.ceil(2 * (r_max + 0.5) / resolution))
    spec = GridSpec(resolution, size, size, -(r_max + 0.5), -(r_max + 0.5))
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, r_max + 0.5, 0.05, 0.05, r_max)
    return spec, model


def _time_per_reading(spec, model, ism, sectors, seconds):
    mapper = OccupancyMapper(spec, ism=ism, sectors=sectors)
    pose = (0.0, 0.0, math.pi / 2)
    zs = np.random.default_rng(0).uniform(0.5, model.r_max, 1024)
    n = mapper.integrate(model, pose, zs[0])
    per_s = rate(lambda k: mapper.integrate(model, pose, zs[k % 1024]), seconds)
    return n, 1e6 / per_s


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=1.0)
    parser.add_argument('--kernels', choices=('numpy', 'numba'), default='numpy',
                        help='the numpy path (the default) or the compiled kernels')
    args = parser.parse_args()
    if args.kernels == 'numba':
        print(f'numba kernels enabled in {kernels.enable():.2f} s')
    print(f'{"cell":>6} {"range":>6} {"N":>8} {"exact us":>9} {"B=3 us":>8} {"B=3 ns/cell":>11}')
    ns, times = [], {'exact': [], 'sectoral': []}
    for resolution, r_max in SETUPS:
        spec, model = _setup(resolution, r_max)
        row = []
        for ism in ('exact', 'sectoral'):
            n, us = _time_per_reading(spec, model, ism, 3, args.seconds)
            times[ism].append(us)
            row.append(us)
        ns.append(n)
        print(f'{resolution * 100:>4.1f}cm {r_max:>5.1f}m {n:>8d} {row[0]:>9.1f} {row[1]:>8.1f} '
              f'{1e3 * row[1] / n:>11.1f}', flush=True)
    ns = np.asarray(ns, float)
    big = ns >= 16_000
    for ism, label in (('exact', 'exact'), ('sectoral', 'sectoral B=3')):
        t = np.asarray(times[ism])
        slope = np.polyfit(np.log(ns), np.log(t), 1)[0]
        slope_big = np.polyfit(np.log(ns[big]), np.log(t[big]), 1)[0]
        per_cell, fixed = np.polyfit(ns, t, 1)
        print(f'{label}: exponent {slope:.3f} over all N, {slope_big:.3f} for N >= 16,000; '
              f'time = {fixed:.1f} us + {1e3 * per_cell:.2f} ns x N')
    spec, model = _setup(0.02, 5.0)
    print(f'\n{"B":>3} {"us/reading":>11} {"x B=1":>6}')
    base = None
    for sectors in (1, 2, 3, 4, 6, 8, 12, 16):
        n, us = _time_per_reading(spec, model, 'sectoral', sectors, args.seconds)
        base = base or us
        print(f'{sectors:>3} {us:>11.1f} {us / base:>6.2f}', flush=True)


if __name__ == '__main__':
    main()
