"""The ISM prior as a density: per-cell values at any resolution describe one world."""

import math

import numpy as np
from occgrid_ism.model.prior import convert_prior, DEFAULT_PRIOR_DENSITY, density_from_prior
from occgrid_ism.model.prior import prior_for_resolution, REFERENCE_RESOLUTION
import pytest


def test_default_is_one_in_a_thousand_per_2cm_cell():
    assert REFERENCE_RESOLUTION == 0.02
    assert prior_for_resolution(0.02) == pytest.approx(0.001, rel=1e-12)
    assert DEFAULT_PRIOR_DENSITY == pytest.approx(2.5, rel=1e-3)        # per square metre


def test_a_big_cell_is_empty_exactly_when_its_small_cells_all_are():
    # k x k cells of edge a tile one cell of edge k a: P(empty) multiplies.
    for density in (0.5, 2.5, 40.0):
        for a in (0.01, 0.02, 0.05):
            small = prior_for_resolution(a, density)
            for k in (2, 3, 5):
                big = prior_for_resolution(k * a, density)
                assert 1.0 - big == pytest.approx((1.0 - small) ** (k * k), rel=1e-12)


def test_convert_prior_is_the_area_power_and_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(50):
        p = float(rng.uniform(1e-5, 0.05))
        a = float(rng.uniform(0.005, 0.2))
        b = a * float(rng.uniform(0.25, 4.0))        # the prior stays far from 1
        q = convert_prior(p, a, b)
        assert q == pytest.approx(1.0 - (1.0 - p) ** ((b / a) ** 2), rel=1e-9)
        assert convert_prior(q, b, a) == pytest.approx(p, rel=1e-9)
        assert density_from_prior(p, a) == pytest.approx(-math.log(1.0 - p) / a ** 2)
    assert convert_prior(0.001, 0.02, 0.05) == pytest.approx(1 - 0.999 ** 6.25)


def test_bad_values_are_refused():
    with pytest.raises(ValueError, match='resolution'):
        prior_for_resolution(0.0)
    with pytest.raises(ValueError, match='density'):
        prior_for_resolution(0.05, -1.0)
    with pytest.raises(ValueError, match='prior'):
        density_from_prior(1.0, 0.05)
    with pytest.raises(ValueError, match='outside'):
        prior_for_resolution(10.0, 1e4)              # rounds to 1: no world is all solid
