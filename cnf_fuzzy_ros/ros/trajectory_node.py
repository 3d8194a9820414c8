r"""
trajectory_generator: stream the reference q_d(t) as single-point JointTrajectory messages.

On /joint_reference, one point per message (positions, velocities, accelerations,
time_from_start = 0) with header.stamp = the time t_j = j / reference.publish_rate the
point is for, as MoveIt Servo streams to a trajectory controller.  The grid points are
published one period ahead of the clock, so in lockstep the controller already holds
the point for the next state before it arrives.  With use_sim_time every /clock message
publishes the points up to one period past it (a reliable subscription of its own: a
sim-time timer of the events executor was seen to skip a clock step now and then, which
stalls a lockstep run); on wall time a timer at the publish rate does.  When a new
subscriber appears (a controller that starts late or restarts), and at the first /clock,
the current points are sent again.  reference.mode selects the sine (default,
q_d = sin t) or the step task.

The joints are the arm's (model.source paper: joint1, joint2; urdf: the URDF's actuated
joints, or the configured subset), one amplitude, frequency, phase and offset each; on a
URDF arm the configuration keeps the defaults inside the joint limits and refuses given
values outside them.  Like plant_sim, the node takes the URDF from model.urdf, the
robot_description parameter or the /robot_description topic (it waits for it).

    python -m cnf_fuzzy_ros.ros.trajectory_node --ros-args --params-file config/paper.yaml \\
        -p use_sim_time:=true
"""

import sys

from cnf_fuzzy_ros.core.reference import Reference
from cnf_fuzzy_ros.core.schema import TRAJECTORY
from cnf_fuzzy_ros.core.topic_contract import CLOCK, JOINT_REFERENCE, stamp_ns
from cnf_fuzzy_ros.ros.parameters import SchemaParameters
from cnf_fuzzy_ros.ros.robot_description import node_with_model
from cnf_fuzzy_ros.ros.transport import PUBLISHER_QOS, QUIET, run_node, time_msg
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

#: Grid points published ahead of the clock.
LOOKAHEAD = 1
SUBSCRIBER_POLL_PERIOD = 0.05   # [s] wall time
#: Every clock step counts (the plant publishes one per period).
CLOCK_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class TrajectoryNode(Node):
    """Publishes reference.Reference samples on the grid t_j = j / publish_rate."""

    def __init__(self, **node_options):
        super().__init__(TRAJECTORY, **node_options)
        self.parameters = SchemaParameters(self, TRAJECTORY, self._rebuild)
        cfg = self.parameters.declare()
        self.reference = Reference.from_config(cfg)
        self.joints = list(cfg['joints'])
        self.period = 1.0 / cfg['reference.publish_rate']
        self.period_ns = int(round(1e9 * self.period))
        self.next_index = 0       # grid index of the next point to publish
        self.subscribers = 0
        self.publisher = self.create_publisher(
            JointTrajectory, JOINT_REFERENCE.lstrip('/'), PUBLISHER_QOS, event_callbacks=QUIET)
        self.clock_ns = None      # the newest /clock (sim time) or None (wall time)
        if self.get_parameter('use_sim_time').value:
            self.timer = None
            self.clock_subscription = self.create_subscription(
                ClockMsg, CLOCK, self.on_clock, CLOCK_QOS)
        else:
            self.timer = self.create_timer(self.period, self.on_timer)
        self.subscriber_timer = self.create_timer(
            SUBSCRIBER_POLL_PERIOD, self.on_subscriber_poll,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.msg = JointTrajectory(joint_names=self.joints, points=[JointTrajectoryPoint()])
        self.get_logger().info(f'{self.reference.mode} reference for {self.joints} at '
                               f'{1.0 / self.period:g} Hz (arm {cfg.arm.source})')

    def _rebuild(self, cfg):
        """Apply accepted runtime parameters: a new Reference from the next point on."""
        if list(cfg.joints) != self.joints and not cfg.arm.is_paper:
            raise ValueError(f'the arm would have the joints {list(cfg.joints)}; while the '
                             f'node runs they stay {self.joints}')
        if cfg.n_joints != len(self.joints):
            raise ValueError(f'{cfg.n_joints} joints instead of {len(self.joints)}: the '
                             'number of joints cannot change while the node runs')
        self.reference = Reference.from_config(cfg)
        self.joints = list(cfg['joints'])
        self.msg.joint_names = self.joints

    def now_index(self):
        """Grid index of the newest point at or before the node's clock."""
        now_ns = self.clock_ns if self.clock_ns is not None else \
            self.get_clock().now().nanoseconds
        return now_ns // self.period_ns

    def on_clock(self, msg):
        """Sim time: a clock step; publish what is due."""
        first = self.clock_ns is None
        self.clock_ns = stamp_ns(msg.clock.sec, msg.clock.nanosec)
        if first:
            # The start of simulated time: the current points again, though a new
            # subscriber got them already (a controller still waiting for its URDF then
            # dropped them; the controller keeps the last copy of a point).
            self.next_index = min(self.next_index, self.now_index())
        self.on_timer()

    def on_timer(self):
        """Publish the grid points up to LOOKAHEAD periods past the clock."""
        current = self.now_index()
        if current < self.next_index - LOOKAHEAD - 1:
            self.next_index = current   # the clock went back (a restarted simulation)
        for index in range(max(self.next_index, current), current + LOOKAHEAD + 1):
            self.publish_point(index)
        self.next_index = max(self.next_index, current + LOOKAHEAD + 1)

    def on_subscriber_poll(self):
        """Send the current points again to a subscriber that just appeared."""
        count = self.publisher.get_subscription_count()
        if count > self.subscribers:
            current = self.now_index()
            for index in range(current, current + LOOKAHEAD + 1):
                self.publish_point(index)
            self.next_index = max(self.next_index, current + LOOKAHEAD + 1)
        self.subscribers = count

    def publish_point(self, index):
        """Publish the reference at t_j = index * period, stamped t_j."""
        q, qdot, qddot = self.reference.sample(index * self.period)
        msg = self.msg
        msg.header.stamp = time_msg(index * self.period_ns)
        point = msg.points[0]
        point.positions = q
        point.velocities = qdot
        point.accelerations = qddot
        self.publisher.publish(msg)


def main(args=None):
    return run_node(lambda: node_with_model(TrajectoryNode, TRAJECTORY), TRAJECTORY, args)


if __name__ == '__main__':
    sys.exit(main())
