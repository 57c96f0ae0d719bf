"""
Readings per second of OccupancyMapper.integrate on the paper's setup, beside the floor.

python3 bench/bench_core.py [--seconds 1.0]

Paper setup: 2 cm cells, 15 degree FOV, 5 m range (about 8,200 cells per reading). The floor is
one vectorised add over the same cells (``log_odds[cells] += llr``). Columns:

- fixed: one sensor pose, footprint and prepared ISM reused;
- straight: a robot driving straight at 0.5 m/s, readings at 100 Hz (5 mm apart), yaw with
  0.05 degree of estimation noise: footprints come from the pose lattice (timed after 4 s of
  the trajectory, which built the footprint discs; their build time is printed apart);
- turning: the same robot on a 1 m circle (0.5 m/s, 0.5 rad/s): a new yaw every reading;
- rebuilt: every reading's footprint computed exactly for its pose (pose quanta 0).
"""

import argparse
import math
import time

import numpy as np
from occgrid_ism.footprint import FootprintDisc
from occgrid_ism.grid import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.sensor_model import SensorModel

RATE_HZ = 100.0
SPEED = 0.5
#: Readings before a moving sensor is timed: 4 s of the trajectory.
WARM_UP = 400


def rate(fn, seconds, warm_up=1):
    """Measure calls per second of ``fn`` over about ``seconds``, after ``warm_up`` calls."""
    for k in range(warm_up):
        fn(k)
    n, start = warm_up, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(20):
            fn(n)
            n += 1
    return (n - warm_up) / (time.perf_counter() - start)


def trajectory(kind, k, rng_yaw):
    """Pose of reading ``k`` of a robot moving at 0.5 m/s, readings at 100 Hz."""
    t = k / RATE_HZ
    if kind == 'straight':
        s = (SPEED * t) % 8.0 - 4.0
        return (s, 0.0, 0.3 + rng_yaw[k % rng_yaw.size])
    omega = 0.5
    angle = omega * t
    radius = SPEED / omega
    return (radius * math.cos(angle), radius * math.sin(angle), angle + math.pi / 2)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=1.0)
    args = parser.parse_args()
    spec = GridSpec(0.02, 800, 800, -8.0, -8.0)
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, 5.5, 0.05, 0.05, 5.0)
    pose = (0.0, -5.0, math.pi / 2)
    rng = np.random.default_rng(0)
    zs = rng.uniform(0.5, 5.0, 1024)
    yaw_noise = np.radians(0.05) * rng.standard_normal(4096)
    probe = OccupancyMapper(spec)
    cells = probe.cells_in_view(model, pose)
    llr = rng.standard_normal(cells.size).astype(np.float32)
    floor_grid = np.zeros(spec.size, np.float32)

    def floor(k):
        floor_grid[cells] += llr

    floor_rate = rate(floor, args.seconds)
    print(f'cells per reading: {cells.size}')
    print(f'{"configuration":<16} {"fixed r/s":>10} {"x floor":>8} {"straight":>9} '
          f'{"turning":>8} {"rebuilt":>8}')
    print(f'{"floor (one add)":<16} {floor_rate:>10.0f} {1.0:>8.1f}')
    for ism, sectors in (('exact', 1), ('sectoral', 1), ('sectoral', 3), ('sectoral', 8),
                         ('sectoral', 16)):
        rates = []
        for kind in ('fixed', 'straight', 'turning', 'rebuilt'):
            mapper = OccupancyMapper(spec, ism=ism, sectors=sectors,
                                     position_quantum=0.0 if kind == 'rebuilt' else 0.5)
            where = ((lambda k: pose) if kind == 'fixed' else
                     (lambda k, kind=kind: trajectory(
                         'straight' if kind == 'straight' else 'turning', k, yaw_noise)))

            def fuse(k, mapper=mapper, where=where):
                mapper.integrate(model, where(k), zs[k % 1024])

            # A moving sensor's first readings build its footprint discs (one per lattice
            # point of the sensor's cell, timed apart below): the warm-up covers them.
            rates.append(rate(fuse, args.seconds / (1 if kind == 'fixed' else 2),
                              warm_up=1 if kind == 'fixed' else WARM_UP))
        name = 'exact' if ism == 'exact' else f'sectoral B={sectors}'
        print(f'{name:<16} {rates[0]:>10.0f} {floor_rate / rates[0]:>8.1f} {rates[1]:>9.0f} '
              f'{rates[2]:>8.0f} {rates[3]:>8.0f}', flush=True)
    start = time.perf_counter()
    disc = FootprintDisc(spec.resolution, (0.5, 0.5), model.r_min, model.r_max)
    print(f'\none footprint disc ({len(disc)} cells, {model.r_max:g} m): built in '
          f'{time.perf_counter() - start:.2f} s; a moving sensor needs up to 4 '
          '(position_quantum 0.5)')


if __name__ == '__main__':
    main()
