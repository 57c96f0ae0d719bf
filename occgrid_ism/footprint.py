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

__all__ = ['Footprint', 'FootprintDisc']


def _wrap(angle):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


class Footprint:
    """
    The cells of one reading, sorted by ring then bearing.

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
        self._cache = {}

    def __len__(self):
        return int(self.cells.size)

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

    @classmethod
    def from_grid(cls, grid_spec, pose, model, ring_width=None):
        """
        Build the footprint of a sensor at ``pose`` on a grid.

        Parameters
        ----------
        grid_spec : occgrid_ism.grid.GridSpec
            The grid; cells outside it are never included.
        pose : tuple of float
            ``(x, y, yaw)`` of the sensor in the grid's frame (metres, radians).
        model : occgrid_ism.sensor_model.SensorModel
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

        def extents(ends, pick):
            cell = order[ends]
            extent = None
            for sx in (-0.5, 0.5):
                for sy in (-0.5, 0.5):
                    corner = np.arctan2(dy[cell] + sy * res, dx[cell] + sx * res)
                    rel = _wrap(corner - np.arctan2(dy[cell], dx[cell]))
                    extent = rel if extent is None else pick(extent, rel)
            return extent

        cs_lo, cs_hi = _cross_sections(ring, bearing, half,
                                       lambda first: extents(first, np.minimum),
                                       lambda last: extents(last, np.maximum))
        return cls(cells, ring, bearing, cs_lo, cs_hi, ring_range)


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


class FootprintDisc:
    """
    Every cell a sensor at one sub-cell offset could see, for any yaw, on any grid.

    A footprint depends on where the sensor sits inside its cell and on its yaw, not on which
    cell it is in: moving the sensor by whole cells moves every cell of its footprint by as
    much. The disc holds the cells within ``[r_min, r_max]`` of a sensor in cell ``(0, 0)`` at
    ``offset``, sorted by ring, then by bearing from the x axis, with the angular extent of each
    cell. A yaw's footprint is then one contiguous run of every ring (two where the FOV crosses
    the -x axis), found by binary search: no trigonometry per reading.

    Parameters
    ----------
    resolution : float
        Cell edge, metres.
    offset : tuple of float
        Sensor position inside its cell, in cells, in ``[0, 1)``.
    r_min, r_max : float
        Range interval of the sensor, metres.
    ring_width : float, optional
        Range-bin width, metres; defaults to ``resolution``.

    """

    @staticmethod
    def cells_for(resolution, r_max):
        """Estimate how many cells a disc of radius ``r_max`` holds (about 44 bytes each)."""
        return int(math.pi * (r_max / resolution + 1.0) ** 2)

    def __init__(self, resolution, offset, r_min, r_max, ring_width=None):
        ring_width = resolution if ring_width is None else float(ring_width)
        self.offset = (float(offset[0]), float(offset[1]))
        reach = int(math.ceil(r_max / resolution)) + 1
        steps = np.arange(-reach, reach + 1)
        vx = (steps[None, :] + 0.5 - offset[0]) * resolution
        vy = (steps[:, None] + 0.5 - offset[1]) * resolution
        r = np.sqrt(vx * vx + vy * vy)
        sel_y, sel_x = np.nonzero((r >= r_min) & (r <= r_max))
        vx, vy = vx[0, sel_x], vy[sel_y, 0]
        self.n_rings = int(math.floor(r_max / ring_width)) + 1
        self.ring_range = (np.arange(self.n_rings) + 0.5) * ring_width
        ring = np.minimum((r[sel_y, sel_x] / ring_width).astype(np.int64), self.n_rings - 1)
        theta = np.arctan2(vy, vx)
        order = np.lexsort((theta, ring))
        self.ring = ring[order].astype(np.int32)
        self.theta = theta[order]
        self.dx = steps[sel_x][order].astype(np.int32)
        self.dy = steps[sel_y][order].astype(np.int32)
        vx, vy = vx[order], vy[order]
        # Angular extent of each cell around its centre bearing: its corners' bearings.
        ext_lo = np.full(order.size, np.inf)
        ext_hi = np.full(order.size, -np.inf)
        for sx in (-0.5, 0.5):
            for sy in (-0.5, 0.5):
                corner = np.arctan2(vy + sy * resolution, vx + sx * resolution)
                rel = _wrap(corner - self.theta)
                np.minimum(ext_lo, rel, out=ext_lo)
                np.maximum(ext_hi, rel, out=ext_hi)
        self.ext_lo, self.ext_hi = ext_lo, ext_hi
        self.ring_start = np.searchsorted(self.ring, np.arange(self.n_rings), 'left')
        self.ring_end = np.searchsorted(self.ring, np.arange(self.n_rings), 'right')
        # One sorted key for all rings: ring index, then bearing (theta + pi lies in [0, 2 pi]).
        self._key = self.ring * 8.0 + (self.theta + np.pi)
        self._flat = {}
        self.bounds = ((int(self.dx.min()), int(self.dx.max()), int(self.dy.min()),
                        int(self.dy.max())) if order.size else (0, 0, 0, 0))

    def _runs(self, yaw, half, inner=None):
        """
        Return each run of cells within ``half`` of ``yaw``: start, end, bearing shift.

        A run is the part of a ring in the FOV: one per ring, two where the FOV crosses the -x
        axis (``theta`` wraps there). With ``inner`` bearings (sorted), also the number of each
        run's cells with a bearing below each, from the same binary search.
        """
        yaw = math.remainder(yaw, 2.0 * math.pi)
        lo, hi = yaw - half, yaw + half
        ring_key = np.arange(self.n_rings) * 8.0
        two_pi = 2.0 * np.pi
        # Key bounds [a, b] of each run's theta + pi, and its bearing shift.
        if lo >= -np.pi and hi <= np.pi:
            runs = ((lo + np.pi, hi + np.pi, -yaw),)
        elif lo < -np.pi:                     # [lo + 2 pi, pi] then [-pi, hi]
            runs = ((lo + 3.0 * np.pi, two_pi, -yaw - two_pi), (0.0, hi + np.pi, -yaw))
        else:                                 # [lo, pi] then [-pi, hi - 2 pi]
            runs = ((lo + np.pi, two_pi, -yaw), (0.0, hi - np.pi, -yaw + two_pi))
        per_ring = len(runs)
        n_inner = 0 if inner is None else inner.size
        query = np.empty((self.n_rings, per_ring, n_inner + 2))
        shift = np.empty(per_ring)
        for j, (a, b, s) in enumerate(runs):
            query[:, j, 0] = ring_key + a
            # bearing < beta  <=>  theta + pi < beta - shift + pi
            if n_inner:
                query[:, j, 1:-1] = ring_key[:, None] + (inner + (np.pi - s))[None, :]
            # The end is inclusive: the first key above the (rounded) bound.
            query[:, j, -1] = np.nextafter(ring_key + b, np.inf)
            shift[j] = s
        found = np.searchsorted(self._key, query.reshape(-1), 'left').reshape(
            self.n_rings * per_ring, n_inner + 2)
        starts, ends = found[:, 0], found[:, -1]
        shift = np.tile(shift, self.n_rings)
        if inner is None:
            return starts, ends, shift, per_ring
        below = np.clip(found[:, 1:-1], starts[:, None], ends[:, None]) - starts[:, None]
        return starts, ends, shift, per_ring, below

    def _indices(self, starts, ends):
        """Disc indices of the runs, concatenated, and each run's first position in them."""
        counts = np.maximum(ends - starts, 0)
        first = np.cumsum(counts) - counts
        idx = np.arange(int(counts.sum())) + np.repeat(starts - first, counts)
        return idx, counts, first

    def footprint_indices(self, yaw, half):
        """Disc indices of the cells of the footprint at ``yaw``, in footprint order."""
        starts, ends, _, _ = self._runs(yaw, half)
        return self._indices(starts, ends)[0]

    def flat_cells(self, idx, width):
        """Offsets ``dy * width + dx`` of disc cells ``idx`` from the sensor's cell."""
        flat = self._flat.get(width)
        if flat is None:
            flat = self._flat[width] = self.dy.astype(np.int64) * width + self.dx
        return flat[idx]

    def sector_groups(self, yaw, half, sectors, model):
        """
        Return the footprint's cells and sector-rings (eq 30-32) without per-cell geometry.

        A sector-ring's chi-mass is that of the union of its cells' cross sections, which
        tile it: only the cross-section edges at the ends of each sector-ring are computed.

        Returns
        -------
        idx : ndarray of int
            Disc indices of the footprint's cells, in footprint order.
        group_ring, group_mass, group_count : ndarray
            As :func:`occgrid_ism.ism.ism_groups` gives them, and the cells of each group (the
            groups are runs of consecutive cells).

        """
        beta = -half + np.arange(1, sectors) * (2.0 * half / sectors)
        starts, ends, shift, per_ring, below = self._runs(yaw, half, beta)
        idx, counts, first = self._indices(starts, ends)
        if idx.size == 0:
            empty = np.empty(0, np.int64)
            return idx, empty, np.empty(0), empty
        # Footprint positions of every ring's sector edges: ring start, inner edges, ring end.
        ring_first = first[::per_ring]
        ring_size = counts.reshape(self.n_rings, per_ring).sum(axis=1)
        edges = np.empty((self.n_rings, sectors + 1), np.int64)
        edges[:, 0] = ring_first
        edges[:, 1:-1] = ring_first[:, None] + below.reshape(self.n_rings, per_ring,
                                                             sectors - 1).sum(axis=1)
        edges[:, -1] = ring_first + ring_size
        size = np.diff(edges, axis=1)
        occupied = size > 0
        group_ring = np.nonzero(occupied)[0]
        group_count = size[occupied]
        lo_pos = edges[:, :-1][occupied]
        hi_pos = lo_pos + group_count - 1
        ring_lo = ring_first[group_ring]
        ring_hi = ring_lo + ring_size[group_ring] - 1
        run_end = first + counts

        def bearing(pos):
            if per_ring == 1:
                return self.theta[idx[pos]] + shift[0]
            return self.theta[idx[pos]] + shift[np.searchsorted(run_end, pos, 'right')]

        b_lo, b_hi = bearing(lo_pos), bearing(hi_pos)
        at_ring_start, at_ring_end = lo_pos == ring_lo, hi_pos == ring_hi
        cs_lo = np.where(at_ring_start, b_lo + self.ext_lo[idx[lo_pos]],
                         0.5 * (b_lo + bearing(np.maximum(lo_pos - 1, 0))))
        cs_hi = np.where(at_ring_end, b_hi + self.ext_hi[idx[hi_pos]],
                         0.5 * (b_hi + bearing(np.minimum(hi_pos + 1, idx.size - 1))))
        cs_lo = np.clip(cs_lo, -half, half)
        cs_hi = np.maximum(np.clip(cs_hi, -half, half), cs_lo)
        group_mass = np.maximum(model.chi_cdf(cs_hi) - model.chi_cdf(cs_lo), 0.0)
        return idx, group_ring, group_mass, group_count

    def footprint(self, yaw, half, width):
        """
        Return the footprint of a sensor at ``yaw`` with a FOV of ``2 half``.

        Returns
        -------
        footprint : Footprint
            Its ``cells`` are offsets ``dy * width + dx`` from the sensor's cell.
        dx, dy : ndarray of int
            Cell offsets of each cell of the footprint.

        """
        starts, ends, shift, _ = self._runs(yaw, half)
        idx, counts, _ = self._indices(starts, ends)
        ring = self.ring[idx]
        bearing = self.theta[idx] + np.repeat(shift, counts)
        if idx.size == 0:
            empty = np.empty(0, np.int64)
            return Footprint(empty, empty, np.empty(0), np.empty(0), np.empty(0),
                             self.ring_range), empty, empty
        cs_lo, cs_hi = _cross_sections(ring, bearing, half, lambda first: self.ext_lo[idx[first]],
                                       lambda last: self.ext_hi[idx[last]])
        fp = Footprint(self.flat_cells(idx, width), ring, bearing, cs_lo, cs_hi, self.ring_range)
        return fp, self.dx[idx], self.dy[idx]
