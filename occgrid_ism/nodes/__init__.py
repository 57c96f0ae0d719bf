"""ROS 2 nodes of occgrid_ism: thin wrappers that convert messages and call the core."""
