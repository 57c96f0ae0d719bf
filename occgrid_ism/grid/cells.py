"""
Cells of a grid: its geometry, and the per-cell conversions every storage shares.

:class:`GridSpec` places cells in the map frame; the functions turn a cell's float32 log-odds and
observed mark into the probability and the ``OccupancyGrid.data`` value that a dense
(:mod:`occgrid_ism.grid.dense`) or tiled (:mod:`occgrid_ism.grid.tiles`) grid publishes. The map's
display prior is 0.5 (log-odds 0): "unknown", which is a different thing from the ISM prior.
"""

from array import array
import math

import numpy as np

__all__ = ['GridSpec', 'logit', 'sigmoid', 'occupancy_values', 'known_cells', 'unknown_data',
           'is_integer', 'KNOWN_LOG_ODDS', 'CHUNK_CELLS']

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
            if not is_integer(value) or not 0 < int(value) <= self.MAX_CELLS_A_SIDE:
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


def occupancy_values(log_odds, observed, out):
    """
    Write the ``OccupancyGrid.data`` values of cells into ``out`` (int8) and return it.

    ``log_odds`` (float32) and ``observed`` (bool) are the cells' values, of ``out``'s length:
    -1 for a cell that is not known (observed with ``|log-odds| >= 0.01``), else
    ``rint(100 P)`` with ``P`` computed in float64. Temporaries are the inputs' size.
    """
    p = sigmoid(log_odds, out=np.empty(log_odds.shape))
    p *= 100.0
    np.rint(p, out=p)
    out[...] = p
    out[~known_cells(log_odds, observed, np.empty(log_odds.shape, dtype=bool))] = -1
    return out


def known_cells(log_odds, observed, out):
    """Write whether cells are known (observed, ``|log-odds| >= 0.01``) into ``out``."""
    np.greater_equal(np.abs(log_odds), KNOWN_LOG_ODDS, out=out)
    out &= observed
    return out


def unknown_data(size):
    """``array('b')`` of ``size`` cells, all -1: published data a message takes as it is."""
    return array('b', [-1]) * int(size)


def is_integer(value):
    """Whether ``value`` is a finite number with an integer value (not NaN or inf)."""
    try:
        return math.isfinite(float(value)) and int(value) == value
    except (TypeError, ValueError):
        return False


def sigmoid(log_odds, out):
    """Write ``1 / (1 + exp(-x))`` of float32 ``log_odds``, computed in float64, into ``out``."""
    np.negative(log_odds, out=out)
    np.exp(out, out=out)
    out += 1.0
    np.divide(1.0, out, out=out)
    return out
