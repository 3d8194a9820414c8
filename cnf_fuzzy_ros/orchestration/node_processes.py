"""
Node processes started by the bringup and the benchmarks: command lines, start, stop.

Each node runs as ``python -m cnf_fuzzy_ros.ros.<module> --ros-args --params-file ...``
in its own process group (its own session), output to a log file.  Stopping is SIGINT,
then SIGKILL after a grace period, and every process is reaped.  Each node also stops
by itself once the process that started it is gone (ros.environment.ParentWatch), so a
bringup killed with SIGKILL leaves no node running.  ROS-free.
"""

from dataclasses import dataclass, field
import os
import signal
import subprocess
import sys
import time

from cnf_fuzzy_ros.ros.environment import child_environment

__all__ = ['group_alive', 'KILL_GRACE_S', 'log_tail', 'node_command', 'NodeProcesses',
           'ProcessSpec', 'RECORDER', 'ros_value', 'signal_group', 'STOP_GRACE_S']

PACKAGE = 'cnf_fuzzy_ros'
#: the bag recorder's process name; it is stopped after the nodes, to keep their last messages
RECORDER = 'bag_recorder'
STOP_GRACE_S = 5.0       # SIGINT -> SIGKILL
KILL_GRACE_S = 5.0


@dataclass
class ProcessSpec:
    """
    One process the bringup starts: a label, its command line, its own variables.

    ``env``: variables set for this process only, over the run's environment (the
    recorder's transport, bags.writer.recorder_environment).
    """

    name: str
    argv: list
    env: dict = field(default_factory=dict)


def ros_value(value):
    """Format a parameter value for ``-p name:=value`` (YAML; '' for an empty string)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str) and not value:
        return "''"
    return str(value)


def node_command(module, config, overrides):
    """
    Return ``python -m cnf_fuzzy_ros.<module> --ros-args --params-file ... -p ...``.

    ``config`` None: no parameter file (every parameter at its default).
    """
    argv = [sys.executable, '-m', f'{PACKAGE}.ros.{module}', '--ros-args']
    if config:
        argv += ['--params-file', config]
    for name, value in overrides.items():
        argv += ['-p', f'{name}:={ros_value(value)}']
    return argv


class NodeProcesses:
    """The processes of one run, each in its own process group, output to a log file."""

    def __init__(self, specs, env, log_dir):
        self.specs = specs
        self.env = env
        self.log_dir = log_dir
        self.procs = []

    def start(self):
        for spec in self.specs:
            path = os.path.join(self.log_dir, f'{spec.name}.log')
            with open(path, 'wb') as log:
                proc = subprocess.Popen(spec.argv, stdout=log,
                                        env=child_environment({**self.env, **spec.env}),
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True)
            proc.spec, proc.log_path = spec, path
            self.procs.append(proc)

    def exited(self):
        """Return the processes that have already exited."""
        return [p for p in self.procs if p.poll() is not None]

    def stop(self):
        """
        Stop every process: SIGINT, then SIGKILL what is left after the grace period.

        The recorder is stopped last, once the nodes have exited, so that it writes every
        message they sent.  Returns the names of the processes that had to be killed.
        """
        nodes = [p for p in self.procs if p.spec.name != RECORDER]
        recorders = [p for p in self.procs if p.spec.name == RECORDER]
        killed = []
        for group in (nodes, recorders):
            self._signal_all(group, signal.SIGINT)
            if not self._wait(group, STOP_GRACE_S):
                killed += [p.spec.name for p in group if p.poll() is None]
                self._signal_all(group, signal.SIGKILL)
                self._wait(group, KILL_GRACE_S)
        for proc in self.procs:
            proc.wait()
        return killed

    @staticmethod
    def _signal_all(procs, sig):
        for proc in procs:
            signal_group(proc.pid, sig)

    @staticmethod
    def _wait(procs, grace):
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            if all(p.poll() is not None and not group_alive(p.pid) for p in procs):
                return True
            time.sleep(0.05)
        return False


def group_alive(pgid):
    """Return True while a process of group ``pgid`` exists (a zombie leader counts)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass   # it exists, owned by someone else
    return True


def signal_group(pgid, sig):
    """Send ``sig`` to process group ``pgid``; a group that is gone is not an error."""
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


def log_tail(path, lines=12):
    """Return the last ``lines`` lines of a log file."""
    try:
        with open(path, 'rb') as stream:
            text = stream.read().decode(errors='replace')
    except OSError:
        return ''
    return '\n'.join(text.rstrip().splitlines()[-lines:])
