"""
Writing runs into rosbag2 bags (ROS-free): the bag writer and the recorder's command line.

A bag is a standard rosbag2 directory written with the ``rosbags`` library for the
ROS 2 Jazzy type store and metadata version 9 (Jazzy's), so ``ros2 bag info`` and
``ros2 bag play`` read it.  :class:`BagWriter` adds what a recorder of live runs needs:

* **crash safety** -- :meth:`BagWriter.flush` puts everything received so far on disk
  (mcap: closes the pending chunk and flushes the file; sqlite3: commits) and refreshes
  ``metadata.yaml`` to describe exactly the flushed data.  A recorder killed with
  SIGKILL leaves a bag readable up to its last flush; ``bags.storage`` opens it (the mcap
  file then lacks its summary and footer).
* **the run's provenance** in the metadata's ``custom_data`` (key ``controller``, the
  controller that ran, and ``joints``), as ``ros2 bag record --custom-data`` does.
* **progress per topic** -- ``counts`` and, for messages that start with a stamp
  (a std_msgs/Header or a builtin_interfaces/Time first), ``newest_stamp`` [ns], so a
  recorder can say how far each topic has come.

:func:`write_run_series` writes a RunSeries as the messages the nodes exchange (the
benchmarks and the tests build their bags with it).
"""

from datetime import datetime
import os
import struct
import sys

from cnf_fuzzy_ros.wire import topic_contract
from cnf_fuzzy_ros.wire.joint_order import JointOrder
import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

#: rosbag2 metadata version written by ROS 2 Jazzy (v9: QoS as a YAML list of names).
BAG_VERSION = 9
TYPESTORE = Stores.ROS2_JAZZY
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
STORAGE_SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}

#: Topics the recorder records by default (the topic contract of the package).
DEFAULT_TOPICS = (
    topic_contract.JOINT_STATES, topic_contract.JOINT_REFERENCE,
    topic_contract.EFFORT_COMMANDS, topic_contract.CONTROLLER_INTERNALS,
    topic_contract.PLANT_UNCERTAINTY, topic_contract.CLOCK,
)

#: custom_data keys naming the controller that ran and the joint order of the run.
CONTROLLER_KEY = 'controller'
JOINTS_KEY = 'joints'

_INFINITE_NS = 2 ** 63 - 1
#: Types whose first field holds the stamp: std_msgs/Header or builtin_interfaces/Time.
_STAMP_FIRST = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')
_STAMP = struct.Struct('<iI')
_YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def header_stamp_ns(raw):
    """
    Return the stamp [ns] a CDR message starts with, or None if it is too short.

    For a message whose first field is a std_msgs/Header or a builtin_interfaces/Time
    (JointState, JointTrajectory, Clock): after the 4-byte CDR encapsulation header come
    the Time's int32 sec and uint32 nanosec (little-endian CDR, what rclpy sends).
    """
    try:
        sec, nanosec = _STAMP.unpack_from(raw, 4)
    except struct.error:
        return None
    return topic_contract.stamp_ns(sec, nanosec)


def starts_with_stamp(typestore, msgtype):
    """Return True if ``msgtype``'s first field is a std_msgs/Header or a Time."""
    fields = typestore.fielddefs[msgtype][1]
    return bool(fields) and fields[0][1][1] in _STAMP_FIRST


class BagWriteError(RuntimeError):
    """A bag could not be created or written; the message names the bag and the cause."""


def recorder_command(bag_dir, topics=None, storage='mcap', extra_ros_args=(), controller=None):
    """
    Return the argv that starts the ``bag_recorder`` node recording into ``bag_dir``.

    ``topics`` defaults to :data:`DEFAULT_TOPICS`; ``controller`` (optional) is written
    to the bag's custom_data (otherwise the recorder asks the controller node);
    ``extra_ros_args`` are appended after ``--ros-args`` (e.g. remappings).
    """
    if storage not in STORAGES:
        raise ValueError(f'storage {storage!r}: must be one of ' + ', '.join(STORAGES))
    topics = list(DEFAULT_TOPICS if topics is None else topics)
    argv = [sys.executable, '-m', 'cnf_fuzzy_ros.ros.recorder_node', '--ros-args',
            '-p', f'output:={os.fspath(bag_dir)}',
            '-p', f'storage:={storage}',
            '-p', 'topics:=[' + ','.join(f"'{topic}'" for topic in topics) + ']']
    if controller:
        argv += ['-p', f'controller:={controller}']
    return argv + list(extra_ros_args)


def run_bag_dir(root, controller, when=None):
    """Return ``root/<YYYYmmdd_HHMMSS>_<controller>``, the bag directory of one run."""
    when = when or datetime.now()
    return os.path.join(os.fspath(root), f'{when:%Y%m%d_%H%M%S}_{controller}')


def _qos_time(nanoseconds):
    return QosTime(*topic_contract.split_ns(min(int(nanoseconds), _INFINITE_NS)))


def qos_from_profile(profile):
    """
    Convert an rclpy QoSProfile (as graph discovery reports it) into a rosbags Qos.

    The enum values are rmw's in both libraries; durations become (sec, nsec) with
    rmw's infinite duration as (9223372036, 854775807), as rosbag2 writes them.
    """
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)),
               _qos_time(profile.deadline.nanoseconds), _qos_time(profile.lifespan.nanoseconds),
               QosLiveliness(int(profile.liveliness)),
               _qos_time(profile.liveliness_lease_duration.nanoseconds),
               bool(profile.avoid_ros_namespace_conventions))


def _msg_file(msgtype):
    """Find ``<pkg>/msg/<Type>.msg`` under AMENT_PREFIX_PATH (share/<pkg>/msg)."""
    package, _, name = msgtype.split('/')
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = os.path.join(prefix, 'share', package, 'msg', f'{name}.msg')
        if prefix and os.path.isfile(path):
            return path
    return None


class BagWriter:
    """
    One rosbag2 bag being written; readable up to the last :meth:`flush`.

    ``write`` takes CDR-serialized messages (what a raw subscription delivers) and a
    receive time [ns]; times are kept non-decreasing so that a bag recovered without its
    index still reads in order.
    """

    def __init__(self, path, storage='mcap'):
        if storage not in STORAGES:
            raise BagWriteError(f'storage {storage!r}: must be one of ' + ', '.join(STORAGES))
        self.path = os.fspath(path)
        self.storage = storage
        self.typestore = get_typestore(TYPESTORE)
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=STORAGES[storage])
            self._writer.open()
        except Exception as error:  # WriterError (exists), OSError
            raise BagWriteError(f'cannot create bag {self.path}: {error}') from None
        self.connections = {}
        self.counts = {}
        self.newest_stamp = {}   # topic -> newest stamp [ns] of a stamped topic, or None
        self._stamped = set()
        self._last_stamp = 0
        self._dirty = True
        self.closed = False

    # -- topics ---------------------------------------------------------------------
    def _ensure_type(self, msgtype):
        """Make ``msgtype`` known to the type store, from its .msg file if need be."""
        if msgtype in self.typestore.fielddefs:
            return
        path = _msg_file(msgtype)
        if path is None:
            raise BagWriteError(f'message type {msgtype} is unknown: not in the ROS 2 Jazzy '
                                'type store and no .msg file under AMENT_PREFIX_PATH')
        try:
            with open(path, encoding='utf-8') as stream:
                self.typestore.register(get_types_from_msg(stream.read(), msgtype))
            self.typestore.generate_msgdef(msgtype, ros_version=2)
        except Exception as error:  # a nested type that is not in the store either
            raise BagWriteError(f'message type {msgtype} from {path}: {error}') from None

    def add_topic(self, topic, msgtype, offered_qos=()):
        """Register ``topic`` (type ``pkg/msg/Type``) with its publishers' QoS profiles."""
        if topic in self.connections:
            return self.connections[topic]
        self._ensure_type(msgtype)
        connection = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, serialization_format='cdr',
            offered_qos_profiles=list(offered_qos))
        self.connections[topic] = connection
        self.counts[topic] = 0
        self.newest_stamp[topic] = None
        if starts_with_stamp(self.typestore, msgtype):
            self._stamped.add(topic)
        self._dirty = True
        return connection

    def set_custom_data(self, key, value):
        """Set one ``custom_data`` entry of the metadata (strings only, as rosbag2)."""
        self._writer.set_custom_data(key, str(value))
        self._dirty = True

    @property
    def custom_data(self):
        return dict(self._writer.custom_data)

    # -- messages -------------------------------------------------------------------
    def write(self, topic, timestamp, data):
        """Append one serialized message of ``topic`` received at ``timestamp`` [ns]."""
        stamp = max(int(timestamp), self._last_stamp)
        self._last_stamp = stamp
        self._writer.write(self.connections[topic], stamp, data)
        self.counts[topic] += 1
        if topic in self._stamped:
            sent = header_stamp_ns(data)
            newest = self.newest_stamp[topic]
            if sent is not None and (newest is None or sent > newest):
                self.newest_stamp[topic] = sent
        self._dirty = True

    def flush(self):
        """
        Put every message written so far on disk and refresh metadata.yaml to match.

        Returns True if anything was flushed.
        """
        if self.closed or not self._dirty:
            return False
        storage = self._writer.storage
        if self.storage == 'mcap':
            # rosbags' mcap writer keeps up to 1 MiB of messages in memory before it
            # writes a chunk; close the chunk now so a kill loses at most one period.
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        else:
            storage.conn.commit()
        self._write_metadata()
        self._dirty = False
        return True

    def close(self):
        """Finish the bag (index, summary, final metadata.yaml); return counts per topic."""
        if not self.closed:
            self.closed = True
            self._writer.close()
        return dict(self.counts)

    # -- metadata -------------------------------------------------------------------
    def _write_metadata(self):
        """Write metadata.yaml for the data flushed so far (same layout as at close)."""
        writer = self._writer
        count = sum(self.counts.values())
        start = writer.min_timestamp if count else 0
        duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
        file_name = os.path.basename(self.path) + STORAGE_SUFFIX[self.storage]
        info = {
            'version': BAG_VERSION,
            'storage_identifier': self.storage,
            'relative_file_paths': [file_name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': c.topic, 'type': c.msgtype,
                    'serialization_format': c.ext.serialization_format,
                    'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                    'type_description_hash': c.digest},
                 'message_count': self.counts[topic]}
                for topic, c in self.connections.items()],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': dict(writer.custom_data) or None,
            'ros_distro': 'rosbags',
        }
        path = os.path.join(self.path, 'metadata.yaml')
        with open(path + '.tmp', 'w', encoding='utf-8') as stream:
            # libyaml's emitter when there is one: the Python one took 90 % of a flush
            yaml.dump({'rosbag2_bagfile_information': info}, stream, Dumper=_YAML_DUMPER,
                      sort_keys=False)
        os.replace(path + '.tmp', path)


def write_run_series(path, series, dt, joints, storage='mcap', controller=None,
                     state_names=None, start_ns=1_700_000_000_000_000_000):
    """
    Write a RunSeries into a bag as the messages the nodes exchange; return the counts.

    One message per default topic per sample k, stamped t_k = k dt (sim time) and
    received at ``start_ns`` + t_k: the joint state (effort: the torque applied over the
    last period, as plant_sim publishes it), the plant's uncertainty, /clock, the
    reference point, the internals row (wire.topic_contract.internals_fields(n); fhat
    and the compute time from ``series.extra`` when present, else zeros) and the command.
    ``joints`` names the n joints of the series' (N, n) columns.  The joint states name
    ``state_names`` (default: ``joints``; other joints and any order are allowed, their
    entries are the joint's index).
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

    bag = BagWriter(path, storage)
    for topic in DEFAULT_TOPICS:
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
