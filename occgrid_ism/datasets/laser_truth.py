"""
Ground-truth occupancy from a whole laser log: every beam's traversed cells and end points.

Each beam from the laser at ``(x, y)`` to its end point adds a *pass* to every cell whose
interior it crosses before the end point's cell, and a *hit* to that cell. A beam longer than
``max_range`` (or one that reports no return) only passes the cells up to ``max_range``.
Counted over the whole log, a cell's hit fraction ``h / (h + m)`` (``h`` hits, ``m`` passes) is
the maximum-likelihood estimate of how often the laser is stopped there (a "reflection map").

The truth is three-valued (:func:`truth_from_counts`):

- occupied: at least ``min_hits`` hits and a hit fraction of at least ``occupied_fraction``
  (a wall is hit most times it is in a beam's way; grazing beams pass it now and then);
- free: at least ``min_passes`` passes and a hit fraction of at most ``free_fraction`` (people
  walking by and range noise at the far side of a wall give a free cell a rare hit);
- unknown to the truth: everything else (never reached, or in between).
"""

import math

import numpy as np

__all__ = ['segment_cells', 'LaserCounts', 'truth_from_counts', 'TRUTH_DEFAULTS']

#: The thresholds of :func:`truth_from_counts` used by the benchmarks (see EVALUATION.md).
TRUTH_DEFAULTS = {'occupied_fraction': 0.3, 'min_hits': 2, 'free_fraction': 0.05,
                  'min_passes': 2}


def segment_cells(spec, x0, y0, x1, y1):
    """
    Cells whose interior each segment crosses, in order along it, start cell first.

    Exact: the segment is cut where it crosses the grid lines, and each piece of positive
    length lies in one cell. A segment through a cell corner does not touch the two cells that
    share only that corner. Cells off the grid are included (indices may be negative or beyond
    the width); the caller decides.

    Parameters
    ----------
    spec : GridSpec
        The grid (resolution and origin).
    x0, y0 : float or array_like
        Start of the segments, metres (one point for all, or one per segment).
    x1, y1 : array_like
        Ends of the segments, metres, shape ``(n,)``.

    Returns
    -------
    tuple of ndarray
        ``(segment, ix, iy)``, one entry per crossed cell: the segment's index and the cell's
        integer coordinates, grouped by segment in order along it.

    """
    x1 = np.atleast_1d(np.asarray(x1, dtype=float))
    y1 = np.atleast_1d(np.asarray(y1, dtype=float))
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), x1.shape)
    y0 = np.broadcast_to(np.asarray(y0, dtype=float), x1.shape)
    res = spec.resolution
    # In cell units, so that grid lines are the integers.
    fx0, fy0 = (x0 - spec.origin_x) / res, (y0 - spec.origin_y) / res
    fx1, fy1 = (x1 - spec.origin_x) / res, (y1 - spec.origin_y) / res
    dx, dy = fx1 - fx0, fy1 - fy0
    ts = [np.zeros((x1.size, 1)), np.ones((x1.size, 1))]
    for f0, f1, d in ((fx0, fx1, dx), (fy0, fy1, dy)):
        lo = np.floor(np.minimum(f0, f1)) + 1.0           # grid lines strictly inside
        hi = np.ceil(np.maximum(f0, f1)) - 1.0
        count = np.maximum(hi - lo + 1.0, 0.0).astype(np.int64)
        width = int(count.max()) if count.size else 0
        k = np.arange(width)
        lines = lo[:, None] + k[None, :]
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (lines - f0[:, None]) / d[:, None]
        ts.append(np.where(k[None, :] < count[:, None], t, 1.0))
    t = np.sort(np.concatenate(ts, axis=1), axis=1)
    mid = 0.5 * (t[:, 1:] + t[:, :-1])
    keep = (t[:, 1:] - t[:, :-1]) > 1e-9
    segment = np.broadcast_to(np.arange(x1.size)[:, None], mid.shape)[keep]
    mid = mid[keep]
    ix = np.floor(fx0[segment] + mid * dx[segment]).astype(np.int64)
    iy = np.floor(fy0[segment] + mid * dy[segment]).astype(np.int64)
    return segment, ix, iy


class LaserCounts:
    """
    Hit and pass counts of every cell of a grid, over the beams of a laser log.

    Parameters
    ----------
    spec : GridSpec
        The grid the truth is wanted on.
    max_range : float
        Beams are used up to this range, metres: a longer beam (or a "no return" value, which
        is always longer) passes the cells up to it and hits nothing.
    min_range : float
        Beams shorter than this are dropped (returns from the robot itself).

    """

    def __init__(self, spec, max_range=10.0, min_range=0.05):
        if not (math.isfinite(max_range) and max_range > 0.0):
            raise ValueError(f'max_range={max_range!r} must be a positive number of metres')
        if not (math.isfinite(min_range) and 0.0 <= min_range < max_range):
            raise ValueError(f'min_range={min_range!r} must lie in [0, max_range)')
        self.spec = spec
        self.max_range = float(max_range)
        self.min_range = float(min_range)
        self.hits = np.zeros(spec.size, dtype=np.int64)
        self.passes = np.zeros(spec.size, dtype=np.int64)
        #: Beams counted (those dropped for being too short or not finite are not).
        self.beams = 0

    def add_scan(self, pose, angles, ranges):
        """
        Count one scan's beams.

        Parameters
        ----------
        pose : tuple of float
            ``(x, y, theta)`` of the laser.
        angles, ranges : array_like
            Bearing (laser frame, radians) and range (metres) of each beam.

        """
        x, y, theta = (float(v) for v in pose)
        angles = np.asarray(angles, dtype=float)
        ranges = np.asarray(ranges, dtype=float)
        use = np.isfinite(ranges) & (ranges >= self.min_range)
        angles, ranges = angles[use], ranges[use]
        hit = ranges <= self.max_range
        length = np.minimum(ranges, self.max_range)
        ex = x + length * np.cos(theta + angles)
        ey = y + length * np.sin(theta + angles)
        segment, ix, iy = segment_cells(self.spec, x, y, ex, ey)
        spec = self.spec
        on = (ix >= 0) & (ix < spec.width) & (iy >= 0) & (iy < spec.height)
        flat = iy * spec.width + ix
        # The end point's cell of a returning beam is hit, never passed by that beam.
        hx, hy = _point_cells(spec, ex[hit], ey[hit])
        end_cell = np.full(ranges.size, -1, dtype=np.int64)
        end_on = (hx >= 0) & (hx < spec.width) & (hy >= 0) & (hy < spec.height)
        end_cell[np.flatnonzero(hit)] = np.where(end_on, hy * spec.width + hx, -2)
        passed = on & (flat != end_cell[segment])
        np.add.at(self.passes, flat[passed], 1)
        np.add.at(self.hits, end_cell[end_cell >= 0], 1)
        self.beams += int(ranges.size)

    def hit_fraction(self):
        """``h / (h + m)`` of every cell, NaN where no beam reached it; shape (height, width)."""
        total = self.hits + self.passes
        with np.errstate(divide='ignore', invalid='ignore'):
            q = np.where(total > 0, self.hits / total, np.nan)
        return q.reshape(self.spec.height, self.spec.width)

    def truth(self, **thresholds):
        """Return :func:`truth_from_counts` of these counts (``TRUTH_DEFAULTS`` unless given)."""
        args = dict(TRUTH_DEFAULTS, **thresholds)
        shape = (self.spec.height, self.spec.width)
        return truth_from_counts(self.hits.reshape(shape), self.passes.reshape(shape), **args)


def _point_cells(spec, x, y):
    """Integer cell coordinates ``(ix, iy)`` of points (not clipped to the grid)."""
    ix = np.floor((np.asarray(x, dtype=float) - spec.origin_x) / spec.resolution)
    iy = np.floor((np.asarray(y, dtype=float) - spec.origin_y) / spec.resolution)
    return ix.astype(np.int64), iy.astype(np.int64)


def truth_from_counts(hits, passes, occupied_fraction=0.3, min_hits=2, free_fraction=0.05,
                      min_passes=2):
    """
    Three-valued ground truth from hit and pass counts.

    Parameters
    ----------
    hits, passes : array_like of int
        Per cell, how many beams ended in it and how many crossed it.
    occupied_fraction : float
        Smallest hit fraction ``h / (h + m)`` of an occupied cell, in (0, 1].
    min_hits : int
        Fewest hits of an occupied cell.
    free_fraction : float
        Largest hit fraction of a free cell, in [0, occupied_fraction).
    min_passes : int
        Fewest passes of a free cell.

    Returns
    -------
    tuple of ndarray of bool
        ``(occupied, free)``, disjoint; a cell in neither is unknown to the truth.

    """
    if not 0.0 < occupied_fraction <= 1.0:
        raise ValueError(f'occupied_fraction={occupied_fraction!r} must lie in (0, 1]')
    if not 0.0 <= free_fraction < occupied_fraction:
        raise ValueError(f'free_fraction={free_fraction!r} must lie in [0, occupied_fraction)')
    for name, value in (('min_hits', min_hits), ('min_passes', min_passes)):
        if int(value) != value or value < 1:
            raise ValueError(f'{name}={value!r} must be a positive integer')
    hits = np.asarray(hits)
    passes = np.asarray(passes)
    total = hits + passes
    # Compare h >= f (h + m) without dividing, so that an exact fraction stays exact.
    occupied = (hits >= min_hits) & (hits >= occupied_fraction * total)
    free = (passes >= min_passes) & (hits <= free_fraction * total)
    return occupied, free & ~occupied
