"""
Readings posed from TF on a busy node: the transforms they wait for taken ahead, or not.

python3 bench/bench_tf_queue.py [--seconds 10] [--tf-rate 5000] [--sensors 12]
                                [--reading-rate 2] [--busy 2] [--resolution 0.05]
                                [--variants catch_up,executor]

Needs the built package (``source install/setup.bash``). DDS stays on this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a ``ROS_DOMAIN_ID`` of its own unless set).

A publisher process sends ``/tf`` (``map -> base_link``, stamped with the send time) at
``--tf-rate`` messages a second, ``/tf_static`` (``base_link -> sonar_i``) once, and on each of
``--sensors`` Range topics ``--reading-rate`` readings a second stamped with the send time;
``--busy`` more processes spin a CPU core each (the load of a robot's other nodes). In this
process an ``ism_mapper`` (a 10 m map at ``--resolution``) takes every sensor's pose from TF
(``transform_tolerance`` 0.3 s, the default) on the single-threaded executor, for each
variant: ``catch_up`` (the node as it ships: before a waiting reading gives up, the TF and pose
messages already in the subscriptions' queues are handed over) and ``executor`` (TF only in
the executor's turn, one message per subscription and turn). It reports readings received,
fused and dropped ``no_transform``, the latency from stamp to fusion (mean, 99th percentile,
worst), and the TF messages the mapper handled (and how many of them catch-ups took from
the queue).
"""

import argparse
import math
import os
import random
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(101, 200)))


def publish(seconds, tf_rate, sensors, reading_rate):
    """Run the publisher process: /tf, the mounts on /tf_static, and the readings."""
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from occgrid_ism.ros.qos import TF_QOS, TF_STATIC_QOS
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Range
    from tf2_msgs.msg import TFMessage
    rclpy.init()
    node = rclpy.create_node('tf_flood')
    tf = node.create_publisher(TFMessage, '/tf', TF_QOS)
    tf_static = node.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
    ranges = [node.create_publisher(Range, f'sonar_{i}', qos_profile_sensor_data)
              for i in range(sensors)]
    clock = node.get_clock()

    def transform(parent, child, x, y, yaw):
        t = TransformStamped()
        t.header.stamp, t.header.frame_id, t.child_frame_id = clock.now().to_msg(), parent, child
        t.transform.translation.x, t.transform.translation.y = x, y
        t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        return t

    mounts = [transform('base_link', f'sonar_{i}', 0.2 * math.cos(a), 0.2 * math.sin(a), a)
              for i, a in enumerate(2 * math.pi * k / sensors for k in range(sensors))]
    end = time.monotonic() + 3.0
    while time.monotonic() < end and min(p.get_subscription_count() for p in ranges) == 0:
        time.sleep(0.05)
    tf_static.publish(TFMessage(transforms=mounts))
    time.sleep(0.5)
    start = time.monotonic()
    sent_tf = sent = 0
    next_reading = start
    while True:
        now = time.monotonic() - start
        if now >= seconds:
            break
        while sent_tf < now * tf_rate:
            t = now * 0.2
            tf.publish(TFMessage(transforms=[transform('map', 'base_link', 1.0 + t, 1.0, t)]))
            sent_tf += 1
        if time.monotonic() >= next_reading:
            for i, pub in enumerate(ranges):
                msg = Range(field_of_view=0.5, min_range=0.1, max_range=4.0, range=2.0)
                msg.header.stamp, msg.header.frame_id = clock.now().to_msg(), f'sonar_{i}'
                pub.publish(msg)
                sent += 1
            next_reading += 1.0 / reading_rate
        time.sleep(0.0002)
    # The last transforms after the last readings, so that none waits for want of a later one.
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        tf.publish(TFMessage(transforms=[transform('map', 'base_link', 1.0, 1.0, 0.0)]))
        sent_tf += 1
        time.sleep(1.0 / tf_rate)
    print(f'SENT {sent} {sent_tf}', flush=True)
    node.destroy_node()
    rclpy.shutdown()


def busy(seconds):
    """Spin one core for ``seconds``."""
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        x += 1


def run(variant, args):
    """Map one flood with the mapper of ``variant``; return its figures."""
    import rclpy
    from occgrid_ism.nodes.ism_mapper import IsmMapper
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    rclpy.init()
    names = [f'sonar_{i}' for i in range(args.sensors)]
    side = int(round(10.0 / args.resolution))
    params = {'resolution': args.resolution, 'width': side, 'height': side,
              'origin': [-4.0, -4.0],
              'publish_rate': 2.0, 'stats_period': 3600.0, 'diagnostics_period': 3600.0,
              'map_path': '/tmp/bench_tf_queue_map', 'sensors.names': names}
    for name in names:
        params[f'sensors.{name}.topic'] = name
        params[f'sensors.{name}.preset'] = 'generic'
    mapper = IsmMapper(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    handled = [0]
    original = mapper.fusion.on_tf

    def on_tf(msg, now_ns, static=False):
        handled[0] += 1
        return original(msg, now_ns, static)

    mapper.fusion.on_tf = on_tf
    caught = [0, 0]                              # catch-ups, TF messages they handed over
    take = mapper._take_pose_inputs

    def counted():
        caught[0] += 1
        before = handled[0]
        take()
        caught[1] += handled[0] - before

    mapper.fusion.catch_up = counted if variant != 'executor' else None
    executor = SingleThreadedExecutor()
    executor.add_node(mapper)
    env = dict(os.environ)
    publisher = subprocess.Popen(
        [sys.executable, __file__, '--publish', str(args.seconds), str(args.tf_rate),
         str(args.sensors), str(args.reading_rate)], stdout=subprocess.PIPE, text=True, env=env)
    loads = [subprocess.Popen([sys.executable, __file__, '--busy', str(args.seconds + 5)])
             for _ in range(args.busy)]
    latencies = []
    end = time.monotonic() + args.seconds + 8.0
    while publisher.poll() is None and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        latencies += mapper.fusion.counters.take_latencies()
    settle = time.monotonic() + 1.0
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.01)
    latencies += mapper.fusion.counters.take_latencies()
    for load in loads:
        load.kill()
        load.wait()
    sent = publisher.stdout.read().split()
    stats = mapper.stats()
    executor.shutdown()
    mapper.destroy_node()
    rclpy.shutdown()
    ordered = sorted(latencies) or [0]
    return {'variant': variant, 'sent': int(sent[1]) if len(sent) > 2 else -1,
            'tf_sent': int(sent[2]) if len(sent) > 2 else -1, 'tf_handled': handled[0],
            'received': mapper.fusion.counters.received, 'fused': stats['fused'],
            'no_transform': stats['dropped'].get('no_transform', 0),
            'other_drops': sum(v for k, v in stats['dropped'].items() if k != 'no_transform'),
            'mean_ms': 1e-6 * sum(ordered) / len(ordered),
            'p99_ms': 1e-6 * ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))],
            'max_ms': 1e-6 * ordered[-1], 'catch_ups': caught[0], 'caught_tf': caught[1]}


def main():
    """Run every variant in its own process and print one line each."""
    if len(sys.argv) > 1 and sys.argv[1] == '--publish':
        publish(float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]))
        return 0
    if len(sys.argv) > 1 and sys.argv[1] == '--busy':
        busy(float(sys.argv[2]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--tf-rate', type=float, default=5000.0)
    parser.add_argument('--sensors', type=int, default=12)
    parser.add_argument('--reading-rate', type=float, default=2.0)
    parser.add_argument('--busy', type=int, default=2)
    parser.add_argument('--resolution', type=float, default=0.05)
    parser.add_argument('--variants', default='catch_up,executor')
    parser.add_argument('--variant', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.variant:
        print(repr(run(args.variant, args)), flush=True)
        return 0
    print(f'{args.seconds:g} s, /tf at {args.tf_rate:g} msg/s, {args.sensors} sensors at '
          f'{args.reading_rate:g} Hz, {args.busy} busy process(es), {os.cpu_count()} CPUs')
    for variant in args.variants.split(','):
        out = subprocess.run([sys.executable, __file__, *sys.argv[1:], '--variant', variant],
                             capture_output=True, text=True, check=True).stdout
        r = eval(out.strip().splitlines()[-1])  # noqa: S307 - our own child's repr
        print(f'{r["variant"]:>9}: readings sent {r["sent"]}, received {r["received"]}, fused '
              f'{r["fused"]}, no_transform {r["no_transform"]}, other drops '
              f'{r["other_drops"]}; latency mean {r["mean_ms"]:.1f} ms, p99 '
              f'{r["p99_ms"]:.1f} ms, max {r["max_ms"]:.1f} ms; /tf sent {r["tf_sent"]}, '
              f'handled {r["tf_handled"]} ({r["caught_tf"]} in {r["catch_ups"]} catch-ups)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
