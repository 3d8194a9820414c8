"""
What bag_recorder holds between its messages (ROS-free): the bag and each topic's progress.

docs/nodes.md, "bag_recorder", states the behaviour.  A :class:`Recording` owns the
:class:`~cnf_fuzzy_ros.bags.writer.BagWriter` of the run and, per topic, its message type,
the QoS profiles its publishers offered, the publishers matched, and the peak lag (a
message's publish to its write) and the peak wait in the recorder's reader (its arrival
to its write).  It gives the rows of the ``~/status`` report and the closing summary.
:data:`PARAMETERS` lists the recorder's parameters (the node declares them from it).
"""

from datetime import datetime

from cnf_fuzzy_ros.bags.writer import BagWriteError, BagWriter, CONTROLLER_KEY
from cnf_fuzzy_ros.bags.writer import JOINTS_KEY, RECORDER_TOPICS, STORAGES

__all__ = ['milliseconds_text', 'PARAMETERS', 'RECORDER_STATUS', 'Recording', 'subscription_plan',
           'topic_status']

#: Where the recorder (node name bag_recorder) reports its progress: its ``~/status``.
RECORDER_STATUS = '/bag_recorder/status'
#: The recorder's parameters, all read-only: (name, default, kind, description, rule).
#: kind: 'str', 'str[]', 'float' or 'int' (the schema's words); a default of None is unset
#: until given (rclpy has no empty-list default); rule: a (from, to) range, a sentence,
#: or None.
PARAMETERS = (
    ('topics', list(RECORDER_TOPICS), 'str[]',
     'Topics to record (types: the topic contract, else discovered)', None),
    ('output', '', 'str', 'Bag directory to create (default: rosbag2_<date>-<time>)', None),
    ('storage', 'mcap', 'str', 'Storage plugin', 'mcap or sqlite3'),
    ('flush_period', 0.25, 'float',
     'Seconds between flushes: what a killed recorder loses at most', (0.01, 60.0)),
    ('queue_depth', 10000, 'int',
     'Subscription history depth: messages buffered while writing', (1, 1000000)),
    ('controller', '', 'str', "Controller name for the bag's custom_data (default: ask "
     'controller_node for its control.controller)', None),
    ('joints', None, 'str[]', "Joint names for the bag's custom_data, in the "
     "controller's order (default: ask controller_node for its joints)", None),
    ('controller_node', '/cnf_controller', 'str',
     'Node whose control.controller and joints parameters are recorded', None),
)
#: The parameters of ``controller_node`` that name the run in the bag's custom_data.
CONTROLLER_PARAMETERS = ('control.controller', 'joints')


def milliseconds_text(ns):
    """Return a duration [ns] as a status value: milliseconds, '' before any message."""
    return '' if ns is None else f'{ns / 1e6:.1f}'


def topic_status(topic, messages, newest_stamp_ns, bag_path, publishers=0, peak_lag_ns=None,
                 peak_queue_ns=None):
    """
    Return one topic's entry of ``~/status`` as (level, name, message, hardware_id, values).

    Level 0 (OK); values: messages, newest_stamp_ns, publishers, peak_lag_ms and
    peak_queue_ms, as strings ('' where there is none yet).
    """
    return (0, topic, f'{messages} messages', bag_path, [
        ('messages', str(messages)),
        ('newest_stamp_ns', '' if newest_stamp_ns is None else str(newest_stamp_ns)),
        ('publishers', str(publishers)),
        ('peak_lag_ms', milliseconds_text(peak_lag_ns)),
        ('peak_queue_ms', milliseconds_text(peak_queue_ns))])


def subscription_plan(current_best_effort, publishers):
    """
    Return the (best_effort, latched) subscription a topic needs now, or None: keep it.

    ``current_best_effort``: None (not subscribed yet) or whether the subscription is
    best effort; ``publishers``: (best effort, transient local) of each publisher seen.
    Best effort if any publisher is (a reliable subscription would not match it);
    transient local if every publisher is (there is one at least).  A reliable
    subscription is replaced once a best-effort publisher appears; a best-effort one is
    kept, as it matches reliable publishers too.
    """
    best_effort = any(flags[0] for flags in publishers)
    if current_best_effort is not None and (current_best_effort or not best_effort):
        return None
    return best_effort, bool(publishers) and all(flags[1] for flags in publishers)


class Recording:
    """
    One run being recorded: the bag, the topics and their progress.

    Parameters
    ----------
    output : str
        The bag directory to create ('' : ``rosbag2_<date>-<time>``).
    storage : str
        'mcap' or 'sqlite3' (BagWriteError otherwise).
    topics : sequence of str
        The topics to record (a leading '/' added, repeats dropped).
    controller, joints : str, sequence of str
        The run's controller and joint order for the bag's custom_data ('' / empty:
        asked from the controller node later, :meth:`take_controller_parameters`).

    """

    def __init__(self, output, storage, topics, controller='', joints=()):
        if storage not in STORAGES:
            raise BagWriteError(f"parameter 'storage' = {storage!r}: must be one of "
                                + ', '.join(STORAGES))
        output = output or f'rosbag2_{datetime.now():%Y_%m_%d-%H_%M_%S}'
        self.topics = list(dict.fromkeys('/' + t.lstrip('/') for t in topics))
        self.bag = BagWriter(output, storage)
        if controller:
            self.bag.set_custom_data(CONTROLLER_KEY, controller)
        joints = [name for name in joints or () if name]
        if joints:
            self.bag.set_custom_data(JOINTS_KEY, ','.join(joints))
        self.types = {}              # topic -> pkg/msg/Type, once subscribed
        self.offered = {}            # topic -> last seen publisher QoS profiles
        self.publisher_counts = {}   # topic -> publishers matched, as last reported
        self.peak_lag_ns = {}        # topic -> longest time from publish to write
        self.peak_queue_ns = {}      # topic -> longest wait in the reader, arrival to write

    def take_controller_parameters(self, controller, joints):
        """Name the controller and joints the controller node gave, unless given already."""
        if controller is not None and CONTROLLER_KEY not in self.bag.custom_data:
            self.bag.set_custom_data(CONTROLLER_KEY, controller)
        names = [name for name in joints or () if name]
        # (an unset joints parameter is the arm's default, which the value does not name)
        if names and JOINTS_KEY not in self.bag.custom_data:
            self.bag.set_custom_data(JOINTS_KEY, ','.join(names))

    def record(self, topic, data, sent_ns, received_ns, now_ns, offered=None):
        """
        Write one serialized message of ``topic``, received at ``received_ns``.

        ``sent_ns`` and ``received_ns`` are the middleware's publish and arrival times
        on the system clock (0 where it gives none), ``now_ns`` the write time there;
        ``offered()`` returns the publishers' QoS profiles when the topic is new to the
        bag (else the last seen ones are used).
        """
        for peaks, since in ((self.peak_lag_ns, sent_ns), (self.peak_queue_ns, received_ns)):
            if since > 0 and now_ns - since > peaks.get(topic, 0):
                peaks[topic] = now_ns - since
        if topic not in self.bag.connections:
            profiles = (offered() if offered is not None else None) \
                or self.offered.get(topic, [])
            self.bag.add_topic(topic, self.types[topic], profiles)
        self.bag.write(topic, received_ns, data)

    def written(self):
        """Return how many messages the bag holds so far."""
        return sum(self.bag.counts.values())

    def status(self):
        """Return the ``~/status`` entries of every recorded topic (:func:`topic_status`)."""
        bag = self.bag
        return [topic_status(topic, bag.counts.get(topic, 0), bag.newest_stamp.get(topic),
                             bag.path, self.publisher_counts.get(topic, 0),
                             self.peak_lag_ns.get(topic), self.peak_queue_ns.get(topic))
                for topic in self.topics]

    def peaks_text(self, topic):
        """Return ' (peak lag .. ms, in the queue .. ms)' of ``topic``, '' before any."""
        if topic not in self.peak_lag_ns and topic not in self.peak_queue_ns:
            return ''
        return (f' (peak lag {milliseconds_text(self.peak_lag_ns.get(topic))} ms, in the '
                f'queue {milliseconds_text(self.peak_queue_ns.get(topic))} ms)')

    def close(self):
        """
        Close the bag (subscribed topics without messages stay listed); return the summary.

        Returns (counts per topic, the summary text), ({}, None) if closed already.
        """
        if self.bag.closed:
            return {}, None
        for topic, msgtype in self.types.items():
            if topic not in self.bag.connections:
                self.bag.add_topic(topic, msgtype, self.offered.get(topic, []))
        counts = self.bag.close()
        lines = [f'  {topic}: {count}' + self.peaks_text(topic)
                 for topic, count in counts.items()]
        return counts, (f'closed {self.bag.path}: {sum(counts.values())} messages\n'
                        + '\n'.join(lines))
