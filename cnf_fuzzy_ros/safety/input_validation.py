"""
Check what arrives on the controller's input topics before it reaches the control law.

ROS-free: the controller node passes message fields in and gets floats back, or a
:class:`RejectedInput` naming the reason.  Rules (what a real driver sends):

- Joints are picked by name; a JointState may list them in any order and carry other
  joints.  joint_state_broadcaster sends every joint with position, velocity and effort
  arrays of equal length and fills an interface a joint lacks with NaN, so only the
  fields the controller uses (position and velocity of its own joints) must be finite.
- A reference (one JointTrajectory point) is mapped by name too; missing velocities or
  accelerations mean zero, as in single-point streaming; positions are required.
- Stamps must increase: an older stamp is 'stamp_backwards', an equal one 'duplicate'.
- Values beyond ``plausible_limit`` are 'implausible' (a stuck encoder or garbage).
- Serialized bytes that are not a message of the topic's type (truncated, counts
  beyond the end: wire.joint_state_cdr, wire.trajectory_cdr) are 'malformed'.
"""

from array import array
from collections import Counter
import math
from operator import itemgetter
import sys

from cnf_fuzzy_ros.wire.joint_order import JointOrder, MissingJoints
import numpy as np

REASONS = ('empty', 'length_mismatch', 'missing_joint', 'non_finite', 'implausible',
           'stamp_backwards', 'duplicate', 'reference_joint_names', 'reference_values',
           'malformed')
#: Reasons the controller node adds: a state superseded before its reference came, a
#: state before any reference (realtime), a torque the law returned as NaN.
NODE_REASONS = ('superseded', 'no_reference', 'non_finite_torque')


class RejectedInput(ValueError):
    """An input message was refused; ``reason`` is one of REASONS."""

    def __init__(self, reason, message):
        self.reason = reason
        super().__init__(message)


def _finite(values, limit):
    """Return True if every value is finite and within +-limit."""
    return all(math.isfinite(v) and -limit <= v <= limit for v in values)


def _within(values, bound):
    """
    Return True if every value lies in [-bound, bound] (a NaN never does).

    With a finite ``bound`` this is _finite(values, bound) in one comparison chain per
    value: the per-message check, with no generator.
    """
    for value in values:
        if not -bound <= value <= bound:
            return False
    return True


def _bound(limit):
    """Return the finite bound that _within checks for ``limit`` (inf: the largest float)."""
    return min(float(limit), sys.float_info.max)


def _picker(index):
    """
    Return values -> tuple of the floats at ``index``, built once per joint-name list.

    A message's float64[] field is an array('d') (its items are floats already); any
    other sequence (a list in the tests, numpy) goes through float() as before.
    """
    if len(index) == 1:
        (only,) = index
        return lambda values: (float(values[only]),)
    get = itemgetter(*index)

    def pick(values):
        if type(values) is array and values.typecode == 'd':
            return get(values)
        return tuple(map(float, get(values)))
    return pick


class JointStateInput:
    """Selects the configured joints from JointState fields and checks them."""

    def __init__(self, joints, plausible_limit=1.0e4):
        self.configure(joints, plausible_limit)
        self.last_stamp = None
        self.restarts = 0
        self.restarted = False

    def configure(self, joints, plausible_limit):
        """Take new joints and limit (runtime parameters); the stamp check carries on."""
        self.order = JointOrder(joints)
        self.joints = self.order.joints
        self.plausible_limit = float(plausible_limit)
        self._bound = _bound(plausible_limit)
        # a driver sends one name list: its index and picker are kept for the next state
        self._names, self._pick = None, None

    def _indices(self, names):
        try:
            return self.order.indices(names)
        except MissingJoints as error:
            raise RejectedInput('missing_joint', f'joint state {error} (it names '
                                f"{list(names)}; the controller's joints are "
                                f'{list(self.joints)})') from None

    def select(self, stamp_ns, names, position, velocity, restart=False):
        """
        Return (q, qdot) of the configured joints (n each), or raise RejectedInput.

        With ``restart`` (the caller saw a gap in the input, e.g. the watchdog is
        engaged) a stamp older than the last one is taken as a restarted driver or
        simulation whose clock began again: it is accepted, ``restarts`` counts it and
        :attr:`restarted` is True until the next call.
        """
        self.restarted = False
        if not names:
            raise RejectedInput('empty', 'joint state has no joint names')
        if len(position) != len(names) or len(velocity) != len(names):
            raise RejectedInput('length_mismatch',
                                f'joint state has {len(names)} names, {len(position)} '
                                f'positions and {len(velocity)} velocities')
        if names != self._names:
            self._pick = _picker(self._indices(names))
            self._names = list(names)
        q, qdot = self._pick(position), self._pick(velocity)
        if not (_within(q, self._bound) and _within(qdot, self._bound)):
            self._refuse_values(q, qdot)
        self._check_stamp(stamp_ns, restart)
        return q, qdot

    def _refuse_values(self, q, qdot):
        """Raise the RejectedInput for values that failed the fast check: its reason."""
        if not (_finite(q, math.inf) and _finite(qdot, math.inf)):
            raise RejectedInput('non_finite', f'non-finite position or velocity: q={q}, '
                                f'qdot={qdot}')
        raise RejectedInput('implausible', f'|q| or |qdot| > {self.plausible_limit:g}: '
                            f'q={q}, qdot={qdot}')

    def _check_stamp(self, stamp_ns, restart=False):
        if restart and self.last_stamp is not None and stamp_ns < self.last_stamp:
            self.restarts += 1
            self.restarted = True
        elif self.last_stamp is not None:
            if stamp_ns < self.last_stamp:
                raise RejectedInput('stamp_backwards', f'stamp {stamp_ns} ns is older than '
                                    f'the last accepted {self.last_stamp} ns')
            if stamp_ns == self.last_stamp:
                raise RejectedInput('duplicate', f'stamp {stamp_ns} ns was already used')
        self.last_stamp = stamp_ns


class ReferenceInput:
    """Maps one JointTrajectory point onto the configured joints and checks it."""

    def __init__(self, joints, plausible_limit=1.0e4):
        self.configure(joints, plausible_limit)

    def configure(self, joints, plausible_limit):
        """Take new joints and limit (runtime parameters)."""
        self.order = JointOrder(joints)
        self.joints = self.order.joints
        self.plausible_limit = float(plausible_limit)
        self._bound = _bound(plausible_limit)
        self._names, self._pick = None, None   # the last accepted joint_names, its picker
        self._zeros = (0.0,) * len(self.joints)

    def _check_names(self, names):
        """Index a joint_names list not seen last time (a trajectory's points share it)."""
        try:
            index = self.order.indices(names)
        except MissingJoints:
            index = None
        # a trajectory names each of its joints once, configured or not
        if index is None or len(set(names)) != len(names):
            raise RejectedInput('reference_joint_names',
                                f'reference joint_names {list(names)} do not name each of '
                                f'{list(self.joints)} exactly once')
        self._pick = _picker(index)
        self._names = list(names)

    def select(self, names, positions, velocities, accelerations):
        """Return (q_d, qdot_d, qddot_d) tuples, or raise RejectedInput."""
        if names != self._names:
            self._check_names(names)
        count = len(names)
        out = []
        for field, values, required in (('positions', positions, True),
                                        ('velocities', velocities, False),
                                        ('accelerations', accelerations, False)):
            if len(values) == 0 and not required:
                out.append(self._zeros)
                continue
            if len(values) != count:
                raise RejectedInput('reference_values',
                                    f'reference has {len(values)} {field} for '
                                    f'{count} joints')
            picked = self._pick(values)
            if not _within(picked, self._bound):
                raise RejectedInput('reference_values',
                                    f'reference {field} not finite or beyond '
                                    f'{self.plausible_limit:g}: {picked}')
            out.append(picked)
        return tuple(out)


class RejectionCounter(Counter):
    """Counts rejected messages per (topic, reason)."""

    def add(self, topic, reason):
        self[(topic, reason)] += 1

    def total(self):
        return sum(self.values())

    def summary(self):
        """Return 'topic: reason=n, ...' text, or 'none'."""
        if not self:
            return 'none'
        return ', '.join(f'{topic} {reason}={n}' for (topic, reason), n in sorted(self.items()))


def checked_points(reference_input, window):
    """
    Return (times, samples) of a window whose every point passes ``reference_input``.

    ``window`` is a wire.trajectory_cdr.Window read from the serialized bytes;
    ``reference_input`` is the controller's :class:`ReferenceInput`.  The first
    point goes through its ``select`` (joint names, lengths: RejectedInput as usual);
    the rest are checked at once (finite, within the plausible limit, times increasing).
    None: some check failed or the window is not in arrays; take the points one by one
    (GuardedController.take_reference), which refuses the message naming the problem.
    """
    if window.positions is None:
        return None
    times = window.times
    if not np.all(times[1:] > times[:-1]):
        return None
    first = [() if v is None else v[0] for v in
             (window.positions, window.velocities, window.accelerations)]
    try:
        reference_input.select(window.names, *first)   # names and lengths
    except RejectedInput:
        return None
    index = np.array(reference_input.order.indices(window.names), dtype=np.intp)
    limit = reference_input.plausible_limit
    picked = []
    for values in (window.positions, window.velocities, window.accelerations):
        if values is None:
            picked.append(None)
            continue
        if values.shape[1] != len(window.names):
            return None
        values = values[:, index]
        if not np.all(np.abs(values) <= limit):       # NaN fails too
            return None
        picked.append(values.tolist())
    zeros = (0.0,) * len(index)
    rows = [map(tuple, p) if p is not None else [zeros] * len(times) for p in picked]
    return times.tolist(), list(zip(*rows))
