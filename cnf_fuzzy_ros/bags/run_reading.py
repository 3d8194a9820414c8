"""
Reading a recorded run back from a rosbag2 bag, into the records the metrics are built from.

Reads what ``bag_recorder`` writes and what ``ros2 bag record`` writes with the same
topics (opening, recovery of killed recorders: bags.storage; decoding: bags.cdr).  Joint
states are mapped by joint name into the configured joint order, so the joint state may
carry other joints, in any order.  Every problem with the input raises
:class:`BagError`, whose message names the bag and what is missing or broken.
"""


from dataclasses import dataclass, field
import os
import time

from cnf_fuzzy_ros.bags.cdr import TopicDecoder
from cnf_fuzzy_ros.bags.storage import bag_messages, BagError, open_bag
from cnf_fuzzy_ros.bags.watchdog_marks import engagement_spans, not_recorded
from cnf_fuzzy_ros.bags.watchdog_marks import watchdog_statuses, watchdog_summary
from cnf_fuzzy_ros.bags.writer import CONTROLLER_KEY, header_stamp_ns, JOINTS_KEY
from cnf_fuzzy_ros.params.parameter_spec import CONTROLLER_NAMES
from cnf_fuzzy_ros.params.schema import defaults
from cnf_fuzzy_ros.wire import topic_contract

__all__ = ['BagError', 'default_topics', 'open_bag', 'read_run', 'RecordedRun', 'Role',
           'ROLES', 'ROLE_BY_KEY']


@dataclass(frozen=True)
class Role:
    """What the analysis reads from one topic: its default name, type and CLI option."""

    key: str
    default: str
    msgtype: str
    description: str
    required: bool

    @property
    def option(self):
        return '--topic-' + self.key.replace('_', '-')


ROLES = (
    Role('joint_states', topic_contract.JOINT_STATES,
         topic_contract.TOPIC_TYPES[topic_contract.JOINT_STATES], 'the joint states', True),
    Role('internals', topic_contract.CONTROLLER_INTERNALS,
         topic_contract.TOPIC_TYPES[topic_contract.CONTROLLER_INTERNALS],
         "the controller's internals", True),
    Role('uncertainty', topic_contract.PLANT_UNCERTAINTY,
         topic_contract.TOPIC_TYPES[topic_contract.PLANT_UNCERTAINTY],
         "the simulated plant's true uncertainty F", False),
    Role('commands', topic_contract.EFFORT_COMMANDS,
         topic_contract.TOPIC_TYPES[topic_contract.EFFORT_COMMANDS], 'the effort commands', False),
    Role('reference', topic_contract.JOINT_REFERENCE,
         topic_contract.TOPIC_TYPES[topic_contract.JOINT_REFERENCE], 'the reference', False),
    Role('clock', topic_contract.CLOCK, topic_contract.TOPIC_TYPES[topic_contract.CLOCK],
         'the simulated clock', False),
    Role('diagnostics', topic_contract.DIAGNOSTICS,
         topic_contract.TOPIC_TYPES[topic_contract.DIAGNOSTICS],
         "the controller's status (its watchdog's engagements)", False),
)
ROLE_BY_KEY = {role.key: role for role in ROLES}


def default_topics():
    """Return {role key: topic name} of the topic contract."""
    return {role.key: role.default for role in ROLES}


@dataclass
class RecordedRun:
    """
    What one bag holds for the analysis, for a run of n joints.

    ``joints``: the n joint names, in the order of every per-joint column;
    ``joints_from``: where that order came from (see :func:`read_run`); ``states``:
    {stamp_ns: (position(n), velocity(n))} of the joint states, in that order;
    ``internals``: one data array per control step (topic_contract.internals_fields(n));
    ``uncertainty``: {stamp_ns: effort(n)} or None when the bag has no such messages;
    ``counts``: messages per topic in the bag; ``custom_data``: the metadata's
    custom_data; ``recovered``: a note when the storage had to be recovered (killed
    recorder), else ''.
    """

    path: str
    storage: str
    topics: dict
    joints: tuple
    joints_from: str = ''
    states: dict = field(default_factory=dict)
    internals: list = field(default_factory=list)
    uncertainty: dict = None
    counts: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)
    custom_data: dict = field(default_factory=dict)
    recovered: str = ''
    watchdog_statuses: list = None
    watchdog_seen: int = 0

    @property
    def name(self):
        return os.path.basename(os.path.normpath(self.path))

    @property
    def controller(self):
        """Return the controller named by the bag's custom_data, or None."""
        name = (self.custom_data or {}).get(CONTROLLER_KEY)
        return name if name in CONTROLLER_NAMES else None

    def series(self):
        """Return (RunSeries, unmatched internals count) via topic_contract.series_from_records."""
        return topic_contract.series_from_records(self.states, self.internals, self.uncertainty,
                                                  n_joints=len(self.joints))

    def watchdog(self, series):
        """
        Return the run entry's ``watchdog`` block for ``series`` (a RunSeries of this run).

        bags.watchdog_marks.watchdog_summary of the engagement spans up to the series'
        last state, or ``{'recorded': False, 'why': ...}`` when the bag does not give
        them (no diagnostics recorded: a bag of an older recorder; statuses without the
        joint-state stamp: an older controller).
        """
        topic = self.topics.get('diagnostics', topic_contract.DIAGNOSTICS)
        if self.watchdog_statuses is None:
            return not_recorded(f'the bag has no {topic} messages')
        if not self.watchdog_statuses:
            return not_recorded(
                f'{self.watchdog_seen} input watchdog statuses on {topic}, none with the '
                'joint-state stamp (a controller older than that key)' if self.watchdog_seen
                else f'no input watchdog status on {topic}')
        end_ns = int(round(float(series.t[-1]) * 1e9)) if len(series) else 0
        return watchdog_summary(engagement_spans(self.watchdog_statuses, end_ns), end_ns,
                                topic)


def _custom_joints(custom):
    """Return the joint names recorded in a bag's custom_data, or None."""
    text = (custom or {}).get(JOINTS_KEY)
    return tuple(j.strip() for j in text.split(',') if j.strip()) if text else None


def read_run(path, joints=None, topics=None, progress=None):
    """
    Read the run recorded in a bag (ROS-free).

    Parameters
    ----------
    path : str
        A bag directory, or its .mcap / .db3 storage file.
    joints : list of str, optional
        The configured joint order (default: the bag's custom_data ``joints``; without
        it, the schema default when the internals have as many joints, else the joint
        states' names when they name exactly as many joints as the internals have).
    topics : dict, optional
        {role key: topic name} overrides of :func:`default_topics`.
    progress : callable, optional
        ``progress(messages read, messages to read, sim time [s], done)``, called about
        twice a second and at the end.

    Returns
    -------
    RecordedRun
        The run's joint states, internals and F; ``run.series()`` gives its RunSeries,
        ``run.joints_from`` says where the joints came from ('argument', 'custom_data',
        'schema default', 'joint states').

    Raises
    ------
    BagError
        An unreadable bag, or joints that do not match the internals' joint count.

    """
    names = default_topics()
    names.update({k: v for k, v in (topics or {}).items() if v})
    decoded = {names[key] for key in ('joint_states', 'internals', 'uncertainty',
                                      'diagnostics')}
    raws = {topic: [] for topic in decoded}
    with open_bag(path) as (readers, storage, custom, note):
        joints_from = 'argument' if joints is not None else ''
        if joints is None and _custom_joints(custom):
            joints, joints_from = _custom_joints(custom), 'custom_data'
        run = RecordedRun(os.fspath(path), storage, names, tuple(joints or ()), joints_from,
                          custom_data=custom, recovered=note)
        for reader in readers:
            for connection in reader.connections:
                run.types.setdefault(connection.topic, connection.msgtype)
                run.counts[connection.topic] = \
                    run.counts.get(connection.topic, 0) + connection.msgcount
        for key, topic in names.items():
            role = ROLE_BY_KEY[key]
            if topic in run.types and run.types[topic] != role.msgtype:
                raise BagError(f'{path}: topic {topic} ({role.description}) has type '
                               f'{run.types[topic]}, expected {role.msgtype}; name the right '
                               f'topic with {role.option}')
        wanted = [[c for c in r.connections if c.topic in decoded] for r in readers]
        total = sum(c.msgcount for connections in wanted for c in connections)
        _collect(path, readers, wanted, raws, total, progress, names['joint_states'])
    _check_required(run, names)
    internals = TopicDecoder(run.path, names['internals'], ROLE_BY_KEY['internals'].msgtype)
    run.internals = internals.internals(raws[names['internals']])
    _settle_joints(run, names, raws[names['joint_states']])
    joint_states = TopicDecoder(run.path, names['joint_states'],
                                ROLE_BY_KEY['joint_states'].msgtype, run.joints)
    run.states = joint_states.joint_states(raws[names['joint_states']], 'state')
    if raws[names['uncertainty']]:
        uncertainty = TopicDecoder(run.path, names['uncertainty'],
                                   ROLE_BY_KEY['uncertainty'].msgtype, run.joints)
        run.uncertainty = uncertainty.joint_states(raws[names['uncertainty']], 'effort')
    diagnostics = raws[names['diagnostics']]
    if diagnostics:
        decoder = TopicDecoder(run.path, names['diagnostics'],
                               ROLE_BY_KEY['diagnostics'].msgtype)
        run.watchdog_statuses, run.watchdog_seen = watchdog_statuses(
            decoder.message(diagnostics, i) for i in range(len(diagnostics)))
    return run


def _settle_joints(run, names, joint_states):
    """
    Give ``run`` its joints when the bag does not name them; check their count.

    The internals say how many joints n the controller had (their width); the schema
    default fits when it has n joints, else the first joint state's names when there
    are exactly n of them (assumed to be in the controller's order).
    """
    n_joints = topic_contract.joints_of_width(len(run.internals[0]))
    if not run.joints:
        default = tuple(defaults()['joints'])
        if len(default) == n_joints:
            run.joints, run.joints_from = default, 'schema default'
        else:
            decoder = TopicDecoder(run.path, names['joint_states'],
                                   ROLE_BY_KEY['joint_states'].msgtype)
            named = tuple(decoder.message(joint_states, 0).name)
            if len(named) != n_joints:
                raise BagError(
                    f"{run.path}: the internals on {names['internals']} are of {n_joints} "
                    f"joints and the bag does not name them (no custom_data 'joints'; the "
                    f'joint states name {len(named)}: {list(named)}); give the joints of the '
                    'run (cnf_fuzzy_analyze --config)')
            run.joints, run.joints_from = named, 'joint states'
    if len(run.joints) != n_joints:
        raise BagError(f"{run.path}: the internals on {names['internals']} are of {n_joints} "
                       f'joints, the joints of the run are {len(run.joints)}: '
                       f'{list(run.joints)} ({run.joints_from})')


def _collect(path, readers, wanted, raws, total, progress, state_topic):
    """Append every raw message of the ``wanted`` connections to ``raws[topic]``."""
    read = 0
    last_report = time.monotonic()
    for connection, _, raw in bag_messages(path, zip(readers, wanted)):
        raws[connection.topic].append(raw)
        read += 1
        if progress is not None and not read % 4096 \
                and time.monotonic() - last_report > 0.5:
            last_report = time.monotonic()
            progress(read, total, _last_stamp(raws[state_topic]), False)
    if progress is not None:
        progress(read, total, _last_stamp(raws[state_topic]), True)


def _last_stamp(joint_states):
    """Header stamp [s] of the last raw JointState, for progress reports (0 if none)."""
    stamp = header_stamp_ns(joint_states[-1]) if joint_states else None
    return 0.0 if stamp is None else stamp / 1e9


def _check_required(run, names):
    """Raise BagError naming each required topic the bag has no messages on."""
    missing = [ROLE_BY_KEY[key] for key in ('joint_states', 'internals')
               if not run.counts.get(names[key])]
    if not missing:
        return
    what = '; '.join(f'{names[r.key]} ({r.msgtype}, {r.description}; to read another topic '
                     f'use {r.option})' for r in missing)
    present = ', '.join(f'{t} ({run.types[t]}, {run.counts[t]} messages)'
                        for t in sorted(run.types)) or 'none'
    hint = f' [{run.recovered}]' if run.recovered else ''
    raise BagError(f'{run.path}: no messages on {what}. Topics in the bag: {present}{hint}')
