"""Both grid storages keep the storage contract, judged by a numpy reference of the fusion."""

import numpy as np
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.grid.dense import LogOddsGrid
from occgrid_ism.grid.storage import LogOddsStorage
from occgrid_ism.grid.tiles import TiledLogOddsGrid
import pytest

SPEC = GridSpec(0.1, 37, 21, -1.0, 2.0)
CLAMPS = (0.12, 0.97)

STORAGES = {
    'dense': lambda: LogOddsGrid(SPEC, *CLAMPS),
    'tiled': lambda: TiledLogOddsGrid(SPEC, *CLAMPS, tile_size=8),
}


class Reference:
    """The fusion rule written out: float32 sums clamped, marks, in published (row) order."""

    def __init__(self):
        self.log_odds = np.zeros(SPEC.size, np.float32)
        self.observed = np.zeros(SPEC.size, bool)
        self.lo, self.hi = (np.float32(v) for v in logit(np.array(CLAMPS)))

    def update(self, rows, llr, observe=True):
        self.log_odds[rows] = np.clip(self.log_odds[rows] + llr.astype(np.float32),
                                      self.lo, self.hi)
        if observe:
            self.observed[rows] = True

    def probability(self):
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))

    def known(self):
        return self.observed & (np.abs(self.log_odds) >= 0.01)


def _readings(seed, count=40):
    """Yield ``(gx, gy, llr)``: distinct cells of a random patch and their ratios."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(1, 60))
        flat = rng.choice(SPEC.size, n, replace=False)
        llr = rng.normal(0.0, 1.5, n)
        llr[rng.random(n) < 0.1] = 0.0                  # in view, learning nothing
        yield flat % SPEC.width, flat // SPEC.width, llr


def _cells(grid, gx, gy):
    return gy * grid.stride + gx


@pytest.fixture(params=sorted(STORAGES))
def grid(request):
    return STORAGES[request.param]()


def test_the_storage_is_a_log_odds_storage(grid):
    assert isinstance(grid, LogOddsStorage)
    assert grid.spec == SPEC and grid.stride >= SPEC.width
    assert (grid.log_odds_min, grid.log_odds_max) == pytest.approx(tuple(logit(np.array(CLAMPS))))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_updates_equal_the_reference_fusion(grid, seed):
    ref = Reference()
    for k, (gx, gy, llr) in enumerate(_readings(seed)):
        cells = _cells(grid, gx, gy)
        if k % 3 == 0:
            grid.update(cells, llr, where=grid.locate(cells))
        else:
            grid.update(cells, llr)
        ref.update(gy * SPEC.width + gx, llr)
    published = np.frombuffer(grid.published_data(), np.int8).copy()
    assert grid.converted_cells > 0
    grid.published_data()
    assert grid.converted_cells == 0                     # nothing changed since
    np.testing.assert_allclose(grid.probability().ravel(),
                               np.where(ref.observed, ref.probability(), 0.5), atol=1e-6)
    assert np.array_equal(grid.known(), ref.known())
    assert grid.count_observed() == ref.observed.sum()
    p = grid.probability().ravel()
    expected = np.where(grid.known(), np.rint(100.0 * p), -1).astype(np.int8)
    assert np.array_equal(published, expected)
    assert np.array_equal(grid.occupancy_data(), expected)
    rows = slice(3 * SPEC.width, 9 * SPEC.width)
    assert np.array_equal(grid.occupancy_data(rows), expected[rows])


def test_a_non_finite_ratio_changes_nothing(grid):
    gx, gy, llr = next(_readings(5))
    cells = _cells(grid, gx, gy)
    grid.update(cells, llr)
    before = (grid.probability().copy(), grid.known().copy(), grid.count_observed())
    bad = llr.copy()
    bad[len(bad) // 2] = np.nan
    with pytest.raises(ValueError, match='non-finite'):
        grid.update(cells, bad)
    after = (grid.probability(), grid.known(), grid.count_observed())
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    assert before[2] == after[2]


def test_observe_false_leaves_marks_and_reset_forgets_everything(grid):
    gx, gy, llr = next(_readings(7))
    cells = _cells(grid, gx, gy)
    grid.update(cells, np.full(len(cells), 2.0), observe=False)
    assert grid.count_observed() == 0 and not grid.known().any()
    grid.update(cells, llr)
    assert grid.count_observed() == len(cells)
    generation = grid.generation
    grid.reset()
    assert grid.generation > generation
    assert grid.count_observed() == 0 and not grid.known().any()
    assert np.all(grid.probability() == 0.5)
    assert np.all(np.frombuffer(grid.published_data(), np.int8) == -1)
    assert set(grid.memory()) >= {'cells', 'cache'}
