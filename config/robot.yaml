# ism_mapper on a robot: every sensor pose from TF, as on a real ROS 2 robot.
# Copy this file for your robot: list its sensors, give each its Range topic and preset, and
# make sure TF holds map -> odom -> base_link -> <sensor frame> (localisation, odometry,
# robot_state_publisher). Each reading is placed at the pose of its header.frame_id in
# frame_id (below) at its stamp; `frame: <id>` on a sensor overrides the message's frame id.
#
#   scripts/run.sh ism_mapper --ros-args --params-file config/robot.yaml
#   (scripts/run.sh: either path; ros2 run occgrid_ism ism_mapper ... on a ROS 2 Jazzy install)
#
# It matches config/robot_simulator.yaml (a ring of 12 sensors on the apartment scene):
# frames tr_000 ... tof_330 under base_link, topics <sensor>/range.
# /**/ism_mapper applies in any namespace (-r __ns:=/robot1); "ism_mapper:" is /ism_mapper only.
/**/ism_mapper:
  ros__parameters:
    frame_id: map
    resolution: 0.05          # metres: 5 cm cells, 13 m x 9 m below
    width: 260
    height: 180
    origin: [-0.5, -0.5]
    prior: 0.0                # from prior_density (2.5 obstacles per m^2): 0.0062 at 5 cm
    fuse_misses: false        # +Inf clears nothing: a moving ring misses oblique walls often
    fusion: log_odds          # em: EM over a window of readings, explaining away (README)
    ism: sectoral
    sectors: 3
    clamp_min: 0.12
    clamp_max: 0.97
    position_quantum: 0.5
    publish_rate: 2.0
    queue_depth: 100
    transform_tolerance: 0.3  # seconds a reading waits for its transform (nav2's name)
    max_tilt: 0.35            # radians; a more tilted sensor frame is warned about once
    map_path: out/map
    sensors:
      names: [tr_000, tof_030, tr_060, tof_090, tr_120, tof_150,
              tr_180, tof_210, tr_240, tof_270, tr_300, tof_330]
      tr_000: {topic: tr_000/range, preset: teraranger_one}
      tof_030: {topic: tof_030/range, preset: vl53l0x}
      tr_060: {topic: tr_060/range, preset: teraranger_one}
      tof_090: {topic: tof_090/range, preset: vl53l0x}
      tr_120: {topic: tr_120/range, preset: teraranger_one}
      tof_150: {topic: tof_150/range, preset: vl53l0x}
      tr_180: {topic: tr_180/range, preset: teraranger_one}
      tof_210: {topic: tof_210/range, preset: vl53l0x}
      tr_240: {topic: tr_240/range, preset: teraranger_one}
      tof_270: {topic: tof_270/range, preset: vl53l0x}
      tr_300: {topic: tr_300/range, preset: teraranger_one}
      tof_330: {topic: tof_330/range, preset: vl53l0x}
