# ism_mapper for the built-in demo: the paper's section VI experiment (scan_simulator.yaml).
# scripts/run.sh ism_mapper --ros-args --params-file config/mapper.yaml
# (scripts/run.sh: either path; ros2 run occgrid_ism ism_mapper ... on a ROS 2 Jazzy install)
# /**/ism_mapper applies in any namespace (-r __ns:=/robot1); "ism_mapper:" is /ism_mapper only.
/**/ism_mapper:
  ros__parameters:
    frame_id: map
    resolution: 0.02          # metres, the paper's 2 cm cells
    width: 500                # 10 m wide, x in [-5, 5]
    height: 500               # 10 m deep, y in [0, 10]
    origin: [-5.0, 0.0]
    ism: sectoral
    sectors: 3                # the paper's B = 3
    prior: 0.001              # 2.5 obstacles per m^2 at 2 cm cells (0 = from prior_density)
    fuse_misses: true         # the paper's sweep fuses +Inf (missed detections) as free space
    clamp_min: 0.12
    clamp_max: 0.97
    ring_width: 0.0           # 0 = resolution
    position_quantum: 0.5     # footprints for the sensor position snapped to half cells
    publish_rate: 2.0
    queue_depth: 100          # readings held per topic while the mapper is busy
    executor: single_threaded # or events: rclpy's EventsExecutor, experimental in Jazzy
    map_path: out/map
    sensors:
      names: [scanner]
      scanner:
        topic: range
        preset: paper
        pose_topic: sensor_pose
