"""
Uncertainty torque F(q, qdot, t) of Eq. (1): friction plus disturbance, Section 3.1.

Paper reading (errata E2, E3), for each joint i of n:

    F_i = -(b_i qdot_i + f_i sgn(qdot_i)) + a_i sin(w t)

``friction_sign='printed'`` gives the printed F_i = +(b_i qdot_i + f_i sgn(.)) + d_i,
which feeds energy into the arm; ``coulomb_velocity='joint1'`` uses the printed
sgn(qdot_1) in row 2, and for n joints in every row (the printed row 2 generalised).
"""

import math

from cnf_fuzzy_ros.params import settings
import numpy as np

#: Keywords that take one value per joint (a scalar is broadcast to every joint).
PER_JOINT = ('viscous', 'coulomb', 'disturbance_amplitude')


class Uncertainty:
    """
    Interface of an uncertainty term F(q, qdot, t) [N*m] the plant adds to tau.

    A two-joint term implements :meth:`torque`; a term for n joints overrides
    :meth:`joint_torque` (the plant calls it for a model with forward_dynamics).
    """

    def torque(self, t, q1, q2, qd1, qd2):
        """Return (F1, F2) at time ``t`` and state (q, qdot)."""
        raise NotImplementedError

    def joint_torque(self, t, q, qdot):
        """F for sequences ``q``, ``qdot`` of n joints (here n = 2, through :meth:`torque`)."""
        return self.torque(t, q[0], q[1], qdot[0], qdot[1])

    def torque_series(self, t, q, qdot):
        """F for arrays ``t`` (N,), ``q`` and ``qdot`` (N, n); returns (N, n)."""
        qdot = np.asarray(qdot, dtype=float)
        return np.array([self.joint_torque(tk, qk, wk) for tk, qk, wk in zip(t, q, qdot)],
                        dtype=float).reshape(qdot.shape)


class FrictionDisturbance(Uncertainty):
    """
    Viscous + Coulomb friction and a sinusoidal disturbance, per joint, for n joints.

    ``viscous``, ``coulomb`` and ``disturbance_amplitude`` take one value per joint or
    one scalar for all.  ``n_joints`` defaults to the length of the per-joint arrays
    given, else 2 (the paper arm).  A per-joint setting left out takes the paper's
    two-joint value, which only an arm of 2 joints can use.  Other settings
    (:data:`SETTINGS`) left out take their schema defaults.
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = {'viscous': 'uncertainty.viscous', 'coulomb': 'uncertainty.coulomb',
                'disturbance_amplitude': 'uncertainty.disturbance_amplitude',
                'disturbance_frequency': 'uncertainty.disturbance_frequency',
                'friction_sign': 'uncertainty.friction_sign',
                'coulomb_velocity': 'uncertainty.coulomb_velocity'}

    def __init__(self, n_joints=None, **given):
        value = settings.resolve(self.SETTINGS, given, 'FrictionDisturbance')
        friction_sign, coulomb_velocity = value['friction_sign'], value['coulomb_velocity']
        self.n_joints = _joint_count(n_joints, given)
        self.viscous, self.coulomb, self.amplitude = (
            _per_joint(self.SETTINGS[key], key, value[key], self.n_joints, given.get(key))
            for key in PER_JOINT)
        self.w = float(value['disturbance_frequency'])
        if not -math.inf < self.w < math.inf:
            raise ValueError("FrictionDisturbance: 'disturbance_frequency' "
                             f'(uncertainty.disturbance_frequency) is {self.w!r} (rule: finite)')
        self.sign = -1.0 if friction_sign == 'opposing' else 1.0
        self.joint1_sgn = coulomb_velocity == 'joint1'
        #: True for the printed reading (E3): every joint's sgn() takes joint 1's velocity
        self.coulomb_of_joint1 = self.joint1_sgn
        # sign folded in once: F = sign (b qdot + f sgn(qdot)) + d sin(w t)
        self.signed_viscous = self.sign * self.viscous
        self.signed_coulomb = self.sign * self.coulomb
        if self.n_joints == 2:     # the scalar two-joint path (plant fast path, torque())
            self.b1, self.b2 = self.viscous.tolist()
            self.f1, self.f2 = self.coulomb.tolist()
            self.d1, self.d2 = self.amplitude.tolist()

    @classmethod
    def from_config(cls, cfg, n_joints=None):
        return cls(n_joints, **settings.from_config(cls.SETTINGS, cfg))

    def torque(self, t, q1, q2, qd1, qd2):
        """Return ``(F1, F2)`` in N*m at time ``t`` and state (q, qdot); q is unused."""
        if self.n_joints != 2:
            raise ValueError(f'FrictionDisturbance.torque takes 2 joints, this one has '
                             f'{self.n_joints}: use joint_torque(t, q, qdot)')
        sgn1 = int(qd1 > 0.0) - int(qd1 < 0.0)
        v2 = qd1 if self.joint1_sgn else qd2
        sgn2 = int(v2 > 0.0) - int(v2 < 0.0)
        swt = math.sin(self.w * t)
        return (self.sign * (self.b1 * qd1 + self.f1 * sgn1) + self.d1 * swt,
                self.sign * (self.b2 * qd2 + self.f2 * sgn2) + self.d2 * swt)

    def joint_torque(self, t, q, qdot):
        """Section 3.1 F (errata E2, E3) for n joints: an array of n, in N*m; q is unused."""
        qdot = np.asarray(qdot, dtype=float)
        if qdot.shape != (self.n_joints,):
            raise ValueError(f'FrictionDisturbance: qdot has shape {qdot.shape}, '
                             f'expected ({self.n_joints},)')
        if self.joint1_sgn:
            coulomb = self.signed_coulomb * (int(qdot[0] > 0.0) - int(qdot[0] < 0.0))
        else:
            coulomb = self.signed_coulomb * np.sign(qdot)
        return self.signed_viscous * qdot + coulomb + self.amplitude * math.sin(self.w * t)

    def torque_series(self, t, q, qdot):
        """Vectorised F for arrays ``t`` (N,), ``q`` and ``qdot`` (N, n); returns (N, n)."""
        t = np.asarray(t, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if qdot.ndim != 2 or qdot.shape[1] != self.n_joints:
            raise ValueError(f'FrictionDisturbance: qdot has shape {qdot.shape}, '
                             f'expected (N, {self.n_joints})')
        coulomb_rate = qdot[:, :1] if self.joint1_sgn else qdot
        swt = np.sin(self.w * t)[:, None]
        return (self.sign * (self.viscous * qdot + self.coulomb * np.sign(coulomb_rate))
                + self.amplitude * swt)


def _joint_count(n_joints, given):
    """Return n: ``n_joints``, else the length of the per-joint arrays given, else 2."""
    lengths = {key: np.size(given[key]) for key in PER_JOINT
               if given.get(key) is not None and np.ndim(given[key]) > 0}
    if n_joints is not None:
        if isinstance(n_joints, bool) or not isinstance(n_joints, (int, np.integer)) \
                or n_joints < 1:
            raise ValueError(f'FrictionDisturbance: n_joints is {n_joints!r} '
                             '(rule: an integer >= 1)')
        return int(n_joints)
    if len(set(lengths.values())) > 1:
        listed = ', '.join(f'{key!r} has {size}' for key, size in lengths.items())
        raise ValueError(f'FrictionDisturbance: per-joint settings disagree on the number of '
                         f'joints ({listed}; rule: one value per joint, or a scalar)')
    return next(iter(lengths.values()), 2)


def _per_joint(parameter, key, value, n_joints, given):
    """``value`` as an array of n_joints (a scalar broadcast); a wrong length is refused."""
    array = np.array(value, dtype=float).reshape(-1) if np.ndim(value) <= 1 else None
    if array is None or (array.size != n_joints and (given is None or np.ndim(value) > 0)):
        if given is None:
            raise ValueError(f'FrictionDisturbance: {key!r} ({parameter}) not given and its '
                             f"default has the paper arm's {np.size(value)} values, the arm "
                             f'has {n_joints} joints (rule: give one value, or one per joint)')
        raise ValueError(f'FrictionDisturbance: {key!r} ({parameter}) has {np.size(value)} '
                         f'values for {n_joints} joints (rule: one value, or one per joint)')
    if array.size == 1 and np.ndim(value) == 0:
        array = np.full(n_joints, array[0])
    if not np.all(np.isfinite(array)):
        raise ValueError(f'FrictionDisturbance: {key!r} ({parameter}) is not finite '
                         f'({value!r})')
    return array
