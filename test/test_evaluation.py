"""Map-quality metrics on hand-made maps whose answers are known."""

import math

import numpy as np
from occgrid_ism.evaluation import map_quality, Nav2RangeBaseline, roc_auc, target_errors
from occgrid_ism.footprint import Footprint
from occgrid_ism.grid import GridSpec
from occgrid_ism.scene import Scene
from occgrid_ism.sensor_model import SensorModel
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
