"""
The environment rule of every ROS process this package starts: one domain, this machine.

ROS-free (it must not import rclpy): the test harness applies the same rule before it
knows whether rclpy imports.

* The discovery range is ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: a simulated
  controller must never reach a real robot's command topic.  A caller that lets the
  user widen it (the bringup) passes ``keep_discovery_range=True``; a range already set
  is then kept.
* With the LOCALHOST range, ``ROS_LOCALHOST_ONLY`` (deprecated in Jazzy, where it
  conflicts with the range) and ``ROS_STATIC_PEERS`` (peers on other machines) are
  removed.
* ``ROS_DOMAIN_ID``: ``domain_id`` when given, else the one set, else
  ``default_domain_id`` when given.
* ``AMENT_PREFIX_PATH`` defaults to ``sys.prefix``: the pip-installed ROS wheels keep
  their share/ tree in the venv, and ament_index_python raises when it is unset.
* ``PYTHONUNBUFFERED=1``: node logs reach their files as they are written.

A process that starts nodes (the bringup, the benchmarks, the test harness) also sets
``CNF_FUZZY_PARENT_PID`` to its own PID in their environment (:func:`child_environment`).
Each node then stops as on SIGINT once that process is gone (:class:`ParentWatch`,
checked in transport.run_node's spin loop): the nodes run in sessions of their own, so
a starter killed with SIGKILL would otherwise leave a plant, a controller and a recorder
running on its domain.  A node started by hand or by ``ros2 run`` has no such variable
and no watch.
"""

import os
import sys
import time

__all__ = ['child_environment', 'DISCOVERY_RANGE', 'LOCALHOST', 'PARENT_PID_VARIABLE',
           'ParentWatch', 'ros_environment', 'WIDENING_VARIABLES']

DISCOVERY_RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST = 'LOCALHOST'
#: removed with the LOCALHOST range: they would conflict with it or reach other hosts
WIDENING_VARIABLES = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS')
#: the PID of the process that started a node; the node stops once it is gone
PARENT_PID_VARIABLE = 'CNF_FUZZY_PARENT_PID'


def ros_environment(base=None, domain_id=None, default_domain_id=None,
                    keep_discovery_range=False):
    """
    Return a copy of ``base`` (default ``os.environ``) under the rule of this module.

    Parameters
    ----------
    base : mapping, optional
        The environment to start from; it is not modified.
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` to set, whatever ``base`` holds.
    default_domain_id : int, optional
        ``ROS_DOMAIN_ID`` when neither ``domain_id`` nor ``base`` gives one.
    keep_discovery_range : bool
        Keep a ``ROS_AUTOMATIC_DISCOVERY_RANGE`` that ``base`` sets (non-empty) instead
        of forcing LOCALHOST.

    Returns
    -------
    dict
        The new environment.

    """
    env = dict(os.environ if base is None else base)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    elif default_domain_id is not None and not env.get('ROS_DOMAIN_ID', '').strip():
        env['ROS_DOMAIN_ID'] = str(default_domain_id)
    if not (keep_discovery_range and env.get(DISCOVERY_RANGE, '').strip()):
        env[DISCOVERY_RANGE] = LOCALHOST
    if env[DISCOVERY_RANGE].strip().upper() == LOCALHOST:
        for name in WIDENING_VARIABLES:
            env.pop(name, None)
    if not env.get('AMENT_PREFIX_PATH'):
        env['AMENT_PREFIX_PATH'] = sys.prefix
    env['PYTHONUNBUFFERED'] = '1'
    return env


def child_environment(env):
    """Return a copy of ``env`` naming this process as the parent its nodes watch."""
    return {**env, PARENT_PID_VARIABLE: str(os.getpid())}


class ParentWatch:
    """
    Tell whether the process that started this one is gone (its PID no longer the parent).

    When a parent dies its children are re-parented (to init or a subreaper), so
    ``os.getppid()`` changes; a parent that died before the watch was made is seen at
    the first check.  ``gone()`` looks at most every ``period`` seconds, so a spin loop
    may call it on every round.
    """

    def __init__(self, parent_pid, period=0.5):
        self.parent_pid = parent_pid
        self.period = period
        self.next_check = 0.0

    @classmethod
    def from_environment(cls, environ=None):
        """Return the watch of ``PARENT_PID_VARIABLE`` (None when unset or not a PID)."""
        value = (os.environ if environ is None else environ).get(PARENT_PID_VARIABLE, '')
        try:
            pid = int(value)
        except ValueError:
            return None
        return cls(pid) if pid > 1 else None

    def gone(self):
        """Return True once the parent has exited (checked every ``period`` seconds)."""
        now = time.monotonic()
        if now < self.next_check:
            return False
        self.next_check = now + self.period
        return os.getppid() != self.parent_pid
