"""
Readings per second of OccupancyMapper.integrate on the paper's setup, beside the floor.

python3 bench/bench_core.py [--seconds 1.0]

Paper setup: 2 cm cells, 15 degree FOV, 5 m range (about 8,500 cells per reading). The floor is
one vectorised add over the same cells (``log_odds[cells] += llr``). Fixed sensor: footprint
reused; moving sensor: footprint rebuilt for every reading.
"""

import argparse
import math
import time

import numpy as np
from occgrid_ism.grid import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.sensor_model import SensorModel


def rate(fn, seconds):
    """Measure calls per second of ``fn`` over about ``seconds``."""
    fn()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(20):
            fn()
        n += 20
    return n / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=1.0)
    args = parser.parse_args()
    spec = GridSpec(0.02, 600, 600, -6.0, -0.5)
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, 5.5, 0.05, 0.05, 5.0)
    pose = (0.0, 0.0, math.pi / 2)
    rng = np.random.default_rng(0)
    zs = rng.uniform(0.5, 5.0, 1024)
    probe = OccupancyMapper(spec)
    cells = probe.footprint(model, pose).cells
    llr = rng.standard_normal(cells.size).astype(np.float32)
    floor_grid = np.zeros(spec.size, np.float32)

    def floor():
        floor_grid[cells] += llr

    floor_rate = rate(floor, args.seconds)
    print(f'cells per reading: {cells.size}')
    print(f'{"configuration":<22} {"fixed r/s":>10} {"x floor":>8} {"moving r/s":>11}')
    print(f'{"floor (one add)":<22} {floor_rate:>10.0f} {1.0:>8.1f}')
    for ism, sectors in (('exact', 1), ('sectoral', 1), ('sectoral', 3), ('sectoral', 8),
                         ('sectoral', 16)):
        mapper = OccupancyMapper(spec, ism=ism, sectors=sectors, cache_size=4)
        k = [0]

        def fixed():
            k[0] += 1
            mapper.integrate(model, pose, zs[k[0] % 1024])

        def moving():
            k[0] += 1
            mapper.integrate(model, (0.0, 0.0, math.pi / 2 + 1e-4 * k[0]), zs[k[0] % 1024])

        fixed_rate = rate(fixed, args.seconds)
        moving_rate = rate(moving, args.seconds)
        name = 'exact' if ism == 'exact' else f'sectoral B={sectors}'
        print(f'{name:<22} {fixed_rate:>10.0f} {floor_rate / fixed_rate:>8.1f} '
              f'{moving_rate:>11.0f}', flush=True)


if __name__ == '__main__':
    main()
