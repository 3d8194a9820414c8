"""
bag_recorder: record the topics of a run into a rosbag2 bag (mcap or sqlite3).

Subscribes to every topic of the ``topics`` parameter with raw (still serialized)
messages and appends them to the bag as they arrive, stamped with their receive time.
Every ``flush_period`` the bag is flushed and its metadata.yaml refreshed, so a killed
recorder leaves a bag readable up to its last flush.  Each topic's connection records
its publishers' QoS profiles (offered_qos_profiles), and the bag's custom_data names the
controller that ran (from the ``controller`` parameter, else asked from
``controller_node``).  On SIGINT or SIGTERM the bag is closed and the message counts
per topic are reported.

    python -m cnf_fuzzy_ros.recorder_node --ros-args -p output:=bags/run1
"""

from datetime import datetime
import functools
import importlib
import signal
import sys
import time

from cnf_fuzzy_ros.bag_recording import BagWriteError, BagWriter, CONTROLLER_KEY
from cnf_fuzzy_ros.bag_recording import DEFAULT_TOPICS, JOINTS_KEY, qos_from_profile, STORAGES
from cnf_fuzzy_ros.topic_contract import TOPIC_TYPES
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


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
        self.declare_parameter('controller_node', '/cnf_controller', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='Node whose control.controller and joints parameters are recorded'))
        param = self.get_parameter
        storage = param('storage').value
        if storage not in STORAGES:
            raise BagWriteError(f"parameter 'storage' = {storage!r}: must be one of "
                                + ', '.join(STORAGES))
        output = param('output').value or f'rosbag2_{datetime.now():%Y_%m_%d-%H_%M_%S}'
        self.topics = list(dict.fromkeys(param('topics').value))
        self.depth = param('queue_depth').value
        self.bag = BagWriter(output, storage)
        controller = param('controller').value
        if controller:
            self.bag.set_custom_data(CONTROLLER_KEY, controller)
        self._asked_controller = False
        self._parameter_client = AsyncParameterClient(self, param('controller_node').value)
        self.types = {}
        self.subscribed = {}  # topic -> (subscription, reliability)
        self.offered = {}  # topic -> last seen publisher QoS profiles
        self._discover()
        self.create_timer(param('flush_period').value, self.bag.flush)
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
                    qos, raw=True)
            except (ImportError, AttributeError, ValueError) as error:
                self.get_logger().error(f'{topic}: cannot subscribe to type {msgtype}: {error}')
                self.topics.remove(topic)
                continue
            self.types[topic] = msgtype
            self.subscribed[topic] = (subscription, reliability)
        self._ask_controller()

    def _ask_controller(self):
        """Ask the controller node once for its controller name and joints."""
        if self._asked_controller or not self._parameter_client.services_are_ready():
            return
        self._asked_controller = True
        future = self._parameter_client.get_parameters(['control.controller', 'joints'])
        future.add_done_callback(self._on_controller_parameters)

    def _on_controller_parameters(self, future):
        try:
            controller, joints = future.result().values
        except Exception as error:  # the node went away, or lacks the parameters
            self.get_logger().warn(f'could not read the controller parameters: {error}')
            return
        if controller.type == ParameterType.PARAMETER_STRING and \
                CONTROLLER_KEY not in self.bag.custom_data:
            self.bag.set_custom_data(CONTROLLER_KEY, controller.string_value)
        if joints.type == ParameterType.PARAMETER_STRING_ARRAY:
            self.bag.set_custom_data(JOINTS_KEY, ','.join(joints.string_array_value))

    def _on_message(self, topic, data):
        stamp = time.time_ns()
        if topic not in self.bag.connections:
            publishers = self.get_publishers_info_by_topic(topic)
            offered = [qos_from_profile(p.qos_profile) for p in publishers] \
                or self.offered.get(topic, [])
            self.bag.add_topic(topic, self.types[topic], offered)
        self.bag.write(topic, stamp, data)

    def close_bag(self):
        """Close the bag (subscribed topics without messages stay listed); log counts."""
        if self.bag.closed:
            return {}
        for topic in self.subscribed:
            if topic not in self.bag.connections:
                self.bag.add_topic(topic, self.types[topic], self.offered.get(topic, []))
        counts = self.bag.close()
        lines = [f'  {topic}: {count}' for topic, count in counts.items()]
        self.get_logger().info(f'closed {self.bag.path}: {sum(counts.values())} messages\n'
                               + '\n'.join(lines))
        return counts


def _shutdown(signum, frame):
    # Shut rclpy down from the main thread; spin returns and main closes the bag.
    rclpy.try_shutdown()


def main(args=None):
    # rclpy's own handlers would raise KeyboardInterrupt anywhere, possibly in the middle
    # of writing a record; these only stop the executor between callbacks.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _shutdown)
    signal.signal(signal.SIGTERM, _shutdown)
    try:
        recorder = BagRecorder()
    except BagWriteError as error:
        print(f'bag_recorder: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(recorder)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        recorder.close_bag()
        recorder.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
