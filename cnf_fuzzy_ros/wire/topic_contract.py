"""
Topic contract of the package and the conversion of received records into a RunSeries.

ROS-free: names and field orders only, so the nodes, the bringup's monitor, the bag
recorder and the bag analysis all agree.  The message types are named as strings.  An
arm of n joints sends internals_fields(n) on the internals topic (its layout label:
internals_label(n)) and n efforts; INTERNALS_FIELDS is the paper's 2-joint case.

| topic                          | type                               | from -> to              |
|--------------------------------|------------------------------------|-------------------------|
| /joint_states                  | sensor_msgs/msg/JointState         | plant (driver) -> ctrl  |
| /effort_controller/commands    | std_msgs/msg/Float64MultiArray     | ctrl -> plant (driver)  |
| /joint_reference               | trajectory_msgs/msg/JointTrajectory| trajectory -> ctrl      |
| /cnf_controller/internals      | std_msgs/msg/Float64MultiArray     | ctrl -> analysis        |
| /plant_sim/uncertainty         | sensor_msgs/msg/JointState (effort)| plant -> analysis       |
| /clock                         | rosgraph_msgs/msg/Clock            | plant -> all (sim time) |
| /diagnostics                   | diagnostic_msgs/msg/DiagnosticArray| ctrl -> operator        |
"""

import functools
import types

from cnf_fuzzy_ros.evaluation.metrics import RunSeries
import numpy as np

JOINT_STATES = '/joint_states'
EFFORT_COMMANDS = '/effort_controller/commands'
JOINT_REFERENCE = '/joint_reference'
CONTROLLER_INTERNALS = '/cnf_controller/internals'
PLANT_UNCERTAINTY = '/plant_sim/uncertainty'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'

#: Exit status of a plant_sim whose state diverged (the run is over).
DIVERGED_EXIT = 3

TOPIC_TYPES = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    EFFORT_COMMANDS: 'std_msgs/msg/Float64MultiArray',
    JOINT_REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    CONTROLLER_INTERNALS: 'std_msgs/msg/Float64MultiArray',
    PLANT_UNCERTAINTY: 'sensor_msgs/msg/JointState',
    CLOCK: 'rosgraph_msgs/msg/Clock',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}

#: Per-joint field groups of the internals data, in order; each is named ``<group><j>``.
_HEAD_GROUPS = ('e', 'edot', 'q_ref', 'qdot_ref', 'fhat', 'compensation')
_TAIL_GROUPS = ('rho', 'accel_saturated', 'torque_saturated', 'tau')
#: Entries of the internals data that do not depend on the joint count.
_SCALAR_FIELDS = 5
#: Label of the effort command's layout.dim[0] (size: the joint count).
COMMAND_LABEL = 'joints'


def joint_fields(group, n_joints):
    """Return the internals fields of one per-joint group: ``<group>1`` .. ``<group>n``."""
    return tuple(f'{group}{j}' for j in range(1, n_joints + 1))


@functools.lru_cache(maxsize=None)
def internals_fields(n_joints):
    """
    Entries of the internals message data of an n-joint controller, in order.

    Also its layout.dim[0].label (:func:`internals_label`): the state stamp (sec,
    nanosec), e1..en, edot1..edotn, q_ref, qdot_ref, fhat, compensation (per joint),
    theta_norm, rho, accel_saturated, torque_saturated, tau (per joint), compute_time_us
    and dt: 10 n + 5 entries.
    """
    if isinstance(n_joints, bool) or not isinstance(n_joints, int) or n_joints < 1:
        raise ValueError(f'n_joints = {n_joints!r}: must be an integer >= 1')
    return ('state_stamp_sec', 'state_stamp_nanosec',
            *(name for group in _HEAD_GROUPS for name in joint_fields(group, n_joints)),
            'theta_norm',
            *(name for group in _TAIL_GROUPS for name in joint_fields(group, n_joints)),
            'compute_time_us', 'dt')


@functools.lru_cache(maxsize=None)
def internals_index(n_joints):
    """Return {field: position} in the internals data of an n-joint controller (read-only)."""
    return types.MappingProxyType(
        {name: i for i, name in enumerate(internals_fields(n_joints))})


@functools.lru_cache(maxsize=None)
def internals_label(n_joints):
    """Return the internals layout.dim[0].label of an n-joint controller (fields, comma-joined)."""
    return ','.join(internals_fields(n_joints))


def joints_of_width(width):
    """
    Return the joint count n of internals data with ``width`` entries (10 n + 5).

    Raises ValueError for a width no joint count gives.
    """
    n, rest = divmod(int(width) - _SCALAR_FIELDS, len(_HEAD_GROUPS) + len(_TAIL_GROUPS))
    if rest or n < 1:
        raise ValueError(f'internals data of {width} entries: not 10 n + 5 for any joint count '
                         'n >= 1 (topic_contract.internals_fields)')
    return n


def joints_of_label(label):
    """
    Return the joint count n whose :func:`internals_label` is ``label``.

    Raises ValueError, naming the first field that differs, for any other label.
    """
    fields = tuple(label.split(','))
    try:
        n = joints_of_width(len(fields))
    except ValueError:
        raise ValueError(f'internals layout label {label!r} has {len(fields)} fields: not '
                         'topic_contract.internals_fields(n) for any n (10 n + 5 fields)') \
            from None
    expected = internals_fields(n)
    for i, (got, want) in enumerate(zip(fields, expected)):
        if got != want:
            raise ValueError(f'internals layout label {label!r}: field {i + 1} is {got!r}, '
                             f'expected {want!r} of topic_contract.internals_fields({n})')
    return n


#: The paper's 2-joint arm (kept for the callers that predate n joints).
INTERNALS_FIELDS = internals_fields(2)
INTERNALS_INDEX = dict(internals_index(2))
INTERNALS_LABEL = internals_label(2)


def stamp_ns(sec, nanosec):
    """builtin_interfaces/Time as integer nanoseconds."""
    return int(sec) * 1_000_000_000 + int(nanosec)


def split_ns(nanoseconds):
    """Return integer nanoseconds as the Time fields (sec, nanosec): the inverse of stamp_ns."""
    sec, nanosec = divmod(int(nanoseconds), 1_000_000_000)
    return sec, nanosec


def internals_row(state_stamp, controller, tau, compute_time_us, dt, q_ref, qdot_ref):
    """
    Return the internals data list for one control step of a controllers.TrackingController.

    ``state_stamp`` is (sec, nanosec) of the joint state the step answered; ``tau``,
    ``q_ref``, ``qdot_ref`` and the controller's per-joint internals have n entries, its
    ``error`` 2 n (e, then edot): the fields of :func:`internals_fields` (n).
    """
    sa, st = controller.accel_saturated, controller.torque_saturated
    if len(tau) == 2:   # the paper's arm at 1 kHz: no per-entry iteration
        return [float(state_stamp[0]), float(state_stamp[1]), *controller.error,
                float(q_ref[0]), float(q_ref[1]), float(qdot_ref[0]), float(qdot_ref[1]),
                *controller.fhat, *controller.compensation, controller.theta_norm,
                *controller.rho, float(sa[0]), float(sa[1]), float(st[0]), float(st[1]),
                float(tau[0]), float(tau[1]), float(compute_time_us), float(dt)]
    return [float(state_stamp[0]), float(state_stamp[1]), *controller.error,
            *map(float, q_ref), *map(float, qdot_ref),
            *controller.fhat, *controller.compensation, controller.theta_norm, *controller.rho,
            *map(float, sa), *map(float, st), *map(float, tau),
            float(compute_time_us), float(dt)]


def _joint_count(n_joints, internals, states):
    """Joint count: the argument, else the first record's width, else a state's, else 2."""
    if n_joints is not None:
        internals_fields(n_joints)   # checks it
        return n_joints
    if internals:
        return joints_of_width(len(internals[0]))
    for position, _ in states.values():
        return len(position)
    return 2


def series_from_records(states, internals, uncertainty=None, n_joints=None):
    """
    Build a RunSeries of (N, n) arrays from what crossed the topics.

    ``states``: {stamp_ns: (position(n), velocity(n))} from /joint_states, already in
    the configured joint order.  ``internals``: list of data sequences from
    /cnf_controller/internals (one per control step, the fields of
    :func:`internals_fields` (n)).  ``uncertainty``: optional {stamp_ns: effort(n)} from
    /plant_sim/uncertainty; without it (a real robot) the uncertainty and compensation
    columns are zeros and ``extra['has_uncertainty']`` is False, so the compensation
    error is reported as None.  ``n_joints``: n (default: from the width of the internals
    records).  Rows are the internals records whose state stamp is in ``states``, ordered
    by stamp; returns (series, unmatched_count).  Raises ValueError when a record or a
    state does not have n joints.
    """
    n_joints = _joint_count(n_joints, internals, states)
    fields = internals_fields(n_joints)
    ix = internals_index(n_joints)
    width = len(fields)
    for i, record in enumerate(internals):
        if len(record) != width:
            raise ValueError(f'internals record {i + 1} has {len(record)} entries, expected '
                             f'{width} (topic_contract.internals_fields({n_joints}))')
    rows, unmatched = [], 0
    for record in internals:
        key = stamp_ns(record[ix['state_stamp_sec']], record[ix['state_stamp_nanosec']])
        state = states.get(key)
        if state is None:
            unmatched += 1
            continue
        rows.append((key, state, record))
    rows.sort(key=lambda row: row[0])
    n = len(rows)
    if rows and not len(rows[0][1][0]) == len(rows[0][1][1]) == n_joints:
        raise ValueError(f'the joint states have {len(rows[0][1][0])} positions and '
                         f'{len(rows[0][1][1])} velocities; the internals are of {n_joints} '
                         'joints')
    t = np.array([row[0] for row in rows], dtype=np.int64)
    q = np.array([row[1][0] for row in rows], dtype=float).reshape(n, n_joints)
    qdot = np.array([row[1][1] for row in rows], dtype=float).reshape(n, n_joints)
    data = np.array([row[2] for row in rows], dtype=float).reshape(n, width)

    def group(name):
        return data[:, [ix[field] for field in joint_fields(name, n_joints)]]

    have_f = uncertainty is not None and all(row[0] in uncertainty for row in rows)
    f = (np.array([uncertainty[row[0]] for row in rows], dtype=float).reshape(n, n_joints)
         if have_f else np.zeros((n, n_joints)))
    series = RunSeries(
        t=t / 1e9, q=q, qdot=qdot,
        q_ref=group('q_ref'), qdot_ref=group('qdot_ref'),
        tau=group('tau'), uncertainty=f,
        compensation=group('compensation') if have_f else np.zeros((n, n_joints)),
        theta_norm=data[:, ix['theta_norm']], rho=group('rho'),
        accel_saturated=group('accel_saturated') > 0.5,
        torque_saturated=group('torque_saturated') > 0.5,
        extra={'has_uncertainty': have_f,
               'compute_time_us': data[:, ix['compute_time_us']],
               'fhat': group('fhat')})
    return series, unmatched
