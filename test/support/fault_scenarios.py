"""
Fault-injection scenarios of the closed loop over DDS, for the tests and the README.

    python test/support/fault_scenarios.py --out docs/faults [--duration 8] [--only clean,drop10]
        [--arm ur5e]

Every scenario starts the nodes as processes on one isolated ROS domain (localhost
discovery only, see ros_isolation), in realtime mode (drops and delays make lockstep
meaningless), records the run with bag_recorder (the topic contract plus /diagnostics)
and reads the bag back:

- ``clean``: plant_sim (realtime) -> cnf_controller, the reference from
  trajectory_generator on the simulated clock;
- ``driver``: test/support/driver_standin.py instead of plant_sim (joint_state_broadcaster-shaped
  messages: joints in another order plus an extra joint with NaN velocity and effort,
  wall-clock stamps);
- ``drop10``, ``delay2ms``, ``dup_reorder``: test/support/fault_relay.py between the plant and the
  controller (the controller's joint_states remapped to the relay's output);
- ``restarts``: plant_sim killed (SIGKILL) and restarted, later the controller killed and
  restarted with the theta-hat it saved periodically (adaptive.save_period);
- ``garbage``: the controller alone, fed by an in-process publisher that mixes valid
  states and references with NaN, wrong sizes, empty messages and absurd values.

Each scenario runs on one arm (:data:`ARMS`): the paper's, or the UR5e from its URDF.
On a URDF arm the loop also runs a /robot_description publisher (as
robot_state_publisher would beside a real driver), and the plant, the trajectory
generator and the controller run with ``model.source: urdf`` and take the URDF from the
topic, every parameter at the arm's default but one: the controller's watchdog holds
gravity instead of zero effort (a heavy arm falls under zero effort); the stand-in
driver reads the file.

The RMS error per joint is taken over the controller's steps, e = q - q_d of each
step's joint state (as the plant published it) and its reference.  Every effort command
in a bag is checked: finite and within control.torque_limit.  ``--out`` writes
results.json, table.md, the analysis of the bags (cnf_fuzzy_ros.apps.analyze: figures and
report.md) and restarts.png.
"""

import argparse
import json
import math
import os
from pathlib import Path
import re
import shutil
import signal
import sys
import time

from cnf_fuzzy_ros.bags.writer import recorder_command
from cnf_fuzzy_ros.evaluation.metrics import RunSeries
from cnf_fuzzy_ros.params.parameter_files import SOURCE_ROOT
from cnf_fuzzy_ros.report.figures import draw_figures
from cnf_fuzzy_ros.wire.topic_contract import CONTROLLER_INTERNALS, DIAGNOSTICS, EFFORT_COMMANDS
from cnf_fuzzy_ros.wire.topic_contract import internals_index, joint_fields
from diagnostic_msgs.msg import DiagnosticArray
from driver_standin import arm_config, broadcast_order
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
import ros_isolation
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

SUPPORT_DIR = Path(__file__).resolve().parent
REPO = SUPPORT_DIR.parents[1]
PYTHON = sys.executable
#: What the checks and figures need: the controller's internals (each step's state
#: stamp, e, q_d, qdot_d, tau, theta norm), the commands and the diagnostics.  Nothing
#: more: on two cores every 1 kHz topic the recorder takes is CPU the realtime loop
#: does not get (q = e + q_d is in the internals).
RECORDED_TOPICS = [CONTROLLER_INTERNALS, EFFORT_COMMANDS, DIAGNOSTICS]
START_TIMEOUT_S = 30.0


class Arm:
    """The arm of a scenario: its URDF (None: the paper's arm), joints and torque limits."""

    def __init__(self, name, urdf=None):
        self.name, self.urdf = name, urdf
        self.cfg = arm_config(urdf)
        self.joints = tuple(self.cfg.joints)
        self.n_joints = len(self.joints)
        self.torque_limit = tuple(self.cfg['control.torque_limit'])
        # theta(0): every joint's column starts at fuzzy.theta_initial
        self.theta0_norm = float(np.linalg.norm(self.cfg['fuzzy.theta_initial'])
                                 * np.sqrt(self.n_joints))

    def node_args(self):
        """ROS arguments that put a node on this arm (the URDF from /robot_description)."""
        return [] if self.urdf is None else ['-p', 'model.source:=urdf']

    def controller_args(self):
        """Return the controller's ROS arguments: node_args, and on a URDF arm gravity hold."""
        # (zero effort drops a heavy arm: a watchdog engagement on a loaded machine would
        # start a transient that outlasts the RMS window; the paper arm keeps the default)
        return self.node_args() + ([] if self.urdf is None else
                                   ['-p', 'watchdog.safe_output:=gravity'])

    def suffix(self):
        """Return '' for the paper arm, '_<name>' for another (result and bag names)."""
        return '' if self.urdf is None else f'_{self.name}'


ARMS = {'paper': Arm('paper'),
        'ur5e': Arm('ur5e', os.path.join(SOURCE_ROOT, 'config', 'robots', 'ur5e.urdf'))}
PAPER = ARMS['paper']
TORQUE_LIMIT = PAPER.torque_limit
THETA0_NORM = PAPER.theta0_norm
#: [Hz] control rate of the fault runs: one the machine sustains while the five processes
#: of a scenario (recorder, plant, reference, relay, controller) share two cores with
#: other jobs.  Measured here with two CPU hogs running: at 500 Hz the dup_reorder run
#: made 58 % of its steps and the watchdog engaged 5 times (joint 1 RMS 0.22 rad); at
#: 250 Hz 91 %, no engagement, 0.157 / 0.423 rad.  The law itself hardly depends on the
#: rate: its RMS error offline over the same window is 0.134 / 0.421 rad at 1 kHz,
#: 0.134 / 0.422 at 500 Hz, 0.107 / 0.410 at 250 Hz.
DEFAULT_RATE = RATE = 250.0
#: [s] after the controller's first command before the RMS window opens.  DDS discovery
#: under load can take seconds, during which the plant runs with zero torque; the
#: window starts once the loop has caught up, so every scenario is judged alike.
SETTLE_S = 2.0
FIRST_COMMAND = 'first command'
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
DISTURBED = {
    'drop10': ['--drop', '0.1'],
    'delay2ms': ['--delay-max', '0.002'],
    'dup_reorder': ['--duplicate', '0.1', '--reorder', '0.1'],
}
SCENARIOS = ('clean', 'driver', *DISTURBED, 'restarts', 'garbage')
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
FIGURES_WITHOUT_F = ('uncertainty_estimate', 'compensation_error')


def node_argv(module, *ros_args):
    """Return the argv that runs a node module of the package with ROS arguments."""
    return [PYTHON, '-m', f'cnf_fuzzy_ros.ros.{module}', '--ros-args', *ros_args]


def wait_for_log(spawn, proc, text, timeout=START_TIMEOUT_S):
    """Wait until ``text`` is in the process log (ros_isolation.wait_for_log)."""
    ros_isolation.wait_for_log(spawn, proc, text, timeout)


def stop(spawn, proc, timeout=20.0):
    """SIGINT one process and wait for it; return its exit code."""
    spawn.stop(proc, signal.SIGINT)
    return proc.wait(timeout=timeout)


class Loop:
    """The processes of one scenario: recorder, reference, controller, plant or driver."""

    def __init__(self, spawn, env, workdir, name, arm=PAPER):
        self.spawn, self.env = spawn, env
        self.arm = arm
        self.workdir = Path(workdir)
        self.bag = self.workdir / name
        if self.bag.exists():
            shutil.rmtree(self.bag)
        self.theta_file = self.workdir / f'{name}_theta.json'
        if self.theta_file.exists():
            self.theta_file.unlink()
        self.recorder = self.controller = self.plant = self.trajectory = self.relay = None
        self.description = None
        self.events = []   # (label, time.time_ns())
        self.starting = []   # (process, its start-up line) not waited for yet
        if arm.urdf is not None:
            self.start_description(wait=False)

    def event(self, label):
        """Record the wall-clock time of a kill or restart, for the figures and checks."""
        self.events.append((label, time.time_ns()))

    def start_description(self, wait=True):
        """Latch the arm's URDF on /robot_description, as robot_state_publisher does."""
        self.description = self.spawn(
            [PYTHON, '-m', 'cnf_fuzzy_ros.ros.robot_description', self.arm.urdf], self.env,
            cwd=str(REPO))
        self.started(self.description, 'published', wait)

    def started(self, proc, text, wait):
        """Wait for ``text`` in the log of ``proc`` now, or (``wait`` False) in wait_started."""
        if wait:
            wait_for_log(self.spawn, proc, text)
        else:
            self.starting.append((proc, text))
        return proc

    def wait_started(self):
        """
        Wait for the start-up line of every process started with ``wait`` False.

        The processes of a scenario start together: one after the other, each waited for,
        they took 15-18 s per scenario on the loaded two-core machine, mostly Python and
        rclpy start-up.  The order they come up in does not matter: the plant sets t = 0
        once the controller is connected, the controller answers only states that have a
        reference, and the RMS window opens SETTLE_S after its first command.
        """
        for proc, text in self.starting:
            wait_for_log(self.spawn, proc, text)
        self.starting = []

    def start_recorder(self, wait=True):
        self.recorder = self.spawn(recorder_command(self.bag, topics=RECORDED_TOPICS),
                                   self.env, cwd=str(REPO))
        self.started(self.recorder, 'recording', wait)

    def start_trajectory(self, sim_time, wait=True):
        self.trajectory = self.spawn(node_argv(
            'trajectory_node', '-p', f'use_sim_time:={str(sim_time).lower()}',
            '-p', f'reference.publish_rate:={RATE}', *self.arm.node_args()), self.env,
            cwd=str(REPO))
        self.started(self.trajectory, 'reference for', wait)

    def controller_argv(self, sim_time, extra=()):
        return node_argv('controller_node', '-p', 'simulation.mode:=realtime',
                         '-p', f'simulation.control_rate:={RATE}',
                         # every step's internals: the fault checks read the steps
                         '-p', 'simulation.realtime_diagnostics_decimation:=1',
                         '-p', f'use_sim_time:={str(sim_time).lower()}',
                         '-p', f'adaptive.theta_file:={self.theta_file}',
                         '-p', 'adaptive.save_period:=0.25', *self.arm.controller_args(),
                         *extra)

    def start_controller(self, sim_time, extra=(), wait_for='watchdog', wait=True):
        self.controller = self.spawn(self.controller_argv(sim_time, extra), self.env,
                                     cwd=str(REPO))
        # as ros2_control's spawner: configure (again while a URDF is still to come on
        # /robot_description), then activate; the console script, beside the controller
        self.spawn([PYTHON, '-m', 'cnf_fuzzy_ros.ros.lifecycle_client', '/cnf_controller',
                    'configure', 'activate', '--retry-configure', str(START_TIMEOUT_S)],
                   self.env, cwd=str(REPO))
        return self.started(self.controller, wait_for, wait)

    def start_plant(self, wait=True):
        """
        Start plant_sim; it sets t = 0 once the controller is connected.

        Start it before the reference and the controller (``wait`` False, then
        :meth:`wait_for_plant_start`): the trajectory node then already knows the
        /clock publisher when t = 0 comes (discovery can take seconds on a busy machine).
        """
        # use_sim_time: the plant publishes /clock, which the reference and controller follow
        self.plant = self.spawn(node_argv(
            'plant_node', '-p', 'simulation.mode:=realtime', '-p', 'use_sim_time:=true',
            '-p', f'simulation.control_rate:={RATE}',
            # /clock every period: simulation.clock_rate must divide the control rate
            '-p', f'simulation.clock_rate:={RATE}', *self.arm.node_args()), self.env,
            cwd=str(REPO))
        if wait:
            self.wait_for_plant_start()
        return self.plant

    def wait_for_plant_start(self):
        wait_for_log(self.spawn, self.plant, 'peers connected')

    def start_driver(self):
        urdf = ['--urdf', self.arm.urdf] if self.arm.urdf else []
        self.plant = self.spawn([PYTHON, str(SUPPORT_DIR / 'driver_standin.py'), '--rate',
                                 str(RATE), *urdf], self.env, cwd=str(REPO))
        return self.plant

    def start_relay(self, fault_args, seed=1):
        self.relay = self.spawn([PYTHON, str(SUPPORT_DIR / 'fault_relay.py'), *fault_args,
                                 '--seed', str(seed), '--ros-args',
                                 '-r', 'joint_states_in:=/joint_states',
                                 '-r', 'joint_states_out:=/joint_states_faulty'], self.env,
                                cwd=str(REPO))

    def run_window(self, duration):
        """Wait for the controller's first command, then for the settle time and the run."""
        wait_for_log(self.spawn, self.controller, FIRST_COMMAND)
        time.sleep(SETTLE_S + duration + 0.2)
        if self.plant.poll() is not None:
            raise RuntimeError(f'the plant exited:\n{self.spawn.read_log(self.plant)}')

    def finish(self):
        """Stop the controller (zero effort, theta saved), then the recorder, the rest."""
        logs = {}
        if self.controller is not None and self.controller.poll() is None:
            stop(self.spawn, self.controller)
        if self.controller is not None:
            logs['controller'] = self.spawn.read_log(self.controller)
        time.sleep(0.3)   # let the recorder take the last commands and diagnostics
        if stop(self.spawn, self.recorder) != 0:
            raise RuntimeError(f'recorder failed:\n{self.spawn.read_log(self.recorder)}')
        if self.relay is not None:
            stop(self.spawn, self.relay)
            logs['relay'] = self.spawn.read_log(self.relay)
        return logs


# -- reading a scenario's bag ---------------------------------------------------------
def bag_messages(bag, topics):
    """Return {topic: [(receive time ns, message)]} of the given topics, deserialized."""
    out = {topic: [] for topic in topics}
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic in out]
        for connection, timestamp, raw in reader.messages(connections):
            message = _TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            out[connection.topic].append((timestamp, message))
    return out


def check_commands(data, limit=TORQUE_LIMIT):
    """
    Return the command checks: count, non-finite, over the limit, max |tau| per joint.

    A controller without a model is not configured and sends nothing (a managed node);
    leading all-zero commands of another size, as an older controller sent before its
    model, would be counted in 'zero_before_model' (none are expected); any other
    command whose size is not one per joint is a failure ('sizes' lists the sizes of the
    rest).
    """
    n = len(limit)
    lead = 0
    while lead < len(data) and len(data[lead]) != n and not any(data[lead]):
        lead += 1
    rest = data[lead:]
    sizes = {len(d) for d in rest}
    finite = [d for d in rest if all(math.isfinite(v) for v in d)]
    over = [d for d in finite if len(d) != n
            or any(abs(v) > lim + 1e-9 for v, lim in zip(d, limit))]
    peak = np.abs(np.array(finite)).max(axis=0).tolist() if finite and sizes == {n} \
        else [0.0] * n
    return {'commands': len(data), 'zero_before_model': lead, 'sizes': sorted(sizes),
            'non_finite': len(rest) - len(finite), 'over_limit': len(over),
            'max_abs_command': peak, 'torque_limit': list(limit)}


def diagnostics_timeline(messages):
    """Return [(receive ns, level name, message, {key: value})] of the watchdog status."""
    rows = []
    for timestamp, array in messages:
        for status in array.status:
            if 'input watchdog' not in status.name:
                continue
            level = status.level if isinstance(status.level, int) else status.level[0]
            rows.append((timestamp, LEVELS.get(int(level), str(level)), status.message,
                         {kv.key: kv.value for kv in status.values}))
    return rows


def rms(errors, n_joints=2):
    """Return the RMS per column of an (N, n) array, as a list."""
    errors = np.asarray(errors, dtype=float).reshape(-1, n_joints)
    return np.sqrt(np.mean(errors ** 2, axis=0)).tolist() if len(errors) \
        else [None] * n_joints


def median_abs(errors, n_joints=2):
    """Return the median of |e| per column of an (N, n) array, as a list."""
    errors = np.asarray(errors, dtype=float).reshape(-1, n_joints)
    return np.median(np.abs(errors), axis=0).tolist() if len(errors) else [None] * n_joints


def series_from_internals(rows, start=0.0, n_joints=2):
    """
    Return a RunSeries of the controller's steps from internals rows alone (n joints).

    q = e + q_d and qdot = edot + qdot_d of each step; t is the step's state stamp minus
    ``start`` [s].  The true F is not recorded: uncertainty and compensation are zeros.
    """
    ix = internals_index(n_joints)
    data = np.array(rows, dtype=float).reshape(-1, len(ix))

    def cols(group):
        return data[:, [ix[name] for name in joint_fields(group, n_joints)]]

    stamps = data[:, ix['state_stamp_sec']] + 1e-9 * data[:, ix['state_stamp_nanosec']]
    zeros = np.zeros((len(data), n_joints))
    return RunSeries(
        t=stamps - start,
        q=cols('e') + cols('q_ref'), qdot=cols('edot') + cols('qdot_ref'),
        q_ref=cols('q_ref'), qdot_ref=cols('qdot_ref'),
        tau=cols('tau'), uncertainty=zeros, compensation=zeros,
        theta_norm=data[:, ix['theta_norm']], rho=cols('rho'),
        accel_saturated=cols('accel_saturated') > 0.5,
        torque_saturated=cols('torque_saturated') > 0.5)


def summarise(bag, duration, logs, arm=PAPER):
    """Everything the tests and the table need from one recorded scenario."""
    messages = bag_messages(bag, [CONTROLLER_INTERNALS, EFFORT_COMMANDS, DIAGNOSTICS])
    # the window is on the state stamps, from the controller's first command (the
    # recorder may discover the controller later than the plant does)
    found = re.search(r'first command, for the joint state at ([0-9.]+) s', logs['controller'])
    n = arm.n_joints
    series = series_from_internals([m.data for _, m in messages[CONTROLLER_INTERNALS]],
                                   float(found.group(1)), n)
    keep = (series.t >= SETTLE_S) & (series.t < SETTLE_S + duration)
    result = {'rms_error': rms(series.error[keep], n), 'steps': int(keep.sum()),
              'median_abs_error': median_abs(series.error[keep], n),
              'first_command_s': float(found.group(1)), 'series': series,
              'arm': arm.name, 'joints': list(arm.joints)}
    result.update(check_commands([tuple(m.data) for _, m in messages[EFFORT_COMMANDS]],
                                 arm.torque_limit))
    timeline = diagnostics_timeline(messages[DIAGNOSTICS])
    result['diagnostics'] = [(t, level, text) for t, level, text, _ in timeline]
    result['rejected'] = {k: int(v) for k, v in (timeline[-1][3] if timeline else {}).items()
                          if k.startswith('rejected')}
    # the watchdog engages when the plant stops at the end of the run: count the ERROR
    # reports while joint states still came
    last_state = max((t for t, _ in messages[CONTROLLER_INTERNALS]), default=0)
    result['engagements'] = sum(1 for t, level, _ in result['diagnostics']
                                if level == 'ERROR' and t < last_state)
    result['bag'] = str(bag)
    result['logs'] = logs
    if 'relay' in logs:
        lines = [line for line in logs['relay'].splitlines() if line.startswith('{')]
        result['relay_counts'] = json.loads(lines[-1]) if lines else None
    return result


# -- scenarios ----------------------------------------------------------------------------
def run_clean(spawn, env, workdir, duration, name='clean', arm=PAPER):
    """Run plant_sim in realtime without faults: the reference run."""
    loop = Loop(spawn, env, workdir, name + arm.suffix(), arm)
    loop.start_recorder(wait=False)
    loop.start_plant(wait=False)
    loop.start_trajectory(sim_time=True, wait=False)
    loop.start_controller(sim_time=True, wait=False)
    loop.wait_started()
    loop.run_window(duration)
    return summarise(loop.bag, duration, loop.finish(), arm)


def run_driver(spawn, env, workdir, duration, arm=PAPER):
    """Run the loop on the joint_state_broadcaster-shaped stand-in driver."""
    loop = Loop(spawn, env, workdir, 'driver' + arm.suffix(), arm)
    loop.start_recorder(wait=False)
    loop.start_trajectory(sim_time=False, wait=False)
    loop.start_driver()
    loop.start_controller(sim_time=False, wait=False)
    loop.wait_started()
    loop.run_window(duration)
    logs = loop.finish()
    stop(spawn, loop.plant)
    logs['driver'] = spawn.read_log(loop.plant)
    return summarise(loop.bag, duration, logs, arm)


def run_disturbed(spawn, env, workdir, duration, name, arm=PAPER):
    """Run the loop with the fault relay between the plant and the controller."""
    loop = Loop(spawn, env, workdir, name + arm.suffix(), arm)
    loop.start_recorder(wait=False)
    loop.start_plant(wait=False)
    loop.start_trajectory(sim_time=True, wait=False)
    loop.start_relay(DISTURBED[name])
    loop.start_controller(sim_time=True, extra=['-r', 'joint_states:=/joint_states_faulty'],
                          wait=False)
    loop.wait_started()
    loop.run_window(duration)
    return summarise(loop.bag, duration, loop.finish(), arm)


def run_restarts(spawn, env, workdir, phase=4.0, outage=1.0, recovery=5.0):
    """Kill and restart the plant, then the controller (theta from its periodic save)."""
    loop = Loop(spawn, env, workdir, 'restarts')
    loop.start_recorder(wait=False)
    loop.start_plant(wait=False)
    loop.start_trajectory(sim_time=True, wait=False)
    first = loop.start_controller(sim_time=True, wait=False)
    loop.wait_started()
    wait_for_log(spawn, first, FIRST_COMMAND)
    time.sleep(SETTLE_S)   # the recorder has found the controller; the transient is over
    loop.event('start')
    time.sleep(phase)
    spawn.stop(loop.plant, signal.SIGKILL)
    loop.event('plant killed')
    loop.plant.wait()
    time.sleep(outage)
    loop.event('plant restarted')   # the new process is started now; it takes ~1 s to come up
    second_plant = loop.start_plant()
    found = re.search(r'\[(\d+\.\d+)\] \[plant_sim\]: peers connected',
                      spawn.read_log(second_plant))
    loop.events.append(('plant up', int(round(float(found.group(1)) * 1e9))))
    # the running controller's command writer may discover the new plant's reader
    # seconds after the plant saw the writer (DDS matching on a loaded machine; 5 s were
    # not always enough here): the window starts once the plant applies its commands
    wait_for_log(spawn, second_plant, 'first command at t =')
    time.sleep(recovery)
    spawn.stop(first, signal.SIGKILL)
    loop.event('controller killed')
    first.wait()
    saved = json.loads(loop.theta_file.read_text())
    second = loop.start_controller(sim_time=True, wait_for='theta loaded')
    loop.event('controller restarted')
    wait_for_log(spawn, second, FIRST_COMMAND)
    # the plant may discover the new controller's participant seconds after the controller
    # sent its first command (DDS matching on a loaded machine): the recovery window
    # starts once the plant applies commands again, as the test then checks
    wait_for_log(spawn, second_plant, 'commands again at t =')
    loop.event('controller stepping')
    time.sleep(recovery)
    loop.event('end')
    logs = loop.finish()
    logs['first_controller'] = spawn.read_log(first)
    logs['second_controller'] = spawn.read_log(second)
    logs['second_plant'] = spawn.read_log(second_plant)
    return restart_summary(loop, saved, logs)


def restart_summary(loop, saved, logs):
    """Read the restart bag by receive time (the restarted plant's stamps begin at 0)."""
    messages = bag_messages(loop.bag, [EFFORT_COMMANDS, DIAGNOSTICS, CONTROLLER_INTERNALS])
    result = check_commands([tuple(m.data) for _, m in messages[EFFORT_COMMANDS]])
    events = dict(loop.events)
    ix = internals_index(2)   # (the paper arm's scenario)
    rows = [(t, m.data[ix['e1']], m.data[ix['e2']], m.data[ix['theta_norm']],
             m.data[ix['tau1']], m.data[ix['tau2']]) for t, m in messages[CONTROLLER_INTERNALS]]
    internals = np.array(rows, dtype=float).reshape(-1, 6)
    timeline = diagnostics_timeline(messages[DIAGNOSTICS])

    def window(start, end):
        keep = (internals[:, 0] >= events[start]) & (internals[:, 0] < events[end])
        return internals[keep]

    kill, back = events['plant killed'], events['plant restarted']
    engaged = [t for t, level, _, _ in timeline if level == 'ERROR' and t >= kill]
    released = [t for t, level, _, _ in timeline if level != 'ERROR' and engaged
                and t > engaged[0]]
    after_plant = window('plant restarted', 'controller killed')
    after_controller = window('controller stepping', 'end')
    saved_norm = float(np.linalg.norm(saved['theta']))
    commands = [(t, tuple(m.data)) for t, m in messages[EFFORT_COMMANDS]]
    outage_commands = [c for t, c in commands if engaged and engaged[0] <= t < (
        released[0] if released else back)]
    second_rows = window('controller restarted', 'end')
    result.update({
        'events_s': {label: (t - events['start']) / 1e9 for label, t in loop.events},
        'engaged_after_kill_s': (engaged[0] - kill) / 1e9 if engaged else None,
        'released_after_restart_s': (released[0] - back) / 1e9 if released else None,
        'released_after_plant_up_s': (released[0] - events['plant up']) / 1e9 if released
        else None,
        'outage_commands': len(outage_commands),
        'outage_commands_zero': all(c == (0.0, 0.0) for c in outage_commands),
        'rms_first_phase': rms(window('start', 'plant killed')[:, 1:3]),
        'rms_after_plant_restart': rms(after_plant[:, 1:3]),
        'rms_after_controller_restart': rms(after_controller[:, 1:3]),
        'rms_last_2s_of_each_phase': [
            rms(w[w[:, 0] >= w[-1, 0] - 2e9][:, 1:3]) if len(w) else [None, None]
            for w in (window('start', 'plant killed'), after_plant, after_controller)],
        'steps_last_2s_of_each_phase': [
            int((w[:, 0] >= w[-1, 0] - 2e9).sum()) if len(w) else 0
            for w in (window('start', 'plant killed'), after_plant, after_controller)],
        'theta_norm_before_controller_kill': float(after_plant[-1, 3]) if len(
            after_plant) else None,
        'theta_norm_saved': saved_norm,
        'theta_norm_after_restart': float(second_rows[0, 3]) if len(second_rows) else None,
        'theta0_norm': THETA0_NORM,
        'diagnostics': [((t - events['start']) / 1e9, level, text)
                        for t, level, text, _ in timeline],
        'bag': str(loop.bag), 'logs': logs,
        'internals': internals, 'timeline': timeline, 'events': loop.events,
        'command_series': np.array([(t, *c) for t, c in commands], dtype=float).reshape(-1, 3),
    })
    return result


# -- garbage on the input topics ------------------------------------------------------------
def _garbage_states(k, joints=PAPER.joints):
    """Return (reason, names, position, velocity, stamp offset [ns]) of a bad state."""
    nan, inf = float('nan'), float('inf')
    names = list(joints)
    n = len(names)
    zeros = [0.0] * n

    def one(value, where=0):
        return [value if i == where else 0.0 for i in range(n)]
    cases = [
        ('non_finite', names, one(nan), zeros, 1),
        ('non_finite', names, zeros, one(inf, n - 1), 1),
        ('length_mismatch', names, zeros[1:], zeros, 1),
        ('length_mismatch', names, zeros + [1.0], zeros, 1),
        ('empty', [], [], [], 1),
        ('implausible', names, one(1e9), zeros, 1),
        ('implausible', names, zeros, one(-1e300), 1),
        ('missing_joint', names[:-1] + ['elbow'], zeros, zeros, 1),
        ('stamp_backwards', names, zeros, zeros, -500_000_000),
    ]
    return cases[k % len(cases)]


def _garbage_references(k, joints=PAPER.joints):
    """Return (label, joint_names, positions, velocities, n_points) of a bad reference."""
    nan = float('nan')
    names = list(joints)
    n = len(names)
    zeros = [0.0] * n
    cases = [
        ('reference_values', names, [nan] + zeros[1:], [], 1),
        ('reference_values', names, [1e6] + zeros[1:], [], 1),
        ('reference_values', names, zeros[1:], [], 1),
        ('reference_values', names, zeros, zeros[1:] + [float('inf')], 1),
        ('reference_joint_names', [names[0]] * n, zeros, [], 1),
        ('reference_joint_names', [f'shoulder{i}' for i in range(n)], zeros, [], 1),
        ('reference_values', names, [], [], 0),   # no points at all
    ]
    return cases[k % len(cases)]


def _valid_state(joints, t, offset):
    """Return a good state, broadcaster-shaped: q_d(t) -+ offset, extra joints with NaN."""
    by_name = {'gripper_finger_joint': (0.012, float('nan')),
               'conveyor_joint': (float('nan'), 0.25)}
    by_name.update({name: (math.sin(t) + (offset if i % 2 else -offset), math.cos(t))
                    for i, name in enumerate(joints)})
    order = broadcast_order(joints)
    return JointState(name=order, position=[by_name[name][0] for name in order],
                      velocity=[by_name[name][1] for name in order])


def run_garbage(spawn, env, workdir, seconds=4.0, rate=250.0, arm=PAPER):
    """
    Feed the controller valid inputs mixed with garbage from an in-process publisher.

    Every command and every /diagnostics message the controller sends is received here
    and checked.  Returns the checks, the counts sent per reason and the diagnostics'
    counts.  The in-process rclpy uses its own context on the caller's (isolated)
    environment.
    """
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    loop = Loop(spawn, env, workdir, 'garbage' + arm.suffix(), arm)
    controller = loop.start_controller(sim_time=False, wait=False)
    loop.wait_started()
    joints, n_joints = list(arm.joints), arm.n_joints
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('garbage_publisher', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    commands, diagnostics = [], []
    node.create_subscription(Float64MultiArray, EFFORT_COMMANDS,
                             lambda m: commands.append(tuple(m.data)), qos)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS, diagnostics.append, qos)
    states = node.create_publisher(JointState, '/joint_states', qos)
    references = node.create_publisher(JointTrajectory, '/joint_reference', qos)
    sent = {}

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.001)

    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (states.get_subscription_count() and references.get_subscription_count()
                   and node.count_publishers(EFFORT_COMMANDS)):
            if time.monotonic() > deadline:
                raise RuntimeError('the controller did not connect')
            spin_for(0.05)
        spin_for(0.5)
        period = 1.0 / rate
        n = int(seconds * rate)
        start = time.time_ns()
        for k in range(n):
            stamp = start + int(k * period * 1e9)
            t = k * period
            reference = JointTrajectory(joint_names=joints, points=[
                JointTrajectoryPoint(positions=[math.sin(t)] * n_joints,
                                     velocities=[math.cos(t)] * n_joints,
                                     accelerations=[-math.sin(t)] * n_joints)])
            reference.header.stamp.sec, reference.header.stamp.nanosec = divmod(
                stamp, 1_000_000_000)
            references.publish(reference)
            if k % 4 == 3:
                label, names, pos, vel, points = _garbage_references(k // 4, joints)
                bad = JointTrajectory(joint_names=names, points=[
                    JointTrajectoryPoint(positions=pos, velocities=vel)] * points)
                bad.header.stamp = reference.header.stamp
                references.publish(bad)
                sent[('/joint_reference', label)] = sent.get(('/joint_reference', label),
                                                             0) + 1
            if k % 3 == 1:
                label, names, pos, vel, offset = _garbage_states(k // 3, joints)
                msg = JointState(name=names, position=pos, velocity=vel)
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                    stamp + offset, 1_000_000_000)
                sent[('/joint_states', label)] = sent.get(('/joint_states', label), 0) + 1
            else:
                # valid, with an offset; every 50th one far out (torques saturate)
                msg = _valid_state(joints, t, 5000.0 if k % 50 == 0 else 0.05)
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                    stamp + 2, 1_000_000_000)
            states.publish(msg)
            spin_for(max(0.0, start / 1e9 + (k + 1) * period - time.time()))
        spin_for(1.5)   # the next periodic /diagnostics
        code = stop(spawn, controller)
        spin_for(0.5)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    log = spawn.read_log(controller)
    statuses = [s for array in diagnostics for s in array.status if 'input watchdog' in s.name]
    final = {kv.key: kv.value for kv in statuses[-1].values} if statuses else {}
    result = check_commands(commands, arm.torque_limit)
    result.update({
        'arm': arm.name, 'exit_code': code,
        'sent_garbage': {f'{topic} {reason}': n for (topic, reason), n in sorted(sent.items())},
        'rejected': {k: int(v) for k, v in final.items() if k.startswith('rejected')},
        'last_command': list(commands[-1]) if commands else None,
        'shutdown_line': next((line for line in log.splitlines() if 'shutdown:' in line), ''),
        'deactivated_line': next((line for line in log.splitlines()
                                  if 'deactivated: safe output' in line), ''),
        'traceback': 'Traceback' in log, 'statuses': len(statuses),
        'logs': {'controller': log}})
    return result


# -- the report ------------------------------------------------------------------------------
def fmt(values, digits=4):
    """Format per-joint values: 'v1 / v2 / ...'."""
    return ' / '.join('-' if v is None else f'{v:.{digits}f}' for v in values)


def results_table(results):
    """Return the Markdown table of the tracking scenarios."""
    lines = ['| scenario | arm | RMS e per joint [rad] | steps | commands | '
             'non-finite | over limit | max abs tau [N*m] | watchdog ERROR reports | notes |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for name, r in results.items():
        if tracking_scenario(name) is None:
            continue
        notes = ''
        if r.get('relay_counts'):
            c = r['relay_counts']
            notes = ', '.join(f'{k} {v}' for k, v in c.items() if k != 'published')
        if r.get('zero_before_model'):
            notes = ', '.join(filter(None, [notes, f"{r['zero_before_model']} zero commands "
                                            'sized to the states before the model came']))
        lines.append(f"| {tracking_scenario(name)} | {r.get('arm', 'paper')} | "
                     f"{fmt(r['rms_error'])} | {r['steps']} | {r['commands']} | "
                     f"{r['non_finite']} | {r['over_limit']} | {fmt(r['max_abs_command'], 1)} "
                     f"| {r['engagements']} | {notes} |")
    return '\n'.join(lines)


def tracking_scenario(name):
    """Return the tracking scenario of a result name ('driver_ur5e': 'driver'), or None."""
    for scenario in ('clean', 'driver', *DISTURBED):
        if name == scenario or any(name == scenario + arm.suffix() for arm in ARMS.values()):
            return scenario
    return None


def restart_table(r):
    """Return the Markdown lines of the restart scenario."""
    return '\n'.join([
        '| phase | RMS e joint1 / joint2 [rad] | RMS e, last 2 s of the phase |',
        '|---|---|---|',
        f"| before the plant is killed | {fmt(r['rms_first_phase'])} | "
        f"{fmt(r['rms_last_2s_of_each_phase'][0])} |",
        f"| after the plant restarted | {fmt(r['rms_after_plant_restart'])} | "
        f"{fmt(r['rms_last_2s_of_each_phase'][1])} |",
        f"| after the controller restarted | {fmt(r['rms_after_controller_restart'])} | "
        f"{fmt(r['rms_last_2s_of_each_phase'][2])} |",
        '',
        f"Watchdog engaged {r['engaged_after_kill_s']:.3f} s after the plant was killed and "
        f"released {r['released_after_restart_s']:.3f} s after the new plant process was "
        f"started, {r['released_after_plant_up_s']:.3f} s after it set t = 0; "
        f"{r['outage_commands']} safe-output commands in between, all zero: "
        f"{r['outage_commands_zero']}.  theta-hat norm: "
        f"{r['theta_norm_before_controller_kill']:.4g} at the controller's last step, "
        f"{r['theta_norm_saved']:.4g} in the file it saved, "
        f"{r['theta_norm_after_restart']:.4g} at the restarted controller's first step "
        f"(theta(0): {r['theta0_norm']:.4g}).  Commands: {r['commands']}, non-finite "
        f"{r['non_finite']}, over the limit {r['over_limit']}."])


def _break_gaps(rows, gap_ns=50e6):
    """Insert a NaN row wherever the receive time (column 0) jumps by more than gap_ns."""
    if len(rows) < 2:
        return rows
    cut = np.nonzero(np.diff(rows[:, 0]) > gap_ns)[0] + 1
    filler = np.full((1, rows.shape[1]), np.nan)
    parts = np.split(rows, cut)
    out = []
    for part in parts:
        if out:
            filler[0, 0] = part[0, 0]
            out.append(filler.copy())
        out.append(part)
    return np.vstack(out)


def draw_restarts(r, path):
    """Plot error, torque, theta norm and watchdog level of the restart run against time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    start = dict(r['events'])['start']
    x = _break_gaps(r['internals'])
    t = (x[:, 0] - start) / 1e9
    c = _break_gaps(r['command_series'])
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, x[:, 1], label='e1')
    axes[0].plot(t, x[:, 2], label='e2')
    axes[0].set_ylabel('e [rad]')
    axes[1].plot((c[:, 0] - start) / 1e9, c[:, 1], label='tau1 published')
    axes[1].plot((c[:, 0] - start) / 1e9, c[:, 2], label='tau2 published')
    axes[1].set_ylabel('tau [N*m]')
    axes[2].plot(t, x[:, 3], color='k')
    axes[2].set_ylabel('||theta||')
    levels = {'OK': 0, 'WARN': 1, 'ERROR': 2}
    diag = [((ts - start) / 1e9, levels.get(level, 3)) for ts, level, _, _ in r['timeline']]
    if diag:
        axes[3].step(*zip(*diag), where='post', color='tab:red')
    axes[3].set_yticks([0, 1, 2], ['OK', 'WARN', 'ERROR'])
    axes[3].set_ylabel('/diagnostics')
    axes[3].set_xlabel('wall time [s] (receive time in the bag)')
    for label, ts in r['events']:
        if label in ('start', 'end'):
            continue
        for ax in axes:
            ax.axvline((ts - start) / 1e9, color='grey', linestyle='--', linewidth=0.8)
        axes[0].annotate(label, ((ts - start) / 1e9, axes[0].get_ylim()[1]), fontsize=7,
                         rotation=90, va='top', ha='right')
    for ax in axes[:2]:
        ax.legend(loc='upper right', fontsize=7)
    fig.suptitle('Restarts: plant killed and restarted, then the controller (saved theta)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def jsonable(results):
    """Drop arrays and logs from the results for results.json."""
    out = {}
    for name, r in results.items():
        out[name] = {k: v for k, v in r.items()
                     if k not in ('internals', 'timeline', 'events', 'logs', 'series',
                                  'command_series')}
        if 'diagnostics' in out[name]:
            out[name]['diagnostics'] = [list(d) for d in out[name]['diagnostics']][:60]
    return out


def write_report(results, out, duration, arm=PAPER):
    """Write results.json, table.md, restarts.png and the analysis of the tracking bags."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'results.json').write_text(json.dumps(jsonable(results), indent=1, default=str))
    values = 'paper parameters' if arm.urdf is None else \
        f"{arm.name} from its URDF, the arm's default parameters"
    parts = [f'Realtime runs at {RATE:g} Hz (cnf_af2, {values}); RMS error over '
             f'{duration:g} s from {SETTLE_S:g} s after the first command.', '',
             results_table(results)]
    if 'restarts' in results:
        draw_restarts(results['restarts'], out / 'restarts.png')
        parts += ['', '### Restarts', '', restart_table(results['restarts'])]
    garbage = 'garbage' + arm.suffix()
    if garbage in results:
        g = results[garbage]
        parts += ['', '### Garbage on the input topics', '',
                  f"Commands {g['commands']}, non-finite {g['non_finite']}, over the limit "
                  f"{g['over_limit']}, max abs tau {fmt(g['max_abs_command'], 1)} N*m.", '',
                  '| topic and reason | sent | rejected (/diagnostics) |', '|---|---|---|']
        reasons = {k[len('rejected '):] for k in g['rejected'] if k != 'rejected_total'}
        for key in sorted(set(g['sent_garbage']) | reasons):
            parts.append(f"| {key} | {g['sent_garbage'].get(key, '-')} | "
                         f"{g['rejected'].get('rejected ' + key, 0)} |")
    (out / 'table.md').write_text('\n'.join(parts) + '\n')
    runs = [(tracking_scenario(name), r['series'], True) for name, r in results.items()
            if tracking_scenario(name) is not None]
    if runs:
        paths = draw_figures(runs, out, arm.torque_limit)
        for figure in FIGURES_WITHOUT_F:   # the true F is not recorded: no such figure
            path = paths.get(figure)
            if path and os.path.exists(path):
                os.unlink(path)
    return out / 'table.md'


def run_all(env, workdir, duration, only=SCENARIOS, arm=PAPER):
    """
    Run the chosen scenarios in order on ``arm``, each with its own process spawner.

    The restart scenario runs on the paper arm only.  Results are named
    ``<scenario><arm.suffix()>``.
    """
    results = {}
    for name in only:
        print(f'fault_scenarios: {name} ({arm.name}) ...', file=sys.stderr, flush=True)
        spawn = ros_isolation.ProcessSpawner(Path(workdir) / 'logs' / name)
        key = name + arm.suffix()
        if name == 'clean':
            results[key] = run_clean(spawn, env, workdir, duration, arm=arm)
        elif name == 'driver':
            results[key] = run_driver(spawn, env, workdir, duration, arm)
        elif name in DISTURBED:
            results[key] = run_disturbed(spawn, env, workdir, duration, name, arm)
        elif name == 'restarts':
            results[name] = run_restarts(spawn, env, workdir)
        elif name == 'garbage':
            results[key] = run_garbage(spawn, env, workdir, arm=arm)
        spawn.close()
    return results


def set_rate(rate):
    """Set the control rate [Hz] of the scenarios that start after this call."""
    global RATE
    RATE = float(rate)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--out', required=True, help='directory for the table and figures')
    parser.add_argument('--duration', type=float, default=8.0, help='run length [s]')
    parser.add_argument('--rate', type=float, default=DEFAULT_RATE,
                        help=f'control rate [Hz] (default {DEFAULT_RATE:g})')
    parser.add_argument('--only', default=','.join(SCENARIOS),
                        help='comma-separated scenarios: ' + ', '.join(SCENARIOS))
    parser.add_argument('--arm', choices=list(ARMS), default='paper',
                        help='the arm of the scenarios (restarts: the paper arm only)')
    parser.add_argument('--keep-bags', metavar='DIR', help='record the bags here (default: a '
                        'temporary directory, removed at the end)')
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error(f'--rate {args.rate:g}: must be > 0 [Hz]')
    set_rate(args.rate)
    if ARMS[args.arm].urdf is not None:   # (pytest's session start does it for the tests)
        from cnf_fuzzy_ros.control import joint_space_kernels
        joint_space_kernels.warm_up()
    only = [name for name in args.only.split(',') if name]
    unknown = [name for name in only if name not in SCENARIOS]
    if unknown:
        parser.error(f'unknown scenario(s): {", ".join(unknown)}')
    domain = ros_isolation.choose_domain_id()
    previous = ros_isolation.apply_isolation(domain)
    env = ros_isolation.isolated_env(domain)
    import tempfile
    workdir = Path(args.keep_bags or tempfile.mkdtemp(prefix='cnf_fuzzy_faults_'))
    workdir.mkdir(parents=True, exist_ok=True)
    try:
        results = run_all(env, workdir, args.duration, only, ARMS[args.arm])
        table = write_report(results, args.out, args.duration, ARMS[args.arm])
        print(Path(table).read_text())
    finally:
        ros_isolation.restore_environ(previous)
        if not args.keep_bags:
            shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
