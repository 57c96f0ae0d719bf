# ism_mapper as a local obstacle map that follows the robot (a rolling window), for the robot
# demo (config/robot_simulator.yaml's ring of 12 sensors, poses from TF).
#
#   scripts/run.sh ism_mapper --ros-args --params-file config/rolling.yaml
#   (scripts/run.sh: either path; ros2 run occgrid_ism ism_mapper ... on a ROS 2 Jazzy install)
#
# The grid keeps width x height cells (12 m x 12 m at 5 cm) centred on robot_frame: when
# base_link is more than recentre_distance from the grid's centre, the grid shifts by whole
# cells so that its centre is on the robot again. The evidence on the cells that stay is kept
# exactly; cells entering start unknown; cells leaving are forgotten. Each published
# OccupancyGrid carries the window's origin at that moment. A shift costs one pass over the
# window's arrays (240 x 240 cells: well under one reading; BENCHMARKS.md). Readings reaching
# past the window's edge update the cells inside it only, as a fixed map's edge does.
# /**/ism_mapper applies in any namespace (-r __ns:=/robot1); "ism_mapper:" is /ism_mapper only.
/**/ism_mapper:
  ros__parameters:
    frame_id: map
    resolution: 0.05
    width: 240                # cells: 12 m
    height: 240
    origin: [-6.0, -6.0]      # the first window, and the lattice every later one is on
    rolling_window: true
    recentre_distance: 0.25   # metres from the centre before the window moves
    robot_frame: base_link    # followed in TF (robot_pose_topic when a sensor has a mount)
    storage: dense            # a rolling window is one dense array
    ism: sectoral
    sectors: 3
    position_quantum: 0.5
    publish_rate: 2.0
    queue_depth: 100
    transform_tolerance: 0.3
    max_tilt: 0.35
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
