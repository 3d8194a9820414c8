"""What an incomplete bag lacks: where its stamps stop, the spans they skip (bags.completeness)."""

from cnf_fuzzy_ros.bags.completeness import bag_counts, gap_text, incomplete_lines, stamp_gaps
from cnf_fuzzy_ros.bags.completeness import topic_tally
from cnf_fuzzy_ros.bags.writer import BagWriter
from cnf_fuzzy_ros.orchestration.run_results import INCOMPLETE_NOTE, write_incomplete_note

MS = 1_000_000


def test_a_recorder_that_got_nothing_after_a_stall():
    # 1 kHz, t = 0 .. 0.244 s recorded of 8000 (the CI run's 245 of 8000)
    stamps = {k * MS for k in range(245)}
    assert stamp_gaps(stamps) == (0, 244 * MS, [])
    counts = {'/joint_states': {'expected': 8000, 'recorded': 245, 'messages': 245}}
    (line,) = incomplete_lines(counts, stamps={'/joint_states': stamps})
    assert line == ('/joint_states: 245 of 8000 recorded (7755 missing); '
                    'stamps t = 0.000 .. 0.244 s')


def test_the_spans_a_topic_skips_are_named():
    kept = [k for k in range(1000) if not (100 <= k < 300 or 500 <= k < 501 or k == 700)]
    first, last, gaps = stamp_gaps({k * MS for k in kept})
    assert (first, last) == (0, 999 * MS)
    # no message strictly between the stamps each side of a gap
    assert gaps == [(99 * MS, 300 * MS), (499 * MS, 501 * MS), (699 * MS, 701 * MS)]
    assert gap_text((first, last, gaps), most=2) == (
        'stamps t = 0.000 .. 0.999 s, none between 0.099-0.300 s, 0.499-0.501 s and 1 more')
    assert stamp_gaps(()) is None


def test_a_topic_without_stamps_keeps_the_count_line():
    counts = {'/effort_controller/commands': {'expected': 10, 'recorded': 7, 'messages': 7}}
    assert incomplete_lines(counts, stamps={}) == [
        '/effort_controller/commands: 7 of 10 recorded (3 missing)']


def test_the_tally_hands_out_the_stamps_of_a_written_bag(tmp_path):
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    Time = store.types['builtin_interfaces/msg/Time']
    Clock = store.types['rosgraph_msgs/msg/Clock']
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, 'mcap')
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for k in (0, 1, 2, 5, 6):
        raw = store.serialize_cdr(Clock(clock=Time(sec=0, nanosec=k * MS)),
                                  'rosgraph_msgs/msg/Clock')
        writer.write('/clock', k * MS, raw)
    writer.close()
    stamps = {}
    tally = topic_tally(bag, stamps)
    assert tally == {'/clock': (5, 5)} and stamps == {'/clock': {0, MS, 2 * MS, 5 * MS, 6 * MS}}
    (line,) = incomplete_lines(bag_counts({'/clock': 7}, tally), stamps=stamps)
    assert line.endswith('stamps t = 0.000 .. 0.006 s, none between 0.002-0.005 s')


def test_an_incomplete_bag_says_so_in_its_directory(tmp_path):
    write_incomplete_note(str(tmp_path), [])
    assert not (tmp_path / INCOMPLETE_NOTE).exists()
    write_incomplete_note(str(tmp_path), ['/clock: 5 of 7 recorded (2 missing)'])
    assert (tmp_path / INCOMPLETE_NOTE).read_text() == (
        'This bag is incomplete:\n/clock: 5 of 7 recorded (2 missing)\n')
