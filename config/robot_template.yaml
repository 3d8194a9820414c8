# A starting point for the CNF adaptive-fuzzy controller on your own arm (README,
# "Your own robot").  Every per-joint parameter left out takes the any-arm default
# (one number = every joint; a list = one value per joint, in the order of `joints`).
#   ros2 run cnf_fuzzy_ros cnf_controller --ros-args --params-file robot_template.yaml
# Checked by test/unit/test_robot_template.py.
/**:
  ros__parameters:
    model:
      # the arm comes from a URDF: model.urdf (a file), the robot_description parameter,
      # or, with both empty, the /robot_description topic (robot_state_publisher)
      source: urdf
      urdf: ''
    # [] = every actuated joint of the URDF, in URDF order; list names to pick a subset
    # or to match the order of your JointGroupEffortController's joints
    joints: []
    simulation:
      # realtime: the watchdog sends zero effort when joint states or references stop
      mode: realtime
      control_rate: 1000.0
    control:
      controller: cnf_af2
      alpha: 3.0                  # poles of each joint's error at -alpha
      lyapunov_q: 50.0            # Q = 50 I
      # torque_limit: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]   # default: URDF <limit effort>
    fuzzy:
      structure: per_joint        # one fuzzy system per joint (errata E12)
      gamma: 20.0
    watchdog:
      timeout: 0.05
      safe_output: zero           # or gravity: hold G(q) at the last good q
    input:
      # best_effort for a driver that publishes /joint_states with sensor-data QoS
      joint_states_reliability: reliable
    adaptive:
      theta_file: ''              # e.g. /var/lib/cnf/theta.json to keep theta-hat
