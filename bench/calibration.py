"""Calibration of a simulated robot ring with known SM: python3 bench/calibration.py [SECONDS] [RESOLUTION]."""
import math, time, sys, os
import numpy as np
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from occgrid_ism.sim.scene import load_scene
from occgrid_ism.sim.robot import Robot, PathFollower, ring_from_description, Reading
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.calibration import KnownMap, prepare, calibrate

scene = load_scene(os.path.join(ROOT, 'config', 'scenes', 'apartment.yaml'))
TRUE = dict(fov=math.radians(20), pd_max=0.8, sigma0=0.03, sigma_slope=0.01)
FA = 0.05
ring = ring_from_description([
    dict(name='s0', preset='vl53l0x', mount=[0.15, 0, 0], rate=15.0, **TRUE),
    dict(name='s1', preset='vl53l0x', mount=[-0.15, 0, math.pi], rate=15.0, phase=0.03, **TRUE),
    dict(name='s2', preset='vl53l0x', mount=[0, 0.15, math.pi/2], rate=15.0, phase=0.05, **TRUE),
    dict(name='s3', preset='vl53l0x', mount=[0, -0.15, -math.pi/2], rate=15.0, phase=0.01, **TRUE),
])
dur = float(sys.argv[1]) if len(sys.argv) > 1 else 60
res = float(sys.argv[2]) if len(sys.argv) > 2 else 0.02
t0 = time.perf_counter()
robot = Robot(scene, PathFollower.from_path(scene.robot, 1), ring, np.random.default_rng(3), 50.0, 0.02, True, None, 512)
rng = np.random.default_rng(7)
models = {s.name: s.model for s in ring}
readings = []
for ev in robot.events():
    if isinstance(ev, Reading):
        if ev.stamp > dur: break
        m = models[ev.sensor]
        z = ev.z
        if rng.random() < FA:
            z = rng.uniform(m.r_min, m.r_max)
        readings.append((m, ev.pose, z))
print('readings', len(readings), 'misses', sum(math.isinf(r[2]) for r in readings), 'sim s', time.perf_counter() - t0)
b = scene.bounds
spec = GridSpec(res, int(math.ceil((b[2]-b[0])/res)), int(math.ceil((b[3]-b[1])/res)), b[0], b[1])
known = KnownMap(spec, scene.occupancy(spec))
start_model = ring_from_description([dict(name='a', preset='vl53l0x')])[0].model
readings = [(start_model, p, z) for _, p, z in readings]
t0 = time.perf_counter()
data = prepare(readings, known, 'ring', max_readings=3000)
print('prepare', time.perf_counter() - t0, 'entries', data.reading.size)
cal = calibrate(data)
print('fit s', cal.seconds, 'evals', cal.evaluations)
for k, v in cal.values.items():
    print(f'{k:12s} {v:.5g} +- {cal.stderr[k]:.3g}   start {cal.start[k]:.4g}')
print('deg fov', math.degrees(cal.values['fov']), 'sigma_star deg', math.degrees(cal.values['sigma_star']))
