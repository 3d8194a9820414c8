"""
The executor the nodes spin on: rclpy's events executor, where this rclpy has it.

rclpy's EventsExecutor (C++, in Jazzy since rclpy 7.1.4, still under
``rclpy.experimental``) spends a fraction of the SingleThreadedExecutor's CPU per
callback: on this 2-core machine the lockstep loop of the three nodes went from about
700-1100 to about 1800 steps/s (ros_bench compares both).  With rclpy 7.1.5 its spin()
and spin_once() without a timeout never run a callback, so :func:`spin` loops on
spin_once with a timeout.  ``CNF_FUZZY_EXECUTOR=single`` selects the
SingleThreadedExecutor (for comparison, or should the events executor misbehave).
"""

import os

from rclpy.executors import SingleThreadedExecutor

EXECUTOR_VARIABLE = 'CNF_FUZZY_EXECUTOR'
SPIN_TIMEOUT_S = 0.1


def executor_name():
    """Return 'events' or 'single': the executor make_executor builds here."""
    if os.environ.get(EXECUTOR_VARIABLE, 'events') == 'single':
        return 'single'
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
    except ImportError:
        return 'single'
    return 'events'


def make_executor(context=None):
    """Return a new executor of the kind executor_name() names."""
    if executor_name() == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(node, executor=None):
    """Run ``node``'s callbacks until its context shuts down, as rclpy.spin does."""
    executor = executor or make_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    finally:
        executor.remove_node(node)
