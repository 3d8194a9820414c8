"""JointOrder: configured joints found by name in any message order."""

from cnf_fuzzy_ros.wire.joint_order import JointOrder, MissingJoints
import pytest


def test_indices_follow_the_configured_order_and_ignore_other_joints():
    order = JointOrder(['joint1', 'joint2'])
    names = ['gripper', 'joint2', 'wrist', 'joint1']
    where = order.indices(names)
    assert [names[i] for i in where] == ['joint1', 'joint2']
    assert order.indices(list(names)) == where   # the same list again, from the cache


@pytest.mark.parametrize('names, missing, repeated', [
    (['joint1'], ['joint2'], []),
    ([], ['joint1', 'joint2'], []),
    (['joint1', 'joint2', 'joint1'], [], ['joint1']),
])
def test_missing_or_repeated_joints_are_named(names, missing, repeated):
    with pytest.raises(MissingJoints) as caught:
        JointOrder(['joint1', 'joint2']).indices(names)
    assert caught.value.missing == missing and caught.value.repeated == repeated
    for joint in missing + repeated:
        assert repr(joint) in str(caught.value)


def test_a_repeated_joint_that_is_not_configured_is_ignored():
    assert JointOrder(['a']).indices(['x', 'a', 'x']) == (1,)
