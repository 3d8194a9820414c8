"""
Helpers that keep DDS traffic of the tests on this machine and on its own domain.

Each pytest run gets one ROS domain id (1..100, derived from the pid of the
pytest process, or taken from ``CNF_FUZZY_TEST_ROS_DOMAIN_ID``), and all ROS
processes it starts talk over localhost only.  ``ProcessSpawner`` starts
subprocesses in their own process group and makes sure every one of them is
stopped (SIGINT, then SIGKILL) and reaped.

The harness may import only the ROS-free modules of the package under test
(``cnf_fuzzy_ros.ros.environment``, ``cnf_fuzzy_ros.orchestration.node_processes``) at import
time: conftest.py imports this module before it knows whether rclpy imports, and a
broken rclpy must be reported by ``rclpy_import_error`` (a CI failure), not crash the
harness.  Anything that needs rclpy imports it inside the function that uses it.
"""

import os
import shutil
import signal
import subprocess
import time

from cnf_fuzzy_ros.orchestration.node_processes import group_alive, signal_group
from cnf_fuzzy_ros.ros.environment import child_environment, ros_environment

DOMAIN_ID_OVERRIDE_VAR = 'CNF_FUZZY_TEST_ROS_DOMAIN_ID'
MIN_DOMAIN_ID = 1
MAX_DOMAIN_ID = 100
DEFAULT_RMW = 'rmw_fastrtps_cpp'
SIGINT_GRACE_S = 5.0
SIGKILL_GRACE_S = 5.0
STACK_DUMP_GRACE_S = 5.0
NATIVE_FRAMES = 15
NATIVE_LINE_CHARS = 150


def choose_domain_id(pid=None, environ=None):
    """
    Return the ROS domain id for this test run.

    The id is taken from ``CNF_FUZZY_TEST_ROS_DOMAIN_ID`` when set (it must be
    in 1..100), otherwise derived from ``pid`` (default: this process) so that
    concurrent test runs are unlikely to share a domain.  Domain 0, the
    default of every ROS installation, is never chosen.
    """
    environ = os.environ if environ is None else environ
    override = environ.get(DOMAIN_ID_OVERRIDE_VAR, '').strip()
    if override:
        value = int(override)
        if not MIN_DOMAIN_ID <= value <= MAX_DOMAIN_ID:
            raise ValueError(
                f'{DOMAIN_ID_OVERRIDE_VAR}={value} is outside '
                f'{MIN_DOMAIN_ID}..{MAX_DOMAIN_ID}')
        return value
    pid = os.getpid() if pid is None else pid
    span = MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1
    return MIN_DOMAIN_ID + pid % span


def isolated_env(domain_id, base=None):
    """
    Return a copy of ``base`` (default ``os.environ``) isolated on ``domain_id``.

    The package's rule (cnf_fuzzy_ros.ros.environment: LOCALHOST discovery, whatever
    the caller's environment says) plus one RMW for every process of the run.
    """
    env = ros_environment(base, domain_id=domain_id)
    env['RMW_IMPLEMENTATION'] = DEFAULT_RMW
    return env


def apply_isolation(domain_id, environ=None):
    """
    Isolate ``environ`` (default ``os.environ``) in place, as ``isolated_env`` would.

    Returns the previous values (``None`` for unset ones) of every variable it changed,
    so that they can be restored with ``restore_environ``.
    """
    environ = os.environ if environ is None else environ
    target = isolated_env(domain_id, environ)
    previous = {}
    for name in sorted(set(environ) | set(target)):
        if environ.get(name) == target.get(name):
            continue
        previous[name] = environ.get(name)
        if name in target:
            environ[name] = target[name]
        else:
            del environ[name]
    return previous


def restore_environ(previous, environ=None):
    """Undo ``apply_isolation`` using the values it returned."""
    environ = os.environ if environ is None else environ
    for name, value in previous.items():
        if value is None:
            environ.pop(name, None)
        else:
            environ[name] = value


class ProcessSpawner:
    """
    Start subprocesses in their own process group and stop them all at the end.

    ``spawner(cmd, env)`` returns the ``subprocess.Popen``.  When no
    ``stdout`` is given, output (stdout and stderr together) goes to a log
    file in ``log_dir``; its path is ``proc.log_path`` and ``read_log(proc)``
    returns its text.  ``close()`` sends SIGINT to every group still alive,
    waits up to ``sigint_grace`` seconds, then SIGKILLs what is left and reaps
    every process it started.
    """

    def __init__(self, log_dir, sigint_grace=SIGINT_GRACE_S,
                 sigkill_grace=SIGKILL_GRACE_S):
        self.log_dir = os.fspath(log_dir)
        self.sigint_grace = sigint_grace
        self.sigkill_grace = sigkill_grace
        self.processes = []
        self._log_files = []

    def __call__(self, cmd, env=None, **popen_kwargs):
        if popen_kwargs.pop('start_new_session', True) is not True:
            raise ValueError('spawned processes always get their own session')
        if 'stdout' not in popen_kwargs:
            os.makedirs(self.log_dir, exist_ok=True)
            index = len(self.processes)
            log_path = os.path.join(self.log_dir, f'proc{index}.log')
            log_file = open(log_path, 'wb')
            self._log_files.append(log_file)
            popen_kwargs['stdout'] = log_file
            popen_kwargs.setdefault('stderr', subprocess.STDOUT)
        else:
            log_path = None
        popen_kwargs.setdefault('stdin', subprocess.DEVNULL)
        # the nodes stop by themselves should this test process die without close()
        env = child_environment(os.environ if env is None else env)
        # a Python child hung past a test's timeout shows where (dump_stacks)
        env.setdefault('PYTHONFAULTHANDLER', '1')
        proc = subprocess.Popen(
            cmd, env=env, start_new_session=True, **popen_kwargs)
        proc.log_path = log_path
        # With start_new_session the child is the leader of a new group.
        proc.pgid = proc.pid
        self.processes.append(proc)
        return proc

    @staticmethod
    def read_log(proc):
        """Return what ``proc`` has written to its log file so far."""
        if proc.log_path is None:
            return ''
        with open(proc.log_path, 'rb') as handle:
            return handle.read().decode(errors='replace')

    def dump_stacks(self, proc, grace=STACK_DUMP_GRACE_S):
        """
        Return the log of ``proc`` and its stacks, taken when a test gives up on it.

        Native stacks of every thread first, by gdb where this machine has it (a hang in
        the middleware shows there); then SIGABRT, on which Python writes every thread's
        Python stack to stderr, which is the log (PYTHONFAULTHANDLER, set by this
        spawner), and dies.  Only the leader is asked.
        """
        native = ''
        if proc.poll() is None:
            native = native_stacks(proc.pid)
            proc.send_signal(signal.SIGABRT)
            try:
                proc.wait(grace)
            except subprocess.TimeoutExpired:
                pass
        return f'{self.read_log(proc)}\n{native}'

    def stop(self, proc, sig=signal.SIGINT):
        """Send ``sig`` to the process group of ``proc``."""
        signal_group(proc.pgid, sig)

    def close(self):
        """Stop and reap every spawned process; return their exit codes."""
        live = [p for p in self.processes if group_alive(p.pgid)]
        for proc in live:
            signal_group(proc.pgid, signal.SIGINT)
        self._wait_groups(live, self.sigint_grace)
        stubborn = [p for p in live if group_alive(p.pgid)]
        for proc in stubborn:
            signal_group(proc.pgid, signal.SIGKILL)
        self._wait_groups(stubborn, self.sigkill_grace)
        for proc in self.processes:
            # Reap the leader; after SIGKILL this returns promptly.
            proc.wait()
        for log_file in self._log_files:
            log_file.close()
        self._log_files = []
        return [p.returncode for p in self.processes]

    @staticmethod
    def _wait_groups(procs, grace):
        deadline = time.monotonic() + grace
        pending = list(procs)
        while pending and time.monotonic() < deadline:
            for proc in pending:
                proc.poll()  # reaps the leader when it has exited
            # A group is done when its leader is reaped and no member remains.
            pending = [p for p in pending
                       if p.returncode is None or group_alive(p.pgid)]
            if pending:
                time.sleep(0.05)


def native_stacks(pid, frames=NATIVE_FRAMES):
    """Return gdb's backtrace of every thread of ``pid`` (innermost ``frames``), or why not."""
    gdb = shutil.which('gdb')
    if gdb is None:
        return '(no native stacks: gdb is not on this machine)'
    try:
        done = subprocess.run(
            [gdb, '-p', str(pid), '-batch', '-nx', '-ex', f'thread apply all bt {frames}'],
            stdin=subprocess.DEVNULL, capture_output=True, text=True,
            timeout=STACK_DUMP_GRACE_S * 6)
    except subprocess.TimeoutExpired:
        return '(no native stacks: gdb did not finish)'
    # the threads' frames, each line cut short: the calls are what tells
    lines = done.stdout[done.stdout.find('\nThread '):].splitlines()
    threads = '\n'.join(line[:NATIVE_LINE_CHARS] for line in lines)
    return f'native stacks of PID {pid} (gdb):{threads}' if threads.strip() else \
        f'(no native stacks: gdb said {done.stderr.strip()[-300:]!r})'


def in_process_node(name):
    """
    Yield (node, executor): an rclpy node of this process on a private context.

    The classic executor: the tests create and destroy subscriptions as they go, which
    the events executor is not proven for.  For ``yield from`` in a fixture.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


def spin_until(executor, condition, timeout, explain=str, period=0.05):
    """Spin ``executor`` until ``condition()``; fail after ``timeout`` s with ``explain()``."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out; {explain()}'
        executor.spin_once(timeout_sec=period)


def wait_for_log(spawn, proc, text, timeout=30.0):
    """
    Wait until ``text`` is in the log of ``proc``; fail if it exits or time runs out.

    On a timeout the message has the log and the process's native and Python stacks at
    that moment (ProcessSpawner.dump_stacks), which ends the process.
    """
    deadline = time.monotonic() + timeout
    while text not in spawn.read_log(proc):
        assert proc.poll() is None, f'exited with {proc.returncode}:\n{spawn.read_log(proc)}'
        if time.monotonic() >= deadline:
            raise AssertionError(f'no {text!r} within {timeout:g} s; the log, ending with '
                                 f'the stacks at the timeout:\n{spawn.dump_stacks(proc)}')
        time.sleep(0.02)


def rclpy_import_error():
    """Return why rclpy cannot be used here, or ``None`` when it imports."""
    try:
        import rclpy  # noqa: F401
        from rclpy.impl.implementation_singleton import rclpy_implementation  # noqa: F401
    except Exception as exc:  # ImportError, or OSError for missing libraries
        return f'{type(exc).__name__}: {exc}'
    return None


def activate_controller(node, executor, ns='', timeout=120.0, name='cnf_controller'):
    """
    Configure, then activate, ``<ns>/<name>`` through its lifecycle services, as a spawner.

    ``node`` and ``executor``: this test's (in_process_node).  Fails the test when a
    transition is refused or the services do not come within ``timeout`` (a first
    configure compiles the law's kernels).  Returns the LifecycleClient.
    """
    from cnf_fuzzy_ros.ros.lifecycle_client import LifecycleClient
    client = LifecycleClient(node, f'{ns.rstrip("/")}/{name}')
    assert client.wait_ready(executor, timeout), f'no lifecycle services of {client.target}'
    for label in ('configure', 'activate'):
        success, state = client.transition(executor, label, timeout)
        assert success, f'{client.target}: {label} refused (state {state})'
    return client


def lifecycle_cli(env, target, *transitions, timeout=120):
    """
    Run the cnf_fuzzy_lifecycle console script (python -m) on ``target``; return its output.

    As an operator or a spawner without rclpy in the test process would; fails the test
    unless every transition succeeded (exit status 0).
    """
    import sys
    proc = subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.ros.lifecycle_client', target,
                           *transitions], env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout
