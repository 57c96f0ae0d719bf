"""
FOV footprints: the cells one reading can see, their rings and angular cross sections.

The ISM needs, for each cell ``c`` in the FOV, its distance ``r(c)`` quantised into rings (cells
of a ring are "at the same distance", section IV) and its cross section ``Omega(c)`` (eq 8, 20).
Eq 16 adds chi-masses of cross sections, so within one ring the intervals must not overlap: each
cell owns the arc between the midpoints to its neighbours in bearing, and a full ring's PD is the
chi-mass of the arc it covers.
"""

import math

import numpy as np

__all__ = ['Footprint']


def _wrap(angle):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


class Footprint:
    """
    The cells of one reading, sorted by ring (and, as built here, by bearing within a ring).

    Parameters
    ----------
    cells : array_like of int
        Flat grid index of each cell, row-major ``y * width + x``.
    ring : array_like of int
        Range-bin index of each cell (``ring_range[ring]`` is the distance the SM uses).
    bearing : array_like of float
        Bearing of the cell centre in radians, sensor axis 0, counter-clockwise positive.
    cs_lo, cs_hi : array_like of float
        The cell's angular cross section ``Omega(c) = [cs_lo, cs_hi]``; disjoint within a ring.
    ring_range : array_like of float
        Distance of each ring index, metres; longer than ``ring.max()``.

    """

    def __init__(self, cells, ring, bearing, cs_lo, cs_hi, ring_range):
        self.cells = np.asarray(cells, dtype=np.int64)
        self.ring = np.asarray(ring, dtype=np.int64)
        self.bearing = np.asarray(bearing, dtype=float)
        self.cs_lo = np.asarray(cs_lo, dtype=float)
        self.cs_hi = np.asarray(cs_hi, dtype=float)
        self.ring_range = np.asarray(ring_range, dtype=float)
        n = self.cells.shape
        for name in ('ring', 'bearing', 'cs_lo', 'cs_hi'):
            if getattr(self, name).shape != n:
                raise ValueError(f'{name} has shape {getattr(self, name).shape}, cells has {n}')
        if self.cells.ndim != 1:
            raise ValueError(f'cells must be one-dimensional, got shape {n}')
        if n[0] and (self.ring.min() < 0 or self.ring.max() >= self.ring_range.size):
            raise ValueError(f'ring indices must lie in [0, {self.ring_range.size}) '
                             f'(the length of ring_range)')
        if n[0] > 1 and np.any(self.ring[1:] < self.ring[:-1]):
            raise ValueError('cells must be sorted by ring (the ISM walks the rings outwards)')
        self._cache = {}

    def __len__(self):
        return int(self.cells.size)

    def cached(self, key, compute):
        """
        Return what ``compute()`` gives for ``key``, computed once per footprint.

        What the ISM derives from a footprint and a model (groups, plans) is kept with the
        footprint, under keys naming the model and the ISM's settings.
        """
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def ring_counts(self):
        """Count the cells of each ring index (``n_rings`` counts), cached."""
        if 'ring_counts' not in self._cache:
            self._cache['ring_counts'] = np.bincount(self.ring, minlength=self.n_rings)
        return self._cache['ring_counts']

    @property
    def n_rings(self):
        """Count ring indices (``len(ring_range)``), some of which may hold no cell."""
        return int(self.ring_range.size)

    def detection_mass(self, model):
        """Chi-mass of each cell's cross section under ``model`` (eq 16 terms), cached."""
        key = ('mass', model.key())
        if key not in self._cache:
            # Neighbours in a ring share an edge (cs_hi[i] == cs_lo[i + 1]): one CDF per edge.
            cdf_lo = model.chi_cdf(self.cs_lo)
            cdf_hi = np.empty_like(cdf_lo)
            own = np.ones(cdf_lo.shape, bool)
            if own.size > 1:
                shared = self.cs_hi[:-1] == self.cs_lo[1:]
                cdf_hi[:-1][shared] = cdf_lo[1:][shared]
                own[:-1] = ~shared
            cdf_hi[own] = model.chi_cdf(self.cs_hi[own])
            self._cache[key] = np.maximum(cdf_hi - cdf_lo, 0.0)
        return self._cache[key]

    def sector(self, fov, sectors):
        """Sector of each cell: ``clip(floor((bearing + fov/2) / fov * B), 0, B - 1)`` (eq 30)."""
        key = ('sector', float(fov), int(sectors))
        if key not in self._cache:
            s = np.floor((self.bearing + fov / 2.0) / fov * sectors).astype(np.int64)
            self._cache[key] = np.clip(s, 0, sectors - 1)
        return self._cache[key]

    @staticmethod
    def cells_bound(resolution, fov, r_max):
        """
        Upper bound on the cells of any footprint of a FOV ``fov`` out to ``r_max``.

        A footprint's cells have their centre in the FOV's sector (convex for ``fov <= pi``),
        so their squares lie in the sector grown by half a cell diagonal ``h``, whose area is
        the sector's plus its perimeter times ``h`` plus ``pi h^2`` (Steiner's formula). In
        cells, with ``n = r_max / resolution``: ``fov n^2 / 2 + (2 + fov) n / sqrt(2) + pi / 2``,
        bounded here by ``fov (n + 2)^2 / 2 + 4 (n + 3)``. Needs no geometry.
        """
        n = float(r_max) / float(resolution)
        return int(math.ceil(0.5 * float(fov) * (n + 2.0) ** 2 + 4.0 * (n + 3.0)))

    @classmethod
    def from_grid(cls, grid_spec, pose, model, ring_width=None):
        """
        Build the footprint of a sensor at ``pose`` on a grid.

        Parameters
        ----------
        grid_spec : occgrid_ism.grid.cells.GridSpec
            The grid; cells outside it are never included.
        pose : tuple of float
            ``(x, y, yaw)`` of the sensor in the grid's frame (metres, radians).
        model : occgrid_ism.model.sensor_model.SensorModel
            Gives the FOV and the range interval ``[r_min, r_max]``.
        ring_width : float, optional
            Width of a range bin, metres; defaults to the grid resolution. It should match the
            sensor's range resolution ("at the same distance").

        Returns
        -------
        Footprint
            Cells whose centre lies within the FOV and within ``[r_min, r_max]``.

        """
        x0, y0, yaw = (float(v) for v in pose)
        if not all(math.isfinite(v) for v in (x0, y0, yaw)):
            raise ValueError(f'pose={pose!r} must be finite')
        # A yaw of many turns would leave no room for the FOV's edges (yaw +- half == yaw).
        yaw = math.remainder(yaw, 2.0 * math.pi)
        res = grid_spec.resolution
        ring_width = res if ring_width is None else float(ring_width)
        if not (math.isfinite(ring_width) and ring_width > 0.0):
            raise ValueError(f'ring_width={ring_width!r} must be a positive number of metres')
        half = model.fov / 2.0
        n_rings = int(math.floor(model.r_max / ring_width)) + 1
        ring_range = (np.arange(n_rings) + 0.5) * ring_width
        empty = cls(np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty(0),
                    np.empty(0), ring_range)
        ix, iy = _candidate_cells(grid_spec, x0, y0, yaw, half, model.r_max)
        if ix.size == 0:
            return empty
        dx = grid_spec.origin_x + (ix + 0.5) * res - x0
        dy = grid_spec.origin_y + (iy + 0.5) * res - y0
        r = np.sqrt(dx * dx + dy * dy)
        # Bearing in the sensor frame: no wrapping needed.
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        bearing = np.arctan2(dy * cos_yaw - dx * sin_yaw, dx * cos_yaw + dy * sin_yaw)
        inside = np.flatnonzero((r >= model.r_min) & (r <= model.r_max)
                                & (np.abs(bearing) <= half))
        if inside.size == 0:
            return empty
        ring = np.minimum((r[inside] / ring_width).astype(np.int64), n_rings - 1)
        # Sorted by ring, then bearing: one key, since bearing + half lies in [0, 2 half].
        sort = np.argsort(ring + (bearing[inside] + half) / (2.0 * half + 1.0))
        order = inside[sort]
        ring = ring[sort]
        bearing = bearing[order]
        cells = (iy * grid_spec.width + ix)[order]

        def extents(ends):
            cell = order[ends]
            return corner_extents(dx[cell], dy[cell], res, np.arctan2(dy[cell], dx[cell]))

        cs_lo, cs_hi = _cross_sections(ring, bearing, half, lambda first: extents(first)[0],
                                       lambda last: extents(last)[1])
        return cls(cells, ring, bearing, cs_lo, cs_hi, ring_range)


def corner_extents(vx, vy, resolution, theta):
    """
    Angular extent of cells around their centre bearing ``theta``, from their corners.

    ``(vx, vy)`` are the cell centres relative to the sensor. Returns the smallest and largest
    corner bearing relative to ``theta`` (wrapped, so nothing jumps at the -x axis).
    """
    ext_lo = np.full(theta.shape, np.inf)
    ext_hi = np.full(theta.shape, -np.inf)
    for sx in (-0.5, 0.5):
        for sy in (-0.5, 0.5):
            rel = _wrap(np.arctan2(vy + sy * resolution, vx + sx * resolution) - theta)
            np.minimum(ext_lo, rel, out=ext_lo)
            np.maximum(ext_hi, rel, out=ext_hi)
    return ext_lo, ext_hi


def extreme_corners(vx, vy, resolution, theta):
    """
    Which corner of each cell gives :func:`corner_extents` its low and its high extent.

    Corner ``k = 2 i + j`` is the one at ``(sx, sy) = ((-0.5, 0.5)[i], (-0.5, 0.5)[j])`` cells
    from the centre; returns ``k_lo + 4 k_hi`` as uint8 (the first such corner on a tie, whose
    extent is the same value).
    """
    low, high = np.full(theta.shape, np.inf), np.full(theta.shape, -np.inf)
    code = np.zeros(theta.shape, np.uint8)
    beyond = np.empty(theta.shape, bool)
    for k, (sx, sy) in enumerate(((-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5))):
        rel = _wrap(np.arctan2(vy + sy * resolution, vx + sx * resolution) - theta)
        np.less(rel, low, out=beyond)
        np.copyto(low, rel, where=beyond)
        code[beyond] = k + (code[beyond] & 12)
        np.greater(rel, high, out=beyond)
        np.copyto(high, rel, where=beyond)
        code[beyond] = 4 * k + (code[beyond] & 3)
    return code


def _cross_sections(ring, bearing, half, extent_lo, extent_hi):
    """
    Partition each ring's arc among its cells (sorted by ring, then bearing).

    Within a ring, cell i owns [mid(i-1, i), mid(i, i+1)]; the ring's first and last cells reach
    out to their own angular extent, ``extent_lo(first)`` / ``extent_hi(last)`` relative to
    their bearing (the bearings of their corners). The arc is so partitioned without overlap or
    gap (a gap would be an angle that a cell of the neighbouring ring covers). Returns
    ``(cs_lo, cs_hi)`` clipped to the FOV.
    """
    n = ring.size
    same_next = np.zeros(n, bool)
    same_next[:-1] = ring[1:] == ring[:-1]
    mid = np.empty(n)
    mid[:-1] = 0.5 * (bearing[1:] + bearing[:-1])
    cs_hi = np.where(same_next, mid, 0.0)
    cs_lo = np.empty(n)
    cs_lo[0] = 0.0
    cs_lo[1:] = np.where(same_next[:-1], mid[:-1], 0.0)
    last = np.flatnonzero(~same_next)
    first = np.concatenate(([0], last[:-1] + 1))
    cs_lo[first] = bearing[first] + extent_lo(first)
    cs_hi[last] = bearing[last] + extent_hi(last)
    np.clip(cs_lo, -half, half, out=cs_lo)
    np.clip(cs_hi, -half, half, out=cs_hi)
    np.maximum(cs_hi, cs_lo, out=cs_hi)
    return cs_lo, cs_hi


def _candidate_cells(grid_spec, x0, y0, yaw, half, r_max):
    """
    Cells of the grid around the FOV sector: its cells, plus at most one more at each row end.

    Row by row, the sector (convex for a FOV up to pi) cuts an interval of x out of the row's
    centre line: the disc and the two half-planes of its edges bound it. Returns ``(ix, iy)``.
    """
    res = grid_spec.resolution
    arc = yaw + np.linspace(-half, half, 33)
    y_lo = min(y0, float(np.min(y0 + r_max * np.sin(arc))))
    y_hi = max(y0, float(np.max(y0 + r_max * np.sin(arc))))
    iy_lo = max(int(math.floor((y_lo - grid_spec.origin_y) / res)) - 1, 0)
    iy_hi = min(int(math.floor((y_hi - grid_spec.origin_y) / res)) + 1, grid_spec.height - 1)
    if iy_lo > iy_hi:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    rows = np.arange(iy_lo, iy_hi + 1)
    dy = grid_spec.origin_y + (rows + 0.5) * res - y0
    reach = np.sqrt(np.clip(r_max * r_max - dy * dy, 0.0, None))
    lo, hi = -reach, reach.copy()
    # Each edge ray e = (cos, sin) of yaw -/+ half keeps the side where cross(e, p) has the sign
    # of +/- 1; a cross(e, p) = e_x dy - e_y dx >= 0 bound on dx.
    for edge, sign in ((yaw - half, 1.0), (yaw + half, -1.0)):
        ex, ey = math.cos(edge), math.sin(edge)
        # sign * (ex dy - ey dx) >= 0  <=>  sign * ey dx <= sign * ex dy
        a = sign * ey
        c = sign * ex * dy
        if a > 1e-12:
            hi = np.minimum(hi, c / a)
        elif a < -1e-12:
            lo = np.maximum(lo, c / a)
    ix_lo = np.maximum(np.floor((x0 + lo - grid_spec.origin_x) / res - 0.5).astype(np.int64) - 1,
                       0)
    ix_hi = np.minimum(np.ceil((x0 + hi - grid_spec.origin_x) / res - 0.5).astype(np.int64) + 1,
                       grid_spec.width - 1)
    counts = np.maximum(ix_hi - ix_lo + 1, 0)
    total = int(counts.sum())
    offset = np.repeat(ix_lo - (np.cumsum(counts) - counts), counts)
    return np.arange(total) + offset, np.repeat(rows, counts)
