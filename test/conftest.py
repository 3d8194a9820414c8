"""
Shared pytest configuration for cnf_fuzzy_ros.

* Every test run uses its own ROS domain id and localhost-only discovery,
  both for the pytest process itself (in-process rclpy tests) and for the
  subprocesses started through the ``ros_env`` and ``spawn`` fixtures.
* ROS log files go to a temporary ROS_LOG_DIR (removed at the end of the
  run) instead of ~/.ros/log, unless ROS_LOG_DIR is already set.
* Tests marked ``ros`` are skipped when rclpy cannot be imported, except in
  CI (``CI=true``): there a missing or broken rclpy ends the run with an error
  that says why, before collection (test modules that import rclpy would
  otherwise fail first, with a less clear error).
* Every skipped test is listed at the end of the run with its reason.  In CI a
  skip that is not in ``ALLOWED_SKIPS`` fails the run: a check skipped on the
  machine where CI runs is not a check.
"""

import os
import shutil
import sys
import tempfile

import pytest

# the harness modules (ros_isolation, fault_scenarios, ...) live in test/support
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), 'support'))
# ROS-free by rule (see its docstring): rclpy is checked before anything imports it
import ros_isolation  # noqa: E402

#: node id (or its prefix) -> why that test may skip in CI.  None is expected: the CI
#: image installs the ros and test extras, so every test can run there.
ALLOWED_SKIPS = {}
CI_VALUES = ('1', 'true', 'yes')

_STATE = {}


def in_ci(environ=None):
    """Return True when the run is CI's (``CI`` set to true, as CI services set it)."""
    environ = os.environ if environ is None else environ
    return environ.get('CI', '').strip().lower() in CI_VALUES


def allowed_skip(nodeid):
    """Return True if the test ``nodeid`` is on the allow-list of CI skips."""
    return any(nodeid == key or nodeid.startswith(key + '::') or nodeid.startswith(key + '[')
               for key in ALLOWED_SKIPS)


def pytest_configure(config):
    domain_id = ros_isolation.choose_domain_id()
    _STATE['domain_id'] = domain_id
    _STATE['previous_env'] = ros_isolation.apply_isolation(domain_id)
    _STATE['skips'] = []
    if not os.environ.get('ROS_LOG_DIR'):
        log_dir = tempfile.mkdtemp(prefix='cnf_fuzzy_ros_test_logs_')
        _STATE['log_dir'] = log_dir
        os.environ['ROS_LOG_DIR'] = log_dir


def pytest_unconfigure(config):
    log_dir = _STATE.pop('log_dir', None)
    if log_dir is not None:
        os.environ.pop('ROS_LOG_DIR', None)
        shutil.rmtree(log_dir, ignore_errors=True)
    previous = _STATE.pop('previous_env', None)
    if previous is not None:
        ros_isolation.restore_environ(previous)


def pytest_report_header(config):
    domain_id = _STATE.get('domain_id')
    return [f'ROS_DOMAIN_ID={domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST '
            f'RMW_IMPLEMENTATION={ros_isolation.DEFAULT_RMW} CI={in_ci()}']


def pytest_sessionstart(session):
    # Compile the n-joint kernels once, before any test starts URDF nodes: in a fresh
    # checkout each node process would otherwise compile them at the same time.
    try:
        from cnf_fuzzy_ros.control import joint_space_kernels
    except ImportError:      # the paper-arm install (no urdf extra): nothing to compile
        pass
    else:
        joint_space_kernels.warm_up()
    if not in_ci():
        return
    reason = ros_isolation.rclpy_import_error()
    if reason is not None:
        pytest.exit(f'CI=true and rclpy is not importable ({reason}): the ROS tests cannot '
                    'run, and CI does not skip them', returncode=1)


def pytest_collection_modifyitems(config, items):
    ros_items = [item for item in items if item.get_closest_marker('ros')]
    if not ros_items:
        return
    reason = ros_isolation.rclpy_import_error()
    if reason is None:
        return
    skip = pytest.mark.skip(reason=f'rclpy is not importable ({reason})')
    for item in ros_items:
        item.add_marker(skip)


def pytest_runtest_logreport(report):
    if report.skipped and not hasattr(report, 'wasxfail'):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) \
            else str(report.longrepr)
        if reason.startswith('Skipped: '):
            reason = reason[len('Skipped: '):]
        _STATE.setdefault('skips', []).append((report.nodeid, reason))


def unexpected_skips():
    """Return the (node id, reason) of the skips of this run not on the allow-list."""
    return [(nodeid, reason) for nodeid, reason in _STATE.get('skips', [])
            if not allowed_skip(nodeid)]


def pytest_sessionfinish(session, exitstatus):
    if in_ci() and unexpected_skips() and exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    skips = _STATE.get('skips', [])
    if not skips:
        return
    terminalreporter.section(f'{len(skips)} skipped')
    for nodeid, reason in skips:
        if allowed_skip(nodeid):
            mark = 'allowed'
        else:
            mark = 'UNEXPECTED, fails the run in CI' if in_ci() else 'not allowed in CI'
        terminalreporter.line(f'SKIPPED {nodeid}: {reason} ({mark})')
    if in_ci() and unexpected_skips():
        terminalreporter.line(f'CI=true: {len(unexpected_skips())} skip(s) not in '
                              'ALLOWED_SKIPS of test/conftest.py; the run fails', red=True)


@pytest.fixture(scope='session')
def ros_domain_id():
    """Return the ROS domain id that this test run uses."""
    return _STATE['domain_id']


@pytest.fixture(scope='session')
def ros_env(ros_domain_id):
    """Return an environment for ROS subprocesses isolated on this run's domain."""
    return ros_isolation.isolated_env(ros_domain_id)


@pytest.fixture
def spawn(tmp_path):
    """
    Return a ``ProcessSpawner`` that starts subprocesses in their own group.

    Call it with ``(cmd, env, **popen_kwargs)``; it returns the ``Popen``.
    At teardown each process group still running gets SIGINT, then SIGKILL
    after 5 s, and every spawned process is reaped.
    """
    spawner = ros_isolation.ProcessSpawner(tmp_path / 'spawned')
    try:
        yield spawner
    finally:
        spawner.close()
