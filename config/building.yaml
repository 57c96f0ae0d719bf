# ism_mapper for a whole building: a 200 m x 200 m map at 5 cm (16 M cells) whose memory
# follows what the robot explored, not the map's size.
#
#   scripts/run.sh ism_mapper --ros-args --params-file config/building.yaml
#   (scripts/run.sh: either path; ros2 run occgrid_ism ism_mapper ... on a ROS 2 Jazzy install)
#
# storage: tiled keeps the log-odds in 64 x 64 cell tiles allocated the first time a reading
# touches them (5 bytes a cell of a touched tile); the published OccupancyGrid is still the
# whole map, kept as int8 (16 MB here) and converted only where tiles changed since the last
# publication, which happens only when something changed. Set grow: true to start from a
# small map that grows by whole tiles as the robot reaches beyond it (republished with its
# new origin and size), up to grow_max_side cells a side. Sensors as in config/robot.yaml.
# /**/ism_mapper applies in any namespace (-r __ns:=/robot1); "ism_mapper:" is /ism_mapper only.
/**/ism_mapper:
  ros__parameters:
    frame_id: map
    resolution: 0.05
    width: 4000               # cells: 200 m
    height: 4000
    origin: [-100.0, -100.0]
    storage: tiled
    tile_size: 64             # cells a side (a power of two): 3.2 m at 5 cm
    grow: false               # true: grow by whole tiles beyond width x height
    grow_max_side: 20000      # the most cells a side a growing map reaches (1 km at 5 cm)
    ism: sectoral
    sectors: 3
    position_quantum: 0.5
    publish_rate: 1.0
    queue_depth: 100
    transform_tolerance: 0.3
    max_tilt: 0.35
    map_path: out/building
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
