"""
The storage contract of the fusion grid: what the mapper and the nodes may ask of a grid.

A grid holds one float32 log-odds and one observed mark a cell. Cells are named by flat indices
of the grid's own layout (``gy * stride + gx``), which may differ from the published row order
(``gy * width + gx``); everything that leaves the grid (:meth:`~LogOddsStorage.probability`,
:meth:`~LogOddsStorage.known`, :meth:`~LogOddsStorage.occupancy_data`,
:meth:`~LogOddsStorage.published_data`) is in the published order. Two storages keep it:
:class:`~occgrid_ism.grid.dense.LogOddsGrid` (one array of every cell) and
:class:`~occgrid_ism.grid.tiles.TiledLogOddsGrid` (tiles allocated on first touch), with the
same log-odds cell for cell (``test/test_grid_storage.py`` holds both to this contract).
"""

from typing import Protocol, runtime_checkable

__all__ = ['LogOddsStorage']


@runtime_checkable
class LogOddsStorage(Protocol):
    """Log-odds occupancy storage with clamping, observed marks and a publish cache."""

    #: The grid's geometry (:class:`~occgrid_ism.grid.cells.GridSpec`); it changes when the
    #: grid grows or shifts.
    spec: object
    #: Distance in flat indices between two rows of cells.
    stride: int
    #: Incremented when observed marks may have been cleared (a reset, a shift).
    generation: int
    #: Incremented when flat indices change meaning (a shift, growth).
    layout: int
    #: Cells the last :meth:`published_data` converted.
    converted_cells: int
    #: Log-odds clamps (``logit(clamp_min)``, ``logit(clamp_max)``).
    log_odds_min: float
    log_odds_max: float

    def locate(self, cells):
        """Return what :meth:`update` needs of ``cells`` beyond them, to keep and pass again."""

    def update(self, cells, llr, observe=True, where=None):
        """Add ``llr`` to the log-odds of distinct ``cells``, clamp, mark them observed."""

    def reset(self):
        """Forget every reading: all cells unknown, log-odds 0."""

    def probability(self):
        """Return P of every cell, float64, shape ``(height, width)``; 0.5 where unseen."""

    def known(self):
        """Return the cells readings told something about, flat bool, published order."""

    def occupancy_data(self, cells=None):
        """Return ``OccupancyGrid.data`` (int8) of the published ``cells`` (a slice)."""

    def published_data(self):
        """Return the publish cache, ``OccupancyGrid.data`` of every cell, brought up to date."""

    def count_observed(self):
        """Count the cells marked observed."""

    def memory(self):
        """Return the bytes held by the grid's arrays, by part."""
