"""Sampling readings of a nearest-target sensor from its SM against a scene (eq 7, 16)."""

import math

import numpy as np

__all__ = ['nearest_targets', 'sample_reading', 'reported_range']


def nearest_targets(scene, model, pose, ring_width, rays=2048):
    """
    Nearest distance ``r*`` and detection probability ``PD`` of a sensor at ``pose``.

    The FOV is cut into ``rays`` equal angular bins, each cast exactly at its centre. The
    nearest target set's cross section (eq 9) is made of the bins whose surface lies within
    ``ring_width`` of ``r*``; ``PD`` is its chi-mass (eq 16).

    Returns
    -------
    tuple
        ``(r_star, pd)``; ``(inf, 0.0)`` when no target within ``[r_min, r_max]`` is in the FOV.

    """
    x, y, yaw = pose
    half = model.fov / 2.0
    edges = np.linspace(-half, half, rays + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    dist = scene.ray_distances((x, y), yaw + centres)
    dist[(dist < model.r_min) | (dist > model.r_max)] = np.inf
    r_star = float(dist.min())
    if not math.isfinite(r_star):
        return math.inf, 0.0
    near = dist <= r_star + ring_width
    pd = float(model.detection_mass(edges[:-1][near], edges[1:][near]).sum())
    return r_star, min(pd, model.pd_max)


def sample_reading(scene, model, pose, rng, ring_width, miss_as_inf=False, rays=2048):
    """
    Sample one reading: a detection ``N(r*, sigma(r*))`` with probability PD, else a miss.

    Parameters
    ----------
    scene : Scene
        The targets.
    model : SensorModel
        The sensor (eq 7-16).
    pose : tuple of float
        ``(x, y, yaw)`` of the sensor.
    rng : numpy.random.Generator or seed
        Source of randomness (``np.random.default_rng(rng)``).
    ring_width : float
        "Same distance" tolerance of the nearest target set, metres.
    miss_as_inf : bool
        Report a miss as ``+Inf`` (REP 117) instead of ``N(z_max, sigma_miss)``.
    rays : int
        Angular bins of the FOV cast to find the nearest targets (see :func:`nearest_targets`).

    Returns
    -------
    tuple
        ``(z, detected, r_star, pd)``.

    """
    rng = np.random.default_rng(rng)
    r_star, pd = nearest_targets(scene, model, pose, ring_width, rays)
    if rng.random() < pd:
        z = r_star + float(model.sigma(r_star)) * rng.standard_normal()
        return z, True, r_star, pd
    if miss_as_inf:
        return math.inf, False, r_star, pd
    return model.z_max + model.sigma_miss * rng.standard_normal(), False, r_star, pd


def reported_range(model, z, detected):
    """
    Return the range a sensor reports for a sampled ``z``: what a driver puts in ``Range``.

    A finite value is reported at most ``r_max``, and a detection at least ``r_min``: a
    detection that noise takes out of the interval is reported at its edge, so that every
    detection stays a valid reading (REP 117). A miss reported as ``+Inf`` stays ``+Inf``.

    >>> from occgrid_ism.model.presets import preset
    >>> model = preset('generic').model(0.3, 0.1, 4.0)
    >>> reported_range(model, 0.05, True), reported_range(model, 4.2, True)
    (0.1, 4.0)
    >>> reported_range(model, 0.05, False), reported_range(model, math.inf, False)
    (0.05, inf)
    """
    z = float(z)
    if math.isfinite(z):
        z = min(z, float(model.r_max))
        if detected:
            z = max(z, float(model.r_min))
    return z
