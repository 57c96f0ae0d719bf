"""
The mapper under load over DDS: 16 Range topics (a LeddarTech M16) from a separate process.

python3 bench/bench_dds.py [--seconds 30] [--rates 100,200,300,400] [--sweep-seconds 10]
                          [--executor single_threaded|events]

Needs the built package on the ament index (``source install/setup.bash``, or a sourced
Jazzy and this package's install). DDS stays on this machine: the script sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and, unless one is set, a ``ROS_DOMAIN_ID`` of its
own.

It starts ``ism_mapper`` (16 segments of ``leddar_m16``, 10 m, 2 cm cells, sectoral B = 3), then
for each rate a publisher process that sends the 16 segment topics at that rate per topic,
stamped with the send time, for the given seconds. From the mapper's ``diagnostics`` and
``/proc`` it reports: readings sent, fused, lost (sent - fused), latency from stamp to fusion
(mean, worst per-second 99th percentile), the mapper's CPU use (one core = 100%) and the map
publications seen against the configured 2 Hz.
"""

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))

SEGMENTS = 16
MAX_RANGE = 10.0
PUBLISH_RATE = 2.0

MAPPER_PARAMS = f"""
ism_mapper:
  ros__parameters:
    resolution: 0.02
    width: 1000
    height: 600
    origin: [-10.0, -1.0]
    ism: sectoral
    sectors: 3
    publish_rate: {PUBLISH_RATE}
    executor: {{executor}}
    diagnostics_period: 1.0
    stats_period: 3600.0
    sensors:
      names: [m16]
      m16:
        topic: m16
        preset: leddar_m16
        max_range: {MAX_RANGE}
        pose: [0.0, 0.0, 1.5708]
"""


def publish(rate_hz, seconds):
    """Publish 16 topics at ``rate_hz`` each (the publisher process); print what was sent."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Range

    rclpy.init()
    node = rclpy.create_node('m16_load_publisher')
    pubs = [node.create_publisher(Range, f'm16/segment_{i}', qos_profile_sensor_data)
            for i in range(SEGMENTS)]
    # Let discovery match the mapper's subscriptions before the clock starts.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs):
        time.sleep(0.05)
    rng = random.Random(1)
    msg = Range()
    msg.radiation_type = Range.INFRARED
    msg.field_of_view = math.radians(45.0) / SEGMENTS
    msg.min_range, msg.max_range = 0.1, MAX_RANGE
    sent, start = 0, time.monotonic()
    tick = 1.0 / rate_hz
    k = 0
    while True:
        due = start + k * tick
        if due - start >= seconds:
            break
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for i, pub in enumerate(pubs):
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            msg.header.frame_id = f'm16_segment_{i}'
            msg.range = math.inf if rng.random() < 0.1 else rng.uniform(0.5, 9.5)
            pub.publish(msg)
            sent += 1
        k += 1
    elapsed = time.monotonic() - start
    print(json.dumps({'sent': sent, 'seconds': elapsed}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def _cpu_seconds(pid):
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Observer:
    """Subscribes to the mapper's diagnostics and map."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid
        from rclpy.qos import DurabilityPolicy, QoSProfile

        self.rclpy = rclpy
        self.node = rclpy.create_node('m16_load_observer')
        self.reports = []
        self.maps = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(OccupancyGrid, 'map', self._on_map, qos)

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name.endswith(': fusion'):
                self.reports.append((time.monotonic(),
                                     {kv.key: float(kv.value) for kv in status.values}))

    def _on_map(self, msg):
        self.maps.append(time.monotonic())

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def latest(self):
        return self.reports[-1][1] if self.reports else None


def run_rate(observer, mapper_pid, rate_hz, seconds):
    """One load step; returns its numbers."""
    observer.spin_for(1.2)
    before = observer.latest()
    first_report = len(observer.reports)
    maps_before = len(observer.maps)
    cpu0, t0 = _cpu_seconds(mapper_pid), time.monotonic()
    proc = subprocess.Popen([sys.executable, __file__, 'publish', str(rate_hz), str(seconds)],
                            stdout=subprocess.PIPE, text=True)
    while proc.poll() is None:
        observer.spin_for(0.2)
    cpu1, t1 = _cpu_seconds(mapper_pid), time.monotonic()
    maps_during = len(observer.maps) - maps_before
    sent = json.loads(proc.stdout.read().strip().splitlines()[-1])
    observer.spin_for(2.5)                  # let the mapper drain and report
    after = observer.latest()
    window = [r for _, r in observer.reports[first_report:] if 'latency_samples' in r]
    samples = sum(r['latency_samples'] for r in window)
    mean = (sum(r['latency_mean_ms'] * r['latency_samples'] for r in window) / samples
            if samples else math.nan)
    p99 = sorted(r['latency_p99_ms'] for r in window)
    fused = int(after['readings_fused'] - before['readings_fused'])
    return {
        'rate_per_topic_hz': rate_hz,
        'readings_per_s': sent['sent'] / sent['seconds'],
        'seconds': sent['seconds'],
        'sent': sent['sent'],
        'fused': fused,
        'lost': sent['sent'] - fused,
        'lost_pct': 100.0 * (sent['sent'] - fused) / max(sent['sent'], 1),
        'dropped_by_mapper': int(after['readings_dropped'] - before['readings_dropped']),
        'latency_mean_ms': mean,
        'latency_p99_ms_median_second': p99[len(p99) // 2] if p99 else math.nan,
        'latency_p99_ms_worst_second': p99[-1] if p99 else math.nan,
        'mapper_cpu_pct': 100.0 * (cpu1 - cpu0) / (t1 - t0),
        'busy_ms_per_reading': after['busy_ms_per_reading'],
        'map_publications_per_s': maps_during / (t1 - t0),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--rates', default='100,200,300,400',
                        help='per-topic rates of the sweep, Hz (the first runs --seconds)')
    parser.add_argument('--sweep-seconds', type=float, default=10.0)
    parser.add_argument('--executor', default='single_threaded',
                        help="the mapper's executor parameter: single_threaded or events")
    args = parser.parse_args()
    import rclpy
    from ament_index_python.packages import get_package_prefix

    exe = os.path.join(get_package_prefix('occgrid_ism'), 'lib', 'occgrid_ism', 'ism_mapper')
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as f:
        f.write(MAPPER_PARAMS.format(executor=args.executor))
        params = f.name
    mapper = subprocess.Popen([exe, '--ros-args', '--params-file', params, '--log-level',
                               'warn'])
    rclpy.init()
    try:
        observer = Observer()
        deadline = time.monotonic() + 30.0
        while observer.latest() is None and time.monotonic() < deadline:
            observer.spin_for(0.2)
        if observer.latest() is None:
            raise SystemExit('ism_mapper published no diagnostics within 30 s')
        print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs; mapper: '
              f'{SEGMENTS} segments x 2.8 deg, {MAX_RANGE:.0f} m, 2 cm cells, sectoral B=3, '
              f'{args.executor} executor')
        header = (f'{"Hz/topic":>8} {"r/s":>6} {"s":>5} {"sent":>7} {"fused":>7} {"lost%":>6} '
                  f'{"lat mean":>8} {"p99 med":>7} {"p99 max":>7} {"CPU%":>5} {"ms/r":>5} '
                  f'{"maps/s":>6}')
        print(header)
        rates = [float(r) for r in args.rates.split(',') if r]
        for i, rate_hz in enumerate(rates):
            r = run_rate(observer, mapper.pid, rate_hz, args.seconds if i == 0 else
                         args.sweep_seconds)
            print(f'{r["rate_per_topic_hz"]:>8.0f} {r["readings_per_s"]:>6.0f} '
                  f'{r["seconds"]:>5.1f} {r["sent"]:>7d} {r["fused"]:>7d} {r["lost_pct"]:>6.2f} '
                  f'{r["latency_mean_ms"]:>8.2f} {r["latency_p99_ms_median_second"]:>7.2f} '
                  f'{r["latency_p99_ms_worst_second"]:>7.2f} {r["mapper_cpu_pct"]:>5.0f} '
                  f'{r["busy_ms_per_reading"]:>5.3f} {r["map_publications_per_s"]:>6.2f}',
                  flush=True)
    finally:
        mapper.send_signal(2)
        try:
            mapper.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mapper.kill()
        os.unlink(params)
        rclpy.try_shutdown()


if __name__ == '__main__':
    if len(sys.argv) == 4 and sys.argv[1] == 'publish':
        publish(float(sys.argv[2]), float(sys.argv[3]))
    else:
        main()
