"""
The fusion grid: a log-odds occupancy map with clamping, and its geometry.

Readings are fused by adding each ISM log-likelihood ratio to the cell's log-odds
(independent-ISM Bayesian fusion, as the paper fuses its 16 scans), clamped so that the map can
change again (OctoMap's 0.12 / 0.97 by default). The map's display prior is 0.5 (log-odds 0):
"unknown", which is a different thing from the ISM prior, a model of the world.
"""

import math

import numpy as np

__all__ = ['GridSpec', 'LogOddsGrid', 'logit', 'KNOWN_LOG_ODDS']

#: Smallest |log-odds| of a cell that counts as known (P outside 0.4975..0.5025).
KNOWN_LOG_ODDS = 0.01


def logit(p):
    """Log-odds ``log(p / (1 - p))``."""
    p = np.asarray(p, dtype=float)
    return np.log(p) - np.log1p(-p)


class GridSpec:
    """
    Geometry of a 2D grid: resolution, size in cells, origin of cell (0, 0)'s corner, frame.

    Parameters
    ----------
    resolution : float
        Cell edge, metres.
    width, height : int
        Number of cells along x and y.
    origin_x, origin_y : float
        Position of the outer corner of cell (0, 0) in ``frame_id``, metres.
    frame_id : str
        The frame the grid lives in.

    """

    def __init__(self, resolution, width, height, origin_x=0.0, origin_y=0.0, frame_id='map'):
        resolution = float(resolution)
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f'resolution={resolution!r} must be a positive number of metres')
        for name, value in (('width', width), ('height', height)):
            if int(value) != value or not 0 < int(value) <= 100_000:
                raise ValueError(f'{name}={value!r} must be an integer in [1, 100000] cells')
        for name, value in (('origin_x', origin_x), ('origin_y', origin_y)):
            if not math.isfinite(float(value)):
                raise ValueError(f'{name}={value!r} must be finite')
        self.resolution = resolution
        self.width = int(width)
        self.height = int(height)
        self.origin_x = float(origin_x)
        self.origin_y = float(origin_y)
        self.frame_id = str(frame_id)

    def __repr__(self):
        return (f'GridSpec(resolution={self.resolution!r}, width={self.width!r}, '
                f'height={self.height!r}, origin_x={self.origin_x!r}, '
                f'origin_y={self.origin_y!r}, frame_id={self.frame_id!r})')

    def __eq__(self, other):
        return isinstance(other, GridSpec) and repr(self) == repr(other)

    def __hash__(self):
        return hash(repr(self))

    @property
    def size(self):
        """Count the cells."""
        return self.width * self.height

    def cell_index(self, x, y, clip=False):
        """
        Integer cell ``(ix, iy)`` holding point ``(x, y)``.

        With ``clip=True`` the point is clamped into the grid, and ``(None, None)`` is returned
        only for non-finite input; otherwise a point outside gives ``(None, None)``.
        """
        fx = (float(x) - self.origin_x) / self.resolution
        fy = (float(y) - self.origin_y) / self.resolution
        if not (math.isfinite(fx) and math.isfinite(fy)):
            return None, None
        ix, iy = int(math.floor(fx)), int(math.floor(fy))
        if clip:
            return min(max(ix, 0), self.width - 1), min(max(iy, 0), self.height - 1)
        if 0 <= ix < self.width and 0 <= iy < self.height:
            return ix, iy
        return None, None

    def cell_centers(self):
        """Arrays ``(x, y)`` of shape ``(height, width)``: the centre of every cell."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)


class LogOddsGrid:
    """
    Persistent log-odds map (float32) with an observed mask.

    Parameters
    ----------
    spec : GridSpec
    clamp_min, clamp_max : float
        Probability clamps of the fused map, ``0 < clamp_min < 0.5 < clamp_max < 1``.

    """

    def __init__(self, spec, clamp_min=0.12, clamp_max=0.97):
        if not 0.0 < clamp_min < 0.5 < clamp_max < 1.0:
            raise ValueError(f'clamps must satisfy 0 < clamp_min < 0.5 < clamp_max < 1, got '
                             f'clamp_min={clamp_min!r} clamp_max={clamp_max!r}')
        self.spec = spec
        self.clamp_min = float(clamp_min)
        self.clamp_max = float(clamp_max)
        self.log_odds_min = float(logit(clamp_min))
        self.log_odds_max = float(logit(clamp_max))
        self.log_odds = np.zeros(spec.size, dtype=np.float32)
        self.observed = np.zeros(spec.size, dtype=bool)
        #: Incremented by :meth:`reset`: lets callers know whether cells they marked observed
        #: still are.
        self.generation = 0

    def reset(self):
        """Forget everything: every cell back to unknown and unobserved."""
        self.log_odds.fill(0.0)
        self.observed.fill(False)
        self.generation += 1

    def update(self, cells, llr, observe=True):
        """
        Fuse one reading: add ``llr`` to the log-odds of ``cells`` (distinct), then clamp.

        Non-finite ``llr`` values are refused as a whole, so a bad reading cannot corrupt the
        map. ``observe=False`` skips marking the cells observed, for a caller that knows they
        already are (a fixed sensor's footprint, marked since the last :meth:`reset`).
        """
        llr = np.asarray(llr, dtype=np.float32)
        if not np.isfinite(llr).all():
            raise ValueError('llr holds non-finite values; the map was not changed')
        value = self.log_odds[cells]
        value += llr
        np.maximum(value, self.log_odds_min, out=value)
        np.minimum(value, self.log_odds_max, out=value)
        self.log_odds[cells] = value
        if observe:
            self.observed[cells] = True

    def probability(self):
        """Occupancy probability of every cell (0.5 where never seen), shape (height, width)."""
        p = 1.0 / (1.0 + np.exp(-self.log_odds.astype(float)))
        return p.reshape(self.spec.height, self.spec.width)

    def known(self):
        """
        Cells the readings told something about: observed, and with ``|log-odds| >= 0.01``.

        A cell can be in view and still learn nothing: under the nearest-target model, cells
        behind a detection are shadowed (eq 29 gives them a log-likelihood ratio of about 0).
        Reporting them as 50 % would let a trinary consumer (nav2's static layer) take them
        for free space; they are unknown.
        """
        return self.observed & (np.abs(self.log_odds) >= KNOWN_LOG_ODDS)

    def occupancy_data(self):
        """Convert to ``OccupancyGrid.data``: int8, -1 unknown (see :meth:`known`), else 0..100."""
        p = 1.0 / (1.0 + np.exp(-self.log_odds.astype(float)))
        data = np.rint(100.0 * p).astype(np.int8)
        data[~self.known()] = -1
        return data
