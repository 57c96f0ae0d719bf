"""Virtual nearest-target sensors from laser scans, against brute force and the sensor model."""

import math

import numpy as np
from occgrid_ism.datasets.carmen import beam_angles, LaserScan
from occgrid_ism.datasets.virtual_sensors import ring_yaws, VirtualRing
from occgrid_ism.model.sensor_model import SensorModel
import pytest

DEG = math.pi / 180.0


def model(fov_deg=15.0, r_max=4.0, r_min=0.05):
    return SensorModel(fov_deg * DEG, 0.95, 0.02, 0.005, r_max, 0.05, r_min, r_max)


def test_ring_yaws_tile_the_laser_arc():
    yaws = ring_yaws(15 * DEG)
    assert yaws.size == 12
    edges = np.r_[yaws - 7.5 * DEG, yaws[-1] + 7.5 * DEG]
    np.testing.assert_allclose(np.degrees(edges), np.arange(-90, 91, 15), atol=1e-9)
    yaws = ring_yaws(25 * DEG)                      # 7 sensors, 175 degrees, centred
    np.testing.assert_allclose(np.degrees(yaws), [-75, -50, -25, 0, 25, 50, 75], atol=1e-9)
    with pytest.raises(ValueError, match='fov'):
        ring_yaws(200 * DEG)
    with pytest.raises(ValueError, match='span'):
        ring_yaws(0.1, span=0.0)


def brute_nearest(angles, ranges, yaw, m):
    """One sensor by a loop over the beams."""
    best, close = math.inf, False
    for a, r in zip(angles, ranges):
        rel = (a - yaw + math.pi) % (2 * math.pi) - math.pi
        if abs(rel) <= m.fov / 2 + 1e-9 and math.isfinite(r) and r > 0:
            if r < m.r_min:
                close = True
            elif r <= m.r_max:
                best = min(best, r)
    return -math.inf if close else best


def test_nearest_return_in_each_fov_equals_a_loop():
    rng = np.random.default_rng(5)
    angles = beam_angles(181)
    for fov in (15.0, 25.0, 40.0):
        m = model(fov)
        ring = VirtualRing(m)
        for _ in range(30):
            ranges = rng.uniform(0.3, 8.0, angles.size)
            ranges[rng.random(angles.size) < 0.2] = 81.83          # no return
            ranges[rng.random(angles.size) < 0.05] = math.nan
            if rng.random() < 0.3:
                ranges[rng.integers(angles.size)] = 0.02             # inside r_min
            r_star, _ = ring.nearest(angles, ranges)
            expected = [brute_nearest(angles, ranges, y, m) for y in ring.yaws]
            np.testing.assert_array_equal(r_star, expected)


def test_readings_poses_misses_and_exact_values():
    m = model(15.0, r_max=4.0)
    ring = VirtualRing(m)
    angles = beam_angles(180)                        # -90 .. +89, as the ACES log
    ranges = np.full(180, 50.0)                      # nothing anywhere...
    ranges[100] = 2.0                                # ...but one return at +10 degrees
    ranges[170] = 4.5                                # and one beyond r_max at +80
    scan = LaserScan(ranges, angles, (1.0, 2.0, 0.5), (0.0, 0.0, 0.0), 0.0)
    poses, z = ring.readings(scan, noise=False)
    np.testing.assert_allclose(poses[:, :2], np.tile([1.0, 2.0], (12, 1)))
    np.testing.assert_allclose(poses[:, 2], 0.5 + ring.yaws)
    # +10 degrees lies in the sensor covering [0, 15]: index 6; every other one misses.
    expected = np.full(12, math.inf)
    expected[6] = 2.0
    np.testing.assert_array_equal(z, expected)


def test_range_noise_follows_the_model():
    m = model(15.0)
    ring = VirtualRing(m, yaws=[0.0])
    angles = beam_angles(181)
    scan = LaserScan(np.full(181, 3.0), angles, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    rng = np.random.default_rng(2)
    z = np.array([ring.readings(scan, rng)[1][0] for _ in range(4000)])
    sigma = 0.02 + 0.005 * 3.0
    assert abs(z.mean() - 3.0) < 4 * sigma / math.sqrt(z.size)
    assert z.std() == pytest.approx(sigma, rel=0.05)


def test_model_detection_probability_is_the_chi_mass_of_the_nearest_beams():
    m = model(15.0)
    angles = beam_angles(181)
    ring = VirtualRing(m, yaws=[0.0], detection='model', ring_width=0.05)
    # A wall across the whole FOV: PD is pd_max (16 beams of 1 degree cover 15 + 1 degrees).
    r_star, pd = ring.nearest(angles, np.full(181, 2.0))
    assert r_star[0] == 2.0 and pd[0] == pytest.approx(m.pd_max)
    # One near beam at the FOV's edge (+7 degrees), the rest far: the chi-mass of [6.5, 7.5].
    ranges = np.full(181, 3.5)
    ranges[97] = 1.0
    r_star, pd = ring.nearest(angles, ranges)
    edge = float(m.detection_mass(6.5 * DEG, 7.5 * DEG))
    assert r_star[0] == 1.0 and pd[0] == pytest.approx(edge)
    # Drawn detections happen at that rate; a miss reads +inf.
    scan = LaserScan(ranges, angles, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    rng = np.random.default_rng(4)
    z = np.array([ring.readings(scan, rng, noise=False)[1][0] for _ in range(20000)])
    assert set(np.unique(z)) <= {1.0, math.inf}
    rate = np.mean(z == 1.0)
    assert abs(rate - edge) < 4 * math.sqrt(edge * (1 - edge) / z.size)
    always = VirtualRing(m, yaws=[0.0])
    assert always.readings(scan, rng, noise=False)[1][0] == 1.0


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='detection'):
        VirtualRing(model(), detection='sometimes')
    with pytest.raises(ValueError, match='ring_width'):
        VirtualRing(model(), ring_width=-1.0)
    with pytest.raises(ValueError, match='yaws'):
        VirtualRing(model(), yaws=[[0.0, 1.0]])
