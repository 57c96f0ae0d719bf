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
from occgrid_ism.grid import GridSpec

__all__ = ['Footprint', 'FootprintTemplate']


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

        # Within a ring, cell i owns [mid(i-1, i), mid(i, i+1)]; the ring's first and last cells
        # reach out to their own angular extent (the bearings of their corners). The ring's arc
        # is so partitioned without overlap or gap (a gap would be an angle that a cell of the
        # neighbouring ring covers).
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
        for ends, pick, out in ((first, np.minimum, cs_lo), (last, np.maximum, cs_hi)):
            cell = order[ends]
            extent = None
            for sx in (-0.5, 0.5):
                for sy in (-0.5, 0.5):
                    corner = np.arctan2(dy[cell] + sy * res, dx[cell] + sx * res)
                    rel = _wrap(corner - np.arctan2(dy[cell], dx[cell]))
                    extent = rel if extent is None else pick(extent, rel)
            out[ends] = bearing[ends] + extent
        np.clip(cs_lo, -half, half, out=cs_lo)
        np.clip(cs_hi, -half, half, out=cs_hi)
        np.maximum(cs_hi, cs_lo, out=cs_hi)
        return cls(cells, ring, bearing, cs_lo, cs_hi, ring_range)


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


class FootprintTemplate:
    """
    The footprint of a sensor at a sub-cell offset and yaw, for any cell of any grid.

    A footprint only depends on where the sensor sits inside its cell and on its yaw: moving
    it by whole cells moves every cell of the footprint by as much. A template is the footprint
    on an unbounded grid of the same resolution with the sensor in cell ``(0, 0)``; placing it
    is one integer add. Cells that fall off the map still take part in the ISM (the world does
    not end at the map's edge); only the cells on the map get updated.

    Parameters
    ----------
    resolution : float
        Cell edge, metres.
    offset : tuple of float
        Sensor position inside its cell, as fractions of a cell in ``[0, 1)``.
    yaw : float
        Sensor heading, radians.
    model : SensorModel
    ring_width : float, optional
        As for :meth:`Footprint.from_grid`.

    """

    def __init__(self, resolution, offset, yaw, model, ring_width=None):
        reach = int(math.ceil(model.r_max / resolution)) + 2
        size = 2 * reach + 1
        local = GridSpec(resolution, size, size, -reach * resolution, -reach * resolution)
        pose = (offset[0] * resolution, offset[1] * resolution, yaw)
        #: The footprint on the local grid (``cells`` are local indices).
        self.footprint = Footprint.from_grid(local, pose, model, ring_width)
        cells = self.footprint.cells
        self.dx = cells % size - reach
        self.dy = cells // size - reach
        if cells.size:
            self.bounds = (int(self.dx.min()), int(self.dx.max()), int(self.dy.min()),
                           int(self.dy.max()))
        self._flat = {}

    def __len__(self):
        return len(self.footprint)

    def place(self, grid_spec, ix, iy):
        """
        Put the sensor in cell ``(ix, iy)`` of ``grid_spec``.

        Returns
        -------
        cells : ndarray of int
            Flat indices of the footprint's cells that lie on the grid.
        on_grid : ndarray of bool or None
            Which of the template's cells those are; ``None`` when all of them are.

        """
        width, height = grid_spec.width, grid_spec.height
        base = iy * width + ix
        if not len(self):
            return np.empty(0, np.int64), None
        x_lo, x_hi, y_lo, y_hi = self.bounds
        if 0 <= ix + x_lo and ix + x_hi < width and 0 <= iy + y_lo and iy + y_hi < height:
            flat = self._flat.get(width)
            if flat is None:
                flat = self._flat[width] = self.dy * width + self.dx
            return flat + base, None
        gx = self.dx + ix
        gy = self.dy + iy
        on_grid = (gx >= 0) & (gx < width) & (gy >= 0) & (gy < height)
        return (gy * width + gx)[on_grid], on_grid
