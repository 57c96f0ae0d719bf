"""
Steady and peak memory of the mapper core on a large map: build, one reading, publish, save.

python3 bench/bench_memory.py [--size 100] [--resolution 0.02]

Each stage runs in a fresh Python process, so that its peak is its own: the process imports the
core, builds an ``OccupancyMapper`` of ``size`` x ``size`` metres and fills the map as a used
one is (random log-odds within the clamps, 80 % of the cells observed; written a chunk at a time,
so that every page is resident). That is the steady state. Then it runs the stage once:

- ``mapper``: nothing more (the steady state itself);
- ``reading``: one reading of the paper's sensor (15 degrees, 10 m) at the map's centre, which
  builds its footprint disc;
- ``publish``: ``LogOddsGrid.occupancy_data()``, the data of the published OccupancyGrid;
- ``save``: the saved nav2 pair (``map_io.save_grid``; ``save_map`` of ``probability()`` and
  ``known()`` where the core has no ``save_grid``), into a temporary directory.

Columns: resident memory after importing (``import``), after building and filling the map
(``steady``), the process's peak resident memory (``peak``, ``ru_maxrss``: the largest of the
build and the stage), ``peak - steady``, and the largest memory that Python and numpy held
during the stage beyond what they held before it (``tracemalloc``).
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

STAGES = ('mapper', 'reading', 'publish', 'save')
_MB = 1024.0 * 1024.0


def rss_mb():
    """Resident memory of this process now, MB (Linux /proc)."""
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / _MB


def peak_mb():
    """Peak resident memory of this process so far, MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KB on Linux


def _child(stage, size, resolution):
    import numpy as np
    from occgrid_ism.grid.cells import GridSpec
    from occgrid_ism.grid import map_files as map_io
    from occgrid_ism.mapping import OccupancyMapper
    from occgrid_ism.model.presets import preset
    imported = rss_mb()
    n = int(round(size / resolution))
    spec = GridSpec(resolution, n, n, -size / 2.0, -size / 2.0)
    mapper = OccupancyMapper(spec)
    grid = mapper.grid
    rng = np.random.default_rng(0)
    step = 1 << 16                  # small temporaries: the build's peak stays at steady
    for lo in range(0, spec.size, step):
        hi = min(lo + step, spec.size)
        grid.log_odds[lo:hi] = rng.uniform(grid.log_odds_min, grid.log_odds_max, hi - lo)
        grid.observed[lo:hi] = rng.random(hi - lo) < 0.8
    steady = rss_mb()
    tracemalloc.start()
    start = time.perf_counter()
    if stage == 'reading':
        model = preset('paper').model()
        mapper.integrate(model, (0.013, 0.007, 0.4), 5.0)
    elif stage == 'publish':
        data = grid.occupancy_data()
        assert data.size == spec.size
    elif stage == 'save':
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, 'map')
            if hasattr(map_io, 'save_grid'):
                map_io.save_grid(path, grid)
            else:
                known = grid.known().reshape(spec.height, spec.width)
                map_io.save_map(path, grid.probability(), known, spec)
    seconds = time.perf_counter() - start
    traced = tracemalloc.get_traced_memory()[1] / _MB
    tracemalloc.stop()
    print(json.dumps({'stage': stage, 'cells': spec.size, 'import': imported, 'steady': steady,
                      'peak': peak_mb(), 'traced': traced, 'seconds': seconds}))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--size', type=float, default=100.0, help='map side, metres')
    parser.add_argument('--resolution', type=float, default=0.02, help='cell edge, metres')
    parser.add_argument('--child', choices=STAGES, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child, args.size, args.resolution)
        return
    cells = int(round(args.size / args.resolution)) ** 2
    print(f'{args.size:g} m x {args.size:g} m at {args.resolution:g} m: {cells:,} cells; '
          f'float32 log-odds {cells * 4 / _MB:.0f} MB + observed {cells / _MB:.0f} MB')
    print(f'{"stage":<8} {"import":>7} {"steady":>7} {"peak":>7} {"peak-steady":>12} '
          f'{"tracemalloc":>12} {"time":>7}')
    for stage in STAGES:
        done = subprocess.run([sys.executable, os.path.abspath(__file__), '--child', stage,
                               '--size', str(args.size), '--resolution', str(args.resolution)],
                              capture_output=True, text=True, check=True)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        print(f'{stage:<8} {r["import"]:>5.0f}MB {r["steady"]:>5.0f}MB {r["peak"]:>5.0f}MB '
              f'{r["peak"] - r["steady"]:>10.0f}MB {r["traced"]:>10.1f}MB '
              f'{r["seconds"]:>6.2f}s')


if __name__ == '__main__':
    main()
