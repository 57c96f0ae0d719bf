# The paper's section VI experiment (Dia et al., MTNS 2018): two targets in front of the sensor,
# at about 5 m and 8 m; 15 degree FOV, 16 acquisitions turning clockwise by 1 degree from the
# y axis, 2 cm cells. The sensor sits at (0, 0) facing +y, so its axis sweeps 90 -> 75 degrees
# and the FOV covers 97.5 -> 67.5 degrees.
#
# Layout, so that both targets are seen: t1 is nearer, so while it is in the FOV it is the
# nearest target and hides t2. It stands at bearing 93 degrees, 0.6 m (6.9 degrees) wide,
# inside the FOV for acquisitions 1-8 (axis 90-83). t2 stands at bearing 71 degrees, 0.8 m
# (5.7 degrees) wide, inside the FOV for acquisitions 10-16 (axis 81-75), when t1 has left it.
name: paper_two_targets
bounds: [-5.0, 0.0, 5.0, 10.0]
targets:
  - {type: box, center: [-0.2617, 4.9931], size: [0.60, 0.10], yaw: 0.0524}    # t1, r = 5 m
  - {type: box, center: [2.6045, 7.5642], size: [0.80, 0.10], yaw: -0.3316}    # t2, r = 8 m
