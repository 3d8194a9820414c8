"""
Run the paper scenario over ROS 2, one run per controller, metrics from the topics.

plant_sim, trajectory_generator and cnf_controller run as three processes on one ROS
domain.

    python -m cnf_fuzzy_ros.apps.bringup                       # all four controllers, lockstep
    python -m cnf_fuzzy_ros.apps.bringup --controller cnf_af2 --mode realtime --duration 5
    python -m cnf_fuzzy_ros.apps.bringup --json metrics.json --out report/
    python -m cnf_fuzzy_ros.apps.bringup --urdf config/robots/ur5e.urdf   # any arm

``--urdf FILE`` runs the scenario on that arm: the bringup publishes the file on
/robot_description (transient local, as robot_state_publisher does) and the nodes run
with ``model.source: urdf`` and take the URDF from the topic.  Every parameter is the
schema's default, every per-joint one the arm's (model/robot_model.py), unless
``--config`` gives a parameter file; the URDF alone is enough.  A bad URDF (missing
file, not a URDF, ...) is one line naming it, and exit status 2 before any node starts.
Each run's JSON entry names its joints (``"joints"``).

``--jobs N`` runs up to N runs at a time (default: lockstep min(2, CPUs), realtime 1,
whose timing a concurrent run would disturb): a lockstep step waits on round trips
more than on CPU, so two runs share a 2-core machine with little loss each.  Run slot
k (0..N-1) is on ROS domain ``base + k``, base the ``--domain-id`` or ROS_DOMAIN_ID (0
when unset), so concurrent runs never see each other's topics; each slot's bringup side
(monitor, parameter client, /robot_description) has its own rclpy context on that
domain.  A failed run starts no new one; the runs under way finish, as make -j does.

A plain script, no launch system.  Each node is started as
``python -m cnf_fuzzy_ros.<module> --ros-args --params-file <config> -p ...`` in its own
process group; the metrics are computed from what an in-process monitor node
(run_monitor) received on /joint_states, /cnf_controller/internals and
/plant_sim/uncertainty, with the offline simulator's run_entry, so ``--json`` has the
offline schema.  When recording, the nodes are stopped only once the recorder's
``~/status`` says its bag holds the last message of every topic (at most
RECORDER_CATCHUP_S); after the recorder closed the bag, its messages per topic are
counted against bags.completeness.expected_counts into the run's ``bag_counts``, and
every topic short of its count gets a line on stderr and in the report.  On completion,
Ctrl-C or SIGTERM every node gets SIGINT, then SIGKILL after a grace period, and is
reaped.  Exit status: 0 ok, 1 a node failed or a run did
not complete, 2 bad arguments or configuration, 130 interrupted.

Unless ROS_AUTOMATIC_DISCOVERY_RANGE is set, the run stays on this machine (LOCALHOST):
a simulated controller must never reach a real robot's command topic.
"""

import argparse
import os
import queue
import shutil
import signal
import sys
import tempfile
import threading
import time

from cnf_fuzzy_ros.bags.completeness import bag_counts, expected_counts, incomplete_lines
from cnf_fuzzy_ros.bags.completeness import RunRates, topic_tally, topics_behind
from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.writer import recorder_command, run_bag_dir
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.orchestration.node_processes import log_tail, node_command, NodeProcesses
from cnf_fuzzy_ros.orchestration.node_processes import ProcessSpec, RECORDER, ros_value
from cnf_fuzzy_ros.orchestration.node_processes import STOP_GRACE_S
from cnf_fuzzy_ros.params.schema import ConfigError, CONTROLLER, default_config, PLANT
from cnf_fuzzy_ros.params.schema import SIM, single_point_clock_problems, TRAJECTORY
from cnf_fuzzy_ros.report.outputs import metrics_markdown, output_problems, write_outputs
from cnf_fuzzy_ros.ros.environment import ros_environment as isolated_environment
from cnf_fuzzy_ros.sim.simulation import run_entry
from cnf_fuzzy_ros.wire.topic_contract import DIVERGED_EXIT

#: After the recorder reports a publisher on every topic of the run, let the publishers'
#: side of the matching finish before the plant starts.
RECORDER_SETTLE_S = 1.0
MODES = ('lockstep', 'realtime')
#: The largest ROS domain id whose DDS ports fit in 16 bits (7400 + 250 * id + offsets).
MAX_DOMAIN_ID = 232
START_TIMEOUT_S = 60.0   # from process start to the first joint state
STALL_TIMEOUT_S = 20.0   # no new joint state for this long: the run is stuck
REALTIME_TAIL_S = 1.0    # realtime: wait this long for the last internals after the last state
LOCKSTEP_TAIL_S = 10.0   # lockstep: the answer to the last state comes, maybe late when busy
LOCKSTEP_TIMEOUT_S = 5.0
SPIN_SLICE_S = 0.05      # [s] of message handling between two looks at the processes
DRAIN_S = 0.5            # an incomplete run (diverged, realtime): last look at the queues
PROGRESS_PERIOD_S = 1.0
#: Waiting for the recorder to hold the last messages: its status comes with each flush
#: (0.25 s); a busy recorder may lag a few seconds behind a 1 kHz run.
RECORDER_CATCHUP_S = 30.0
#: ... but when its report has not changed for this long, what is missing will not come
#: (a publisher died: the plant exits on divergence).
RECORDER_STALL_S = 3.0


#: With --urdf: the nodes' arm is the URDF on /robot_description.
FROM_TOPIC = {'model.source': 'urdf', 'model.urdf': '', 'robot_description': ''}


def node_specs(config, controller, mode, duration, recording=False, model=None):
    """
    Return the process specs of the three nodes of one run.

    ``config``: the parameter file (None: none, the schema's and the arm's defaults);
    ``model``: parameters that select the arm, for every node (FROM_TOPIC with --urdf).
    """
    # the plant waits for the controller and the monitor, plus the recorder when recording
    listeners = 3 if recording else 2
    model = dict(model or {})
    return [
        ProcessSpec(PLANT, node_command('plant_node', config, {
            **model, 'simulation.mode': mode, 'simulation.stop_time': float(duration),
            # the trajectory generator follows the plant's simulated time, so the plant
            # publishes /clock in realtime too (in lockstep it always does)
            'use_sim_time': True,
            # the bringup releases it once its monitor listens (see run_one)
            'simulation.paused': True, 'simulation.wait_for_subscribers': listeners,
            # a slow answer on a busy machine must not become a miss (a dead node ends
            # the run anyway)
            'simulation.lockstep_timeout': LOCKSTEP_TIMEOUT_S})),
        ProcessSpec(TRAJECTORY, node_command('trajectory_node', config, {
            **model, 'use_sim_time': True})),
        ProcessSpec(CONTROLLER, node_command('controller_node', config, {
            **model, 'control.controller': controller, 'simulation.mode': mode,
            # the monitor (without a bag) or the recorder gets the internals of the first
            # step too
            'simulation.wait_for_internals_subscribers': 1,
            # the law runs on the stamps and the watchdog on the steady clock: wall time
            # spares the controller a /clock callback per period
            'use_sim_time': False})),
    ]


def extra_specs(controller, bag_dir, joints=None):
    """
    Return the specs of processes started alongside the three nodes of a run.

    The bag recorder, writing to ``bag_dir`` (None: --no-bag, nothing); ``joints`` (the
    run's, in the controller's order) go into the bag's custom_data.
    """
    if bag_dir is None:
        return []
    extra = ['-p', 'joints:=' + ros_value(list(joints))] if joints else []
    return [ProcessSpec(RECORDER, recorder_command(bag_dir, controller=controller,
                                                   extra_ros_args=extra))]


class RunFailed(RuntimeError):
    """A node exited or the run stopped making progress; the message says which."""


class RunInterrupted(Exception):
    """The bringup was asked to stop (Ctrl-C, SIGTERM) while a run was under way."""


class ProgressBoard:
    """
    The progress of the runs under way on stderr, shared by the runs' threads.

    On a terminal one updating line: a run's full text, or a short one per run joined
    with ' | ' while several go; a finished run or a message is a line of its own above
    it.  Elsewhere (a log) every update is a line of its own.
    """

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.lock = threading.Lock()
        self.active = {}   # label -> (text, short text), in the order the runs started
        self.shown = False

    def update(self, label, text, short):
        with self.lock:
            if not self.tty:
                self.stream.write(text + '\n')
            else:
                self.active[label] = (text, short)
                self._render()
            self.stream.flush()

    def line(self, text, label=None):
        """Write ``text`` as a line of its own; with ``label``, that run is done."""
        with self.lock:
            if label is not None:
                self.active.pop(label, None)
            if self.tty and self.shown:
                self.stream.write('\r\x1b[K')
                self.shown = False
            self.stream.write(text + '\n')
            if self.tty and self.active:
                self._render()
            self.stream.flush()

    def _render(self):
        texts = list(self.active.values())
        text = texts[0][0] if len(texts) == 1 else ' | '.join(short for _, short in texts)
        width = shutil.get_terminal_size().columns - 1
        self.stream.write('\r' + text[:width] + '\x1b[K')
        self.shown = True


class Progress:
    """One run's simulated time reached, speed and ETA, on a ProgressBoard."""

    def __init__(self, label, duration, board=None):
        self.label, self.duration = label, duration
        self.board = board or ProgressBoard()
        self.started = time.monotonic()
        self.last = 0.0

    def show(self, sim_time, final=False):
        now = time.monotonic()
        if not final and now - self.last < (PROGRESS_PERIOD_S if self.board.tty else 5.0):
            return
        self.last = now
        elapsed = now - self.started
        rate = sim_time / elapsed if elapsed > 0 else 0.0
        if final:
            self.board.line(f'{self.label}: {sim_time:.3f} s simulated in {elapsed:.1f} s',
                            self.label)
            return
        eta = (self.duration - sim_time) / rate if rate > 0 else float('inf')
        self.board.update(self.label, f'{self.label}: t = {sim_time:6.3f} / {self.duration:g} s'
                          f'  ({rate:5.2f}x real time, ETA {eta:4.0f} s)',
                          f'{self.label} {sim_time:.1f}/{self.duration:g} s {rate:.2f}x')


def run_one(args, controller, label, cfg, env, log_dir, context=None, stop=None, board=None):
    """Run the scenario for one controller; return (entry, series) or raise RunFailed."""
    return run_nodes(args, controller, label, cfg, env, log_dir, context, stop, board)()


def run_nodes(args, controller, label, cfg, env, log_dir, context=None, stop=None, board=None):
    """
    Run the nodes of one controller's run until they stopped; return its ``finish``.

    ``finish()`` reads what the run left (the closed bag, or the monitor's messages) and
    returns (entry, series); it raises RunFailed as this does.  The bringup calls it
    while the slot's next run starts: it needs no node, no DDS.
    ``context``: the rclpy context of the run's domain (None: the default one), which
    ``env`` (the nodes' environment) names too; ``stop``: a threading.Event that, once
    set, stops the run (RunInterrupted); ``board``: the ProgressBoard it reports on.
    """
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from cnf_fuzzy_ros.ros.transport import make_executor
    from cnf_fuzzy_ros.orchestration.run_monitor import MonitorError, RunMonitor
    period_ns = int(round(1e9 * cfg.dt))
    last_index = int(round(args.duration / cfg.dt)) - 1
    bag_dir = None if args.no_bag else run_bag_dir(args.bag, controller)
    rates = run_rates(args, period_ns)
    # a URDF arm's controller may get its model after its publishers are up
    # with a bag, F and internals are read from it afterwards: the monitor counts periods
    # one name per domain: rosout takes one logger name per process
    domain = env.get('ROS_DOMAIN_ID', '').strip() or '0'
    monitor = RunMonitor(cfg['joints'], last_index * period_ns, bag_path=bag_dir,
                         name='run_monitor' if context is None else f'run_monitor_{domain}',
                         wait_for_model=cfg['model.source'] == 'urdf',
                         last_diagnostics_ns=rates.last_diagnostic_ns(last_index + 1),
                         states_only=bag_dir is not None,
                         diagnostic_steps=rates.diagnostic_periods(last_index + 1),
                         context=context)
    executor = make_executor(context)
    executor.add_node(monitor)
    extra = extra_specs(controller, bag_dir, cfg.joints)
    specs = node_specs(args.config, controller, args.mode, args.duration,
                       recording=bool(extra), model=FROM_TOPIC if args.urdf else None) + extra
    processes = NodeProcesses(specs, env, log_dir)
    board = board or ProgressBoard()
    progress = Progress(label, args.duration, board)
    stop = stop or threading.Event()
    diverged = None
    plant_parameters = AsyncParameterClient(monitor, f'/{PLANT}')
    release = None   # the request that unpauses the plant
    recorder_ready_at = None if extra else 0.0
    try:
        processes.start()
        started = last_seen = time.monotonic()
        newest = None
        last_state_at = None
        while rclpy.ok(context=context) and not monitor.complete:
            if stop.is_set():
                raise RunInterrupted(label)
            # take messages for a while before the housekeeping below: at 1 kHz three
            # topics arrive, and a process poll per message would slow the monitor down
            slice_end = time.monotonic() + SPIN_SLICE_S
            while not monitor.complete and time.monotonic() < slice_end:
                executor.spin_once(timeout_sec=SPIN_SLICE_S)
            now = time.monotonic()
            if recorder_ready_at is None and _recorder_hears_all(monitor, rates, last_index):
                recorder_ready_at = now
            if (release is None and monitor.ready and plant_parameters.services_are_ready()
                    and recorder_ready_at is not None
                    and now - recorder_ready_at >= RECORDER_SETTLE_S):
                release = plant_parameters.set_parameters(
                    [Parameter('simulation.paused', value=False)])
            if release is not None and release.done():
                result = release.result().results[0]
                if not result.successful:
                    raise RunFailed(f'cannot start the plant: {result.reason}')
            if monitor.newest_state_ns != newest:
                newest, last_seen = monitor.newest_state_ns, now
                if newest == monitor.last_stamp_ns:
                    last_state_at = now
            for proc in processes.exited():
                if proc.spec.name == PLANT and proc.returncode == DIVERGED_EXIT:
                    diverged = proc
                    break
                raise RunFailed(f'{proc.spec.name} exited with status {proc.returncode}:\n'
                                + log_tail(proc.log_path))
            if diverged is not None:
                break
            tail = REALTIME_TAIL_S if args.mode == 'realtime' else LOCKSTEP_TAIL_S
            if last_state_at is not None and now - last_state_at > tail:
                break   # the answer to the last state never came
            if newest is None and now - started > START_TIMEOUT_S:
                raise RunFailed(f'no joint state within {START_TIMEOUT_S:g} s of the start')
            if newest is not None and now - last_seen > STALL_TIMEOUT_S:
                raise RunFailed(f'no new joint state for {STALL_TIMEOUT_S:g} s')
            progress.show((newest or 0) / 1e9)
        if not monitor.complete:
            # take what is still queued (the answer to the last state, or to the state
            # the arm diverged after)
            drain_until = time.monotonic() + DRAIN_S
            while rclpy.ok(context=context) and time.monotonic() < drain_until:
                executor.spin_once(timeout_sec=0.02)
        progress.show((newest or 0) / 1e9 + cfg.dt, final=True)
        if extra:
            behind = wait_for_recorder(executor, monitor, processes, period_ns, rates,
                                       args.mode, stop=stop)
            if stop.is_set():
                raise RunInterrupted(label)
            if behind:
                board.line(f'cnf_fuzzy_bringup: {label}: the recorder has not got the last '
                           f'messages of {", ".join(behind)}; stopping the nodes anyway')
    finally:
        killed = processes.stop()
        if killed:
            board.line(f'cnf_fuzzy_bringup: {label}: {", ".join(killed)} did not stop within '
                       f'{STOP_GRACE_S:g} s of SIGINT; killed')
        executor.remove_node(monitor)
        monitor.destroy_node()
        executor.shutdown()

    def finish():
        try:
            if bag_dir is None:
                series, unmatched = monitor.series()
                with_f = monitor.uncertainty
            else:
                recorded = read_run(bag_dir, cfg.joints)
                series, unmatched = recorded.series()
                with_f = recorded.uncertainty or {}
        except (MonitorError, BagError) as error:
            raise RunFailed(str(error)) from None
        if len(series) == 0:
            raise RunFailed('no control step crossed the topics')
        if diverged is not None:
            entry = run_entry(controller, series, cfg, 'diverged', float(series.t[-1]) + cfg.dt,
                              _diverged_reason(diverged.log_path))
        else:
            entry = run_entry(controller, series, cfg)
        entry['label'] = label
        if bag_dir is not None:
            entry['bag'] = bag_dir
            periods, steps, decimated = run_steps(monitor, rates, args.mode)
            entry['bag_counts'], entry['bag_incomplete'] = recorded_counts(
                bag_dir, periods, steps, rates, decimated, monitor.recorder_peaks)
            for line in entry['bag_incomplete']:
                board.line(f'cnf_fuzzy_bringup: {label}: bag {bag_dir} is incomplete: '
                           + line)
        wall = (monitor.last_state_at or 0.0) - (monitor.first_state_at or 0.0)
        entry['transport'] = {'mode': args.mode, 'domain_id': int(domain),
                              'states': len(monitor.states),
                              'steps': len(series), 'unmatched_internals': unmatched,
                              # (without F for each state, the compensation error is None)
                              'states_without_uncertainty': sum(
                                  1 for key in monitor.states if key not in with_f),
                              'diagnostics_decimation': rates.decimation,
                              'wall_s': round(wall, 3),
                              'steps_per_s': round(len(monitor.states) / wall, 1) if wall
                              else None}
        return entry, series

    return finish


def run_rates(args, period_ns):
    """Return the bags.completeness.RunRates of the run's node configurations."""
    plant, trajectory = args.node_configs[PLANT], args.node_configs[TRAJECTORY]
    return RunRates.of_run(args.mode, period_ns,
                           plant['simulation.realtime_diagnostics_decimation'],
                           use_sim_time=True,   # node_specs: the plant publishes /clock
                           window_rate=trajectory['reference.window_rate'],
                           window_duration=trajectory['reference.window_duration'],
                           clock_rate=plant['simulation.clock_rate'])


def run_steps(monitor, rates, mode):
    """
    Return (periods, steps, decimated steps) the nodes have sent, from the monitor.

    Periods: the joint states it received.  Lockstep: every internals row the monitor
    received is a step; with a bag (the monitor counts states only) every state is
    answered, as the plant advances only then.  Realtime: every state is answered (the
    plant does not wait for it, the run waits REALTIME_TAIL_S for the last answers),
    and the internals answer the states k with k mod N = 0.
    """
    periods = len(monitor.states)
    if mode == 'lockstep' and not monitor.states_only:
        return periods, len(monitor.internals), len(monitor.internals)
    # (lockstep with a bag: the plant advances only once a state is answered)
    return periods, periods, rates.diagnostic_periods(periods)


def wait_for_recorder(executor, monitor, processes, period_ns, rates=None, mode='lockstep',
                      timeout=RECORDER_CATCHUP_S, stop=None):
    """
    Spin until the recorder reports the last message of every topic; return those behind.

    What the nodes have sent is what the monitor received: its joint states (periods)
    and internals (control steps, :func:`run_steps`), with the rule of
    bags.completeness.topics_behind at the run's ``rates``.
    Returns [] once all are flushed to the bag; the topics still behind when the
    recorder exits, its report stays the same for RECORDER_STALL_S or ``timeout`` [s]
    passes; nothing once ``stop`` (a threading.Event) is set.
    """
    rates = rates or RunRates(period_ns=period_ns)
    periods, steps, decimated = run_steps(monitor, rates, mode)
    deadline = time.monotonic() + timeout
    recorders = [p for p in processes.procs if p.spec.name == RECORDER]
    seen, changed_at = None, time.monotonic()
    while True:
        now = time.monotonic()
        if monitor.recorder_progress != seen:
            seen, changed_at = dict(monitor.recorder_progress), now
        behind = topics_behind(seen, periods, steps, period_ns, rates, decimated)
        if stop is not None and stop.is_set():
            return []
        if not behind or now > deadline or now - changed_at > RECORDER_STALL_S or any(
                p.poll() is not None for p in recorders):
            return behind
        executor.spin_once(timeout_sec=SPIN_SLICE_S)


def recorded_counts(bag_dir, periods, steps, rates=None, decimated_steps=None,
                    recorder_peaks=None):
    """
    Return ({topic: {'expected', 'recorded', 'messages'}}, [line per incomplete topic]).

    Counted from the closed bag against bags.completeness.expected_counts at the run's
    ``rates``; an unreadable bag gives no counts and one line saying why.  The lines
    quote ``recorder_peaks`` (the recorder's last peak lag and queue wait per topic).
    """
    try:
        tally = topic_tally(bag_dir)
    except BagError as error:
        return None, [f'cannot count its messages: {error}']
    counts = bag_counts(expected_counts(periods, steps, rates, decimated_steps), tally)
    return counts, incomplete_lines(counts, recorder_peaks)


def bag_counts_markdown(entries):
    """Return the report's table of recorded vs expected messages per run and topic."""
    recorded = [e for e in entries if e.get('bag_counts')]
    if not recorded:
        return ''
    topics = list(recorded[0]['bag_counts'])
    lines = ['Bags: messages recorded / expected per topic (stamped topics: distinct '
             'stamps).', '', '| run | ' + ' | '.join(f'`{t}`' for t in topics) + ' |',
             '|---|' + '---|' * len(topics)]
    for entry in recorded:
        counts = entry['bag_counts']
        lines.append(f"| {entry['label']} | " + ' | '.join(
            f"{counts[t]['recorded']} / {counts[t]['expected']}" if t in counts else '-'
            for t in topics) + ' |')
    problems = [f"- {e['label']}: {line}"
                for e in entries for line in e.get('bag_incomplete', [])]
    lines += (['', 'Incomplete bags:', ''] + problems) if problems else \
        ['', 'Every bag is complete.']
    return '\n'.join(lines)


def _recorder_hears_all(monitor, rates, last_index):
    """
    Return True once the recorder has matched the publisher of every topic due in the run.

    From its ~/status: no first message of a topic is lost to a late match (the
    reference windows: the trajectory generator's publisher may meet the recorder after
    the plant's t_0 on a busy machine).
    """
    due = [topic for topic, count in expected_counts(last_index + 1, last_index + 1,
                                                     rates).items() if count]
    return all(monitor.recorder_publishers.get(topic, 0) >= 1 for topic in due)


def _diverged_reason(log_path):
    for line in reversed(log_tail(log_path, 50).splitlines()):
        if 'diverged at' in line:
            return line.split(': ', 1)[-1].strip()
    return 'the plant diverged'


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='cnf_fuzzy_bringup',
        description='Run the paper scenario with the plant, trajectory and controller nodes '
                    'as processes over DDS.')
    parser.add_argument('--duration', type=float, default=20.0,
                        help='simulated time per run [s] (default 20)')
    parser.add_argument('--mode', choices=MODES, default='lockstep',
                        help='lockstep (deterministic, default) or realtime (1 kHz wall clock)')
    parser.add_argument('--controller', default='all',
                        help='one of ' + ', '.join(CONTROLLERS) + ', a comma-separated list '
                        'of them, or all (default: all, one run each)')
    parser.add_argument('--jobs', type=int, metavar='N',
                        help='runs at a time (default: lockstep min(2, CPUs), realtime 1); '
                        'run slot k (0..N-1) is on ROS_DOMAIN_ID base + k, base the '
                        '--domain-id or ROS_DOMAIN_ID (0 when unset), so concurrent runs do '
                        'not see each other; 1: one run after the other on the base domain')
    parser.add_argument('--config', help='ROS 2 parameter file (default: config/paper.yaml; '
                        "with --urdf: none, the arm's defaults)")
    parser.add_argument('--urdf', metavar='FILE',
                        help='run on the arm of this URDF: published on /robot_description, '
                        'the nodes run with model.source urdf')
    parser.add_argument('--json', metavar='PATH',
                        help='write the metrics JSON here (schema of cnf_fuzzy_sim --json)')
    parser.add_argument('--out', metavar='DIR', default=os.path.join('out', 'bringup'),
                        help='write the report (figures, series, metrics.json, report.md) '
                        'and the node logs here (default: out/bringup)')
    parser.add_argument('--bag', metavar='DIR',
                        help='record each run to a rosbag2 bag under DIR (default: '
                        '<--out>/bags), one <stamp>_<controller> bag per run')
    parser.add_argument('--no-bag', action='store_true', help='do not record bags')
    parser.add_argument('--domain-id', type=int,
                        help="ROS_DOMAIN_ID of the runs, the base of --jobs' domains "
                        "(default: the environment's)")
    return parser.parse_args(argv)


def check_args(args):
    """Validate the arguments and the config before any process starts; return the Config."""
    if not args.duration > 0:
        raise ConfigError([f'--duration {args.duration}: must be > 0'])
    names = [name.strip() for name in args.controller.split(',')]
    if names == ['all']:
        names = list(CONTROLLERS)
    if any(name not in CONTROLLERS for name in names) or len(set(names)) != len(names):
        raise ConfigError([f'--controller {args.controller!r}: must be one of '
                           + ', '.join(CONTROLLERS) + ', a list of distinct ones, or all'])
    args.controllers = names
    if args.domain_id is not None and not 0 <= args.domain_id <= MAX_DOMAIN_ID:
        raise ConfigError([f'--domain-id {args.domain_id}: must be in 0..{MAX_DOMAIN_ID}'])
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError([f'--jobs {args.jobs}: must be >= 1'])
    if args.jobs is None:
        args.jobs = default_jobs(args.mode)
    args.base_domain = base_domain(args.domain_id)
    last = args.base_domain + min(args.jobs, len(names)) - 1
    if last > MAX_DOMAIN_ID:
        raise ConfigError([f'--jobs {args.jobs}: run slot k is on ROS domain '
                           f'{args.base_domain} + k, and {last} is past {MAX_DOMAIN_ID}; '
                           'lower --jobs or --domain-id'])
    problems = output_problems(args.json, args.out)
    if problems:
        raise ConfigError(problems)
    if args.urdf is not None and not args.urdf.strip():
        raise ConfigError(["--urdf '': must name a URDF file"])
    if args.config:
        args.config = os.path.abspath(args.config)
    elif args.urdf is None:
        args.config = default_config()
    if args.bag is None:
        args.bag = os.path.join(args.out, 'bags')
    args.urdf_text = None
    model = {}
    if args.urdf is not None:
        # every node's configuration is checked with the file itself; the nodes get its
        # text from the topic
        given, args.urdf = args.urdf, os.path.abspath(args.urdf)
        model = {**FROM_TOPIC, 'model.urdf': args.urdf}
        try:
            cfg = _check_configs(args.config, model, args)
            with open(args.urdf, encoding='utf-8') as stream:
                args.urdf_text = stream.read()
        except ConfigError as error:
            label = f"'model.urdf' ({args.urdf})"
            raise ConfigError([problem.replace(label, f'--urdf {given}')
                               for problem in error.problems]) from None
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError([f'--urdf {given}: cannot be read ({error})']) from None
        return cfg
    return _check_configs(args.config, model, args)


def default_jobs(mode):
    """Return the default --jobs: lockstep min(2, CPUs this process may use), realtime 1."""
    if mode == 'realtime':
        return 1   # a concurrent run would take the CPU a 1 kHz deadline needs
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:   # not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def base_domain(domain_id=None, environ=None):
    """
    Return the ROS domain of run slot 0: ``domain_id``, else ROS_DOMAIN_ID, else 0.

    Raises ConfigError for a ROS_DOMAIN_ID that is not an integer in 0..MAX_DOMAIN_ID.
    """
    if domain_id is not None:
        return domain_id
    value = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not value:
        return 0   # rmw's default domain
    try:
        domain = int(value)
    except ValueError:
        domain = -1
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise ConfigError([f'ROS_DOMAIN_ID {value!r}: must be an integer in 0..{MAX_DOMAIN_ID}'])
    return domain


def _check_configs(config, model, args=None):
    """
    Load the configuration of every node and of the run; return the run's (SIM).

    With ``args``, the nodes' configurations go to ``args.node_configs`` (run_rates).
    """
    nodes = {node: load_config(config, node, model)
             for node in (PLANT, TRAJECTORY, CONTROLLER)}
    # the generator runs on the plant's /clock here (node_specs): refused before any
    # process starts, as the node itself would refuse
    problems = single_point_clock_problems(nodes[TRAJECTORY])
    if problems:
        raise ConfigError(problems)
    if args is not None:
        args.node_configs = nodes
    return load_config(config, SIM, model)


def ros_environment(args):
    """Environment of the bringup and its nodes: one domain, localhost unless set."""
    return isolated_environment(domain_id=args.domain_id, keep_discovery_range=True)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_all(args, names, cfg, env, log_root, board):
    """
    Run ``names`` up to ``args.jobs`` at a time; return (results, failures, interrupted).

    Slot k (a thread) runs one controller after another on ROS domain
    ``args.base_domain + k``, in its own rclpy context (with --urdf, its own latched
    /robot_description).  ``results``: {index in names: (entry, series)}; ``failures``:
    [(index, label, RunFailed, log dir)]; a failure starts no new run, the runs under
    way finish.  Ctrl-C or SIGTERM (KeyboardInterrupt here, in the main thread) stops
    every run and its processes; ``interrupted`` is then True.  An unexpected error of a
    slot is raised here once every slot has stopped.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    pending = queue.SimpleQueue()
    for index, name in enumerate(names):
        pending.put((index, name))
    stop, no_more = threading.Event(), threading.Event()
    results, failures, errors = {}, [], []
    # waited on instead of Thread.join: a KeyboardInterrupt inside join() can leave the
    # thread looking stopped while it runs (Python 3.11)
    finished = [threading.Event() for _ in range(min(args.jobs, len(names)))]
    finishers = []   # (thread, its Event), one per run whose nodes have stopped

    def finish(index, label, log_dir, finish_run, done):
        try:
            results[index] = finish_run()
        except RunFailed as error:
            failures.append((index, label, error, log_dir))
            no_more.set()
        except BaseException as error:   # a bug: raised in the main thread, after the rest
            errors.append(error)
            no_more.set()
        finally:
            done.set()

    def slot(k):
        domain = args.base_domain + k
        slot_env = dict(env, ROS_DOMAIN_ID=str(domain))
        context = rclpy.Context()
        description = None
        try:
            rclpy.init(context=context, domain_id=domain,
                       signal_handler_options=SignalHandlerOptions.NO)
            if args.urdf_text is not None:
                from cnf_fuzzy_ros.ros.robot_description import DescriptionPublisher
                # latched for every run of the slot (transient local): DDS serves each
                # node that joins
                description = DescriptionPublisher(
                    args.urdf_text, 'cnf_fuzzy_bringup_description', context=context)
            while not (stop.is_set() or no_more.is_set()):
                try:
                    index, name = pending.get_nowait()
                except queue.Empty:
                    return
                label = name if len(names) == 1 else f'{name} ({index + 1}/{len(names)})'
                log_dir = os.path.join(log_root, name)
                os.makedirs(log_dir, exist_ok=True)
                try:
                    finish_run = run_nodes(args, name, label, cfg, slot_env, log_dir,
                                           context, stop, board)
                except RunFailed as error:
                    failures.append((index, label, error, log_dir))
                    no_more.set()
                    continue
                # read the bag and compute the entry while the slot's next run starts
                done = threading.Event()
                thread = threading.Thread(target=finish, name=f'finish {name}',
                                          args=(index, label, log_dir, finish_run, done))
                finishers.append((thread, done))
                thread.start()
        except RunInterrupted:
            pass
        except BaseException as error:   # a bug: raised in the main thread, after the rest
            errors.append(error)
            no_more.set()
        finally:
            if description is not None:
                description.destroy_node()
            rclpy.try_shutdown(context=context)
            finished[k].set()

    slots = [threading.Thread(target=slot, args=(k,), name=f'bringup slot {k}')
             for k in range(len(finished))]
    interrupted = False
    try:
        for thread in slots:
            thread.start()
        if args.out:
            # import matplotlib and draw a first figure now, while the runs go
            from cnf_fuzzy_ros.report.figures import warm_up
            warm_up()
        for thread, done in zip(slots, finished):
            while thread.ident is not None and not done.wait(0.1):
                pass
    except KeyboardInterrupt:
        interrupted = True
        stop.set()
        for thread, done in zip(slots, finished):
            while thread.ident is not None and not done.is_set():
                try:
                    done.wait(0.1)
                except KeyboardInterrupt:
                    pass   # the slots are stopping their processes already
    for thread in slots:
        if thread.ident is not None:
            thread.join()
    # the slots have stopped, so no finisher is added any more; each takes seconds
    for thread, done in finishers:
        while not done.is_set():
            try:
                done.wait(0.1)
            except KeyboardInterrupt:
                interrupted = True
        thread.join()
    if errors:
        raise errors[0]
    return results, sorted(failures, key=lambda failure: failure[0]), interrupted


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        cfg = check_args(args)
    except ConfigError as error:
        for problem in error.problems:   # one line each, as a node refuses to start
            print(f'cnf_fuzzy_bringup: {problem}', file=sys.stderr)
        return 2
    env = ros_environment(args)
    os.environ.update(env)
    if cfg['model.source'] == 'urdf':
        # compile the n-joint kernels (or load them from Numba's cache) once, here, so
        # that the node processes load them instead of compiling at the same time
        from cnf_fuzzy_ros.control import joint_space_kernels
        joint_space_kernels.warm_up()
    names = args.controllers
    log_root = os.path.join(args.out, 'logs') if args.out else tempfile.mkdtemp(
        prefix='cnf_fuzzy_bringup_')
    signal.signal(signal.SIGTERM, _interrupt)
    board = ProgressBoard()
    results, failures, interrupted = run_all(args, names, cfg, env, log_root, board)
    status = 130 if interrupted else 1 if failures else 0
    for _, label, error, log_dir in failures:
        board.line(f'cnf_fuzzy_bringup: run failed: {label}: {error}\n(node logs: {log_dir})')
    if interrupted:
        board.line('\ncnf_fuzzy_bringup: interrupted; nodes stopped')
    entries, runs = [], []
    for index in sorted(results):
        (entry, series), name = results[index], names[index]
        entry['label'] = name
        entries.append(entry)
        runs.append((name, series, CONTROLLERS[name].adaptive_law is not None))
    if entries:
        sys.stdout.write(metrics_markdown(entries))
        if args.urdf:
            title = f'{os.path.basename(args.urdf)} over ROS 2 (bringup)'
            source = f"URDF: {args.urdf} (joints {', '.join(cfg.joints)}); config: " + (
                args.config or "the arm's defaults")
        else:
            title, source = 'Paper scenario over ROS 2 (bringup)', f'Config: {args.config}'
        path = write_outputs(entries, runs, args.json, args.out, cfg['control.torque_limit'],
                             title, f'{source}; {args.mode}; {args.duration:g} s at '
                             f'{1.0 / cfg.dt:.0f} Hz; metrics from the topics.\n\n'
                             + bag_counts_markdown(entries))
        if path:
            print(f'report: {path}', file=sys.stderr)
    if status == 0 and not args.out:
        shutil.rmtree(log_root, ignore_errors=True)
    return status


if __name__ == '__main__':
    sys.exit(main())
