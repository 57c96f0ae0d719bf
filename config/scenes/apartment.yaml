# An apartment-like room set, 12 m x 8 m, for the mobile-robot demo (robot_simulator).
#
# Three rooms: a living room (x 0-5), a kitchen (x 5-12, y 0-4) and a bedroom (x 5-12, y 4-8).
# Walls are 0.1 m thick; doorways are 1 m wide: two in the wall at x = 5 (living room to
# kitchen at y 1.5-2.5, to bedroom at y 5.5-6.5) and one in the wall at y = 4 (kitchen to
# bedroom at x 9.5-10.5). Furniture are boxes, posts and round tables circles.
#
# The robot's path is one loop through the three rooms and every doorway, at least 0.45 m from
# any target (a robot of 0.2 m radius keeps 0.25 m of clearance): 26 m, about 61 s at 0.5 m/s
# turning at 1.5 rad/s.
name: apartment
bounds: [-0.5, -0.5, 12.5, 8.5]
targets:
  # Outer walls.
  - {type: box, center: [6.0, 0.0], size: [12.1, 0.1]}
  - {type: box, center: [6.0, 8.0], size: [12.1, 0.1]}
  - {type: box, center: [0.0, 4.0], size: [0.1, 8.1]}
  - {type: box, center: [12.0, 4.0], size: [0.1, 8.1]}
  # Interior wall at x = 5, doorways at y 1.5-2.5 and 5.5-6.5.
  - {type: box, center: [5.0, 0.75], size: [0.1, 1.5]}
  - {type: box, center: [5.0, 4.0], size: [0.1, 3.0]}
  - {type: box, center: [5.0, 7.25], size: [0.1, 1.5]}
  # Interior wall at y = 4 (x 5-12), doorway at x 9.5-10.5.
  - {type: box, center: [7.25, 4.0], size: [4.5, 0.1]}
  - {type: box, center: [11.25, 4.0], size: [1.5, 0.1]}
  # Living room: sofa, coffee table, bookshelf, round dining table, a column, a plant pot.
  - {type: box, center: [0.6, 6.0], size: [0.8, 2.0]}
  - {type: box, center: [2.2, 6.0], size: [0.6, 1.0]}
  - {type: box, center: [2.5, 7.75], size: [2.0, 0.4]}
  - {type: circle, center: [2.5, 2.5], radius: 0.5}
  - {type: circle, center: [4.0, 4.0], radius: 0.1}
  - {type: circle, center: [0.5, 0.6], radius: 0.15}
  # Kitchen: counter along the south wall, island, fridge, a post.
  - {type: box, center: [8.5, 0.35], size: [3.0, 0.6]}
  - {type: box, center: [8.5, 2.2], size: [1.6, 0.8]}
  - {type: box, center: [11.6, 0.5], size: [0.7, 0.8]}
  - {type: circle, center: [6.5, 3.3], radius: 0.1}
  # Bedroom: bed, wardrobe, desk, a stool.
  - {type: box, center: [10.0, 6.8], size: [1.6, 2.0]}
  - {type: box, center: [6.0, 7.6], size: [1.5, 0.6]}
  - {type: box, center: [11.6, 5.0], size: [0.7, 1.2]}
  - {type: circle, center: [7.5, 5.5], radius: 0.2}
robot:
  # Living room, through the lower door into the kitchen, along it, through the kitchen door
  # into the bedroom, back through the upper door to the start.
  waypoints: [[1.8, 4.2], [1.2, 2.6], [2.2, 1.0], [4.2, 2.0], [6.2, 2.0], [7.0, 1.2],
              [10.5, 1.2], [10.0, 3.0], [10.0, 5.0], [8.5, 5.0], [8.0, 6.5], [6.0, 6.0],
              [3.8, 6.0]]
  speed: 0.5
  turn_rate: 1.5
  loop: true
