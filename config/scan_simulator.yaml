# scan_simulator for the built-in demo: the paper's section VI sweep.
/**/scan_simulator:
  ros__parameters:
    scene_file: ''            # empty = config/scenes/paper_two_targets.yaml
    frame_id: map
    preset: paper
    pose: [0.0, 0.0, 1.5707963267948966]   # at the origin, facing +y
    yaw_step_deg: -1.0        # clockwise
    steps: 16
    sweeps: 4                 # the paper's 16 acquisitions, repeated 4 times
    pattern: sweep
    rate: 10.0
    seed: 1
    miss_as_inf: false
    exit_after_sweep: false   # bringup.sh stops it once the map is saved
    ring_width: 0.02
