# robot_simulator: a mobile base with a ring of 12 range sensors, for the robot demo.
# scripts/run.sh robot_simulator --ros-args --params-file config/robot_simulator.yaml
# (scripts/run.sh: either path; ros2 run occgrid_ism robot_simulator ... on a ROS 2 Jazzy install)
#
# The ring: 12 sensors 0.15 m from the base's centre, facing out every 30 degrees, alternately
# a TeraRanger One (3 deg, 0.2-14 m: crosses a room and sees through doorways) and a VL53L0X
# (25 deg, 0.03-2 m: the near field, both walls of a 2 m corridor). Each fires at its own rate
# from its own phase, so the ring is never in lockstep: TeraRangers at 20 Hz, VL53L0Xs at 15 Hz,
# each kind evenly staggered over its period. 210 readings per simulated second.
#
# Several robots in one scene: one node per robot, each in its own namespace with its own
# frame_prefix and path, e.g.
#   scripts/run.sh robot_simulator --ros-args -r __ns:=/robot1 -p frame_prefix:=robot1/ \
#     --params-file config/robot_simulator.yaml
# Range, odom and scene_map are relative names (namespaced); /tf and /tf_static are absolute.
/**/robot_simulator:
  ros__parameters:
    scene_file: ''            # empty = config/scenes/apartment.yaml (its robot: section)
    frame_prefix: ''          # e.g. robot1/: frames robot1/odom, robot1/base_link, robot1/tr_000
    map_frame: map            # shared by every robot, never prefixed
    odom_frame: odom
    base_frame: base_link
    laps: 1                   # laps of a looping path; 0 = for ever
    reverse: false
    time_scale: 4.0           # simulated seconds per wall second: the apartment in ~15 s
    tf_rate: 50.0             # map -> odom -> base_link and odom, per simulated second
    odom_scale_error: 0.0     # no drift: map -> odom stays the identity
    odom_yaw_drift: 0.0
    seed: 1
    miss_as_inf: true         # REP 117: +Inf for a missed detection
    ring_width: 0.05          # "same distance" of the nearest targets: the mapper's 5 cm
                              # cells of config/robot.yaml (scan_simulator uses its 2 cm)
    rays: 512                 # bins cast per reading: half the time of scan_simulator's
                              # 2048, detections within 0.1 % of its on both robot scenes
    map_resolution: 0.05      # scene_map, the ground truth, on the mapper's cells
    wait_for_subscribers: true
    exit_after_path: false
    sensors:
      names: [tr_000, tof_030, tr_060, tof_090, tr_120, tof_150,
              tr_180, tof_210, tr_240, tof_270, tr_300, tof_330]
      tr_000: {preset: teraranger_one, mount: [0.1500, 0.0000, 0.0000], rate: 20.0, phase: 0.0000}
      tof_030: {preset: vl53l0x, mount: [0.1299, 0.0750, 0.5236], rate: 15.0, phase: 0.0000}
      tr_060: {preset: teraranger_one, mount: [0.0750, 0.1299, 1.0472], rate: 20.0, phase: 0.0083}
      tof_090: {preset: vl53l0x, mount: [0.0000, 0.1500, 1.5708], rate: 15.0, phase: 0.0111}
      tr_120: {preset: teraranger_one, mount: [-0.0750, 0.1299, 2.0944], rate: 20.0, phase: 0.0167}
      tof_150: {preset: vl53l0x, mount: [-0.1299, 0.0750, 2.6180], rate: 15.0, phase: 0.0222}
      tr_180: {preset: teraranger_one, mount: [-0.1500, 0.0000, -3.1416], rate: 20.0, phase: 0.0250}
      tof_210: {preset: vl53l0x, mount: [-0.1299, -0.0750, -2.6180], rate: 15.0, phase: 0.0333}
      tr_240: {preset: teraranger_one, mount: [-0.0750, -0.1299, -2.0944], rate: 20.0, phase: 0.0333}
      tof_270: {preset: vl53l0x, mount: [0.0000, -0.1500, -1.5708], rate: 15.0, phase: 0.0444}
      tr_300: {preset: teraranger_one, mount: [0.0750, -0.1299, -1.0472], rate: 20.0, phase: 0.0417}
      tof_330: {preset: vl53l0x, mount: [0.1299, -0.0750, -0.5236], rate: 15.0, phase: 0.0556}
