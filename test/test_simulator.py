"""Scenes, ray casting and readings sampled from the nearest-target SM."""

import math
import os

import numpy as np
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.model.sensor_model import SensorModel
from occgrid_ism.sim.scene import default_scene_file, load_scene, Scene, scene_file, SceneError
from occgrid_ism.sim.simulator import nearest_targets, sample_reading
import pytest

MODEL = SensorModel(math.radians(15), 0.9, 0.02, 0.01, 10.0, 0.05, 0.05, 9.0)


def _scene(*targets):
    return Scene({'bounds': [-10, -10, 10, 10], 'targets': list(targets)})


def test_ray_casting_matches_analytic_distances():
    scene = _scene({'type': 'segment', 'points': [[-5, 3], [5, 3]]},
                   {'type': 'circle', 'center': [6, 0], 'radius': 1.0},
                   {'type': 'box', 'center': [0, -4], 'size': [2, 2], 'yaw': 0.0},
                   {'type': 'polygon', 'points': [[-6, -1], [-5, 1], [-7, 1]]})
    angles = np.array([math.pi / 2, math.pi / 2 + 0.3, 0.0, -math.pi / 2, math.pi])
    d = scene.ray_distances((0.0, 0.0), angles)
    assert d[0] == pytest.approx(3.0)
    assert d[1] == pytest.approx(3.0 / math.cos(0.3))
    assert d[2] == pytest.approx(5.0)                   # circle's near side
    assert d[3] == pytest.approx(3.0)                   # box's top edge at y = -3
    assert d[4] == pytest.approx(5.5)                   # polygon edge (-6,-1)-(-5,1) at y = 0
    assert math.isinf(scene.ray_distances((0.0, 0.0), [math.radians(200)])[0])


def test_target_filling_the_fov_gives_pd_max():
    wall = _scene({'type': 'segment', 'points': [[-5, 4], [5, 4]]})
    # The wall is flat, so only its part within one ring width of r* counts; a wide ring takes
    # the whole FOV.
    r_star, pd = nearest_targets(wall, MODEL, (0.0, 0.0, math.pi / 2), ring_width=1.0)
    assert r_star == pytest.approx(4.0)
    assert pd == pytest.approx(MODEL.pd_max, abs=1e-9)
    arc = _scene({'type': 'circle', 'center': [0, 0], 'radius': 3.0})
    r_star, pd = nearest_targets(arc, MODEL, (0.0, 0.0, 1.0), ring_width=0.001)
    assert r_star == pytest.approx(3.0) and pd == pytest.approx(MODEL.pd_max, abs=1e-9)


def test_detection_rate_and_ranges_follow_the_sm():
    scene = _scene({'type': 'box', 'center': [0.2, 5.0], 'size': [0.6, 0.1]})
    pose = (0.0, 0.0, math.pi / 2)
    r_star, pd = nearest_targets(scene, MODEL, pose, 0.02)
    assert 0.1 < pd < 0.9
    rng = np.random.default_rng(7)
    n = 4000
    samples = [sample_reading(scene, MODEL, pose, rng, 0.02) for _ in range(n)]
    detected = np.array([s[1] for s in samples])
    assert abs(detected.sum() - n * pd) < 3 * math.sqrt(n * pd * (1 - pd))
    z = np.array([s[0] for s in samples])[detected]
    sigma = float(MODEL.sigma(r_star))
    assert abs(z.mean() - r_star) < 4 * sigma / math.sqrt(z.size)
    assert z.std() == pytest.approx(sigma, rel=0.1)
    misses = np.array([s[0] for s in samples])[~detected]
    assert abs(misses.mean() - MODEL.z_max) < 0.01


def test_same_seed_same_readings_and_inf_misses():
    scene = _scene({'type': 'box', 'center': [0.2, 5.0], 'size': [0.6, 0.1]})
    pose = (0.0, 0.0, math.pi / 2)
    a = [sample_reading(scene, MODEL, pose, np.random.default_rng(3), 0.02, True)
         for _ in range(3)]
    b = [sample_reading(scene, MODEL, pose, np.random.default_rng(3), 0.02, True)
         for _ in range(3)]
    assert a == b
    empty = _scene({'type': 'segment', 'points': [[-5, -4], [5, -4]]})
    assert sample_reading(empty, MODEL, pose, 0, 0.02, True)[0] == math.inf


def test_ground_truth_raster():
    scene = _scene({'type': 'box', 'center': [0.0, 0.0], 'size': [1.0, 0.5]})
    truth = scene.occupancy(GridSpec(0.1, 40, 40, -2.0, -2.0))
    assert 40 <= truth.sum() <= 80                       # 10 x 5 cells, plus the outline


@pytest.mark.parametrize('text, needle', [
    ('bounds: [0, 0, 1]\ntargets: []', 'bounds'),
    ('bounds: [0, 0, 1, 1]\ntargets: [{type: star}]', r'targets\[0\].type'),
    ('bounds: [0, 0, 1, 1]\ntargets: [{type: circle, center: [0, 0], radius: -1}]',
     'radius'),
    ('bounds: [0, 0, 1, 1]\ntargets: [{type: polygon, points: [[0, 0], [1, 1]]}]', 'points'),
    ('bounds: [0, 0, 1, 1]\ntargets: [{type: box, center: [0, 0], size: [1, 0]}]', 'size'),
    ('{[', 'YAML'),
])
def test_bad_scene_files_name_the_file_and_field(tmp_path, text, needle):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(SceneError, match=needle) as info:
        load_scene(path)
    assert 'bad.yaml' in str(info.value)


def _random_scene(rng):
    targets = []
    for _ in range(12):
        kind = rng.choice(['box', 'circle', 'segment'])
        centre = rng.uniform(-6, 6, 2).tolist()
        if kind == 'box':
            targets.append({'type': 'box', 'center': centre, 'size': rng.uniform(0.1, 2, 2)
                            .tolist(), 'yaw': float(rng.uniform(-3, 3))})
        elif kind == 'circle':
            targets.append({'type': 'circle', 'center': centre,
                            'radius': float(rng.uniform(0.05, 1))})
        else:
            targets.append({'type': 'segment', 'points': [centre, rng.uniform(-6, 6, 2)
                                                          .tolist()]})
    return _scene(*targets)


def test_the_near_part_of_a_scene_casts_the_same_rays_within_its_radius():
    rng = np.random.default_rng(4)
    for _ in range(60):
        scene = _random_scene(rng)
        point = rng.uniform(-6, 6, 2)
        radius = float(rng.uniform(0.5, 8))
        yaw = float(rng.uniform(-math.pi, math.pi))
        fov = float(rng.choice([0.05, 0.4, 1.5, 3.0]))
        for part, angles in (
                (scene.near(point, radius), np.linspace(-math.pi, math.pi, 720)),
                (scene.near(point, radius, yaw, fov), yaw + np.linspace(-fov / 2, fov / 2, 301))):
            assert len(part.segments) + len(part.circles) <= \
                len(scene.segments) + len(scene.circles)
            full = scene.ray_distances(point, angles)
            near = part.ray_distances(point, angles)
            within = full <= radius
            assert np.array_equal(near[within], full[within])
            assert np.all(near[~within] > radius)
        model = SensorModel(fov, 0.9, 0.02, 0.01, radius, 0.05, 0.05, radius)
        pose = (point[0], point[1], yaw)
        assert nearest_targets(scene.near(point, radius, yaw, fov), model, pose, 0.02) == \
            nearest_targets(scene, model, pose, 0.02)


def test_a_narrow_view_keeps_fewer_targets():
    scene = _scene(*({'type': 'circle', 'center': [4 * math.cos(a), 4 * math.sin(a)],
                      'radius': 0.2} for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)))
    assert len(scene.near((0, 0), 10).circles) == 16
    assert len(scene.near((0, 0), 3).circles) == 0
    assert len(scene.near((0, 0), 10, 0.0, 0.1).circles) == 1


def test_packaged_scene_files_are_found_and_load():
    assert os.path.basename(default_scene_file()) == 'paper_two_targets.yaml'
    assert load_scene(default_scene_file()).robot is None
    for name in ('apartment.yaml', 'corridor_loop.yaml'):
        assert load_scene(scene_file(name)).robot is not None
