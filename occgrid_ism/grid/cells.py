"""
Cells of a grid: its geometry, and the per-cell conversions every storage shares.

:class:`GridSpec` places cells in the map frame; the functions turn a cell's float32 log-odds and
observed mark into the probability and the ``OccupancyGrid.data`` value that a dense
(:mod:`occgrid_ism.grid.dense`) or tiled (:mod:`occgrid_ism.grid.tiles`) grid publishes. The map's
display prior is 0.5 (log-odds 0): "unknown", which is a different thing from the ISM prior.

A grid publishes one of two kinds of values (:data:`MAP_VALUES`):

- ``probability``: ``rint(100 P)``, 0..100, or -1 for a cell that is not known;
- ``trinary``: 100 (occupied), 0 (free) or -1 (unknown), the class of the ``probability`` value
  at the saved YAML's thresholds (:func:`trinary_table`), what nav2's map_server publishes for
  the saved pair. A costmap static layer with its defaults reads 100 as lethal, 99 as
  inscribed and 0..98 as free, so ``probability`` values (at most ``rint(100 clamp_max)``, 97
  by default) give it no obstacle at all.
"""

from array import array
import math

import numpy as np

__all__ = ['GridSpec', 'logit', 'sigmoid', 'occupancy_values', 'known_cells', 'unknown_data',
           'is_integer', 'trinary_table', 'check_map_values', 'cells_box', 'union_box',
           'KNOWN_LOG_ODDS', 'CHUNK_CELLS', 'MAP_VALUES', 'OCCUPIED_THRESH', 'FREE_THRESH']

#: Smallest |log-odds| of a cell that counts as known (P outside 0.4975..0.5025).
KNOWN_LOG_ODDS = 0.01

#: Cells converted at a time by :meth:`LogOddsGrid.occupancy_data`, :meth:`~LogOddsGrid.known`
#: and :meth:`~LogOddsGrid.probability`: bounds their float64 temporaries to 2 MB each.
CHUNK_CELLS = 1 << 18

#: What a grid's published data holds (see the module docstring).
MAP_VALUES = ('trinary', 'probability')

#: Thresholds of the saved YAML (:mod:`occgrid_ism.grid.map_files`) and of ``trinary`` values: a
#: ``probability`` value ``d`` is occupied when ``d > 100 OCCUPIED_THRESH``, free when
#: ``0 <= d < 100 FREE_THRESH``, else unknown.
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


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


def trinary_table(occupied_thresh=OCCUPIED_THRESH, free_thresh=FREE_THRESH):
    """
    Return the trinary class of every ``probability`` value, as 256 int8 entries.

    Entry ``b`` is the class of the int8 value whose byte is ``b``: 100 when
    ``0 <= d <= 100`` and ``d > 100 occupied_thresh``, 0 when ``0 <= d < 100 free_thresh``,
    else -1. With the defaults: occupied from 66 (``P >= 0.655``), free up to 19
    (``P < 0.195``). The saved pair's pixels and ``trinary`` values both come from it.

    >>> table = trinary_table()
    >>> [int(table[v]) for v in (0, 19, 20, 65, 66, 100, 255)]          # 255 is the byte of -1
    [0, 0, -1, -1, 100, 100, -1]
    """
    value = np.arange(256)
    value[value > 127] -= 256                   # the int8 value of each byte
    valid = (value >= 0) & (value <= 100)
    table = np.full(256, -1, dtype=np.int8)
    table[valid & (value > 100.0 * occupied_thresh)] = 100
    table[valid & (value < 100.0 * free_thresh)] = 0
    return table


_TRINARY = trinary_table()


def occupancy_values(log_odds, observed, out, values='probability'):
    """
    Write the ``OccupancyGrid.data`` values of cells into ``out`` (int8) and return it.

    ``log_odds`` (float32) and ``observed`` (bool) are the cells' values, of ``out``'s length:
    -1 for a cell that is not known (observed with ``|log-odds| >= 0.01``), else
    ``rint(100 P)`` with ``P`` computed in float64; with ``values='trinary'`` that value's
    class (:func:`trinary_table`): 100, 0 or -1. Temporaries are the inputs' size.
    """
    p = sigmoid(log_odds, out=np.empty(log_odds.shape))
    p *= 100.0
    np.rint(p, out=p)
    out[...] = p
    out[~known_cells(log_odds, observed, np.empty(log_odds.shape, dtype=bool))] = -1
    if values == 'trinary':
        out[...] = _TRINARY[out.view(np.uint8)]
    elif values != 'probability':
        raise ValueError(f'values={values!r} must be one of {MAP_VALUES}')
    return out


def check_map_values(values):
    """Return ``values`` if it names published values (:data:`MAP_VALUES`), else raise."""
    if values not in MAP_VALUES:
        raise ValueError(f'map_values={values!r} must be one of {MAP_VALUES}')
    return values


def cells_box(cells, width):
    """
    Bounding box ``(x0, y0, x1, y1)`` (``x1``, ``y1`` exclusive) of flat cells, or None.

    ``cells`` are indices ``gy * width + gx`` of the published order.

    >>> cells_box(np.array([7, 12, 3]), 5)              # (2, 1), (2, 2) and (3, 0)
    (2, 0, 4, 3)
    """
    cells = np.asarray(cells)
    if cells.size == 0:
        return None
    rows, cols = np.divmod(cells, width)
    return (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)


def union_box(a, b):
    """Return the smallest box holding boxes ``a`` and ``b`` (either may be None)."""
    if a is None or b is None:
        return a if b is None else b
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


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
