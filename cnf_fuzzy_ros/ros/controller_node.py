"""
cnf_controller: one step of a controllers.TrackingController per joint state.

Subscribes to /joint_states (joints picked by name) and /joint_reference
(JointTrajectory: windows of points, or single points streamed; docs/ros_interface.md,
"The reference contract"), publishes the torque on /effort_controller/commands
(Float64MultiArray in the configured joint order, the JointGroupEffortController
contract) and the step's internals on ~/internals (topic_contract.internals_row, for n
joints; in realtime only for the states with k mod
simulation.realtime_diagnostics_decimation = 0, k = stamp / period, 0: never, as the
plant decimates ~/uncertainty; in lockstep every step).  What happens between the
messages is safety.guarded_controller: inputs checked and counted, each state paired
with the reference at its stamp (the stored point, or the quintic between the two that
bracket it; in lockstep the step waits until a point at or after it is known), dt from
the stamps, commands never NaN and within control.torque_limit.  The reference is
taken serialized and read by wire.trajectory_cdr (a 101-point window costs ~0.15 ms
there instead of ~4 ms of rclpy message conversion, a stall of the control loop).
/joint_states too is taken serialized, read by wire.joint_state_cdr (the callback
costs ~30 us less per state than with rclpy's message) into the same fields of the
same types, so the commands are those of the deserialized message, bit for bit.  A
message in another encoding than little-endian CDR (big endian, XCDR2) goes through
rclpy's deserialize_message; bytes neither can read are rejected as 'malformed' and
counted, never an exception in the callback.

The arm.  ``model.source: paper`` is the paper's closed-form 2-joint arm.  With
``model.source: urdf`` the URDF comes, as ros2_control takes it, from ``model.urdf`` (a
file), the ``robot_description`` parameter, or, when neither is set, the
``robot_description`` topic (std_msgs/String, reliable, transient local, as
robot_state_publisher publishes it).  Until the controller has a valid model (no URDF
yet; a URDF that cannot be read, lacks a configured joint, has no actuated joint, or an
effort limit of 0 with no control.torque_limit; or values that do not fit it) it
publishes zero effort at the watchdog rate and reports ERROR on /diagnostics with the
reason; it never stops on a bad URDF.  The zero command has one entry per configured
``joints`` if they are given, else per name of the last /joint_states message (the
driver's joints: ros2_control's JointGroupEffortController refuses a command of another
size, so it is harmless there); before either is known nothing is published.  A URDF
received again (on the topic, or as a new robot_description parameter) is taken only
if it has the same joints, names and order (the model is rebuilt and theta-hat kept);
otherwise it is refused, the controller keeps its model and /diagnostics reports WARN
with the reason.  The joints of a running URDF arm are fixed for the same reason.

/joint_states is subscribed reliable (the default: ros2_control's
joint_state_broadcaster publishes reliable) or best effort
(``input.joint_states_reliability: best_effort``, for a driver that publishes
sensor-data QoS; a reliable subscription never matches such a publisher, which the node
reports naming the parameter).

Real-robot safety (docs/real_robot.md).  In realtime, the default, a watchdog on a
steady-clock timer (the simulated clock stops with a dead plant) publishes
watchdog.safe_output (zero effort, or gravity hold G(q) at the last good q) at
control_rate / 10 while the joint states or the reference are older than
watchdog.timeout, and blends back to the law over watchdog.resume_ramp_time (theta held)
when fresh data return.  In lockstep the plant waits for the controller, so the watchdog
only reports.  Its state and the rejected-input counts go to /diagnostics (1 Hz and on
every change), beside the model's status.  theta-hat is loaded from adaptive.theta_file
at start, saved every adaptive.save_period and at shutdown, and reset by the
std_srvs/Trigger service ~/reset_adaptation.  On SIGINT or SIGTERM the node publishes
zero effort once, as ros2_control's effort controller does on deactivation.

    python -m cnf_fuzzy_ros.ros.controller_node --ros-args --params-file config/paper.yaml
"""

import sys
import time

from cnf_fuzzy_ros.params.schema import ConfigError, CONTROLLER
from cnf_fuzzy_ros.ros.parameters import SchemaParameters
from cnf_fuzzy_ros.ros.transport import apply_thread_priority, joint_states_qos
from cnf_fuzzy_ros.ros.transport import PUBLISHER_QOS, QUIET, ROBOT_DESCRIPTION
from cnf_fuzzy_ros.ros.transport import ROBOT_DESCRIPTION_QOS, run_node, STATE_QOS
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController, THROTTLE_REJECTED
from cnf_fuzzy_ros.safety.input_validation import checked_points
from cnf_fuzzy_ros.safety.input_validation import RejectedInput
from cnf_fuzzy_ros.safety.watchdog import ERROR, OK, WARN
from cnf_fuzzy_ros.wire.joint_state_cdr import JointStateFields, JointStateReader
from cnf_fuzzy_ros.wire.topic_contract import DIAGNOSTICS, EFFORT_COMMANDS, internals_fields
from cnf_fuzzy_ros.wire.topic_contract import internals_label, JOINT_REFERENCE, JOINT_STATES
from cnf_fuzzy_ros.wire.topic_contract import stamp_ns
from cnf_fuzzy_ros.wire.trajectory_cdr import CdrEncodingError, CdrError
from cnf_fuzzy_ros.wire.trajectory_cdr import WindowReader
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import qos_policy_name_from_kind
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

#: [s] wall time.  A subscription sees a publisher before the publisher sees it, so the
#: plant may send the first state before a command from here could reach it.
MATCH_POLL_PERIOD = 0.005
#: The watchdog checks (and publishes the safe output) at this fraction of the control
#: rate, and at least twice per timeout.
WATCHDOG_RATE_DIVIDER = 10
DIAGNOSTICS_PERIOD = 1.0      # [s] also sent on every watchdog or model change
SHUTDOWN_ACK_TIMEOUT = 0.5    # [s] for the zero-effort command to be acknowledged
#: Parameters whose runtime change may change the arm (checked by _rebuild).
MODEL_PARAMETERS = ('robot_description', 'joints')


def one_line(error):
    """Return a ConfigError's problems as one line (each already names its parameter)."""
    return '; '.join(error.problems)


class ControllerNode(Node):
    """Thin adapter: JointState + reference point -> GuardedController.step -> command."""

    def __init__(self, **node_options):
        super().__init__(CONTROLLER, **node_options)
        self.parameters = SchemaParameters(self, CONTROLLER, self._rebuild,
                                           unconfigured=self._no_model,
                                           refused=self._on_refused)
        self.core = None            # GuardedController, once there is a valid model
        self.cfg = None             # its Config
        self.model_problem = ''     # why there is no valid model yet (ERROR)
        self.model_warning = ''     # the last refused change of the running model (WARN)
        self.state_size = None      # joint count of the last /joint_states (no model yet)
        self.model_counts = {'states_without_model': 0, 'incompatible_joint_states_qos': 0,
                             'model_changes_refused': 0, 'model_rebuilds': 0}
        try:
            cfg = self.parameters.declare()
        except ConfigError as error:
            values = self.parameters.values
            # a URDF arm may get a (better) URDF later; anything else refuses the start
            if not (self.parameters.declared and values['model.source'] == 'urdf'):
                raise
            cfg, missing = None, error
        values = self.parameters.values
        apply_thread_priority(self, values['thread_priority'])
        self.lockstep = values['simulation.mode'] == 'lockstep'
        # ~/internals for the states with k mod decimation = 0 (0: none); lockstep: all
        self.decimation = 1 if self.lockstep else \
            values['simulation.realtime_diagnostics_decimation']
        self.period_ns = int(round(1e9 / values['simulation.control_rate']))
        self.window_reader = WindowReader()
        self.state_reader = JointStateReader()
        self.internals_listeners = \
            values['simulation.wait_for_internals_subscribers'] if self.lockstep else 0
        self.command_matched = False     # the command publisher has reached a subscriber
        self.command_publisher = self.create_publisher(
            Float64MultiArray, EFFORT_COMMANDS.lstrip('/'), PUBLISHER_QOS, event_callbacks=QUIET)
        self.internals_publisher = self.create_publisher(
            Float64MultiArray, '~/internals', PUBLISHER_QOS, event_callbacks=QUIET)
        # absolute, as diagnostic_updater publishes it (reliable, keep last 10)
        self.diagnostics_publisher = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS, STATE_QOS, event_callbacks=QUIET)
        self.reliability = values['input.joint_states_reliability']
        self.create_subscription(
            JointState, JOINT_STATES.lstrip('/'), self.on_joint_state,
            joint_states_qos(self.reliability),
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self.on_incompatible_joint_states), raw=True)
        self.create_subscription(JointTrajectory, JOINT_REFERENCE.lstrip('/'),
                                 self.on_reference, STATE_QOS, raw=True)
        if values['model.source'] == 'urdf' and not values['model.urdf']:
            self.create_subscription(String, ROBOT_DESCRIPTION, self.on_robot_description,
                                     ROBOT_DESCRIPTION_QOS)
        self.create_service(Trigger, '~/reset_adaptation', self.on_reset_adaptation)
        self.command_msg = Float64MultiArray()
        self.internals_msg = Float64MultiArray()
        # Steady time: with use_sim_time the node clock stops when the plant dies.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.match_timer = self.create_timer(MATCH_POLL_PERIOD, self.on_match_poll,
                                             clock=self.steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics, clock=self.steady)
        self.config_timers = []
        self._make_timers(values)
        if cfg is not None:
            self._start(cfg)
        else:
            self._no_model(missing)

    def report(self, level, text, throttle=None):
        """Log a line of the core; rclpy wants one call site per severity and throttle."""
        logger = self.get_logger()
        if throttle == THROTTLE_REJECTED:
            if level == 'warn':
                logger.warn(text, throttle_duration_sec=throttle)
            else:
                logger.error(text, throttle_duration_sec=throttle)
        elif throttle is not None:
            logger.error(text, throttle_duration_sec=throttle)
        elif level == 'info':
            logger.info(text)
        elif level == 'warn':
            logger.warn(text)
        else:
            logger.error(text)

    def _make_timers(self, values):
        """(Re)create the watchdog timer and the theta save timer for these parameters."""
        for timer in self.config_timers:
            self.destroy_timer(timer)
        period = min(WATCHDOG_RATE_DIVIDER / values['simulation.control_rate'],
                     0.5 * values['watchdog.timeout'])
        self.config_timers = [self.create_timer(period, self.on_watchdog, clock=self.steady)]
        if values['adaptive.save_period'] > 0 and values['adaptive.theta_file']:
            self.config_timers.append(self.create_timer(
                values['adaptive.save_period'], self.on_save_timer, clock=self.steady))

    # -- the model -----------------------------------------------------------------------
    def _start(self, cfg):
        """Build the core for the first valid model (ConfigError: an unusable theta file)."""
        core = GuardedController(cfg, self.report, self.publish_diagnostics)
        self.core, self.cfg = core, cfg
        n = core.n_joints
        self.command_msg.layout.dim = [MultiArrayDimension(label='joints', size=n, stride=n)]
        width = len(internals_fields(n))
        self.internals_msg.layout.dim = [MultiArrayDimension(
            label=internals_label(n), size=width, stride=width)]
        self.model_problem = ''
        self._make_timers(cfg)
        dog = core.watchdog
        arm = '' if cfg.arm.is_paper else f'{cfg.arm.source}: '
        self.report('info', f"{cfg['control.controller']} ({cfg['simulation.mode']}), "
                    f'{arm}joints {core.joints}; watchdog {dog.timeout:g} s -> '
                    f'{core.safe_kind} effort'
                    + ('' if core.watchdog_acts else ' (lockstep: report only)'))
        self.publish_diagnostics()

    def _rebuild(self, cfg):
        """
        Take a new valid Config (a runtime change, or a URDF from the topic).

        The first one starts the core.  After that the executor runs this between two
        steps: the law is rebuilt with theta kept; a URDF arm must keep its joints.
        """
        if self.core is None:
            self._start(cfg)
            return
        joints = tuple(self.core.joints)
        if not cfg.arm.is_paper and tuple(cfg.joints) != joints:
            raise ValueError(f'the joints would change from {list(joints)} to '
                             f'{list(cfg.joints)}: refused, the controller keeps its model '
                             '(restart it for another arm)')
        new_urdf = cfg['robot_description'] != self.cfg['robot_description']
        self.core.configure(cfg)
        self.cfg = cfg
        self._make_timers(cfg)
        if new_urdf:
            self.model_counts['model_rebuilds'] += 1
            self.model_warning = ''
            self.report('info', f'new URDF with the same joints {list(joints)}: model '
                        'rebuilt, theta kept')
            self.publish_diagnostics()

    def _no_model(self, error):
        """Report why there is no valid model (the watchdog timer sends zero effort)."""
        reason = one_line(error)
        if reason != self.model_problem:
            self.report('error', f'no valid model: {reason}; publishing zero effort')
        self.model_problem = reason
        self.publish_diagnostics()

    def _refused_model_change(self, what, reason):
        self.model_counts['model_changes_refused'] += 1
        self.model_warning = (f'{what} refused: {reason}; keeping the model of '
                              f'{list(self.core.joints)}')
        self.report('warn', self.model_warning)
        self.publish_diagnostics()

    def _on_refused(self, names, reason):
        """Log a refused runtime parameter change; diagnose it if it would change the model."""
        if self.core is not None and set(names) & set(MODEL_PARAMETERS):
            self._refused_model_change(f"change of parameter {', '.join(names)}", reason)
        else:
            self.report('warn', f"change of {', '.join(names)} refused: {reason}")

    def on_robot_description(self, msg):
        """Take a URDF from the topic: the first valid one starts the core, later ones must fit."""
        if self.parameters.values['robot_description']:
            self.report('info', 'robot_description topic ignored: the robot_description '
                        'parameter gives the URDF')
            return
        if self.core is not None and msg.data == self.parameters.topic_description:
            return   # the same text again (a restarted robot_state_publisher)
        try:
            self.parameters.configure(robot_description=msg.data, apply=True)
        except ConfigError as error:
            if self.core is None:
                self._no_model(error)
            else:
                self._refused_model_change(f'URDF from the {ROBOT_DESCRIPTION} topic',
                                           one_line(error))

    def zero_command(self):
        """Zero effort while there is no model: one per configured joint or state name."""
        joints = self.parameters.values.get('joints')
        size = len(joints) if joints else self.state_size
        return None if size is None else (0.0,) * size

    # -- messages ------------------------------------------------------------------------
    def on_match_poll(self):
        """Hold the first step until the command (and internals) publishers have matched."""
        if (self.command_publisher.get_subscription_count() < 1
                or self.internals_publisher.get_subscription_count()
                < self.internals_listeners):
            return
        self.command_matched = True
        self.destroy_timer(self.match_timer)
        self.step_if_ready()

    def read_state(self, raw):
        """Return the JointStateFields of a serialized state; CdrError if unreadable."""
        try:
            return self.state_reader.read(raw)
        except CdrEncodingError:   # another encoding: the rclpy message
            pass
        try:
            msg = deserialize_message(raw, JointState)
        except Exception as error:   # rclpy raises RMWError (and others) for bad bytes
            raise CdrError(f'a JointState that rclpy cannot deserialize: {error}') from None
        stamp = msg.header.stamp
        return JointStateFields(stamp.sec, stamp.nanosec, msg.name, msg.position,
                                msg.velocity, msg.effort)

    def on_joint_state(self, raw):
        """Take the configured joints' q, qdot; step now or when the reference is known."""
        try:
            state = self.read_state(raw)
        except CdrError as error:
            if self.core is None:
                self.model_counts['states_without_model'] += 1
            else:
                self.core.reject(JOINT_STATES, RejectedInput('malformed', str(error)))
            return
        if self.core is None:
            self.state_size = len(state.names)
            self.model_counts['states_without_model'] += 1
            return
        self.core.take_state((state.sec, state.nanosec), state.names, state.position,
                             state.velocity, time.monotonic())
        self.step_if_ready()

    def on_incompatible_joint_states(self, event):
        """Report a /joint_states publisher this subscription cannot match, and what to set."""
        self.model_counts['incompatible_joint_states_qos'] = event.total_count
        policy = qos_policy_name_from_kind(event.last_policy_kind)
        hint = (' (a best-effort driver needs input.joint_states_reliability: best_effort)'
                if policy == 'RELIABILITY' else '')
        self.report('error', f'a {JOINT_STATES} publisher offers an incompatible QoS '
                    f'{policy}: its states never reach the controller{hint}')

    def on_reference(self, raw):
        """Store the message's points at their times (header.stamp + time_from_start)."""
        if self.core is None:
            return
        now = time.monotonic()
        try:
            window = self.window_reader.read(raw)
        except CdrEncodingError:   # another encoding: the rclpy message
            try:
                msg = deserialize_message(raw, JointTrajectory)
            except Exception as error:   # rclpy raises RMWError (and others) for bad bytes
                self.core.reject(JOINT_REFERENCE, RejectedInput(
                    'malformed', f'a JointTrajectory that rclpy cannot deserialize: {error}'))
                return
            start = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
            points = [(start + stamp_ns(p.time_from_start.sec, p.time_from_start.nanosec),
                       p.positions, p.velocities, p.accelerations) for p in msg.points]
            self.core.take_reference(msg.joint_names, points, now)
        except CdrError as error:   # little-endian CDR, but not a JointTrajectory
            self.core.reject(JOINT_REFERENCE, RejectedInput('malformed', str(error)))
            return
        else:
            checked = checked_points(self.core.reference_input, window)
            if checked is not None:
                self.core.store_reference(*checked, now)
            else:   # point by point: the checks name the problem
                self.core.take_reference(window.names, window.points(), now)
        self.step_if_ready()

    def step_if_ready(self):
        """Publish the command (and internals) of the pending state once it can be computed."""
        if not self.command_matched or self.core is None:
            return
        result = self.core.step(time.monotonic())
        if result is None:
            return
        command, internals = result
        self.publish_command(command)
        decimation = self.decimation
        if internals is not None and decimation and (
                decimation == 1 or self.core.last_step_ns // self.period_ns % decimation == 0):
            self.internals_msg.data = internals
            self.internals_publisher.publish(self.internals_msg)

    def publish_command(self, command):
        """Publish an already limited ``command`` (GuardedController.step or tick)."""
        self.command_msg.data = command
        self.command_publisher.publish(self.command_msg)

    def on_watchdog(self):
        """Steady timer: engage on stale input; while engaged publish the safe output."""
        if self.core is None:
            command = self.zero_command()
            if command is not None:
                self.publish_command(command)
            return
        command = self.core.tick(time.monotonic())
        if command is not None:
            self.publish_command(command)

    # -- diagnostics, services, shutdown --------------------------------------------------
    def model_status(self):
        """Return the DiagnosticStatus of the model: ERROR without one, WARN after a refusal."""
        if self.core is None:
            level, message = ERROR, f'no valid model, zero effort: {self.model_problem}'
            joints = self.parameters.values.get('joints') or []
        else:
            joints = self.core.joints
            level, message = ((WARN, self.model_warning) if self.model_warning else
                              (OK, f'{self.cfg.arm.source}: {len(joints)} joints'))
        values = [('source', '' if self.cfg is None else self.cfg.arm.source),
                  ('joints', ','.join(joints)),
                  ('joint_states_reliability', self.reliability)]
        values += [(name, str(count)) for name, count in self.model_counts.items()]
        return DiagnosticStatus(level=bytes([level]), name=f'{self.get_name()}: model',
                                message=message, hardware_id=','.join(joints),
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def publish_diagnostics(self):
        """Publish the watchdog's status and rejected-input counts, and the model's status."""
        statuses = []
        if self.core is not None:
            level, message, values = self.core.diagnostics(time.monotonic())
            statuses.append(DiagnosticStatus(
                level=bytes([level]), name=f'{self.get_name()}: input watchdog',
                message=message, hardware_id=','.join(self.core.joints),
                values=[KeyValue(key=k, value=v) for k, v in values]))
        statuses.append(self.model_status())
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    def on_reset_adaptation(self, request, response):
        """std_srvs/Trigger: theta back to theta(0), between two steps."""
        if self.core is None:
            response.success = False
            response.message = f'no valid model yet: {self.model_problem}'
            return response
        response.success, response.message = True, self.core.reset_theta()
        self.report('info', response.message)
        return response

    def on_save_timer(self):
        """Save theta every adaptive.save_period (a killed node cannot save at shutdown)."""
        if self.core is not None:
            self.core.save_theta(only_if_stepped=True)

    def shut_down(self, executor=None):
        """Deactivate (run_node's on_exit): zero effort once, save theta, log the counts."""
        core = self.core
        if not self.context.ok():   # a second signal: rclpy is down, theta still saved
            if core is not None:
                core.save_theta()
            return
        zero = (0.0,) * core.n_joints if core is not None else self.zero_command()
        if zero is not None and self.command_publisher.get_subscription_count() > 0:
            self.publish_command(zero)
            self.command_publisher.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_TIMEOUT))
        if core is None:
            self.report('info', 'shutdown without a valid model: '
                        + ('zero effort published' if zero else 'no command published'))
            return
        path = core.theta_file.path
        saved = f'; theta saved to {path}' if core.save_theta() else ''
        self.report('info', f'shutdown: zero effort published{saved}; {core.summary()}')


def main(args=None):
    return run_node(ControllerNode, CONTROLLER, args, on_exit=ControllerNode.shut_down)


if __name__ == '__main__':
    sys.exit(main())
