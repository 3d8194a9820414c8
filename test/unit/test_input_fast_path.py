"""
The controller's input checks keep their rules on the per-message fast path.

safety.input_validation indexes a joint-name list once and reuses it while the next
message names the same joints, and checks values with one comparison chain.  The oracle
here picks each joint by name from a dict and applies the rules as written.
"""

from array import array
import math

from cnf_fuzzy_ros.safety.input_validation import JointStateInput, ReferenceInput
from cnf_fuzzy_ros.safety.input_validation import RejectedInput
import numpy as np
import pytest

JOINTS = ['a', 'b', 'c']
ORDERS = [['a', 'b', 'c'], ['c', 'x', 'a', 'b'], ['a', 'b', 'c'], ['b', 'c', 'a'],
          ['b', 'c', 'a']]


def by_name(names, values, joints=JOINTS):
    """Return the values of ``joints`` looked up by name (the oracle)."""
    table = dict(zip(names, values))
    return tuple(float(table[j]) for j in joints)


def test_states_whose_name_order_changes_are_picked_by_name_every_time():
    checker = JointStateInput(JOINTS)
    for k, names in enumerate(ORDERS):
        position = array('d', [0.1 * (i + 1) + k for i in range(len(names))])
        velocity = [-0.5 * (i + 1) - k for i in range(len(names))]
        q, qdot = checker.select(k, names, position, velocity)
        assert q == by_name(names, position) and qdot == by_name(names, velocity)
        assert all(type(v) is float for v in q + qdot)


def test_array_list_and_numpy_fields_give_the_same_floats():
    names = ['c', 'a', 'b']
    values = [1.0, 2, np.float32(0.25)]
    picked = [JointStateInput(JOINTS).select(0, names, kind(values), kind(values))[0]
              for kind in (lambda v: array('d', v), list, np.array)]
    assert picked[0] == picked[1] == picked[2] == (2.0, 0.25, 1.0)
    assert all(type(v) is float for q in picked for v in q)


@pytest.mark.parametrize('bad, reason', [(math.nan, 'non_finite'), (math.inf, 'non_finite'),
                                         (-math.inf, 'non_finite'), (1.0e4 + 1, 'implausible'),
                                         (-2.0e4, 'implausible')])
def test_a_bad_value_is_refused_with_its_reason_after_good_states(bad, reason):
    checker = JointStateInput(JOINTS, plausible_limit=1.0e4)
    checker.select(0, JOINTS, array('d', [0.0] * 3), array('d', [0.0] * 3))
    for field in (0, 1):
        fields = [array('d', [0.0, 1.0e4, -1.0e4]), array('d', [0.0, 0.0, 0.0])]
        fields[field][1] = bad
        with pytest.raises(RejectedInput) as error:
            checker.select(1, JOINTS, *fields)
        assert error.value.reason == reason
    # the limit itself is plausible; a refused state leaves the stamp check where it was
    assert checker.select(1, JOINTS, [1.0e4] * 3, [-1.0e4] * 3)[0] == (1.0e4,) * 3


def test_an_infinite_limit_still_refuses_infinity_and_nan():
    checker = JointStateInput(JOINTS, plausible_limit=math.inf)
    assert checker.select(0, JOINTS, [1.0e300] * 3, [0.0] * 3)[0] == (1.0e300,) * 3
    for bad in (math.inf, math.nan):
        with pytest.raises(RejectedInput) as error:
            checker.select(1, JOINTS, [0.0, bad, 0.0], [0.0] * 3)
        assert error.value.reason == 'non_finite'


def test_new_joints_are_indexed_again_after_configure():
    checker = JointStateInput(JOINTS)
    names = ['a', 'b', 'c', 'd']
    checker.select(0, names, [1.0, 2.0, 3.0, 4.0], [0.0] * 4)
    checker.configure(['d', 'a'], 1.0e4)
    assert checker.select(1, names, [1.0, 2.0, 3.0, 4.0], [0.0] * 4)[0] == (4.0, 1.0)
    with pytest.raises(RejectedInput) as error:
        checker.select(2, ['a', 'b'], [0.0, 0.0], [0.0, 0.0])
    assert error.value.reason == 'missing_joint'


def test_reference_points_follow_their_names_and_keep_the_rules():
    checker = ReferenceInput(JOINTS, plausible_limit=10.0)
    for names in ORDERS:
        positions = array('d', [0.5 * (i + 1) for i in range(len(names))])
        velocities = [0.25 * i for i in range(len(names))]
        got = checker.select(names, positions, velocities, [])
        assert got == (by_name(names, positions), by_name(names, velocities), (0.0,) * 3)
    for names in (['a', 'b'], ['a', 'b', 'c', 'a']):   # a joint missing, one twice
        with pytest.raises(RejectedInput) as error:
            checker.select(names, [0.0] * len(names), [], [])
        assert error.value.reason == 'reference_joint_names'
    with pytest.raises(RejectedInput) as error:   # names fine and cached, values not
        checker.select(['b', 'c', 'a'], [0.0, 10.5, 0.0], [], [])
    assert error.value.reason == 'reference_values'
    with pytest.raises(RejectedInput) as error:
        checker.select(['b', 'c', 'a'], [0.0] * 3, [], [math.nan] * 3)
    assert error.value.reason == 'reference_values'
