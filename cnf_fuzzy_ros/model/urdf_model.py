"""
An arm's rigid-body model from its URDF, through Pinocchio (ROS-free).

    M(q) qddot + C(q, qdot) qdot + G(q) = tau          (Eq. (1) without F)

M from crba, mirrored from its upper triangle (the only part Pinocchio's C++ crba
fills; pin 4.1's Python binding already returns it full, so M = M^T either way), C from
computeCoriolisMatrix (the Christoffel factorisation, so Mdot - 2C is skew-symmetric,
as errata E1 asks of the paper's C), G from computeGeneralizedGravity, qddot from aba.
Pinocchio is imported inside the constructor, so the closed-form paper arm
(:class:`cnf_fuzzy_ros.model.manipulator.TwoLinkArm`) never needs it.

Joint angles are one number per actuated joint, in the URDF's kinematic-tree order
(depth first from the root; base to tip for a serial chain).  A continuous joint,
stored by Pinocchio as (cos q, sin q), still takes its angle q here.
"""

import math
import os
import xml.etree.ElementTree as ElementTree

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np

__all__ = ['JointGravityArm', 'UrdfArm']

#: [rad] a position limit at least this large is Pinocchio's "none" (+-DBL_MAX).
_NO_LIMIT = 1e300
#: URDF joint types that are actuated, one degree of freedom each.
_ONE_DOF_TYPES = ('revolute', 'continuous', 'prismatic')


class UrdfArm:
    """
    M, C, G and forward dynamics of the arm a URDF describes.

    Give exactly one of ``urdf_path`` (parameter ``model.urdf``) or ``urdf_text``
    (``robot_description``).  ``joints`` (parameter ``joints``) keeps a subset of the
    actuated joints; the others are locked at ``locked_positions`` (name -> angle,
    default 0).  ``torque_limit`` (``control.torque_limit``, one value per kept joint,
    in :attr:`joints` order) replaces the URDF's ``<limit effort>``, and may not exceed it
    where the URDF gives one (> 0) unless ``allow_torque_limit_above_urdf`` (a simulation
    or bench only); without it every kept joint needs an effort > 0 in the URDF.  Bad
    input raises :class:`ConfigError`.
    """

    def __init__(self, urdf_path=None, urdf_text=None, joints=None, torque_limit=None,
                 locked_positions=None, allow_torque_limit_above_urdf=False):
        if (urdf_path is None) == (urdf_text is None):
            raise ConfigError(["parameters 'model.urdf' / 'robot_description': give exactly "
                               'one (a URDF file or URDF text)'])
        import pinocchio

        self.pinocchio = pinocchio
        if urdf_path is not None:
            self.source = f"'model.urdf' ({urdf_path})"
            full = _build_from_file(pinocchio, urdf_path, self.source)
        else:
            self.source = "'robot_description'"
            full = _build_from_text(pinocchio, urdf_text, self.source)
        _check_joint_types(full, self.source)
        if full.nv == 0:
            raise ConfigError([f'{self.source}: the URDF has no actuated joint '
                               f'(rule: at least one of {", ".join(_ONE_DOF_TYPES)})'])
        self.model = _reduce(pinocchio, full, joints, locked_positions or {}, self.source)
        self.data = self.model.createData()
        #: Actuated joint names, in model (URDF kinematic-tree) order.
        self.joints = tuple(self.model.names[1:])
        self.n_joints = len(self.joints)
        self._q_slices = [(joint.idx_q, joint.nq) for joint in self.model.joints[1:]]
        # only revolute and prismatic joints: Pinocchio's q is the joint angles themselves
        self._angles_are_configuration = self.model.nq == self.n_joints
        self._lower_triangle = np.tril_indices(self.n_joints, -1)
        self._mirrored = self._lower_triangle[::-1]
        #: The URDF's own <limit effort> per joint (0: none given), before any override.
        self.urdf_effort_limits = np.array(self.model.effortLimit, dtype=float)
        self.effort_limits = _effort_limits(self.model, self.joints, torque_limit, self.source,
                                            allow_torque_limit_above_urdf)

    def configuration(self, q):
        """Pinocchio's configuration vector for joint angles ``q`` (cos/sin for continuous)."""
        if self._angles_are_configuration:
            return np.asarray(q, dtype=float)
        return _angles_to_configuration(self._q_slices, self.model.nq, q)

    def inertia(self, q):
        """M(q), n x n: crba's upper triangle, mirrored so that M = M^T exactly."""
        m = self.pinocchio.crba(self.model, self.data, self.configuration(q)).copy()
        m[self._lower_triangle] = m[self._mirrored]
        return m

    def coriolis(self, q, qdot):
        """C(q, qdot), n x n, with Mdot - 2C skew-symmetric (computeCoriolisMatrix)."""
        return self.pinocchio.computeCoriolisMatrix(
            self.model, self.data, self.configuration(q), np.asarray(qdot, dtype=float)).copy()

    def gravity(self, q):
        """G(q), length n (computeGeneralizedGravity; Pinocchio's g = (0, 0, -9.81))."""
        return self.pinocchio.computeGeneralizedGravity(
            self.model, self.data, self.configuration(q)).copy()

    def bias(self, q, qdot):
        """Return h = C(q, qdot) qdot + G(q), length n (nonLinearEffects, one RNEA pass)."""
        return self.pinocchio.nonLinearEffects(
            self.model, self.data, self.configuration(q), np.asarray(qdot, dtype=float)).copy()

    def forward_dynamics(self, q, qdot, tau):
        """Solve Eq. (1) for qddot = M^-1 (tau - C qdot - G) with the ABA."""
        return self.pinocchio.aba(self.model, self.data, self.configuration(q),
                                  np.asarray(qdot, dtype=float),
                                  np.asarray(tau, dtype=float)).copy()

    def forward_dynamics_of_arrays(self, copy=True):
        """
        Return f(q, qdot, tau) -> qddot for float arrays: :meth:`forward_dynamics` as RK4 calls it.

        The same ABA with the lookups bound once, for the plant's inner loop.  With
        ``copy`` False the result is Pinocchio's own buffer, which the next call
        overwrites (for a caller that copies it at once).
        """
        aba, model, data = self.pinocchio.aba, self.model, self.data
        if not self._angles_are_configuration:
            return self.forward_dynamics
        if not copy:
            return lambda q, qdot, tau: aba(model, data, q, qdot, tau)
        return lambda q, qdot, tau: aba(model, data, q, qdot, tau).copy()

    def pinocchio_arguments(self):
        """
        Return (pinocchio, model, data) for a caller that passes joint angles as Pinocchio's q.

        For the offline loop that calls crba, nonLinearEffects and aba itself
        (sim/simulation.py); None when q needs :meth:`configuration` (a continuous
        joint's cos and sin).
        """
        if not self._angles_are_configuration:
            return None
        return self.pinocchio, self.model, self.data

    @property
    def position_limits(self):
        """(lower, upper) per joint [rad] from the URDF's <limit>; +-inf where there is none."""
        lower, upper = np.full(self.n_joints, -math.inf), np.full(self.n_joints, math.inf)
        for i, (start, size) in enumerate(self._q_slices):
            if size == 1:     # a continuous joint (cos, sin) has no position limit
                lo = float(self.model.lowerPositionLimit[start])
                hi = float(self.model.upperPositionLimit[start])
                # Pinocchio stores a missing limit as +-DBL_MAX
                lower[i] = lo if abs(lo) < _NO_LIMIT else -math.inf
                upper[i] = hi if abs(hi) < _NO_LIMIT else math.inf
        return lower, upper

    # Names from the issue, same functions.
    mass_matrix = inertia
    coriolis_matrix = coriolis


def _build_from_file(pinocchio, path, source):
    if not os.path.isfile(path):
        raise ConfigError([f'{source}: no such file (rule: the path of a readable URDF file)'])
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError([f'{source}: cannot be read ({error})']) from None
    return _build_from_text(pinocchio, text, source)


def _build_from_text(pinocchio, text, source):
    # ElementTree first: its message has the line and column, Pinocchio's has neither.
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ConfigError([f'{source}: not well-formed XML ({error})']) from None
    if root.tag != 'robot':
        raise ConfigError([f'{source}: the root element is <{root.tag}>, a URDF has <robot>'])
    try:
        return pinocchio.buildModelFromXML(text)
    except (ValueError, RuntimeError) as error:
        reason = str(error).rstrip('.')
        raise ConfigError([f'{source}: not a valid URDF model ({reason}; the URDF parser '
                           'printed why above)']) from None


def _check_joint_types(model, source):
    for name, joint in zip(model.names[1:], model.joints[1:]):
        if joint.nv != 1:
            raise ConfigError([f'{source}: joint {name!r} is a {joint.shortname()} with '
                               f'{joint.nv} degrees of freedom (rule: actuated joints are '
                               f'{", ".join(_ONE_DOF_TYPES)})'])


def _reduce(pinocchio, model, joints, locked_positions, source):
    """Lock every actuated joint not in ``joints`` (buildReducedModel, reference config)."""
    names = list(model.names[1:])
    if joints is None:
        kept = names
    else:
        kept = [str(name) for name in joints]
        unknown = [name for name in kept if name not in names]
        if unknown:
            raise ConfigError([f"parameter 'joints': {', '.join(map(repr, unknown))} "
                               f'not actuated in {source} (rule: names among {names})'])
        repeated = sorted({name for name in kept if kept.count(name) > 1})
        if repeated:
            raise ConfigError([f"parameter 'joints': {', '.join(map(repr, repeated))} "
                               'named more than once (rule: distinct joint names)'])
        if not kept:
            raise ConfigError(["parameter 'joints': empty (rule: at least one joint)"])
    unknown = [name for name in locked_positions if name not in names or name in kept]
    if unknown:
        raise ConfigError([f"locked positions: {', '.join(map(repr, unknown))} not a locked "
                           f'joint of {source} (rule: actuated joints left out of joints)'])
    if len(kept) == len(names):
        return model
    angles = [float(locked_positions.get(name, 0.0)) for name in names]
    slices = [(joint.idx_q, joint.nq) for joint in model.joints[1:]]
    reference = _angles_to_configuration(slices, model.nq, angles)
    locked_ids = [model.getJointId(name) for name in names if name not in kept]
    return pinocchio.buildReducedModel(model, locked_ids, reference)


def _angles_to_configuration(q_slices, nq, q):
    """One angle per joint -> Pinocchio's q: the angle, or (cos, sin) for a continuous joint."""
    if len(q) != len(q_slices):
        raise ValueError(f'expected {len(q_slices)} joint angles, got {len(q)}')
    config = np.empty(nq)
    for (start, size), angle in zip(q_slices, q):
        if size == 1:
            config[start] = angle
        else:
            config[start] = math.cos(angle)
            config[start + 1] = math.sin(angle)
    return config


def _effort_limits(model, joints, torque_limit, source, allow_above_urdf=False):
    """
    Return the configured limits if given, else the URDF's <limit effort>; each > 0, finite.

    A configured limit above the URDF's effort (where that is > 0) is refused, naming the
    joint and both numbers, unless ``allow_above_urdf``.
    """
    if torque_limit is not None:
        limits = [float(value) for value in np.atleast_1d(torque_limit)]
        if len(limits) == 1:
            limits = limits * len(joints)     # one value for every joint
        if len(limits) != len(joints):
            raise ConfigError([f"parameter 'control.torque_limit': {len(limits)} values for "
                               f'{len(joints)} joints {list(joints)} (rule: one per joint)'])
        bad = [name for name, value in zip(joints, limits) if not 0.0 < value < math.inf]
        if bad:
            raise ConfigError([f"parameter 'control.torque_limit': not finite and > 0 for "
                               f"{', '.join(map(repr, bad))}"])
        if not allow_above_urdf:
            above = above_urdf_effort(joints, limits, model.effortLimit, source)
            if above:
                raise ConfigError(above)
        return np.array(limits)
    limits = np.array(model.effortLimit, dtype=float)
    bad = [name for name, value in zip(joints, limits) if not 0.0 < value < math.inf]
    if bad:
        raise ConfigError([f"{source}: joint {', '.join(map(repr, bad))} has no <limit effort> "
                           "> 0 and parameter 'control.torque_limit' is not given (rule: each "
                           'joint needs a torque limit > 0 from one of them)'])
    return limits


def above_urdf_effort(joints, limits, urdf_efforts, source):
    """
    Return one problem per joint whose configured torque limit exceeds the URDF's effort.

    A joint whose URDF gives no effort (0 or not finite) has nothing to exceed.  Each
    problem names the parameter, the joint, both numbers and the rule.
    """
    return [f"parameter 'control.torque_limit': joint {name!r} limit {limit:g} N*m is above "
            f"the URDF's <limit effort> {effort:g} N*m ({source}) (rule: control.torque_limit "
            "<= the URDF's effort limit, per joint; lower it, or leave it unset for the "
            "URDF's limit; 'control.allow_torque_limit_above_urdf': true allows it, for a "
            'simulation or bench only)'
            for name, limit, effort in zip(joints, limits, (float(e) for e in urdf_efforts))
            if 0.0 < effort < math.inf and limit > effort]


class JointGravityArm:
    """
    A URDF plant with G_i = s_m,i G_nominal,i(q): per-joint mass scales (module docstring).

    ``scaled`` is the UrdfArm copy with the scaled bodies and no gravity; ``nominal`` the
    unperturbed arm, whose computeGeneralizedGravity gives G_nominal.  The forward dynamics
    is the ABA of ``scaled`` on tau - s_m G_nominal(q).  Every other attribute is the
    scaled arm's; there are no Pinocchio handles for a compiled loop (it would miss G).
    """

    def __init__(self, scaled, nominal, mass_scale):
        self._scaled, self._nominal = scaled, nominal
        self._mass_scale = np.asarray(mass_scale, dtype=float)

    def gravity(self, q):
        """Return G(q) = s_m * G_nominal(q) (elementwise, one factor per joint)."""
        return self._mass_scale * self._nominal.gravity(q)

    def bias(self, q, qdot):
        """Return h = C(q, qdot) qdot + G(q) of the scaled arm."""
        return self._scaled.bias(q, qdot) + self.gravity(q)

    def forward_dynamics(self, q, qdot, tau):
        """Solve M qddot = tau - C qdot - G with the ABA of the gravity-free scaled arm."""
        return self._scaled.forward_dynamics(q, qdot, np.asarray(tau, float) - self.gravity(q))

    def forward_dynamics_of_arrays(self, copy=True):
        """Return :meth:`forward_dynamics` (a fresh array every call)."""
        return self.forward_dynamics

    def pinocchio_arguments(self):
        """Return None: a loop calling Pinocchio itself would miss the joint gravity."""
        return None

    def __getattr__(self, name):
        return getattr(self._scaled, name)
