"""
One run of the bringup: the three nodes as processes over DDS, watched to the end.

No argparse here (apps/bringup.py is the command line). :func:`run_nodes`: plant_sim,
trajectory_generator and cnf_controller started as ``python -m cnf_fuzzy_ros.<module>
--ros-args --params-file <config> -p ...``, each in its own process group
(orchestration.node_processes, with the command lines of orchestration.run_plan), the bag
recorder beside them when recording, and an in-process monitor
(orchestration.run_monitor) on the run's topics; the controller is configured and
activated through its lifecycle services as ros2_control's spawner does
(ros.lifecycle_client; a refused configure is retried while a URDF may still come); the
plant is released once everything listens and the controller is active; the run ends with
its last state (or a stall, a node that exited, a divergence); the nodes get SIGINT, then
SIGKILL after a grace period; and the returned ``finish()`` turns what the monitor or the
bag holds into the run's entry (orchestration.run_results). orchestration.run_slots runs
several, ``jobs`` at a time.
"""

import threading
import time

from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.watchdog_marks import not_recorded
from cnf_fuzzy_ros.bags.writer import run_bag_dir
from cnf_fuzzy_ros.orchestration.node_processes import log_tail, NodeProcesses, STOP_GRACE_S
from cnf_fuzzy_ros.orchestration.progress_board import Progress, ProgressBoard
from cnf_fuzzy_ros.orchestration.run_plan import extra_specs, FROM_TOPIC, node_specs
from cnf_fuzzy_ros.orchestration.run_plan import RunFailed, RunInterrupted
from cnf_fuzzy_ros.orchestration.run_results import recorder_hears_all, run_rates, run_result
from cnf_fuzzy_ros.orchestration.run_results import SPIN_SLICE_S, wait_for_recorder
from cnf_fuzzy_ros.params.parameter_spec import CONTROLLER, PLANT
from cnf_fuzzy_ros.wire.topic_contract import DIVERGED_EXIT

#: After the recorder reports a publisher on every topic of the run, let the publishers'
#: side of the matching finish before the plant starts.
RECORDER_SETTLE_S = 1.0
START_TIMEOUT_S = 60.0   # from process start to the first joint state
STALL_TIMEOUT_S = 20.0   # no new joint state for this long: the run is stuck
REALTIME_TAIL_S = 1.0    # realtime: wait this long for the last internals after the last state
LOCKSTEP_TAIL_S = 10.0   # lockstep: the answer to the last state comes, maybe late when busy
DRAIN_S = 0.5            # an incomplete run (diverged, realtime): last look at the queues
CONFIGURE_RETRY_S = 0.5  # a refused configure (no URDF yet) is asked again after this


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

    from cnf_fuzzy_ros.ros.lifecycle_client import ANSWER_S, LifecycleClient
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
    spawner = Spawner(LifecycleClient(monitor, f'/{CONTROLLER}'), ANSWER_S)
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
            if recorder_ready_at is None and recorder_hears_all(monitor, rates, last_index):
                recorder_ready_at = now
            spawner.poll(now)
            if (release is None and monitor.ready and plant_parameters.services_are_ready()
                    and spawner.active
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
                raise RunFailed(f'no joint state within {START_TIMEOUT_S:g} s of the start'
                                + ('' if spawner.active else
                                   f'; {CONTROLLER} not active: {spawner.problem}'))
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
        entry, series = run_result(plan, controller, label, cfg, (series, unmatched, with_f),
                                   monitor, bag_dir, rates,
                                   None if diverged is None else diverged.log_path,
                                   int(domain), board)
        entry['watchdog'] = recorded.watchdog(series) if bag_dir is not None else \
            not_recorded('a run without a bag (--no-bag): they are read from its /diagnostics')
        return entry, series

    return finish


class Spawner:
    """
    Configure, then activate, the controller through its lifecycle services (a spawner).

    :meth:`poll` is called from the run's loop and never blocks; a refused configure
    (a URDF arm before its URDF arrived) is asked again after CONFIGURE_RETRY_S, until
    the run's START_TIMEOUT_S ends it; a refused activate is the run's failure.  An
    answer not there after ``answer_s`` (a service that got the request before it matched
    the reply reader drops the answer, on a loaded machine) is asked for through
    get_state, whose label decides the next transition.
    """

    def __init__(self, client, answer_s):
        self.client, self.answer_s = client, answer_s
        self.future, self.label, self.retry_at = None, None, 0.0
        self.asking_state, self.sent_at = False, 0.0
        self.active = False
        self.problem = 'its lifecycle services are not up yet'

    def poll(self, now):
        """Advance: send the next transition, or take the answer of the last one."""
        if self.active or not self.client.ready():
            return
        if self.future is None:
            if now >= self.retry_at:
                self.label = self.label or 'configure'
                self.future, self.asking_state = self.client.request(self.label), False
                self.sent_at = now
            return
        if not self.future.done():
            if now - self.sent_at > self.answer_s:    # a lost request or answer: ask the state
                service = self.client.get if self.asking_state else self.client.change
                service.remove_pending_request(self.future)
                self.problem = f'no answer to {self.label} within {self.answer_s:g} s'
                self.future, self.asking_state = self.client.state(), True
                self.sent_at = now
            return
        if self.asking_state:
            self._take_state(self.future.result().current_state.label)
            return
        success = self.future.result().success
        self.future = None
        if success and self.label == 'activate':
            self.active, self.problem = True, ''
        elif success:
            self.label = 'activate'
        elif self.label == 'configure':
            self.problem = 'configure refused (see its log)'
            self.retry_at = now + CONFIGURE_RETRY_S
        else:
            raise RunFailed(f'{CONTROLLER} refused to activate (see its log)')

    def _take_state(self, state):
        """Take the state read after a lost answer: it decides the next transition."""
        self.future = None
        if state == 'active':
            self.active, self.problem = True, ''
        elif state in ('inactive', 'unconfigured'):
            self.label = 'activate' if state == 'inactive' else 'configure'
        else:
            raise RunFailed(f'{CONTROLLER} is {state} (see its log)')
