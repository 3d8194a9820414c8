"""
plant_sim: a simulated arm (core model plus uncertainty) behind a ros2_control interface.

The arm is the paper's (model.source paper) or any URDF's (model.source urdf: the file
model.urdf, the robot_description parameter, or else the /robot_description topic,
which the node waits for before it starts; robot_description.node_with_model).  A bad
URDF is one error line and exit status 2: the plant is a simulator, it has no safe
output to hold.  The arm's joints cannot change while it runs.

Publishes /joint_states (sensor_msgs/JointState: the arm's joints, position, velocity,
and the effort actually applied over the last period), ~/uncertainty (the true F at the
same state and stamp; with plant.engine mujoco the lumped uncertainty of
sim/mujoco_plant.py, published once the step from that state ran) and, when simulated
time is in use, /clock; takes effort commands
on /effort_controller/commands
(std_msgs/Float64MultiArray, one entry per joint in the configured order), clamped to
control.torque_limit.  The commands come serialized and their data is read from the
CDR bytes (wire.cdr_layout.multiarray_data; another encapsulation goes through rclpy's
deserialize_message), a fifth of the cost of rclpy's conversion to a Python message.
A non-finite, wrong-length or unreadable command is rejected and counted; the last
good one is held.

simulation.mode = lockstep: the state for t_k is published, and the plant advances one
period only when the command answering it arrives (after simulation.lockstep_timeout it
holds the last command and counts a miss).  realtime: the plant steps on a wall-clock
timer at simulation.control_rate and counts the periods whose command came too late;
after simulation.command_timeout without a good command it applies zero effort (torque
off, as a drive's watchdog does) until commands come again.
In both modes the stamps and /clock are the simulated time t_k = k / control_rate.

Diagnostics stay off the control path.  In lockstep every period publishes its
~/uncertainty.  In realtime ~/uncertainty goes out only for the periods k with k mod
simulation.realtime_diagnostics_decimation = 0 (0: never; the controller decimates its
~/internals by the same rule, so both pair by stamp).  /clock goes out in lockstep, and
in realtime only if the plant's use_sim_time parameter is true (a run whose other nodes
follow the simulated time; without it there is no /clock at all, and the nodes use wall
time), for the states t_k with k mod (control_rate / simulation.clock_rate) = 0: 100 Hz
by default, as Gazebo publishes its clock at publish_rate rather than the physics rate.
The trajectory generator sends what is due on those ticks (a window reaches a clock
period past the next window's tick; single points need a tick per point,
simulation.clock_rate 1000).  The
plant is the clock: it never listens to /clock itself.  In lockstep a state left
unanswered for CLOCK_REPEAT_S of wall time gets the newest tick again if /clock has
gained a subscriber since that tick went out: a generator whose /clock subscription
matched only after the ticks of its first window (DDS discovery can take longer than a
lockstep run needs to reach 0.1 s) would otherwise wait for a tick that only comes once
the plant moves on, while the plant waits for the command that needs its next window (a
stall of a lockstep_timeout per state, seen in 1 of 3 benchmark runs); it goes out
every CLOCK_REPEAT_S while the state waits.  With no new subscriber nothing is
repeated, so a slow step under load puts no second tick in a bag.  Joint
states, F and /clock are serialized once and then rewritten in place each period
(wire.cdr_layout.FixedLayout), a third of the cost of converting a Python message.
While simulation.paused is true the plant does not advance (nor start t_0).  t_0 comes
once simulation.wait_for_subscribers joint state subscribers and a command publisher
are matched, and each subscriber of its topics that the graph shows is matched too (at
most PEER_MATCH_TIMEOUT later): no first message is lost.

    python -m cnf_fuzzy_ros.ros.plant_node --ros-args --params-file config/paper.yaml
"""

import math
import sys
import time

from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.schema import clock_decimation, PLANT
from cnf_fuzzy_ros.ros.parameters import SchemaParameters
from cnf_fuzzy_ros.ros.robot_description import node_with_model
from cnf_fuzzy_ros.ros.transport import apply_thread_priority, PUBLISHER_QOS, QUIET
from cnf_fuzzy_ros.ros.transport import run_node, STATE_QOS
from cnf_fuzzy_ros.sim.mujoco_plant import plant_for
from cnf_fuzzy_ros.sim.plant import Diverged
from cnf_fuzzy_ros.wire.cdr_layout import FixedLayout, multiarray_data
from cnf_fuzzy_ros.wire.topic_contract import DIVERGED_EXIT, EFFORT_COMMANDS, JOINT_STATES
from cnf_fuzzy_ros.wire.topic_contract import split_ns
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

PEER_POLL_PERIOD = 0.01   # [s] how often the plant looks for its peers before t_0
PEER_MATCH_TIMEOUT = 3.0  # [s] wall time: at most this for every subscriber to match
CLOCK_REPEAT_S = 0.1      # [s] wall time: lockstep, an unanswered state gets its tick again


class PlantNode(Node):
    """The simulated arm (ArmPlant or MuJoCo, plant.engine), stepped from commands or a timer."""

    def __init__(self, **node_options):
        super().__init__(PLANT, **node_options)
        self.parameters = SchemaParameters(self, PLANT, self._rebuild)
        cfg = self.parameters.declare()
        apply_thread_priority(self, cfg['thread_priority'])
        self.plant = self._make_plant(cfg)
        self.joints = list(cfg['joints'])
        self.n_joints = len(self.joints)
        self.zero_command = (0.0,) * self.n_joints
        self.period = cfg.dt
        self._warm_up(cfg)
        self.mode = cfg['simulation.mode']
        self.period_ns = int(round(1e9 * self.period))
        # realtime: ~/uncertainty every N-th period (0: never); lockstep: every period
        self.decimation = cfg['simulation.realtime_diagnostics_decimation'] \
            if self.mode == 'realtime' else 1
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.publishes_clock = self.mode == 'lockstep' or self.sim_time
        # /clock for the states k with k mod clock_decimation = 0
        self.clock_decimation = clock_decimation(cfg['simulation.control_rate'],
                                                 cfg['simulation.clock_rate'])
        if self.sim_time:
            # the plant makes the simulated time: its own /clock would only come back as
            # one more callback per period (its timers run on the steady clock anyway)
            self._time_source.detach_node()
        self.stop_time = cfg['simulation.stop_time']
        self.wait_for_subscribers = cfg['simulation.wait_for_subscribers']
        self.paused = cfg['simulation.paused']
        self.answered_while_paused = False   # lockstep: advance on resume
        self.step_index = 0          # k of the last published state t_k
        self.command = self.zero_command   # last good command, held until the next one
        self.command_step = None     # k when it arrived; the command timeout arms then
        self.command_timeout_steps = self._timeout_steps(cfg)
        self.torque_off = False      # realtime: commands timed out; zero effort applied
        self.awaiting = False        # the last published state has no answer yet
        self.published_at = 0.0      # perf_counter() when it was published
        self.finished = False
        self.stats = {'periods': 0, 'answered': 0, 'missed': 0, 'rejected_commands': 0,
                      'command_timeouts': 0, 'latencies': []}

        self.state_publisher = self.create_publisher(
            JointState, JOINT_STATES.lstrip('/'), PUBLISHER_QOS, event_callbacks=QUIET)
        self.uncertainty_publisher = self.create_publisher(
            JointState, '~/uncertainty', PUBLISHER_QOS, event_callbacks=QUIET)
        self.clock_publisher = self.create_publisher(
            ClockMsg, '/clock', PUBLISHER_QOS, event_callbacks=QUIET) \
            if self.publishes_clock else None
        self.command_subscription = self.create_subscription(
            Float64MultiArray, EFFORT_COMMANDS.lstrip('/'), self.on_command, STATE_QOS,
            raw=True)
        self.publishers_before_start = tuple(
            publisher for publisher in (self.state_publisher, self.uncertainty_publisher,
                                        self.clock_publisher) if publisher is not None)
        self.connected_at = None   # time.monotonic() when the peers were first connected
        # The plant is the time source: its timers run on wall time whatever use_sim_time says.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.start_timer = self.create_timer(PEER_POLL_PERIOD, self.on_start_poll,
                                             clock=self.steady)
        self.step_timer = self.create_timer(self.period, self.on_tick, clock=self.steady,
                                            autostart=False)   # realtime; started at t_0
        self.timeout_timer = None
        self._make_timeout_timer(cfg['simulation.lockstep_timeout'])
        self.clock_audience = 0   # /clock subscribers matched when the newest tick went out
        self.clock_repeat_timer = self.create_timer(
            CLOCK_REPEAT_S, self.on_clock_repeat, clock=self.steady) \
            if self.mode == 'lockstep' and self.clock_publisher is not None else None
        self._make_layouts()
        self.clock_layout = FixedLayout.clock()
        clock = (f', /clock at {1.0 / (self.clock_decimation * self.period):g} Hz (every '
                 f'{self.clock_decimation}. period)' if self.publishes_clock else ', no /clock')
        diagnostics = ('~/uncertainty every period' if self.mode == 'lockstep'
                       else (f'~/uncertainty every {self.decimation}. period'
                             if self.decimation else 'no ~/uncertainty')) + clock
        self.get_logger().info(
            f'{self.mode} at {1.0 / self.period:g} Hz, arm {cfg.arm.source}, joints '
            f'{self.joints}, {diagnostics}; waiting for '
            f'{self.wait_for_subscribers} joint state subscriber(s) and a command publisher')

    def _make_layouts(self):
        """Serialize the joint state and F messages once, for the arm's joints."""
        self.state_layout = FixedLayout.joint_state(self.joints)
        self.uncertainty_layout = FixedLayout.joint_state(self.joints, position=False,
                                                          velocity=False)

    def _make_plant(self, cfg, log=None):
        """Return the plant of plant.engine (mujoco_plant.plant_for); MuJoCo's info to ``log``."""
        plant = plant_for(cfg, cfg.model, FrictionDisturbance.from_config(cfg, cfg.n_joints),
                          log=log or self.get_logger().info)
        # MuJoCo's true F is the lumped uncertainty of a step, known once the step ran
        self.lumped = hasattr(plant, 'last_uncertainty')
        return plant

    def _warm_up(self, cfg):
        """
        Step a spare plant once, so that the first real step is as fast as the others.

        A URDF arm's first step loads its compiled kernels (Numba, sim/plant.py): half a
        second here, which at t_0 would be a late realtime period or a stalled lockstep.
        """
        try:
            self._make_plant(cfg, log=lambda line: None).step(self.zero_command, self.period)
        except Diverged:
            pass   # the real one will say so at its first step

    def _timeout_steps(self, cfg):
        """simulation.command_timeout in periods (0: never)."""
        timeout = cfg['simulation.command_timeout']
        return max(1, int(math.ceil(timeout / self.period - 1e-9))) if timeout > 0.0 else 0

    def _make_timeout_timer(self, timeout):
        if self.timeout_timer is not None:
            self.destroy_timer(self.timeout_timer)
            self.timeout_timer = None
        if self.mode == 'lockstep':
            self.timeout_timer = self.create_timer(timeout, self.on_timeout, clock=self.steady,
                                                   autostart=False)

    def _rebuild(self, cfg):
        """Apply accepted runtime parameters: a new plant carrying over state and time."""
        if cfg.n_joints != self.n_joints or (not cfg.arm.is_paper
                                             and list(cfg.joints) != self.joints):
            raise ValueError(f'the arm would have the joints {list(cfg.joints)}; while the '
                             f'plant runs they stay {self.joints}')
        plant = self._make_plant(cfg)
        plant.state, plant.time, plant.applied = self.plant.state, self.plant.time, \
            self.plant.applied
        self.plant = plant
        self.joints = list(cfg['joints'])
        self._make_layouts()
        self.stop_time = cfg['simulation.stop_time']
        self.wait_for_subscribers = cfg['simulation.wait_for_subscribers']
        self.command_timeout_steps = self._timeout_steps(cfg)
        if cfg['simulation.paused'] != self.paused:
            self.paused = cfg['simulation.paused']
            self.get_logger().info(('paused' if self.paused else 'resumed')
                                   + f' at t = {self.step_index * self.period:.4f} s')
            if not self.paused and self.answered_while_paused:
                self.answered_while_paused = False
                self.advance()
        if cfg['simulation.lockstep_timeout'] != self.parameters.config[
                'simulation.lockstep_timeout']:
            self._make_timeout_timer(cfg['simulation.lockstep_timeout'])
            if self.awaiting:
                self.timeout_timer.reset()

    def on_start_poll(self):
        """Before t_0: start once the controller side is connected (and not paused)."""
        if self.start_timer is None:
            return   # a tick the events executor had queued before the timer was destroyed
        if (self.paused or self.state_publisher.get_subscription_count()
                < self.wait_for_subscribers
                or self.command_subscription.get_publisher_count() < 1):
            self.connected_at = None
            return
        # Every subscription the graph shows should be matched by the publisher too, or
        # its first messages are lost (it sees the plant before the plant sees it); one
        # that never matches (incompatible QoS) delays t_0 by PEER_MATCH_TIMEOUT at most.
        now = time.monotonic()
        self.connected_at = self.connected_at or now
        if now - self.connected_at < PEER_MATCH_TIMEOUT and not all(
                publisher.get_subscription_count() >= self.count_subscribers(
                    publisher.topic_name) for publisher in self.publishers_before_start):
            return
        self.destroy_timer(self.start_timer)
        self.start_timer = None
        self.get_logger().info('peers connected; t = 0')
        if self.mode == 'realtime':
            self.step_timer.reset()
        self.publish_state()

    def on_command(self, raw):
        """Read a serialized command's data from its bytes, then take it (take_command)."""
        try:
            data = multiarray_data(raw)
            if data is None:   # not little-endian CDR: rclpy reads any other
                data = tuple(deserialize_message(raw, Float64MultiArray).data)
        except Exception as error:   # ValueError, or rclpy's RMWError
            self._reject(f'an unreadable command ({error})')
            return
        self.take_command(data)

    def _reject(self, what):
        self.stats['rejected_commands'] += 1
        self.get_logger().warn(
            f'rejected {what}: need {len(self.joints)} finite entries (joints '
            f'{self.joints}); holding {list(self.command)} '
            f"({self.stats['rejected_commands']} rejected so far)", throttle_duration_sec=1.0)

    def take_command(self, data):
        """Store a good command (a sequence of floats); in lockstep it answers the state."""
        if len(data) != self.n_joints or not all(math.isfinite(v) for v in data):
            self._reject(f'command {list(data)}')
            return
        self.command = (data[0], data[1]) if self.n_joints == 2 else tuple(data)
        if self.command_step is None:
            self.get_logger().info(
                f'first command at t = {self.step_index * self.period:.4f} s; applying it')
        self.command_step = self.step_index
        if self.torque_off:
            self.torque_off = False
            self.get_logger().info(
                f'commands again at t = {self.step_index * self.period:.4f} s; applying them')
        if not self.awaiting:
            return
        self.awaiting = False
        self.stats['answered'] += 1
        self.stats['latencies'].append(time.perf_counter() - self.published_at)
        if self.mode == 'lockstep':
            if self.paused:
                self.answered_while_paused = True
            else:
                self.advance()

    def on_timeout(self):
        """Lockstep: no answer within the timeout; hold the last command and go on."""
        if not self.awaiting or self.paused:
            return
        self.stats['missed'] += 1
        self.get_logger().warn(
            f'no command for t = {self.step_index * self.period:.4f} s within the lockstep '
            f"timeout; holding {list(self.command)} ({self.stats['missed']} missed)",
            throttle_duration_sec=1.0)
        self.awaiting = False
        self.advance()

    def on_clock_repeat(self):
        """Lockstep: publish the newest /clock tick again for a state waiting too long."""
        if not self.awaiting or self.paused or self.finished \
                or time.perf_counter() - self.published_at < CLOCK_REPEAT_S:
            return
        if self.clock_publisher.get_subscription_count() <= self.clock_audience:
            return   # every subscriber was there for the tick
        # again each period while the state waits: the newcomer's side of the match may
        # come after this publisher's (a sample it then drops)
        tick = self.step_index - self.step_index % self.clock_decimation
        self.clock_publisher.publish(self.clock_layout.pack(*split_ns(tick * self.period_ns)))
        self.get_logger().info(
            f'lockstep: the state at t = {self.step_index * self.period:.4f} s waits for its '
            f'command; /clock at {tick * self.period:.4f} s again (for a node that joined '
            'after that tick)', throttle_duration_sec=5.0)

    def on_tick(self):
        """Realtime: one period of wall time has passed; step with what arrived."""
        if self.paused:
            return
        if self.awaiting:
            self.stats['missed'] += 1
            self.awaiting = False
        if (self.command_timeout_steps and not self.torque_off and self.command_step is not None
                and self.step_index - self.command_step >= self.command_timeout_steps):
            self.torque_off = True
            self.stats['command_timeouts'] += 1
            self.get_logger().warn(
                f'no command since t = {self.command_step * self.period:.4f} s '
                f'(simulation.command_timeout); applying zero effort until the next one')
            self.command = self.zero_command
        self.advance()

    def advance(self):
        """Hold the current command over one period, then publish the new state."""
        if self.finished:
            return
        try:
            self.plant.step(self.command, self.period)
        except Diverged as error:
            self.get_logger().error(f'the arm diverged at t = {error.time:.4f} s: '
                                    f'{error.reason}; stopping')
            raise SystemExit(DIVERGED_EXIT)
        if self.lumped:
            self.publish_lumped_uncertainty(self.step_index)
        self.step_index += 1
        self.stats['periods'] += 1
        self.publish_state()

    def publish_state(self):
        """Publish the joint state for t_k (what the controller waits for), then F and /clock."""
        k = self.step_index
        t = k * self.period
        if self.stop_time > 0.0 and t >= self.stop_time - 0.5 * self.period:
            self.finish()
            return
        sec, nanosec = split_ns(k * self.period_ns)
        plant = self.plant
        with_f = self.decimation and not k % self.decimation and not self.lumped
        if self.n_joints == 2:   # the paper arm at 1 kHz: the scalar path
            q1, q2, w1, w2 = state = plant.state
            position, velocity = state[:2], state[2:]
            true_f = plant.uncertainty.torque(t, q1, q2, w1, w2) if with_f else None
        else:
            position, velocity = plant.position, plant.velocity
            true_f = plant.uncertainty.joint_torque(t, position, velocity) if with_f else None
        self.awaiting = True
        self.published_at = time.perf_counter()
        self.state_publisher.publish(self.state_layout.pack(
            sec, nanosec, position, velocity, plant.applied))
        if with_f:
            self.uncertainty_publisher.publish(self.uncertainty_layout.pack(
                sec, nanosec, (), (), true_f))
        if self.clock_publisher is not None and not k % self.clock_decimation:
            self.clock_publisher.publish(self.clock_layout.pack(sec, nanosec))
            if self.clock_repeat_timer is not None:
                # who heard this tick (on_clock_repeat sends it again to a newcomer)
                self.clock_audience = self.clock_publisher.get_subscription_count()
        if self.timeout_timer is not None:
            self.timeout_timer.reset()

    def publish_lumped_uncertainty(self, k):
        """
        Publish MuJoCo's ~/uncertainty for t_k once the step from t_k ran (the same decimation).

        The lumped uncertainty of sim/mujoco_plant.py needs MuJoCo's acceleration under
        the effort applied from t_k, so it goes out after the command for t_k, stamped t_k.
        """
        if not self.decimation or k % self.decimation:
            return
        sec, nanosec = split_ns(k * self.period_ns)
        self.uncertainty_publisher.publish(self.uncertainty_layout.pack(
            sec, nanosec, (), (), self.plant.last_uncertainty().tolist()))

    def finish(self):
        """simulation.stop_time reached: publish nothing more, keep answering services."""
        self.finished = True
        self.awaiting = False
        self.step_timer.cancel()
        if self.timeout_timer is not None:
            self.timeout_timer.cancel()
        self.get_logger().info(f'stop time {self.stop_time:g} s reached; {self.summary()}')

    def summary(self):
        """One line of counts: periods, answered, missed and rejected commands."""
        s = self.stats
        return (f"{s['periods']} periods, {s['answered']} answered, {s['missed']} missed, "
                f"{s['rejected_commands']} rejected commands, "
                f"{s['command_timeouts']} command timeouts")


def _log_summary(node, executor):
    if not node.finished and node.context.ok():
        node.get_logger().info(node.summary())


def main(args=None):
    return run_node(lambda: node_with_model(PlantNode, PLANT), PLANT, args,
                    on_exit=_log_summary)


if __name__ == '__main__':
    sys.exit(main())
