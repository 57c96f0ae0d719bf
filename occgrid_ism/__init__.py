"""
Occupancy grids from wide field-of-view nearest-target range sensors.

The numerical core (``sensor_model``, ``footprint``, ``ism``, ``grid``, ``mapping``,
``readings``, ``transforms``, ``prior``, ``scene``, ``simulator``, ``robot``, ``evaluation``,
``carmen``, ``laser_truth``, ``virtual_sensors``) imports only numpy, scipy and PyYAML; the ROS
nodes live in ``occgrid_ism.nodes`` and convert messages to and from it.

Reference: R. Dia, S. Lesecq, J. Mottin, D. Puschini, "General Inverse Sensor Model for
Probabilistic Occupancy Grid Maps using Multi-Target Sensors", MTNS 2018.
"""
