"""ism_mapper: sensor_msgs/Range from many sensors in, a fused nav_msgs/OccupancyGrid out."""

from collections import deque
import math
import re
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from occgrid_ism.grid import GridSpec
from occgrid_ism.map_io import save_map
from occgrid_ism.mapping import DEFAULT_PRIOR, ISM_KINDS, OccupancyMapper
from occgrid_ism.nodes.conversions import (classify_range, DROP_REASONS, occupancy_grid_msg,
                                           pose_xyyaw, stamp_ns)
from occgrid_ism.nodes.parameters import declare, ParameterError
from occgrid_ism.nodes.spin import EXECUTORS, run_node
from occgrid_ism.sensors import MODEL_FIELDS, preset, PRESETS, segment_yaws
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import Range
from std_msgs.msg import UInt64
from std_srvs.srv import Trigger


#: Latched map: a subscriber that joins late still gets the latest one (as nav2 map_server).
MAP_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _compose(base, offset):
    """Pose ``offset`` (x, y, yaw) expressed in ``base``'s frame, composed into base's parent."""
    bx, by, byaw = base
    ox, oy, oyaw = offset
    c, s = math.cos(byaw), math.sin(byaw)
    return bx + c * ox - s * oy, by + s * ox + c * oy, byaw + oyaw


class _PoseSource:
    """Poses of one PoseStamped topic, kept so that a reading finds the one at its stamp."""

    def __init__(self, tolerance_ns, size=512):
        self.tolerance_ns = tolerance_ns
        self.poses = deque(maxlen=size)          # (stamp_ns, (x, y, yaw)), ascending stamps

    def add(self, t_ns, pose):
        if self.poses and t_ns < self.poses[-1][0]:
            self.poses.clear()                   # time went backwards (bag loop, sim reset)
        self.poses.append((t_ns, pose))

    def lookup(self, t_ns):
        """Return the latest pose at or before ``t_ns`` within tolerance, else None."""
        for stamp, pose in reversed(self.poses):
            if stamp <= t_ns:
                return pose if t_ns - stamp <= self.tolerance_ns else None
        return None

    def newest(self):
        return self.poses[-1][0] if self.poses else None


class _Sensor:
    """One single-segment sensor: its model, its pose and its counters."""

    def __init__(self, name, topic, preset_, overrides, pose_kind, pose_value):
        self.name = name
        self.topic = topic
        self.preset = preset_.with_overrides(**overrides)
        self.pose_kind = pose_kind               # 'static' | 'topic' | 'mount'
        self.pose_value = pose_value             # pose, topic name or mount offset
        self.models = {}
        self.fov_warned = False
        self.accepted = 0
        self.dropped = dict.fromkeys(DROP_REASONS, 0)
        self.pending = deque(maxlen=256)         # readings newer than the newest pose

    def model(self, fov, min_range, max_range):
        key = (fov, min_range, max_range)
        model = self.models.get(key)
        if model is None:
            model = self.preset.model(fov * self.preset.segments, min_range, max_range)
            if len(self.models) > 16:
                self.models.clear()
            self.models[key] = model
        return model


class IsmMapper(Node):
    """Fuse Range readings with the exact or sectoral ISM and publish the occupancy grid."""

    def __init__(self, **kwargs):
        super().__init__('ism_mapper', **kwargs)
        self._declare_parameters()
        self.spec, self.mapper, self.sensors = self._configure()
        self._pose_sources = {}
        self._dirty = True
        self._busy_s = 0.0
        self._fused = 0
        self._last_warn = {}
        self.map_pub = self.create_publisher(OccupancyGrid, 'map', MAP_QOS)
        self.received_pub = self.create_publisher(UInt64, '~/readings_received', MAP_QOS)
        self._received = 0
        self._published_received = 0
        for sensor in self.sensors:
            if sensor.pose_kind in ('topic', 'mount'):
                self._pose_source(sensor.pose_value if sensor.pose_kind == 'topic'
                                  else self.robot_pose_topic)
        for sensor in self.sensors:
            self.create_subscription(Range, sensor.topic,
                                     lambda msg, s=sensor: self.on_range(s, msg),
                                     self._input_qos())
        self.create_service(Trigger, '~/save_map', self.on_save_map)
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.create_timer(1.0 / self.publish_rate, self.publish_if_changed)
        self.create_timer(self.stats_period, self.log_stats)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self._latencies_ns = []
        self._map_publications = 0
        self.create_timer(self.diagnostics_period, self.publish_diagnostics)
        self._prepare_footprints()
        self.publish_map()
        self.get_logger().info(
            f'{len(self.sensors)} sensor(s), {self.spec.width}x{self.spec.height} cells at '
            f'{self.spec.resolution} m, ism={self.mapper.ism} sectors={self.mapper.sectors} '
            f'prior={self.mapper.prior}')

    def _prepare_footprints(self):
        """
        Build now what the sensors' first readings would wait for.

        A fixed sensor gets its footprint, a moving one the footprint discs of its range, when
        its preset gives FOV and range (else the Range messages complete the model).
        """
        start, fixed, ranges, discs = time.perf_counter(), 0, set(), 0
        for sensor in self.sensors:
            device = sensor.preset
            if None in (device.fov, device.min_range, device.max_range):
                continue
            model = sensor.model(device.fov / device.segments, device.min_range,
                                 device.max_range)
            if sensor.pose_kind == 'static':
                self.mapper.prepare(model, sensor.pose_value)
                fixed += 1
            elif (model.r_min, model.r_max) not in ranges:
                ranges.add((model.r_min, model.r_max))
                discs += self.mapper.prepare_discs(model)
        if fixed or discs:
            self.get_logger().info(f'prepared {fixed} fixed footprint(s) and {discs} footprint '
                                   f'disc(s) in {time.perf_counter() - start:.2f} s')

    # -- parameters ---------------------------------------------------------------------------

    def _declare(self, name, default, description, lo=None, hi=None):
        return declare(self, name, default, description, lo, hi)

    def _declare_parameters(self):
        d = self._declare
        self.frame_id = d('frame_id', 'map', 'Frame of the grid and of the sensor poses')
        self.resolution = d('resolution', 0.02, 'Cell edge, metres', 0.001, 10.0)
        self.width = d('width', 500, 'Grid width, cells', 1, 20000)
        self.height = d('height', 500, 'Grid height, cells', 1, 20000)
        self.origin = d('origin', [-5.0, 0.0], 'x, y of the corner of cell (0, 0), metres')
        self.ism = d('ism', 'sectoral', f'Inverse sensor model, one of {ISM_KINDS}')
        self.sectors = d('sectors', 3, 'Sectors B of the sectoral ISM', 1, 1024)
        self.prior = d('prior', DEFAULT_PRIOR, 'ISM prior P(o(c)) of a cell', 1e-6, 0.999)
        self.clamp_min = d('clamp_min', 0.12, 'Lower probability clamp of the map', 0.001, 0.499)
        self.clamp_max = d('clamp_max', 0.97, 'Upper probability clamp of the map', 0.501, 0.999)
        self.ring_width = d('ring_width', 0.0, 'Range bin, metres; 0 = resolution', 0.0, 10.0)
        self.position_quantum = d('position_quantum', 0.5,
                                  'Sensor positions snap to this fraction of a cell for the '
                                  'footprint geometry: 0 (exact, slower for moving sensors) '
                                  'or 0.25-1',
                                  0.0, 1.0)
        self.publish_rate = d('publish_rate', 2.0, 'Map publications per second', 0.01, 100.0)
        self.queue_depth = d('queue_depth', 100, 'Readings and poses each input topic holds '
                             'while the mapper is busy (sensor-data QoS otherwise)', 1, 100_000)
        self.stats_period = d('stats_period', 10.0, 'Seconds between counter logs', 0.1, 3600.0)
        self.diagnostics_period = d('diagnostics_period', 1.0,
                                    'Seconds between diagnostics (counters, latency)', 0.1, 3600.0)
        self.pose_tolerance = d('pose_tolerance', 0.1,
                                'Largest age of a pose used for a reading, seconds', 0.0, 10.0)
        self.robot_pose_topic = d('robot_pose_topic', 'robot_pose',
                                  'PoseStamped of the robot, for sensors given a mount')
        self.map_path = d('map_path', 'map', 'Path, without extension, of ~/save_map files')
        self.save_on_shutdown = d('save_on_shutdown', False, 'Save the map when stopped')
        self.executor_kind = d('executor', 'single_threaded',
                               f'Executor the node runs on, one of {EXECUTORS}; events (rclpy '
                               'EventsExecutor, experimental in Jazzy) costs less per message')
        self.sensor_names = d('sensors.names', Parameter.Type.STRING_ARRAY,
                              'Names of the sensors; each has sensors.<name>.* parameters')

    def _configure(self):
        if self.ism not in ISM_KINDS:
            raise ParameterError(f"parameter 'ism' is {self.ism!r}; allowed: {ISM_KINDS}")
        if self.executor_kind not in EXECUTORS:
            raise ParameterError(f"parameter 'executor' is {self.executor_kind!r}; allowed: "
                                 f'{EXECUTORS}')
        if not (self.position_quantum == 0.0 or self.position_quantum >= 0.25):
            raise ParameterError(f"parameter 'position_quantum' is {self.position_quantum!r}; "
                                 'allowed: 0 (exact poses) or [0.25, 1] cells')
        if len(self.origin) != 2 or not all(math.isfinite(v) for v in self.origin):
            raise ParameterError(f"parameter 'origin' is {list(self.origin)!r}; allowed: two "
                                 f'finite numbers x, y in metres')
        if not self.clamp_min < 0.5 < self.clamp_max:
            raise ParameterError('parameters clamp_min/clamp_max must bracket 0.5')
        spec = GridSpec(self.resolution, self.width, self.height, self.origin[0], self.origin[1],
                        self.frame_id)
        mapper = OccupancyMapper(spec, self.ism, self.sectors, self.prior, self.clamp_min,
                                 self.clamp_max, self.ring_width or None,
                                 position_quantum=self.position_quantum)
        names = list(self.sensor_names or [])
        if not names:
            raise ParameterError("parameter 'sensors.names' is empty; allowed: a list of one or "
                                 'more sensor names, each with sensors.<name>.* parameters')
        bad = [n for n in names if not re.fullmatch(r'[A-Za-z][A-Za-z0-9_]*', n)]
        if bad:
            raise ParameterError(f"parameter 'sensors.names' holds {bad!r}; allowed: names of "
                                 'letters, digits and underscores, starting with a letter')
        if len(set(names)) != len(names):
            raise ParameterError(f"parameter 'sensors.names' repeats a name: {names!r}")
        sensors = []
        for name in names:
            sensors.extend(self._configure_sensor(name))
        return spec, mapper, sensors

    def _configure_sensor(self, name):
        d = self._declare
        p = f'sensors.{name}.'
        topic = d(p + 'topic', name, 'Range topic (a segment i listens on <topic>/segment_<i>)')
        preset_name = d(p + 'preset', 'generic', f'One of {sorted(PRESETS)}')
        try:
            base = preset(preset_name)
        except ValueError as exc:
            raise ParameterError(f'parameter {p}preset: {exc}') from None
        overrides = {}
        for field in MODEL_FIELDS:
            value = d(p + field, math.nan, f'Override of the preset {field}; NaN keeps it')
            if not math.isnan(value):
                overrides[field] = float(value)
        segments = d(p + 'segments', 0, 'Segments of the device; 0 keeps the preset', 0, 64)
        if segments:
            overrides['segments'] = int(segments)
        pose = list(d(p + 'pose', [math.nan], 'Static x, y, yaw in the map frame'))
        pose_topic = d(p + 'pose_topic', '', 'PoseStamped of the sensor in the map frame')
        mount = list(d(p + 'mount', [math.nan], 'x, y, yaw on the robot (robot_pose_topic)'))
        given = [k for k, v in (('pose', not math.isnan(pose[0])), ('pose_topic', pose_topic),
                                ('mount', not math.isnan(mount[0]))) if v]
        if len(given) != 1:
            raise ParameterError(f'sensor {name!r}: set exactly one of {p}pose, {p}pose_topic, '
                                 f'{p}mount; got {given or "none"}')
        for key, value in (('pose', pose), ('mount', mount)):
            if key in given and (len(value) != 3 or not all(math.isfinite(v) for v in value)):
                raise ParameterError(f'parameter {p}{key} is {value!r}; allowed: three finite '
                                     'numbers x, y, yaw')
        device = base.with_overrides(**overrides)
        try:
            # Fields the Range messages fill in get placeholders here.
            r_min = device.min_range if device.min_range is not None else 0.0
            device.model(device.fov or 0.5, r_min,
                         device.max_range if device.max_range is not None else r_min + 1.0)
        except ValueError as exc:
            raise ParameterError(f'sensor {name!r} ({p}*): {exc}') from None
        kind = given[0]
        value = {'pose': tuple(pose), 'pose_topic': pose_topic, 'mount': tuple(mount)}[kind]
        kind = {'pose': 'static', 'pose_topic': 'topic', 'mount': 'mount'}[kind]
        if device.segments == 1:
            return [_Sensor(name, topic, device, {}, kind, value)]
        if device.fov is None:
            raise ParameterError(f'sensor {name!r}: a multi-segment device needs {p}fov')
        sensors = []
        for i, yaw in enumerate(segment_yaws(device.fov, device.segments)):
            offset = (0.0, 0.0, yaw)
            seg_value = value if kind == 'topic' else _compose(value, offset)
            seg = _Sensor(f'{name}/segment_{i}', f'{topic}/segment_{i}', device, {}, kind,
                          seg_value)
            seg.segment_offset = offset
            sensors.append(seg)
        return sensors

    # -- readings -----------------------------------------------------------------------------

    def _pose_source(self, topic):
        source = self._pose_sources.get(topic)
        if source is None:
            source = _PoseSource(int(self.pose_tolerance * 1e9))
            self._pose_sources[topic] = source
            self.create_subscription(PoseStamped, topic,
                                     lambda msg, t=topic: self.on_pose(t, msg),
                                     self._input_qos())
        return source

    def _input_qos(self):
        """
        Sensor-data QoS (best effort, volatile) with a deeper queue.

        rclpy's depth of 5 loses readings whenever one callback runs long, such as the first
        reading of a sensor range building its FootprintDisc.
        """
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.queue_depth,
                          reliability=qos_profile_sensor_data.reliability,
                          durability=qos_profile_sensor_data.durability)

    def on_pose(self, topic, msg):
        """Store a pose, then fuse readings that were waiting for it."""
        pose = pose_xyyaw(msg.pose)
        if not all(math.isfinite(v) for v in pose):
            return
        source = self._pose_sources[topic]
        source.add(stamp_ns(msg.header.stamp), pose)
        for sensor in self.sensors:
            if sensor.pending and self._source_of(sensor) is source:
                waiting = list(sensor.pending)
                sensor.pending.clear()
                for _, msg_range in waiting:
                    self.on_range(sensor, msg_range, retry=True)

    def _source_of(self, sensor):
        if sensor.pose_kind == 'topic':
            return self._pose_sources[sensor.pose_value]
        if sensor.pose_kind == 'mount':
            return self._pose_sources[self.robot_pose_topic]
        return None

    def _sensor_pose(self, sensor, t_ns):
        if sensor.pose_kind == 'static':
            return sensor.pose_value
        source = self._source_of(sensor)
        pose = source.lookup(t_ns)
        if pose is None:
            return None
        if sensor.pose_kind == 'topic':
            offset = getattr(sensor, 'segment_offset', None)
            return _compose(pose, offset) if offset else pose
        return _compose(pose, sensor.pose_value)

    def _drop(self, sensor, reason, detail=''):
        sensor.dropped[reason] += 1
        self._received += 1
        now = time.monotonic()
        key = (sensor.name, reason)
        if now - self._last_warn.get(key, -math.inf) >= 5.0:
            self._last_warn[key] = now
            self.get_logger().warning(
                f'{sensor.name}: dropped a reading ({reason}{": " + detail if detail else ""}); '
                f'{sensor.dropped[reason]} so far')

    def on_range(self, sensor, msg, retry=False):
        """Check one Range per REP 117 and fuse it, or count and drop it."""
        start = time.perf_counter()
        device = sensor.preset
        fov = device.fov
        msg_fov = float(msg.field_of_view)
        if fov is None:
            if not (math.isfinite(msg_fov) and 0.0 < msg_fov <= math.pi):
                return self._drop(sensor, 'bad_fov', f'field_of_view={msg_fov!r}')
            fov = msg_fov
        elif not sensor.fov_warned and math.isfinite(msg_fov) and \
                abs(msg_fov * device.segments - fov) > 1e-3 and abs(msg_fov - fov) > 1e-3:
            sensor.fov_warned = True
            self.get_logger().warning(
                f'{sensor.name}: message field_of_view {msg_fov:.4f} rad differs from the '
                f'configured {fov / device.segments:.4f} rad; using the configured value')
        fov_segment = fov / device.segments
        min_range = float(msg.min_range)
        max_range = float(msg.max_range)
        kind, z = classify_range(float(msg.range), min_range, max_range)
        if kind == 'drop':
            return self._drop(sensor, z, f'range={msg.range!r}')
        t_ns = stamp_ns(msg.header.stamp)
        pose = self._sensor_pose(sensor, t_ns)
        if pose is None:
            source = self._source_of(sensor)
            newest = source.newest()
            if not retry and (newest is None or t_ns > newest):
                if len(sensor.pending) == sensor.pending.maxlen:
                    sensor.pending.popleft()
                    self._drop(sensor, 'no_pose', 'too many readings wait for a pose')
                sensor.pending.append((time.monotonic(), msg))   # its pose may be on the way
                return None
            return self._drop(sensor, 'no_pose', f'stamp {t_ns * 1e-9:.3f}')
        try:
            model = sensor.model(fov_segment, min_range, max_range)
            self.mapper.integrate(model, pose, math.inf if kind == 'miss' else z)
        except ValueError as exc:
            return self._drop(sensor, 'rejected', str(exc))
        sensor.accepted += 1
        self._fused += 1
        self._received += 1
        self._dirty = True
        self._busy_s += time.perf_counter() - start
        if len(self._latencies_ns) < 100_000:
            self._latencies_ns.append(time.time_ns() - t_ns)
        return None

    def expire_pending(self):
        """Fuse or drop readings that waited for a pose longer than the pose tolerance."""
        deadline = time.monotonic() - max(self.pose_tolerance, 0.2)
        for sensor in self.sensors:
            while sensor.pending and sensor.pending[0][0] < deadline:
                _, msg = sensor.pending.popleft()
                self.on_range(sensor, msg, retry=True)

    # -- map output ---------------------------------------------------------------------------

    def publish_map(self):
        """Publish the map now."""
        msg = occupancy_grid_msg(self.spec, self.mapper.grid.occupancy_data(),
                                 self.get_clock().now().to_msg())
        self.map_pub.publish(msg)
        self.received_pub.publish(UInt64(data=self._received))
        self._map_publications += 1
        self._dirty = False

    def publish_if_changed(self):
        """Timer: publish when a reading changed the map."""
        self.expire_pending()
        if self._dirty or self._received != self._published_received:
            self._published_received = self._received
            self.publish_map()

    def save(self):
        """Write the nav2 map_server pair; return the two paths."""
        grid = self.mapper.grid
        observed = grid.known().reshape(self.spec.height, self.spec.width)
        return save_map(self.map_path, grid.probability(), observed, self.spec)

    def on_save_map(self, request, response):
        """Service ~/save_map."""
        try:
            pgm, yaml_path = self.save()
        except OSError as exc:
            response.success, response.message = False, f'could not save: {exc}'
        else:
            response.success, response.message = True, f'saved {pgm} and {yaml_path}'
        self.get_logger().info(response.message)
        return response

    def on_reset(self, request, response):
        """Service ~/reset: clear the grid."""
        self.mapper.reset()
        self.publish_map()
        response.success, response.message = True, 'map cleared'
        return response

    def stats(self):
        """Counters: fused readings, dropped by reason (all sensors), per sensor, busy time."""
        dropped = {}
        for sensor in self.sensors:
            for reason, count in sensor.dropped.items():
                if count:
                    dropped[reason] = dropped.get(reason, 0) + count
        return {
            'fused': self._fused,
            'dropped': dropped,
            'busy_s': self._busy_s,
            'sensors': {s.name: {'accepted': s.accepted,
                                 'dropped': {k: v for k, v in s.dropped.items() if v}}
                        for s in self.sensors},
        }

    def publish_diagnostics(self):
        """
        Timer: publish counters and latency on ``diagnostics`` (diagnostic_msgs).

        Latency is from a reading's header stamp to the end of its fusion, over the readings
        fused since the last report (meaningful when stamps come from this machine's clock).
        """
        stats = self.stats()
        dropped = stats['dropped']
        values = {
            'readings_received': self._received,
            'readings_fused': stats['fused'],
            'readings_dropped': sum(dropped.values()),
            'busy_ms_per_reading': 1e3 * stats['busy_s'] / max(stats['fused'], 1),
            'map_publications': self._map_publications,
            'readings_waiting_for_pose': sum(len(s.pending) for s in self.sensors),
        }
        values.update({f'dropped_{reason}': count for reason, count in dropped.items()})
        latencies, self._latencies_ns = self._latencies_ns, []
        if latencies:
            ordered = sorted(latencies)
            values['latency_samples'] = len(ordered)
            values['latency_mean_ms'] = 1e-6 * sum(ordered) / len(ordered)
            values['latency_p99_ms'] = 1e-6 * ordered[min(len(ordered) - 1,
                                                          int(0.99 * len(ordered)))]
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if dropped.get('no_pose') else DiagnosticStatus.OK,
            name=f'{self.get_name()}: fusion', hardware_id=self.get_fully_qualified_name(),
            message=f'{stats["fused"]} readings fused, {sum(dropped.values())} dropped',
            values=[KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                    for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(msg)

    def log_stats(self):
        """Log the counters."""
        stats = self.stats()
        dropped = sum(stats['dropped'].values())
        per = 1e3 * stats['busy_s'] / max(stats['fused'], 1)
        self.get_logger().info(f'fused {stats["fused"]} readings ({per:.3f} ms each), '
                               f'dropped {dropped}: {stats["sensors"]}')


def _finish(node, executor):
    """Publish the final map (and save it if asked), then let it reach subscribers."""
    node.publish_map()
    if node.save_on_shutdown:
        node.on_save_map(None, Trigger.Response())
    node.log_stats()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def main(args=None):
    """Run ism_mapper until SIGINT or SIGTERM; exit 1 on a bad parameter."""
    return run_node(IsmMapper, 'ism_mapper', args, finish=_finish)


if __name__ == '__main__':
    sys.exit(main())
