"""Map-quality metrics on hand-made maps whose answers are known."""

import math

import numpy as np
from occgrid_ism.evaluation.metrics import map_quality, Nav2RangeBaseline, navigation_metrics
from occgrid_ism.evaluation.metrics import near_cells, robot_map_summary, roc_auc, target_errors
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.model.sensor_model import SensorModel
from occgrid_ism.sim.scene import Scene
import pytest


def test_roc_auc_known_cases():
    truth = np.array([0, 0, 1, 1], bool)
    assert roc_auc(truth, [0.1, 0.2, 0.8, 0.9]) == 1.0
    assert roc_auc(truth, [0.9, 0.8, 0.2, 0.1]) == 0.0
    assert roc_auc(truth, [0.5, 0.5, 0.5, 0.5]) == 0.5
    # One positive below one negative: 3 of 4 pairs ordered.
    assert roc_auc(truth, [0.1, 0.6, 0.5, 0.9]) == 0.75
    assert math.isnan(roc_auc([1, 1], [0.2, 0.3]))


def test_map_quality_counts_only_observed_cells():
    truth = np.array([[0, 0, 0, 1], [0, 0, 1, 1]], bool)
    p = np.array([[0.1, 0.3, 0.7, 0.9], [0.5, 0.99, 0.2, 0.6]])
    observed = np.array([[1, 1, 1, 1], [1, 0, 1, 1]], bool)     # the 0.99 cell is unseen
    q = map_quality(p, observed, truth)
    assert q['observed'] == 7
    free = np.array([0.1, 0.3, 0.7, 0.5])                        # observed, truly free
    occ = np.array([0.9, 0.2, 0.6])
    assert q['free_recall'] == pytest.approx(np.mean(free < 0.5))        # 2 of 4
    assert q['false_occupied'] == pytest.approx(np.mean(free >= 0.65))   # 1 of 4
    brier = (np.sum(free ** 2) + np.sum((1 - occ) ** 2)) / 7
    assert q['brier'] == pytest.approx(brier)
    assert q['auc'] == pytest.approx(roc_auc(np.r_[np.zeros(4), np.ones(3)].astype(bool),
                                             np.r_[free, occ]))


def test_target_errors_measure_distance_to_the_surface():
    spec = GridSpec(0.1, 40, 40, 0.0, 0.0)
    scene = Scene({'name': 't', 'bounds': [0, 0, 4, 4], 'targets': [
        {'type': 'box', 'center': [1.0, 1.0], 'size': [0.4, 0.4], 'yaw': 0.0},
        {'type': 'circle', 'center': [3.0, 3.0], 'radius': 0.3}]})
    p = np.full((40, 40), 0.2)
    p[10, 17] = 0.9          # centre (1.75, 1.05): 0.55 m right of the box's right edge x = 1.2
    p[30, 34] = 0.7          # centre (3.45, 3.05): |hypot(0.45, 0.05) - 0.3| from the circle
    errors = target_errors(p, spec, scene)
    assert errors[0] == pytest.approx(0.55)
    assert errors[1] == pytest.approx(math.hypot(0.45, 0.05) - 0.3)
    assert target_errors(np.full((40, 40), 0.6), spec, scene) == [math.inf, math.inf]


def test_nav2_baseline_follows_its_published_model():
    spec = GridSpec(0.02, 100, 300, -1.0, 0.0)
    model = SensorModel(math.radians(20), 0.9, 0.02, 0.0, 5.0, 0.05, 0.0, 5.0)
    fp = Footprint.from_grid(spec, (0.0, 0.01, math.pi / 2), model)
    nav2 = Nav2RangeBaseline(spec)
    alpha = model.fov / 2
    r = fp.ring_range[fp.ring]
    phi = nav2.sensor_probability(r, fp.bearing, alpha, 2.0)
    # Well before the reading: (1 - lambda) / 2 < 0.5, free; on the axis at r: above 0.5.
    lam = 0.5 * (1 - np.tanh(2 * (r - 1.2))) * (1 - (fp.bearing / alpha) ** 2)
    before = r < 2.0 - 2 * 0.02 * 2.0
    np.testing.assert_allclose(phi[before], (1 - lam[before]) / 2)
    at = (np.abs(r - 2.0) < 0.01) & (np.abs(fp.bearing) < 0.02)
    assert np.all(phi[at] > 0.5)
    beyond = r > 2.0 + 0.02 * 2.0 + 0.02
    assert np.all(phi[beyond] == 0.5)
    nav2.integrate(fp, model.fov, math.inf)           # ignored, as nav2 does by default
    assert not nav2.observed.any()


def test_navigation_metrics_on_a_hand_made_map():
    truth_occ = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]], bool)
    truth_free = ~truth_occ
    truth_free[2, 3] = False                                      # unknown to the truth
    scored = np.ones((3, 4), bool)
    scored[2, 0] = False                                          # no reading saw it
    p = np.array([[0.9, 0.1, 0.5, 0.7],
                  [0.15, 0.66, 0.1, 0.65],
                  [0.1, 0.196, 0.05, 0.9]])
    known = np.ones((3, 4), bool)
    known[2, 2] = False                                           # -1 in the map
    q = navigation_metrics(p, known, truth_occ, truth_free, scored,
                           occupied_thresh=0.65, free_thresh=0.196)
    # Truly free and scored: (0,1) (0,2) (0,3) (1,0) (1,1) (1,3) (2,1) (2,2): 8 cells.
    # Marked free (known, P < 0.196): (0,1) and (1,0); (2,1) sits on the threshold, (2,2) is
    # unknown. Marked occupied (P > 0.65): (0,3) and (1,1); (1,3) sits on the threshold.
    assert q['n_free'] == 8 and q['n_occupied'] == 2
    assert q['free_recall'] == 2 / 8
    assert q['false_occupied'] == 2 / 8
    # Truly occupied: (0,0) is marked itself; (1,2) is marked free but has (1,1) next to it.
    assert q['occupied_hit'] == 1.0
    assert q['unsafe_free'] == 1 / 2
    # (1,2) is marked free, but (1,1) next to it is marked occupied: not alone.
    assert q['unsafe_free_alone'] == 0.0
    p3 = p.copy()
    p3[1, 1] = p3[0, 3] = p3[2, 3] = 0.5          # no marked cell left around (1,2)
    q3 = navigation_metrics(p3, known, truth_occ, truth_free, scored)
    assert q3['unsafe_free'] == q3['unsafe_free_alone'] == 1 / 2 and q3['occupied_hit'] == 1 / 2
    # Both false occupied cells touch (1,2): (0,3) diagonally, (1,1) beside it. Neither is far.
    assert q['false_occupied_far'] == 0.0
    p2 = p.copy()
    p2[2, 2] = 0.99                      # unknown in the map: still not occupied
    p2[0, 2] = 0.99                      # next to (1,2): near
    assert navigation_metrics(p2, known, truth_occ, truth_free, scored)['false_occupied'] == 3 / 8
    far = np.zeros((3, 4), bool)
    far[0, 0] = True                     # only (0,0) occupied: (0,2) (0,3) (2,3) are far
    q2 = navigation_metrics(p2, known, far, ~far, scored)
    assert q2['false_occupied_far'] == 3 / 10 and q2['false_occupied'] == 4 / 10
    # Other thresholds move the cells on them; no mask means every cell known and scored.
    q = navigation_metrics(p, known, truth_occ, truth_free, scored, 0.6, 0.2)
    assert q['free_recall'] == 3 / 8 and q['false_occupied'] == 3 / 8
    q = navigation_metrics(p, None, truth_occ, truth_free)
    assert q['n_free'] == 9 and q['free_recall'] == 4 / 9          # (2,0) and (2,2) join


def test_occupied_hit_looks_one_cell_around_and_never_wraps():
    truth_occ = np.zeros((4, 5), bool)
    truth_occ[1, 4] = truth_occ[3, 0] = True
    p = np.full((4, 5), 0.5)
    p[2, 0] = 0.9        # next to (3, 0); in flat order also right after (1, 4)
    q = navigation_metrics(p, None, truth_occ, ~truth_occ)
    assert q['occupied_hit'] == 0.5 and q['n_occupied'] == 2
    p[3, 2] = 0.9        # two cells from (3, 0): no help
    assert navigation_metrics(p, None, truth_occ, ~truth_occ)['occupied_hit'] == 0.5
    q = navigation_metrics(p, None, np.zeros((4, 5), bool), np.zeros((4, 5), bool))
    assert math.isnan(q['free_recall']) and math.isnan(q['occupied_hit'])


def test_near_cells_equals_a_loop():
    rng = np.random.default_rng(0)
    mask = rng.random((7, 9)) < 0.1
    expected = np.zeros_like(mask)
    for y in range(7):
        for x in range(9):
            expected[y, x] = mask[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2].any()
    np.testing.assert_array_equal(near_cells(mask), expected)


def test_navigation_metrics_refuse_bad_input():
    z = np.zeros((2, 2), bool)
    with pytest.raises(ValueError, match='free_thresh'):
        navigation_metrics(np.zeros((2, 2)), None, z, z, free_thresh=0.7)
    with pytest.raises(ValueError, match='truth_free has shape'):
        navigation_metrics(np.zeros((2, 2)), None, z, np.zeros((3, 2), bool))


def _robot_map():
    """Make a 1 m grid, 8 x 6 cells: a wall two cells thick at x = 6-7, sensors left of it."""
    spec = GridSpec(1.0, 8, 6, 0.0, 0.0)
    truth = np.zeros((6, 8), bool)
    truth[:, 6:] = True
    known = np.zeros((6, 8), bool)
    known[:, :7] = True                    # the wall's face (x = 6) and the room; x = 7 unknown
    p = np.full((6, 8), 0.1)               # the room marked free
    p[:, 6] = 0.5                          # the face: neither
    p[0, 4] = 0.9                          # occupied, 2 cells left of the face's rows 0-2
    p[5, 3] = 0.9                          # occupied, 3 cells from the face: too far
    p[2, 2] = 0.5                          # a free cell left in between
    p[4, 7] = 0.99                         # beside rows 3-5 of the face, but unknown
    p[3, 6] = 0.1                          # a face cell marked free
    p[4, 6] = 0.196                        # on the free threshold: not free
    return spec, p, known, truth


def test_robot_map_summary_on_a_hand_made_map():
    spec, p, known, truth = _robot_map()
    path = [(0.5, 0.5), (0.6, 0.4),        # cell (0, 0), free, twice
            (2.5, 2.5),                    # cell (2, 2): P = 0.5, not free
            (-0.2, 1.5), (100.0, 0.0)]     # off the map (x = -0.2 is not cell 0)
    s = robot_map_summary(p, known, truth, spec, path)
    assert s['known'] == 42
    # Wall cells with a known free neighbour: the face x = 6, rows 0-5 (x = 7 touches only
    # wall). Within 2 cells of (0, 4): the face's rows 0, 1 and 2; (5, 3) is 3 columns off and
    # the unknown (4, 7) does not count.
    assert s['walls_in_view'] == 6
    assert s['walls_found'] == 3 / 6
    # Known truly occupied cells: the face, 6; marked free: (3, 6) alone.
    assert s['unsafe_free'] == 1 / 6
    # Known truly free cells: 6 x 6 = 36; marked free all but (0, 4), (5, 3) and (2, 2).
    assert s['free_recall'] == 33 / 36
    assert s['false_occupied'] == 2 / 36
    assert s['path_free'] == 1 / 2
    # Another occupied threshold: (0, 4) at 0.9 is no longer occupied, nothing is found.
    s = robot_map_summary(p, known, truth, spec, path, occupied_thresh=0.95)
    assert s['walls_found'] == 0.0 and s['false_occupied'] == 0.0
    # The free threshold moves (4, 6) on 0.196 into the unsafe cells.
    assert robot_map_summary(p, known, truth, spec, [], free_thresh=0.2)['unsafe_free'] == 2 / 6


def test_robot_map_summary_with_nothing_to_score_and_bad_input():
    spec, p, known, truth = _robot_map()
    s = robot_map_summary(p, np.zeros_like(known), truth, spec, [])
    assert s['walls_in_view'] == 0 and s['walls_found'] == 0.0 and s['path_free'] == 0.0
    assert math.isnan(s['unsafe_free']) and math.isnan(s['free_recall'])
    with pytest.raises(ValueError, match='known has shape'):
        robot_map_summary(p, known[:, :4], truth, spec, [])
    with pytest.raises(ValueError, match='probability has shape'):
        robot_map_summary(p[:3], known, truth, spec, [])
