"""The ROS layer: message conversions, QoS, parameters, pose sources and the per-reading path."""
