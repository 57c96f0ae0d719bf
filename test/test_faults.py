"""Extreme input to the mapper core: poses far off the map, readings too large to compute."""

import math

import numpy as np
from occgrid_ism import mapping
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.ism.plan import sectoral_ism
from occgrid_ism.mapping import OccupancyMapper, ReadingDropped
from occgrid_ism.model.presets import preset
from occgrid_ism.model.sensor_model import SensorModel
import pytest

SPEC = GridSpec(0.02, 200, 150, -2.0, -1.0)              # 4 m x 3 m: x in [-2, 2], y in [-1, 2]
MODEL = SensorModel(math.radians(20), 0.9, 0.02, 0.01, 3.0, 0.05, 0.05, 2.5)


def _unchanged(mapper, log_odds, observed):
    np.testing.assert_array_equal(mapper.grid.log_odds, log_odds)
    np.testing.assert_array_equal(mapper.grid.observed, observed)


def _fused_mapper(position_quantum):
    mapper = OccupancyMapper(SPEC, prior=0.05, position_quantum=position_quantum)
    assert mapper.integrate(MODEL, (0.0, 0.0, 0.5), 1.5) > 0
    return mapper, mapper.grid.log_odds.copy(), mapper.grid.observed.copy()


@pytest.mark.parametrize('position_quantum', [0.5, 0.0])
@pytest.mark.parametrize('pose', [(1e20, 0.0, 0.0), (-1e300, 0.5, 1.0), (0.0, 1e300, -1.0),
                                  (1e308, -1e308, 0.0), (-1e20, 1e20, math.pi)])
def test_a_pose_far_off_the_map_is_dropped_as_off_map(position_quantum, pose):
    mapper, log_odds, observed = _fused_mapper(position_quantum)
    with pytest.raises(ReadingDropped) as info:
        mapper.integrate(MODEL, pose, 1.0)
    assert info.value.reason == 'off_map'
    assert isinstance(info.value, ValueError)
    assert 'r_max' in str(info.value)
    _unchanged(mapper, log_odds, observed)


@pytest.mark.parametrize('position_quantum', [0.5, 0.0])
@pytest.mark.parametrize('side', ['left', 'top', 'corner'])
def test_reach_decides_between_dropped_and_fused(position_quantum, side):
    """Just beyond ``r_max`` plus the one-cell margin: off_map; just within ``r_max``: fused."""
    res, r = SPEC.resolution, MODEL.r_max
    x_lo, y_hi = SPEC.origin_x, SPEC.origin_y + SPEC.height * res
    # Unit vector from the map's edge (or its top-left corner) out to the sensor.
    out = {'left': (-1.0, 0.0), 'top': (0.0, 1.0), 'corner': (-math.sqrt(0.5), math.sqrt(0.5))}
    ux, uy = out[side]
    base = {'left': (x_lo, 0.5), 'top': (0.0, y_hi), 'corner': (x_lo, y_hi)}[side]
    yaw = math.atan2(-uy, -ux)                  # facing the map
    mapper, log_odds, observed = _fused_mapper(position_quantum)

    beyond = r + res + 1e-6
    with pytest.raises(ReadingDropped) as info:
        mapper.integrate(MODEL, (base[0] + beyond * ux, base[1] + beyond * uy, yaw), 1.0)
    assert info.value.reason == 'off_map'
    _unchanged(mapper, log_odds, observed)

    # Within the margin but beyond r_max of every cell centre: nothing to update, no drop.
    margin = r + 0.9 * res
    assert mapper.integrate(MODEL, (base[0] + margin * ux, base[1] + margin * uy, yaw),
                            math.inf) == 0
    _unchanged(mapper, log_odds, observed)

    within = r - 3.0 * res
    n = mapper.integrate(MODEL, (base[0] + within * ux, base[1] + within * uy, yaw), r - res)
    assert n > 0
    # Fused: its cells are marked observed (their evidence, this far behind the near rings of
    # a 0.05 prior, rounds to nothing).
    assert np.count_nonzero(mapper.grid.observed & ~observed) == n


def test_a_non_finite_pose_stays_a_plain_value_error():
    mapper, log_odds, observed = _fused_mapper(0.5)
    for pose in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)):
        with pytest.raises(ValueError, match='finite') as info:
            mapper.integrate(MODEL, pose, 1.0)
        assert type(info.value) is ValueError
    _unchanged(mapper, log_odds, observed)


@pytest.mark.parametrize('position_quantum', [0.5, 0.0])
@pytest.mark.parametrize('turns', [1e17, -1e20, 12345678901234567.0])
def test_a_yaw_of_many_turns_is_the_yaw_it_points_at(position_quantum, turns):
    """Finite yaws so large that ``yaw +- fov / 2 == yaw`` still point the FOV somewhere."""
    pose = (0.1, 0.2, turns)
    same = (0.1, 0.2, math.remainder(turns, 2.0 * math.pi))
    a = OccupancyMapper(SPEC, position_quantum=position_quantum)
    b = OccupancyMapper(SPEC, position_quantum=position_quantum)
    assert a.integrate(MODEL, pose, 1.2) == b.integrate(MODEL, same, 1.2) > 500
    np.testing.assert_array_equal(a.grid.log_odds, b.grid.log_odds)
    fp = Footprint.from_grid(SPEC, pose, MODEL)
    np.testing.assert_array_equal(fp.cells, Footprint.from_grid(SPEC, same, MODEL).cells)


class _NoGeometry:
    """Replaces the footprint builders: a dropped reading must not reach them."""

    def __init__(self, monkeypatch):
        self.calls = 0

        def refuse(*args, **kwargs):
            self.calls += 1
            raise AssertionError('geometry computed for a reading that should be dropped')

        monkeypatch.setattr(mapping, 'FootprintDisc', refuse)
        monkeypatch.setattr(mapping.Footprint, 'from_grid', refuse)


@pytest.mark.parametrize('position_quantum', [0.5, 0.0])
@pytest.mark.parametrize('ism', ['sectoral', 'exact'])
def test_a_1000_m_reading_on_a_4_m_map_is_dropped_before_any_geometry(monkeypatch, ism,
                                                                      position_quantum):
    spec = GridSpec(0.05, 80, 80, -2.0, -2.0)
    mapper = OccupancyMapper(spec, ism=ism, position_quantum=position_quantum)
    model = preset('generic').model(0.5, 0.0, 1000.0)
    guard = _NoGeometry(monkeypatch)
    for z in (500.0, math.inf):
        with pytest.raises(ReadingDropped) as info:
            mapper.integrate(model, (0.0, 0.0, 0.3), z)
        assert info.value.reason == 'too_large'
        message = str(info.value)
        needed = Footprint.cells_bound(spec.resolution, model.fov, model.r_max)
        assert f'{needed:,}' in message and f'{mapping.MAX_CELLS_PER_READING:,}' in message
    assert guard.calls == 0
    assert not mapper.grid.observed.any() and not mapper.grid.log_odds.any()


def test_the_budget_is_the_bound_on_cells_of_the_footprint():
    """Just over the budget: dropped; at it: fused, with no more cells than it."""
    model = SensorModel(math.radians(30), 0.9, 0.02, 0.01, 2.0, 0.05, 0.0, 1.9)
    bound = Footprint.cells_bound(SPEC.resolution, model.fov, model.r_max)
    pose = (-1.0, 0.5, 0.0)
    over = OccupancyMapper(SPEC, ism='exact', max_cells_per_reading=bound - 1)
    with pytest.raises(ReadingDropped, match=f'{bound - 1:,}'):
        over.integrate(model, pose, 1.0)
    at = OccupancyMapper(SPEC, ism='exact', max_cells_per_reading=bound)
    n = at.integrate(model, pose, 1.0)
    assert 0 < n <= len(at.footprint(model, pose)) <= bound


@pytest.mark.parametrize('seed', range(40))
def test_cells_bound_holds_for_every_footprint(seed):
    rng = np.random.default_rng(seed)
    res = float(rng.choice([0.01, 0.02, 0.05, 0.1]))
    r_max = float(rng.uniform(0.05, 3.0))
    fov = float(rng.choice([rng.uniform(1e-4, math.pi), math.pi, 1e-4]))
    model = SensorModel(fov, 0.9, 0.02, 0.01, r_max + 0.1, 0.05, 0.0, r_max)
    size = int(math.ceil(2 * r_max / res)) + 4
    spec = GridSpec(res, size, size, -size * res / 2, -size * res / 2)
    pose = (rng.uniform(-res, res), rng.uniform(-res, res), rng.uniform(-4, 4))
    fp = Footprint.from_grid(spec, pose, model)
    assert len(fp) <= Footprint.cells_bound(res, fov, r_max)
    # Not loose by more than the perimeter terms: the sector's area in cells is most of it.
    assert Footprint.cells_bound(res, fov, r_max) <= (0.5 * fov * (r_max / res + 2) ** 2
                                                      + 4 * (r_max / res + 3) + 1)


def test_a_window_wider_than_a_grid_side_is_too_large():
    """A hair-thin FOV of long range is cheap in cells but not in window rows."""
    mapper = OccupancyMapper(GridSpec(0.1, 40, 40), position_quantum=0.0)
    model = SensorModel(1e-9, 0.9, 0.02, 0.0, 9000.0, 0.05, 0.0, 9000.0)
    assert Footprint.cells_bound(0.1, model.fov, model.r_max) < mapping.MAX_CELLS_PER_READING
    with pytest.raises(ReadingDropped, match='a side') as info:
        mapper.integrate(model, (1.0, 1.0, 0.0), 5.0)
    assert info.value.reason == 'too_large'


def test_a_10_m_reading_is_unaffected_by_the_budget():
    spec = GridSpec(0.05, 240, 240, -6.0, -1.0)
    model = preset('paper').model()
    assert model.r_max == 10.0
    mapper = OccupancyMapper(spec, prior=0.01)
    pose = (0.0, -0.5, math.pi / 2)
    assert (Footprint.cells_bound(spec.resolution, model.fov, model.r_max)
            < mapper.max_cells_per_reading)
    # The pose is on a cell corner (the lattice): from_grid on a window around the map, whose
    # cells are the map's moved by (180, 290), gives the ISM's footprint beyond the map too.
    fp = Footprint.from_grid(GridSpec(0.05, 600, 600, -15.0, -15.5), pose, model)
    z = 4.0
    n = mapper.integrate(model, pose, z)
    llr = sectoral_ism(model, fp, z, 0.01, 3)
    gx = fp.cells % 600 - 180
    gy = fp.cells // 600 - 290
    on = (gx >= 0) & (gx < 240) & (gy >= 0) & (gy < 240)
    assert n == on.sum() > 1000
    expected = np.zeros(spec.size)
    expected[(gy * 240 + gx)[on]] = np.clip(llr[on], logit(0.12), logit(0.97))
    np.testing.assert_allclose(mapper.grid.log_odds, expected, rtol=0, atol=1e-5)


def test_cached_views_hold_a_bounded_number_of_cells(monkeypatch):
    """A fixed generic sensor whose every message gives another range cannot fill memory."""
    monkeypatch.setattr(mapping, 'MAX_CACHED_VIEW_CELLS', 6_000)
    mapper = OccupancyMapper(SPEC, ism='exact', position_quantum=0.0)
    pose = (0.0, 0.0, 0.5)
    sizes = []
    for k in range(12):
        model = preset('generic').model(0.6, 0.0, 1.5 + 0.01 * k)
        for _ in range(2):                       # kept from a pose's second reading on
            mapper.integrate(model, pose, 1.0)
        sizes.append(len(mapper.footprint(model, pose)))
        held = sum(len(view.on_grid) if view.on_grid is not None else len(view.cells)
                   for view in mapper._views.values())
        assert held <= 6_000 or len(mapper._views) == 1
    assert min(sizes) > 1500
    assert 1 < len(mapper._views) < 12
    # The newest stay, and give the same evidence as a fresh mapper's.
    fresh = OccupancyMapper(SPEC, ism='exact', position_quantum=0.0)
    model = preset('generic').model(0.6, 0.0, 1.5 + 0.01 * 11)
    assert mapper.footprint(model, pose) is mapper.footprint(model, pose)
    np.testing.assert_array_equal(mapper.cells_in_view(model, pose),
                                  fresh.cells_in_view(model, pose))
