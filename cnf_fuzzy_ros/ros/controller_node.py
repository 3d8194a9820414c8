"""
cnf_controller: a managed node, one step of a controllers.TrackingController per joint state.

Lifecycle (rclpy.lifecycle, ros2_control's controller states): configure builds the
model and loads theta, activate starts commanding (blended in from the safe output),
deactivate sends the safe output once, acknowledged, cleanup and shutdown save theta;
``autostart`` does configure and activate at start.  Takes /joint_states and
/joint_reference serialized (ros.raw_messages); publishes the torque on
/effort_controller/commands, the step's internals on ~/internals and /diagnostics.
Between the messages: safety.controller_session; what goes out in each state:
safety.lifecycle_outputs.  The specification is docs/nodes.md.

    python -m cnf_fuzzy_ros.ros.controller_node --ros-args --params-file config/paper.yaml
    cnf_fuzzy_lifecycle /cnf_controller configure activate
"""

import functools
import sys
import time

from cnf_fuzzy_ros.params.parameter_spec import ConfigError, CONTROLLER
from cnf_fuzzy_ros.ros.controller_lifecycle import ControllerLifecycle
from cnf_fuzzy_ros.ros.parameters import SchemaParameters
from cnf_fuzzy_ros.ros.raw_messages import joint_state_fields, reference_message
from cnf_fuzzy_ros.ros.transport import apply_thread_priority, diagnostic_array, joint_states_qos
from cnf_fuzzy_ros.ros.transport import log_line
from cnf_fuzzy_ros.ros.transport import PUBLISHER_QOS, QUIET, ROBOT_DESCRIPTION
from cnf_fuzzy_ros.ros.transport import ROBOT_DESCRIPTION_QOS, run_node, STATE_QOS
from cnf_fuzzy_ros.safety.controller_session import ControllerSession
from cnf_fuzzy_ros.wire.joint_state_cdr import JointStateReader
from cnf_fuzzy_ros.wire.topic_contract import DIAGNOSTICS, EFFORT_COMMANDS
from cnf_fuzzy_ros.wire.topic_contract import JOINT_REFERENCE, JOINT_STATES
from cnf_fuzzy_ros.wire.trajectory_cdr import CdrError, WindowReader
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode
from rclpy.qos import qos_policy_name_from_kind
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

#: [s] wall time.  A subscription sees a publisher before the publisher sees it, so the
#: plant may send the first state before a command from here could reach it.
MATCH_POLL_PERIOD = 0.005
DIAGNOSTICS_PERIOD = 1.0      # [s] also sent on every watchdog or model change


class ControllerNode(ControllerLifecycle, LifecycleNode):
    """Thin adapter: lifecycle + JointState + reference point -> GuardedController.step."""

    def __init__(self, **node_options):
        super().__init__(CONTROLLER, **node_options)
        self.parameters = SchemaParameters(
            self, CONTROLLER, self._rebuild,
            unconfigured=lambda error: self.session.no_model(error),
            refused=lambda names, reason: self.session.refuse_parameters(names, reason))
        try:
            self.parameters.declare()
        except ConfigError as error:
            # a URDF arm may get a (better) URDF later; anything else refuses the start
            if not (self.parameters.declared
                    and self.parameters.values['model.source'] == 'urdf'):
                raise
            missing = error   # no model yet (a URDF to come): configure says why
        else:
            missing = None
        values = self.parameters.values
        apply_thread_priority(self, values['thread_priority'])
        self.report = functools.partial(log_line, self.get_logger())   # the core's lines
        self.session = ControllerSession(values, self.report, self.publish_diagnostics,
                                         lambda: self.parameters.values.get('joints'))
        self.window_reader, self.state_reader = WindowReader(), JointStateReader()
        self.command_matched = False     # the command publisher has reached a subscriber
        # lifecycle publishers: they send only while active (and the deactivate command)
        self.command_publisher = self.create_lifecycle_publisher(
            Float64MultiArray, EFFORT_COMMANDS.lstrip('/'), PUBLISHER_QOS, event_callbacks=QUIET)
        self.internals_publisher = self.create_lifecycle_publisher(
            Float64MultiArray, '~/internals', PUBLISHER_QOS, event_callbacks=QUIET)
        # absolute, as diagnostic_updater publishes it (reliable, keep last 10)
        self.diagnostics_publisher = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS, STATE_QOS, event_callbacks=QUIET)
        self.create_subscription(
            JointState, JOINT_STATES.lstrip('/'), self.on_joint_state,
            joint_states_qos(self.session.reliability),
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self.on_incompatible_joint_states), raw=True)
        self.reference_subscription = None   # made at configure (subscribe_reference)
        if values['model.source'] == 'urdf' and not values['model.urdf']:
            self.create_subscription(String, ROBOT_DESCRIPTION, self.on_robot_description,
                                     ROBOT_DESCRIPTION_QOS)
        self.create_service(Trigger, '~/reset_adaptation', self.on_reset_adaptation)
        self.command_msg, self.internals_msg = Float64MultiArray(), Float64MultiArray()
        # Steady time: with use_sim_time the node clock stops when the plant dies.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.match_timer = self.create_timer(MATCH_POLL_PERIOD, self.on_match_poll,
                                             clock=self.steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics, clock=self.steady)
        self.config_timers = []
        self._make_timers(values)
        if missing is not None:
            self.session.no_model(missing)
        if values['autostart']:
            self.autostart(refuse=missing is None)
        else:
            self.report('info', 'unconfigured, nothing published: waiting for configure and '
                        'activate (autostart false: ros2 lifecycle set, cnf_fuzzy_lifecycle)')

    def _make_timers(self, values):
        """(Re)create the watchdog timer and the theta save timer for these parameters."""
        for timer in self.config_timers:
            self.destroy_timer(timer)
        periods = zip(self.session.timer_periods(values), (self.on_watchdog, self.on_save_timer))
        self.config_timers = [self.create_timer(period, callback, clock=self.steady)
                              for period, callback in periods if period]   # 0: no saves

    def _rebuild(self, cfg):
        """Take a new valid Config (a runtime change, or a URDF from the topic)."""
        if self.session.core is not None:   # unconfigured: configure takes the values
            self.session.reconfigure(cfg)   # ValueError: refused
            self._make_timers(cfg)

    def on_robot_description(self, msg):
        """Take a URDF from the topic (ControllerSession.take_description)."""
        self.session.take_description(msg.data, self.parameters, ROBOT_DESCRIPTION)
        if self.parameters.values['autostart'] and self.parameters.config is not None:
            self.autostart()   # the URDF that was missing at start

    def on_match_poll(self):
        """Hold the first step until the command (and internals) publishers have matched."""
        if (self.command_publisher.get_subscription_count() < 1
                or self.internals_publisher.get_subscription_count()
                < self.session.internals_listeners):
            return
        self.command_matched = True
        self.destroy_timer(self.match_timer)
        self.step_if_ready()

    def on_joint_state(self, raw):
        """Take the configured joints' q, qdot; step now or when the reference is known."""
        try:
            state = joint_state_fields(self.state_reader, raw)
        except CdrError as error:
            self.session.malformed(JOINT_STATES, str(error))
            return
        if self.session.take_state(state, time.monotonic()):
            self.step_if_ready()

    def on_incompatible_joint_states(self, event):
        """Report a /joint_states publisher this subscription cannot match, and what to set."""
        self.session.incompatible_states(event.total_count,
                                         qos_policy_name_from_kind(event.last_policy_kind))

    def on_reference(self, raw):
        """Store the message's points at their times (header.stamp + time_from_start)."""
        if self.session.core is None:
            return
        now = time.monotonic()
        try:
            window, points = reference_message(self.window_reader, raw)
        except CdrError as error:
            self.session.malformed(JOINT_REFERENCE, str(error))
            return
        self.session.take_reference(window, points, now)
        self.step_if_ready()

    def step_if_ready(self):
        """Publish the command (and internals) of the pending state once it can be computed."""
        if not self.command_matched or self.session.lifecycle != 'active':
            return
        result = self.session.step(time.monotonic())
        if result is None:
            return
        self.publish_command(result[0])
        if result[1] is not None:
            self.internals_msg.data = result[1]
            self.internals_publisher.publish(self.internals_msg)

    def publish_command(self, command):
        """Publish an already limited ``command`` (GuardedController.step or tick)."""
        self.command_msg.data = command
        self.command_publisher.publish(self.command_msg)

    def on_watchdog(self):
        """Steady timer: engage on stale input; while engaged publish the safe output."""
        command = self.session.tick(time.monotonic())
        if command is not None:
            self.publish_command(command)

    def publish_diagnostics(self):
        """Publish the watchdog's status and rejected-input counts, and the model's status."""
        self.diagnostics_publisher.publish(diagnostic_array(
            self.get_clock(), self.session.statuses(time.monotonic(), self.get_name())))

    def on_reset_adaptation(self, request, response):
        """std_srvs/Trigger: theta back to theta(0), between two steps."""
        response.success, response.message = self.session.reset_adaptation()
        return response

    def on_save_timer(self):
        """Save theta every adaptive.save_period (a killed node cannot save at shutdown)."""
        self.session.save_theta(periodic=True)


def main(args=None):
    return run_node(ControllerNode, CONTROLLER, args, on_exit=ControllerNode.shut_down)


if __name__ == '__main__':
    sys.exit(main())
