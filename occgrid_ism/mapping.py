"""One reading in, the fused grid updated: footprint, ISM, fusion (the mapper's core)."""

from collections import OrderedDict
import math

from occgrid_ism.footprint import Footprint
from occgrid_ism.grid import LogOddsGrid
from occgrid_ism.ism import exact_ism, prepare_ism, sectoral_ism

__all__ = ['OccupancyMapper', 'DEFAULT_PRIOR', 'ISM_KINDS']

#: ISM prior ``P(o(c))`` of a cell before looking, chosen by measurement against ground truth
#: (EVALUATION.md): a realistic obstacle density at centimetre cells, not "unknown".
DEFAULT_PRIOR = 0.02

ISM_KINDS = ('sectoral', 'exact')


class _View:
    """A footprint with its prepared ISM, and the map generation its cells were marked in."""

    __slots__ = ('footprint', 'plan', 'generation')

    def __init__(self, footprint, plan):
        self.footprint = footprint
        self.plan = plan
        self.generation = -1


class OccupancyMapper:
    """
    Fuse nearest-target range readings into a log-odds occupancy grid.

    Parameters
    ----------
    grid_spec : GridSpec
    ism : {'sectoral', 'exact'}
    sectors : int
        ``B`` of the sectoral ISM (eq 30); unused by the exact ISM.
    prior : float
        ISM prior ``P(o(c))`` in (0, 1).
    clamp_min, clamp_max : float
        Probability clamps of the fused map.
    ring_width : float, optional
        Range-bin width of the footprints, metres; defaults to the grid resolution.
    cache_size : int
        Footprints kept for reuse: a fixed sensor pays its geometry once.

    Examples
    --------
    >>> from occgrid_ism.grid import GridSpec
    >>> from occgrid_ism.sensor_model import SensorModel
    >>> mapper = OccupancyMapper(GridSpec(0.05, 100, 100))
    >>> model = SensorModel(0.26, 0.95, 0.02, 0.01, 4.0, 0.05, 0.05, 4.0)
    >>> mapper.integrate(model, (0.1, 2.5, 0.0), 2.0) > 0
    True

    """

    def __init__(self, grid_spec, ism='sectoral', sectors=3, prior=DEFAULT_PRIOR,
                 clamp_min=0.12, clamp_max=0.97, ring_width=None, cache_size=256):
        if ism not in ISM_KINDS:
            raise ValueError(f'ism={ism!r} must be one of {ISM_KINDS}')
        if int(sectors) != sectors or not 1 <= int(sectors) <= 1024:
            raise ValueError(f'sectors={sectors!r} must be an integer in [1, 1024]')
        if not 0.0 < float(prior) < 1.0:
            raise ValueError(f'prior={prior!r} must lie in the open interval (0, 1)')
        if ring_width is not None and not (math.isfinite(ring_width) and ring_width > 0.0):
            raise ValueError(f'ring_width={ring_width!r} must be a positive number of metres')
        self.spec = grid_spec
        self.grid = LogOddsGrid(grid_spec, clamp_min, clamp_max)
        self.ism = ism
        self.sectors = int(sectors)
        self.prior = float(prior)
        self.ring_width = None if ring_width is None else float(ring_width)
        self._cache_size = int(cache_size)
        self._footprints = OrderedDict()

    def footprint(self, model, pose):
        """Return the footprint of ``model`` at ``pose`` ``(x, y, yaw)``, cached."""
        return self._view(model, pose).footprint

    def _view(self, model, pose):
        """Return the cached footprint and ISM plan of ``model`` at ``pose``."""
        key = (model.key(), pose[0], pose[1], pose[2])
        view = self._footprints.get(key)
        if view is None:
            pose = tuple(float(v) for v in pose)
            fp = Footprint.from_grid(self.spec, pose, model, self.ring_width)
            sectors = None if self.ism == 'exact' else self.sectors
            plan = prepare_ism(model, fp, self.prior, sectors) if len(fp) else None
            view = _View(fp, plan)
            self._footprints[key] = view
            if len(self._footprints) > self._cache_size:
                self._footprints.popitem(last=False)
        elif self._cache_size > 1:
            self._footprints.move_to_end(key)
        return view

    def inverse_model(self, model, footprint, z):
        """Per-cell log-likelihood ratio of reading ``z`` (``+Inf`` is a miss at ``z_max``)."""
        if z == math.inf:
            z = model.z_max
        if self.ism == 'exact':
            return exact_ism(model, footprint, z, self.prior)
        return sectoral_ism(model, footprint, z, self.prior, self.sectors)

    def integrate(self, model, pose, z):
        """
        Fuse one reading ``z`` of a sensor ``model`` at ``pose``.

        Returns
        -------
        int
            Number of cells updated (0 when the FOV misses the grid).

        """
        z = float(z)
        if z == math.inf:
            z = model.z_max
        elif not math.isfinite(z):
            raise ValueError(f'z={z!r} is not a reading (NaN and -Inf carry no evidence)')
        view = self._view(model, pose)
        if view.plan is None:
            return 0
        llr = view.plan.bind(model).cell_llr(z)
        grid = self.grid
        # A footprint's cells need marking observed once per map generation, not per reading.
        self.grid.update(view.footprint.cells, llr, observe=view.generation != grid.generation)
        view.generation = grid.generation
        return view.plan.n_cells

    def reset(self):
        """Clear the grid (footprints stay cached: the geometry did not change)."""
        self.grid.reset()

    def probability(self):
        """Fused occupancy probability, shape (height, width)."""
        return self.grid.probability()

    def cells_in_view(self, model, pose):
        """Flat indices of the cells a reading at ``pose`` would update."""
        return self.footprint(model, pose).cells.copy()
