"""Bags, ROS-free: writing them, opening them, reading a run back, its completeness."""
