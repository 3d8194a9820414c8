"""
bag_recorder: record the topics of a run into a rosbag2 bag (mcap or sqlite3).

Subscribes to every topic of the ``topics`` parameter with raw (still serialized)
messages and appends them to the bag, stamped with their receive time: every
DRAIN_PERIOD_S (10 ms) it takes what its subscriptions queued, rather than an executor
round per message.
Every ``flush_period`` the bag is flushed and its metadata.yaml refreshed, so a killed
recorder leaves a bag readable up to its last flush.  Each topic's connection records
its publishers' QoS profiles (offered_qos_profiles), and the bag's custom_data names the
controller that ran and the joints, in the order of the internals and commands (from the
``controller`` and ``joints`` parameters, else asked from ``controller_node``).  After
each flush it publishes on ``~/status`` (diagnostic_msgs/DiagnosticArray, reliable,
transient local, keep last 1) one status per topic: name = the topic, values
``messages`` (flushed so far), ``newest_stamp_ns`` (the newest header stamp of a
stamped topic, else empty), ``publishers`` (the publishers its subscription has
matched), ``peak_lag_ms`` (the longest time so far from a message's publish to its
write) and ``peak_queue_ms`` (the longest it waited in the recorder's reader, from its
arrival there).  A reader history of ``queue_depth`` messages overflows, and DDS drops
the oldest without a word, once that wait exceeds queue_depth periods; a lag far above
the wait means the delay was in the middleware, before the reader.  With these the
bringup starts a run once the recorder hears every publisher and stops the nodes once
the bag holds their last messages; a change of the publishers is
reported at once (the discovery timer, every 0.1 s).  On SIGINT or SIGTERM the recorder
writes what is still queued (until the topics are quiet for 0.1 s, at most 2 s; a second
signal stops at once), closes the bag and reports the message counts per topic.

    python -m cnf_fuzzy_ros.ros.recorder_node --ros-args -p output:=bags/run1
"""

from datetime import datetime
import functools
import importlib
import sys
import time

from cnf_fuzzy_ros.bags.writer import BagWriteError, BagWriter, CONTROLLER_KEY
from cnf_fuzzy_ros.bags.writer import DEFAULT_TOPICS, JOINTS_KEY, qos_from_profile, STORAGES
from cnf_fuzzy_ros.params.schema import ConfigError
from cnf_fuzzy_ros.ros.transport import run_node
from cnf_fuzzy_ros.wire.topic_contract import TOPIC_TYPES
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


#: The recorder takes what its subscriptions queued every DRAIN_PERIOD_S of wall time
#: (BagRecorder.poll), not in an executor round per message: at 1 kHz the executor cost
#: more CPU than the recording itself, on the cores the control loop runs on.  The
#: reader histories (queue_depth, reliable) hold what arrives in between.
DRAIN_PERIOD_S = 0.01
#: Rounds of one message per subscription in a drain, so that the timers get their turn.
DRAIN_BATCH = 256
#: QoS mismatches are handled by re-subscribing (_discover); the default event handlers
#: would only add entities to every executor round.
NO_EVENT_CALLBACKS = SubscriptionEventCallbacks(use_default_callbacks=False)
#: Where the recorder (node name bag_recorder) reports its progress.
STATUS_TOPIC = '/bag_recorder/status'
#: The newest progress report is what counts; a late subscriber gets it too.
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def message_class(msgtype):
    """Import the rclpy message class of ``pkg/msg/Type``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class BagRecorder(Node):
    """Record a list of topics into one rosbag2 bag."""

    def __init__(self):
        super().__init__('bag_recorder')
        self.declare_parameter('topics', list(DEFAULT_TOPICS), ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='Topics to record (types: the topic contract, else discovered)'))
        self.declare_parameter('output', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='Bag directory to create (default: rosbag2_<date>-<time>)'))
        self.declare_parameter('storage', 'mcap', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='Storage plugin', additional_constraints='mcap or sqlite3'))
        self.declare_parameter('flush_period', 0.25, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE, read_only=True,
            description='Seconds between flushes: what a killed recorder loses at most',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))
        self.declare_parameter('queue_depth', 10000, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description='Subscription history depth: messages buffered while writing',
            integer_range=[IntegerRange(from_value=1, to_value=1000000)]))
        self.declare_parameter('controller', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description="Controller name for the bag's custom_data (default: ask "
                        'controller_node for its control.controller)'))
        # (a type, not a value: unset until given, as rclpy has no empty-list default)
        self.declare_parameter('joints', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description="Joint names for the bag's custom_data, in the controller's order "
                        '(default: ask controller_node for its joints)'))
        self.declare_parameter('controller_node', '/cnf_controller', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='Node whose control.controller and joints parameters are recorded'))
        param = self.get_parameter
        storage = param('storage').value
        if storage not in STORAGES:
            raise BagWriteError(f"parameter 'storage' = {storage!r}: must be one of "
                                + ', '.join(STORAGES))
        output = param('output').value or f'rosbag2_{datetime.now():%Y_%m_%d-%H_%M_%S}'
        self.topics = list(dict.fromkeys('/' + t.lstrip('/') for t in param('topics').value))
        self.depth = param('queue_depth').value
        self.bag = BagWriter(output, storage)
        controller = param('controller').value
        if controller:
            self.bag.set_custom_data(CONTROLLER_KEY, controller)
        joints = [name for name in self.get_parameter_or('joints').value or () if name]
        if joints:
            self.bag.set_custom_data(JOINTS_KEY, ','.join(joints))
        # One GetParameters client, dropped once answered: every entity of the node is
        # in every executor round.
        self._parameter_client = self.create_client(
            GetParameters, param('controller_node').value.rstrip('/') + '/get_parameters')
        self._asked_controller = False
        self.types = {}
        self.subscribed = {}  # topic -> (subscription, reliability)
        self.offered = {}  # topic -> last seen publisher QoS profiles
        self.status_publisher = self.create_publisher(DiagnosticArray, '~/status', STATUS_QOS)
        self.publisher_counts = {}   # topic -> publishers matched, as last reported
        self.peak_lag_ns = {}        # topic -> longest time from publish to write
        self.peak_queue_ns = {}      # topic -> longest wait in the reader, arrival to write
        self._discover()
        self.create_timer(param('flush_period').value, self.flush)
        self.create_timer(0.1, self._discover)
        self.get_logger().info(f'recording {len(self.topics)} topics to {self.bag.path} '
                               f'({storage})')

    def _discover(self):
        """Subscribe to topics whose type is known and fit the QoS to their publishers."""
        graph = None
        for topic in list(self.topics):
            msgtype = TOPIC_TYPES.get(topic)
            if msgtype is None:
                graph = dict(self.get_topic_names_and_types()) if graph is None else graph
                msgtype = (graph.get(topic) or [None])[0]
                if msgtype is None:
                    continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self.offered[topic] = [qos_from_profile(p.qos_profile) for p in publishers]
            # A reliable subscription would not match a best-effort publisher.
            reliability = ReliabilityPolicy.BEST_EFFORT if any(
                p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                for p in publishers) else ReliabilityPolicy.RELIABLE
            current = self.subscribed.get(topic)
            if current is not None and (current[1] == reliability
                                        or reliability == ReliabilityPolicy.RELIABLE):
                continue
            if current is not None:
                self.get_logger().warn(f'{topic}: a best-effort publisher appeared; '
                                       'subscribing best-effort')
                self.destroy_subscription(current[0])
            latched = bool(publishers) and all(
                p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                for p in publishers)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=reliability,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            try:
                subscription = self.create_subscription(
                    message_class(msgtype), topic, functools.partial(self._on_message, topic),
                    qos, raw=True, event_callbacks=NO_EVENT_CALLBACKS)
            except (ImportError, AttributeError, ValueError) as error:
                self.get_logger().error(f'{topic}: cannot subscribe to type {msgtype}: {error}')
                self.topics.remove(topic)
                continue
            self.types[topic] = msgtype
            self.subscribed[topic] = (subscription, reliability)
        self._ask_controller()
        counts = {topic: subscription.get_publisher_count()
                  for topic, (subscription, _) in self.subscribed.items()}
        if counts != self.publisher_counts:
            self.publisher_counts = counts
            self.publish_status()

    def flush(self):
        """Timer: flush the bag; if anything was flushed, publish the progress per topic."""
        if self.bag.flush():
            self.publish_status()

    def publish_status(self):
        """Publish the flushed message count and newest stamp of every recorded topic."""
        bag = self.bag
        array = DiagnosticArray(status=[
            topic_status(topic, bag.counts.get(topic, 0), bag.newest_stamp.get(topic), bag.path,
                         self.publisher_counts.get(topic, 0), self.peak_lag_ns.get(topic),
                         self.peak_queue_ns.get(topic))
            for topic in self.topics])
        array.header.stamp = self.get_clock().now().to_msg()
        self.status_publisher.publish(array)

    def _ask_controller(self):
        """Ask the controller node once for its controller name and joints."""
        client = self._parameter_client
        if client is None or self._asked_controller or not client.service_is_ready():
            return
        self._asked_controller = True
        future = client.call_async(GetParameters.Request(names=['control.controller',
                                                                'joints']))
        future.add_done_callback(self._on_controller_parameters)

    def _on_controller_parameters(self, future):
        self.destroy_client(self._parameter_client)
        self._parameter_client = None
        try:
            controller, joints = future.result().values
        except Exception as error:  # the node went away, or lacks the parameters
            self.get_logger().warn(f'could not read the controller parameters: {error}')
            return
        if controller.type == ParameterType.PARAMETER_STRING and \
                CONTROLLER_KEY not in self.bag.custom_data:
            self.bag.set_custom_data(CONTROLLER_KEY, controller.string_value)
        names = [name for name in joints.string_array_value if name] \
            if joints.type == ParameterType.PARAMETER_STRING_ARRAY else []
        # (an unset joints parameter is the arm's default, which the value does not name)
        if names and JOINTS_KEY not in self.bag.custom_data:
            self.bag.set_custom_data(JOINTS_KEY, ','.join(names))

    def _on_message(self, topic, data, info):
        """Executor callback (a message that came between two drains): record it, drain."""
        self._record(topic, info, data)
        self.take_queued()

    def _record(self, topic, info, data):
        # rmw's message info: the publish and the arrival time, both on the system clock
        # (0 where the middleware gives none)
        sent, received = info['source_timestamp'], info['received_timestamp']
        now = time.time_ns()
        for peaks, since in ((self.peak_lag_ns, sent), (self.peak_queue_ns, received)):
            if since > 0 and now - since > peaks.get(topic, 0):
                peaks[topic] = now - since
        if topic not in self.bag.connections:
            publishers = self.get_publishers_info_by_topic(topic)
            offered = [qos_from_profile(p.qos_profile) for p in publishers] \
                or self.offered.get(topic, [])
            self.bag.add_topic(topic, self.types[topic], offered)
        self.bag.write(topic, received, data)

    def take_queued(self):
        """
        Write what the subscriptions queued: one message of each topic per round.

        Round by round, so that at any point of the bag the topics of one period stay
        together (a state and the internals answering it), as they arrived: a killed
        recorder's last flush then cuts them at the same period, not one topic's whole
        backlog ahead of another's.  At most DRAIN_BATCH rounds, so that the timers get
        their turn.
        """
        subscriptions = [(topic, subscription.handle, subscription.msg_type)
                         for topic, (subscription, _) in self.subscribed.items()]
        for _ in range(DRAIN_BATCH):
            took = False
            for topic, handle, msg_type in subscriptions:
                with handle:
                    taken = handle.take_message(msg_type, True)
                if taken is not None:
                    self._record(topic, taken[1], taken[0])
                    took = True
            if not took:
                return

    def poll(self, executor):
        """
        One turn of the recorder's loop: wait DRAIN_PERIOD_S, drain, run what is due.

        The executor's turn (no waiting) runs the timers, the discovery and the
        parameter client's answer, and a subscription callback for a message that came
        in between.
        """
        time.sleep(DRAIN_PERIOD_S)
        self.take_queued()
        executor.spin_once(timeout_sec=0.0)

    def take_remaining(self, executor, quiet_period=0.1, timeout=2.0):
        """Keep recording until no message came for ``quiet_period`` s (at most ``timeout``)."""
        deadline = time.monotonic() + timeout
        written, quiet_since = sum(self.bag.counts.values()), time.monotonic()
        while rclpy.ok() and time.monotonic() < deadline:
            self.poll(executor)
            now_written = sum(self.bag.counts.values())
            if now_written != written:
                written, quiet_since = now_written, time.monotonic()
            elif time.monotonic() - quiet_since > quiet_period:
                return

    def _peaks_text(self, topic):
        if topic not in self.peak_lag_ns and topic not in self.peak_queue_ns:
            return ''
        return (f' (peak lag {milliseconds_text(self.peak_lag_ns.get(topic))} ms, in the '
                f'queue {milliseconds_text(self.peak_queue_ns.get(topic))} ms)')

    def close_bag(self):
        """Close the bag (subscribed topics without messages stay listed); log counts."""
        if self.bag.closed:
            return {}
        for topic in self.subscribed:
            if topic not in self.bag.connections:
                self.bag.add_topic(topic, self.types[topic], self.offered.get(topic, []))
        counts = self.bag.close()
        lines = [f'  {topic}: {count}' + self._peaks_text(topic)
                 for topic, count in counts.items()]
        text = f'closed {self.bag.path}: {sum(counts.values())} messages\n' + '\n'.join(lines)
        if self.context.ok():
            self.get_logger().info(text)
        else:
            # a second signal shut rclpy down: the logger's /rosout publisher is gone, and
            # logging would add "Failed to publish log message to rosout" to the output
            print(f'[bag_recorder] {text}', file=sys.stderr, flush=True)
        return counts


def milliseconds_text(ns):
    """Return a duration [ns] as a status value: milliseconds, '' before any message."""
    return '' if ns is None else f'{ns / 1e6:.1f}'


def topic_status(topic, messages, newest_stamp_ns, bag_path, publishers=0, peak_lag_ns=None,
                 peak_queue_ns=None):
    """One topic's entry of ``~/status``: messages, newest stamp, publishers, lags."""
    return DiagnosticStatus(
        level=DiagnosticStatus.OK, name=topic, message=f'{messages} messages',
        hardware_id=bag_path, values=[
            KeyValue(key='messages', value=str(messages)),
            KeyValue(key='newest_stamp_ns',
                     value='' if newest_stamp_ns is None else str(newest_stamp_ns)),
            KeyValue(key='publishers', value=str(publishers)),
            KeyValue(key='peak_lag_ms', value=milliseconds_text(peak_lag_ns)),
            KeyValue(key='peak_queue_ms', value=milliseconds_text(peak_queue_ns))])


def main(args=None):
    def make_recorder():
        try:
            return BagRecorder()
        except BagWriteError as error:   # a bad parameter or an unusable output directory
            raise ConfigError([str(error)]) from None

    def finish(recorder, executor):
        """First signal: write what DDS already delivered, then close the bag."""
        status = None
        try:
            recorder.take_remaining(executor)
        except OSError as error:  # disk full, bag directory removed ...
            print(f'bag_recorder: cannot write {recorder.bag.path}: {error}', file=sys.stderr)
            status = 1
        try:
            recorder.close_bag()
        except OSError as error:
            print(f'bag_recorder: cannot close {recorder.bag.path}: {error}', file=sys.stderr)
            status = 1
        return status
    # the classic executor: take_queued takes messages outside the executor's events
    return run_node(make_recorder, 'bag_recorder', args, on_exit=finish, executor='single',
                    failures=(OSError,), spin_once=lambda recorder, executor:
                    recorder.poll(executor))


if __name__ == '__main__':
    sys.exit(main())
