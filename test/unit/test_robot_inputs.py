"""Input validation, watchdog and theta persistence (the ROS-free parts of issue 5)."""

import json
import math

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.safety.adaptive_state import AdaptiveStateError, load_theta, save_theta
from cnf_fuzzy_ros.safety.input_validation import (JointStateInput, ReferenceInput, RejectedInput,
                                                   RejectionCounter)
from cnf_fuzzy_ros.safety.watchdog import safe_output, Watchdog
import numpy as np
import pytest

NAN = float('nan')


def test_joints_are_picked_by_name_from_a_broadcaster_shaped_message():
    """joint_state_broadcaster: any order, extra joints, NaN for missing interfaces."""
    selector = JointStateInput(['joint1', 'joint2'])
    names = ['gripper', 'joint2', 'joint1']
    q, qdot = selector.select(1, names, [0.5, 2.0, 1.0], [NAN, 20.0, 10.0])
    assert q == (1.0, 2.0) and qdot == (10.0, 20.0)


@pytest.mark.parametrize('names, pos, vel, reason', [
    ([], [], [], 'empty'),
    (['joint1', 'joint2'], [1.0], [1.0, 2.0], 'length_mismatch'),
    (['joint1', 'joint2'], [1.0, 2.0], [], 'length_mismatch'),
    (['joint1', 'elbow'], [1.0, 2.0], [1.0, 2.0], 'missing_joint'),
    (['joint1', 'joint2'], [NAN, 2.0], [1.0, 2.0], 'non_finite'),
    (['joint1', 'joint2'], [1.0, 2.0], [1.0, math.inf], 'non_finite'),
    (['joint1', 'joint2'], [1e9, 2.0], [1.0, 2.0], 'implausible'),
])
def test_bad_joint_states_are_rejected_with_a_reason(names, pos, vel, reason):
    with pytest.raises(RejectedInput) as info:
        JointStateInput(['joint1', 'joint2']).select(1, names, pos, vel)
    assert info.value.reason == reason


def test_missing_joint_is_named():
    with pytest.raises(RejectedInput, match="'joint2'"):
        JointStateInput(['joint1', 'joint2']).select(1, ['joint1'], [0.0], [0.0])


def test_stamps_must_increase():
    selector = JointStateInput(['a', 'b'])
    selector.select(10, ['a', 'b'], [0, 0], [0, 0])
    for stamp, reason in ((10, 'duplicate'), (9, 'stamp_backwards')):
        with pytest.raises(RejectedInput) as info:
            selector.select(stamp, ['a', 'b'], [0, 0], [0, 0])
        assert info.value.reason == reason
    selector.select(11, ['a', 'b'], [0, 0], [0, 0])


def test_reference_is_mapped_by_name_and_checked():
    ref = ReferenceInput(['joint1', 'joint2'])
    assert ref.select(['joint2', 'joint1'], [2.0, 1.0], [], []) == \
        ((1.0, 2.0), (0.0, 0.0), (0.0, 0.0))
    for args in ((['joint1'], [1.0], [], []), (['joint1', 'joint1'], [1, 2], [], []),
                 (['joint1', 'joint2'], [1.0, NAN], [], []),
                 (['joint1', 'joint2'], [1.0, 2.0], [1.0], [])):
        with pytest.raises(RejectedInput):
            ref.select(*args)


def test_rejections_are_counted_per_topic_and_reason():
    counter = RejectionCounter()
    counter.add('/joint_states', 'non_finite')
    counter.add('/joint_states', 'non_finite')
    counter.add('/joint_reference', 'reference_values')
    assert counter.total() == 3 and 'non_finite=2' in counter.summary()


def test_watchdog_engages_on_stale_input_and_resumes_without_a_jump():
    dog = Watchdog(timeout=0.05, ramp_time=0.1)
    assert dog.engaged and dog.check(0.0) is None          # nothing received yet
    dog.observe_state(0.0)
    dog.observe_reference(0.0)
    assert dog.check(0.001) is None and not dog.engaged
    assert dog.check(0.06) == 'engaged' and dog.engaged and 'joint states' in dog.reason
    dog.observe_state(1.0)
    dog.observe_reference(1.0)
    assert dog.check(1.0, last_output=(0.0, 0.0)) == 'released'
    ramp = [dog.shape(1.0 + k * 0.01, (10.0, -5.0)) for k in range(12)]
    steps = np.abs(np.diff(np.array([(0.0, 0.0)] + ramp), axis=0))
    assert steps.max() <= 1.0 + 1e-9                         # 10 N*m over 10 ticks
    assert ramp[-1] == (10.0, -5.0) and dog.mode == 'active' and dog.engagements == 1


def test_safe_output_is_zero_or_gravity_hold_within_limits():
    ctrl = TrackingController('cnf_af2')
    assert safe_output('zero', ctrl, (0.3, 0.2)) == (0.0, 0.0)
    g = ctrl.model.gravity((0.3, 0.2))
    assert np.allclose(safe_output('gravity', ctrl, (0.3, 0.2)), g)
    assert safe_output('gravity', ctrl, None) == (0.0, 0.0)


def test_theta_round_trips_and_refuses_other_fuzzy_systems(tmp_path):
    path = tmp_path / 'theta.json'
    ctrl = TrackingController('cnf_af2')
    ctrl.theta = np.arange(10.0).reshape(5, 2)
    save_theta(str(path), ctrl, ['joint1', 'joint2'], time=12.5)
    other = TrackingController('cnf_af2')
    other.theta = load_theta(str(path), other, ['joint1', 'joint2'])
    assert np.array_equal(other.theta, ctrl.theta)
    with pytest.raises(AdaptiveStateError, match='joints'):
        load_theta(str(path), other, ['a', 'b'])
    narrow = TrackingController('cnf_af2', fuzzy_width=0.1)
    with pytest.raises(AdaptiveStateError, match='fuzzy_width'):
        load_theta(str(path), narrow, ['joint1', 'joint2'])
    document = json.loads(path.read_text())
    document['theta'][0][0] = None
    path.write_text(json.dumps(document))
    with pytest.raises(AdaptiveStateError, match='non-finite'):
        load_theta(str(path), other, ['joint1', 'joint2'])
    path.write_text('{')
    with pytest.raises(AdaptiveStateError, match='not valid JSON'):
        load_theta(str(path), other, ['joint1', 'joint2'])
    with pytest.raises(AdaptiveStateError, match='cannot read'):
        load_theta(str(tmp_path / 'none.json'), other, ['joint1', 'joint2'])


def test_a_restart_after_a_gap_accepts_older_stamps_once():
    selector = JointStateInput(['a', 'b'])
    selector.select(5_000, ['a', 'b'], [0, 0], [0, 0])
    with pytest.raises(RejectedInput):
        selector.select(10, ['a', 'b'], [0, 0], [0, 0])
    selector.select(10, ['a', 'b'], [0, 0], [0, 0], restart=True)
    assert selector.restarted and selector.restarts == 1
    selector.select(11, ['a', 'b'], [0, 0], [0, 0], restart=True)   # newer: no restart
    assert not selector.restarted and selector.restarts == 1


def test_limit_output_clamps_and_refuses_non_finite():
    from cnf_fuzzy_ros.safety.watchdog import limit_output
    assert limit_output((150.0, -80.0), (100.0, 50.0)) == (100.0, -50.0)
    assert limit_output((1.5, -2.5), (100.0, 50.0)) == (1.5, -2.5)
    assert limit_output((NAN, 0.0), (100.0, 50.0)) is None
    assert limit_output((0.0, math.inf), (100.0, 50.0)) is None


def test_diagnostic_status_levels_and_rejection_counts():
    from cnf_fuzzy_ros.safety.watchdog import diagnostic_status, ERROR, OK, WARN
    dog = Watchdog(timeout=0.05)
    counter = RejectionCounter()
    level, message, _ = diagnostic_status(dog, counter, {}, 0.0)
    assert level == WARN and 'waiting' in message
    dog.observe_state(0.0)
    dog.observe_reference(0.0)
    dog.check(0.01)
    counter.add('/joint_states', 'non_finite')
    level, message, values = diagnostic_status(dog, counter, {'steps': 7}, 0.01)
    values = dict(values)
    assert level == OK and '1 inputs rejected' in message
    assert values['rejected /joint_states non_finite'] == '1' and values['steps'] == '7'
    assert values['rejected_total'] == '1' and values['mode'] == 'active'
    dog.check(0.2)
    level, message, values = diagnostic_status(dog, counter, {}, 0.2)
    assert level == ERROR and 'joint states older than' in message
    assert float(dict(values)['joint_state_age_s']) == pytest.approx(0.2)


def test_watchdog_configure_keeps_the_mode_and_checks_the_timeout():
    dog = Watchdog(timeout=0.05)
    dog.observe_state(0.0)
    dog.observe_reference(0.0)
    dog.check(0.01)
    dog.configure(0.5, 0.1)
    assert dog.mode == 'active' and dog.check(0.2) is None    # 0.2 s < the new timeout
    with pytest.raises(ValueError):
        dog.configure(0.0, 0.1)


def test_a_joint_named_twice_is_refused_in_states_and_references():
    with pytest.raises(RejectedInput, match="'joint1' more than once") as info:
        JointStateInput(['joint1', 'joint2']).select(
            1, ['joint1', 'joint2', 'joint1'], [0, 0, 0], [0, 0, 0])
    assert info.value.reason == 'missing_joint'
    with pytest.raises(RejectedInput) as info:   # a repeated other joint too
        ReferenceInput(['joint1', 'joint2']).select(
            ['joint1', 'joint2', 'grip', 'grip'], [0, 0, 0, 0], [], [])
    assert info.value.reason == 'reference_joint_names'


def test_configure_takes_new_joints_and_keeps_checking_stamps():
    selector = JointStateInput(['a', 'b'])
    selector.select(10, ['a', 'b'], [0, 0], [0, 0])
    selector.configure(['b', 'a'], 1.0)
    assert selector.select(11, ['a', 'b'], [0.5, 0.25], [0, 0])[0] == (0.25, 0.5)
    with pytest.raises(RejectedInput) as info:
        selector.select(11, ['a', 'b'], [0, 0], [0, 0])
    assert info.value.reason == 'duplicate'
    with pytest.raises(RejectedInput) as info:
        selector.select(12, ['a', 'b'], [2.0, 0], [0, 0])   # the new limit, 1.0
    assert info.value.reason == 'implausible'


def test_watchdog_change_lines_say_what_the_output_does():
    from cnf_fuzzy_ros.safety.watchdog import change_message
    dog = Watchdog(timeout=0.05, ramp_time=0.1)
    dog.observe_state(0.0)
    dog.observe_reference(0.0)
    dog.check(0.01)
    assert dog.check(0.1) == 'engaged'
    assert 'publishing zero effort' in change_message('engaged', dog, 0.1, 'zero')
    assert 'lockstep: output unchanged' in change_message('engaged', dog, 0.1, 'zero',
                                                          acts=False)
    dog.observe_state(0.35)
    dog.observe_reference(0.35)
    assert dog.check(0.35) == 'released'
    # engaged at 0.1 s, released at 0.35 s
    assert 'after 0.250 s' in change_message('released', dog, 0.35, 'zero')
