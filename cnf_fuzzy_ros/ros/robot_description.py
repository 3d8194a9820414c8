"""
/robot_description: publishing a URDF, and building a node once its arm is known.

The topic is as robot_state_publisher has it: std_msgs/String, reliable, transient local,
keep last 1, so a node that starts later still gets the URDF (transport.ROBOT_DESCRIPTION
and ROBOT_DESCRIPTION_QOS, which cnf_controller uses too).  The name is relative: a
namespace or a remapping moves it, as it moves ros2_control's.

:class:`DescriptionPublisher` latches one URDF text on the topic; the bringup runs one in
its own process, and it runs alone as

    python -m cnf_fuzzy_ros.ros.robot_description config/robots/ur5e.urdf

:func:`node_with_model` builds a node of the schema (plant_sim, trajectory_generator)
whose parameters say ``model.source: urdf`` but give neither ``model.urdf`` nor
``robot_description``: it waits for the topic first, then builds the node with the text
received as its ``robot_description`` parameter, so the node's own parameter checks
(and a bad URDF's one-line refusal) apply to it as to a parameter.
"""

import os
import signal
import sys
import time

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.params.schema import SPECS
from cnf_fuzzy_ros.ros.transport import QUIET, ROBOT_DESCRIPTION, ROBOT_DESCRIPTION_QOS
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

__all__ = ['DescriptionPublisher', 'model_given', 'node_with_model', 'startup_anchor',
           'wait_for_description']

WAIT_SPIN_S = 0.1
#: Parameters that say where the arm comes from.
MODEL_PARAMETERS = ('model.source', 'model.urdf', 'robot_description')


class DescriptionPublisher(Node):
    """Latch one URDF text on /robot_description (transient local, keep last 1)."""

    def __init__(self, urdf_text, name='robot_description_publisher', **node_options):
        super().__init__(name, **node_options)
        self.publisher = self.create_publisher(String, ROBOT_DESCRIPTION,
                                               ROBOT_DESCRIPTION_QOS, event_callbacks=QUIET)
        self.publisher.publish(String(data=urdf_text))
        self.get_logger().info(f'published {self.publisher.topic_name} '
                               f'({len(urdf_text)} characters)')


def model_given(values):
    """
    Return False when ``values`` ask for a URDF arm and give no URDF (wait for the topic).

    ``values``: {parameter: value} of the three MODEL_PARAMETERS; a missing one takes its
    schema default.
    """
    def value(name):
        found = values.get(name)
        return SPECS[name].default if found is None else found
    return value('model.source') != 'urdf' or bool(value('model.urdf')) \
        or bool(value('robot_description'))


def _given_parameters(context, node_name):
    """
    Return the MODEL_PARAMETERS values a node ``node_name`` gets (file, -p), unchecked.

    A value of the wrong type counts as given: the node itself then refuses it by name.
    """
    probe = rclpy.create_node(node_name, context=context, start_parameter_services=False)
    values = {}
    try:
        for name in MODEL_PARAMETERS:
            try:
                values[name] = probe.declare_parameter(name, SPECS[name].default).value
            except (InvalidParameterTypeException, InvalidParameterValueException):
                values[name] = '?'
        return values
    finally:
        probe.destroy_node()


def wait_for_description(node_name, context=None, timeout=None):
    """
    Return the first non-empty URDF text on ``robot_description``, as ``node_name`` sees it.

    The listener node has the name (and so the namespace and remappings) of the node it
    waits for.  A SIGINT or SIGTERM while waiting raises KeyboardInterrupt (the handlers
    already installed are called too); ``timeout`` [s] (None: wait for ever) raises
    TimeoutError.
    """
    listener = rclpy.create_node(node_name, context=context, start_parameter_services=False)
    received = []

    def on_description(msg):
        if msg.data.strip():
            received.append(msg.data)
        else:
            listener.get_logger().warn(f'{topic}: an empty robot description; still waiting')
    subscription = listener.create_subscription(String, ROBOT_DESCRIPTION, on_description,
                                                ROBOT_DESCRIPTION_QOS)
    topic = subscription.topic_name
    listener.get_logger().info(f"model.source is urdf and neither 'model.urdf' nor "
                               f"'robot_description' is set: waiting for {topic}")
    signals = []
    previous = {}

    def on_signal(signum, frame):
        signals.append(signum)
        handler = previous.get(signum)
        if callable(handler):
            handler(signum, frame)
    for signum in (signal.SIGINT, signal.SIGTERM):
        previous[signum] = signal.signal(signum, on_signal)
    executor = SingleThreadedExecutor(context=listener.context)
    executor.add_node(listener)
    deadline = None if timeout is None else time.monotonic() + timeout
    try:
        while not received:
            if signals or not listener.context.ok():
                raise KeyboardInterrupt
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f'no robot description on {topic} within {timeout:g} s')
            executor.spin_once(timeout_sec=WAIT_SPIN_S)
        listener.get_logger().info(f'robot description received on {topic} '
                                   f'({len(received[0])} characters)')
        return received[0]
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        executor.shutdown()
        listener.destroy_node()


def startup_anchor(context=None):
    """
    Return a hidden node that keeps this process's DDS participant through a start-up.

    rmw_fastrtps ends a context's participant with its last node and makes a new one
    with the next: without the anchor the short-lived probe and listener nodes would
    each cost a participant (its threads, ports and discovery with every peer) before
    the node's own.  It has no services and no rosout, and ignores the command line's
    remappings (a ``__node:=`` would give it another node's name); destroy it once the
    node is built.
    """
    return rclpy.create_node(
        f'_cnf_fuzzy_startup_{os.getpid()}', context=context, enable_rosout=False,
        start_parameter_services=False, use_global_arguments=False,
        parameter_overrides=[Parameter('start_type_description_service', value=False)])


def node_with_model(node_class, node_name, context=None):
    """
    Build ``node_class()`` (a node named ``node_name``) once its arm is known.

    Parameters that already give the arm (model.source paper, or a URDF by model.urdf or
    robot_description): the node at once.  Otherwise the URDF from the robot_description
    topic is the node's ``robot_description`` parameter.  For transport.run_node's
    ``make_node``: a ConfigError of the node is its refusal to start.  One DDS
    participant serves the probe, the listener and the node (startup_anchor).
    """
    anchor = startup_anchor(context)
    try:
        if model_given(_given_parameters(context, node_name)):
            return node_class()
        text = wait_for_description(node_name, context)
        return node_class(parameter_overrides=[
            Parameter('robot_description', Parameter.Type.STRING, text)])
    finally:
        anchor.destroy_node()


def main(argv=None):
    """Publish a URDF file on /robot_description until SIGINT or SIGTERM."""
    from cnf_fuzzy_ros.ros.transport import run_node
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    paths = argv[:len(argv) - len(ros_args)]
    if len(paths) != 1 or paths[0].startswith('-'):
        print('usage: python -m cnf_fuzzy_ros.ros.robot_description URDF_FILE '
              '[--ros-args ...]', file=sys.stderr)
        return 2

    def make_publisher():
        try:
            with open(paths[0], encoding='utf-8') as stream:
                text = stream.read()
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError([f'{paths[0]}: cannot be read ({error})']) from None
        return DescriptionPublisher(text)
    return run_node(make_publisher, 'robot_description_publisher', ['robot_description']
                    + ros_args)


if __name__ == '__main__':
    sys.exit(main())
