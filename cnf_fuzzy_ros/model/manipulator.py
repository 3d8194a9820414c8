"""
Rigid-body model of the paper's 2-DOF arm, Eq. (1) and Section 3.1.

    M(q) qddot + C(q, qdot) qdot + G(q) = tau + F(q, qdot, t)

The controllers depend only on :class:`ManipulatorModel`, so another 2-DOF arm's
nominal model can be plugged in.  The uncertainty F lives in :mod:`uncertainty`.
"""

import math

from cnf_fuzzy_ros.params import settings
import numpy as np


class ManipulatorModel:
    """
    Interface of a 2-DOF nominal model (what the controllers call).

    Subclasses implement :meth:`terms`, the fast scalar path used every control tick;
    the array methods are derived from it.
    """

    n_joints = 2

    def terms(self, q1, q2, qd1, qd2):
        """Return ``(m11, m12, m22, h1, h2)``: M(q) entries and h = C(q, qdot) qdot + G(q)."""
        raise NotImplementedError

    def inertia(self, q):
        """M(q) as a 2x2 array."""
        m11, m12, m22, _, _ = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([[m11, m12], [m12, m22]])

    def coriolis(self, q, qdot):
        """C(q, qdot) as a 2x2 array."""
        raise NotImplementedError

    def gravity(self, q):
        """G(q) as a length-2 array."""
        _, _, _, h1, h2 = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([h1, h2])

    def inertia_derivative(self, q, qdot):
        """dM/dt along qdot as a 2x2 array (for the skew-symmetry property)."""
        raise NotImplementedError


class TwoLinkArm(ManipulatorModel):
    """
    The arm of Section 3.1, with the printed numbers as defaults.

    M = [[a1 + 2 a3 cos q2, a2 + a3 cos q2], [a2 + a3 cos q2, a2]]
    C = [[-a3 sin q2 qd2, -a3 sin q2 (qd1 + qd2)], [a3 sin q2 qd1, 0]]   (errata E1)
    G = [g1 cos(q2) + g2 cos(q1 + q2), g2 cos(q1 + q2)]                 (errata E9)

    ``coriolis_c21='printed'`` uses the printed C21 = a3 sin(q2) qd2, for which
    Mdot - 2C is not skew-symmetric.  ``gravity_first_angle='q1'`` gives the textbook
    g1 cos(q1).  Settings (:data:`SETTINGS`) left out take their schema defaults.
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = {'a1': 'model.inertia_a1', 'a2': 'model.inertia_a2', 'a3': 'model.inertia_a3',
                'g1': 'model.gravity_g1', 'g2': 'model.gravity_g2',
                'gravity_first_angle': 'model.gravity_first_angle',
                'coriolis_c21': 'model.coriolis_c21'}

    def __init__(self, **given):
        value = settings.resolve(self.SETTINGS, given, 'TwoLinkArm')
        gravity_first_angle, coriolis_c21 = value['gravity_first_angle'], value['coriolis_c21']
        self.a1, self.a2, self.a3, self.g1, self.g2 = (
            float(value[key]) for key in ('a1', 'a2', 'a3', 'g1', 'g2'))
        self.g1_on_q1 = gravity_first_angle == 'q1'
        self.c21_printed = coriolis_c21 == 'printed'

    @classmethod
    def from_config(cls, cfg):
        return cls(**settings.from_config(cls.SETTINGS, cfg))

    def terms(self, q1, q2, qd1, qd2):
        c2 = math.cos(q2)
        s = self.a3 * math.sin(q2)
        c12 = self.g2 * math.cos(q1 + q2)
        a3c2 = self.a3 * c2
        m12 = self.a2 + a3c2
        g1 = self.g1 * (math.cos(q1) if self.g1_on_q1 else c2) + c12
        c21_rate = qd2 if self.c21_printed else qd1
        h1 = -s * qd2 * qd1 - s * (qd1 + qd2) * qd2 + g1
        h2 = s * c21_rate * qd1 + c12
        return self.a1 + 2.0 * a3c2, m12, self.a2, h1, h2

    def coriolis(self, q, qdot):
        s = self.a3 * math.sin(q[1])
        c21_rate = qdot[1] if self.c21_printed else qdot[0]
        return np.array([[-s * qdot[1], -s * (qdot[0] + qdot[1])], [s * c21_rate, 0.0]])

    def inertia_derivative(self, q, qdot):
        ds = -self.a3 * math.sin(q[1]) * qdot[1]
        return np.array([[2.0 * ds, ds], [ds, 0.0]])


def forward_dynamics(model, q, qdot, tau_total):
    """
    Solve Eq. (1) for qddot: M(q) qddot = tau_total - C(q, qdot) qdot - G(q).

    ``tau_total`` is tau + F.  Uses the closed-form 2x2 inverse.
    """
    m11, m12, m22, h1, h2 = model.terms(q[0], q[1], qdot[0], qdot[1])
    r1 = tau_total[0] - h1
    r2 = tau_total[1] - h2
    det = m11 * m22 - m12 * m12
    return np.array([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det])
