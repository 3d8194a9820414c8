"""
A load publisher: every default topic of a run at a fixed rate, for the recorder's bench.

The messages look like the nodes' (two joints, the controller internals with their
label), so that ``bag_recorder`` records what it records in a run; the benchmarks
(benchmarks/bag_bench.py) compare what it recorded with what was published.
"""

import time

from cnf_fuzzy_ros.wire import topic_contract


def publish_load(duration, rate, wait_for_subscribers=1, timeout=30.0, payload=0):
    """
    Publish every default topic at ``rate`` Hz for ``duration`` s; return the counts.

    The messages look like the nodes' (two joints, 25 internals entries with their
    label; ``payload`` > 0 doubles of internals instead, for larger messages).
    Publishing starts once every topic has ``wait_for_subscribers``
    subscriptions and ends after every reliable publisher's messages are acknowledged.
    """
    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node('bag_load_publisher')
    kinds = {topic_contract.JOINT_STATES: JointState,
             topic_contract.JOINT_REFERENCE: JointTrajectory,
             topic_contract.EFFORT_COMMANDS: Float64MultiArray,
             topic_contract.CONTROLLER_INTERNALS: Float64MultiArray,
             topic_contract.PLANT_UNCERTAINTY: JointState,
             topic_contract.CLOCK: Clock}
    # as deep as the nodes' publishers: a recorder that lags for a moment still gets all
    publishers = {topic: node.create_publisher(kind, topic, 10000)
                  for topic, kind in kinds.items()}
    deadline = time.monotonic() + timeout
    while any(p.get_subscription_count() < wait_for_subscribers for p in publishers.values()):
        if time.monotonic() > deadline:
            raise RuntimeError('no recorder subscribed within the timeout')
        time.sleep(0.05)
    time.sleep(0.5)  # discovery reports subscriptions slightly before they match
    state = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                       effort=[0.0, 0.0])
    uncertainty = JointState(name=['joint1', 'joint2'], effort=[0.0, 0.0])
    reference = JointTrajectory(joint_names=['joint1', 'joint2'], points=[JointTrajectoryPoint(
        positions=[0.0, 0.0], velocities=[0.0, 0.0], accelerations=[0.0, 0.0])])
    command = Float64MultiArray(data=[0.0, 0.0])
    size = payload if payload > 0 else len(topic_contract.INTERNALS_FIELDS)
    internals = Float64MultiArray(data=[0.0] * size)
    internals.layout.dim = [MultiArrayDimension(
        label=topic_contract.INTERNALS_LABEL, size=size, stride=size)]
    clock = Clock()
    ticks = int(round(duration * rate))
    period = 1.0 / rate
    counts = dict.fromkeys(publishers, 0)
    late = 0
    start = time.perf_counter()
    for k in range(ticks):
        wake = start + k * period
        pause = wake - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        else:
            late += pause < -period
        ns = k * int(round(1e9 / rate))
        sec, nanosec = topic_contract.split_ns(ns)
        for message in (state, uncertainty, reference):
            message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        state.position = [float(k), -float(k)]
        internals.data[0], internals.data[1] = float(sec), float(nanosec)
        for topic, message in ((topic_contract.CLOCK, clock),
                               (topic_contract.JOINT_STATES, state),
                               (topic_contract.PLANT_UNCERTAINTY, uncertainty),
                               (topic_contract.JOINT_REFERENCE, reference),
                               (topic_contract.CONTROLLER_INTERNALS, internals),
                               (topic_contract.EFFORT_COMMANDS, command)):
            publishers[topic].publish(message)
            counts[topic] += 1
    wall = time.perf_counter() - start
    acked = all(p.wait_for_all_acked(Duration(seconds=10)) for p in publishers.values())
    node.destroy_node()
    rclpy.try_shutdown()
    return {'published': counts, 'ticks': ticks, 'rate_hz': rate,
            'publish_wall_s': round(wall, 3), 'late_ticks': late, 'all_acked': acked}
