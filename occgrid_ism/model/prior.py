"""
The ISM prior ``P(o(c))`` as a density of the world, converted to a cell of any size.

The prior is the chance that a cell holds an obstacle before looking: a property of the world,
so a per-cell value only means something together with its cell size. It is kept here as a
density ``rho`` per square metre: obstacle points scattered at random (a Poisson process of
intensity ``rho``) fall into a cell of edge ``a`` with probability

    P(o(c)) = 1 - exp(-rho a^2),

and two resolutions are related by ``1 - (1 - p_1)^((a_2 / a_1)^2)``. Area, not length: what
the ISM weighs is the chance that a ring of the FOV (``alpha r / a`` cells, ``1 / a`` rings per
metre of range) holds a target, and that chance per metre of range, ``alpha r p / a^2``, stays
the same at every resolution only if ``p`` grows as ``a^2``. On the real logs the priors that
give the same map at 2 and 5 cm are in that ratio (EVALUATION.md).
"""

import math

__all__ = ['DEFAULT_PRIOR_DENSITY', 'REFERENCE_RESOLUTION', 'prior_for_resolution',
           'density_from_prior', 'convert_prior']

#: Resolution the package's prior was first chosen at, metres.
REFERENCE_RESOLUTION = 0.02

#: Default density, per square metre (2.5): 0.001 per 2 cm cell. Chosen on the real logs and
#: the moving robot with its missed detections not fused; the densities the sensors' own
#: ranges imply are 0.7-6 (EVALUATION.md, "The prior on real buildings" and "The prior,
#: reconciled").
DEFAULT_PRIOR_DENSITY = -math.log1p(-0.001) / REFERENCE_RESOLUTION ** 2


def _positive(name, value):
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name}={value!r} must be a positive finite number')
    return value


def prior_for_resolution(resolution, density=DEFAULT_PRIOR_DENSITY):
    """
    Per-cell prior ``1 - exp(-density resolution^2)`` of a cell of edge ``resolution``.

    Parameters
    ----------
    resolution : float
        Cell edge, metres.
    density : float
        Obstacle density, per square metre.

    Returns
    -------
    float
        The prior, in (0, 1).

    Examples
    --------
    >>> round(prior_for_resolution(0.02), 6)
    0.001
    >>> round(prior_for_resolution(0.05), 5)
    0.00623

    """
    area = _positive('resolution', resolution) ** 2
    p = -math.expm1(-_positive('density', density) * area)
    if not 0.0 < p < 1.0:
        raise ValueError(f'density={density!r} at resolution={resolution!r} gives a prior of '
                         f'{p!r}, outside (0, 1)')
    return p


def density_from_prior(prior, resolution):
    """Density per square metre of a per-cell ``prior`` at ``resolution``: the inverse."""
    prior = float(prior)
    if not 0.0 < prior < 1.0:
        raise ValueError(f'prior={prior!r} must lie in the open interval (0, 1)')
    return -math.log1p(-prior) / _positive('resolution', resolution) ** 2


def convert_prior(prior, from_resolution, to_resolution):
    """
    Convert a per-cell prior from one resolution to another: ``1 - (1 - p)^((to / from)^2)``.

    ``prior`` is the prior of a cell of edge ``from_resolution``; the result is that of a cell
    of edge ``to_resolution`` in the same world.

    Examples
    --------
    >>> round(convert_prior(0.001, 0.02, 0.04), 9) == round(1 - 0.999 ** 4, 9)
    True

    """
    return prior_for_resolution(to_resolution, density_from_prior(prior, from_resolution))
