"""
Optional compiled kernels (numba) of the moving-sensor path; numpy stays the default.

The numpy path (:mod:`occgrid_ism.footprint`, :mod:`occgrid_ism.ism`) is the reference. Where
numba is installed, :func:`enable` compiles (or loads from numba's cache) one loop per step of a
reading, and the same functions then run them instead of whole-array numpy calls:
:meth:`~occgrid_ism.footprint.FootprintDisc.sector_groups` (edges, counts, chi-masses and
cells of the sector-rings in one pass over the rings),
:meth:`~occgrid_ism.footprint.FootprintDisc.flat_cells`, and the plans and log-likelihood ratios
of :meth:`~occgrid_ism.ism.IsmPlan.sector_rings` and :meth:`~occgrid_ism.ism.IsmPlan.cells`
and the cell edges of the exact ISM's disc footprints. The kernels evaluate the same expressions
in the same order, with scipy's own ``ndtr`` for the sector-rings' chi CDF and, for the exact
ISM's one CDF per cell edge, :func:`normal_cdf` (a table of Taylor terms, within 3e-16 of it);
``exp``, ``log``, ``expm1`` and ``atan2`` are the C library's, which may differ from numpy's
vectorised ones in the last bit, so results agree to rounding (test_kernels.py), not always to
the bit. ``OCCGRID_ISM_KERNELS=numba`` in the environment
enables them at their first use; :func:`fused_update` is offered to ``LogOddsGrid.update``.
"""

import math
import os

import numpy as np

try:
    import importlib.util
    _HAVE_NUMBA = importlib.util.find_spec('numba') is not None
except ValueError:                                # numba is optional
    _HAVE_NUMBA = False

__all__ = ['available', 'enable', 'enabled', 'disable']

_ACTIVE = False
_KERNELS = None
_CDF_TABLE = None


def available():
    """Whether numba can be imported."""
    return _HAVE_NUMBA


def enabled():
    """Whether the compiled kernels are in use."""
    if _WANTED and not _ACTIVE:
        _enable_wanted()
    return _ACTIVE


def _enable_wanted():
    """Enable the kernels that ``OCCGRID_ISM_KERNELS=numba`` asked for, once (first use)."""
    global _WANTED
    _WANTED = False
    enable()


def disable():
    """Go back to the numpy path."""
    global _ACTIVE, _WANTED
    _ACTIVE = _WANTED = False


def enable():
    """
    Compile (or load from numba's cache) and warm up the kernels, then use them.

    Returns the seconds this took. Raises ImportError without numba. Call it before the first
    reading (the mapper node does at start-up): a first compile takes seconds, a cached load
    well under one.
    """
    global _ACTIVE, _KERNELS
    if not _HAVE_NUMBA:
        raise ImportError('the compiled kernels need numba (pip install numba, or the '
                          'python3-numba package)')
    import time
    start = time.perf_counter()
    if _KERNELS is None:
        from occgrid_ism import _kernels_numba
        _KERNELS = _kernels_numba
    _ACTIVE = True
    _warm_up()
    return time.perf_counter() - start


def cdf_table():
    """Return the node table of the compiled normal CDF (built once)."""
    global _CDF_TABLE
    if _CDF_TABLE is None:
        _CDF_TABLE = _KERNELS.cdf_table()
    return _CDF_TABLE


def normal_cdf(x):
    """Phi of each of ``x`` by the compiled node table: within 3e-16 of scipy's ``ndtr``."""
    return _KERNELS.normal_cdf(x, cdf_table())


def fused_update(grid, cells, llr, observe=True, changed=None, run_shift=0):
    """
    Add ``llr`` to ``grid``'s log-odds of ``cells``, clamp, mark observed: one compiled pass.

    For :meth:`LogOddsGrid.update <occgrid_ism.grid.LogOddsGrid.update>` when the kernels are
    enabled; the same values (float32 add, then the clamps as float32). ``changed`` (bool, one
    flag per run of ``2 ** run_shift`` flat cells), if given, gets the runs of ``cells``
    marked, as the grid's publish cache needs. Returns False, the map unchanged, if ``llr``
    holds a non-finite value.
    """
    return _KERNELS.fused_update(grid.log_odds, grid.observed, cells,
                                 np.asarray(llr, dtype=np.float32), grid.log_odds_min,
                                 grid.log_odds_max, bool(observe),
                                 _NO_RUNS if changed is None else changed, int(run_shift))


_NO_RUNS = np.zeros(0, bool)


def kernels():
    """Return the compiled functions (the module :mod:`occgrid_ism._kernels_numba`)."""
    return _KERNELS


def _warm_up():
    """Run every kernel once on a small disc so that nothing compiles on a reading."""
    from occgrid_ism.footprint import FootprintDisc
    from occgrid_ism.ism import prepare_ism
    from occgrid_ism.sensor_model import SensorModel
    model = SensorModel(0.5, 0.9, 0.02, 0.01, 1.2, 0.05, 0.05, 1.0)
    disc = FootprintDisc(0.05, (0.5, 0.5), model.r_min, model.r_max)
    for yaw in (0.3, math.pi - 0.1):
        idx, count, mass = disc.sector_groups(yaw, model.fov / 2, 3, model)
        disc.flat_cells(idx, 100)
        from occgrid_ism.ism import IsmPlan
        plan = IsmPlan.sector_rings(model, disc.ring_range, count, mass, 0.01)
        plan.cell_llr(0.5, np.float32)
        fp = disc.footprint(yaw, model.fov / 2, 100)[0]
        prepare_ism(model, fp, 0.01).cell_llr(0.5, np.float32)


#: Set by ``OCCGRID_ISM_KERNELS=numba``: enable at the first use (not at import, which the
#: warm-up's own imports would make circular). Without numba that first use raises.
_WANTED = os.environ.get('OCCGRID_ISM_KERNELS', 'numpy') == 'numba'
