"""
Readings per second of OccupancyMapper.integrate on the paper's setup, beside the floor.

python3 bench/bench_core.py [--seconds 1.0] [--kernels numpy,numba] [--patched]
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
gets its own table, the floor measured in the same run. ``--patched`` adds rows with the changes
to grid.py and mapping.py proposed for issue 17 (monkeypatched here, see ``proposed_patches``).
A 10 m line times the moving B = 3 and exact readings at 10 m range (32,700 cells), beside its
own floor. The last lines give the footprint discs' memory and build times.
"""

import argparse
import contextlib
import cProfile
import math
import pstats
import time

import numpy as np
from occgrid_ism import kernels
from occgrid_ism import mapping
from occgrid_ism.footprint import FootprintDisc
from occgrid_ism.grid import GridSpec, LogOddsGrid
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.sensor_model import SensorModel

RATE_HZ = 100.0
SPEED = 0.5
#: Readings before a moving sensor is timed: 4 s of the trajectory.
WARM_UP = 400
#: Bytes a disc cell took before issue 17 (float64 extents and bearings twice, int64 offsets).
BYTES_A_CELL_BEFORE = 56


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


def _fused_update(self, cells, llr, observe=True, where=None):
    """Proposed LogOddsGrid.update: one finiteness test of the sums, one clip, marks as needed."""
    if kernels.enabled():
        from occgrid_ism.grid import RUN_SHIFT
        if not kernels.fused_update(self, cells, llr, observe, self._changed, RUN_SHIFT):
            raise ValueError('llr holds non-finite values; the map was not changed')
        return
    value = self.log_odds[cells]
    value += np.asarray(llr, dtype=np.float32)
    if not np.isfinite(value).all():          # the log-odds are finite: so were the llr
        raise ValueError('llr holds non-finite values; the map was not changed')
    np.clip(value, self.log_odds_min, self.log_odds_max, out=value)
    self.log_odds[cells] = value
    if observe:
        seen = self.observed[cells]
        if not seen.all():
            self.observed[cells[~seen]] = True
    if getattr(self, '_changed', None) is not None:
        from occgrid_ism.grid import RUN_SHIFT
        self._changed[np.asarray(cells) >> RUN_SHIFT if where is None else where] = True


def _patched_place(self, model, pose):
    """Proposed OccupancyMapper._place: checks per model once, cells in one pass (see report)."""
    if not all(math.isfinite(v) for v in pose):
        raise ValueError(f'pose={pose!r} must be finite')
    self._check_reach(model, pose)
    checked = self.__dict__.setdefault('_checked_models', {})
    uses_discs = checked.get(model.key())
    if uses_discs is None:
        self._check_budget(model)
        uses_discs = checked[model.key()] = self._uses_discs(model)
    pose = (pose[0], pose[1], math.remainder(pose[2], 2.0 * math.pi))
    if not uses_discs:
        return self._place_exactly(model, pose)
    (ix, iy), offset = self._lattice_point(pose)
    disc = self._disc(offset, model)
    yaw, half = pose[2], model.fov / 2.0
    width, height = self.spec.width, self.spec.height
    stride = self.grid.stride
    x_lo, x_hi, y_lo, y_hi = disc.bounds
    inside = 0 <= ix + x_lo and ix + x_hi < width and 0 <= iy + y_lo and iy + y_hi < height
    base = iy * stride + ix if inside else 0
    if self.ism == 'sectoral':
        idx, count, mass = disc.sector_groups(yaw, half, self.sectors, model)
        relative = disc.flat_cells(idx, stride, base)
        fp = None
    else:
        fp = disc.footprint(yaw, half, stride, offsets=False)[0]
        idx, relative = None, fp.cells + base if inside else fp.cells
    if inside:
        cells, on_grid = relative, None
    else:
        if idx is None:
            idx = disc.footprint_indices(yaw, half)
        cells, on_grid = self._on_map(disc.dx[idx] + ix, disc.dy[idx] + iy)
    if cells.size == 0:
        plan = None
    elif self.ism == 'sectoral':
        plan = mapping.IsmPlan.sector_rings(model, disc.ring_range, count, mass, self.prior)
    else:
        plan = self._plan(model, fp)
    return mapping._View(cells, on_grid, plan,
                         (lambda: fp) if fp is not None else
                         (lambda: disc.footprint(yaw, half, stride)[0]))


@contextlib.contextmanager
def proposed_patches():
    """Apply the grid.py and mapping.py changes proposed for issue 17, for the block."""
    saved = LogOddsGrid.update, OccupancyMapper._place
    LogOddsGrid.update, OccupancyMapper._place = _fused_update, _patched_place
    try:
        yield
    finally:
        LogOddsGrid.update, OccupancyMapper._place = saved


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
    configs = [('exact', 1, False), ('sectoral', 1, False), ('sectoral', 3, False),
               ('sectoral', 8, False), ('sectoral', 16, False)]
    if args.patched:
        configs += [('exact', 1, True), ('sectoral', 3, True)]
    for ism, sectors, patched in configs:
        floor_rate, n = _floor(spec, model, pose, args.seconds / 2, rng)
        floors.append(floor_rate)
        with proposed_patches() if patched else contextlib.nullcontext():
            fixed = None
            if not patched:
                mapper = OccupancyMapper(spec, ism=ism, sectors=sectors)
                fixed = rate(lambda k: mapper.integrate(model, pose, zs[k % zs.size]),
                             args.seconds, windows=3)
            straight, turning = (_moving_rate(spec, model, ism, sectors, kind, args.seconds,
                                              zs, yaw_noise) for kind in ('straight', 'turning'))
            rebuilt = None if patched else _moving_rate(
                spec, model, ism, sectors, 'turning', args.seconds / 2, zs, yaw_noise,
                quantum=0.0)
        rows.append((ism, sectors, patched, fixed, straight, turning, rebuilt))
    floor_rate = max(floors)
    print(f'\n{label}; cells per reading: {n}; floor: best of {len(floors)} (worst '
          f'{min(floors):.0f}/s)')
    print(f'{"configuration":<16} {"fixed r/s":>10} {"x floor":>8} {"straight":>9} '
          f'{"x floor":>8} {"turning":>8} {"x floor":>8} {"rebuilt":>8}')
    print(f'{"floor (one add)":<16} {floor_rate:>10.0f} {1.0:>8.1f}')
    by_name = {}
    for ism, sectors, patched, fixed, straight, turning, rebuilt in rows:
        name = ('exact' if ism == 'exact' else f'sectoral B={sectors}') + (' +p' if patched
                                                                           else '')
        by_name[name] = (straight, turning)
        fixed_text = (f'{"":>10} {"":>8}' if fixed is None else
                      f'{fixed:>10.0f} {floor_rate / fixed:>8.1f}')
        rebuilt_text = '' if rebuilt is None else f' {rebuilt:>8.0f}'
        print(f'{name:<16} {fixed_text} {straight:>9.0f} {floor_rate / straight:>8.1f} '
              f'{turning:>8.0f} {floor_rate / turning:>8.1f}{rebuilt_text}')
    for suffix in ('', ' +p') if args.patched else ('',):
        exact, sectoral = by_name['exact' + suffix], by_name['sectoral B=3' + suffix]
        print(f'moving exact / sectoral B=3{suffix}: straight {sectoral[0] / exact[0]:.2f}, '
              f'turning {sectoral[1] / exact[1]:.2f}', flush=True)


def _ten_metres(args, rng, yaw_noise):
    spec = GridSpec(0.02, 1300, 1300, -13.0, -13.0)
    model = SensorModel(math.radians(15), 0.95, 0.02, 0.005, 10.5, 0.05, 0.05, 10.0)
    zs = rng.uniform(0.5, 10.0, 1024)
    floor_rate, n = max(_floor(spec, model, (0.0, -10.5, math.pi / 2), args.seconds / 2, rng)
                        for _ in range(3))
    rows = [('sectoral', 3, False), ('exact', 1, False)]
    if args.patched:
        rows += [('sectoral', 3, True), ('exact', 1, True)]
    line = []
    for ism, sectors, patched in rows:
        with proposed_patches() if patched else contextlib.nullcontext():
            r = _moving_rate(spec, model, ism, sectors, 'turning', args.seconds / 2, zs,
                             yaw_noise)
        line.append(f'{ism}{"" if ism == "exact" else f" B={sectors}"}{" +p" if patched else ""}'
                    f' {r:.0f}/s ({1e6 / r:.0f} us, {floor_rate / r:.1f}x)')
    print(f'10 m, turning, {n} cells, floor {floor_rate:.0f}/s: ' + '; '.join(line), flush=True)


def _discs():
    for r_max in (5.0, 10.0):
        start = time.perf_counter()
        disc = FootprintDisc(0.02, (0.5, 0.5), 0.05, r_max)
        built = time.perf_counter() - start
        disc.flat_cells(np.arange(1), 800)
        before = BYTES_A_CELL_BEFORE * len(disc)
        print(f'footprint disc {r_max:g} m at 2 cm ({len(disc)} cells): {disc.nbytes() / 1e6:.1f} '
              f'MB ({disc.nbytes() / len(disc):.1f} B a cell; {before / 1e6:.1f} MB before), '
              f'built in {built:.2f} s; a moving sensor needs 4 (position_quantum 0.5)')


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
    parser.add_argument('--patched', action='store_true',
                        help='also time the proposed grid.py / mapping.py changes')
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
            with proposed_patches() if args.patched else contextlib.nullcontext():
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
