"""
A node whose starter dies stops by itself (ros.environment.ParentWatch in run_node).

The bringup, the benchmarks and this harness start nodes in sessions of their own, so a
starter killed with SIGKILL cannot stop them; each node then sees its parent gone and
stops as on SIGINT.  The starter here is a small Python process that starts one node the
way orchestration.node_processes does (child_environment) and is then SIGKILLed.
"""

import os
import signal
import sys
import textwrap
import time

from cnf_fuzzy_ros.ros.environment import PARENT_PID_VARIABLE
import pytest

pytestmark = pytest.mark.ros

STARTER = textwrap.dedent("""
    import subprocess
    import sys
    import time

    from cnf_fuzzy_ros.ros.environment import child_environment
    import os

    log = open(sys.argv[1], 'wb')
    node = subprocess.Popen(
        [sys.executable, '-m', 'cnf_fuzzy_ros.ros.trajectory_node', '--ros-args',
         '-p', 'reference.window_duration:=0.1'],
        env=child_environment(os.environ), stdout=log, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, start_new_session=True)
    print('node', node.pid, flush=True)
    time.sleep(600)
""")


def _running(pid):
    """Return True while ``pid`` exists and is not a zombie (nobody may reap it here)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def _wait_for(condition, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


def test_a_node_stops_by_itself_when_its_starter_is_sigkilled(spawn, ros_env, tmp_path):
    node_log = tmp_path / 'node.log'
    starter = spawn([sys.executable, '-c', STARTER, str(node_log)], ros_env)
    assert _wait_for(lambda: 'node' in spawn.read_log(starter), 30), spawn.read_log(starter)
    node_pid = int(spawn.read_log(starter).split()[1])
    try:
        assert _wait_for(lambda: node_log.exists() and 'reference for' in node_log.read_text(),
                         60), node_log.read_text() if node_log.exists() else 'no log'
        with open(f'/proc/{node_pid}/environ', 'rb') as environ:
            assert f'{PARENT_PID_VARIABLE}={starter.pid}'.encode() in environ.read().split(b'\0')
        time.sleep(1.5)   # three looks of the watch: a live starter keeps the node running
        assert _running(node_pid) and 'is gone' not in node_log.read_text()
        os.kill(starter.pid, signal.SIGKILL)
        # the watch looks every 0.5 s; the node then stops as on SIGINT
        assert _wait_for(lambda: not _running(node_pid), 15), node_log.read_text()
        text = node_log.read_text()
        assert f'(PID {starter.pid}) is gone; stopping as on SIGINT' in text, text
        assert 'Traceback' not in text, text
    finally:
        if _running(node_pid):
            os.killpg(node_pid, signal.SIGKILL)
