"""The dense fusion grid: updates, clamps, conversions, the publish cache."""

import math

import numpy as np
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.grid.dense import LogOddsGrid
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
