"""The mapper core: one reading in, the grid updated (footprint, ISM, fusion, lattice, edges)."""

import math

import numpy as np
from occgrid_ism import kernels
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.ism.plan import sectoral_ism
from occgrid_ism.mapping import enable_kernels, OccupancyMapper
from occgrid_ism.model.sensor_model import SensorModel
import pytest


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


@pytest.mark.skipif(not kernels.available(), reason='numba is not installed')
def test_enabled_kernels_give_the_numpy_map_of_every_kind_of_reading():
    model = SensorModel(math.radians(25), 0.9, 0.02, 0.01, 3.2, 0.05, 0.05, 3.0)
    rng = np.random.default_rng(3)
    poses = [(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi))
             for _ in range(12)]
    readings = [(pose, z) for pose in poses for z in (rng.uniform(0.3, 2.8), math.inf)]
    maps = {}
    try:
        for path in ('numpy', 'numba'):
            if path == 'numba':
                assert enable_kernels() > 0.0 and kernels.enabled()
            for ism in ('sectoral', 'exact'):
                for storage in ('dense', 'tiled'):
                    mapper = OccupancyMapper(GridSpec(0.05, 120, 120, -3.0, -3.0), ism=ism,
                                             prior=0.01, storage=storage, tile_size=16)
                    for pose, z in readings:
                        mapper.integrate(model, pose, z)
                    maps[path, ism, storage] = mapper.probability()
    finally:
        kernels.disable()
    for ism in ('sectoral', 'exact'):
        for storage in ('dense', 'tiled'):
            numpy_map = maps['numpy', ism, storage]
            assert (np.abs(numpy_map - 0.5) > 0.01).sum() > 500
            np.testing.assert_allclose(maps['numba', ism, storage], numpy_map, atol=1e-5)


@pytest.mark.skipif(not kernels.available(), reason='numba is not installed')
def test_after_enable_kernels_no_reading_compiles_a_kernel():
    from occgrid_ism.kernels import _numba
    import numba
    try:
        enable_kernels()
        dispatchers = {name: f for name, f in vars(_numba).items()
                       if isinstance(f, numba.core.registry.CPUDispatcher)}
        assert {'fused_update', 'sector_table', 'cells_plan', 'cell_edges'} <= set(dispatchers)
        compiled = {name: len(f.signatures) for name, f in dispatchers.items()}
        # Another model, resolution, prior and map than the warm-up's.
        model = SensorModel(math.radians(15), 0.95, 0.03, 0.02, 5.5, 0.1, 0.08, 5.0)
        for ism in ('sectoral', 'exact'):
            for storage in ('dense', 'tiled'):
                mapper = OccupancyMapper(GridSpec(0.02, 700, 500, -7.0, -5.0), ism=ism,
                                         sectors=5, prior=0.002, storage=storage)
                for yaw in (-2.0, 0.4, 3.0):
                    for z in (1.7, math.inf):
                        assert mapper.integrate(model, (0.013, -0.4, yaw), z) > 0
        assert {name: len(f.signatures) for name, f in dispatchers.items()} == compiled
    finally:
        kernels.disable()
