"""
Moving sensors, numpy against numba kernels, in alternating rounds.

python3 bench/bench_moving.py [--range 5] [--kind turning|straight] [--rounds 4]

The goals are ratios: moving sectoral B = 3 against the floor (one add over the same
number of cells), moving exact against moving sectoral. On a shared machine a single timing can
be off by half, so every configuration (numpy or numba kernels, sectoral or exact) is timed in
``--rounds`` rounds that alternate with the others and with the floor, each for 0.4 s, and its
best round is reported. Each mapper keeps its trajectory from round to round.
"""

import argparse
import math
import time

from bench_core import rate, trajectory, WARM_UP
import numpy as np
from occgrid_ism import kernels
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.sensor_model import SensorModel


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--range', type=float, default=5.0, help='sensor range, metres')
    parser.add_argument('--kind', choices=('turning', 'straight'), default='turning')
    parser.add_argument('--rounds', type=int, default=4)
    args = parser.parse_args()
    r_max = args.range
    size = int(2 * (r_max + 3) / 0.02)
    spec = GridSpec(0.02, size, size, -(r_max + 3), -(r_max + 3))
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, r_max + 0.5, 0.05, 0.05, r_max)
    rng = np.random.default_rng(0)
    zs = rng.uniform(0.5, r_max, 1024)
    yaw_noise = np.radians(0.05) * rng.standard_normal(4096)
    cells = OccupancyMapper(spec).cells_in_view(model, (0.0, -r_max - 0.5, math.pi / 2))
    llr = rng.standard_normal(cells.size).astype(np.float32)
    grid = np.zeros(spec.size, np.float32)

    def floor(k):
        grid[cells] += llr

    paths = ['numpy'] + (['numba'] if kernels.available() else [])
    configs = [(path, ism) for path in paths for ism in ('sectoral', 'exact')]
    mappers, best, floor_rate = {}, {}, 0.0
    for _ in range(args.rounds):
        floor_rate = max(floor_rate, rate(floor, 0.4))
        for path, ism in configs:
            kernels.enable() if path == 'numba' else kernels.disable()
            if (path, ism) not in mappers:
                mapper = OccupancyMapper(spec, ism=ism, sectors=3)
                for k in range(WARM_UP):
                    mapper.integrate(model, trajectory(args.kind, k, yaw_noise),
                                     zs[k % zs.size])
                mappers[path, ism] = [mapper, WARM_UP]
            mapper, k = mappers[path, ism]
            n, start = 0, time.perf_counter()
            while time.perf_counter() - start < 0.4:
                for _ in range(10):
                    mapper.integrate(model, trajectory(args.kind, k + n, yaw_noise),
                                     zs[(k + n) % zs.size])
                    n += 1
            per_s = n / (time.perf_counter() - start)
            mappers[path, ism][1] += n
            best[path, ism] = max(best.get((path, ism), 0.0), per_s)
    kernels.disable()
    print(f'{r_max:g} m, {args.kind}: {cells.size} cells a reading, floor {floor_rate:.0f}/s '
          f'(best of {args.rounds} rounds each)')
    for path, ism in configs:
        per_s = best[path, ism]
        line = (f'  {path:<5} {ism:<8} {per_s:>7.0f}/s {1e6 / per_s:>6.0f} us '
                f'{floor_rate / per_s:>5.1f}x floor')
        if ism == 'exact':
            line += f'   exact / sectoral {best[path, "sectoral"] / per_s:.2f}'
        print(line, flush=True)


if __name__ == '__main__':
    main()
