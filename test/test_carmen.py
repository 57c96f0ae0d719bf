"""CARMEN log reading: FLASER lines by hand, mixed logs, bad lines, and the logs in data/."""

import gzip
import math
import os

import numpy as np
from occgrid_ism.datasets.carmen import (CarmenError, format_flaser, LaserScan, parse_flaser,
                                         read_carmen)
import pytest

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'data')

LINE = 'FLASER 4 1.5 2.25 81.83 0.4 10.0 -2.5 1.5708 9.9 -2.4 1.57 1234.5 host 1234.6'


def test_flaser_fields_by_hand():
    scan = parse_flaser(LINE, line_no=7)
    np.testing.assert_array_equal(scan.ranges, [1.5, 2.25, 81.83, 0.4])
    np.testing.assert_allclose(np.degrees(scan.angles), [-90.0, -89.0, -88.0, -87.0])
    assert scan.pose == (10.0, -2.5, 1.5708)
    assert scan.odometry == (9.9, -2.4, 1.57)
    assert scan.timestamp == 1234.5
    assert scan.line == 7
    half = parse_flaser(LINE, start=-math.pi / 4, step=math.radians(0.5))
    np.testing.assert_allclose(np.degrees(half.angles), [-45.0, -44.5, -44.0, -43.5])


def test_other_lines_are_counted_and_skipped(tmp_path):
    path = tmp_path / 'mixed.log.gz'
    text = '\n'.join([
        '# message formats defined: PARAM SYNC ODOM FLASER', 'PARAM robot_use_laser on nohost 0',
        'ODOM 0 0 0 0 0 0 0 pippo 0', LINE, '', 'NEFF 60', 'ODOM 1 0 0 0 0 0 1 pippo 1',
        LINE.replace('10.0 -2.5', '11.0 -3.5'), 'RLASER 1 2.0 0 0 0 0 0 0 0 h 0'])
    with gzip.open(path, 'wt') as f:
        f.write(text + '\n')
    log = read_carmen(str(path))
    assert [s.pose[:2] for s in log.scans] == [(10.0, -2.5), (11.0, -3.5)]
    assert [s.line for s in log.scans] == [4, 8]
    assert log.skipped == {'#': 1, 'PARAM': 1, 'ODOM': 2, '': 1, 'NEFF': 1, 'RLASER': 1}
    assert log.bad == []
    # The same lines given directly.
    assert len(read_carmen(text.splitlines()).scans) == 2


def test_format_and_parse_round_trip():
    rng = np.random.default_rng(1)
    scan = LaserScan(np.round(rng.uniform(0.1, 30, 181), 3), np.zeros(181),
                     (1.25, -3.5, 0.3), (1.0, -3.0, 0.25), 17.5)
    back = parse_flaser(format_flaser(scan))
    np.testing.assert_allclose(back.ranges, scan.ranges)
    np.testing.assert_allclose(back.pose, scan.pose)
    np.testing.assert_allclose(back.odometry, scan.odometry)
    assert back.timestamp == 17.5
    assert back.ranges.size == 181


@pytest.mark.parametrize('line, words', [
    ('FLASER', 'beam count'),
    ('FLASER x 1 2', 'beam count'),
    ('FLASER 0 1 2 3 4 5 6 7 h 8', 'positive'),
    ('FLASER 4 1.5 2.25 81.83 0.4 10.0 -2.5 1.5708 9.9', 'truncated'),
    ('FLASER 2 1.5 abc 0 0 0 0 0 0 0 h 0', 'not a number'),
    ('FLASER 2 1.5 2.0 nan 0 0 0 0 0 0 h 0', 'finite'),
    ('FLASER 2 1.5 -2.0 0 0 0 0 0 0 0 h 0', '>= 0'),
])
def test_bad_flaser_lines_name_the_line(line, words):
    lines = [LINE, line, LINE]
    with pytest.raises(CarmenError, match=r'<lines>:2: .*' + words):
        read_carmen(lines)
    log = read_carmen(lines, strict=False)
    assert len(log.scans) == 2
    assert len(log.bad) == 1 and log.bad[0].startswith('<lines>:2: ')


def test_unreadable_files_raise(tmp_path):
    with pytest.raises(CarmenError, match='missing.log: cannot be read'):
        read_carmen(str(tmp_path / 'missing.log'))
    broken = tmp_path / 'broken.log.gz'
    broken.write_bytes(b'not gzip at all')
    with pytest.raises(CarmenError, match='broken.log.gz: cannot be read'):
        read_carmen(str(broken))


@pytest.mark.parametrize('name, scans, beams', [('aces', 440, 180), ('orebro', 237, 181)])
def test_the_logs_in_data(name, scans, beams):
    log = read_carmen(os.path.join(DATA, f'{name}-corrected.log.gz'))
    assert len(log.scans) == scans and log.bad == []
    assert all(s.ranges.size == beams for s in log.scans)
    assert log.skipped.get('ODOM', 0) > 0 and log.skipped.get('NEFF', 0) == scans
    first = log.scans[0]
    assert math.degrees(first.angles[0]) == pytest.approx(-90.0)
    assert math.degrees(first.angles[-1]) == pytest.approx(-90.0 + beams - 1)
    assert np.all(first.ranges > 0.0)
