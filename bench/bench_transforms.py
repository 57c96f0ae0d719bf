"""
Lookups per second of occgrid_ism.geometry.transforms.TransformBuffer on a robot's TF tree.

python3 bench/bench_transforms.py [--seconds 1.0]

Tree: map -> odom (dynamic, 20 Hz, as from localisation), odom -> base_link (dynamic, 50 Hz, as
from odometry), base_link -> sensor (static, as from robot_state_publisher), with 10 s of
history. Rows:

- interpolated: map -> sensor at a stamp between samples of both dynamic edges (two slerps);
- on a sample: the same at a stamp that is a sample of both edges (no interpolation);
- latest (stamp 0): map -> sensor at the latest common time;
- leaf to leaf: sensor -> other_sensor, two static edges up to base_link;
- refused: a stamp past the newest sample (TransformError, the caller waits);
- set_transform: one dynamic sample added (with pruning of the 10 s history).
"""

import argparse
import math
import time

from occgrid_ism.geometry.transforms import TransformBuffer, TransformError

NS = 1_000_000_000


def rate(fn, seconds):
    """Measure calls per second of ``fn(k)`` over about ``seconds``, after one warm-up call."""
    fn(0)
    n, start = 1, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            fn(n)
            n += 1
    return (n - 1) / (time.perf_counter() - start)


def yaw_quaternion(yaw):
    """Return the ``(x, y, z, w)`` quaternion of a rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def robot_buffer():
    """Return a buffer holding 10 s of the benchmark tree, and its newest common stamp."""
    buffer = TransformBuffer(cache_time=10.0)
    buffer.set_transform('base_link', 'sensor', 0, (0.2, 0.1, 0.3), yaw_quaternion(0.4),
                         static=True)
    buffer.set_transform('base_link', 'other_sensor', 0, (-0.2, 0.1, 0.3),
                         yaw_quaternion(2.9), static=True)
    for k in range(201):
        t = k * NS // 20
        buffer.set_transform('map', 'odom', t, (0.01 * k, -0.02 * k, 0.0),
                             yaw_quaternion(0.001 * k))
    for k in range(501):
        t = k * NS // 50
        buffer.set_transform('odom', 'base_link', t, (0.05 * k, 0.01 * k, 0.0),
                             yaw_quaternion(0.01 * k))
    return buffer, 10 * NS


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seconds', type=float, default=1.0, help='time per row')
    args = parser.parse_args()
    buffer, newest = robot_buffer()

    def refused(k):
        try:
            buffer.lookup('map', 'sensor', newest + 1 + k)
        except TransformError:
            pass

    extra, _ = robot_buffer()

    def add(k):
        extra.set_transform('odom', 'base_link', newest + (k + 1) * NS // 50,
                            (0.05 * k, 0.0, 0.0), yaw_quaternion(0.01 * k))

    rows = [
        ('interpolated', lambda k: buffer.lookup('map', 'sensor',
                                                 NS + (k * 7_919_003) % (8 * NS) + 3_333_333)),
        ('on a sample', lambda k: buffer.lookup('map', 'sensor', NS + (k % 90) * NS // 10)),
        ('latest (stamp 0)', lambda k: buffer.lookup('map', 'sensor', 0)),
        ('leaf to leaf', lambda k: buffer.lookup('sensor', 'other_sensor', 0)),
        ('refused (future)', refused),
        ('set_transform', add),
    ]
    print(f'{"operation":<20} {"per second":>12} {"us each":>9}')
    for name, fn in rows:
        per_second = rate(fn, args.seconds)
        print(f'{name:<20} {per_second:>12,.0f} {1e6 / per_second:>9.1f}')


if __name__ == '__main__':
    main()
