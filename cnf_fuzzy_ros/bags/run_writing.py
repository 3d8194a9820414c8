"""
A run's series written into a bag as the messages the nodes exchange (ROS-free).

:func:`write_run_series` writes a sim.simulation RunSeries with bags.writer.BagWriter:
the benchmarks and the tests build their bags with it, so a bag read back
(bags.run_reading) can be compared with the run that made it.  :func:`internals_rows`
lays out the controller's ~/internals rows of a series; :func:`watchdog_messages` gives
the controller's /diagnostics of a watchdog that went through given modes.
"""

from cnf_fuzzy_ros.bags.writer import BagWriter, CONTROLLER_KEY, DEFAULT_TOPICS, JOINTS_KEY
from cnf_fuzzy_ros.bags.writer import TYPESTORE
from cnf_fuzzy_ros.safety.watchdog import ERROR, OK, RAMP_KEY, STATE_STAMP_KEY, STATUS_NAME
from cnf_fuzzy_ros.safety.watchdog import WARN
from cnf_fuzzy_ros.wire import topic_contract
from cnf_fuzzy_ros.wire.joint_order import JointOrder
import numpy as np
from rosbags.typesys import get_typestore

__all__ = ['internals_rows', 'watchdog_messages', 'write_run_series']

#: [s] between two periodic statuses of the controller (ros.controller_node).
STATUS_PERIOD = 1.0


def write_run_series(path, series, dt, joints, storage='mcap', controller=None,
                     state_names=None, start_ns=1_700_000_000_000_000_000, watchdog=None,
                     resume_ramp=0.2):
    """
    Write a RunSeries into a bag as the messages the nodes exchange; return the counts.

    One message per default topic per sample k, stamped t_k = k dt (sim time) and
    received at ``start_ns`` + t_k: the joint state (effort: the torque applied over the
    last period, as plant_sim publishes it), the plant's uncertainty, /clock, the
    reference point, the internals row (wire.topic_contract.internals_fields(n); fhat
    and the compute time from ``series.extra`` when present, else zeros) and the command.
    ``joints`` names the n joints of the series' (N, n) columns.  The joint states name
    ``state_names`` (default: ``joints``; other joints and any order are allowed, their
    entries are the joint's index).  ``watchdog``: optional, the watchdog's mode at each
    sample (N of 'active', 'engaged', 'resuming', ...): the bag then also holds the
    controller's /diagnostics (:func:`watchdog_messages`, ramp ``resume_ramp`` [s]), and
    no internals row for the samples in mode 'engaged' (the safe output has none).
    """
    ts = get_typestore(TYPESTORE)
    types = ts.types
    joints = list(joints)
    n_joints = len(joints)
    if series.n_joints != n_joints:
        raise ValueError(f'the series has {series.n_joints} joints, joints names {n_joints}: '
                         f'{joints}')
    state_names = list(state_names or joints)
    where = list(JointOrder(joints).indices(state_names))
    dt_ns = int(round(dt * 1e9))
    n = len(series)
    tau_applied = np.vstack([np.zeros((1, n_joints)), series.tau[:-1]]) if n \
        else np.zeros((0, n_joints))
    internals = internals_rows(series, [k * dt_ns for k in range(n)], dt)
    dim = types['std_msgs/msg/MultiArrayDimension']
    layout = types['std_msgs/msg/MultiArrayLayout']
    width = len(topic_contract.internals_fields(n_joints))
    internals_layout = layout(dim=[dim(label=topic_contract.internals_label(n_joints),
                                       size=width, stride=width)], data_offset=0)
    command_layout = layout(dim=[dim(label=topic_contract.COMMAND_LABEL, size=n_joints,
                                     stride=n_joints)], data_offset=0)
    time_type = types['builtin_interfaces/msg/Time']
    header = types['std_msgs/msg/Header']
    joint_state = types['sensor_msgs/msg/JointState']
    multi = types['std_msgs/msg/Float64MultiArray']
    trajectory = types['trajectory_msgs/msg/JointTrajectory']
    point = types['trajectory_msgs/msg/JointTrajectoryPoint']
    duration = types['builtin_interfaces/msg/Duration']
    clock = types['rosgraph_msgs/msg/Clock']

    def by_name(values):
        full = np.arange(len(state_names), dtype=float)
        full[where] = values
        return full

    statuses = {} if watchdog is None else dict(watchdog_messages(
        [k * dt_ns for k in range(n)], watchdog, resume_ramp))
    bag = BagWriter(path, storage)
    for topic in DEFAULT_TOPICS + (() if watchdog is None else (topic_contract.DIAGNOSTICS,)):
        bag.add_topic(topic, topic_contract.TOPIC_TYPES[topic])
    if controller:
        bag.set_custom_data(CONTROLLER_KEY, controller)
    bag.set_custom_data(JOINTS_KEY, ','.join(joints))
    try:
        for k in range(n):
            sec, nanosec = topic_contract.split_ns(k * dt_ns)
            stamp = time_type(sec=sec, nanosec=nanosec)
            received = start_ns + k * dt_ns
            head = header(stamp=stamp, frame_id='')
            messages = (
                (topic_contract.CLOCK, clock(clock=stamp)),
                (topic_contract.JOINT_REFERENCE, trajectory(
                    header=head, joint_names=joints, points=[point(
                        positions=series.q_ref[k].copy(), velocities=series.qdot_ref[k].copy(),
                        accelerations=np.zeros(n_joints), effort=np.zeros(0),
                        time_from_start=duration(sec=0, nanosec=0))])),
                (topic_contract.JOINT_STATES, joint_state(
                    header=head, name=state_names, position=by_name(series.q[k]),
                    velocity=by_name(series.qdot[k]), effort=by_name(tau_applied[k]))),
                (topic_contract.PLANT_UNCERTAINTY, joint_state(
                    header=head, name=state_names, position=np.zeros(0),
                    velocity=np.zeros(0), effort=by_name(series.uncertainty[k]))),
                (topic_contract.CONTROLLER_INTERNALS, multi(layout=internals_layout,
                                                            data=internals[k])),
                (topic_contract.EFFORT_COMMANDS, multi(layout=command_layout,
                                                       data=series.tau[k].copy())),
            )
            if watchdog is not None and watchdog[k] == 'engaged':
                messages = tuple(m for m in messages
                                 if m[0] != topic_contract.CONTROLLER_INTERNALS)
            if k in statuses:
                messages += ((topic_contract.DIAGNOSTICS, statuses[k]),)
            for topic, message in messages:
                bag.write(topic, received, ts.serialize_cdr(message, message.__msgtype__))
    finally:
        counts = bag.close()
    return counts


def internals_rows(series, stamps_ns, dt):
    """
    Return the internals data of every sample of ``series``, shape (N, 10 n + 5).

    Placed by name through wire.topic_contract.internals_index(n), n the series' joint
    count; row k answers the joint state stamped ``stamps_ns[k]``.  e = q - q_ref and
    edot = qdot - qdot_ref, as the controller computes them.
    """
    n_joints = series.n_joints
    index = topic_contract.internals_index(n_joints)
    n = len(series)
    rows = np.zeros((n, len(index)))

    def put(names, values):
        rows[:, [index[name] for name in names]] = np.asarray(values, dtype=float).reshape(n, -1)

    def each(group):
        return topic_contract.joint_fields(group, n_joints)

    put(('state_stamp_sec', 'state_stamp_nanosec'),
        [topic_contract.split_ns(stamp) for stamp in stamps_ns])
    put(each('e'), series.q - series.q_ref)
    put(each('edot'), series.qdot - series.qdot_ref)
    put(each('q_ref'), series.q_ref)
    put(each('qdot_ref'), series.qdot_ref)
    put(each('fhat'), series.extra.get('fhat', np.zeros((n, n_joints))))
    put(each('compensation'), series.compensation)
    put(('theta_norm',), series.theta_norm)
    put(each('rho'), series.rho)
    put(each('accel_saturated'), series.accel_saturated)
    put(each('torque_saturated'), series.torque_saturated)
    put(each('tau'), series.tau)
    put(('compute_time_us',), series.extra.get('compute_time_us', np.zeros(n)))
    put(('dt',), np.full(n, float(dt)))
    return rows


def watchdog_messages(stamps_ns, modes, resume_ramp=0.2, node='cnf_controller'):
    """
    Return [(k, DiagnosticArray)]: the input watchdog statuses of a run, as the node sends them.

    ``modes[k]``: the watchdog's mode when it took the joint state stamped
    ``stamps_ns[k]``.  A status goes out at each switch into or out of 'engaged'
    (the node's on_change) and at every STATUS_PERIOD of the stamps, with the mode, the
    engagement count, the state's stamp (STATE_STAMP_KEY) and the ramp (RAMP_KEY).
    """
    types = get_typestore(TYPESTORE).types
    key_value = types['diagnostic_msgs/msg/KeyValue']
    status_type = types['diagnostic_msgs/msg/DiagnosticStatus']
    array = types['diagnostic_msgs/msg/DiagnosticArray']
    header, time_type = types['std_msgs/msg/Header'], types['builtin_interfaces/msg/Time']
    levels = {'engaged': ERROR, 'active': OK}
    out, engagements, next_periodic, before = [], 0, 0, None
    for k, (stamp, mode) in enumerate(zip(stamps_ns, modes)):
        switched = before is not None and (mode == 'engaged') != (before == 'engaged')
        if mode == 'engaged' and before != 'engaged' and before is not None:
            engagements += 1
        before = mode
        if not switched and stamp < next_periodic:
            continue
        if not switched:
            next_periodic = stamp + int(STATUS_PERIOD * 1e9)
        values = [key_value(key=name, value=value) for name, value in (
            ('mode', mode), ('engagements', str(engagements)),
            (STATE_STAMP_KEY, str(int(stamp))), (RAMP_KEY, f'{resume_ramp:g}'))]
        sec, nanosec = topic_contract.split_ns(stamp)
        out.append((k, array(header=header(stamp=time_type(sec=sec, nanosec=nanosec),
                                           frame_id=''),
                             status=[status_type(level=levels.get(mode, WARN),
                                                 name=f'{node}: {STATUS_NAME}', message=mode,
                                                 hardware_id='', values=values)])))
    return out
