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

bags.run_writing writes a RunSeries as the messages the nodes exchange through it.
"""

from datetime import datetime
import os
import struct
import sys

from cnf_fuzzy_ros.params.parameter_files import shipped_file
from cnf_fuzzy_ros.wire import topic_contract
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

#: The data topics of a run (the topic contract of the package), one message per period
#: at their rates (bags.completeness).
DEFAULT_TOPICS = (
    topic_contract.JOINT_STATES, topic_contract.JOINT_REFERENCE,
    topic_contract.EFFORT_COMMANDS, topic_contract.CONTROLLER_INTERNALS,
    topic_contract.PLANT_UNCERTAINTY, topic_contract.CLOCK,
)
#: Topics the recorder records by default: the data topics and /diagnostics, whose
#: input watchdog statuses (1 Hz and at every switch) give the watchdog's engagements
#: (bags.watchdog_marks).
RECORDER_TOPICS = DEFAULT_TOPICS + (topic_contract.DIAGNOSTICS,)

#: The Fast DDS XML profiles of the recorder's process (shipped under config/): 'udp',
#: UDPv4 on the loopback only (the one the bringup uses), and 'shm_health', shared memory
#: with a 30 s health-check timeout beside it (measured, not chosen: docs/bags.md).
RECORDER_PROFILES = {'udp': 'fastdds_recorder_udp.xml',
                     'shm_health': 'fastdds_recorder_shm_health.xml'}
#: Fast DDS 2.x's variable for the XML profile file (Fast DDS 3 reads FASTDDS_...).
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def recorder_environment(transport='udp'):
    """
    Return the variables the recorder's process gets over the run's environment.

    A shared-memory port of Fast DDS is marked "not ok" by the watchdog of any process
    that has it open once a listener waiting on it has not moved for
    healthy_check_timeout_ms (1 s by default); later pushes to it are dropped and a
    sender that opens it again replaces it, so a recorder stopped for over a second
    would get nothing more.  With ``transport`` 'udp' (:data:`RECORDER_PROFILES`) its
    participant has no shared-memory transport.  rmw_fastrtps sets shared memory and
    UDP itself under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (and ignores the profile's
    transports then), so the range is SYSTEM_DEFAULT and the profile keeps discovery
    and data on 127.0.0.1 (interface allowlist, initial peer), as LOCALHOST would.
    """
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
            PROFILES_VARIABLE: shipped_file('config', RECORDER_PROFILES[transport])}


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

    ``topics`` defaults to :data:`RECORDER_TOPICS`; ``controller`` (optional) is written
    to the bag's custom_data (otherwise the recorder asks the controller node);
    ``extra_ros_args`` are appended after ``--ros-args`` (e.g. remappings).
    """
    if storage not in STORAGES:
        raise ValueError(f'storage {storage!r}: must be one of ' + ', '.join(STORAGES))
    topics = list(RECORDER_TOPICS if topics is None else topics)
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
