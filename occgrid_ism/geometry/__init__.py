"""Planar poses and the transform buffer (TF without tf2_ros)."""
