"""
cnf_fuzzy_lifecycle: send lifecycle transitions to a managed node, as a spawner does.

Where no ros2 CLI is installed (the pip install), this does what ``ros2 lifecycle set``
and ``ros2 lifecycle get`` do: it calls the node's ``<node>/change_state`` service
(lifecycle_msgs/srv/ChangeState, the transition by its label) and ``<node>/get_state``
(lifecycle_msgs/srv/GetState).  ros2_control's spawner activates a controller the same
way (configure, then activate).  The bringup and the tests use :class:`LifecycleClient`;
the console script runs the transitions in order and stops at the first refusal:

    cnf_fuzzy_lifecycle /cnf_controller configure activate    # as a spawner does
    cnf_fuzzy_lifecycle /cnf_controller deactivate
    cnf_fuzzy_lifecycle /cnf_controller                       # print the state only
    cnf_fuzzy_lifecycle /cnf_controller configure activate --retry-configure 30

Exit status: 0 every transition succeeded, 1 one was refused (the node logs why) or
the node did not answer within ``--timeout``, 2 bad arguments.  Transition labels:
configure, activate, deactivate, cleanup, shutdown (lifecycle_msgs/msg/Transition).
"""

import argparse
import sys
import time

from cnf_fuzzy_ros.ros.environment import ros_environment
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

__all__ = ['LifecycleClient', 'TRANSITIONS', 'main']

TRANSITIONS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')
#: The state each transition ends in when it succeeds (lifecycle_msgs/msg/State labels).
TARGET_STATE = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
                'cleanup': 'unconfigured', 'shutdown': 'finalized'}
SPIN_STEP_S = 0.01
CONFIGURE_RETRY_S = 0.5
#: [s] without an answer after which the state is asked: on a loaded machine a service
#: may get a request before it has matched the client's reply reader, and then drops
#: the answer ('failed to send response (timeout)').
ANSWER_S = 5.0


class LifecycleClient:
    """The change_state and get_state clients of one managed node (``target``, its name)."""

    def __init__(self, node, target):
        target = target.rstrip('/')
        self.target = target
        self.change = node.create_client(ChangeState, f'{target}/change_state')
        self.get = node.create_client(GetState, f'{target}/get_state')

    def ready(self):
        """Return True once both services are there."""
        return self.change.service_is_ready() and self.get.service_is_ready()

    def request(self, label):
        """Ask for the transition ``label`` (TRANSITIONS); return the call's future."""
        return self.change.call_async(ChangeState.Request(transition=Transition(label=label)))

    def state(self):
        """Ask for the current state; the future's result has ``current_state.label``."""
        return self.get.call_async(GetState.Request())

    def wait(self, executor, future, timeout):
        """Spin ``executor`` until ``future`` is done; return its result (None: timed out)."""
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                return None
            executor.spin_once(timeout_sec=SPIN_STEP_S)
        return future.result()

    def wait_ready(self, executor, timeout):
        """Spin until the services are there; return True, or False after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not self.ready():
            if time.monotonic() > deadline:
                return False
            executor.spin_once(timeout_sec=SPIN_STEP_S)
        return True

    def transition(self, executor, label, timeout=60.0):
        """
        Run transition ``label``; return (success, state label after it, or None).

        An answer that does not come within ANSWER_S is asked for through the state: the
        target state (TARGET_STATE) means the transition ran and its answer was lost; any
        other state sends the request again, until ``timeout``.  A node busy in a long
        transition (a first configure compiles the law's kernels) answers get_state after
        it, so the state then read is the transition's outcome.
        """
        deadline = time.monotonic() + timeout
        while True:
            future = self.request(label)
            response = self.wait(executor, future, min(ANSWER_S, self._left(deadline)))
            if response is not None:
                return response.success, self.get_label(executor, self._left(deadline))
            self.change.remove_pending_request(future)
            state = self.get_label(executor, self._left(deadline))
            if state == TARGET_STATE[label]:
                return True, state
            if state is None or self._left(deadline) <= 0.0:
                return False, state

    def get_label(self, executor, timeout=10.0):
        """Return the current state (asked again every ANSWER_S), None after ``timeout``."""
        deadline = time.monotonic() + timeout
        while self._left(deadline) > 0.0:
            future = self.state()
            state = self.wait(executor, future, min(ANSWER_S, self._left(deadline)))
            if state is not None:
                return state.current_state.label
            self.get.remove_pending_request(future)
        return None

    @staticmethod
    def _left(deadline):
        return max(0.0, deadline - time.monotonic())


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog='cnf_fuzzy_lifecycle',
        description='Send lifecycle transitions to a managed node (as ros2 lifecycle set).')
    parser.add_argument('node', help='the node, e.g. /cnf_controller')
    parser.add_argument('transitions', nargs='*', choices=TRANSITIONS, metavar='TRANSITION',
                        help='one or more of ' + ', '.join(TRANSITIONS) + ', in order')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='[s] to wait for the services and for each answer (default 60: '
                        "a first configure compiles the law's kernels)")
    parser.add_argument('--retry-configure', type=float, default=0.0, metavar='SECONDS',
                        help='ask configure again every 0.5 s while it is refused, for up to '
                        'this long (a URDF that is still to come on /robot_description; '
                        'default 0: once, as ros2 lifecycle set)')
    args, ros_args = parser.parse_known_args(argv)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    import os
    os.environ.update(ros_environment(keep_discovery_range=True))
    rclpy.init(args=ros_args)
    node = rclpy.create_node('cnf_fuzzy_lifecycle')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client = LifecycleClient(node, args.node)
    try:
        if not client.wait_ready(executor, args.timeout):
            print(f'cnf_fuzzy_lifecycle: {args.node}: no lifecycle services within '
                  f'{args.timeout:g} s', file=sys.stderr)
            return 1
        for label in args.transitions:
            success, state = client.transition(executor, label, args.timeout)
            retry_until = time.monotonic() + (args.retry_configure if label == 'configure'
                                              else 0.0)
            while not success and state == 'unconfigured' and time.monotonic() < retry_until:
                time.sleep(CONFIGURE_RETRY_S)
                success, state = client.transition(executor, label, args.timeout)
            print(f'{args.node}: {label} -> {"ok" if success else "refused"} '
                  f'(state: {state or "no answer"})')
            if not success:
                return 1
        if not args.transitions:
            print(f'{args.node}: {client.get_label(executor, args.timeout) or "no answer"}')
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
