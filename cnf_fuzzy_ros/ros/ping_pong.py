"""
The floor of the DDS measurements: a bare JointState -> Float64MultiArray round trip.

    python -m cnf_fuzzy_ros.ros.ping_pong echo         # answers until SIGINT/SIGTERM
    python -m cnf_fuzzy_ros.ros.ping_pong ping 5000    # prints 5000 round trips [s]

The ping process publishes a JointState on ``ping_pong_request``; the echo answers each
with a Float64MultiArray on ``ping_pong_reply``; the ping sends the next request when
the answer arrives and, after ``count`` answers, prints the round-trip times in seconds
on one line.  Both spin the executor transport.make_executor builds
(``CNF_FUZZY_EXECUTOR``).  ros_bench runs the pair and reports percentiles.  Exit status
of ping: 0, or 1 when an answer does not come within ``--reply-timeout``.
"""

import argparse
import sys
import time

from cnf_fuzzy_ros.ros.transport import make_executor, run_node
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

REQUEST = 'ping_pong_request'
REPLY = 'ping_pong_reply'
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
SETTLE_S = 0.5   # after matching, let discovery finish on both sides


class EchoNode(Node):
    """Answer every request with a two-entry Float64MultiArray, as a controller would."""

    def __init__(self):
        super().__init__('ping_pong_echo')
        self.reply = self.create_publisher(Float64MultiArray, REPLY, QOS)
        self.create_subscription(JointState, REQUEST, self.on_request, QOS)

    def on_request(self, msg):
        self.reply.publish(Float64MultiArray(data=[1.0, 2.0]))


class PingNode(Node):
    """Send a request, time its answer, send the next; ``times`` holds the round trips."""

    def __init__(self, count):
        super().__init__('ping_pong_ping')
        self.count = count
        self.times = []
        self.sent_at = None
        self.request = self.create_publisher(JointState, REQUEST, QOS)
        self.reply = self.create_subscription(Float64MultiArray, REPLY, self.on_reply, QOS)

    def connected(self):
        return (self.request.get_subscription_count() > 0
                and self.reply.get_publisher_count() > 0)

    def send(self):
        self.sent_at = time.perf_counter()
        self.request.publish(JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                                        velocity=[0.0, 0.0]))

    def on_reply(self, msg):
        self.times.append(time.perf_counter() - self.sent_at)
        if len(self.times) < self.count:
            self.send()


def ping(count, connect_timeout, reply_timeout):
    """Run the ping side; return (exit status, round-trip times [s])."""
    rclpy.init()
    node = PingNode(count)
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + connect_timeout
        while not node.connected():
            if time.monotonic() > deadline:
                print(f'ping_pong: no echo within {connect_timeout:g} s', file=sys.stderr)
                return 1, node.times
            executor.spin_once(timeout_sec=0.01)
        settle = time.monotonic() + SETTLE_S
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.01)
        node.send()
        last, answered = time.monotonic(), 0
        while len(node.times) < count:
            executor.spin_once(timeout_sec=0.1)
            if len(node.times) > answered:
                last, answered = time.monotonic(), len(node.times)
            elif time.monotonic() - last > reply_timeout:
                print(f'ping_pong: request {answered + 1} not answered within '
                      f'{reply_timeout:g} s', file=sys.stderr)
                return 1, node.times
        return 0, node.times
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m cnf_fuzzy_ros.ros.ping_pong',
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument('role', choices=('echo', 'ping'))
    parser.add_argument('count', type=int, nargs='?', default=1000,
                        help='ping: round trips to time (default 1000)')
    parser.add_argument('--connect-timeout', type=float, default=30.0,
                        help='ping: wait this long for the echo [s] (default 30)')
    parser.add_argument('--reply-timeout', type=float, default=5.0,
                        help='ping: wait this long for one answer [s] (default 5)')
    args = parser.parse_args(argv)
    if args.role == 'echo':
        return run_node(EchoNode, 'ping_pong_echo')
    if args.count < 1:
        parser.error(f'count {args.count}: must be >= 1')
    status, times = ping(args.count, args.connect_timeout, args.reply_timeout)
    print(' '.join(repr(t) for t in times))
    return status


if __name__ == '__main__':
    sys.exit(main())
