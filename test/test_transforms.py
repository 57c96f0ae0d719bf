"""
Tests of occgrid_ism.geometry.transforms, the ROS-free transform buffer.

Expected values come from 4x4 homogeneous matrices built here from the quaternion formula, from
rotations about one axis (where slerp is linear in the angle), or by hand; never from the
module's own arithmetic. Where tf2_ros is importable, lookups are compared with its Buffer.
"""

import math

import numpy as np
from occgrid_ism.geometry.transforms import (normalize_quaternion, Transform, TransformBuffer,
                                             TransformError)
import pytest

NS = 1_000_000_000


def rotation_matrix(q):
    """Return the 3x3 rotation matrix of a unit quaternion (x, y, z, w), term by term."""
    x, y, z, w = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z]])


def homogeneous(translation, q):
    """Return the 4x4 matrix mapping child coordinates to parent coordinates."""
    m = np.eye(4)
    m[:3, :3] = rotation_matrix(q)
    m[:3, 3] = translation
    return m


def matrix_of(transform):
    """Return the 4x4 matrix of a Transform returned by the module."""
    return homogeneous(transform.translation, transform.rotation)


def axis_angle(axis, angle):
    """Return the unit quaternion of a rotation by ``angle`` about ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(angle / 2.0)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2.0))


def random_pose(rng):
    """Return a random translation and a random unit quaternion, as tuples."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return tuple(rng.uniform(-2.0, 2.0, size=3)), tuple(q)


def assert_same_pose(transform, matrix, tol=1e-9):
    """Assert that the transform's translation and rotation are the 4x4 matrix's."""
    np.testing.assert_allclose(transform.translation, matrix[:3, 3], atol=tol)
    np.testing.assert_allclose(rotation_matrix(transform.rotation), matrix[:3, :3], atol=tol)
    assert math.isclose(np.linalg.norm(transform.rotation), 1.0, abs_tol=1e-12)


# -- quaternions and Transform --------------------------------------------------------------

def test_normalize_quaternion_scales_to_unit_norm():
    assert normalize_quaternion(0.0, 0.0, 0.0, 2.0) == (0.0, 0.0, 0.0, 1.0)
    x, y, z, w = normalize_quaternion(1.0, 0.0, 0.0, 1.0)
    assert x == pytest.approx(math.sqrt(0.5)) and w == pytest.approx(math.sqrt(0.5))
    assert y == 0.0 and z == 0.0
    np.testing.assert_allclose(normalize_quaternion(1, 2, 3, 4),
                               np.array([1, 2, 3, 4]) / 30 ** 0.5)


@pytest.mark.parametrize('q', [(0.0, 0.0, 0.0, 0.0), (1e-14, 0.0, 0.0, 0.0),
                               (math.nan, 0.0, 0.0, 1.0), (0.0, math.inf, 0.0, 1.0),
                               ('a', 0.0, 0.0, 1.0)])
def test_normalize_quaternion_rejects_zero_and_non_finite(q):
    with pytest.raises(ValueError, match='quaternion'):
        normalize_quaternion(*q)


def test_transform_compose_inverse_apply_match_matrices():
    rng = np.random.default_rng(12)
    for _ in range(50):
        a = Transform.create(*random_pose(rng))
        b = Transform.create(*random_pose(rng))
        ma, mb = matrix_of(a), matrix_of(b)
        assert_same_pose(a.compose(b), ma @ mb)
        assert_same_pose(a.inverse(), np.linalg.inv(ma))
        p = rng.uniform(-3, 3, size=3)
        np.testing.assert_allclose(a.apply(p), (ma @ np.append(p, 1.0))[:3], atol=1e-12)


def test_transform_create_normalises_and_validates():
    t = Transform.create((1, 2, 3), (0.0, 0.0, 3.0, 0.0))
    assert t.translation == (1.0, 2.0, 3.0) and t.rotation == (0.0, 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match='translation'):
        Transform.create((1.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='translation'):
        Transform.create((1.0, 2.0))
    with pytest.raises(ValueError, match='quaternion'):
        Transform.create((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    assert Transform.identity() == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def test_planar_yaw_of_a_rolled_frame_is_that_of_its_x_axis():
    # Yaw 30 degrees, then a roll of 60 degrees about the parent's x axis: q = qx(60) * qz(30).
    # The child's x axis is Rx(60) (cos 30, sin 30, 0) = (cos 30, sin 30 cos 60, sin 30 sin 60).
    c30, s30, c15, s15 = (math.cos(math.radians(30)), math.sin(math.radians(30)),
                          math.cos(math.radians(15)), math.sin(math.radians(15)))
    q = (s30 * c15, -s30 * s15, c30 * s15, c30 * c15)
    x, y, yaw, tilt = Transform((4.0, 5.0, 6.0), q).planar()
    assert (x, y) == (4.0, 5.0)
    assert yaw == pytest.approx(math.atan2(s30 * 0.5, c30))
    assert yaw != pytest.approx(2 * math.atan2(q[2], q[3]), abs=1e-3)   # q.z alone is wrong
    assert tilt == pytest.approx(math.radians(60))


def test_planar_matches_independent_axes_of_random_rotations():
    rng = np.random.default_rng(3)
    for _ in range(200):
        translation, q = random_pose(rng)
        r = rotation_matrix(q)
        _, _, yaw, tilt = Transform(translation, q).planar()
        x_axis, z_axis = r[:, 0], r[:, 2]
        assert yaw == pytest.approx(math.atan2(x_axis[1], x_axis[0]), abs=1e-9)
        assert tilt == pytest.approx(math.acos(np.clip(z_axis[2], -1, 1)), abs=1e-6)


def test_planar_tilt_of_level_pitched_and_upside_down_frames():
    assert Transform.identity().planar()[2:] == (0.0, 0.0)
    _, _, yaw, tilt = Transform((0, 0, 0), axis_angle((0, 1, 0), 0.3)).planar()
    assert yaw == pytest.approx(0.0, abs=1e-12) and tilt == pytest.approx(0.3)
    _, _, yaw, tilt = Transform((0, 0, 0), axis_angle((1, 0, 0), math.pi)).planar()
    assert yaw == pytest.approx(0.0, abs=1e-12) and tilt == pytest.approx(math.pi)


# -- interpolation ----------------------------------------------------------------------------

def test_midpoint_interpolates_translation_and_slerps_rotation():
    buffer = TransformBuffer()
    buffer.set_transform('odom', 'base_link', 1 * NS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    buffer.set_transform('odom', 'base_link', 3 * NS, (2.0, 4.0, -2.0),
                         (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)))
    mid = buffer.lookup('odom', 'base_link', 2 * NS)
    assert mid.translation == pytest.approx((1.0, 2.0, -1.0))
    # Halfway between yaw 0 and yaw 90 degrees: yaw 45 degrees.
    assert mid.rotation == pytest.approx(
        (0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)))
    quarter = buffer.lookup('odom', 'base_link', 1 * NS + NS // 2)
    assert quarter.translation == pytest.approx((0.5, 1.0, -0.5))
    assert quarter.rotation == pytest.approx(
        (0.0, 0.0, math.sin(math.pi / 16), math.cos(math.pi / 16)))


@pytest.mark.parametrize('flip', [1.0, -1.0])
def test_slerp_about_a_tilted_axis_is_linear_in_angle_and_takes_the_short_arc(flip):
    axis = (1.0, 2.0, 2.0)
    buffer = TransformBuffer()
    buffer.set_transform('a', 'b', 10 * NS, (0.0, 0.0, 0.0), axis_angle(axis, 0.2))
    # -q is the same rotation as q: the interpolation must not take the long way round.
    q1 = tuple(flip * v for v in axis_angle(axis, 1.4))
    buffer.set_transform('a', 'b', 14 * NS, (0.0, 0.0, 0.0), q1)
    for stamp, angle in ((12 * NS, 0.8), (11 * NS, 0.5), (13 * NS, 1.1)):
        got = buffer.lookup('a', 'b', stamp)
        np.testing.assert_allclose(rotation_matrix(got.rotation),
                                   rotation_matrix(axis_angle(axis, angle)), atol=1e-12)


def test_samples_are_returned_exactly_at_their_stamps():
    rng = np.random.default_rng(5)
    buffer = TransformBuffer()
    poses = {k * NS // 10: random_pose(rng) for k in range(1, 6)}
    for stamp, (t, q) in poses.items():
        buffer.set_transform('map', 'odom', stamp, t, q)
    for stamp, (t, q) in poses.items():
        assert_same_pose(buffer.lookup('map', 'odom', stamp), homogeneous(t, q), tol=1e-12)


def test_out_of_order_samples_within_a_second_are_sorted_in():
    buffer = TransformBuffer()
    buffer.set_transform('a', 'b', 10 * NS, (10.0, 0.0, 0.0), (0, 0, 0, 1))
    assert buffer.set_transform('a', 'b', 12 * NS, (12.0, 0.0, 0.0), (0, 0, 0, 1)) is False
    assert buffer.set_transform('a', 'b', 11 * NS, (0.0, 0.0, 0.0), (0, 0, 0, 1)) is False
    assert buffer.time_jumps == 0
    assert buffer.lookup('a', 'b', 10 * NS + NS // 2).translation == pytest.approx((5, 0, 0))
    assert buffer.lookup('a', 'b', 11 * NS + NS // 2).translation == pytest.approx((6, 0, 0))
    # The same stamp again replaces the sample.
    buffer.set_transform('a', 'b', 11 * NS, (11.0, 0.0, 0.0), (0, 0, 0, 1))
    assert buffer.lookup('a', 'b', 11 * NS).translation == pytest.approx((11, 0, 0))


# -- chains -----------------------------------------------------------------------------------

#: parent of each frame of the test tree, and whether its edge is static.
TREE = {
    'odom': ('map', False),
    'base_link': ('odom', False),
    'sonar_left': ('base_link', True),
    'sonar_right': ('base_link', True),
    'landmark': ('map', True),
    'marker': ('landmark', False),
}


def filled_tree(rng, stamps):
    """Return a buffer of TREE with random poses, and {frame: {stamp: matrix}} per edge."""
    buffer = TransformBuffer()
    edges = {}
    for child, (parent, static) in TREE.items():
        edges[child] = {}
        for stamp in ([0] if static else stamps):
            t, q = random_pose(rng)
            buffer.set_transform(parent, child, stamp, t, q, static=static)
            edges[child][stamp] = homogeneous(t, q)
    return buffer, edges


def pose_in_map(frame, edges, stamp):
    """Return the matrix of ``frame`` in map at ``stamp`` (a sample of every edge)."""
    m = np.eye(4)
    while frame != 'map':
        samples = edges[frame]
        m = samples.get(stamp, samples.get(0)) @ m
        frame = TREE[frame][0]
    return m


def test_lookups_between_any_two_frames_equal_matrix_products():
    rng = np.random.default_rng(7)
    stamps = [1 * NS, 2 * NS, 3 * NS]
    buffer, edges = filled_tree(rng, stamps)
    frames = ['map'] + list(TREE)
    for stamp in stamps:
        for target in frames:
            for source in frames:
                expected = (np.linalg.inv(pose_in_map(target, edges, stamp))
                            @ pose_in_map(source, edges, stamp))
                assert_same_pose(buffer.lookup(target, source, stamp), expected)


def test_leaf_to_leaf_of_different_branches_and_back():
    rng = np.random.default_rng(8)
    buffer, edges = filled_tree(rng, [5 * NS])
    m_sonar = pose_in_map('sonar_left', edges, 5 * NS)
    m_marker = pose_in_map('marker', edges, 5 * NS)
    forward = buffer.lookup('marker', 'sonar_left', 5 * NS)
    backward = buffer.lookup('sonar_left', 'marker', 5 * NS)
    assert_same_pose(forward, np.linalg.inv(m_marker) @ m_sonar)
    assert_same_pose(backward, np.linalg.inv(m_sonar) @ m_marker)
    # Two leaves under base_link: static edges only, so any stamp of the tree works.
    same_parent = (np.linalg.inv(edges['sonar_right'][0]) @ edges['sonar_left'][0])
    assert_same_pose(buffer.lookup('sonar_right', 'sonar_left', 5 * NS), same_parent)
    assert_same_pose(buffer.lookup('sonar_right', 'sonar_left', 123), same_parent)


def test_chain_with_an_interpolated_edge_between_static_ones():
    rng = np.random.default_rng(9)
    buffer = TransformBuffer()
    t_static, q_static = random_pose(rng)
    t_sensor, q_sensor = random_pose(rng)
    _, q_robot = random_pose(rng)
    buffer.set_transform('map', 'odom', 0, t_static, q_static, static=True)
    buffer.set_transform('odom', 'base_link', 1 * NS, (0.0, 0.0, 0.0), q_robot)
    buffer.set_transform('odom', 'base_link', 3 * NS, (2.0, -4.0, 6.0), q_robot)
    buffer.set_transform('base_link', 'sensor', 0, t_sensor, q_sensor, static=True)
    expected = (homogeneous(t_static, q_static) @ homogeneous((1.0, -2.0, 3.0), q_robot)
                @ homogeneous(t_sensor, q_sensor))
    assert_same_pose(buffer.lookup('map', 'sensor', 2 * NS), expected)
    assert_same_pose(buffer.lookup('sensor', 'map', 2 * NS), np.linalg.inv(expected))


def test_same_frame_is_identity_and_leading_slash_is_dropped():
    buffer = TransformBuffer()
    buffer.set_transform('/map', '/odom', NS, (1.0, 0.0, 0.0), (0, 0, 0, 1))
    assert buffer.lookup('odom', 'odom', 5 * NS) == Transform.identity()
    assert buffer.lookup('/map', 'odom', NS).translation == (1.0, 0.0, 0.0)
    assert list(buffer.frames()) == ['map', 'odom']


# -- static edges, latest time ----------------------------------------------------------------

def test_static_edges_are_timeless():
    buffer = TransformBuffer(cache_time=1.0)
    buffer.set_transform('base_link', 'sensor', 50 * NS, (0.1, 0.2, 0.3), (0, 0, 0, 1),
                         static=True)
    for stamp in (1, 50 * NS, 10 ** 6 * NS, 0):
        assert buffer.lookup('base_link', 'sensor', stamp).translation == (0.1, 0.2, 0.3)
    assert buffer.latest_common_stamp('base_link', 'sensor') is None
    # Within a chain, the dynamic edge alone decides which stamps work.
    buffer.set_transform('odom', 'base_link', 7 * NS, (1.0, 0.0, 0.0), (0, 0, 0, 1))
    assert buffer.lookup('odom', 'sensor', 7 * NS).translation == pytest.approx((1.1, 0.2, 0.3))
    assert not buffer.can_transform('odom', 'sensor', 50 * NS)


def test_stamp_zero_is_the_latest_common_time():
    buffer = TransformBuffer()
    for k in range(6):
        buffer.set_transform('map', 'odom', k * NS, (float(k), 0.0, 0.0), (0, 0, 0, 1))
    for k in range(5):
        buffer.set_transform('odom', 'base_link', k * NS, (0.0, float(k), 0.0), (0, 0, 0, 1))
    assert buffer.latest_common_stamp('map', 'base_link') == 4 * NS
    assert buffer.latest_common_stamp('base_link', 'map') == 4 * NS
    assert buffer.lookup('map', 'base_link', 0).translation == pytest.approx((4.0, 4.0, 0.0))
    assert buffer.lookup('map', 'odom', 0).translation == pytest.approx((5.0, 0.0, 0.0))


# -- refusals ---------------------------------------------------------------------------------

def test_extrapolation_is_refused_on_both_sides():
    buffer = TransformBuffer()
    buffer.set_transform('map', 'odom', 0, (0, 0, 0), (0, 0, 0, 1), static=True)
    buffer.set_transform('odom', 'base_link', 1 * NS, (0, 0, 0), (0, 0, 0, 1))
    buffer.set_transform('odom', 'base_link', 2 * NS, (1, 0, 0), (0, 0, 0, 1))
    assert buffer.can_transform('map', 'base_link', 1 * NS)
    assert buffer.can_transform('map', 'base_link', 2 * NS)
    for stamp, future in ((1 * NS - 1, False), (2 * NS + 1, True), (NS // 2, False)):
        with pytest.raises(TransformError) as info:
            buffer.lookup('map', 'base_link', stamp)
        error = info.value
        assert isinstance(error, LookupError)
        assert error.reason == 'extrapolation' and error.future is future
        assert (error.target, error.source, error.stamp_ns) == ('map', 'base_link', stamp)
        assert 'base_link' in str(error) and 'map' in str(error)
        assert f'{stamp // NS}.{stamp % NS:09d} s' in str(error)
        assert not buffer.can_transform('map', 'base_link', stamp)


def test_unknown_frame_and_disconnected_trees():
    buffer = TransformBuffer()
    buffer.set_transform('map', 'odom', NS, (0, 0, 0), (0, 0, 0, 1))
    buffer.set_transform('world', 'robot', NS, (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(TransformError, match="'sonar'") as info:
        buffer.lookup('map', 'sonar', NS)
    assert info.value.reason == 'unknown_frame' and info.value.future is None
    with pytest.raises(TransformError) as info:
        buffer.lookup('sonar', 'sonar', NS)
    assert info.value.reason == 'unknown_frame'
    with pytest.raises(TransformError) as info:
        buffer.lookup('odom', 'robot', NS)
    assert info.value.reason == 'no_path'
    assert "'robot'" in str(info.value) and "'odom'" in str(info.value)
    assert not buffer.can_transform('map', 'world', NS)


def test_cache_time_bounds_the_history():
    buffer = TransformBuffer(cache_time=2.0)
    for k in range(6):
        buffer.set_transform('a', 'b', k * NS, (float(k), 0, 0), (0, 0, 0, 1))
    assert buffer.frames()['b'] == ('a', 'dynamic', 3 * NS, 5 * NS)
    with pytest.raises(TransformError) as info:
        buffer.lookup('a', 'b', 2 * NS + NS // 2)
    assert info.value.reason == 'extrapolation' and info.value.future is False
    assert buffer.lookup('a', 'b', 3 * NS + NS // 2).translation == pytest.approx((3.5, 0, 0))


def test_time_jump_backwards_clears_dynamic_history_and_keeps_static():
    buffer = TransformBuffer()
    buffer.set_transform('base_link', 'sensor', 0, (0.5, 0, 0), (0, 0, 0, 1), static=True)
    for k in range(10, 21):
        buffer.set_transform('map', 'odom', k * NS, (float(k), 0, 0), (0, 0, 0, 1))
        buffer.set_transform('odom', 'base_link', k * NS, (0, float(k), 0), (0, 0, 0, 1))
    # Half a second older than the newest: a late sample, not a jump.
    assert buffer.set_transform('map', 'odom', 19 * NS + NS // 2, (0, 0, 0), (0, 0, 0, 1)) \
        is False
    # 1.5 s older than the newest sample of its edge: a bag loop or a simulator reset.
    assert buffer.set_transform('map', 'odom', 18 * NS + NS // 2, (7, 0, 0), (0, 0, 0, 1))
    assert buffer.time_jumps == 1
    assert not buffer.can_transform('map', 'odom', 15 * NS)
    assert buffer.lookup('map', 'odom', 18 * NS + NS // 2).translation == (7.0, 0.0, 0.0)
    # The other dynamic edge is empty until it is published again; the static edge stays.
    with pytest.raises(TransformError) as info:
        buffer.lookup('odom', 'base_link', 15 * NS)
    assert info.value.reason == 'extrapolation' and info.value.future is True
    assert buffer.lookup('base_link', 'sensor', 3).translation == (0.5, 0.0, 0.0)
    assert buffer.frames()['base_link'] == ('odom', 'dynamic', None, None)


def test_clear_keeps_static_unless_asked():
    buffer = TransformBuffer()
    buffer.set_transform('base_link', 'sensor', 0, (0.5, 0, 0), (0, 0, 0, 1), static=True)
    buffer.set_transform('odom', 'base_link', NS, (1, 0, 0), (0, 0, 0, 1))
    buffer.clear()
    assert buffer.can_transform('base_link', 'sensor')
    assert not buffer.can_transform('odom', 'base_link', NS)
    buffer.clear(static=True)
    assert buffer.frames() == {}
    with pytest.raises(TransformError):
        buffer.lookup('base_link', 'sensor')


def test_a_new_parent_replaces_the_edge():
    buffer = TransformBuffer()
    buffer.set_transform('odom', 'base_link', NS, (1, 0, 0), (0, 0, 0, 1))
    buffer.set_transform('map', 'base_link', 2 * NS, (2, 0, 0), (0, 0, 0, 1))
    assert buffer.frames()['base_link'] == ('map', 'dynamic', 2 * NS, 2 * NS)
    assert buffer.lookup('map', 'base_link', 2 * NS).translation == (2.0, 0.0, 0.0)
    assert not buffer.can_transform('odom', 'base_link', NS)


def test_a_frame_with_two_parents_in_turn_keeps_each_parents_history():
    buffer = TransformBuffer()
    buffer.set_transform('map', 'odom', 0, (10, 0, 0), (0, 0, 0, 1), static=True)
    for k in range(5):                           # two publishers, 10 ms apart, in turn
        buffer.set_transform('map', 'base_link', k * NS // 50, (10 + k, 0, 0), (0, 0, 0, 1))
        buffer.set_transform('odom', 'base_link', k * NS // 50 + NS // 100, (k + 0.5, 0, 0),
                             (0, 0, 0, 1))
    # The newest transform's parent (odom) decides, with its own history: interpolated.
    assert buffer.frames()['base_link'][:2] == ('odom', 'dynamic')
    got = buffer.lookup('map', 'base_link', 3 * NS // 50)
    assert got.translation == pytest.approx((13.0, 0.0, 0.0))
    buffer.set_transform('map', 'base_link', 5 * NS // 50, (15, 0, 0), (0, 0, 0, 1))
    assert buffer.lookup('map', 'base_link', 3 * NS // 50).translation == \
        pytest.approx((13.0, 0.0, 0.0)), 'the map parent kept its samples'
    assert buffer.parent_switches == 9 and buffer.rival_parents == {
        'base_link': ('odom', 'map')}
    # A re-parenting (the old parent's samples long gone) is no rival.
    other = TransformBuffer()
    other.set_transform('odom', 'base_link', NS, (1, 0, 0), (0, 0, 0, 1))
    other.set_transform('map', 'base_link', 20 * NS, (2, 0, 0), (0, 0, 0, 1))
    other.set_transform('odom', 'base_link', 21 * NS, (3, 0, 0), (0, 0, 0, 1))
    assert other.parent_switches == 0 and other.rival_parents == {}
    # A rival parent may still not close a loop.
    with pytest.raises(ValueError, match='loop'):
        buffer.set_transform('base_link', 'map', NS, (0, 0, 0), (0, 0, 0, 1))


@pytest.mark.parametrize('args, match', [
    (('map', 'map', NS, (0, 0, 0), (0, 0, 0, 1)), 'differ'),
    (('', 'odom', NS, (0, 0, 0), (0, 0, 0, 1)), 'parent'),
    (('map', '/', NS, (0, 0, 0), (0, 0, 0, 1)), 'child'),
    (('map', 'odom', -1, (0, 0, 0), (0, 0, 0, 1)), 'stamp_ns'),
    (('map', 'odom', 1.5, (0, 0, 0), (0, 0, 0, 1)), 'stamp_ns'),
    (('map', 'odom', NS, (0, math.nan, 0), (0, 0, 0, 1)), 'translation'),
    (('map', 'odom', NS, (0, 0, 0), (0, 0, 0, 0)), 'quaternion'),
    (('map', 'odom', NS, (0, 0, 0), (0, math.inf, 0, 1)), 'quaternion'),
    (('base_link', 'map', NS, (0, 0, 0), (0, 0, 0, 1)), 'loop'),
])
def test_set_transform_rejects_bad_input(args, match):
    buffer = TransformBuffer()
    buffer.set_transform('map', 'odom', 0, (0, 0, 0), (0, 0, 0, 1))
    buffer.set_transform('odom', 'base_link', 0, (0, 0, 0), (0, 0, 0, 1))
    before = buffer.frames()
    with pytest.raises(ValueError, match=match):
        buffer.set_transform(*args)
    assert buffer.frames() == before


@pytest.mark.parametrize('kwargs', [{'cache_time': 0.0}, {'cache_time': math.inf},
                                    {'jump_back': -1.0}, {'cache_time': 'x'}])
def test_buffer_rejects_bad_parameters(kwargs):
    with pytest.raises(ValueError):
        TransformBuffer(**kwargs)


def test_set_transform_normalises_the_quaternion():
    buffer = TransformBuffer()
    buffer.set_transform('a', 'b', NS, (0, 0, 0), (0.0, 0.0, 2.0, 2.0))
    got = buffer.lookup('a', 'b', NS).rotation
    assert got == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))


# -- against tf2_ros --------------------------------------------------------------------------

def test_lookups_equal_those_of_tf2_ros():
    tf2_ros = pytest.importorskip('tf2_ros')
    from geometry_msgs.msg import TransformStamped
    from rclpy.duration import Duration
    from rclpy.time import Time

    rng = np.random.default_rng(11)
    theirs = tf2_ros.Buffer(cache_time=Duration(seconds=10))
    ours = TransformBuffer(cache_time=10.0)
    stamps = [k * NS // 4 for k in range(4, 21)]
    for child, (parent, static) in TREE.items():
        for stamp in ([NS] if static else stamps):
            t, q = random_pose(rng)
            ours.set_transform(parent, child, stamp, t, q, static=static)
            msg = TransformStamped()
            msg.header.frame_id = parent
            msg.header.stamp = Time(nanoseconds=stamp).to_msg()
            msg.child_frame_id = child
            v, r = msg.transform.translation, msg.transform.rotation
            v.x, v.y, v.z = t
            r.x, r.y, r.z, r.w = q
            if static:
                theirs.set_transform_static(msg, 'test')
            else:
                theirs.set_transform(msg, 'test')
    frames = ['map'] + list(TREE)
    for _ in range(100):
        target, source = rng.choice(frames, size=2)
        stamp = int(rng.integers(stamps[0], stamps[-1] + 1))
        got = theirs.lookup_transform(str(target), str(source), Time(nanoseconds=stamp))
        v, r = got.transform.translation, got.transform.rotation
        assert_same_pose(ours.lookup(str(target), str(source), stamp),
                         homogeneous((v.x, v.y, v.z), (r.x, r.y, r.z, r.w)), tol=1e-7)
    for stamp in (stamps[0] - 1, stamps[-1] + 1):
        assert not ours.can_transform('map', 'sonar_left', stamp)
        assert not theirs.can_transform('map', 'sonar_left', Time(nanoseconds=stamp))
