"""ros.environment.ParentWatch and child_environment: who a started node watches."""

import os

from cnf_fuzzy_ros.ros.environment import child_environment, PARENT_PID_VARIABLE, ParentWatch


def test_child_environment_names_this_process_and_keeps_the_rest():
    base = {'ROS_DOMAIN_ID': '7', PARENT_PID_VARIABLE: '12345'}
    env = child_environment(base)
    assert env == {'ROS_DOMAIN_ID': '7', PARENT_PID_VARIABLE: str(os.getpid())}
    assert base[PARENT_PID_VARIABLE] == '12345'   # the given mapping is not modified


def test_no_watch_without_a_usable_parent_pid():
    for value in (None, '', 'abc', '1', '0', '-5'):
        environ = {} if value is None else {PARENT_PID_VARIABLE: value}
        assert ParentWatch.from_environment(environ) is None, value


def test_the_watch_sees_its_own_parent_alive_and_any_other_pid_gone():
    assert not ParentWatch.from_environment({PARENT_PID_VARIABLE: str(os.getppid())}).gone()
    # a PID that is not this process's parent: the parent it names has gone
    assert ParentWatch(os.getppid() + 100000).gone()


def test_the_watch_looks_at_most_once_per_period():
    watch = ParentWatch(os.getppid() + 100000, period=3600.0)
    assert watch.gone()
    assert not watch.gone()   # the next look is an hour away
