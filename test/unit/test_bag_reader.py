"""Bag writing and reading without ROS: round trips, crash recovery and bad input."""

import os
import shutil
import struct

from cnf_fuzzy_ros.bags.cdr import TopicDecoder
from cnf_fuzzy_ros.bags.completeness import bag_counts, expected_counts, incomplete_lines
from cnf_fuzzy_ros.bags.completeness import topic_tally, topics_behind
from cnf_fuzzy_ros.bags.run_reading import BagError, read_run
from cnf_fuzzy_ros.bags.writer import BAG_VERSION, BagWriter, DEFAULT_TOPICS
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.sim.simulation import run_entry, simulate
from cnf_fuzzy_ros.wire import topic_contract
import numpy as np
import pytest
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness
from rosbags.interfaces import QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from simulated_bag import write_simulated_run
import yaml

DURATION = 3.0
TICKS = 3000
JAZZY = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def cfg():
    return make_config()


@pytest.fixture(scope='module')
def offline(cfg):
    return simulate(cfg, 'cnf_af2', DURATION)


@pytest.fixture(scope='module')
def bags(tmp_path_factory, cfg, offline):
    """One closed bag per storage; the joint states carry an extra joint, names shuffled."""
    root = tmp_path_factory.mktemp('bags')
    out = {}
    for storage in ('mcap', 'sqlite3'):
        path = root / f'run_{storage}'
        counts = write_simulated_run(path, cfg, offline, storage, controller='cnf_af2',
                                     state_names=['joint2', 'gripper', 'joint1'])
        out[storage] = (path, counts)
    return out


def assert_metrics_close(actual, expected, tol=1e-9):
    assert actual.keys() == expected.keys()
    for key, value in expected.items():
        got = actual[key]
        if isinstance(value, list):
            for a, b in zip(got, value):
                assert (a is None and b is None) or a == pytest.approx(b, rel=tol, abs=tol), key
        elif value is None:
            assert got is None, key
        else:
            assert got == pytest.approx(value, rel=tol, abs=tol), key


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_metrics_equal_offline_metrics(bags, cfg, offline, storage):
    path, counts = bags[storage]
    run = read_run(path)
    assert run.controller == 'cnf_af2' and run.joints == ('joint1', 'joint2')
    assert run.counts == counts == dict.fromkeys(DEFAULT_TOPICS, TICKS)
    series, unmatched = run.series()
    assert unmatched == 0 and len(series) == TICKS
    np.testing.assert_array_equal(series.q, offline.series.q)
    np.testing.assert_array_equal(series.uncertainty, offline.series.uncertainty)
    entry = run_entry(run.controller, series, cfg)
    assert_metrics_close(entry['metrics'], offline.summary(cfg)['metrics'])


def test_bag_is_standard_rosbag2_for_jazzy(bags):
    path, _ = bags['mcap']
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == BAG_VERSION == 9 and info['storage_identifier'] == 'mcap'
    assert info['custom_data'] == {'controller': 'cnf_af2', 'joints': 'joint1,joint2'}
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert reader.message_count == 6 * TICKS
        for connection in reader.connections:
            assert connection.msgtype == topic_contract.TOPIC_TYPES[connection.topic]
            assert connection.digest == jazzy.hash_rihs01(connection.msgtype)


def test_storage_file_and_bag_without_metadata_read_alike(bags, tmp_path):
    path, counts = bags['sqlite3']
    bare = tmp_path / 'bare'
    shutil.copytree(path, bare)
    (bare / 'metadata.yaml').unlink()
    for where in (bare, bare / 'run_sqlite3.db3', path / 'run_sqlite3.db3'):
        run = read_run(where, joints=('joint1', 'joint2'))
        assert run.counts == counts
    assert 'no metadata.yaml' in read_run(bare).recovered


@pytest.mark.parametrize('mode', ['message', 'file'])
def test_bag_compressed_by_its_writer_reads_alike(bags, tmp_path, mode):
    """rosbag2 compression (--compression-mode message|file) is read through metadata."""
    source, counts = bags['mcap']
    target = tmp_path / f'zstd_{mode}'
    writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode[mode.upper()], CompressionFormat.ZSTD)
    writer.open()
    with Reader(source) as reader:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=JAZZY)
               for c in reader.connections}
        for connection, stamp, raw in reader.messages():
            writer.write(out[connection.id], stamp, raw)
    writer.set_custom_data('controller', 'cnf_af2')
    writer.close()
    run = read_run(target)
    assert run.counts == counts and run.controller == 'cnf_af2'
    assert len(run.series()[0]) == TICKS


def test_offered_qos_and_custom_data_round_trip(tmp_path):
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL,
              QosTime(0, 5), QosTime(9223372036, 854775807), QosLiveliness.AUTOMATIC,
              QosTime(9223372036, 854775807), False)
    ts = get_typestore(Stores.ROS2_JAZZY)
    clock = ts.types['rosgraph_msgs/msg/Clock']
    time_type = ts.types['builtin_interfaces/msg/Time']
    raw = ts.serialize_cdr(clock(clock=time_type(sec=1, nanosec=2)), 'rosgraph_msgs/msg/Clock')
    for storage in ('mcap', 'sqlite3'):
        bag = BagWriter(tmp_path / storage, storage)
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [qos])
        bag.set_custom_data('controller', 'af')
        bag.write('/clock', 5, raw)
        assert bag.close() == {'/clock': 1}
        with Reader(tmp_path / storage) as reader:
            (connection,) = reader.connections
            assert connection.ext.offered_qos_profiles == [qos]
        text = (tmp_path / storage / 'metadata.yaml').read_text()
        assert 'reliability: best_effort' in text and 'durability: transient_local' in text


def _open_copy(source, target):
    """Copy a bag directory as it is on disk now (what a SIGKILL would leave)."""
    shutil.copytree(source, target)
    return target


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_unclosed_bag_reads_up_to_last_flush(tmp_path, storage):
    """A bag copied while being written reads exactly the flushed messages."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    clock = ts.types['rosgraph_msgs/msg/Clock']
    time_type = ts.types['builtin_interfaces/msg/Time']
    bag = BagWriter(tmp_path / 'live', storage)
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for k in range(500):
        raw = ts.serialize_cdr(clock(clock=time_type(sec=k, nanosec=0)), clock.__msgtype__)
        bag.write('/clock', 1000 + k, raw)
        if k == 299:
            assert bag.flush()
    killed = _open_copy(tmp_path / 'live', tmp_path / 'killed')
    bag.close()
    info = yaml.safe_load((killed / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 300
    with pytest.raises(BagError, match='no messages on /joint_states'):
        read_run(killed)
    from cnf_fuzzy_ros.bags.storage import open_bag
    with open_bag(killed) as (readers, _, _, note):
        stamps = [ts.deserialize_cdr(raw, c.msgtype).clock.sec
                  for reader in readers for c, _, raw in reader.messages()]
    assert stamps == list(range(300))
    if storage == 'mcap':
        assert 'without its mcap summary' in note


def test_truncated_mcap_is_recovered_up_to_last_complete_chunk(bags, cfg, tmp_path):
    path, _ = bags['mcap']
    cut = tmp_path / 'cut'
    shutil.copytree(path, cut)
    storage = cut / 'run_mcap.mcap'
    data = storage.read_bytes()
    storage.write_bytes(data[:int(len(data) * 0.6)])
    run = read_run(cut)
    assert 'without its mcap summary' in run.recovered
    counts = run.counts[topic_contract.JOINT_STATES]
    assert 0.3 * TICKS < counts < 0.7 * TICKS  # the summary at the end was cut too
    series, unmatched = run.series()
    assert unmatched <= 1 and len(series) >= counts - 1
    assert run_entry('cnf_af2', series, cfg)['metrics']['samples'] == len(series)


def test_joint_states_are_mapped_by_name_whatever_their_layout(cfg):
    """The fast same-layout path and the per-message path agree, for any name order."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = ts.types
    raws, expected = [], {}
    for k, names in enumerate([['joint1', 'joint2']] * 3 + [['b', 'joint2', 'joint1']] * 2
                              + [['joint2', 'joint1']]):
        pos = np.arange(len(names), dtype=float) + 10 * k
        msg = types['sensor_msgs/msg/JointState'](
            header=types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](
                sec=k, nanosec=7), frame_id='base' if k != 1 else 'x'),
            name=names, position=pos, velocity=-pos, effort=np.zeros(0))
        raws.append(ts.serialize_cdr(msg, msg.__msgtype__))
        expected[k * 1_000_000_000 + 7] = [pos[names.index('joint1')], pos[names.index('joint2')]]
    decoder = TopicDecoder('bag', '/joint_states', 'sensor_msgs/msg/JointState',
                           ('joint1', 'joint2'))
    states = decoder.joint_states(raws, 'state')
    assert sorted(states) == sorted(expected)
    for stamp, (position, velocity) in states.items():
        np.testing.assert_array_equal(position, expected[stamp])
        np.testing.assert_array_equal(velocity, -np.asarray(expected[stamp]))
    with pytest.raises(BagError, match=r"missing configured joint\(s\) \['elbow'\]"):
        TopicDecoder('bag', '/joint_states', 'sensor_msgs/msg/JointState',
                     ('joint1', 'elbow')).joint_states(raws, 'state')


# -- bad input ---------------------------------------------------------------------------
def test_path_that_is_not_a_bag(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        read_run(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 bag: it has no .mcap or .db3 storage '
                                       'file and no metadata.yaml'):
        read_run(tmp_path / 'empty')
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match='not a rosbag2 bag: expected a bag directory'):
        read_run(tmp_path / 'notes.txt')
    (tmp_path / 'fake.mcap').write_text('hello, not an mcap file at all')
    with pytest.raises(BagError, match='not an mcap file'):
        read_run(tmp_path / 'fake.mcap')


def test_corrupt_and_truncated_storage(bags, tmp_path):
    path, _ = bags['mcap']
    data = (path / 'run_mcap.mcap').read_bytes()
    garbled = tmp_path / 'garbled.mcap'
    middle = len(data) // 2
    garbled.write_bytes(data[:middle] + b'\xff' * 64 + data[middle + 64:])
    with pytest.raises(BagError, match='corrupt'):
        read_run(garbled)
    cut_header = tmp_path / 'cut_header.mcap'
    cut_header.write_bytes(data[:20])
    with pytest.raises(BagError, match='cut_header.mcap is corrupt or truncated'):
        read_run(cut_header)
    header_end = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    header_only = tmp_path / 'header_only.mcap'
    header_only.write_bytes(data[:header_end + 100])
    with pytest.raises(BagError, match='no messages on /joint_states.*read its 0 complete '
                                       'chunks'):
        read_run(header_only)
    db = (bags['sqlite3'][0] / 'run_sqlite3.db3').read_bytes()
    half = tmp_path / 'half.db3'
    half.write_bytes(db[:len(db) // 2])
    with pytest.raises(BagError, match='half.db3'):
        read_run(half)


def test_bag_missing_a_topic_names_it(tmp_path, cfg, offline):
    bag = BagWriter(tmp_path / 'partial', 'mcap')
    bag.add_topic(topic_contract.JOINT_STATES, topic_contract.TOPIC_TYPES['/joint_states'])
    bag.close()
    with pytest.raises(BagError) as error:
        read_run(tmp_path / 'partial')
    text = str(error.value)
    assert '/cnf_controller/internals (std_msgs/msg/Float64MultiArray' in text
    assert '--topic-internals' in text and '/joint_states (sensor_msgs/msg/JointState' in text


def test_wrong_type_on_a_topic_is_refused(tmp_path):
    bag = BagWriter(tmp_path / 'wrong', 'sqlite3')
    bag.add_topic(topic_contract.CONTROLLER_INTERNALS, 'sensor_msgs/msg/JointState')
    bag.close()
    with pytest.raises(BagError, match='has type sensor_msgs/msg/JointState, expected '
                                       'std_msgs/msg/Float64MultiArray'):
        read_run(tmp_path / 'wrong')


def test_writer_refuses_existing_bag_and_unknown_storage(tmp_path):
    from cnf_fuzzy_ros.bags.writer import BagWriteError
    os.makedirs(tmp_path / 'taken')
    with pytest.raises(BagWriteError, match='exists'):
        BagWriter(tmp_path / 'taken')
    with pytest.raises(BagWriteError, match='must be one of mcap, sqlite3'):
        BagWriter(tmp_path / 'x', 'zip')


# -- completeness ----------------------------------------------------------------------------
def _stamped_raw(msgtype, stamp_ns):
    """Return a CDR message of ``msgtype`` stamped ``stamp_ns``, built with rosbags' types."""
    types = JAZZY.types
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    stamp = types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)
    if msgtype == 'rosgraph_msgs/msg/Clock':
        message = types[msgtype](clock=stamp)
    elif msgtype == 'sensor_msgs/msg/JointState':
        message = types[msgtype](header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                                 name=['joint1', 'joint2'], position=np.zeros(2),
                                 velocity=np.zeros(2), effort=np.zeros(2))
    else:
        message = types[msgtype](header=types['std_msgs/msg/Header'](stamp=stamp, frame_id='w'),
                                 joint_names=['joint1', 'joint2'], points=[])
    return JAZZY.serialize_cdr(message, msgtype)


def test_bag_counts_say_what_is_missing_and_count_a_resent_stamp_once(tmp_path):
    periods, dt_ns = 50, 1_000_000
    bag = BagWriter(tmp_path / 'short', 'mcap')
    for topic in DEFAULT_TOPICS:
        bag.add_topic(topic, topic_contract.TOPIC_TYPES[topic])
    command = JAZZY.serialize_cdr(JAZZY.types['std_msgs/msg/Float64MultiArray'](
        layout=JAZZY.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
        data=np.zeros(2)), 'std_msgs/msg/Float64MultiArray')
    # t_0 and t_1 of the reference twice, as a late subscriber gets them again
    for k in [0, 1, 0, 1] + list(range(2, periods + 1)):
        bag.write(topic_contract.JOINT_REFERENCE, k,
                  _stamped_raw('trajectory_msgs/msg/JointTrajectory', k * dt_ns))
    for k in range(periods - 3):   # the last 3 states lost
        bag.write(topic_contract.JOINT_STATES, k,
                  _stamped_raw('sensor_msgs/msg/JointState', k * dt_ns))
    for k in range(periods):
        bag.write(topic_contract.CLOCK, k, _stamped_raw('rosgraph_msgs/msg/Clock', k * dt_ns))
        bag.write(topic_contract.PLANT_UNCERTAINTY, k,
                  _stamped_raw('sensor_msgs/msg/JointState', k * dt_ns))
        bag.write(topic_contract.CONTROLLER_INTERNALS, k, command)
        bag.write(topic_contract.EFFORT_COMMANDS, k, command)   # no shutdown zero
    assert bag.newest_stamp[topic_contract.JOINT_REFERENCE] == periods * dt_ns
    assert bag.newest_stamp[topic_contract.EFFORT_COMMANDS] is None   # not stamped
    bag.close()
    counts = bag_counts(expected_counts(periods, periods), topic_tally(tmp_path / 'short'))
    assert counts[topic_contract.JOINT_REFERENCE] == {
        'expected': periods + 1, 'recorded': periods + 1, 'messages': periods + 3}
    assert counts[topic_contract.JOINT_STATES] == {
        'expected': periods, 'recorded': periods - 3, 'messages': periods - 3}
    assert counts[topic_contract.EFFORT_COMMANDS]['expected'] == periods + 1
    assert incomplete_lines(counts) == [
        f'/joint_states: {periods - 3} of {periods} recorded (3 missing)',
        f'/effort_controller/commands: {periods} of {periods + 1} recorded (1 missing)']
    # with the recorder's last status: where it stood on each incomplete topic
    peaks = {topic_contract.JOINT_STATES: ('6210.3', '6100.0'),
             topic_contract.CLOCK: ('2.0', '1.0'),
             topic_contract.EFFORT_COMMANDS: ('', '')}
    assert incomplete_lines(counts, peaks) == [
        f'/joint_states: {periods - 3} of {periods} recorded (3 missing); '
        "the recorder's peak lag 6210.3 ms, 6100.0 ms of it in its reader's queue",
        f'/effort_controller/commands: {periods} of {periods + 1} recorded (1 missing)']


def test_recorder_progress_is_judged_by_newest_stamp_or_count():
    periods, steps, dt_ns = 100, 100, 1_000_000
    last = (periods - 1) * dt_ns
    done = {topic_contract.JOINT_STATES: (periods, last),
            topic_contract.PLANT_UNCERTAINTY: (periods, last),
            topic_contract.CLOCK: (periods, last),
            topic_contract.JOINT_REFERENCE: (periods + 3, periods * dt_ns),
            topic_contract.CONTROLLER_INTERNALS: (steps, None),
            # the shutdown zero is not sent yet while the nodes run
            topic_contract.EFFORT_COMMANDS: (steps, None)}
    assert topics_behind(done, periods, steps, dt_ns) == []
    # enough reference messages (two re-sent), but t_N not there yet
    short = dict(done, **{topic_contract.JOINT_REFERENCE: (periods + 1, (periods - 2) * dt_ns),
                          topic_contract.EFFORT_COMMANDS: (steps - 1, None)})
    assert topics_behind(short, periods, steps, dt_ns) == [
        topic_contract.EFFORT_COMMANDS, topic_contract.JOINT_REFERENCE]
    assert topics_behind({}, periods, steps, dt_ns) == list(expected_counts(periods, steps))
