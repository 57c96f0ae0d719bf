"""The fusion grid and the mapper core."""

import math

import numpy as np
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.grid.dense import LogOddsGrid
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.ism.plan import sectoral_ism
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.model.sensor_model import SensorModel
import pytest


def test_update_adds_and_clamps_and_reset_clears():
    grid = LogOddsGrid(GridSpec(0.1, 4, 3))
    assert np.all(grid.occupancy_data() == -1)
    grid.update(np.array([0, 5]), np.array([0.5, -0.25]))
    assert grid.log_odds[0] == pytest.approx(0.5) and grid.log_odds[5] == pytest.approx(-0.25)
    for _ in range(100):
        grid.update(np.array([0, 5]), np.array([1.0, -1.0]))
    assert grid.probability().reshape(-1)[0] == pytest.approx(0.97, abs=1e-6)
    assert grid.probability().reshape(-1)[5] == pytest.approx(0.12, abs=1e-6)
    data = grid.occupancy_data()
    assert data.dtype == np.int8 and data[0] == 97 and data[5] == 12
    assert np.all(np.delete(data, [0, 5]) == -1)
    grid.reset()
    assert np.all(grid.occupancy_data() == -1) and np.all(grid.log_odds == 0)


def test_non_finite_update_changes_nothing():
    grid = LogOddsGrid(GridSpec(0.1, 4, 3))
    grid.update(np.array([1]), np.array([0.3]))
    before = grid.log_odds.copy()
    with pytest.raises(ValueError):
        grid.update(np.array([1, 2]), np.array([0.1, np.nan]))
    np.testing.assert_array_equal(grid.log_odds, before)
    assert not grid.observed[2]


@pytest.mark.parametrize('kwargs, name', [
    ({'resolution': 0.0, 'width': 3, 'height': 3}, 'resolution'),
    ({'resolution': 0.1, 'width': 0, 'height': 3}, 'width'),
    ({'resolution': 0.1, 'width': 3, 'height': 2.5}, 'height'),
    ({'resolution': 0.1, 'width': 3, 'height': 3, 'origin_x': math.inf}, 'origin_x'),
])
def test_grid_spec_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GridSpec(**kwargs)


def test_mapper_integrate_equals_footprint_plus_ism_plus_fusion():
    spec = GridSpec(0.05, 80, 120, -2.0, 0.0)
    model = SensorModel(math.radians(20), 0.9, 0.03, 0.01, 5.5, 0.05, 0.05, 5.0)
    mapper = OccupancyMapper(spec, ism='sectoral', sectors=3, prior=0.05)
    pose = (0.0, 0.1, math.pi / 2)
    expected = np.zeros(spec.size)
    fp = Footprint.from_grid(spec, pose, model)
    for z in (3.0, 3.05, math.inf):
        n = mapper.integrate(model, pose, z)
        assert n == len(fp)
        llr = sectoral_ism(model, fp, model.z_max if z == math.inf else z, 0.05, 3)
        expected[fp.cells] = np.clip(expected[fp.cells] + llr, logit(0.12), logit(0.97))
    np.testing.assert_allclose(mapper.grid.log_odds, expected, atol=1e-5)
    assert mapper.footprint(model, pose) is mapper.footprint(model, pose)
    with pytest.raises(ValueError, match='z='):
        mapper.integrate(model, pose, float('nan'))


@pytest.mark.parametrize('kwargs, name', [
    ({'ism': 'fast'}, 'ism'), ({'sectors': 0}, 'sectors'), ({'prior': 1.0}, 'prior'),
    ({'ring_width': -1.0}, 'ring_width'), ({'position_quantum': 0.1}, 'position_quantum'),
    ({'position_quantum': 1.5}, 'position_quantum'),
])
def test_mapper_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        OccupancyMapper(GridSpec(0.1, 3, 3), **kwargs)


def _lattice_pose(spec, pose, position_quantum=0.5):
    """Snap a position as the mapper's documented lattice does, computed independently here."""
    snapped = []
    for value, origin in zip(pose[:2], (spec.origin_x, spec.origin_y)):
        cells = (value - origin) / spec.resolution
        snapped.append(origin + round(cells / position_quantum) * position_quantum
                       * spec.resolution)
    return snapped[0], snapped[1], pose[2]


@pytest.mark.parametrize('seed', range(16))
def test_footprint_of_a_pose_is_that_of_its_lattice_point(seed):
    rng = np.random.default_rng(seed)
    spec = GridSpec(0.02, 400, 400, -4.0, -4.0)
    model = SensorModel(math.radians(rng.uniform(2, 120)), 0.9, 0.02, 0.01, 3.0, 0.05,
                        rng.uniform(0.0, 0.3), 2.5)
    # Yaws near +-pi make the FOV cross the disc's -x axis.
    yaw = rng.choice([rng.uniform(-7, 7), math.pi - 0.01, -math.pi + 0.02])
    pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), yaw)
    mapper = OccupancyMapper(spec)
    ours = mapper.footprint(model, pose)
    snapped = _lattice_pose(spec, pose)
    assert abs(snapped[0] - pose[0]) <= spec.resolution / 4 + 1e-12
    truth = Footprint.from_grid(spec, snapped, model)
    assert len(ours) > 100
    # Equal up to cells whose centre lies on the FOV's boundary to within rounding.
    differ = np.array(sorted(set(ours.cells.tolist()) ^ set(truth.cells.tolist())), int)
    cx = spec.origin_x + (differ % spec.width + 0.5) * spec.resolution - snapped[0]
    cy = spec.origin_y + (differ // spec.width + 0.5) * spec.resolution - snapped[1]
    r = np.hypot(cx, cy)
    off_axis = np.abs(np.array([math.remainder(a, 2 * math.pi)
                                for a in np.arctan2(cy, cx) - yaw]))
    on_boundary = ((np.abs(r - model.r_max) < 1e-9) | (np.abs(r - model.r_min) < 1e-9)
                   | (np.abs(off_axis - model.fov / 2) < 1e-9))
    assert np.all(on_boundary), differ[~on_boundary]
    if np.array_equal(ours.cells, truth.cells):
        np.testing.assert_array_equal(ours.ring, truth.ring)
        np.testing.assert_allclose(ours.bearing, truth.bearing, atol=1e-9)
        np.testing.assert_allclose(ours.cs_lo, truth.cs_lo, atol=1e-9)
        np.testing.assert_allclose(ours.cs_hi, truth.cs_hi, atol=1e-9)


@pytest.mark.parametrize('quantum, offsets', [(0.5, [0.0, 0.5]), (0.3, [0.0, 0.3, 0.6, 0.9]),
                                              (1.0, [0.0]), (0.0, [0.0])])
def test_prepared_discs_serve_every_pose_of_a_moving_sensor(monkeypatch, quantum, offsets):
    from occgrid_ism import mapping
    built = []

    class CountedDisc(mapping.FootprintDisc):
        def __init__(self, *args, **kwargs):
            built.append(args[1])
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(mapping, 'FootprintDisc', CountedDisc)
    spec = GridSpec(0.05, 200, 200, -5.0, -5.0)
    model = SensorModel(math.radians(20), 0.9, 0.02, 0.01, 2.5, 0.05, 0.05, 2.0)
    mapper = OccupancyMapper(spec, position_quantum=quantum)
    assert mapper.lattice_offsets() == pytest.approx(offsets)
    expected = 0 if quantum == 0.0 else len(offsets) ** 2
    assert mapper.prepare_discs(model) == expected == len(built)
    rng = np.random.default_rng(7)
    for _ in range(200):
        pose = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4))
        assert mapper.integrate(model, pose, rng.uniform(0.1, 2.0)) > 0
    assert len(built) == expected, 'a moving sensor built a disc after prepare_discs'


@pytest.mark.parametrize('seed', range(24))
def test_moving_sensor_reading_equals_sectoral_ism_of_its_footprint(seed):
    """
    The moving-sensor path (disc lookup, sector-ring table) against Footprint + ISM.

    The FOV stays on the map (from_grid leaves off-map cells out of the ISM, the mapper does
    not), and neither r_max nor the ring width is a multiple of the cell distances, so that no
    cell lies on a range boundary, where the two may round differently.
    """
    rng = np.random.default_rng(100 + seed)
    spec = GridSpec(0.02, 400, 400, -4.0, -4.0)
    model = SensorModel(math.radians(rng.uniform(2, 180)), 0.9, 0.02, 0.01, 2.6, 0.05,
                        rng.uniform(0.0, 0.3), 2.5037)
    # Yaws near +-pi make the FOV cross the disc's -x axis.
    yaw = rng.choice([rng.uniform(-7, 7), math.pi - 0.01, -math.pi + 0.02, math.pi])
    pose = _lattice_pose(spec, (rng.uniform(-1, 1), rng.uniform(-1, 1), yaw))
    sectors, prior = int(rng.integers(1, 17)), rng.choice([0.001, 0.05])
    z = float(rng.choice([rng.uniform(0.1, 2.5), math.inf]))
    mapper = OccupancyMapper(spec, sectors=sectors, prior=prior, ring_width=0.0213)
    assert mapper.integrate(model, pose, z) > 0
    fp = Footprint.from_grid(spec, pose, model, ring_width=0.0213)
    llr = sectoral_ism(model, fp, model.z_max if z == math.inf else z, prior, sectors)
    expected = np.zeros(spec.size)
    expected[fp.cells] = np.clip(llr, logit(0.12), logit(0.97))
    np.testing.assert_allclose(mapper.grid.log_odds, expected, rtol=0, atol=1e-5)


def test_zero_quanta_compute_every_pose_exactly():
    spec = GridSpec(0.02, 300, 300, -3.0, -3.0)
    model = SensorModel(math.radians(15), 0.9, 0.02, 0.01, 3.0, 0.05, 0.05, 2.5)
    mapper = OccupancyMapper(spec, position_quantum=0.0)
    pose = (0.0123, -0.0071, 0.777)
    np.testing.assert_array_equal(mapper.cells_in_view(model, pose),
                                  Footprint.from_grid(spec, pose, model).cells)


@pytest.mark.parametrize('position_quantum', [0.5, 0.0])
def test_map_edge_cuts_the_update_not_the_world(position_quantum):
    """A grid that is part of a bigger one gets the same evidence on the cells they share."""
    model = SensorModel(math.radians(25), 0.9, 0.02, 0.01, 3.0, 0.05, 0.05, 2.5)
    big = OccupancyMapper(GridSpec(0.02, 300, 300, -3.0, -3.0), prior=0.05,
                          position_quantum=position_quantum)
    small = OccupancyMapper(GridSpec(0.02, 100, 150, -1.0, -0.5), prior=0.05,
                            position_quantum=position_quantum)
    pose = (-0.9, 0.3, 0.4)                       # the FOV leaves the small grid on two sides
    for z in (1.2, 2.0, math.inf):
        big.integrate(model, pose, z)
        small.integrate(model, pose, z)
    shared = big.grid.log_odds.reshape(300, 300)[125:275, 100:200]
    np.testing.assert_allclose(small.grid.log_odds.reshape(150, 100), shared, atol=1e-6)
    assert np.count_nonzero(small.grid.observed) < np.count_nonzero(big.grid.observed)
    assert np.count_nonzero(small.grid.observed) > 1000


def test_cells_that_learnt_nothing_are_unknown_in_the_map():
    spec = GridSpec(0.05, 80, 120, -2.0, 0.0)
    model = SensorModel(math.radians(20), 0.9, 0.03, 0.01, 5.5, 0.05, 0.05, 5.0)
    mapper = OccupancyMapper(spec, prior=0.001)
    pose = (0.0, 0.1, math.pi / 2)
    mapper.integrate(model, pose, 2.0)
    fp = mapper.footprint(model, pose)
    data = mapper.grid.occupancy_data()[fp.cells]
    r = fp.ring_range[fp.ring]
    # Before the detection: free evidence, known; far behind it: shadowed, unknown.
    assert np.all(data[r < 1.7] >= 0) and np.all(data[r < 1.7] < 50)
    assert np.all(data[r > 3.0] == -1)
    assert np.all(mapper.grid.observed[fp.cells])
    assert not mapper.grid.known()[fp.cells][r > 3.0].any()


def _boundary_log_odds():
    """Float32 log-odds next to every rounding edge of ``rint(100 P)`` and of ``|x| >= 0.01``."""
    edges = logit((np.arange(100) + 0.5) / 100).astype(np.float32)
    edges = np.concatenate((edges, np.float32([0.01, -0.01, 0.0])))
    values = [edges]
    for steps in (1, 2, 3):
        for direction in (np.inf, -np.inf):
            moved = edges
            for _ in range(steps):
                moved = np.nextafter(moved, np.float32(direction))
            values.append(moved)
    return np.concatenate(values)


def _reference_occupancy(log_odds, observed):
    """Compute what the map published before chunking: float64 over the whole map at once."""
    p = 1.0 / (1.0 + np.exp(-log_odds.astype(float)))
    data = np.rint(100.0 * p).astype(np.int8)
    known = observed & (np.abs(log_odds) >= 0.01)
    data[~known] = -1
    return data, known, p


@pytest.mark.parametrize('chunk', [1, 7, 1000, 1 << 18])
def test_chunked_conversions_equal_the_whole_map_computation(monkeypatch, chunk):
    from occgrid_ism.grid import dense as grid_module
    monkeypatch.setattr(grid_module, 'CHUNK_CELLS', chunk)
    spec = GridSpec(0.05, 53, 37)
    grid = LogOddsGrid(spec)
    rng = np.random.default_rng(chunk)
    boundary = _boundary_log_odds()
    values = rng.uniform(grid.log_odds_min, grid.log_odds_max, spec.size).astype(np.float32)
    values[:boundary.size] = boundary
    values[-200:] = rng.uniform(-0.02, 0.02, 200)
    order = rng.permutation(spec.size)
    grid.log_odds[:] = values[order]
    grid.observed[:] = rng.random(spec.size) < 0.7
    data, known, p = _reference_occupancy(grid.log_odds, grid.observed)
    # The boundary cells do round both ways, and the known edge cuts both ways.
    near = grid.observed[np.argsort(order)[:boundary.size]]
    assert near.sum() > 100
    assert len(set(data.tolist())) > 90
    np.testing.assert_array_equal(grid.occupancy_data(), data)
    np.testing.assert_array_equal(grid.known(), known)
    np.testing.assert_array_equal(grid.probability(), p.reshape(spec.height, spec.width))
    assert grid.occupancy_data().dtype == np.int8 and grid.known().dtype == bool
    rows = slice(5 * spec.width, 17 * spec.width)
    np.testing.assert_array_equal(grid.occupancy_data(rows), data[rows])
    np.testing.assert_array_equal(grid.occupancy_data(slice(3, 4)), data[3:4])


def test_rounding_edges_in_the_test_are_edges():
    """The boundary values straddle the edges: neighbours round to different values."""
    edges = logit((np.arange(100) + 0.5) / 100).astype(np.float32)
    below = np.nextafter(edges, np.float32(-np.inf))
    above = np.nextafter(edges, np.float32(np.inf))
    straddle = (_reference_occupancy(np.nextafter(below, np.float32(-np.inf)),
                                     np.ones(100, bool))[0]
                != _reference_occupancy(np.nextafter(above, np.float32(np.inf)),
                                        np.ones(100, bool))[0])
    assert straddle.sum() > 80
    tiny = np.float32([np.nextafter(np.float32(0.01), np.float32(0)), np.float32(0.01)])
    assert list(_reference_occupancy(tiny, np.ones(2, bool))[1]) == [False, True]


@pytest.mark.parametrize('chunk', [7, 1 << 18])
def test_published_data_is_the_conversion_to_the_bit_and_converts_changed_runs(monkeypatch,
                                                                               chunk):
    from occgrid_ism.grid import dense as grid_module
    monkeypatch.setattr(grid_module, 'CHUNK_CELLS', chunk)
    spec = GridSpec(0.05, 53, 37)
    grid = LogOddsGrid(spec)
    rng = np.random.default_rng(chunk)
    boundary = _boundary_log_odds()
    values = rng.uniform(grid.log_odds_min, grid.log_odds_max, spec.size).astype(np.float32)
    values[:boundary.size] = boundary
    grid.log_odds[:] = values[rng.permutation(spec.size)]
    grid.observed[:] = rng.random(spec.size) < 0.7
    data = grid.published_data()                  # made from what the map holds
    assert bytes(data) == _reference_occupancy(grid.log_odds, grid.observed)[0].tobytes()
    assert grid.published_data() is data and grid.converted_cells == 0
    for _ in range(5):
        cells = rng.choice(spec.size, 40, replace=False)
        grid.update(cells, rng.normal(0.0, 2.0, cells.size))
        runs = set((cells // 64).tolist())
        assert bytes(grid.published_data()) == _reference_occupancy(
            grid.log_odds, grid.observed)[0].tobytes()
        assert grid.converted_cells == sum(min(64, spec.size - 64 * r) for r in runs)
    grid.reset()
    assert set(bytes(grid.published_data())) == {255} and grid.converted_cells == 0
