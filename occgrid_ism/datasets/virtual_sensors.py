"""
A laser scan turned into the readings of a ring of virtual nearest-target sensors.

Sensors of one field of view sit side by side across the laser's arc, at the laser's position.
Each reads what a wide-FOV nearest-target sensor would have read in the same place: the
nearest laser return whose beam lies inside its FOV (section III of the paper: the sensor
reports the nearest targets), up to its range ``r_max`` (beyond it, or with no return at all,
a missed detection, ``+Inf`` as REP 117 writes it), with the range noise of its sensor model
(eq 7: ``N(r*, sigma(r*))``).

With ``detection='model'`` the detection itself is drawn from the model too: the nearest target
set is made of the beams within ``ring_width`` of ``r*``, each covering its angular step, and
the sensor detects it with probability ``PD``, the chi-mass of those arcs (eq 16); otherwise it
misses (``+Inf``). With ``detection='always'`` (the default) every return inside the FOV and
range is detected: the laser saw it, so the sensor does.
"""

import math

import numpy as np

__all__ = ['ring_yaws', 'VirtualRing']

DETECTIONS = ('always', 'model')


def ring_yaws(fov, span=math.pi):
    """
    Axis yaws of as many sensors of ``fov`` as fit side by side in ``span``, centred on 0.

    Parameters
    ----------
    fov : float
        Full FOV of one sensor, radians, in (0, span].
    span : float
        Arc to cover, radians (a Radish laser: pi).

    Returns
    -------
    ndarray
        ``floor(span / fov)`` yaws, most clockwise first, ``fov`` apart.

    Examples
    --------
    >>> [round(math.degrees(v), 6) for v in ring_yaws(math.radians(60))]
    [-60.0, 0.0, 60.0]

    """
    if not (math.isfinite(span) and 0.0 < span <= 2.0 * math.pi):
        raise ValueError(f'span={span!r} must lie in (0, 2 pi]')
    if not (math.isfinite(fov) and 0.0 < fov <= span):
        raise ValueError(f'fov={fov!r} must lie in (0, span={span!r}]')
    n = int(math.floor(span / fov + 1e-9))
    return (np.arange(n) - (n - 1) / 2.0) * fov


class VirtualRing:
    """
    Virtual nearest-target sensors on a laser.

    Parameters
    ----------
    model : SensorModel
        Every sensor's model (FOV, range limits, noise, ``pd_max``).
    yaws : array_like, optional
        Sensor axes in the laser frame, radians; default :func:`ring_yaws` of the model's FOV
        over ``span``.
    span : float
        Arc the default ring covers, radians.
    detection : {'always', 'model'}
        Whether every return in view is detected, or detections are drawn with the model's PD.
    ring_width : float
        With ``detection='model'``: returns within this of the nearest one belong to the
        nearest target set, metres.
    beam_step : float
        Angular width of one beam, radians (with ``detection='model'``).

    """

    def __init__(self, model, yaws=None, span=math.pi, detection='always', ring_width=0.05,
                 beam_step=math.radians(1.0)):
        if detection not in DETECTIONS:
            raise ValueError(f'detection={detection!r} must be one of {DETECTIONS}')
        if not (math.isfinite(ring_width) and ring_width >= 0.0):
            raise ValueError(f'ring_width={ring_width!r} must be a number of metres >= 0')
        if not (math.isfinite(beam_step) and beam_step > 0.0):
            raise ValueError(f'beam_step={beam_step!r} must be a positive angle')
        self.model = model
        self.yaws = ring_yaws(model.fov, span) if yaws is None else np.asarray(yaws, float)
        if self.yaws.ndim != 1 or not np.all(np.isfinite(self.yaws)):
            raise ValueError(f'yaws={yaws!r} must be a list of finite angles')
        self.detection = detection
        self.ring_width = float(ring_width)
        self.beam_step = float(beam_step)

    def nearest(self, angles, ranges):
        """
        Nearest return inside each sensor's FOV and range, and its detection probability.

        Parameters
        ----------
        angles, ranges : array_like
            Bearing (laser frame) and range of each beam; ranges that are not finite or not
            positive are no returns.

        Returns
        -------
        tuple of ndarray
            ``(r_star, pd)`` per sensor: ``r_star`` is ``inf`` when no return lies in
            ``[r_min, r_max]`` inside the FOV, ``-inf`` when the nearest return in the FOV is
            closer than ``r_min``; ``pd`` is the chi-mass of the beams at ``r_star`` (0 for
            none).

        """
        model = self.model
        angles = np.asarray(angles, dtype=float)
        ranges = np.asarray(ranges, dtype=float)
        valid = np.isfinite(ranges) & (ranges > 0.0)
        rel = angles[None, :] - self.yaws[:, None]
        rel = (rel + math.pi) % (2.0 * math.pi) - math.pi
        half = model.fov / 2.0
        inside = (np.abs(rel) <= half + 1e-9) & valid[None, :]
        r = np.where(inside, ranges[None, :], np.inf)
        too_close = (r < model.r_min).any(axis=1)
        r = np.where(r <= model.r_max, r, np.inf)
        r_star = r.min(axis=1)
        near = np.isfinite(r_star)[:, None] & (r <= r_star[:, None] + self.ring_width)
        lo = rel - self.beam_step / 2.0
        hi = rel + self.beam_step / 2.0
        pd = np.where(near, model.detection_mass(lo, hi), 0.0).sum(axis=1)
        pd = np.minimum(pd, model.pd_max)
        r_star = np.where(too_close, -np.inf, r_star)
        return r_star, np.where(too_close, 0.0, pd)

    def readings(self, scan, rng=None, noise=True):
        """
        Return the reading of every sensor for one scan.

        Parameters
        ----------
        scan : LaserScan
            The laser's pose, bearings and ranges.
        rng : numpy.random.Generator or seed, optional
            Source of the range noise and of drawn detections.
        noise : bool
            Add the model's range noise to detections (``False``: ``z = r*`` exactly).

        Returns
        -------
        tuple of ndarray
            ``(poses, z)``: sensor poses ``(n, 3)`` in the map (laser pose plus each yaw) and
            readings ``(n,)``: a range, ``+inf`` for a missed detection, ``-inf`` for a target
            closer than ``r_min``.

        """
        rng = np.random.default_rng(rng)
        r_star, pd = self.nearest(scan.angles, scan.ranges)
        z = r_star.copy()
        hit = np.isfinite(r_star)
        if self.detection == 'model':
            missed = hit & (rng.random(r_star.size) >= pd)
            z[missed] = np.inf
            hit &= ~missed
        if noise:
            z[hit] += self.model.sigma(r_star[hit]) * rng.standard_normal(int(hit.sum()))
        x, y, theta = scan.pose
        poses = np.column_stack([np.full(self.yaws.size, x), np.full(self.yaws.size, y),
                                 theta + self.yaws])
        return poses, z
