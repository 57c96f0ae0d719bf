"""The ROS 2 executables of occgrid_ism: each wires the ROS layer to the core, nothing more."""
