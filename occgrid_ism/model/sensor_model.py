"""
The nearest-target sensor model (SM) of Dia et al., eq 7-16.

A wide field-of-view sensor reports one range: that of the nearest target(s), detected with a
probability ``PD`` that depends on their angular position and cross section (eq 16), or a missed
detection near ``z_max``. The angular uncertainty ``chi`` is a centred normal density whose mass
over the whole FOV is ``PD_max`` (eq 10-15).
"""

import math

import numpy as np
from scipy.special import ndtr, ndtri

__all__ = ['SensorModel']

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _check_range(name, value, low, high, low_open=True, high_open=False):
    """Return ``value`` as a float, or raise a ValueError naming the argument and the bounds."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name}={value!r} is not a number') from None
    ok = math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low)
    ok = ok and (value < high if high_open else value <= high)
    if not ok:
        lo = '(' if low_open else '['
        hi = ')' if high_open else ']'
        raise ValueError(f'{name}={value!r} is outside the allowed range {lo}{low}, {high}{hi}')
    return value


class SensorModel:
    """
    Nearest-target sensor model, eq 7-16.

    Parameters
    ----------
    fov : float
        Full field of view ``alpha`` in radians, in (0, pi].
    pd_max : float
        Detection probability when the nearest targets cover the whole FOV, in (0, 1).
    sigma0, sigma_slope : float
        Range noise of a detection, ``sigma(r) = sigma0 + sigma_slope * r`` (metres, metres per
        metre); real sensors get noisier with range.
    z_max : float
        Range reported on a missed detection (metres).
    sigma_miss : float
        Standard deviation ``sigma_hat`` of a missed-detection reading around ``z_max``.
    r_min, r_max : float
        Range interval the sensor can measure; cells outside it are not in the footprint.

    Examples
    --------
    >>> model = SensorModel(math.radians(15), 0.95, 0.02, 0.01, 10.0, 0.05, 0.05, 9.0)
    >>> round(float(model.detection_mass(-1.0, 1.0)), 12)
    0.95

    """

    def __init__(self, fov, pd_max, sigma0, sigma_slope, z_max, sigma_miss, r_min, r_max):
        self.fov = _check_range('fov', fov, 0.0, math.pi)
        self.pd_max = _check_range('pd_max', pd_max, 0.0, 1.0, high_open=True)
        self.sigma0 = _check_range('sigma0', sigma0, 0.0, 100.0)
        self.sigma_slope = _check_range('sigma_slope', sigma_slope, 0.0, 1.0, low_open=False)
        self.r_min = _check_range('r_min', r_min, 0.0, 1e4, low_open=False)
        self.r_max = _check_range('r_max', r_max, self.r_min, 1e4)
        self.z_max = _check_range('z_max', z_max, 0.0, 1e4)
        self.sigma_miss = _check_range('sigma_miss', sigma_miss, 0.0, 1e3)
        # eq 14: 2 Phi(k*) - 1 = PD_max; eq 12: alpha / 2 = k* sigma*.
        self.k_star = float(ndtri((1.0 + self.pd_max) / 2.0))
        self.sigma_star = (self.fov / 2.0) / self.k_star

    def __repr__(self):
        return (f'SensorModel(fov={self.fov!r}, pd_max={self.pd_max!r}, sigma0={self.sigma0!r}, '
                f'sigma_slope={self.sigma_slope!r}, z_max={self.z_max!r}, '
                f'sigma_miss={self.sigma_miss!r}, r_min={self.r_min!r}, r_max={self.r_max!r})')

    def key(self):
        """Return a hashable tuple of the parameters (footprints are cached under it)."""
        return (self.fov, self.pd_max, self.sigma0, self.sigma_slope, self.z_max,
                self.sigma_miss, self.r_min, self.r_max)

    def sigma(self, r):
        """Return the range noise of a detection at distance ``r`` (eq 7's ``sigma_{r*}``)."""
        return self.sigma0 + self.sigma_slope * np.asarray(r, dtype=float)

    def detection_mass(self, lo, hi):
        """
        Chi-mass of the angular interval ``[lo, hi]`` clipped to the FOV (eq 15-16).

        Parameters
        ----------
        lo, hi : array_like
            Interval bounds in radians, sensor axis at 0; broadcast together.

        Returns
        -------
        ndarray
            ``integral of chi over [lo, hi] intersected with [-fov/2, fov/2]``, zero for an empty
            intersection; the whole FOV gives ``pd_max``.

        """
        mass = self.chi_cdf(hi) - self.chi_cdf(lo)
        return np.maximum(mass, 0.0)

    def chi_cdf(self, angle):
        """
        Return ``Phi(angle / sigma_star)`` with ``angle`` clipped to the FOV (eq 15-16).

        Its difference over an interval is the interval's chi-mass.
        """
        half = self.fov / 2.0
        angle = np.maximum(np.minimum(np.asarray(angle, dtype=float), half), -half)
        return ndtr(angle * (1.0 / self.sigma_star))

    def chi_cdf_inside(self, angle):
        """:meth:`chi_cdf` of angles already within the FOV (``|angle| <= fov / 2``): no clip."""
        return ndtr(np.asarray(angle, dtype=float) * (1.0 / self.sigma_star))

    def log_detection_density(self, z, r):
        """``log N(z; r, sigma(r))``: the detection term of eq 7 without its ``PD`` weight."""
        s = self.sigma(r)
        z = np.asarray(z, dtype=float)
        return -0.5 * ((z - r) / s) ** 2 - np.log(s) - _LOG_SQRT_2PI

    def log_miss_density(self, z):
        """``log N(z; z_max, sigma_hat)``, the missed-detection term of eq 7 (float for float)."""
        if not isinstance(z, float):
            z = np.asarray(z, dtype=float)
        u = (z - self.z_max) / self.sigma_miss       # u * u: inf, not OverflowError, if huge
        return -0.5 * u * u - math.log(self.sigma_miss) - _LOG_SQRT_2PI

    def log_likelihood(self, z, r, pd):
        """
        Log of eq 7: ``log(PD N(z; r, sigma(r)) + (1 - PD) N(z; z_max, sigma_hat))``.

        ``pd = 0`` is the legal "nothing in the FOV" configuration (then ``r`` is unused).
        """
        pd = np.asarray(pd, dtype=float)
        with np.errstate(divide='ignore'):
            hit = np.log(pd) + self.log_detection_density(z, r)
            miss = np.log1p(-pd) + self.log_miss_density(z)
        return np.logaddexp(hit, miss)
