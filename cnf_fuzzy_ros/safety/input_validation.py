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
"""

from collections import Counter
import math

from cnf_fuzzy_ros.core.joint_order import JointOrder, MissingJoints

REASONS = ('empty', 'length_mismatch', 'missing_joint', 'non_finite', 'implausible',
           'stamp_backwards', 'duplicate', 'reference_joint_names', 'reference_values')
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
        index = self._indices(names)
        q = tuple(float(position[i]) for i in index)
        qdot = tuple(float(velocity[i]) for i in index)
        if not (_finite(q, math.inf) and _finite(qdot, math.inf)):
            raise RejectedInput('non_finite', f'non-finite position or velocity: q={q}, '
                                f'qdot={qdot}')
        if not (_finite(q, self.plausible_limit) and _finite(qdot, self.plausible_limit)):
            raise RejectedInput('implausible', f'|q| or |qdot| > {self.plausible_limit:g}: '
                                f'q={q}, qdot={qdot}')
        self._check_stamp(stamp_ns, restart)
        return q, qdot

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

    def select(self, names, positions, velocities, accelerations):
        """Return (q_d, qdot_d, qddot_d) tuples, or raise RejectedInput."""
        try:
            index = self.order.indices(names)
        except MissingJoints:
            index = None
        # a trajectory names each of its joints once, configured or not
        if index is None or len(set(names)) != len(names):
            raise RejectedInput('reference_joint_names',
                                f'reference joint_names {list(names)} do not name each of '
                                f'{list(self.joints)} exactly once')
        out = []
        for field, values, required in (('positions', positions, True),
                                        ('velocities', velocities, False),
                                        ('accelerations', accelerations, False)):
            if len(values) == 0 and not required:
                out.append((0.0,) * len(index))
                continue
            if len(values) != len(names):
                raise RejectedInput('reference_values',
                                    f'reference has {len(values)} {field} for '
                                    f'{len(names)} joints')
            picked = tuple(float(values[i]) for i in index)
            if not _finite(picked, self.plausible_limit):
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
