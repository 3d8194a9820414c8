"""GuardedController.take_reference: one JointTrajectory message is one window, all or nothing."""

import math

from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX

MS = 1_000_000   # [ns]
JOINTS = ['joint1', 'joint2']


def make(mode='lockstep'):
    cfg = make_config({'simulation.mode': mode, 'control.controller': 'cnf_af2'})
    core = GuardedController(cfg, lambda level, text, throttle=None: None)
    core.activate()   # the lifecycle's activate, as the node's spawner asks
    return core


def window(first_ms, count, value):
    """Points at first_ms .. first_ms + count - 1 ms, every position ``value``, at rest."""
    return [((first_ms + i) * MS, [value, value], [0.0, 0.0], [0.0, 0.0])
            for i in range(count)]


def q_ref_at(core, k):
    """Return the q_ref the step for the state at k ms used (from its internals row)."""
    core.take_state(divmod(k * MS, 1_000_000_000), JOINTS, [0.0, 0.0], [0.0, 0.0], 0.0)
    _, row = core.step(0.0)
    return row[INTERNALS_INDEX['q_ref1']]


def test_a_newer_window_replaces_the_rest_of_the_older_one():
    core = make()
    core.take_reference(JOINTS, window(0, 10, 0.1), 0.0)
    assert q_ref_at(core, 0) == 0.1
    core.take_reference(JOINTS, window(4, 10, 0.2), 0.0)
    assert [q_ref_at(core, k) for k in (1, 3, 4, 9, 13)] == [0.1, 0.1, 0.2, 0.2, 0.2]
    assert len(core.references) == 1   # only the point at 13 ms remains


def test_a_bad_point_or_times_that_do_not_increase_refuse_the_whole_message():
    core = make()
    core.take_reference(JOINTS, window(0, 10, 0.1), 0.0)
    stored = list(core.references.stamps)
    bad_value = window(2, 10, 0.3)
    bad_value[5] = (bad_value[5][0], [math.nan, 0.3], [], [])
    backwards = window(2, 10, 0.3)
    backwards[3], backwards[4] = backwards[4], backwards[3]
    repeated = window(2, 10, 0.3)
    repeated[6] = (repeated[5][0],) + repeated[6][1:]
    for message in (bad_value, backwards, repeated):
        core.take_reference(JOINTS, message, 0.0)
        assert core.references.stamps == stored   # nothing of the message was stored
    assert core.rejections[('/joint_reference', 'reference_values')] == 3
    assert [q_ref_at(core, k) for k in (0, 5, 9)] == [0.1, 0.1, 0.1]
