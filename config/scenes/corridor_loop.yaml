# A corridor loop, 16 m x 10 m, for the mobile-robot demo (robot_simulator).
#
# A 2 m wide corridor runs around a solid central block (x 2-14, y 2-8) inside outer walls
# 0.1 m thick. Cabinets stand against the outer wall and two posts at the outer wall, all
# off the corridor's middle, which stays free: the robot drives it once round, 1 m from both
# walls, 44 m, about 77 s at 0.6 m/s turning at 1.5 rad/s.
name: corridor_loop
bounds: [-0.5, -0.5, 16.5, 10.5]
targets:
  # Outer walls.
  - {type: box, center: [8.0, 0.0], size: [16.1, 0.1]}
  - {type: box, center: [8.0, 10.0], size: [16.1, 0.1]}
  - {type: box, center: [0.0, 5.0], size: [0.1, 10.1]}
  - {type: box, center: [16.0, 5.0], size: [0.1, 10.1]}
  # The central block.
  - {type: box, center: [8.0, 5.0], size: [12.0, 6.0]}
  # Cabinets against the outer wall, posts at the outer wall.
  - {type: box, center: [6.0, 0.3], size: [1.5, 0.5]}
  - {type: box, center: [10.0, 9.7], size: [1.5, 0.5]}
  - {type: box, center: [15.7, 7.0], size: [0.5, 1.0]}
  - {type: circle, center: [0.3, 5.0], radius: 0.15}
  - {type: circle, center: [15.7, 3.0], radius: 0.15}
robot:
  waypoints: [[1.0, 1.0], [15.0, 1.0], [15.0, 9.0], [1.0, 9.0]]
  speed: 0.6
  turn_rate: 1.5
  loop: true
