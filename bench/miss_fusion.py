"""
Local variants of how OccupancyMapper fuses a missed detection (``+Inf``), for measurement.

The package fuses a miss as a reading at ``z_max`` through the same ISM and prior as a
detection. The variants below patch that in this process only (``with fusion(name):``), to
measure what a change to the fusion would do without editing the package:

- ``fuse``: the package as it is.
- ``drop``: a miss is not fused (nav2 RangeSensorLayer's default, ``clear_on_max_reading:
  false``).
- ``density:R``: a miss is fused with the ISM prior of density ``R`` per square metre
  (``occgrid_ism.model.prior``), a detection with the mapper's own prior. The larger ``R``, the
  more the ISM explains a miss by a nearer target that was missed, and the less free space it
  clears far away. Both go into the same grid.
- ``spacing:D``: a miss is fused only if no miss of the same sensor model was fused before
  from the same bin of ``D`` metres by ``D`` metres and half a FOV of heading (readings from
  nearly the same pose are not independent evidence); the others are dropped.
- ``bound:B``: each cell's log-likelihood ratio of a miss is bounded below by ``-B``.
- ``octomap``: every reading's cell log-likelihood ratios are bounded to
  ``[logit 0.4, logit 0.7]``, OctoMap's default miss and hit probabilities.
"""

import contextlib
import math
import weakref

import numpy as np
from occgrid_ism.ism import plan as ism_module
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.prior import prior_for_resolution

__all__ = ['VARIANTS', 'fusion', 'parse_variant']

VARIANTS = ('fuse', 'drop', 'density:R', 'spacing:D', 'bound:B', 'octomap')

OCTOMAP_BOUNDS = (math.log(0.4 / 0.6), math.log(0.7 / 0.3))


def parse_variant(text):
    """Return ``(kind, value)`` of a variant name; raise ValueError naming it if unknown."""
    kind, _, value = str(text).partition(':')
    if kind in ('fuse', 'drop', 'octomap') and not value:
        return kind, None
    if kind in ('density', 'spacing', 'bound'):
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if math.isfinite(number) and number > 0.0:
            return kind, number
    raise ValueError(f'fusion variant {text!r} is not one of {", ".join(VARIANTS)} '
                     '(R, D, B: positive numbers)')


@contextlib.contextmanager
def fusion(name):
    """Patch OccupancyMapper (and the ISM plans) with variant ``name`` while inside."""
    kind, value = parse_variant(name)
    if kind == 'fuse':
        yield
        return
    integrate = OccupancyMapper.integrate
    cell_llr = ism_module.IsmPlan.cell_llr
    state = {'miss': False}
    miss_mappers = weakref.WeakKeyDictionary()
    miss_bins = weakref.WeakKeyDictionary()

    def patched_integrate(self, model, pose, z):
        miss = float(z) == math.inf
        if miss and kind == 'drop':
            return 0
        if miss and kind == 'spacing':
            bins = miss_bins.setdefault(self, set())
            key = (model.key(), math.floor(pose[0] / value), math.floor(pose[1] / value),
                   math.floor(pose[2] / (model.fov / 2.0)))
            if key in bins:
                return 0
            bins.add(key)
        if miss and kind == 'density':
            other = miss_mappers.get(self)
            if other is None:
                other = OccupancyMapper(
                    self.spec, ism=self.ism, sectors=self.sectors,
                    prior=prior_for_resolution(self.spec.resolution, value),
                    ring_width=self.ring_width, position_quantum=self.position_quantum)
                other.grid = self.grid               # the same map, another prior
                miss_mappers[self] = other
            return integrate(other, model, pose, z)
        state['miss'] = miss
        try:
            return integrate(self, model, pose, z)
        finally:
            state['miss'] = False

    def patched_cell_llr(self, z, dtype=np.float64):
        llr = cell_llr(self, z, dtype)
        if kind == 'bound' and state['miss']:
            return np.maximum(llr, -value).astype(dtype, copy=False)
        if kind == 'octomap':
            return np.clip(llr, *OCTOMAP_BOUNDS).astype(dtype, copy=False)
        return llr

    OccupancyMapper.integrate = patched_integrate
    ism_module.IsmPlan.cell_llr = patched_cell_llr
    try:
        yield
    finally:
        OccupancyMapper.integrate = integrate
        ism_module.IsmPlan.cell_llr = cell_llr
