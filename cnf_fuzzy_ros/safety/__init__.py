"""ROS-free safety of the controller: input checks, watchdog, reference buffer, state."""
