"""
The forces the MuJoCo plant applies, and the lumped uncertainty it reports.

The paper's F (model/uncertainty.py) is a generalized force.  Its viscous term
sign b qdot is MuJoCo joint damping (c = -sign b, negative for errata E2's printed
sign), which MuJoCo evaluates at every RK4 stage as the rk4 plant evaluates F; the rest
(the Coulomb term and d(t), or any other Uncertainty whole) is ``qfrc_applied``,
evaluated at the state and time of each substep's start and held over the substep, as
the torque is held.

:func:`split_viscous` takes F's viscous term out as joint damping, :func:`force_of` is
the rest as ``force(t, q, qdot)`` (with :func:`paper_reading_correction` for a printed
reading of the paper arm, errata E1, E9), :func:`inverse_dynamics_of` the nominal
model's M qddot + C qdot + G of F_lumped, and :class:`RecordedUncertainty` a recorded
run's F_lumped row by row (sim.mujoco_plant.MujocoPlant.series_uncertainty).
"""

import math

from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np


def split_viscous(uncertainty, n):
    """
    Return (damping, the rest of F): a FrictionDisturbance's -sign b as joint damping.

    F_i = sign (b_i qdot_i + f_i sgn(.)) + a_i sin(w t) (model/uncertainty.py): MuJoCo's
    damping torque -c qdot with c = -sign b is its viscous term (c < 0 for the printed
    sign, errata E2).  Any other uncertainty stays whole: (zeros, uncertainty).
    """
    if type(uncertainty) is not FrictionDisturbance or uncertainty.n_joints != n:
        return np.zeros(n), uncertainty
    rest = FrictionDisturbance(
        n, viscous=0.0, coulomb=uncertainty.coulomb,
        disturbance_amplitude=uncertainty.amplitude, disturbance_frequency=uncertainty.w,
        friction_sign='opposing' if uncertainty.sign < 0.0 else 'printed',
        coulomb_velocity='joint1' if uncertainty.coulomb_of_joint1 else 'own')
    return -uncertainty.sign * uncertainty.viscous, rest


def _is_zero(uncertainty):
    """Return True for a FrictionDisturbance that is zero everywhere."""
    return type(uncertainty) is FrictionDisturbance and not (
        np.any(uncertainty.viscous) or np.any(uncertainty.coulomb)
        or np.any(uncertainty.amplitude))


def force_of(uncertainty, correction, n, out=None):
    """
    Return force(t, q, qdot) -> F (+ the reading correction), or None when it is zero.

    ``out``: an array the n-joint FrictionDisturbance writes F into (qfrc_applied itself).
    """
    if uncertainty is not None and getattr(uncertainty, 'n_joints', n) != n:
        raise ConfigError([f'MuJoCo plant: the uncertainty has {uncertainty.n_joints} joints '
                           f'and the arm {n} (rule: the same)'])
    f = None if uncertainty is None or _is_zero(uncertainty) else uncertainty
    if f is None and correction is None:
        return None
    if n != 2 and type(f) is FrictionDisturbance and not f.coulomb_of_joint1:
        paper = friction_in_place(f, n, np.empty(n) if out is None else out)
    elif n == 2 and f is not None and hasattr(f, 'torque'):
        torque = f.torque

        def two_joint_f(t, q, w):
            q1, q2 = q.tolist()
            w1, w2 = w.tolist()
            return torque(t, q1, q2, w1, w2)
        paper = two_joint_f
    else:
        paper = None if f is None else f.joint_torque
    if correction is None:
        return paper
    if paper is None:
        return lambda t, q, w: correction(q, w)

    def corrected(t, q, w):
        f1, f2 = paper(t, q, w)
        c1, c2 = correction(q, w)
        return f1 + c1, f2 + c2
    return corrected


def friction_in_place(friction, n, out):
    """
    Return FrictionDisturbance.joint_torque (own-joint sgn) writing into ``out``.

    The same F = sign (b qdot + f sgn(qdot)) + a sin(w t) (model/uncertainty.py; b is 0
    in the plant, whose viscous term is MuJoCo's damping, split_viscous): one call of the
    compiled :func:`friction_disturbance`, as MujocoPlant.step runs once per substep.
    """
    viscous, coulomb = friction.signed_viscous.copy(), friction.signed_coulomb.copy()
    amplitude, frequency, sin = friction.amplitude.copy(), friction.w, math.sin
    kernel = compiled_friction_disturbance()

    def joint_torque(t, q, qdot):
        kernel(out, qdot, viscous, coulomb, amplitude, sin(frequency * t))
        return out
    return joint_torque


_COMPILED = {}


def compiled_friction_disturbance():
    """Return :func:`friction_disturbance` compiled with Numba (imported on first use)."""
    if not _COMPILED:
        from numba import njit         # not at import: numba loads scipy, the CLIs start light
        _COMPILED['kernel'] = njit(cache=True, error_model='numpy')(friction_disturbance)
    return _COMPILED['kernel']


def friction_disturbance(out, qdot, viscous, coulomb, amplitude, disturbance):
    """
    Write Section 3.1's F_i = b_i qdot_i + f_i sgn(qdot_i) + a_i d (errata E2, E3) into ``out``.

    ``viscous`` and ``coulomb`` carry errata E2's sign (sign * b, sign * f), ``disturbance``
    is sin(w t); sgn 0 is 0 and sgn NaN is NaN, as numpy's sign.
    """
    for i in range(out.shape[0]):
        v = qdot[i]
        s = 1.0 if v > 0.0 else -1.0 if v < 0.0 else 0.0 if v == 0.0 else v
        out[i] = viscous[i] * v + coulomb[i] * s + amplitude[i] * disturbance


def inverse_dynamics_of(model):
    """Return id(q, qdot, qddot) -> M(q) qddot + C(q, qdot) qdot + G(q) of the nominal model."""
    if hasattr(model, 'terms') and model.n_joints == 2:
        terms = model.terms

        def two_joint(q, w, a):
            m11, m12, m22, h1, h2 = terms(q[0], q[1], w[0], w[1])
            return m11 * a[0] + m12 * a[1] + h1, m12 * a[0] + m22 * a[1] + h2
        return two_joint
    arguments = model.pinocchio_arguments() if hasattr(model, 'pinocchio_arguments') else None
    if arguments is not None:
        pinocchio, pin_model, pin_data = arguments

        def rnea(q, w, a):
            return pinocchio.rnea(pin_model, pin_data, np.asarray(q, dtype=float),
                                  np.asarray(w, dtype=float), np.asarray(a, dtype=float))
        return rnea
    if hasattr(model, 'bias'):
        return lambda q, w, a: model.inertia(q) @ np.asarray(a, dtype=float) + model.bias(q, w)
    return lambda q, w, a: (model.inertia(q) @ np.asarray(a, dtype=float)
                            + model.coriolis(q, w) @ np.asarray(w, dtype=float)
                            + model.gravity(q))


def paper_reading_correction(cfg, model_error):
    """Return (q, qdot) -> h_urdf - h_reading for a printed reading (E1, E9), else None."""
    if cfg['model.gravity_first_angle'] == 'q1' and cfg['model.coriolis_c21'] == 'corrected':
        return None
    values = {key: cfg[name] for key, name in TwoLinkArm.SETTINGS.items()}
    reading = TwoLinkArm(**values)
    urdf = TwoLinkArm(**dict(values, gravity_first_angle='q1', coriolis_c21='corrected'))
    if model_error is not None:
        reading, urdf = model_error.plant_model(reading), model_error.plant_model(urdf)
    urdf_terms, reading_terms = urdf.terms, reading.terms

    def correction(q, w):
        q1, q2 = q.tolist()
        w1, w2 = w.tolist()
        *_, u1, u2 = urdf_terms(q1, q2, w1, w2)
        *_, r1, r2 = reading_terms(q1, q2, w1, w2)
        return u1 - r1, u2 - r2
    return correction


class RecordedUncertainty:
    """The lumped uncertainty of a recorded run, row by row (MujocoPlant.series_uncertainty)."""

    def __init__(self, plant):
        self.plant = plant

    def torque_series(self, t, q, qdot):
        """F_lumped of the first len(t) steps at the logged states; returns (N, n)."""
        rows, n = len(t), self.plant.n_joints
        steps = self.plant.steps
        if len(steps) < rows:
            raise ValueError(f'MujocoPlant: {rows} logged rows but {len(steps)} recorded '
                             'steps (rule: record=True from the first step)')
        out = np.empty((rows, n))
        lumped = self.plant.lumped_uncertainty
        for k in range(rows):
            acceleration, applied = steps[k]
            out[k] = lumped(q[k], qdot[k], acceleration, applied)
        return out
