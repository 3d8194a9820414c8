"""The ROS 2 nodes and their transport: QoS, executors, parameters, robot_description."""
