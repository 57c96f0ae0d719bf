"""A rolling window that follows the robot, against a large fixed grid fed the same readings."""

import math

import numpy as np
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.grid.dense import LogOddsGrid
from occgrid_ism.mapping import OccupancyMapper
from occgrid_ism.sim.robot import BasePose, PathFollower, ring_from_description, Robot
from occgrid_ism.sim.scene import Scene
import pytest

RES = 0.0625                      # exact in binary: window origins are exact multiples
BIG = GridSpec(RES, 640, 256, -8.0, -8.0)       # 40 m x 16 m, holds the whole drive
WINDOW = (128, 96)                              # 8 m x 6 m

#: Obstacles along a corridor, on both sides of the robot's line and across its far end.
SCENE = Scene({'bounds': [-6.0, -6.0, 31.0, 6.0], 'targets': [
    {'type': 'box', 'center': [12.0, -1.6], 'size': [30.0, 0.1]},  # a wall along the way
    {'type': 'circle', 'center': [3.0, 1.1], 'radius': 0.2},
    {'type': 'circle', 'center': [7.5, -1.0], 'radius': 0.15},
    {'type': 'box', 'center': [11.0, 1.3], 'size': [1.0, 0.4]},
    {'type': 'box', 'center': [16.0, -1.2], 'size': [0.6, 0.6]},
    {'type': 'circle', 'center': [21.0, 0.9], 'radius': 0.3},
    {'type': 'box', 'center': [26.0, 0.0], 'size': [0.2, 4.0]},
]})


def _ring(max_range):
    return ring_from_description([
        {'name': f's{i}', 'preset': 'vl53l0x', 'fov': 0.45, 'max_range': max_range,
         'mount': [0.15 * math.cos(a), 0.15 * math.sin(a), a], 'rate': 20.0,
         'phase': i / 6 / 20.0}
        for i, a in enumerate(np.linspace(-math.pi, math.pi, 6, endpoint=False))])


def _events(waypoints, max_range, seed=0):
    path = PathFollower(waypoints, speed=1.0, turn_rate=2.0)
    robot = Robot(SCENE, path, _ring(max_range), rng=seed, tf_rate=20.0, ring_width=RES,
                  rays=256)
    models = {s.name: s.model for s in robot.ring}
    return list(robot.events()), models


def _window_mapper(**kwargs):
    spec = GridSpec(RES, WINDOW[0], WINDOW[1], -4.0, -3.0)        # centred on (0, 0)
    return OccupancyMapper(spec, prior=0.01, **kwargs)


def _block(big_log_odds, spec):
    """Return the cells of the fixed grid that the window ``spec`` covers, (height, width)."""
    ox, oy = round((spec.origin_x - BIG.origin_x) / RES), round((spec.origin_y - BIG.origin_y)
                                                                / RES)
    assert 0 <= ox and ox + spec.width <= BIG.width and 0 <= oy and oy + spec.height <= BIG.height
    return big_log_odds.reshape(BIG.height, BIG.width)[oy:oy + spec.height, ox:ox + spec.width]


def test_a_straight_drive_gives_the_large_grid_inside_the_window():
    """Sensors reach less than half the window minus the recentring distance: exact equality."""
    events, models = _events([[0.0, 0.0], [24.0, 0.0]], max_range=2.0)
    window, big = _window_mapper(), OccupancyMapper(BIG, prior=0.01)
    shifts, readings = 0, 0
    for event in events:
        if isinstance(event, BasePose):
            shifts += window.follow(event.pose[0], event.pose[1], 0.5) != (0, 0)
        else:
            model = models[event.sensor]
            window.integrate(model, event.pose, event.z)
            big.integrate(model, event.pose, event.z)
            readings += 1
    spec = window.spec
    assert readings > 2000 and shifts >= 40
    inside = _block(big.grid.log_odds, spec)
    np.testing.assert_array_equal(window.grid.log_odds.reshape(inside.shape), inside)
    np.testing.assert_array_equal(
        window.grid.observed.reshape(inside.shape),
        _block(big.grid.observed, spec))
    assert (np.abs(inside) > 0.5).sum() > 200, 'obstacles and free space in the window'
    # Cells that left the window are gone: the fixed grid knows far more than the window.
    assert np.count_nonzero(big.grid.observed) > 3 * np.count_nonzero(window.grid.observed)
    # The robot ends at x = 24: the window sits on it.
    assert abs(spec.origin_x + 0.5 * spec.width * RES - 24.0) <= 0.5
    # Back to the start without readings: nothing of the old cells comes back.
    window.follow(0.0, 0.0, 0.5)
    assert not window.grid.observed.any() and not window.grid.log_odds.any()


def _masked_reference(events, models, distance):
    """
    Feed the large grid the readings, forgetting what a window at each instant leaves out.

    The window's placement is computed here by its documented rule: it recentres to within
    half a cell of the robot whenever the robot is more than ``distance`` from its centre.
    """
    big = OccupancyMapper(BIG, prior=0.01)
    width, height = WINDOW
    ox, oy = 64, 80                       # window origin in big-grid cells: (-4, -3) m
    inside = np.zeros((BIG.height, BIG.width), dtype=bool)
    origins = []

    def clear_outside():
        inside.fill(False)
        inside[oy:oy + height, ox:ox + width] = True
        big.grid.log_odds[~inside.ravel()] = 0.0
        big.grid.observed[~inside.ravel()] = False

    for event in events:
        if isinstance(event, BasePose):
            x, y = event.pose[:2]
            cx = BIG.origin_x + (ox + width / 2) * RES
            cy = BIG.origin_y + (oy + height / 2) * RES
            if math.hypot(x - cx, y - cy) > distance:
                ox += round((x - cx) / RES)
                oy += round((y - cy) / RES)
                assert abs(BIG.origin_x + (ox + width / 2) * RES - x) <= RES / 2
                clear_outside()
                big.grid.generation += 1              # cleared cells must be marked again
            origins.append((BIG.origin_x + ox * RES, BIG.origin_y + oy * RES))
        else:
            big.integrate(models[event.sensor], event.pose, event.z)
            clear_outside()
    return big, origins


@pytest.mark.parametrize('distance', [0.3, 1.5])
def test_a_turning_drive_with_long_sensors_matches_the_masked_large_grid(distance):
    """Sensors reach past the window's edge and the robot turns back: the edge cuts exactly."""
    events, models = _events([[0.0, 0.0], [9.0, 0.5], [9.0, 2.0], [2.0, 1.0]], max_range=3.5,
                             seed=1)
    window = _window_mapper()
    origins = []
    for event in events:
        if isinstance(event, BasePose):
            window.follow(event.pose[0], event.pose[1], distance)
            origins.append((window.spec.origin_x, window.spec.origin_y))
        else:
            window.integrate(models[event.sensor], event.pose, event.z)
    big, expected_origins = _masked_reference(events, models, distance)
    assert origins == expected_origins, 'the window shifts when, and to where, it should'
    assert len(set(origins)) > (6 if distance > 1 else 40)
    inside = _block(big.grid.log_odds, window.spec)
    np.testing.assert_array_equal(window.grid.log_odds.reshape(inside.shape), inside)
    np.testing.assert_array_equal(window.grid.observed.reshape(inside.shape),
                                  _block(big.grid.observed, window.spec))
    assert (np.abs(inside) > 0.5).sum() > 200


def test_a_sensor_fixed_in_the_map_keeps_its_cells_across_shifts():
    """A cached footprint of a fixed pose must not update the old cells after a shift."""
    model = _ring(3.0)[0].model
    pose = (1.0, 0.5, 0.3)
    window = _window_mapper()
    big = OccupancyMapper(BIG, prior=0.01)
    inside = np.zeros((BIG.height, BIG.width), dtype=bool)
    ox, oy = 64, 80
    for step in range(6):
        for _ in range(3):                   # cached from the second reading on
            window.integrate(model, pose, 1.2)
            big.integrate(model, pose, 1.2)
        window.follow(step * 0.4 + 1.0, 0.0, 0.2)
        ox, oy = round((window.spec.origin_x - BIG.origin_x) / RES), round(
            (window.spec.origin_y - BIG.origin_y) / RES)
        inside.fill(False)
        inside[oy:oy + WINDOW[1], ox:ox + WINDOW[0]] = True
        big.grid.log_odds[~inside.ravel()] = 0.0
        big.grid.observed[~inside.ravel()] = False
        big.grid.generation += 1
    assert window.spec.origin_x > -4.0 + 1.5
    block = _block(big.grid.log_odds, window.spec)
    np.testing.assert_array_equal(window.grid.log_odds.reshape(block.shape), block)
    assert np.count_nonzero(block) > 100


def test_shifts_build_no_footprint_disc(monkeypatch):
    from occgrid_ism import mapping
    built = []

    class CountedDisc(mapping.FootprintDisc):
        def __init__(self, *args, **kwargs):
            built.append(args[1])
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(mapping, 'FootprintDisc', CountedDisc)
    events, models = _events([[0.0, 0.0], [6.0, 0.0]], max_range=2.0)
    window = _window_mapper()
    n = window.prepare_discs(next(iter(models.values())))
    shifts = 0
    for event in events:
        if isinstance(event, BasePose):
            shifts += window.follow(event.pose[0], event.pose[1], 0.2) != (0, 0)
        else:
            window.integrate(models[event.sensor], event.pose, event.z)
    assert shifts > 20 and len(built) == n == 4


def test_the_publish_cache_moves_with_the_window_and_converts_only_changes():
    events, models = _events([[0.0, 0.0], [8.0, 0.0]], max_range=2.0)
    window = _window_mapper()
    window.grid.published_data()
    for k, event in enumerate(events):
        if isinstance(event, BasePose):
            window.follow(event.pose[0], event.pose[1], 0.3)
        else:
            window.integrate(models[event.sensor], event.pose, event.z)
        if k % 37 == 0:
            window.grid.published_data()
    data = window.grid.published_data()
    assert bytes(data) == window.grid.occupancy_data().tobytes()
    assert window.spec.origin_x > 2.0
    # A shift alone converts nothing: the cells it keeps were converted, the new are unknown.
    assert window.follow(9.5, 0.0, 0.3) != (0, 0)
    assert bytes(window.grid.published_data()) == window.grid.occupancy_data().tobytes()
    assert window.grid.converted_cells == 0


def test_shift_moves_every_array_by_whole_cells():
    spec = GridSpec(0.1, 7, 5, 1.0, -2.0)
    rng = np.random.default_rng(0)
    for dx, dy in [(1, 0), (0, -2), (3, 4), (-6, 1), (7, 0), (-20, 30), (2, -1)]:
        grid = LogOddsGrid(spec)
        grid.log_odds[:] = rng.uniform(-2, 2, spec.size)
        grid.observed[:] = rng.random(spec.size) < 0.6
        before, seen = grid.log_odds.reshape(5, 7).copy(), grid.observed.reshape(5, 7).copy()
        assert grid.shift(dx, dy)
        after = grid.log_odds.reshape(5, 7)
        for gy in range(5):
            for gx in range(7):
                sx, sy = gx + dx, gy + dy
                if 0 <= sx < 7 and 0 <= sy < 5:
                    assert after[gy, gx] == before[sy, sx]
                    assert grid.observed.reshape(5, 7)[gy, gx] == seen[sy, sx]
                else:
                    assert after[gy, gx] == 0.0 and not grid.observed.reshape(5, 7)[gy, gx]
        assert grid.spec.origin_x == pytest.approx(1.0 + 0.1 * dx)
        assert grid.spec.origin_y == pytest.approx(-2.0 + 0.1 * dy)
    assert not grid.shift(0, 0)


def test_many_shifts_there_and_back_return_to_the_same_origin():
    grid = LogOddsGrid(GridSpec(0.05, 40, 30, -1.3, 0.7))
    for _ in range(1000):
        grid.shift(3, -1)
    for _ in range(1000):
        grid.shift(-3, 1)
    assert (grid.spec.origin_x, grid.spec.origin_y) == (-1.3, 0.7)


def test_follow_refuses_what_it_cannot_do():
    tiled = OccupancyMapper(GridSpec(0.1, 30, 30), storage='tiled', tile_size=8)
    with pytest.raises(ValueError, match='dense'):
        tiled.follow(0.0, 0.0)
    dense = OccupancyMapper(GridSpec(0.1, 30, 30))
    with pytest.raises(ValueError, match='finite'):
        dense.follow(math.nan, 0.0)
    with pytest.raises(ValueError, match='recentre_distance'):
        dense.follow(0.0, 0.0, -1.0)
    assert dense.follow(1.6, 1.4, 0.5) == (0, 0), 'within 0.5 m of the centre (1.5, 1.5)'
    assert dense.follow(2.3, 1.5, 0.5) == (8, 0)
