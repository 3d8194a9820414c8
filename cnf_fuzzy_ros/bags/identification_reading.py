"""
Reading the data of an identification from a rosbag2 bag: joint states and the torque.

What model/identification.py fits: per joint state (by its header stamp) the positions,
the velocities when the state carries them, and the torque held over the period after
it: the next state's effort when the effort is finite in every state (the effort of a
state is the torque applied over the period before it, as plant_sim publishes it and as
a ros2_control hardware interface reads it before the controller writes the next
command), else the controller's command answering the state.  The commands come from the
controller's internals (each row names the state it answered and holds the torque it
sent) when the bag has them, else from /effort_controller/commands, each command matched
to the joint state received last at or before it (a command has no stamp; it answers
that state), in the order of the bag's custom_data ``joints`` (else the model's).

Opening and decoding go through the package's bag layer (bags.storage.open_bag,
bags.cdr.TopicDecoder, wire.cdr_layout.multiarray_data); topic names and types are the
roles of bags.run_reading.  Every problem raises BagError naming the bag and the rule.
"""

from dataclasses import dataclass
import os

from cnf_fuzzy_ros.bags.cdr import TopicDecoder
from cnf_fuzzy_ros.bags.run_reading import default_topics, ROLE_BY_KEY
from cnf_fuzzy_ros.bags.storage import bag_messages, BagError, open_bag
from cnf_fuzzy_ros.bags.writer import header_stamp_ns, JOINTS_KEY
from cnf_fuzzy_ros.wire import topic_contract
from cnf_fuzzy_ros.wire.cdr_layout import multiarray_data
import numpy as np

__all__ = ['BagError', 'IdentificationData', 'read_identification_data']

#: The topics this reader takes (bags.run_reading role keys).
ROLE_KEYS = ('joint_states', 'internals', 'commands')


@dataclass
class IdentificationData:
    """
    The samples of one bag, in the order of ``joints``, sorted by stamp.

    ``t`` (N,) [s] from the first state's stamp; ``q``, ``qdot`` (N, n) (``qdot`` None
    when the states carry no velocity); ``tau`` (N, n) [N*m], NaN where no torque was
    found for a state; ``torque_source`` says which: 'effort', 'internals' or 'commands'.
    """

    path: str
    joints: tuple
    t: np.ndarray
    q: np.ndarray
    qdot: object
    tau: np.ndarray
    torque_source: str
    counts: dict

    @property
    def name(self):
        return os.path.basename(os.path.normpath(self.path))


def _collect(path, readers, topics):
    """Return {topic: [(receive time [ns], raw)]} of the wanted ``topics``, in bag order."""
    found = {topic: [] for topic in topics}
    selections = [(reader, [c for c in reader.connections if c.topic in found])
                  for reader in readers]
    for connection, timestamp, raw in bag_messages(path, selections):
        found[connection.topic].append((int(timestamp), raw))
    return found


def read_identification_data(path, joints, topics=None, joints_source='the URDF'):
    """
    Read the bag at ``path`` for an identification of the arm whose joints are ``joints``.

    ``topics``: {role key: topic} overrides (keys of :data:`ROLE_KEYS`); ``joints_source``
    names where ``joints`` come from, for the error messages.  Raises BagError: no joint
    states, joint states that do not name every joint, a wrong type on a topic, or no
    torque (no finite effort, and neither internals nor commands).
    """
    names = default_topics()
    names.update({k: v for k, v in (topics or {}).items() if v})
    wanted = {key: names[key] for key in ROLE_KEYS}
    joints = tuple(joints)
    with open_bag(path) as (readers, _, custom, _note):
        types, counts = {}, {}
        for reader in readers:
            for connection in reader.connections:
                types.setdefault(connection.topic, connection.msgtype)
                counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        for key, topic in wanted.items():
            role = ROLE_BY_KEY[key]
            if topic in types and types[topic] != role.msgtype:
                raise BagError(f'{path}: topic {topic} ({role.description}) has type '
                               f'{types[topic]}, expected {role.msgtype}; name the right topic '
                               f'with {role.option}')
        state_topic = wanted['joint_states']
        if not counts.get(state_topic):
            present = ', '.join(sorted(types)) or 'none'
            raise BagError(f'{path}: no messages on {state_topic} (sensor_msgs/msg/JointState; '
                           f"use {ROLE_BY_KEY['joint_states'].option} for another topic); topics "
                           f'in the bag: {present}')
        raws = _collect(path, readers, set(wanted.values()))
    states = raws[state_topic]
    decoder = TopicDecoder(path, state_topic, ROLE_BY_KEY['joint_states'].msgtype, joints)
    first = decoder.message([raw for _, raw in states[:1]], 0)
    missing = [j for j in joints if j not in first.name]
    if missing:
        raise BagError(f'{path}: the joint states name {list(first.name)}, not the joints of '
                       f'{joints_source} {list(joints)} (missing {missing}; rule: every '
                       'joint of the model, by name)')
    raw_states = [raw for _, raw in states]
    n = len(joints)
    try:
        stamps, q, qdot, effort = _decode_states(decoder, raw_states, first, n)
    except IndexError:
        raise BagError(f'{path}: a message on {state_topic} has fewer positions, velocities '
                       'or efforts than joint names') from None
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    received = {}     # a stamp sent twice: its first arrival
    for i, (when, raw) in enumerate(states):
        stamp = header_stamp_ns(raw)
        if stamp is None:
            head = decoder.message(raw_states, i).header.stamp
            stamp = topic_contract.stamp_ns(head.sec, head.nanosec)
        received.setdefault(stamp, when)
    receive = np.array([received[int(s)] for s in stamps], dtype=np.int64)
    q = q[order]
    qdot = None if qdot is None else qdot[order]
    effort = None if effort is None else effort[order]
    if effort is not None and np.isfinite(effort).all():
        # the effort of a state is the torque of the period before it (plant_sim; a
        # ros2_control interface reads it before the controller writes the next command)
        tau, source = np.vstack([effort[1:], np.full((1, n), np.nan)]), 'effort'
    else:
        tau, source = _commands(path, raws, wanted, stamps, receive, joints, custom, n)
    t = (stamps - stamps[0]) / 1e9
    return IdentificationData(os.fspath(path), joints, t, q, qdot, tau, source, counts)


def _decode_states(decoder, raws, first, n):
    """Return (stamps [ns], q, qdot or None, effort or None) of the joint states."""
    has_velocity = len(first.velocity) >= len(first.name)
    has_effort = len(first.effort) >= len(first.name)
    if has_velocity:
        states = decoder.joint_states(raws, 'state')
        stamps = np.array(list(states), dtype=np.int64)
        q = np.array([states[s][0] for s in stamps], dtype=float).reshape(-1, n)
        qdot = np.array([states[s][1] for s in stamps], dtype=float).reshape(-1, n)
    else:
        by_stamp = {}
        for i in range(len(raws)):
            message = decoder.message(raws, i)
            where = list(decoder.order.indices(message.name))
            by_stamp[topic_contract.stamp_ns(message.header.stamp.sec,
                                             message.header.stamp.nanosec)] = \
                np.asarray(message.position, dtype=float)[where]
        stamps = np.array(list(by_stamp), dtype=np.int64)
        q = np.array([by_stamp[s] for s in stamps], dtype=float).reshape(-1, n)
        qdot = None
    effort = None
    if has_effort:
        efforts = decoder.joint_states(raws, 'effort')
        effort = np.array([efforts.get(int(s), np.full(n, np.nan)) for s in stamps],
                          dtype=float).reshape(-1, n)
    return stamps, q, qdot, effort


def _commands(path, raws, wanted, stamps, receive, joints, custom, n):
    """Return (tau (N, n), source) from the internals or the commands; BagError if neither."""
    internals = raws[wanted['internals']]
    if internals:
        decoder = TopicDecoder(path, wanted['internals'], ROLE_BY_KEY['internals'].msgtype)
        rows = decoder.internals([raw for _, raw in internals])
        width = topic_contract.joints_of_width(len(rows[0]))
        recorded = _recorded_joints(custom) or joints
        order = _command_order(path, recorded, joints, width, wanted['internals'])
        index = topic_contract.internals_index(width)
        tau_fields = [index[f] for f in topic_contract.joint_fields('tau', width)]
        by_stamp = {}
        for row in rows:
            stamp = topic_contract.stamp_ns(int(row[index['state_stamp_sec']]),
                                            int(row[index['state_stamp_nanosec']]))
            by_stamp[stamp] = np.asarray(row, dtype=float)[tau_fields][order]
        held = np.array([by_stamp.get(int(s), np.full(n, np.nan)) for s in stamps])
        return held, 'internals'
    commands = raws[wanted['commands']]
    if not commands:
        raise BagError(f'{path}: no torque: the joint states carry no finite effort, and the '
                       f"bag has no messages on {wanted['internals']} or {wanted['commands']} "
                       f"(rule: effort in every state, or the controller's commands; "
                       f"{ROLE_BY_KEY['commands'].option} names another topic)")
    decoder = TopicDecoder(path, wanted['commands'], ROLE_BY_KEY['commands'].msgtype)
    held = np.full((len(stamps), n), np.nan)
    recorded = _recorded_joints(custom) or joints
    order = None
    position = np.argsort(receive, kind='stable')
    for i, (received, raw) in enumerate(commands):
        data = multiarray_data(raw)
        if data is None:
            data = decoder.message([raw], 0).data
        if order is None:
            order = _command_order(path, recorded, joints, len(data), wanted['commands'])
        if len(data) != len(recorded):
            raise BagError(f"{path}: command {i + 1} on {wanted['commands']} has "
                           f'{len(data)} entries, the joints are {list(recorded)}')
        # the state received last at or before the command: the state it answers
        k = np.searchsorted(receive[position], received, side='right') - 1
        if k >= 0:
            held[position[k]] = np.asarray(data, dtype=float)[order]
    return held, 'commands'


def _recorded_joints(custom):
    text = (custom or {}).get(JOINTS_KEY)
    return tuple(j.strip() for j in text.split(',') if j.strip()) if text else None


def _command_order(path, recorded, joints, width, topic):
    """Index of each of ``joints`` in the commands' order ``recorded`` (custom_data joints)."""
    if len(recorded) != width:
        raise BagError(f'{path}: {topic} holds {width} joints, the joints of the run are '
                       f"{list(recorded)} (custom_data joints, else the model's)")
    missing = [j for j in joints if j not in recorded]
    if missing:
        raise BagError(f'{path}: the commands on {topic} are for {list(recorded)} (custom_data '
                       f'joints), not the joints {list(joints)} (missing {missing})')
    return [recorded.index(j) for j in joints]
