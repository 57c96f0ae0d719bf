"""Property test: arbitrary Range field values never raise and keep the map finite and clamped."""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
from occgrid_ism.grid import GridSpec
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.nodes.conversions import classify_range
from occgrid_ism.sensors import preset

SPEC = GridSpec(0.05, 60, 80, -1.5, 0.0)
FLOATS = st.floats(width=32, allow_nan=True, allow_infinity=True, allow_subnormal=True)


def fuse(mapper, value, fov, lo, hi):
    """Do what ism_mapper does with one generic Range (fov from the message)."""
    if not (math.isfinite(fov) and 0.0 < fov <= math.pi):
        return 'bad_fov'
    kind, z = classify_range(value, lo, hi)
    if kind == 'drop':
        return z
    try:
        model = preset('generic').model(fov, lo, hi)
        mapper.integrate(model, (0.0, 0.05, math.pi / 2), math.inf if kind == 'miss' else z)
    except ValueError:
        return 'rejected'
    return kind


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(FLOATS, FLOATS, FLOATS, FLOATS), min_size=1, max_size=6))
def test_arbitrary_range_fields_never_break_the_map(readings):
    mapper = OccupancyMapper(SPEC, prior=0.05)
    for value, fov, lo, hi in readings:
        before = mapper.grid.log_odds.copy()
        outcome = fuse(mapper, float(value), float(fov), float(lo), float(hi))
        if outcome not in ('hit', 'miss'):
            np.testing.assert_array_equal(mapper.grid.log_odds, before)
        assert np.all(np.isfinite(mapper.grid.log_odds))
        assert mapper.grid.log_odds.min() >= mapper.grid.log_odds_min - 1e-6
        assert mapper.grid.log_odds.max() <= mapper.grid.log_odds_max + 1e-6
