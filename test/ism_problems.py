"""Random small ISM problems for comparisons with brute-force enumeration (eq 4)."""

import math

import numpy as np
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.model.sensor_model import SensorModel
from scipy.special import expit, logit


def random_problem(rng, max_cells=14, uniform_prior=None):
    """Draw ``(model, footprint, z, prior)``: 1-5 rings, disjoint cross sections per ring."""
    rng = np.random.default_rng(rng)
    fov = math.radians(rng.uniform(3.0, 60.0))
    z_max = 6.0
    model = SensorModel(fov, rng.uniform(0.5, 0.99), rng.uniform(0.02, 0.3),
                        rng.uniform(0.0, 0.05), z_max, rng.uniform(0.05, 0.5), 0.0, z_max)
    n = int(rng.integers(1, max_cells + 1))
    n_rings = int(rng.integers(1, 6))
    ring = np.sort(rng.integers(0, n_rings, n))
    ring_range = np.sort(rng.uniform(0.3, 5.5, n_rings))
    lo, hi, bearing = np.empty(n), np.empty(n), np.empty(n)
    for r in np.unique(ring):
        idx = np.nonzero(ring == r)[0]
        edges = np.sort(rng.uniform(-fov / 2, fov / 2, 2 * idx.size))
        lo[idx], hi[idx] = edges[0::2], edges[1::2]
        bearing[idx] = 0.5 * (lo[idx] + hi[idx])
    footprint = Footprint(np.arange(n), ring, bearing, lo, hi, ring_range)
    if uniform_prior is None:
        uniform_prior = rng.random() < 0.5
    prior = rng.uniform(0.01, 0.99) if uniform_prior else rng.uniform(0.01, 0.99, n)
    z = float(rng.choice([rng.uniform(0.0, z_max + 0.5), z_max, z_max + 1.0,
                          ring_range[int(rng.integers(n_rings))]]))
    return model, footprint, z, prior


def posterior(llr, prior):
    """``P(o(c)|z) = sigmoid(llr + logit(prior))``."""
    return expit(np.asarray(llr) + logit(prior))
