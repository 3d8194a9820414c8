"""
DDS measurements of the ROS nodes, for ``python -m cnf_fuzzy_ros.benchmarks.bench --ros``.

:func:`run` returns a JSON-ready dict.  The plant runs in this process (a PlantNode, so
its counters and timings can be read); the controller and the trajectory generator run
as their own processes, exactly as the bringup starts them, on a private ROS domain with
localhost discovery.  Measured:

* ``lockstep``: plant steps per second over DDS for the 20 s paper run (cnf_af2), and
  the state -> command latency seen by the plant;
* ``lockstep_ur5e``: the same on the 6-DOF UR5e (config/robots/ur5e.urdf, model.source
  urdf, every other parameter at its default), right after the paper arm's;
* ``bringup_lockstep``: the same with the bringup's monitor listening (a subprocess
  running ``cnf_fuzzy_ros.apps.bringup``), from the monitor's first to last state;
* ``realtime``: 60 s at 1 kHz on the plant's wall-clock timer: the fraction of periods
  whose command arrived before the next plant step, the latency state -> command (at
  the plant) and state -> internals (matched by stamp, an upper bound), and the timer's
  period jitter;
* ``realtime_sched_fifo``: realtime again with the plant and the controller at
  thread_priority 50 (SCHED_FIFO, controller_manager's default), where permitted;
* ``single_threaded_executor``: lockstep and realtime again with every node on rclpy's
  SingleThreadedExecutor (``CNF_FUZZY_EXECUTOR=single``) instead of the events executor
  the nodes spin on by default;
* ``ping_pong`` and ``ping_pong_single``: the floor, a bare JointState ->
  Float64MultiArray round trip between two rclpy processes (benchmarks/ping_pong.py),
  on the events executor and on the SingleThreadedExecutor.
"""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time

from cnf_fuzzy_ros.apps.node_processes import node_command, NodeProcesses, ProcessSpec
from cnf_fuzzy_ros.apps.node_processes import signal_group
from cnf_fuzzy_ros.benchmarks.bench import robot_file, UR5E_URDF
from cnf_fuzzy_ros.core.schema import CONTROLLER, default_config, TRAJECTORY
from cnf_fuzzy_ros.core.topic_contract import CONTROLLER_INTERNALS, internals_index, stamp_ns
from cnf_fuzzy_ros.ros.environment import ros_environment
from cnf_fuzzy_ros.ros.plant_node import PlantNode
from cnf_fuzzy_ros.ros.transport import executor_name, EXECUTOR_VARIABLE, make_executor
from cnf_fuzzy_ros.ros.transport import set_thread_priority
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

TARGETS = {'lockstep_steps_per_s': 2000.0, 'realtime_on_time_fraction': 0.999,
           'latency_p50_ms': 0.5, 'latency_p99_ms': 2.0, 'ur5e_lockstep_steps_per_s': 1000.0}
CONTROLLER_NAME = 'cnf_af2'
FIFO_PRIORITY = 50


def percentiles(values, points=(50, 90, 99, 99.9)):
    """Return {'p50': ..., ...} of ``values`` in ms (None when empty)."""
    if not values:
        return {f'p{p:g}': None for p in points}
    ordered = sorted(values)
    last = len(ordered) - 1
    return {f'p{p:g}': round(1e3 * ordered[min(last, int(round(p / 100.0 * last)))], 4)
            for p in points}


def _environment():
    """Return the ROS environment: a domain of its own (150..229) unless one is set."""
    return ros_environment(default_domain_id=150 + os.getpid() % 80)


def ur5e_model():
    """Return the parameters that put a node on the UR5e URDF (no parameter file)."""
    return {'model.source': 'urdf', 'model.urdf': robot_file(UR5E_URDF)}


def _peer_specs(config, mode, priority=0, model=None):
    model = model or {}
    controller = node_command('controller_node', config, {
        **model, 'control.controller': CONTROLLER_NAME, 'simulation.mode': mode,
        'use_sim_time': True, 'thread_priority': priority})
    return [ProcessSpec(TRAJECTORY, node_command('trajectory_node', config,
                                                 {**model, 'use_sim_time': True})),
            ProcessSpec(CONTROLLER, controller)]


class TimedPlant(PlantNode):
    """PlantNode that also notes when each state was published and each tick ran."""

    def __init__(self, **options):
        super().__init__(**options)
        self.published = {}   # stamp [ns] -> perf_counter() at publication
        self.ticks = []

    def publish_state(self):
        """Note the time, then publish as the plant does."""
        self.published[self.step_index * self.period_ns] = time.perf_counter()
        super().publish_state()

    def on_tick(self):
        """Note the time of the realtime tick, then step as the plant does."""
        self.ticks.append(time.perf_counter())
        super().on_tick()


def _run_plant(config, mode, duration, env, log_dir, executor=None, priority=0, model=None):
    """
    Run a PlantNode here against controller and trajectory processes; return stats.

    ``executor`` ('events' or 'single', default executor_name()) is the one every node
    spins on, this process included.  ``priority`` > 0 is the thread_priority
    (SCHED_FIFO) of the plant and the controller.  ``config`` None: no parameter file;
    ``model``: parameters given to every node (e.g. :func:`ur5e_model`).
    """
    executor = executor or executor_name(env)
    env = dict(env, **{EXECUTOR_VARIABLE: executor})
    os.environ.update(env)
    os.makedirs(log_dir, exist_ok=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    processes = NodeProcesses(_peer_specs(config, mode, priority, model), env, log_dir)
    try:
        plant = TimedPlant(context=context,
                           cli_args=['--ros-args', '--params-file', config] if config else [],
                           parameter_overrides=[
                               *(Parameter(k, value=v) for k, v in (model or {}).items()),
                               Parameter('simulation.mode', value=mode),
                               Parameter('thread_priority', value=priority),
                               Parameter('simulation.stop_time', value=float(duration))])
        stamp_at = internals_index(plant.n_joints)
        fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
        arrivals = {}
        probe = rclpy.create_node('ros_bench_probe', context=context)

        def on_internals(msg):
            data = msg.data
            arrivals[stamp_ns(data[stamp_at['state_stamp_sec']],
                              data[stamp_at['state_stamp_nanosec']])] = time.perf_counter()
        probe.create_subscription(Float64MultiArray, CONTROLLER_INTERNALS, on_internals,
                                  QoSProfile(depth=1000,
                                             reliability=ReliabilityPolicy.RELIABLE))
        spinner = make_executor(context, executor)
        spinner.add_node(plant)
        spinner.add_node(probe)
        processes.start()
        deadline = time.monotonic() + duration * 20 + 120
        while not plant.finished:
            spinner.spin_once(timeout_sec=0.1)
            if processes.exited() or time.monotonic() > deadline:
                raise RuntimeError('a peer exited or the run did not finish; logs in '
                                   + log_dir)
        finished_at = time.perf_counter()
        # let the last internals arrive
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            spinner.spin_once(timeout_sec=0.05)
    finally:
        processes.stop()
        rclpy.try_shutdown(context=context)
        os.environ.pop(EXECUTOR_VARIABLE, None)
        if priority:
            set_thread_priority(0)
    started_at = plant.published[0]
    stats = plant.stats
    matched = [arrivals[k] - t for k, t in plant.published.items() if k in arrivals]
    periods = [b - a for a, b in zip(plant.ticks, plant.ticks[1:])]
    return {
        'joints': list(plant.joints),
        'executor': executor,
        'thread_priority': priority,
        'sched_fifo': fifo,
        'periods': stats['periods'], 'answered': stats['answered'], 'missed': stats['missed'],
        'rejected_commands': stats['rejected_commands'],
        'wall_s': round(finished_at - started_at, 3),
        'steps_per_s': round(stats['periods'] / (finished_at - started_at), 1),
        'simulated_per_wall': round(stats['periods'] * plant.period
                                    / (finished_at - started_at), 4),
        'on_time_fraction': round(1.0 - stats['missed'] / max(1, stats['periods']), 6),
        'state_to_command_ms': percentiles(stats['latencies']),
        'state_to_internals_ms': percentiles(matched),
        'internals_received': len(matched),
        'timer_period_ms': percentiles(periods) if periods else None,
    }


def bench_bringup(config, env, duration=20.0):
    """Run the bringup (monitor included) for one controller; return its transport info."""
    with tempfile.TemporaryDirectory(prefix='ros_bench_bringup_') as out:
        path = os.path.join(out, 'run.json')
        started = time.monotonic()
        proc = subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.apps.bringup', '--mode',
                               'lockstep', '--controller', CONTROLLER_NAME, '--duration',
                               str(duration), '--config', config, '--json', path, '--no-bag',
                               '--out', os.path.join(out, 'report')],
                              env=env, capture_output=True,
                              text=True, timeout=duration * 30 + 120)
        wall = time.monotonic() - started
        if proc.returncode != 0:
            return {'error': proc.stderr[-2000:]}
        with open(path, encoding='utf-8') as stream:
            (entry,) = json.load(stream)['runs']
    transport = entry['transport']
    transport['process_wall_s'] = round(wall, 2)
    return transport


PING_PONG = [sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.ping_pong']


def bench_ping_pong(env, count=5000):
    """
    Round trip of a bare rclpy JointState -> Float64MultiArray echo (the floor).

    Both processes spin the executor ``env`` selects (CNF_FUZZY_EXECUTOR).
    """
    echo = subprocess.Popen(PING_PONG + ['echo'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        ping = subprocess.run(PING_PONG + ['ping', str(count)], env=env,
                              capture_output=True, text=True, timeout=120)
    finally:
        signal_group(echo.pid, signal.SIGINT)
        try:
            echo.wait(timeout=10)
        except subprocess.TimeoutExpired:
            signal_group(echo.pid, signal.SIGKILL)
            echo.wait()
    if ping.returncode != 0:
        return {'executor': executor_name(env), 'error': ping.stderr[-2000:]}
    times = [float(v) for v in ping.stdout.split()]
    late = sum(1 for t in times if t > 1e-3)
    return {'executor': executor_name(env),
            'round_trips': len(times), 'round_trip_ms': percentiles(times),
            'fraction_over_1ms': round(late / len(times), 6) if times else None,
            'round_trips_per_s': round(len(times) / sum(times), 1) if times else None}


def run(quick=False):
    """Run every measurement; return the JSON-ready report with targets and a summary."""
    config = default_config()
    env = _environment()
    report = {'targets': TARGETS, 'ros_domain_id': int(env['ROS_DOMAIN_ID']),
              'controller': CONTROLLER_NAME}
    with tempfile.TemporaryDirectory(prefix='ros_bench_') as logs:
        report['ping_pong'] = bench_ping_pong(env, 2000 if quick else 20000)
        report['ping_pong_single'] = bench_ping_pong(dict(env, **{EXECUTOR_VARIABLE: 'single'}),
                                                     2000 if quick else 20000)
        report['lockstep'] = _run_plant(config, 'lockstep', 5.0 if quick else 20.0, env,
                                        os.path.join(logs, 'lockstep'))
        # the 6-DOF arm from its URDF, in the same run as the paper arm's
        report['lockstep_ur5e'] = _run_plant(None, 'lockstep', 5.0 if quick else 20.0, env,
                                             os.path.join(logs, 'lockstep_ur5e'),
                                             model=ur5e_model())
        report['bringup_lockstep'] = bench_bringup(config, env, 5.0 if quick else 20.0)
        report['realtime'] = _run_plant(config, 'realtime', 10.0 if quick else 60.0, env,
                                        os.path.join(logs, 'realtime'))
        # realtime again with SCHED_FIFO 50 (controller_manager's default) for the plant
        # and the controller
        report['realtime_sched_fifo'] = _run_plant(
            config, 'realtime', 10.0 if quick else 60.0, env,
            os.path.join(logs, 'realtime_fifo'), priority=FIFO_PRIORITY)
        # the same two runs with every node on the SingleThreadedExecutor
        report['single_threaded_executor'] = {
            'lockstep': _run_plant(config, 'lockstep', 5.0 if quick else 20.0, env,
                                   os.path.join(logs, 'lockstep_single'), 'single'),
            'realtime': _run_plant(config, 'realtime', 10.0 if quick else 60.0, env,
                                   os.path.join(logs, 'realtime_single'), 'single')}
    lockstep, realtime = report['lockstep'], report['realtime']
    ur5e = report['lockstep_ur5e']
    report['summary'] = {
        'lockstep_steps_per_s': lockstep['steps_per_s'],
        'ur5e_lockstep_steps_per_s': ur5e['steps_per_s'],
        'ur5e_lockstep_latency_p50_ms': ur5e['state_to_command_ms']['p50'],
        'bringup_lockstep_steps_per_s': report['bringup_lockstep'].get('steps_per_s'),
        'realtime_on_time_fraction': realtime['on_time_fraction'],
        'realtime_sched_fifo_on_time_fraction':
            report['realtime_sched_fifo']['on_time_fraction'],
        'latency_p50_ms': realtime['state_to_command_ms']['p50'],
        'latency_p99_ms': realtime['state_to_command_ms']['p99'],
        'lockstep_latency_p50_ms': lockstep['state_to_command_ms']['p50'],
        'lockstep_latency_p99_ms': lockstep['state_to_command_ms']['p99'],
        'met': {
            'lockstep_steps_per_s': lockstep['steps_per_s'] >= TARGETS['lockstep_steps_per_s'],
            'ur5e_lockstep_steps_per_s':
                ur5e['steps_per_s'] >= TARGETS['ur5e_lockstep_steps_per_s'],
            'realtime_on_time_fraction':
                realtime['on_time_fraction'] >= TARGETS['realtime_on_time_fraction'],
            'latency_p50_ms':
                (realtime['state_to_command_ms']['p50'] or 1e9) <= TARGETS['latency_p50_ms'],
            'latency_p99_ms':
                (realtime['state_to_command_ms']['p99'] or 1e9) <= TARGETS['latency_p99_ms'],
        },
        'cpus': os.cpu_count(),
        'executor': lockstep['executor'],
        'load_average_at_end': [round(v, 2) for v in os.getloadavg()],
    }
    return report


if __name__ == '__main__':
    json.dump(run(quick='--quick' in sys.argv), sys.stdout, indent=2)
    sys.stdout.write('\n')
