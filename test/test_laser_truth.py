"""Ground truth from a laser log: exact traversal, hit and pass counts, and a synthetic log."""

import math

import numpy as np
from occgrid_ism.datasets.carmen import beam_angles, format_flaser, LaserScan, read_carmen
from occgrid_ism.datasets.laser_truth import LaserCounts, segment_cells, truth_from_counts
from occgrid_ism.evaluation.metrics import near_cells
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.sim.scene import Scene
import pytest


def clipped_interval(x0, y0, x1, y1, ix, iy):
    """Liang-Barsky: the parameter interval of the segment inside square [ix, ix+1]^2."""
    lo, hi = 0.0, 1.0
    for p, q in ((-(x1 - x0), x0 - ix), (x1 - x0, ix + 1 - x0),
                 (-(y1 - y0), y0 - iy), (y1 - y0, iy + 1 - y0)):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        t = q / p
        if p < 0.0:
            lo = max(lo, t)
        else:
            hi = min(hi, t)
    return (lo, hi) if hi - lo > 1e-7 else None


def brute_force_cells(x0, y0, x1, y1):
    """Cells (cell units, unit grid at 0) a segment crosses with positive length, in order."""
    found = []
    for ix in range(math.floor(min(x0, x1)) - 1, math.floor(max(x0, x1)) + 2):
        for iy in range(math.floor(min(y0, y1)) - 1, math.floor(max(y0, y1)) + 2):
            interval = clipped_interval(x0, y0, x1, y1, ix, iy)
            if interval is not None:
                found.append((interval[0], ix, iy))
    return [(ix, iy) for _, ix, iy in sorted(found)]


def test_segment_cells_equal_brute_force_clipping():
    rng = np.random.default_rng(3)
    spec = GridSpec(0.05, 10, 10, -0.3, 0.2)
    for _ in range(200):
        x0, y0 = rng.uniform(-1, 1, 2)
        length, angle = rng.uniform(0, 1.5), rng.uniform(-math.pi, math.pi)
        x1, y1 = x0 + length * math.cos(angle), y0 + length * math.sin(angle)
        seg, ix, iy = segment_cells(spec, x0, y0, [x1], [y1])
        assert np.all(seg == 0)
        u = [((v - spec.origin_x) / 0.05) for v in (x0, x1)]
        w = [((v - spec.origin_y) / 0.05) for v in (y0, y1)]
        assert list(zip(ix.tolist(), iy.tolist())) == brute_force_cells(u[0], w[0], u[1], w[1])


def test_segment_cells_axis_lines_and_corners():
    spec = GridSpec(1.0, 5, 5)
    # Through the corners of the diagonal: only the diagonal cells, never their neighbours.
    seg, ix, iy = segment_cells(spec, 0.5, 0.5, [3.5], [3.5])
    assert list(zip(ix, iy)) == [(0, 0), (1, 1), (2, 2), (3, 3)]
    # Several segments from one start, grouped in order; a zero-length one gives its cell.
    seg, ix, iy = segment_cells(spec, 0.5, 0.5, [2.5, 0.5, 0.5], [0.5, 0.5, -1.5])
    assert seg.tolist() == [0, 0, 0, 1, 2, 2, 2]
    assert list(zip(ix, iy)) == [(0, 0), (1, 0), (2, 0), (0, 0), (0, 0), (0, -1), (0, -2)]


def test_counts_of_single_beams():
    spec = GridSpec(0.1, 20, 3, 0.0, 0.0)
    counts = LaserCounts(spec, max_range=1.0)
    # Along the middle row from x = 0.05: ends in cell 7 (x 0.7-0.8).
    counts.add_scan((0.05, 0.15, 0.0), [0.0], [0.72])
    row = lambda a: a.reshape(3, 20)[1]                                     # noqa: E731
    assert row(counts.hits).tolist() == [0] * 7 + [1] + [0] * 12
    assert row(counts.passes).tolist() == [1] * 7 + [0] * 13
    # Longer than max_range: passes up to 1.0 m (cell 10 holds x = 1.05), hits nothing.
    counts.add_scan((0.05, 0.15, 0.0), [0.0], [30.0])
    assert row(counts.hits).tolist() == [0] * 7 + [1] + [0] * 12
    assert row(counts.passes).tolist() == [2] * 7 + [1] * 4 + [0] * 9
    # Too short, NaN, and a return off the map's edge: the latter passes what is on the map.
    counts.add_scan((0.05, 0.15, math.pi), [0.0, 0.0, 0.0], [0.01, math.nan, 0.5])
    assert row(counts.passes)[0] == 3 and counts.hits.sum() == 1
    assert counts.beams == 3
    q = counts.hit_fraction()
    assert q[1, 7] == 0.5 and q[1, 0] == 0.0 and math.isnan(q[0, 0])       # 7: 1 hit, 1 pass


def test_truth_from_counts_by_hand():
    hits = np.array([0, 0, 1, 2, 3, 3, 1, 0])
    passes = np.array([0, 1, 19, 2, 7, 6, 0, 5])
    occ, free = truth_from_counts(hits, passes, occupied_fraction=0.3, min_hits=2,
                                  free_fraction=0.05, min_passes=2)
    # cell 3: 2 of 4 occupied; 4: 3 of 10 = 0.3 occupied; 5: 3 of 9 occupied; 6: one hit only.
    assert occ.tolist() == [False, False, False, True, True, True, False, False]
    # cell 1: one pass only; 2: 1 of 20 = 0.05 free; 7: free.
    assert free.tolist() == [False, False, True, False, False, False, False, True]
    with pytest.raises(ValueError, match='free_fraction'):
        truth_from_counts(hits, passes, occupied_fraction=0.3, free_fraction=0.3)
    with pytest.raises(ValueError, match='min_hits'):
        truth_from_counts(hits, passes, min_hits=0)


def test_truth_of_a_synthetic_log_matches_its_scene(tmp_path):
    """A laser drives through a room with a pillar; the truth agrees with the scene's raster."""
    scene = Scene({'name': 'room', 'bounds': [-1, -1, 7, 5], 'targets': [
        {'type': 'box', 'center': [3.0, 0.0], 'size': [6.1, 0.1]},
        {'type': 'box', 'center': [3.0, 4.0], 'size': [6.1, 0.1]},
        {'type': 'box', 'center': [0.0, 2.0], 'size': [0.1, 4.1]},
        {'type': 'box', 'center': [6.0, 2.0], 'size': [0.1, 4.1]},
        {'type': 'circle', 'center': [3.0, 2.6], 'radius': 0.2}]})
    angles = beam_angles(181)
    lines = []
    for k in range(20):
        x, yaw = 0.8 + 0.22 * k, (0.0 if k % 2 else math.pi / 2)
        r = scene.ray_distances((x, 1.2), yaw + angles)
        lines.append(format_flaser(LaserScan(r, angles, (x, 1.2, yaw), (x, 1.2, yaw), k)))
        lines.append(f'ODOM {x} 1.2 {yaw} 0 0 0 {k} host {k}')
    path = tmp_path / 'room.log'
    path.write_text('\n'.join(lines) + '\n')
    log = read_carmen(str(path))
    assert len(log.scans) == 20
    spec = GridSpec(0.05, 150, 110, -0.983, -0.983)
    counts = LaserCounts(spec, max_range=10.0)
    for scan in log.scans:
        counts.add_scan(scan.pose, scan.angles, scan.ranges)
    occ, free = counts.truth()
    true_occ = scene.occupancy(spec)
    assert occ.sum() > 300
    # Every occupied cell of the truth is on an obstacle or next to one. A free cell may be a
    # cell the surface cuts (beams cross its free corner), never one inside an obstacle, and
    # those are rare.
    assert np.all(near_cells(true_occ)[occ])
    interior = ~near_cells(~true_occ)
    assert interior.sum() > 100 and not np.any(interior & free)
    assert np.count_nonzero(true_occ & free) <= 0.01 * np.count_nonzero(true_occ & occ)
    # The pillar is found, and most cells inside the room are known free.
    x, y = spec.cell_centers()
    assert np.any(occ & (np.hypot(x - 3.0, y - 2.6) < 0.3))
    inside = (x > 0.2) & (x < 5.8) & (y > 0.2) & (y < 3.8) & (np.hypot(x - 3.0, y - 2.6) > 0.3)
    assert free[inside].mean() > 0.9
