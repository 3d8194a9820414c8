"""Smoke tests for the DDS isolation and process clean-up helpers."""

import os
import shutil
import signal
import sys
import textwrap
import time
import uuid

import pytest
import ros_isolation

TALKER = textwrap.dedent("""
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String

    topic, token = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node('dds_isolation_talker')
    publisher = node.create_publisher(String, topic, 10)
    print('talker up', flush=True)
    try:
        while rclpy.ok():
            publisher.publish(String(data=token))
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print('talker stopped', flush=True)
""")

LISTENER = textwrap.dedent("""
    import os
    import sys
    import time

    import rclpy
    from std_msgs.msg import String

    topic, token, timeout = sys.argv[1], sys.argv[2], float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('dds_isolation_listener')
    received = []
    node.create_subscription(String, topic, lambda m: received.append(m.data), 10)
    deadline = time.monotonic() + timeout
    while token not in received and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    domain = os.environ.get('ROS_DOMAIN_ID')
    if token in received:
        print('received %s on domain %s' % (token, domain), flush=True)
        sys.exit(0)
    print('nothing received on domain %s' % domain, flush=True)
    sys.exit(2)
""")


@pytest.mark.ros
def test_message_crosses_between_subprocesses(ros_env, ros_domain_id, spawn):
    assert ros_env['ROS_DOMAIN_ID'] == str(ros_domain_id) != '0'
    assert ros_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in ros_env
    token = uuid.uuid4().hex
    topic = 'dds_isolation_' + token[:12]

    listener = spawn([sys.executable, '-c', LISTENER, topic, token, '30'], env=ros_env)
    talker = spawn([sys.executable, '-c', TALKER, topic, token], env=ros_env)

    listener_rc = listener.wait(timeout=60)
    listener_log = spawn.read_log(listener)
    assert listener_rc == 0, listener_log + spawn.read_log(talker)
    assert f'received {token} on domain {ros_domain_id}' in listener_log

    codes = spawn.close()
    assert codes == [0, 0], spawn.read_log(talker)
    assert 'talker stopped' in spawn.read_log(talker)
    for proc in (listener, talker):
        assert proc.returncode is not None
        with pytest.raises(ProcessLookupError):
            os.killpg(proc.pgid, 0)


SIGINT_IGNORING_TREE = textwrap.dedent("""
    import signal
    import subprocess
    import sys
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
    print('child', child.pid, flush=True)
    time.sleep(600)
""")


def test_spawner_escalates_to_sigkill_and_kills_the_group(tmp_path):
    spawner = ros_isolation.ProcessSpawner(
        tmp_path, sigint_grace=0.5, sigkill_grace=5.0)
    try:
        proc = spawner([sys.executable, '-c', SIGINT_IGNORING_TREE])
        deadline = time.monotonic() + 20
        while 'child' not in spawner.read_log(proc) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert 'child' in spawner.read_log(proc), spawner.read_log(proc)
    finally:
        codes = spawner.close()
    assert codes == [-signal.SIGKILL]
    with pytest.raises(ProcessLookupError):
        os.killpg(proc.pgid, 0)


HUNG_IN_A_FUNCTION = textwrap.dedent("""
    import time

    def stuck_where_this_test_looks():
        print('started', flush=True)
        time.sleep(600)

    stuck_where_this_test_looks()
""")


def test_a_timed_out_wait_shows_the_stacks_of_the_hung_process(tmp_path):
    spawner = ros_isolation.ProcessSpawner(tmp_path)
    try:
        proc = spawner([sys.executable, '-c', HUNG_IN_A_FUNCTION])
        ros_isolation.wait_for_log(spawner, proc, 'started')
        with pytest.raises(AssertionError) as failure:
            ros_isolation.wait_for_log(spawner, proc, 'never printed', timeout=0.5)
    finally:
        codes = spawner.close()
    message = str(failure.value)
    assert "no 'never printed' within 0.5 s" in message
    # faulthandler's dump, naming the function the process was in
    assert 'Fatal Python error: Aborted' in message, message
    assert 'in stuck_where_this_test_looks' in message, message
    # gdb's, where this machine has it: the sleep the process is in
    if shutil.which('gdb'):
        assert f'native stacks of PID {proc.pid} (gdb):' in message, message
        assert 'nanosleep' in message, message
    else:
        assert 'no native stacks: gdb is not on this machine' in message, message
    assert codes == [-signal.SIGABRT]
