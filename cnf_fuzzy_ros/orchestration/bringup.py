"""
The bringup's runs: the three nodes of one run as processes over DDS, watched to the end.

No argparse here (apps/bringup.py is the command line).  One run (:func:`run_nodes`):
plant_sim, trajectory_generator and cnf_controller started as
``python -m cnf_fuzzy_ros.<module> --ros-args --params-file <config> -p ...``, each in
its own process group (orchestration.node_processes), the bag recorder beside them when
recording, and an in-process monitor (orchestration.run_monitor) on the run's topics;
the plant is released once everything listens; the run ends with its last state (or a
stall, a node that exited, a divergence); the nodes get SIGINT, then SIGKILL after a
grace period; and ``finish()`` turns what the monitor or the bag holds into the run's
entry (sim.simulation.run_entry: the offline simulator's schema) and series.  Several
runs (:func:`run_all`) go ``jobs`` at a time, run slot k on ROS domain
``base_domain + k`` in its own rclpy context.  The benchmarks start the nodes with the
same command lines (:func:`node_specs`, :func:`extra_specs`) and count a bag's
messages the same way (:func:`recorded_counts`).
"""

from dataclasses import dataclass
import os
import queue
import shutil
import sys
import threading
import time

from cnf_fuzzy_ros.bags.completeness import bag_counts, expected_counts, incomplete_lines
from cnf_fuzzy_ros.bags.completeness import RunRates, topic_tally, topics_behind
from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.writer import recorder_command, run_bag_dir
from cnf_fuzzy_ros.orchestration.node_processes import log_tail, node_command, NodeProcesses
from cnf_fuzzy_ros.orchestration.node_processes import ProcessSpec, RECORDER, ros_value
from cnf_fuzzy_ros.orchestration.node_processes import STOP_GRACE_S
from cnf_fuzzy_ros.params.schema import ConfigError, CONTROLLER, PLANT, TRAJECTORY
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


#: A run on a URDF arm (the bringup's --urdf): the nodes take it from /robot_description.
FROM_TOPIC = {'model.source': 'urdf', 'model.urdf': '', 'robot_description': ''}


@dataclass(frozen=True)
class RunPlan:
    """
    What every run of one bringup shares (apps/bringup.py makes it from its arguments).

    ``config``: the nodes' parameter file (None: none, the schema's and the arm's
    defaults); ``mode``: one of MODES; ``duration``: simulated time per run [s];
    ``node_configs``: {node name: Config} of PLANT, TRAJECTORY and CONTROLLER (the rates
    a bag is counted against); ``bag_root``: record each run to a bag under it (None:
    no bag); ``urdf_text``: the arm's URDF, published on /robot_description for the
    nodes (None: the arm of ``config``); ``jobs`` runs at a time, run slot k on ROS
    domain ``base_domain + k``.
    """

    config: str
    mode: str
    duration: float
    node_configs: dict
    bag_root: str = None
    urdf_text: str = None
    jobs: int = 1
    base_domain: int = 0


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


def run_one(plan, controller, label, cfg, env, log_dir, context=None, stop=None, board=None):
    """Run the scenario for one controller; return (entry, series) or raise RunFailed."""
    return run_nodes(plan, controller, label, cfg, env, log_dir, context, stop, board)()


def run_nodes(plan, controller, label, cfg, env, log_dir, context=None, stop=None, board=None):
    """
    Run the nodes of one controller's run until they stopped; return its ``finish``.

    ``plan``: the :class:`RunPlan` every run of the bringup shares.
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
    last_index = int(round(plan.duration / cfg.dt)) - 1
    bag_dir = None if plan.bag_root is None else run_bag_dir(plan.bag_root, controller)
    rates = run_rates(plan, period_ns)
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
    specs = node_specs(plan.config, controller, plan.mode, plan.duration, recording=bool(extra),
                       model=FROM_TOPIC if plan.urdf_text is not None else None) + extra
    processes = NodeProcesses(specs, env, log_dir)
    board = board or ProgressBoard()
    progress = Progress(label, plan.duration, board)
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
            tail = REALTIME_TAIL_S if plan.mode == 'realtime' else LOCKSTEP_TAIL_S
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
                                       plan.mode, stop=stop)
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
            periods, steps, decimated = run_steps(monitor, rates, plan.mode)
            entry['bag_counts'], entry['bag_incomplete'] = recorded_counts(
                bag_dir, periods, steps, rates, decimated, monitor.recorder_peaks)
            for line in entry['bag_incomplete']:
                board.line(f'cnf_fuzzy_bringup: {label}: bag {bag_dir} is incomplete: '
                           + line)
        wall = (monitor.last_state_at or 0.0) - (monitor.first_state_at or 0.0)
        entry['transport'] = {'mode': plan.mode, 'domain_id': int(domain),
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


def run_rates(plan, period_ns):
    """Return the bags.completeness.RunRates of the run's node configurations."""
    plant, trajectory = plan.node_configs[PLANT], plan.node_configs[TRAJECTORY]
    return RunRates.of_run(plan.mode, period_ns,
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


def default_jobs(mode):
    """Return how many runs go at a time: lockstep min(2, CPUs we may use), realtime 1."""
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


def run_all(plan, names, cfg, env, log_root, board, while_running=None):
    """
    Run ``names`` up to ``plan.jobs`` at a time; return (results, failures, interrupted).

    Slot k (a thread) runs one controller after another on ROS domain
    ``plan.base_domain + k``, in its own rclpy context (with a URDF, its own latched
    /robot_description).  ``while_running()``, if given, is called once the slots have
    started (the bringup imports matplotlib then).  ``results``: {index in names:
    (entry, series)}; ``failures``: [(index, label, RunFailed, log dir)]; a failure
    starts no new run, the runs under way finish.  Ctrl-C or SIGTERM (KeyboardInterrupt
    here, in the main thread) stops every run and its processes; ``interrupted`` is
    then True.  An unexpected error of a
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
    finished = [threading.Event() for _ in range(min(plan.jobs, len(names)))]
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
        domain = plan.base_domain + k
        slot_env = dict(env, ROS_DOMAIN_ID=str(domain))
        context = rclpy.Context()
        description = None
        try:
            rclpy.init(context=context, domain_id=domain,
                       signal_handler_options=SignalHandlerOptions.NO)
            if plan.urdf_text is not None:
                from cnf_fuzzy_ros.ros.robot_description import DescriptionPublisher
                # latched for every run of the slot (transient local): DDS serves each
                # node that joins
                description = DescriptionPublisher(
                    plan.urdf_text, 'cnf_fuzzy_bringup_description', context=context)
            while not (stop.is_set() or no_more.is_set()):
                try:
                    index, name = pending.get_nowait()
                except queue.Empty:
                    return
                label = name if len(names) == 1 else f'{name} ({index + 1}/{len(names)})'
                log_dir = os.path.join(log_root, name)
                os.makedirs(log_dir, exist_ok=True)
                try:
                    finish_run = run_nodes(plan, name, label, cfg, slot_env, log_dir,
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
        if while_running is not None:
            while_running()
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
