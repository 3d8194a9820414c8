"""
A plant run in this process against node processes, timed: the DDS benchmarks' probe.

:func:`run_plant` starts the controller (and the trajectory generator, the bag recorder)
as processes with the bringup's command lines (orchestration.run_plan.node_specs) and
runs plant_sim here, as a :class:`TimedPlant` that notes when each state went out and
each tick ran, so that the steps per second, the commands on time and the latencies
of a run can be read off (benchmarks/ros_bench.py takes them in rounds).  With the
'pair' peers the reference is one window over the whole run, published once from here
before t_0 (:func:`whole_run_window`).
"""

import os
import time

from cnf_fuzzy_ros.bags.completeness import RunRates
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.orchestration.node_processes import NodeProcesses
from cnf_fuzzy_ros.orchestration.run_plan import extra_specs, node_specs
from cnf_fuzzy_ros.orchestration.run_results import recorded_counts
from cnf_fuzzy_ros.params.parameter_spec import CONTROLLER, PLANT, TRAJECTORY
from cnf_fuzzy_ros.ros.lifecycle_client import LifecycleClient
from cnf_fuzzy_ros.ros.loop_tuning import LoopTuning
from cnf_fuzzy_ros.ros.plant_node import PlantNode
from cnf_fuzzy_ros.ros.transport import executor_name, EXECUTOR_VARIABLE, make_executor
from cnf_fuzzy_ros.ros.transport import PUBLISHER_QOS, set_thread_priority, time_msg
from cnf_fuzzy_ros.wire.topic_contract import CONTROLLER_INTERNALS, internals_index
from cnf_fuzzy_ros.wire.topic_contract import JOINT_REFERENCE, split_ns, stamp_ns
import rclpy
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

RECORDER_TAIL_S = 1.5    # after the last state: the recorder flushes every 0.25 s
REFERENCE_ACK_S = 10.0   # the pair's whole-run window must reach the controller first
ACTIVATE_TIMEOUT_S = 120.0   # for the controller's configure (kernels compile) and activate


def percentiles(values, points=(50, 90, 99, 99.9), over=0):
    """
    Return {'p50': ..., ...} of ``values`` [s] in ms (None when empty).

    ``over``: further samples known only to exceed every value (a command that came
    after the next period); a percentile that falls among them is None.
    """
    if not values and not over:
        return {f'p{p:g}': None for p in points}
    ordered = sorted(values)
    last = len(ordered) + over - 1
    out = {}
    for p in points:
        at = min(last, int(round(p / 100.0 * last)))
        out[f'p{p:g}'] = round(1e3 * ordered[at], 4) if at < len(ordered) else None
    return out


def spec_parameters(argv):
    """Return {name: value} of the ``-p name:=value`` pairs of a node command line."""
    out = {}
    for flag, pair in zip(argv, argv[1:]):
        if flag == '-p':
            name, _, text = pair.partition(':=')
            out[name] = yaml.safe_load(text)
    return out


class TimedPlant(PlantNode):
    """PlantNode that also notes when each state was published and each tick ran."""

    def __init__(self, **options):
        super().__init__(**options)
        self.published = {}   # stamp [ns] -> perf_counter() at publication
        self.ticks = []
        self.commands = 0     # every command that arrived, late ones included

    def on_command(self, msg):
        """Count the command, then take it as the plant does."""
        self.commands += 1
        super().on_command(msg)

    def publish_state(self):
        """Note the time, then publish as the plant does."""
        self.published[self.session.step_index * self.session.period_ns] = time.perf_counter()
        super().publish_state()

    def on_tick(self):
        """Note the time of the realtime tick, then step as the plant does."""
        self.ticks.append(time.perf_counter())
        super().on_tick()


def whole_run_window(config, duration, model=None):
    """Return one JointTrajectory with the reference on the 1 kHz grid over ``duration``."""
    cfg = load_config(config, TRAJECTORY, model)
    reference = Reference.from_config(cfg)
    period_ns = int(round(1e9 / cfg['reference.publish_rate']))
    msg = JointTrajectory(joint_names=list(cfg.joints))
    msg.header.stamp = time_msg(0)
    for j in range(int(round(duration * 1e9 / period_ns)) + 2):
        q, qdot, qddot = reference.sample(j * period_ns * 1e-9)
        sec, nanosec = split_ns(j * period_ns)
        point = JointTrajectoryPoint(positions=q, velocities=qdot, accelerations=qddot)
        point.time_from_start.sec, point.time_from_start.nanosec = sec, nanosec
        msg.points.append(point)
    return msg


def peer_specs(controller, config, mode, duration, peers, bag_dir=None, priority=0,
               model=None):
    """
    Return (process specs, /joint_states subscribers) for ``peers``.

    'pair': the controller alone; 'three': trajectory generator and controller;
    'recording': those and the bag recorder.  The commands are the bringup's
    (node_specs, extra_specs), the controller ``controller``; ``priority`` > 0 adds
    thread_priority to it.
    """
    recording = peers == 'recording'
    specs = node_specs(config, controller, mode, duration, recording=recording, model=model)
    plant = next(s for s in specs if s.name == PLANT)
    specs = [s for s in specs if s.name != PLANT and (peers != 'pair' or s.name != TRAJECTORY)]
    for spec in specs:
        if spec.name == CONTROLLER:
            extra = []
            if priority:
                extra += ['-p', f'thread_priority:={priority}']
            if peers == 'pair':   # one reference message for the whole run
                extra += ['-p', f'watchdog.timeout:={float(duration) + 600.0}']
            spec.argv = spec.argv + extra
    if recording:
        specs += extra_specs(controller, bag_dir)
    parameters = spec_parameters(plant.argv)
    # the bench starts at once (no monitor to wait for); its /joint_states subscribers
    parameters['simulation.paused'] = False
    parameters['simulation.wait_for_subscribers'] = 1 + recording
    return specs, parameters


def run_plant(controller, config, mode, duration, env, log_dir, peers='three', executor=None,
              priority=0, model=None):
    """
    Run a PlantNode here against the ``peers`` processes (:func:`peer_specs`); return stats.

    ``executor`` ('events' or 'single', default executor_name()) is the one every node
    spins on, this process included.  ``priority`` > 0 is the thread_priority
    (SCHED_FIFO) of the plant and the controller.  ``config`` None: no parameter file;
    ``model``: parameters given to every node (e.g. the UR5e's URDF).
    """
    executor = executor or executor_name(env)
    env = dict(env, **{EXECUTOR_VARIABLE: executor})
    os.environ.update(env)
    os.makedirs(log_dir, exist_ok=True)
    bag_dir = os.path.join(log_dir, 'bag') if peers == 'recording' else None
    specs, parameters = peer_specs(controller, config, mode, duration, peers, bag_dir, priority,
                                   model)
    parameters['thread_priority'] = priority
    trajectory = next((spec_parameters(s.argv) for s in specs if s.name == TRAJECTORY), {})
    window = whole_run_window(config, duration, model) if peers == 'pair' else None
    context = rclpy.Context()
    rclpy.init(context=context)
    processes = NodeProcesses(specs, env, log_dir)
    # the plant's loop takes the measures the environment names (ros.loop_tuning)
    tuning = LoopTuning.from_environment(PLANT, env)
    try:
        probe = rclpy.create_node('ros_bench_probe', context=context)
        spinner = make_executor(context, executor)
        spinner.add_node(probe)
        processes.start()
        deadline = time.monotonic() + duration * 20 + 120
        # as ros2_control's spawner does: configure, then activate
        lifecycle = LifecycleClient(probe, f'/{CONTROLLER}')
        if not (lifecycle.wait_ready(spinner, ACTIVATE_TIMEOUT_S) and all(
                lifecycle.transition(spinner, label, ACTIVATE_TIMEOUT_S)[0]
                for label in ('configure', 'activate'))):
            raise RuntimeError('the controller was not activated (configure, activate); '
                               'logs in ' + log_dir)
        if window is not None:
            reference = probe.create_publisher(JointTrajectory, JOINT_REFERENCE.lstrip('/'),
                                               PUBLISHER_QOS)
            while reference.get_subscription_count() < 1:
                spinner.spin_once(timeout_sec=0.05)
                if processes.exited() or time.monotonic() > deadline:
                    raise RuntimeError('the controller did not subscribe; logs in ' + log_dir)
            reference.publish(window)
            if not reference.wait_for_all_acked(Duration(seconds=REFERENCE_ACK_S)):
                raise RuntimeError('the whole-run reference window was not acknowledged')
        plant = TimedPlant(context=context,
                           cli_args=['--ros-args', '--params-file', config] if config else [],
                           parameter_overrides=[Parameter(k, value=v)
                                                for k, v in parameters.items()])
        stamp_at = internals_index(plant.session.n_joints)
        fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
        arrivals = {}

        def on_internals(msg):
            data = msg.data
            arrivals[stamp_ns(data[stamp_at['state_stamp_sec']],
                              data[stamp_at['state_stamp_nanosec']])] = time.perf_counter()
        probe.create_subscription(Float64MultiArray, CONTROLLER_INTERNALS, on_internals,
                                  QoSProfile(depth=1000,
                                             reliability=ReliabilityPolicy.RELIABLE))
        spinner.add_node(plant)
        tuning.apply()
        while not plant.session.finished:
            spinner.spin_once(timeout_sec=0.1)
            tuning.safe_point()
            if processes.exited() or time.monotonic() > deadline:
                raise RuntimeError('a peer exited or the run did not finish; logs in '
                                   + log_dir)
        finished_at = time.perf_counter()
        # let the last internals arrive, and the recorder flush them
        end = time.monotonic() + (RECORDER_TAIL_S if bag_dir else 0.5)
        while time.monotonic() < end:
            spinner.spin_once(timeout_sec=0.05)
    finally:
        tuning.release()
        processes.stop()
        rclpy.try_shutdown(context=context)
        os.environ.pop(EXECUTOR_VARIABLE, None)
        if priority:
            set_thread_priority(0)
    started_at = plant.published[0]
    stats = plant.session.stats
    periods_n = stats['periods']
    matched = [arrivals[k] - t for k, t in plant.published.items() if k in arrivals]
    periods = [b - a for a, b in zip(plant.ticks, plant.ticks[1:])]
    late = max(0, periods_n - len(stats['latencies']))
    out = {
        'peers': peers, 'joints': list(plant.session.joints), 'executor': executor,
        'thread_priority': priority, 'sched_fifo': fifo, 'duration_s': duration,
        'plant_gc': tuning.gc_mode, 'plant_gc_collections': tuning.collections,
        'plant_cpus': None if tuning.cpus is None else sorted(tuning.cpus),
        'periods': periods_n, 'answered': stats['answered'], 'missed': stats['missed'],
        'rejected_commands': stats['rejected_commands'],
        'wall_s': round(finished_at - started_at, 3),
        'steps_per_s': round(periods_n / (finished_at - started_at), 1),
        'simulated_per_wall': round(periods_n * plant.session.period
                                    / (finished_at - started_at), 4),
        'on_time_fraction': round(1.0 - stats['missed'] / max(1, periods_n), 6),
        'late_fraction': round(stats['missed'] / max(1, periods_n), 6),
        # every period: one whose command came after the next period counts as over it
        'state_to_command_ms': percentiles(stats['latencies'], over=late),
        'state_to_internals_ms': percentiles(matched),
        'internals_received': len(matched),
        'timer_period_ms': percentiles(periods) if periods else None,
    }
    if bag_dir:
        out['bag'] = bag_completeness(bag_dir, plant, trajectory, config, model,
                                      len(arrivals))
    return out


def bag_completeness(bag_dir, plant, trajectory, config, model, internals):
    """
    Return the bag's messages per topic against the run's rates, and what is short.

    As the bringup counts them (:func:`recorded_counts`, bags.completeness.RunRates):
    every state, the diagnostics at their decimation, /clock at simulation.clock_rate
    when the plant publishes it, the reference windows at their rate, every command the
    plant received (plus the controller's zero command at shutdown), the internals this
    process received.
    """
    given = {k: v for k, v in trajectory.items() if k.startswith('reference.')}
    reference = load_config(config, TRAJECTORY, {**(model or {}), **given})
    values = plant.parameters.values
    rates = RunRates.of_run(values['simulation.mode'], plant.session.period_ns,
                            values['simulation.realtime_diagnostics_decimation'],
                            use_sim_time=plant.session.publishes_clock,
                            window_rate=reference['reference.window_rate'],
                            window_duration=reference['reference.window_duration'],
                            clock_rate=values['simulation.clock_rate'])
    counts, missing = recorded_counts(bag_dir, plant.session.stats['periods'], plant.commands,
                                      rates, internals)
    return {'counts': counts, 'incomplete': missing, 'complete': counts is not None
            and not missing}
