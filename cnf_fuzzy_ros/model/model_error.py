"""
Model error of one simulated run: how the plant differs from the controller's model.

The controller always keeps the nominal model of the configuration; a
:class:`ModelError` perturbs only what the simulated plant is (its M, C, G and F and its
initial state) and what the controller measures (white noise on q and qdot).  The same
meaning on both arms (docs/campaigns.md):

* ``inertia_scale`` s_I multiplies M(q) and C(q, qdot): on the paper arm a1, a2, a3
  (Section 3.1: M and C are linear in them); on a URDF arm every body's Pinocchio
  ``Inertia`` (mass and rotational inertia about the centre of mass, the centre itself
  unchanged), which multiplies the whole spatial inertia and so M, C and G by s_I;
* ``mass_scale`` s_m multiplies the gravity torque G(q): on the paper arm g1, g2; on a
  URDF arm the gravity vector is multiplied by s_m / s_I, so that G = s_m G_nominal
  while M and C stay s_I times the nominal ones (s_I = s_m: every mass and inertia
  scaled by s, M, C and G all s times the nominal);
* ``viscous_scale``, ``coulomb_scale``, ``disturbance_amplitude_scale``,
  ``disturbance_frequency_scale`` multiply the coefficients b_i, f_i, a_i and w of the
  uncertainty F of Section 3.1 (errata E2, E3); the sign and sgn() readings stay;
* ``initial_position_offset`` / ``initial_velocity_offset`` (n values) are added to the
  plant's initial q(0), qdot(0);
* **per joint**: the inertia, mass, viscous, Coulomb and disturbance-amplitude scales
  take one number (every joint) or n numbers, one per joint (:data:`PER_JOINT_SCALES`).
  On the paper arm (its a1, a2, a3 do not say how a1 splits between the links, so a
  per-link scale cannot be mapped onto them) joint i's inertia scale s_i multiplies its
  own inertia, a1 (M11 at cos q2 = 0) by s_1 and a2 (M22) by s_2, and the coupling a3 by
  sqrt(s_1 s_2): M'(q) = [[s1 a1 + 2 r a3 c2, s2 a2 + r a3 c2], [., s2 a2]], r = sqrt(s1 s2),
  whose determinant s2 (s1 (a1 a2 - a3^2 c2^2) - s2 a2^2) is > 0 for every q iff
  s2 a2^2 < s1 (a1 a2 - a3^2) (:func:`paper_arm_positive_definite`; a draw that breaks it
  is refused); the mass scales give g1, g2 each its own factor.  On a URDF arm body j's
  Inertia is multiplied by its joint's s_I,j (M and C), and G_i = s_m,i G_nominal,i(q)
  (model.urdf_model.JointGravityArm); equal values are the scalar case exactly;
* ``measurement_delay`` d [ticks]: the controller at tick k reads the measurement of tick
  max(0, k - d) (its noise row included): before the d-th tick it reads the first one;
* ``armature_scale``, ``damping_scale``, ``frictionloss_scale`` multiply the MuJoCo
  model's joint armature, damping and friction loss (plant.engine: mujoco only; 1 or n
  values);
* ``position_noise`` / ``velocity_noise`` [rad], [rad/s] are the standard deviations of
  white Gaussian noise added to the q and qdot the controller reads (not to the plant,
  not to the logged series, so the metrics judge the true tracking error).  The noise
  of a run of N ticks is drawn up front as one array: ``numpy.random.default_rng(seed)
  .standard_normal((N, 2 n))``, columns (q_1..q_n, qdot_1..qdot_n), times the standard
  deviations (:meth:`ModelError.measurement_noise`); tick k reads row k.
"""

import collections
import copy
from dataclasses import asdict, dataclass, fields
import math

from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.model.urdf_model import JointGravityArm
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np

__all__ = ['ModelError', 'NoisyMeasurement', 'paper_arm_positive_definite']

#: Fields that multiply a model quantity: finite and > 0 (friction scales may be 0).
POSITIVE_SCALES = ('inertia_scale', 'mass_scale', 'disturbance_frequency_scale')
NON_NEGATIVE_SCALES = ('viscous_scale', 'coulomb_scale', 'disturbance_amplitude_scale',
                       'armature_scale', 'damping_scale', 'frictionloss_scale')
#: Scales that take one value or one per joint.
PER_JOINT_SCALES = ('inertia_scale', 'mass_scale', 'viscous_scale', 'coulomb_scale',
                    'disturbance_amplitude_scale', 'armature_scale', 'damping_scale',
                    'frictionloss_scale')
#: The MuJoCo plant's joint scales (sim/mujoco_model.py).
MUJOCO_SCALES = ('armature_scale', 'damping_scale', 'frictionloss_scale')
OFFSETS = ('initial_position_offset', 'initial_velocity_offset')
NOISES = ('position_noise', 'velocity_noise')
FRICTION_SCALES = ('viscous_scale', 'coulomb_scale', 'disturbance_amplitude_scale',
                   'disturbance_frequency_scale')


#: Fields added after records were committed (issue 23), and their 'no error' values.
LATER_FIELDS = ('measurement_delay',) + MUJOCO_SCALES
DEFAULTS = {'measurement_delay': 0, **dict.fromkeys(MUJOCO_SCALES, 1.0)}


@dataclass(frozen=True)
class ModelError:
    """
    One run's plant perturbation; every field defaults to 'no error' (module docstring).

    Bad values raise :class:`ConfigError`, one line per field naming the rule.
    """

    inertia_scale: float = 1.0
    mass_scale: float = 1.0
    viscous_scale: float = 1.0
    coulomb_scale: float = 1.0
    disturbance_amplitude_scale: float = 1.0
    disturbance_frequency_scale: float = 1.0
    initial_position_offset: tuple = None
    initial_velocity_offset: tuple = None
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    measurement_delay: int = 0
    armature_scale: float = 1.0
    damping_scale: float = 1.0
    frictionloss_scale: float = 1.0
    seed: int = 0

    def __post_init__(self):
        problems = []

        def number(name, value):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                return None
            return float(value)

        def scale(name):
            value = getattr(self, name)
            if name in PER_JOINT_SCALES and isinstance(value, (list, tuple, np.ndarray)):
                values = [number(name, v) for v in np.ravel(value)]
                if np.ndim(value) != 1 or not values or None in values:
                    problems.append(f'model error {name!r} = {value!r}: must be a number or '
                                    'a list of numbers, one per joint')
                    return ()
                object.__setattr__(self, name, tuple(values))
                return values
            converted = number(name, value)
            if converted is None:
                problems.append(f'model error {name!r} = {value!r}: must be a number'
                                + (' or one per joint' if name in PER_JOINT_SCALES else ''))
                return ()
            object.__setattr__(self, name, converted)
            return [converted]
        for name in POSITIVE_SCALES:
            if not all(0.0 < v < math.inf for v in scale(name)):
                problems.append(f'model error {name!r} = {getattr(self, name)!r}: must be '
                                'finite and > 0')
        for name in NON_NEGATIVE_SCALES + NOISES:
            if not all(0.0 <= v < math.inf for v in scale(name)):
                problems.append(f'model error {name!r} = {getattr(self, name)!r}: must be '
                                'finite and >= 0')
        delay = self.measurement_delay
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
            problems.append(f"model error 'measurement_delay' = {delay!r}: must be an integer "
                            '>= 0 [ticks]')
        else:
            object.__setattr__(self, 'measurement_delay', int(delay))
        for name in OFFSETS:
            value = getattr(self, name)
            if value is None:
                continue
            try:
                offset = tuple(float(v) for v in np.ravel(np.asarray(value, dtype=float)))
            except (TypeError, ValueError):
                offset = None
            if offset is None or np.ndim(value) != 1 or not all(map(math.isfinite, offset)):
                problems.append(f'model error {name!r} = {value!r}: must be a list of finite '
                                'numbers, one per joint')
                continue
            object.__setattr__(self, name, offset)
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            problems.append(f"model error 'seed' = {seed!r}: must be an integer >= 0")
        else:
            object.__setattr__(self, 'seed', int(seed))
        if problems:
            raise ConfigError(problems)

    @classmethod
    def from_dict(cls, mapping):
        """Build one from :meth:`as_dict`'s mapping (unknown keys are refused)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ConfigError([f'model error: unknown field(s) {", ".join(map(repr, unknown))} '
                               f'(rule: one of {", ".join(sorted(known))})'])
        return cls(**mapping)

    def as_dict(self):
        """Return the fields as a JSON-ready dict (lists; LATER_FIELDS at 'no error' left out)."""
        values = asdict(self)
        for name in LATER_FIELDS:      # left out at 'no error': older records stay equal
            if values[name] == DEFAULTS[name]:
                del values[name]
        for name in (name for name in OFFSETS + PER_JOINT_SCALES if name in values):
            if isinstance(values[name], tuple):
                values[name] = list(values[name])
        return values

    def is_nominal(self):
        """Return True when the plant and the measurements are exactly the nominal ones."""
        return (all(_uniform(getattr(self, name)) == 1.0
                    for name in POSITIVE_SCALES + FRICTION_SCALES + MUJOCO_SCALES)
                and all(getattr(self, name) == 0.0 for name in NOISES)
                and self.measurement_delay == 0
                and all(getattr(self, name) is None or not any(getattr(self, name))
                        for name in OFFSETS))

    def per_joint(self, name, n_joints):
        """Return field ``name`` as n values (a number broadcasts); ConfigError on a bad count."""
        value = getattr(self, name)
        if not isinstance(value, tuple):
            return (value,) * n_joints
        if len(value) != n_joints:
            raise ConfigError([f'model error {name!r} has {len(value)} values for {n_joints} '
                               'joints (rule: one number, or one per joint)'])
        return value

    def mujoco_scales(self):
        """Return the names of the MuJoCo joint scales that are not 1 (MUJOCO_SCALES)."""
        return [name for name in MUJOCO_SCALES if _uniform(getattr(self, name)) != 1.0]

    def mujoco_arguments(self, n_joints):
        """
        Return MujocoPlant's keywords: one inertia and mass scale, the n joint scales.

        The MuJoCo plant scales every body alike: a per-joint inertia or mass scale whose
        values differ is refused (ConfigError naming the field and the rule).
        """
        problems = [f'model error {name!r} = {getattr(self, name)!r}: plant.engine mujoco '
                    'takes one value for every body (rule: per joint only on the rk4 plant)'
                    for name in ('inertia_scale', 'mass_scale')
                    if _uniform(getattr(self, name)) is None]
        if problems:
            raise ConfigError(problems)
        joint = [self.per_joint(name, n_joints) for name in MUJOCO_SCALES]
        return {'inertia_scale': _uniform(self.inertia_scale),
                'mass_scale': _uniform(self.mass_scale),
                'joint_scales': None if all(v == 1.0 for s in joint for v in s) else joint}

    def plant_model(self, model):
        """
        Return the plant's dynamics model: ``model`` with M, C scaled by s_I, G by s_m.

        TwoLinkArm: a copy with a1, a2, a3 and g1, g2 scaled (per joint: the module
        docstring; refused when M would not be positive definite).  UrdfArm: a copy whose
        Pinocchio model has body j's Inertia times s_I,j and, for one mass scale, the
        gravity vector times s_m / s_I (one s_I), else a :class:`JointGravityArm`.
        ``model`` itself is never changed.
        """
        n = int(getattr(model, 'n_joints', 2))
        s_i, s_m = self.per_joint('inertia_scale', n), self.per_joint('mass_scale', n)
        if all(v == 1.0 for v in s_i + s_m):
            return model
        if isinstance(model, TwoLinkArm):
            scaled = copy.copy(model)
            coupling = s_i[0] if s_i[0] == s_i[1] else math.sqrt(s_i[0] * s_i[1])
            scaled.a1, scaled.a2, scaled.a3 = (s_i[0] * model.a1, s_i[1] * model.a2,
                                               coupling * model.a3)
            scaled.g1, scaled.g2 = s_m[0] * model.g1, s_m[1] * model.g2
            if not paper_arm_positive_definite(scaled):
                raise ConfigError([f'model error inertia_scale = {self.inertia_scale!r}: M(q) '
                                   'would not be positive definite (rule: s2 a2^2 < s1 (a1 a2 '
                                   '- a3^2), docs/campaigns.md)'])
            return scaled
        if hasattr(model, 'pinocchio') and hasattr(model, 'model'):     # model.urdf_model.UrdfArm
            pin = model.pinocchio
            pin_model = pin.Model(model.model)
            for j, joint in enumerate(model.model.joints):
                if j == 0:
                    continue                      # the universe
                factor = s_i[joint.idx_v]
                inertia = model.model.inertias[j]
                pin_model.inertias[j] = pin.Inertia(factor * inertia.mass, inertia.lever,
                                                    factor * inertia.inertia)
            gravity = model.model.gravity
            one_i, one_m = _uniform(s_i), _uniform(s_m)
            scaled = copy.copy(model)
            if one_i is not None and one_m is not None:
                pin_model.gravity = pin.Motion(gravity.linear * (one_m / one_i),
                                               gravity.angular)
                scaled.model, scaled.data = pin_model, pin_model.createData()
                return scaled
            pin_model.gravity = pin.Motion.Zero()
            scaled.model, scaled.data = pin_model, pin_model.createData()
            return JointGravityArm(scaled, model, s_m)
        raise ValueError(f'model error: inertia_scale / mass_scale apply to TwoLinkArm and '
                         f'UrdfArm, not to {type(model).__name__}')

    def plant_uncertainty(self, uncertainty):
        """Return the plant's F: a FrictionDisturbance with b, f, a (per joint) and w scaled."""
        n = int(uncertainty.n_joints)
        scales = [np.array(self.per_joint(name, n)) for name in FRICTION_SCALES[:3]]
        frequency = self.disturbance_frequency_scale
        if all((scale == 1.0).all() for scale in scales) and frequency == 1.0:
            return uncertainty
        if type(uncertainty) is not FrictionDisturbance:
            raise ValueError('model error: the friction and disturbance scales apply to '
                             f'FrictionDisturbance, not to {type(uncertainty).__name__}')
        viscous, coulomb, amplitude = (_plain(scale) for scale in scales)
        return FrictionDisturbance(
            uncertainty.n_joints, viscous=uncertainty.viscous * viscous,
            coulomb=uncertainty.coulomb * coulomb,
            disturbance_amplitude=uncertainty.amplitude * amplitude,
            disturbance_frequency=uncertainty.w * frequency,
            friction_sign='opposing' if uncertainty.sign < 0.0 else 'printed',
            coulomb_velocity='joint1' if uncertainty.coulomb_of_joint1 else 'own')

    def initial_state(self, state, n_joints):
        """Return the plant's initial (q, qdot) tuple ``state`` plus the offsets."""
        state = tuple(state)
        parts = []
        for part, name in ((state[:n_joints], 'initial_position_offset'),
                           (state[n_joints:], 'initial_velocity_offset')):
            offset = getattr(self, name)
            if offset is None:
                parts.append(part)
                continue
            if len(offset) != n_joints:
                raise ConfigError([f'model error {name!r} has {len(offset)} values for '
                                   f'{n_joints} joints (rule: one per joint)'])
            parts.append(tuple(x + d for x, d in zip(part, offset)))
        return parts[0] + parts[1]

    def measurement_noise(self, ticks, n_joints):
        """
        Return the (ticks, 2 n) noise the controller's q, qdot get, or None without noise.

        Drawn as one array, ``default_rng(seed).standard_normal((ticks, 2 n))``, columns
        (q_1..q_n, qdot_1..qdot_n), each column times its standard deviation.
        """
        if self.position_noise == 0.0 and self.velocity_noise == 0.0:
            return None
        from cnf_fuzzy_ros.model.noise_kernels import scaled_normals   # loads Numba, SciPy
        return scaled_normals(np.random.default_rng(self.seed), ticks, np.array(
            [self.position_noise] * n_joints + [self.velocity_noise] * n_joints))


def _uniform(value):
    """Return the one value of a number or of n equal numbers, else None."""
    values = value if isinstance(value, tuple) else (value,)
    return values[0] if all(v == values[0] for v in values) else None


def _plain(scale):
    """Return an array of per-joint scales as one float when all are equal."""
    return float(scale[0]) if (scale == scale[0]).all() else scale


def paper_arm_positive_definite(arm):
    """
    Tell whether the paper arm's M(q) is positive definite for every q.

    M22 = a2 > 0 and det M = a1 a2 - a3^2 cos^2 q2 - a2^2 (any a1, a2, a3 of the
    TwoLinkArm form), least at cos^2 q2 = 1: a1 a2 - a3^2 - a2^2 > 0.
    """
    return arm.a2 > 0.0 and arm.a1 * arm.a2 - arm.a3 ** 2 - arm.a2 ** 2 > 0.0


class NoisyMeasurement:
    """
    A controller that reads the measurement of tick k - d, each q + noise, qdot + noise.

    Tick k's measurement adds row k of ``noise`` (None: no noise) to the true state; the
    wrapped controller is given the measurement of tick max(0, k - ``delay``).  Every
    other attribute is the wrapped controller's (its internals after a step).
    """

    def __init__(self, controller, noise, delay=0):
        self._controller = controller
        self._rows = None if noise is None else np.asarray(noise, dtype=float).tolist()
        self._n = int(controller.n_joints)
        self._delay = int(delay)
        self._history = collections.deque(maxlen=self._delay + 1)
        self._tick = 0

    def step(self, q, qdot, q_ref, qdot_ref, qddot_ref, dt):
        """One control tick of the wrapped controller on the (delayed) noisy measurement."""
        n = self._n
        if self._rows is not None:
            row = self._rows[self._tick]
            q = tuple(x + d for x, d in zip(q, row[:n]))
            qdot = tuple(x + d for x, d in zip(qdot, row[n:]))
        self._history.append((q, qdot))      # ticks max(0, k - d) .. k
        q, qdot = self._history[0]
        self._tick += 1
        return self._controller.step(q, qdot, q_ref, qdot_ref, qddot_ref, dt)

    def __getattr__(self, name):
        return getattr(self._controller, name)
