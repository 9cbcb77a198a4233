"""Shared, ROS-free helpers: the validated parameter sets (ROS 2 params-file YAML), units, progress bar."""
