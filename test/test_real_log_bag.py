"""A real indoor log recorded as a robot would (Range, /tf, /tf_static), mapped offline."""

import math
import os

import numpy as np
from occgrid_ism.datasets.carmen import read_carmen
from occgrid_ism.datasets.laser_truth import LaserCounts
from occgrid_ism.datasets.virtual_sensors import VirtualRing
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.model.presets import preset
from occgrid_ism.tools.map_from_bag import main as map_from_bag
import pytest
from test_bringup import _read_map
from test_map_from_bag import _header, _quaternion, _types, _write_bag
import yaml

pytestmark = pytest.mark.slow

LOG = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, 'data',
                   'aces-corrected.log.gz')


def _transform(g, ts, stamp, parent, child, x, y, yaw):
    return g['geometry_msgs/msg/TransformStamped'](
        header=_header(ts, stamp, parent), child_frame_id=child,
        transform=g['geometry_msgs/msg/Transform'](
            translation=g['geometry_msgs/msg/Vector3'](x=x, y=y, z=0.0),
            rotation=_quaternion(ts, yaw)))


def _record(scans, model, path):
    """Write the bag a robot with a ring of 15 degree sensors on that laser would record."""
    ts = _types()
    g = ts.types
    ring = VirtualRing(model)
    t0 = 1_000_000_000_000
    static = [_transform(g, ts, t0, 'base_link', f's{i}', 0.0, 0.0, float(yaw))
              for i, yaw in enumerate(ring.yaws)]
    messages = [('/tf_static', t0, g['tf2_msgs/msg/TFMessage'](transforms=static))]
    rng = np.random.default_rng(0)
    for k, scan in enumerate(scans):
        stamp = t0 + k * 200_000_000                    # 5 scans a second
        x, y, yaw = scan.pose
        messages.append(('/tf', stamp, g['tf2_msgs/msg/TFMessage'](
            transforms=[_transform(g, ts, stamp, 'map', 'base_link', x, y, yaw)])))
        for i, z in enumerate(ring.readings(scan, rng)[1]):
            messages.append((f'/s{i}/range', stamp + 1000 + i, g['sensor_msgs/msg/Range'](
                header=_header(ts, stamp, f's{i}'), radiation_type=1,
                field_of_view=float(model.fov), min_range=float(model.r_min),
                max_range=float(model.r_max), range=float(z), variance=0.0)))
    _write_bag(path, messages)
    return [f's{i}' for i in range(ring.yaws.size)]


def test_a_real_building_mapped_from_its_bag_reads_safely_in_nav2(tmp_path):
    scans = read_carmen(LOG).scans
    xy = np.array([s.pose[:2] for s in scans])
    res, margin = 0.05, 4.5
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    width, height = (int(v) for v in np.ceil((hi - lo) / res))
    spec = GridSpec(res, width, height, lo[0], lo[1])
    model = preset('paper').with_overrides(fov=math.radians(15), max_range=4.0,
                                           z_max=4.0).model()
    names = _record(scans, model, tmp_path / 'aces')
    sensors = {n: {'topic': f'/{n}/range', 'preset': 'paper', 'fov': model.fov,
                   'max_range': 4.0, 'z_max': 4.0} for n in names}
    params = {'resolution': res, 'width': width, 'height': height,
              'origin': [float(lo[0]), float(lo[1])], 'sensors': dict(sensors, names=names)}
    (tmp_path / 'aces.yaml').write_text(yaml.safe_dump(
        {'ism_mapper': {'ros__parameters': params}}))
    assert map_from_bag([str(tmp_path / 'aces'), '--params-file', str(tmp_path / 'aces.yaml'),
                         '--out', str(tmp_path / 'map'), '--png', '--no-progress']) == 0
    assert (tmp_path / 'map.png').read_bytes()[:4] == b'\x89PNG'

    # The saved pair as nav2's map_server reads it (trinary, negate 0).
    meta, image = _read_map(str(tmp_path / 'map.yaml'))
    occupancy = (255 - image.astype(float)) / 255
    occupied = occupancy > meta['occupied_thresh']
    free = occupancy < meta['free_thresh']
    assert not np.any(free & (image == 205)), 'an unknown cell loads as free'

    # Ground truth: what the full laser saw over the whole log.
    counts = LaserCounts(spec, 10.0)
    for scan in scans:
        counts.add_scan(scan.pose, scan.angles, scan.ranges)
    truth_occupied, truth_free = counts.truth()
    known = occupied | free
    walls = truth_occupied & known
    assert walls.sum() > 2000 and (truth_free & known).sum() > 100_000
    # The goals on a real log: walls read as free <= 1 %; walls found within a cell.
    assert np.sum(free & truth_occupied) / walls.sum() <= 0.01
    near = np.zeros_like(occupied)
    padded = np.pad(occupied, 1)
    for dy in range(3):
        for dx in range(3):
            near |= padded[dy:dy + height, dx:dx + width]
    assert np.mean(near[truth_occupied & known]) > 0.9
    assert np.sum(free & truth_free) / truth_free.sum() > 0.5
