"""
How the package's nodes talk and spin: their QoS profiles and their executor.

QoS: states and commands are reliable, volatile, keep last 10, as ros2_control has them
(:data:`STATE_QOS`, used by the subscriptions; :func:`joint_states_qos` gives the
best-effort variant for a driver that publishes sensor-data QoS).  The URDF comes on
:data:`ROBOT_DESCRIPTION` as robot_state_publisher publishes it: reliable, transient
local, keep last 1 (:data:`ROBOT_DESCRIPTION_QOS`), so a late subscriber still gets it.
The publishers keep a deeper history (:data:`PUBLISHER_QOS`) so that a reliable
subscriber that falls behind (a recorder, the bringup's monitor) still gets every
sample; history depth is not part of QoS matching.
They go without rclpy's default QoS-event handlers (:data:`QUIET`): each is one more
entry per executor round, and the subscriptions keep theirs, which warn about an
incompatible publisher.

Executor: rclpy's EventsExecutor (C++, in Jazzy since rclpy 7.1.4, still under
``rclpy.experimental``) spends a fraction of the SingleThreadedExecutor's CPU per
callback; ros_bench compares the two.  With rclpy 7.1.5 its spin() and spin_once()
without a timeout never run a callback, so :func:`spin` loops on spin_once with a
timeout.  ``CNF_FUZZY_EXECUTOR=single`` selects the SingleThreadedExecutor (for
comparison, or should the events executor misbehave).

Every node's ``main()`` is :func:`run_node`: one shape for plant_sim, trajectory_generator,
cnf_controller and bag_recorder.  It handles SIGINT and SIGTERM itself
(:func:`stop_requests`), so the node's last words (a summary, the controller's zero
effort, the recorder's close) are logged and published while the context is still
valid: rclpy's own handler shuts the context down first, after which every log line
ends in 'Failed to publish log message to rosout: publisher's context is invalid'.
"""

import os
import signal
import sys

from builtin_interfaces.msg import Time
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.ros.environment import ParentWatch
from cnf_fuzzy_ros.ros.loop_tuning import LoopTuning
from cnf_fuzzy_ros.ros.parameters import refuse_start
from cnf_fuzzy_ros.safety.guarded_controller import THROTTLE_REJECTED
from cnf_fuzzy_ros.wire.topic_contract import split_ns
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The URDF topic of robot_state_publisher (relative: it follows the node's namespace).
ROBOT_DESCRIPTION = 'robot_description'
ROBOT_DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
PUBLISHER_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
QUIET = PublisherEventCallbacks(use_default_callbacks=False)
#: The bag recorder's ~/status (bags.recording.RECORDER_STATUS): the newest progress
#: report is what counts, and a late subscriber gets it too.
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
EXECUTOR_VARIABLE = 'CNF_FUZZY_EXECUTOR'
SPIN_TIMEOUT_S = 0.1


def joint_states_qos(reliability='reliable'):
    """
    Return the /joint_states subscription QoS for ``input.joint_states_reliability``.

    'reliable' is STATE_QOS.  'best_effort' matches reliable and best-effort publishers
    alike; a reliable subscription matches no best-effort publisher (DDS QoS rules).
    """
    if reliability == 'best_effort':
        return QoSProfile(depth=STATE_QOS.depth, reliability=ReliabilityPolicy.BEST_EFFORT)
    return STATE_QOS


def executor_name(environ=None):
    """Return 'events' or 'single': the executor make_executor builds here."""
    environ = os.environ if environ is None else environ
    if environ.get(EXECUTOR_VARIABLE, 'events') == 'single':
        return 'single'
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
    except ImportError:
        return 'single'
    return 'events'


def make_executor(context=None, name=None):
    """Return a new executor of the kind ``name`` (default: executor_name()) names."""
    if (name or executor_name()) == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def set_thread_priority(priority):
    """
    Give every thread of this process SCHED_FIFO at ``priority`` (1-99), as chrt -f does.

    Threads started later inherit it; 0 returns them to normal scheduling.  Returns
    None, or why the kernel refused (no CAP_SYS_NICE or rtprio limit) as a sentence.
    """
    if not sys.platform.startswith('linux'):
        return 'SCHED_FIFO is only set on Linux'
    policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
    param = os.sched_param(priority)
    try:
        for tid in sorted(int(t) for t in os.listdir('/proc/self/task')):
            try:
                os.sched_setscheduler(tid, policy, param)
            except ProcessLookupError:
                pass   # the thread ended meanwhile
    except PermissionError:
        return ('the kernel refused SCHED_FIFO (needs CAP_SYS_NICE or an rtprio limit, '
                'e.g. in /etc/security/limits.conf)')
    return None


def apply_thread_priority(node, priority):
    """Apply the node's ``thread_priority`` parameter and log the outcome."""
    if priority <= 0:
        return
    refused = set_thread_priority(priority)
    if refused:
        node.get_logger().warn(f'thread_priority {priority} not applied: {refused}; '
                               'running with normal scheduling')
    else:
        node.get_logger().info(f'threads run with SCHED_FIFO priority {priority}')


def log_line(logger, level, text, throttle=None):
    """
    Log a core's ``report(level, text, throttle)`` line (safety.guarded_controller).

    rclpy keys a throttled line on its call site and refuses to change a site's
    severity or throttle, so each combination the core uses has a call of its own.
    """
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


def multiarray(label, size):
    """Return a Float64MultiArray whose layout is one dimension ``label`` of ``size``."""
    message = Float64MultiArray()
    message.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size)]
    return message


def diagnostic_array(clock, statuses):
    """
    Return a DiagnosticArray stamped ``clock.now()`` of plain status tuples.

    ``statuses``: (level, name, message, hardware_id, [(key, value), ...]) each, level
    an integer (safety.watchdog's OK, WARN, ERROR).
    """
    array = DiagnosticArray(status=[
        DiagnosticStatus(level=bytes([level]), name=name, message=message,
                         hardware_id=hardware_id,
                         values=[KeyValue(key=key, value=value) for key, value in values])
        for level, name, message, hardware_id, values in statuses])
    array.header.stamp = clock.now().to_msg()
    return array


def spin(node, executor=None):
    """Run ``node``'s callbacks until its context shuts down, as rclpy.spin does."""
    executor = executor or make_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except Exception:
        # Ctrl-C shuts the context down under a waiting executor, which then fails
        # (RuntimeError from the events executor, RCLError 'failed to initialize wait
        # set'); that is the end of the run, not an error.
        if node.context.ok():
            raise
    finally:
        if node.context.ok():
            executor.remove_node(node)


def time_msg(nanoseconds):
    """Return integer nanoseconds as a builtin_interfaces/Time (topic_contract.split_ns)."""
    sec, nanosec = split_ns(nanoseconds)
    return Time(sec=sec, nanosec=nanosec)


def stop_requests():
    """
    Handle SIGINT and SIGTERM for a node that must finish its work before it stops.

    Returns a list that the first signal appends to (the spin loop checks it and ends
    cleanly); a second signal shuts rclpy down at once.  rclpy's own handlers (turn them
    off in rclpy.init) would raise KeyboardInterrupt anywhere, for example between a
    record and its flush, or shut the context down before a last message is sent.
    """
    stop = []

    def on_signal(signum, frame):
        stop.append(signum)
        if len(stop) > 1:
            rclpy.try_shutdown()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def run_node(make_node, node_name, args=None, on_exit=None, executor=None, failures=(),
             spin_once=None):
    """
    Run one node as its executable's main() does, until SIGINT, SIGTERM or shutdown.

    ``make_node()`` builds the node; a ConfigError it raises ends the process with the
    message and status 2 (parameters.refuse_start); a signal while it builds ends the
    process quietly.  An exception of ``failures`` raised by a callback (the recorder's
    OSError: disk full) ends the spin with one error line and status 1.
    A node started with environment.PARENT_PID_VARIABLE stops the same way once that
    process is gone (environment.ParentWatch).  The loop takes the measures of
    ros.loop_tuning (CNF_FUZZY_GC, CNF_FUZZY_CPU_AFFINITY) for ``node_name``.
    ``on_exit(node, executor)`` runs after the spin, before the node is destroyed; its
    result (None: 0) is the exit status.  After a second signal rclpy is already shut
    down (``node.context.ok()`` is False): on_exit may then only do local work, such as
    closing a file.  ``executor`` names the executor kind (make_executor).
    ``spin_once(node, executor)``, when given, is one turn of the loop instead of
    ``executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)`` (the recorder polls).  Returns the
    exit status, for ``sys.exit(main())``.
    """
    stop = stop_requests()
    try:
        tuning = LoopTuning.from_environment(node_name)
    except ValueError as error:
        refuse_start(node_name, ConfigError([str(error)]))
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
    except ConfigError as error:
        refuse_start(node_name, error)
    except KeyboardInterrupt:   # raised by make_node itself (the signals are handled)
        rclpy.try_shutdown()
        return 0
    except Exception:
        if not stop:
            raise
        rclpy.try_shutdown()    # a second signal shut the context down under the build
        return 0
    runner = make_executor(node.context, executor)
    runner.add_node(node)
    status = 0
    parent = ParentWatch.from_environment()
    for line in tuning.apply():
        node.get_logger().info(line)
    try:
        while node.context.ok() and not stop:
            if spin_once is None:
                runner.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            else:
                spin_once(node, runner)
            tuning.safe_point()   # between callbacks (CNF_FUZZY_GC=freeze)
            if parent is not None and parent.gone():
                # the bringup (or a test) that started this node died without stopping it
                node.get_logger().warning(
                    f'the process that started this node (PID {parent.parent_pid}) is '
                    'gone; stopping as on SIGINT')
                stop.append('parent gone')
    except ExternalShutdownException:
        pass
    except failures as error:
        node.get_logger().error(f'stopping: {error}')
        status = 1
    except Exception:
        # a second signal shuts the context down under a waiting executor, which then
        # fails (RuntimeError, RCLError 'failed to initialize wait set'): not an error
        if node.context.ok():
            raise
    finally:
        tuning.release()
        if on_exit is not None:
            status = on_exit(node, runner) or status
        runner.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return status
