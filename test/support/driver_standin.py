"""
Stand-in for a real ros2_control driver, for tests: joint_state_broadcaster-shaped.

The paper's arm, or any arm from its URDF (``--urdf FILE``), behind messages shaped
like joint_state_broadcaster's:

- /joint_states lists the arm's joints in the broadcaster's own order (here: reversed,
  not the controller's), plus joints the controller does not know: a gripper finger
  with a position only and a conveyor with a velocity only; an interface a joint lacks
  is NaN, as the broadcaster fills it.
- Stamps are the node clock (wall time), the plant steps on a wall timer (``--rate``):
  each tick applies the last command over one period, then publishes the new state, as
  plant_sim's realtime tick does (so the loop delay is the built-in plant's, and the
  comparison with it is about the messages).  A late tick still steps one period: the
  stand-in's own scheduling on a loaded test machine is not the controller's fault.
  Until non-zero commands have come for BRAKE_RELEASE_S the arm is held where it is
  (brakes on, as a real arm waits for its controller to be up; an all-zero command, the
  controller's safe output or its zero before a model, starts that time again): a heavy
  arm left to fall while a controller starts (its first step loads compiled code, its
  watchdog may engage and ramp back) would begin the run far from its reference.
- Commands: std_msgs/Float64MultiArray on /effort_controller/commands, one entry per
  joint in the arm's order (the effort controller's `joints` parameter: joint1, joint2,
  or the URDF's actuated joints); any other length is ignored.
- ``--stop-after-commands N``: once N commands came, no more joint states (the node
  keeps running, as a driver whose hardware loop hung); the log line says when the last
  state was sent (time.time_ns()), for a test that times the controller's watchdog.

    python test/support/driver_standin.py [--rate 1000] [--urdf FILE] \
        [--stop-after-commands N] [--ros-args ...]
"""

import argparse
import sys
import time

from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.plant import ArmPlant
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
BRAKE_RELEASE_S = 0.3   # [s] of commands before the arm moves
NAN = float('nan')
#: Joints on the bus that are not the arm's: (name, position, velocity, effort).
EXTRA_JOINTS = (('gripper_finger_joint', 0.012, NAN, NAN),   # position only
                ('conveyor_joint', NAN, 0.25, NAN))          # velocity only


def broadcast_order(joints):
    """Return the broadcaster's name list: the arm's joints reversed, the extra ones in it."""
    order = list(reversed(joints))
    order.insert(1, EXTRA_JOINTS[0][0])
    return order + [EXTRA_JOINTS[1][0]]


def arm_config(urdf=None):
    """Return the Config of the arm: the paper's, or the URDF's with its defaults."""
    return make_config({'model.source': 'urdf', 'model.urdf': urdf} if urdf else {})


class DriverStandIn(Node):
    """A 'hardware' loop at ``rate`` publishing broadcaster-shaped joint states."""

    def __init__(self, rate, stop_after_commands=0, urdf=None):
        super().__init__('driver_standin')
        self.stop_after_commands = stop_after_commands
        self.last_sent_ns = None   # time.time_ns() when the last joint state was sent
        cfg = arm_config(urdf)
        self.joints = list(cfg.joints)
        self.n_joints = len(self.joints)

        def make_plant():
            return ArmPlant.from_config(cfg, cfg.model,
                                        FrictionDisturbance.from_config(cfg, cfg.n_joints))
        self.plant = make_plant()
        self.period = 1.0 / rate
        # the first step of a URDF arm loads its compiled kernels (half a second): not in
        # the hardware loop
        make_plant().step((0.0,) * cfg.n_joints, self.period)
        self.command = (0.0,) * self.n_joints
        self.commands = 0
        self.first_command_at = None   # time.monotonic() at the start of the non-zero commands
        self.braked = True
        self.order = broadcast_order(self.joints)
        self.extra = {name: values for name, *values in EXTRA_JOINTS}
        self.publisher = self.create_publisher(JointState, '/joint_states', QOS)
        self.create_subscription(Float64MultiArray, '/effort_controller/commands',
                                 self.on_command, QOS)
        self.create_timer(self.period, self.on_tick)
        self.get_logger().info(f'driver stand-in for {self.joints}, broadcasting {self.order}')

    def on_command(self, msg):
        if len(msg.data) == self.n_joints:
            self.command = tuple(msg.data)
            self.commands += 1
            if self.commands == 1:
                self.get_logger().info('first command received')
            if not any(self.command):
                # zero effort (no model yet, or the watchdog's safe output): the
                # controller is not up, so the brakes wait for the law's commands
                self.first_command_at = None
            elif self.first_command_at is None:
                self.first_command_at = time.monotonic()

    def on_tick(self):
        if self.stop_after_commands and self.commands >= self.stop_after_commands:
            if self.stop_after_commands > 0:
                self.get_logger().info(f'joint states stopped after {self.commands} commands; '
                                       f'last state sent at {self.last_sent_ns} ns')
                self.stop_after_commands = -1   # logged once; stays stopped
            return
        plant = self.plant
        if self.braked and self.first_command_at is not None and \
                time.monotonic() - self.first_command_at >= BRAKE_RELEASE_S:
            self.braked = False
            self.get_logger().info(f'brakes released after {self.commands} commands')
        if not self.braked:
            plant.step(self.command, self.period)
        by_name = dict(self.extra)
        by_name.update({name: (q, w, tau) for name, q, w, tau in zip(
            self.joints, plant.position, plant.velocity, plant.applied)})
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.order
        msg.position = [by_name[n][0] for n in self.order]
        msg.velocity = [by_name[n][1] for n in self.order]
        msg.effort = [by_name[n][2] for n in self.order]
        self.last_sent_ns = time.time_ns()
        self.publisher.publish(msg)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--stop-after-commands', type=int, default=0,
                        help='stop the joint states once this many commands came (0: never)')
    parser.add_argument('--urdf', help="the arm's URDF (default: the paper's arm)")
    options = parser.parse_args(argv[:len(argv) - len(ros_args)])
    rclpy.init(args=['driver_standin'] + ros_args)
    node = DriverStandIn(options.rate, options.stop_after_commands, options.urdf)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(f'commands received: {node.commands}', flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
