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

#: Cells converted at a time by :meth:`LogOddsGrid.occupancy_data`, :meth:`~LogOddsGrid.known`
#: and :meth:`~LogOddsGrid.probability`: bounds their float64 temporaries to 2 MB each.
CHUNK_CELLS = 1 << 18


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

    #: Most cells along either axis.
    MAX_CELLS_A_SIDE = 100_000

    def __init__(self, resolution, width, height, origin_x=0.0, origin_y=0.0, frame_id='map'):
        resolution = float(resolution)
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f'resolution={resolution!r} must be a positive number of metres')
        for name, value in (('width', width), ('height', height)):
            if not _is_integer(value) or not 0 < int(value) <= self.MAX_CELLS_A_SIDE:
                raise ValueError(f'{name}={value!r} must be an integer in '
                                 f'[1, {self.MAX_CELLS_A_SIDE}] cells')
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

    def _chunks(self):
        """Slices of at most :data:`CHUNK_CELLS` flat cells covering the map, in order."""
        step = max(int(CHUNK_CELLS), 1)
        return (slice(lo, min(lo + step, self.spec.size)) for lo in range(0, self.spec.size, step))

    def probability(self):
        """
        Occupancy probability of every cell (0.5 where never seen), shape (height, width).

        The float64 result is the only full-size array made: it is computed a chunk at a time.
        """
        p = np.empty(self.spec.size)
        for part in self._chunks():
            _sigmoid(self.log_odds[part], out=p[part])
        return p.reshape(self.spec.height, self.spec.width)

    def known(self):
        """
        Cells the readings told something about: observed, and with ``|log-odds| >= 0.01``.

        A cell can be in view and still learn nothing: under the nearest-target model, cells
        behind a detection are shadowed (eq 29 gives them a log-likelihood ratio of about 0).
        Reporting them as 50 % would let a trinary consumer (nav2's static layer) take them
        for free space; they are unknown. Flat bool array; the temporaries are one chunk.
        """
        out = np.empty(self.spec.size, dtype=bool)
        for part in self._chunks():
            self._known(part, out[part])
        return out

    def _known(self, part, out):
        """:meth:`known` of the flat cells ``part``, into ``out``."""
        np.greater_equal(np.abs(self.log_odds[part]), KNOWN_LOG_ODDS, out=out)
        out &= self.observed[part]
        return out

    def occupancy_data(self, cells=None):
        """
        Convert to ``OccupancyGrid.data``: int8, -1 unknown (see :meth:`known`), else 0..100.

        The value is ``rint(100 P)``, with ``P`` computed in float64 from the float32 log-odds:
        a chunk of :data:`CHUNK_CELLS` cells at a time, so that the temporaries stay a few MB
        whatever the map's size (a 100 m map at 2 cm has 25 M cells). ``cells``, a slice of
        flat indices (rows ``lo`` to ``hi`` are ``slice(lo * width, hi * width)``), converts
        only those; the default is the whole map.
        """
        cells = slice(0, self.spec.size) if cells is None else cells
        lo, hi, _ = cells.indices(self.spec.size)
        data = np.empty(max(hi - lo, 0), dtype=np.int8)
        step = max(int(CHUNK_CELLS), 1)
        p = np.empty(min(step, data.size))
        known = np.empty(p.size, dtype=bool)
        for start in range(lo, hi, step):
            stop = min(start + step, hi)
            n = stop - start
            part = slice(start, stop)
            _sigmoid(self.log_odds[part], out=p[:n])
            p[:n] *= 100.0
            np.rint(p[:n], out=p[:n])
            out = data[start - lo:stop - lo]
            out[...] = p[:n]
            out[~self._known(part, known[:n])] = -1
        return data


def _is_integer(value):
    """Whether ``value`` is a finite number with an integer value (not NaN or inf)."""
    try:
        return math.isfinite(float(value)) and int(value) == value
    except (TypeError, ValueError):
        return False


def _sigmoid(log_odds, out):
    """Write ``1 / (1 + exp(-x))`` of float32 ``log_odds``, computed in float64, into ``out``."""
    np.negative(log_odds, out=out)
    np.exp(out, out=out)
    out += 1.0
    np.divide(1.0, out, out=out)
    return out
