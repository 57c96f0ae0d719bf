"""
Readings per second of OccupancyMapper.integrate on the paper's setup, beside the floor.

python3 bench/bench_core.py [--seconds 1.0] [--kernels numpy,numba]
python3 bench/bench_core.py --profile sectoral|exact [--kernels numba] [--range 10]

Paper setup: 2 cm cells, 15 degree FOV, 5 m range (about 8,200 cells per reading). The floor is
one vectorised add over the same cells (``log_odds[cells] += llr``). Columns:

- fixed: one sensor pose, footprint and prepared ISM reused;
- straight: a robot driving straight at 0.5 m/s, readings at 100 Hz (5 mm apart), yaw with
  0.05 degree of estimation noise: footprints come from the pose lattice (timed after 4 s of
  the trajectory, which built the footprint discs; their build time is printed apart);
- turning: the same robot on a 1 m circle (0.5 m/s, 0.5 rad/s): a new yaw every reading;
- rebuilt: every reading's footprint computed exactly for its pose (pose quanta 0).

Each kernel set (``numpy``, the default, and ``numba`` where installed: occgrid_ism.kernels)
gets its own table, the floor measured in the same run.
A 10 m line times the moving B = 3 and exact readings at 10 m range (32,700 cells), beside its
own floor. The last lines give the footprint discs' memory and build times.
"""

import argparse
import cProfile
import math
import pstats
import time

import numpy as np
from occgrid_ism import kernels
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.ism.disc import FootprintDisc
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.sensor_model import SensorModel

RATE_HZ = 100.0
SPEED = 0.5
#: Readings before a moving sensor is timed: 4 s of the trajectory.
WARM_UP = 400
#: Bytes a disc cell takes in a layout of float64 extents and bearings twice and int64 offsets,
#: the baseline the disc's compact tables are compared with.
BYTES_A_CELL_WIDE = 56


def rate(fn, seconds, warm_up=1, windows=1):
    """
    Measure calls per second of ``fn`` over about ``seconds``, after ``warm_up`` calls.

    With ``windows`` > 1 the time is split into as many windows and the best is returned:
    on a shared machine a burst of other work then spoils one window, not the figure.
    """
    for k in range(warm_up):
        fn(k)
    n, best = warm_up, 0.0
    for _ in range(windows):
        first, start = n, time.perf_counter()
        while time.perf_counter() - start < seconds / windows:
            for _ in range(20):
                fn(n)
                n += 1
        best = max(best, (n - first) / (time.perf_counter() - start))
    return best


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


def _floor(spec, model, pose, seconds, rng):
    cells = OccupancyMapper(spec).cells_in_view(model, pose)
    llr = rng.standard_normal(cells.size).astype(np.float32)
    grid = np.zeros(spec.size, np.float32)

    def floor(k):
        grid[cells] += llr

    return rate(floor, seconds, windows=3), cells.size


def _moving_rate(spec, model, ism, sectors, kind, seconds, zs, yaw_noise, quantum=0.5):
    mapper = OccupancyMapper(spec, ism=ism, sectors=sectors, position_quantum=quantum)

    def fuse(k):
        mapper.integrate(model, trajectory(kind, k, yaw_noise), zs[k % zs.size])

    return rate(fuse, seconds, warm_up=WARM_UP, windows=3)


def _table(spec, model, pose, args, zs, yaw_noise, rng, label):
    # The floor is measured again before every row and the best is kept: on a shared machine a
    # single measurement of it can be off by half.
    floors, rows = [], []
    configs = [('exact', 1), ('sectoral', 1), ('sectoral', 3), ('sectoral', 8), ('sectoral', 16)]
    for ism, sectors in configs:
        floor_rate, n = _floor(spec, model, pose, args.seconds / 2, rng)
        floors.append(floor_rate)
        mapper = OccupancyMapper(spec, ism=ism, sectors=sectors)
        fixed = rate(lambda k: mapper.integrate(model, pose, zs[k % zs.size]), args.seconds,
                     windows=3)
        straight, turning = (_moving_rate(spec, model, ism, sectors, kind, args.seconds, zs,
                                          yaw_noise) for kind in ('straight', 'turning'))
        rebuilt = _moving_rate(spec, model, ism, sectors, 'turning', args.seconds / 2, zs,
                               yaw_noise, quantum=0.0)
        rows.append((ism, sectors, fixed, straight, turning, rebuilt))
    floor_rate = max(floors)
    print(f'\n{label}; cells per reading: {n}; floor: best of {len(floors)} (worst '
          f'{min(floors):.0f}/s)')
    print(f'{"configuration":<16} {"fixed r/s":>10} {"x floor":>8} {"straight":>9} '
          f'{"x floor":>8} {"turning":>8} {"x floor":>8} {"rebuilt":>8}')
    print(f'{"floor (one add)":<16} {floor_rate:>10.0f} {1.0:>8.1f}')
    by_name = {}
    for ism, sectors, fixed, straight, turning, rebuilt in rows:
        name = 'exact' if ism == 'exact' else f'sectoral B={sectors}'
        by_name[name] = (straight, turning)
        print(f'{name:<16} {fixed:>10.0f} {floor_rate / fixed:>8.1f} {straight:>9.0f} '
              f'{floor_rate / straight:>8.1f} {turning:>8.0f} {floor_rate / turning:>8.1f} '
              f'{rebuilt:>8.0f}')
    exact, sectoral = by_name['exact'], by_name['sectoral B=3']
    print(f'moving exact / sectoral B=3: straight {sectoral[0] / exact[0]:.2f}, '
          f'turning {sectoral[1] / exact[1]:.2f}', flush=True)


def _ten_metres(args, rng, yaw_noise):
    spec = GridSpec(0.02, 1300, 1300, -13.0, -13.0)
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, 10.5, 0.05, 0.05, 10.0)
    zs = rng.uniform(0.5, 10.0, 1024)
    floor_rate, n = max(_floor(spec, model, (0.0, -10.5, math.pi / 2), args.seconds / 2, rng)
                        for _ in range(3))
    line = []
    for ism, sectors in (('sectoral', 3), ('exact', 1)):
        r = _moving_rate(spec, model, ism, sectors, 'turning', args.seconds / 2, zs, yaw_noise)
        line.append(f'{ism}{"" if ism == "exact" else f" B={sectors}"}'
                    f' {r:.0f}/s ({1e6 / r:.0f} us, {floor_rate / r:.1f}x)')
    print(f'10 m, turning, {n} cells, floor {floor_rate:.0f}/s: ' + '; '.join(line), flush=True)


def _discs():
    for r_max in (5.0, 10.0):
        start = time.perf_counter()
        disc = FootprintDisc(0.02, (0.5, 0.5), 0.05, r_max)
        built = time.perf_counter() - start
        disc.flat_cells(np.arange(1), 800)
        wide = BYTES_A_CELL_WIDE * len(disc)
        print(f'footprint disc {r_max:g} m at 2 cm ({len(disc)} cells): {disc.nbytes() / 1e6:.1f} '
              f'MB ({disc.nbytes() / len(disc):.1f} B a cell; {wide / 1e6:.1f} MB in wide '
              f'tables), built in {built:.2f} s; a moving sensor needs 4 (position_quantum 0.5)')


def _profile(args, rng, yaw_noise):
    r_max = args.range
    size = int(2 * (r_max + 3) / 0.02)
    spec = GridSpec(0.02, size, size, -(r_max + 3), -(r_max + 3))
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, r_max + 0.5, 0.05, 0.05, r_max)
    zs = rng.uniform(0.5, r_max, 1024)
    mapper = OccupancyMapper(spec, ism=args.profile, sectors=3)
    for k in range(WARM_UP):
        mapper.integrate(model, trajectory('turning', k, yaw_noise), zs[k % 1024])
    profile = cProfile.Profile()
    profile.enable()
    for k in range(WARM_UP, WARM_UP + 2000):
        mapper.integrate(model, trajectory('turning', k, yaw_noise), zs[k % 1024])
    profile.disable()
    pstats.Stats(profile).sort_stats('tottime').print_stats(16)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=1.0)
    parser.add_argument('--kernels', default='numpy,numba' if kernels.available() else 'numpy')
    parser.add_argument('--profile', choices=('sectoral', 'exact'),
                        help='profile 2,000 turning readings instead (B = 3)')
    parser.add_argument('--range', type=float, default=5.0, help='sensor range for --profile')
    args = parser.parse_args()
    spec = GridSpec(0.02, 800, 800, -8.0, -8.0)
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, 5.5, 0.05, 0.05, 5.0)
    pose = (0.0, -5.0, math.pi / 2)
    rng = np.random.default_rng(0)
    zs = rng.uniform(0.5, 5.0, 1024)
    yaw_noise = np.radians(0.05) * rng.standard_normal(4096)
    for name in args.kernels.split(','):
        if name == 'numba':
            print(f'numba kernels enabled in {kernels.enable():.2f} s (compiled or cached)')
        else:
            kernels.disable()
        if args.profile:
            _profile(args, rng, yaw_noise)
            continue
        _table(spec, model, pose, args, zs, yaw_noise, rng, f'kernels: {name}')
        _ten_metres(args, rng, yaw_noise)
    kernels.disable()
    if not args.profile:
        print()
        _discs()


if __name__ == '__main__':
    main()
