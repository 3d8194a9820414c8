"""
Is a recorded run complete?  Expected and recorded messages per topic (ROS-free).

"One message per period on every recorded topic at its configured rate."  What the
nodes publish in a run of ``periods`` joint states t_0 .. t_{N-1} answered by ``steps``
control steps (a complete run of D s at rate r: periods = steps = D r), with the rates
of :class:`RunRates` (N the diagnostics decimation: 1 in lockstep, and in realtime
simulation.realtime_diagnostics_decimation, 0 = off; C = control_rate /
simulation.clock_rate, the periods from one /clock tick to the next):

| topic                        | expected                                              |
|------------------------------|-------------------------------------------------------|
| /joint_states                | periods (t_0 .. t_{N-1})                               |
| /plant_sim/uncertainty       | the periods k with k mod N = 0 (every one in lockstep) |
| /clock                       | the periods k with k mod C = 0 when simulated time is |
|                              | in use, else none                                      |
| /cnf_controller/internals    | the steps answering a state k with k mod N = 0         |
| /effort_controller/commands  | steps + 1 (the zero effort at shutdown)                |
| /joint_reference             | single points: periods + 1 stamps (t_0 .. t_N, one    |
|                              | period ahead; on sim time they need a tick per point); |
|                              | windows: one per window period T_w of simulated time   |
|                              | (rounded up to a clock tick), stamped 0, T_w,          |
|                              | 2 T_w .. <= t_{N-1}                                    |

On stamped topics (a std_msgs/Header or a Time first) the recorded count is the number
of distinct stamps: the trajectory generator sends its current points again to every
subscriber that appears before t_0, so a recorder may hold t_0 and t_1 twice.  The
internals are counted by message: a row is stamped in its data.
"""

from dataclasses import dataclass

from cnf_fuzzy_ros.bags.storage import BagError, open_bag
from cnf_fuzzy_ros.bags.writer import header_stamp_ns, starts_with_stamp, TYPESTORE
from cnf_fuzzy_ros.params.schema import SPECS
from cnf_fuzzy_ros.params.transport_rules import clock_decimation
from cnf_fuzzy_ros.wire import topic_contract
from rosbags.typesys import get_typestore

__all__ = ['bag_counts', 'decimated_count', 'expected_counts', 'gap_text', 'incomplete_lines',
           'RunRates', 'stamp_gaps', 'topic_tally', 'topics_behind']

#: Published by the controller only when it stops: not there before the nodes stop.
SHUTDOWN_MESSAGES = {topic_contract.EFFORT_COMMANDS: 1}


@dataclass(frozen=True)
class RunRates:
    """
    The configured rates of a run's diagnostics, clock and reference.

    ``decimation``: ~/uncertainty and ~/internals for the periods k with k mod N = 0
    (1: every period, as in lockstep; 0: none).  ``clock``: /clock published
    (simulated time in use), for the periods k with k mod ``clock_decimation`` = 0
    (control_rate / simulation.clock_rate); the trajectory generator then follows it.
    ``window_period_ns``: the reference's window period 1 / reference.window_rate in
    simulated time (0: single-point streaming).  ``period_ns``: the control period (also
    the reference grid's).  The default is a lockstep run with single points at 1 kHz
    and /clock every period.
    """

    period_ns: int = 1_000_000
    decimation: int = 1
    clock: bool = True
    window_period_ns: int = 0
    clock_decimation: int = 1

    @classmethod
    def of_run(cls, mode, period_ns, decimation, use_sim_time, window_rate, window_duration,
               clock_rate=SPECS['simulation.clock_rate'].default):
        """Return the rates of a run of ``mode`` with these parameter values."""
        realtime = mode == 'realtime'
        return cls(period_ns=int(period_ns), decimation=int(decimation) if realtime else 1,
                   clock=not realtime or bool(use_sim_time),
                   window_period_ns=int(round(1e9 / window_rate)) if window_duration > 0
                   else 0,
                   clock_decimation=clock_decimation(1e9 / period_ns, clock_rate))

    def diagnostic_periods(self, periods):
        """Return how many of the periods k = 0 .. periods - 1 have k mod N = 0."""
        return decimated_count(periods, self.decimation)

    @property
    def tick_periods(self):
        """Return the periods from one time step of the trajectory generator to the next."""
        return self.clock_decimation if self.clock else 1

    def clock_ticks(self, periods):
        """Return how many /clock messages a run of ``periods`` states has."""
        return decimated_count(periods, self.clock_decimation) if self.clock else 0

    def last_tick(self, periods):
        """Return the index k of the last time step (a /clock tick) of the run."""
        return (periods - 1) // self.tick_periods * self.tick_periods

    @property
    def window_step_ns(self):
        """
        Return the simulated time between two windows' stamps [ns].

        The trajectory generator sends a window at the first /clock at or after the last
        window's time plus the window period: one window period rounded up to a tick
        (on wall time, to the grid).
        """
        tick_ns = self.tick_periods * self.period_ns
        return -(-self.window_period_ns // tick_ns) * tick_ns

    def reference_stamps(self, periods):
        """
        Return the distinct reference stamps of a run of ``periods`` states.

        Single points: t_0 .. t_N, one period ahead (on /clock the trajectory generator
        takes them only with a tick per grid point: transport_rules.single_point_clock_problems).
        """
        if not self.window_period_ns:
            return periods + 1
        if periods == 0:
            return 0
        return (periods - 1) * self.period_ns // self.window_step_ns + 1

    def last_reference_ns(self, periods):
        """Return the newest reference stamp a run of ``periods`` states has sent."""
        if not self.window_period_ns:
            return periods * self.period_ns
        step = self.window_step_ns
        return ((periods - 1) * self.period_ns // step) * step

    def last_diagnostic_ns(self, periods):
        """Return the stamp of the last decimated period, or None if there is none."""
        if not self.decimation or periods == 0:
            return None
        k = periods - 1
        return (k - k % self.decimation) * self.period_ns


def decimated_count(periods, decimation):
    """Return how many of k = 0 .. periods - 1 have k mod decimation = 0 (0: none)."""
    if decimation <= 0 or periods <= 0:
        return 0
    return (periods - 1) // decimation + 1


def expected_counts(periods, steps, rates=None, decimated_steps=None):
    """
    Return {topic: messages (distinct stamps on stamped topics)} of a finished run.

    ``rates``: RunRates (default: lockstep, single points).  ``decimated_steps``: the
    steps that answered a state with k mod N = 0 (default: ``steps`` at N = 1, else
    the decimated periods, every state answered).
    """
    rates = rates or RunRates()
    if decimated_steps is None:
        decimated_steps = steps if rates.decimation == 1 else rates.diagnostic_periods(periods)
    return {
        topic_contract.JOINT_STATES: periods,
        topic_contract.PLANT_UNCERTAINTY: rates.diagnostic_periods(periods),
        topic_contract.CLOCK: rates.clock_ticks(periods),
        topic_contract.CONTROLLER_INTERNALS: decimated_steps,
        topic_contract.EFFORT_COMMANDS: steps + SHUTDOWN_MESSAGES[topic_contract.EFFORT_COMMANDS],
        topic_contract.JOINT_REFERENCE: rates.reference_stamps(periods),
    }


def topics_behind(progress, periods, steps, period_ns, rates=None, decimated_steps=None):
    """
    Return the topics whose messages the recorder does not hold yet, before the stop.

    ``progress``: {topic: (messages, newest stamp [ns] or None)} as the recorder reports
    it.  The stamped topics are judged by their newest stamp (t_{N-1}; /clock its last
    tick; the references :meth:`RunRates.last_reference_ns`; F the last decimated
    period), the others by their count,
    without the messages sent at shutdown; a topic with nothing expected is never
    behind.  Returns [] when every topic of :func:`expected_counts` is there.
    """
    rates = rates or RunRates(period_ns=period_ns)
    last = (periods - 1) * period_ns
    last_ns = {topic_contract.JOINT_STATES: last,
               topic_contract.PLANT_UNCERTAINTY: rates.last_diagnostic_ns(periods),
               topic_contract.CLOCK: rates.last_tick(periods) * period_ns,
               topic_contract.JOINT_REFERENCE: rates.last_reference_ns(periods)}
    behind = []
    for topic, expected in expected_counts(periods, steps, rates, decimated_steps).items():
        messages, newest = progress.get(topic, (0, None))
        if expected == 0 and topic != topic_contract.EFFORT_COMMANDS:
            continue
        if topic in last_ns:
            done = periods == 0 or (newest is not None and newest >= last_ns[topic])
        else:
            done = messages >= expected - SHUTDOWN_MESSAGES.get(topic, 0)
        if not done:
            behind.append(topic)
    return behind


def topic_tally(path, stamps_of=None):
    """
    Return {topic: (messages, distinct stamps or None)} of the bag at ``path``.

    Reads every message's first bytes (no deserialization); stamps are counted on the
    topics whose type starts with a stamp.  ``stamps_of`` (a dict), when given, gets
    each stamped topic's set of stamps [ns].  Raises BagError for an unreadable bag.
    """
    typestore = get_typestore(TYPESTORE)
    tally = {}
    with open_bag(path) as (readers, _, _, _):
        for reader in readers:
            stamped = {}
            for connection in reader.connections:
                try:
                    stamped[connection.id] = starts_with_stamp(typestore, connection.msgtype)
                except KeyError:   # a type outside the Jazzy store: count only
                    stamped[connection.id] = False
                tally.setdefault(connection.topic, [0, set()])
            try:
                for connection, _, raw in reader.messages():
                    entry = tally[connection.topic]
                    entry[0] += 1
                    if stamped[connection.id]:
                        entry[1].add(header_stamp_ns(raw))
            except Exception as error:  # ReaderError, struct.error, sqlite3 errors ...
                raise BagError(f'{path} is corrupt: {error}') from None
    if stamps_of is not None:
        stamps_of.update({topic: stamps for topic, (_, stamps) in tally.items() if stamps})
    return {topic: (messages, len(stamps) if stamps else None)
            for topic, (messages, stamps) in tally.items()}


def stamp_gaps(stamps, gap_factor=1.5):
    """
    Return (first, last, [(before, after), ...]) of a topic's stamps [ns], or None.

    The step is the smallest difference between two stamps (the topic's period); a
    difference over ``gap_factor`` steps is a gap: no message stamped strictly between
    ``before`` and ``after``.  What is missing after ``last`` is the count's shortfall
    less the gaps'.
    """
    ordered = sorted(stamps)
    if not ordered:
        return None
    steps = [b - a for a, b in zip(ordered, ordered[1:]) if b > a]
    step = min(steps) if steps else 0
    gaps = [(a, b) for a, b in zip(ordered, ordered[1:]) if step and b - a > gap_factor * step]
    return ordered[0], ordered[-1], gaps


def gap_text(gaps, most=3):
    """Return where a topic's recorded stamps stop and which spans they skip, in seconds."""
    first, last, skipped = gaps
    text = f'stamps t = {first / 1e9:.3f} .. {last / 1e9:.3f} s'
    if skipped:
        spans = ', '.join(f'{a / 1e9:.3f}-{b / 1e9:.3f} s' for a, b in skipped[:most])
        more = f' and {len(skipped) - most} more' if len(skipped) > most else ''
        text += f', none between {spans}{more}'
    return text


def bag_counts(expected, tally):
    """
    Return {topic: {'expected', 'recorded', 'messages'}} for the topics of ``expected``.

    ``recorded`` counts distinct stamps on stamped topics and messages on the others;
    ``messages`` is every message of the topic in the bag.
    """
    out = {}
    for topic, want in expected.items():
        messages, stamps = tally.get(topic, (0, None))
        out[topic] = {'expected': int(want),
                      'recorded': int(stamps if stamps is not None else messages),
                      'messages': int(messages)}
    return out


def incomplete_lines(counts, recorder_peaks=None, stamps=None):
    """
    Return one line per topic with fewer recorded than expected messages.

    ``recorder_peaks`` ({topic: (peak lag, peak queue wait)}, the recorder's last
    ~/status values in ms as text) adds where the recorder stood on that topic;
    ``stamps`` ({topic: stamps [ns]}, topic_tally's ``stamps_of``) which stamps the bag
    holds (:func:`gap_text`): where they stop and the spans they skip.
    """
    lines = []
    for topic, count in counts.items():
        missing = count['expected'] - count['recorded']
        if missing > 0:
            line = f"{topic}: {count['recorded']} of {count['expected']} recorded " \
                   f'({missing} missing)'
            gaps = stamp_gaps((stamps or {}).get(topic, ()))
            if gaps is not None:
                line += '; ' + gap_text(gaps)
            lag, queue = (recorder_peaks or {}).get(topic, ('', ''))
            if lag or queue:
                line += (f"; the recorder's peak lag {lag or '-'} ms, "
                         f"{queue or '-'} ms of it in its reader's queue")
            lines.append(line)
    return lines
