"""
Occupancy grids from wide field-of-view nearest-target range sensors.

Layers, from the bottom up (each imports only the ones below it; ``test/test_layers.py`` checks):

- ``kernels``: the optional compiled kernels, a switch that imports nothing of the package;
- ``model`` (the sensor model of eq 7-16, presets, readings, the prior) and ``geometry``
  (planar poses, the transform buffer);
- ``ism`` (footprints, footprint discs, the exact and sectoral ISMs) and ``grid`` (cells, dense
  and tiled log-odds storage, nav2 map files);
- ``mapping``: one reading in, the grid updated;
- ``sim`` (scenes, sampled readings, a robot), ``datasets`` (real laser logs as sensor rings)
  and ``evaluation`` (metrics, the nav2 baseline, pictures).

These form the core, which imports only numpy, scipy and PyYAML (numba optionally). Above it,
``ros`` converts messages and holds the policies of the per-reading path; ``nodes`` holds the
executables and ``tools`` the command-line tools (offline mapping from a bag, recording,
evaluation).

Reference: R. Dia, S. Lesecq, J. Mottin, D. Puschini, "General Inverse Sensor Model for
Probabilistic Occupancy Grid Maps using Multi-Target Sensors", MTNS 2018.
"""
