"""
cnf_controller: one step of a controllers.TrackingController per joint state.

Subscribes to /joint_states (joints picked by name) and /joint_reference (single-point
JointTrajectory streaming; a point applies from header.stamp + time_from_start until the
next one), publishes the torque on /effort_controller/commands (Float64MultiArray in the
configured joint order, the JointGroupEffortController contract) and the step's
internals on ~/internals (data = topic_contract.internals_row, labelled
topic_contract.INTERNALS_LABEL).

The state at t_k is paired with the reference point that applies at t_k.  In lockstep
the step waits until that point is known (a reference stamped at or after t_k arrived),
which makes the run deterministic; in realtime the controller uses the newest point
that applies.  dt is the stamp difference of consecutive states when it lies in
(0, 10 / control_rate], else 1 / control_rate.  Bad inputs are rejected and counted
(input_validation) with a throttled warning; a command is never NaN.

    python -m cnf_fuzzy_ros.controller_node --ros-args --params-file config/paper.yaml
"""

import bisect
import time

from cnf_fuzzy_ros.controllers import TrackingController
from cnf_fuzzy_ros.input_validation import JointStateInput, ReferenceInput, RejectedInput
from cnf_fuzzy_ros.input_validation import RejectionCounter
from cnf_fuzzy_ros.parameters import ConfigError, CONTROLLER
from cnf_fuzzy_ros.ros_parameters import refuse_start, SchemaParameters
from cnf_fuzzy_ros.topic_contract import EFFORT_COMMANDS, INTERNALS_FIELDS, INTERNALS_LABEL
from cnf_fuzzy_ros.topic_contract import internals_row, JOINT_REFERENCE, JOINT_STATES
from cnf_fuzzy_ros.topic_contract import stamp_ns
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory

#: ros2_control's QoS for states and commands: reliable, keep last 10, volatile.
STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Publishers: the same, with a deeper history, so that a reliable subscriber that
#: falls behind (a recorder, the bringup's monitor) still gets every sample (history
#: depth is not part of QoS matching).
PUBLISHER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: Publishers without rclpy's default QoS-event handlers (each is one more wait-set
#: entry per executor round; the subscriptions keep theirs, which warn about an
#: incompatible publisher).
QUIET = PublisherEventCallbacks(use_default_callbacks=False)
#: Reference points kept for pairing (a few periods of look-ahead are plenty).
MAX_REFERENCES = 256
#: [s] wall time.  A subscription sees a publisher before the publisher sees it, so the
#: plant may send the first state before a command from here could reach it.
MATCH_POLL_PERIOD = 0.005


class ControllerNode(Node):
    """Thin adapter: JointState + reference point -> TrackingController.step -> command."""

    def __init__(self, **node_options):
        super().__init__(CONTROLLER, **node_options)
        self.parameters = SchemaParameters(self, CONTROLLER, self._rebuild)
        cfg = self.parameters.declare()
        self.controller = TrackingController.from_config(cfg)
        self._set_joints(cfg['joints'])
        self.lockstep = cfg['simulation.mode'] == 'lockstep'
        self.nominal_dt = cfg.dt
        self.rejections = RejectionCounter()
        self.reference_stamps = []   # stamp [ns] of each known reference point, ascending
        self.references = []         # (q_d, qdot_d, qddot_d) of each
        self.pending_state = None    # (stamp_ns, (sec, nanosec), q, qdot) awaiting a step
        self.last_step_ns = None
        self.steps = 0
        self.command_matched = False   # the command publisher has reached a subscriber

        self.command_publisher = self.create_publisher(
            Float64MultiArray, EFFORT_COMMANDS.lstrip('/'), PUBLISHER_QOS, event_callbacks=QUIET)
        self.internals_publisher = self.create_publisher(
            Float64MultiArray, '~/internals', PUBLISHER_QOS, event_callbacks=QUIET)
        self.state_subscription = self.create_subscription(
            JointState, JOINT_STATES.lstrip('/'), self.on_joint_state, STATE_QOS)
        self.reference_subscription = self.create_subscription(
            JointTrajectory, JOINT_REFERENCE.lstrip('/'), self.on_reference, STATE_QOS)
        self.command_msg = Float64MultiArray()
        self.command_msg.layout.dim = [MultiArrayDimension(label='joints', size=2, stride=2)]
        self.match_timer = self.create_timer(
            MATCH_POLL_PERIOD, self.on_match_poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.internals_msg = Float64MultiArray()
        self.internals_msg.layout.dim = [MultiArrayDimension(
            label=INTERNALS_LABEL, size=len(INTERNALS_FIELDS), stride=len(INTERNALS_FIELDS))]
        self.get_logger().info(
            f"{cfg['control.controller']} ({cfg['simulation.mode']}), joints {self.joints}")

    def _set_joints(self, joints):
        self.joints = list(joints)
        self.state_input = JointStateInput(self.joints)
        self.reference_input = ReferenceInput(self.joints)

    def _rebuild(self, cfg):
        """Apply accepted runtime parameters: a new controller that keeps theta."""
        controller = TrackingController.from_config(cfg)
        controller.theta = self.controller.theta
        last_stamp = self.state_input.last_stamp
        if list(cfg['joints']) != self.joints:
            self._set_joints(cfg['joints'])
            self.state_input.last_stamp = last_stamp
        self.controller = controller

    def on_match_poll(self):
        """Until the command publisher has matched a subscriber, hold the first step."""
        if self.command_publisher.get_subscription_count() < 1:
            return
        self.command_matched = True
        self.destroy_timer(self.match_timer)
        self.match_timer = None
        self.step_if_ready()

    def on_joint_state(self, msg):
        """Take the configured joints' q, qdot; step now or when the reference is known."""
        stamp = msg.header.stamp
        key = stamp_ns(stamp.sec, stamp.nanosec)
        try:
            q, qdot = self.state_input.select(key, msg.name, msg.position, msg.velocity)
        except RejectedInput as error:
            self.reject(JOINT_STATES, error)
            return
        if self.pending_state is not None:
            self.reject(JOINT_STATES, RejectedInput(
                'superseded', f'state at {self.pending_state[0]} ns never got its reference'))
        self.pending_state = (key, (stamp.sec, stamp.nanosec), q, qdot)
        self.step_if_ready()

    def on_reference(self, msg):
        """Store each point at the time it applies from."""
        start = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        for point in msg.points:
            try:
                sample = self.reference_input.select(
                    msg.joint_names, point.positions, point.velocities, point.accelerations)
            except RejectedInput as error:
                self.reject(JOINT_REFERENCE, error)
                return
            offset = point.time_from_start
            self.add_reference(start + stamp_ns(offset.sec, offset.nanosec), sample)
        self.step_if_ready()

    def add_reference(self, key, sample):
        """Insert (or replace) one reference point, keeping the list in stamp order."""
        stamps = self.reference_stamps
        if stamps and key > stamps[-1]:
            where = len(stamps)
        else:
            where = bisect.bisect_left(stamps, key)
            if where < len(stamps) and stamps[where] == key:
                self.references[where] = sample
                return
        stamps.insert(where, key)
        self.references.insert(where, sample)
        if len(stamps) > MAX_REFERENCES:
            del stamps[0], self.references[0]

    def reference_at(self, key):
        """Return the point that applies at ``key`` [ns], or None if it is not known yet."""
        stamps = self.reference_stamps
        if not stamps:
            return None
        if self.lockstep and stamps[-1] < key:
            return None   # a point for (stamps[-1], key] may still come
        where = max(0, bisect.bisect_right(stamps, key) - 1)
        if where:
            del stamps[:where], self.references[:where]
        return self.references[0]

    def step_if_ready(self):
        """Run the control step for the pending state once its reference is known."""
        if self.pending_state is None or not self.command_matched:
            return
        key, stamp, q, qdot = self.pending_state
        reference = self.reference_at(key)
        if reference is None:
            if not self.lockstep:
                self.pending_state = None
                self.reject(JOINT_REFERENCE, RejectedInput(
                    'no_reference', 'no reference received yet; no command computed'))
            return
        self.pending_state = None
        dt = self.nominal_dt
        if self.last_step_ns is not None and 0 < key - self.last_step_ns <= round(
                10.0 * dt * 1e9):
            dt = (key - self.last_step_ns) / 1e9
        q_ref, qdot_ref, qddot_ref = reference
        started = time.perf_counter()
        try:
            tau = self.controller.step(q, qdot, q_ref, qdot_ref, qddot_ref, dt)
        except FloatingPointError as error:
            self.reject(JOINT_STATES, RejectedInput('non_finite_torque', str(error)))
            return
        compute_us = (time.perf_counter() - started) * 1e6
        self.last_step_ns = key
        self.steps += 1
        self.command_msg.data = tau
        self.command_publisher.publish(self.command_msg)
        self.internals_msg.data = internals_row(stamp, self.controller, tau, compute_us, dt,
                                                q_ref, qdot_ref)
        self.internals_publisher.publish(self.internals_msg)

    def reject(self, topic, error):
        """Count a refused input and warn (throttled) with the reason and the counts."""
        self.rejections.add(topic, error.reason)
        self.get_logger().warn(f'rejected {topic} input ({error.reason}): {error}; '
                               f'rejected so far: {self.rejections.summary()}',
                               throttle_duration_sec=1.0)


def main(args=None):
    rclpy.init(args=args)
    try:
        node = ControllerNode()
    except ConfigError as error:
        refuse_start(CONTROLLER, error)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.get_logger().info(f'{node.steps} steps; rejected inputs: '
                               f'{node.rejections.summary()}')
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
