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
            self._cache[key] = model.detection_mass(self.cs_lo, self.cs_hi)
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

        # Bounding box of the FOV sector: apex plus points along the far arc.
        arc = yaw + np.linspace(-half, half, 33)
        bx = np.concatenate(([x0], x0 + model.r_max * np.cos(arc)))
        by = np.concatenate(([y0], y0 + model.r_max * np.sin(arc)))
        ix0, iy0 = grid_spec.cell_index(bx.min(), by.min(), clip=True)
        ix1, iy1 = grid_spec.cell_index(bx.max(), by.max(), clip=True)
        empty = cls(np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty(0),
                    np.empty(0), ring_range)
        if ix0 is None:
            return empty
        ix = np.arange(ix0, ix1 + 1)
        iy = np.arange(iy0, iy1 + 1)
        cx = grid_spec.origin_x + (ix + 0.5) * res
        cy = grid_spec.origin_y + (iy + 0.5) * res
        dx = cx[None, :] - x0
        dy = cy[:, None] - y0
        r = np.hypot(dx, dy)
        theta = np.arctan2(dy, dx)
        bearing = _wrap(theta - yaw)
        inside = (r >= model.r_min) & (r <= model.r_max) & (np.abs(bearing) <= half)
        sel_y, sel_x = np.nonzero(inside)
        if sel_y.size == 0:
            return empty
        r = r[sel_y, sel_x]
        theta = theta[sel_y, sel_x]
        bearing = bearing[sel_y, sel_x]
        cells = iy[sel_y] * grid_spec.width + ix[sel_x]
        ring = np.minimum(np.floor(r / ring_width).astype(np.int64), n_rings - 1)

        # Angular extent of each cell seen from the sensor: its corners' bearings, taken relative
        # to the centre bearing so that nothing wraps.
        ext_lo = np.full(r.shape, np.inf)
        ext_hi = np.full(r.shape, -np.inf)
        for sx in (-0.5, 0.5):
            for sy in (-0.5, 0.5):
                corner = np.arctan2(dy[sel_y, 0] + sy * res, dx[0, sel_x] + sx * res)
                rel = _wrap(corner - theta)
                ext_lo = np.minimum(ext_lo, rel)
                ext_hi = np.maximum(ext_hi, rel)
        ext_lo += bearing
        ext_hi += bearing

        order = np.lexsort((bearing, ring))
        cells, ring, bearing = cells[order], ring[order], bearing[order]
        ext_lo, ext_hi = ext_lo[order], ext_hi[order]

        # Within a ring, cell i owns [mid(i-1, i), mid(i, i+1)]; the ring's first and last cells
        # reach out to their own extent. The ring's arc is so partitioned without overlap or
        # gap (a gap would be an angle that a cell of the neighbouring ring covers).
        same_next = np.zeros(ring.shape, bool)
        same_next[:-1] = ring[1:] == ring[:-1]
        mid = np.empty(ring.shape)
        mid[:-1] = 0.5 * (bearing[1:] + bearing[:-1])
        mid[-1] = np.inf
        upper = np.where(same_next, mid, np.inf)
        lower = np.full(ring.shape, -np.inf)
        lower[1:] = np.where(same_next[:-1], mid[:-1], -np.inf)
        cs_lo = np.clip(np.where(np.isfinite(lower), lower, ext_lo), -half, half)
        cs_hi = np.clip(np.where(np.isfinite(upper), upper, ext_hi), -half, half)
        cs_hi = np.maximum(cs_hi, cs_lo)
        return cls(cells, ring, bearing, cs_lo, cs_hi, ring_range)
