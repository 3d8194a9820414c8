"""
What a run of the bringup left, turned into its entry: the monitor's messages or the bag.

No ROS here (the executor and the monitor are handed in).  :func:`run_result` reads the
closed bag (or the monitor's messages) and returns the run's entry
(sim.simulation.run_entry: the offline simulator's schema, with the transport and the
bag's counts) and series; :func:`wait_for_recorder` waits until the recorder holds the
last messages; :func:`recorded_counts` counts a bag's messages against what the nodes
sent, as the benchmarks do too.
"""

import os
import time

from cnf_fuzzy_ros.bags.completeness import bag_counts, expected_counts, incomplete_lines
from cnf_fuzzy_ros.bags.completeness import RunRates, topic_tally, topics_behind
from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.orchestration.node_processes import log_tail, RECORDER
from cnf_fuzzy_ros.orchestration.run_plan import RunFailed
from cnf_fuzzy_ros.params.parameter_spec import PLANT, TRAJECTORY
from cnf_fuzzy_ros.sim.simulation import run_entry

SPIN_SLICE_S = 0.05      # [s] of message handling between two looks at the processes
#: Waiting for the recorder to hold the last messages: its status comes with each flush
#: (0.25 s); a busy recorder may lag a few seconds behind a 1 kHz run.
RECORDER_CATCHUP_S = 30.0
#: ... but when its report has not changed for this long, what is missing will not come
#: (a publisher died: the plant exits on divergence).
RECORDER_STALL_S = 3.0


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
    quote ``recorder_peaks`` (the recorder's last peak lag and queue wait per topic) and,
    on stamped topics, where the recorded stamps stop and the spans they skip.
    """
    stamps = {}
    try:
        tally = topic_tally(bag_dir, stamps)
    except BagError as error:
        return None, [f'cannot count its messages: {error}']
    counts = bag_counts(expected_counts(periods, steps, rates, decimated_steps), tally)
    return counts, incomplete_lines(counts, recorder_peaks, stamps)


#: Written into an incomplete bag's directory (rosbag2 reads only the files its
#: metadata lists): what the bag lacks, one line per topic, as the bringup prints it.
INCOMPLETE_NOTE = 'incomplete.txt'


def write_incomplete_note(bag_dir, lines):
    """Write ``lines`` (recorded_counts') to the bag's INCOMPLETE_NOTE, if there are any."""
    if lines and os.path.isdir(bag_dir):
        with open(os.path.join(bag_dir, INCOMPLETE_NOTE), 'w', encoding='utf-8') as stream:
            stream.write('This bag is incomplete:\n' + ''.join(f'{line}\n' for line in lines))


def recorder_hears_all(monitor, rates, last_index):
    """
    Return True once the recorder has matched the publisher of every topic due in the run.

    From its ~/status: no first message of a topic is lost to a late match (the
    reference windows: the trajectory generator's publisher may meet the recorder after
    the plant's t_0 on a busy machine).
    """
    due = [topic for topic, count in expected_counts(last_index + 1, last_index + 1,
                                                     rates).items() if count]
    return all(monitor.recorder_publishers.get(topic, 0) >= 1 for topic in due)


def diverged_reason(log_path):
    """Return why the plant diverged, from the last lines of its log."""
    for line in reversed(log_tail(log_path, 50).splitlines()):
        if 'diverged at' in line:
            return line.split(': ', 1)[-1].strip()
    return 'the plant diverged'


def run_result(plan, controller, label, cfg, read, monitor, bag_dir, rates, diverged_log,
               domain, board):
    """
    Return (entry, series) of one finished run; RunFailed if no control step crossed.

    ``read``: (series, unmatched internals, {state key: F}) from the monitor or the bag
    (``bag_dir``, None without one); ``monitor``: the run's RunMonitor (its states,
    timing and the recorder's peaks); ``diverged_log``: the plant's log when it diverged
    (None: it did not); ``domain``: the run's ROS domain; ``board``: the ProgressBoard
    that gets a line per incomplete topic of the bag.  The entry is
    sim.simulation.run_entry's, with the label, the bag and its counts, and the
    transport (mode, domain, states, steps, wall time).
    """
    series, unmatched, with_f = read
    if len(series) == 0:
        raise RunFailed('no control step crossed the topics')
    if diverged_log is not None:
        entry = run_entry(controller, series, cfg, 'diverged', float(series.t[-1]) + cfg.dt,
                          diverged_reason(diverged_log))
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
        write_incomplete_note(bag_dir, entry['bag_incomplete'])
    wall = (monitor.last_state_at or 0.0) - (monitor.first_state_at or 0.0)
    entry['transport'] = {'mode': plan.mode, 'domain_id': domain,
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
