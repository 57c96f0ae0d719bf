"""The nearest-target sensor model, eq 7-16."""

import math

import numpy as np
from occgrid_ism.model.sensor_model import SensorModel
import pytest
from scipy.integrate import quad
from scipy.stats import norm


def _model(**overrides):
    args = {'fov': math.radians(15), 'pd_max': 0.95, 'sigma0': 0.02, 'sigma_slope': 0.01,
            'z_max': 10.0, 'sigma_miss': 0.05, 'r_min': 0.05, 'r_max': 9.0}
    args.update(overrides)
    return SensorModel(**args)


@pytest.mark.parametrize('pd_max', [0.3, 0.6, 0.95, 0.999])
@pytest.mark.parametrize('fov_deg', [3.0, 15.0, 100.0])
def test_whole_fov_mass_is_pd_max_and_sigma_star_solves_eq_12_14(pd_max, fov_deg):
    model = _model(fov=math.radians(fov_deg), pd_max=pd_max)
    assert model.detection_mass(-10.0, 10.0) == pytest.approx(pd_max, abs=1e-12)
    # eq 12: alpha / 2 = k* sigma*; eq 14: 2 Phi(k*) - 1 = PD_max.
    assert model.k_star * model.sigma_star == pytest.approx(model.fov / 2, rel=1e-12)
    assert 2 * norm.cdf(model.k_star) - 1 == pytest.approx(pd_max, abs=1e-12)
    # eq 10 by quadrature of chi (eq 15).
    mass, _ = quad(norm(0, model.sigma_star).pdf, -model.fov / 2, model.fov / 2)
    assert mass == pytest.approx(pd_max, abs=1e-9)


def test_detection_mass_is_additive_and_clipped_to_the_fov():
    model = _model()
    edges = np.linspace(-0.3, 0.3, 41)
    parts = model.detection_mass(edges[:-1], edges[1:])
    assert parts.sum() == pytest.approx(model.pd_max, abs=1e-12)
    assert model.detection_mass(0.2, 0.3) == 0.0
    assert model.detection_mass(0.1, -0.1) == 0.0
    # The axis is the best reflecting position: equal widths hold less mass off axis.
    assert model.detection_mass(0.0, 0.01) > model.detection_mass(0.1, 0.11)


def test_log_likelihood_is_eq_7():
    model = _model()
    z, r, pd = 3.1, 3.0, 0.4
    expected = pd * norm(r, model.sigma(r)).pdf(z) + (1 - pd) * norm(10.0, 0.05).pdf(z)
    assert math.exp(model.log_likelihood(z, r, pd)) == pytest.approx(expected, rel=1e-12)
    assert model.sigma(3.0) == pytest.approx(0.02 + 0.01 * 3.0)
    # PD = 0: the "nothing in the FOV" likelihood.
    assert model.log_likelihood(9.0, 1.0, 0.0) == pytest.approx(norm(10, 0.05).logpdf(9.0))


@pytest.mark.parametrize('name, value', [
    ('fov', 0.0), ('fov', 4.0), ('fov', float('nan')), ('pd_max', 1.0), ('pd_max', 0.0),
    ('sigma0', 0.0), ('sigma_slope', -0.1), ('z_max', -1.0), ('sigma_miss', 0.0),
    ('r_max', 0.01), ('r_min', -1.0), ('fov', 'wide'),
])
def test_bad_arguments_name_the_argument_and_value(name, value):
    with pytest.raises(ValueError, match=name):
        _model(**{name: value})


def test_a_tiny_miss_spread_gives_no_overflow():
    # (z - z_max) / 1e-200 squared overflows a Python float: the density is 0, not an error.
    model = SensorModel(0.3, 0.9, 0.02, 0.01, 4.0, 1e-200, 0.05, 4.0)
    assert model.log_miss_density(1.0) == -math.inf
    assert math.isfinite(float(model.log_likelihood(1.0, 1.0, 0.9)))
