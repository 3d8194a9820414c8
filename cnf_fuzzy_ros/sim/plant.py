"""
The simulated arm: Eq. (1) with the uncertainty F, integrated by fixed-step RK4.

    M(q) qddot + C(q, qdot) qdot + G(q) = tau + F(q, qdot, t)

The applied torque is clamped to the actuator limits and held constant over a
control period (zero-order hold); the period may be split into RK4 substeps.
Used by the offline simulator and by the plant node alike, for an arm of n joints.

One step (:meth:`ArmPlant.step`: clamp, zero-order hold, :func:`rk4`, divergence check)
serves every model; only the acceleration qddot(t, q, qdot, tau) differs:

* TwoLinkArm + FrictionDisturbance: :func:`paper_arm_acceleration`, closed form,
  every coefficient bound as a local (the paper arm's fast path);
* another 2-joint ManipulatorModel: its ``terms`` and the closed-form 2x2 inverse;
* any other model with ``forward_dynamics(q, qdot, tau)`` (UrdfArm: Pinocchio's ABA)
  and ``n_joints``: qddot = forward_dynamics(q, qdot, tau + F), F from the
  uncertainty's ``joint_torque(t, q, qdot)``.
"""

import math

from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params import settings
import numpy as np

INF = math.inf


class Diverged(RuntimeError):
    """The plant state left the finite, bounded region; ``time`` says when."""

    def __init__(self, time, reason):
        self.time = time
        self.reason = reason
        super().__init__(f'diverged at t = {time:.4f} s: {reason}')


class ArmPlant:
    """
    State (q_1..q_n, qd_1..qd_n) of the simulated arm and its RK4 integrator.

    Settings (:data:`SETTINGS`) left out take their schema defaults, except for an arm
    of n != 2 joints: ``torque_limit`` then defaults to the model's ``effort_limits``
    (the URDF's <limit effort>) and the initial position and velocity to zeros.  Each
    per-joint setting needs n values.
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = {'torque_limit': 'control.torque_limit',
                'initial_position': 'simulation.initial_position',
                'initial_velocity': 'simulation.initial_velocity',
                'substeps': 'simulation.plant_substeps',
                'divergence_position': 'simulation.divergence_position',
                'divergence_velocity': 'simulation.divergence_velocity'}

    def __init__(self, model, uncertainty, **given):
        value = settings.resolve(self.SETTINGS, given, 'ArmPlant')
        self.model = model
        self.uncertainty = uncertainty
        n = self.n_joints = _model_joints(model)
        defaults = {}
        if given.get('torque_limit') is None and hasattr(model, 'effort_limits'):
            defaults['torque_limit'] = model.effort_limits
        if n != 2:
            defaults['initial_position'] = defaults['initial_velocity'] = [0.0] * n
        for key, default in defaults.items():
            if given.get(key) is None:
                value[key] = default
        self.torque_limit = _per_joint('torque_limit', value['torque_limit'], n)
        if not all(0.0 < limit < INF for limit in self.torque_limit):
            raise ValueError(f"ArmPlant: 'torque_limit' ({self.SETTINGS['torque_limit']}) "
                             f'is {list(self.torque_limit)} (rule: finite and > 0)')
        self.substeps = int(value['substeps'])
        if self.substeps < 1:
            raise ValueError(f"ArmPlant: 'substeps' is {self.substeps} (rule: >= 1)")
        self.divergence_position = float(value['divergence_position'])
        self.divergence_velocity = float(value['divergence_velocity'])
        self.time_ns = 0          # integer clock: stamps and d(t) never drift
        self.state = (_per_joint('initial_position', value['initial_position'], n)
                      + _per_joint('initial_velocity', value['initial_velocity'], n))
        self.applied = (0.0,) * n
        self.last_period, self.last_period_ns = 0.0, 0    # the last step's period, in ns
        self._acceleration = _acceleration_for(model, uncertainty, n)
        self._rk4 = rk4_for(model)
        if hasattr(model, 'forward_dynamics_of_arrays') and \
                type(uncertainty) is FrictionDisturbance and not uncertainty.coulomb_of_joint1:
            self._rk4 = CompiledRk4(model, uncertainty)     # the URDF arm's fast path

    @classmethod
    def from_config(cls, cfg, model, uncertainty):
        return cls(model, uncertainty, **settings.from_config(cls.SETTINGS, cfg))

    @property
    def position(self):
        """Return q, a tuple of n joint angles [rad]."""
        return self.state[:self.n_joints]

    @property
    def velocity(self):
        """Return qdot, a tuple of n joint rates [rad/s]."""
        return self.state[self.n_joints:]

    def clamp(self, tau):
        """Clamp a command to the actuator limits; non-finite entries become 0."""
        if len(tau) != self.n_joints:
            raise ValueError(f'ArmPlant: a torque command of {len(tau)} values for '
                             f'{self.n_joints} joints (rule: one per joint)')
        return tuple([0.0 if not -INF < t < INF       # false for NaN and +-inf
                      else limit if t > limit else -limit if t < -limit else t
                      for t, limit in zip(tau, self.torque_limit)])

    def step(self, tau, period):
        """
        Apply ``tau`` (clamped, zero-order hold) for ``period`` seconds; returns the state.

        Raises :class:`Diverged` if the state becomes non-finite or exceeds the bounds.
        """
        tau = self.applied = self.clamp(tau)
        n = self.n_joints
        state = self.state
        q, w = self._rk4(self._acceleration, self.time_ns / 1e9, period / self.substeps,
                         self.substeps, state[:n], state[n:], tau)
        if period != self.last_period:
            self.last_period, self.last_period_ns = period, int(round(period * 1e9))
        self.time_ns += self.last_period_ns
        self.state = q + w
        self.check_bounds(q, w)
        return self.state

    def check_bounds(self, q, w):
        """Raise :class:`Diverged` (at :attr:`time`) if q or qdot is non-finite or too large."""
        pmax, vmax = self.divergence_position, self.divergence_velocity
        for x in q:
            if not -pmax <= x <= pmax:        # also true for NaN
                raise Diverged(self.time, f'|q| > {pmax:g} rad or not finite')
        for x in w:
            if not -vmax <= x <= vmax:
                raise Diverged(self.time, f'|qdot| > {vmax:g} rad/s or not finite')

    def compiled_workspace(self):
        """
        Return the URDF fast path's :class:`CompiledRk4`, its workspace set for a run.

        The workspace's X row gets the state, LIMIT the torque limits and BOUNDS the
        divergence bounds, for the offline loop that runs the plant's kernels itself
        (sim/simulation.py); None for any other model or uncertainty.
        """
        if not isinstance(self._rk4, CompiledRk4):
            return None
        from cnf_fuzzy_ros.control import joint_space_kernels as kernels
        n, work = self.n_joints, self._rk4.work
        work[kernels.X] = self.state
        work[kernels.LIMIT, :n] = self.torque_limit
        work[kernels.BOUNDS, :2] = self.divergence_position, self.divergence_velocity
        return self._rk4

    @property
    def time(self):
        """Return the simulated time [s] of the current state."""
        return self.time_ns / 1e9

    @time.setter
    def time(self, seconds):
        self.time_ns = int(round(seconds * 1e9))


def rk4(acc, start, h, substeps, q, w, tau):
    """
    Classical RK4 on Eq. (1) as qdot = w, wdot = acc(t, q, w, tau): ``substeps`` of ``h``.

    For any number of joints: ``q``, ``w`` and ``tau`` are sequences of n floats, tau is
    held (zero-order hold); ``acc`` takes and returns float arrays.  The stages run on
    the stacked state x = (q, w), whose derivative is (w, acc).  Returns the new (q, w)
    as tuples.  The readable form; for two joints the plant runs :func:`rk4_two_joints`,
    the same stages in the same order on Python floats (a test checks that they agree
    bit for bit).
    """
    n = len(q)
    x = np.array((*q, *w), dtype=float)
    tau = np.array(tau, dtype=float)
    hh = 0.5 * h
    h6 = h / 6.0
    concatenate = np.concatenate

    def f(t, x):
        rate = x[n:]
        return concatenate((rate, acc(t, x[:n], rate, tau)))
    for i in range(substeps):
        t = start + i * h
        th = t + hh
        k1 = f(t, x)
        k2 = f(th, x + hh * k1)
        k3 = f(th, x + hh * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    x = x.tolist()
    return tuple(x[:n]), tuple(x[n:])


class CompiledRk4:
    """
    :func:`rk4` for a URDF arm with FrictionDisturbance: Pinocchio's ABA, the rest compiled.

    Called with rk4's signature (its ``acc`` argument is unused: the stages are
    ABA(q_s, qdot_s, tau + F(qdot_s, t_s)), as :func:`_forward_dynamics_acceleration`
    builds them).  Between the four ABA calls of a step one Numba kernel of
    control/joint_space_kernels.py (:func:`rk4_stage`) stores the stage's rate and forms the
    next stage's state and torque; a test checks the result against :func:`rk4` to
    round-off.  ``work`` is the kernels' workspace; the offline loop of
    sim/simulation.py runs the same kernels on it (:meth:`ArmPlant.compiled_workspace`).
    """

    def __init__(self, model, uncertainty):
        from cnf_fuzzy_ros.control import joint_space_kernels as kernels
        kernels.warm_up()          # load the compiled code now, not in the first step
        self.aba = model.forward_dynamics_of_arrays(copy=False)   # rk4_stage copies it
        n = self.n_joints = model.n_joints
        work = self.work = np.zeros((kernels.WORKSPACE_ROWS, 2 * n))
        work[kernels.VISCOUS, :n] = uncertainty.sign * uncertainty.viscous
        work[kernels.COULOMB, :n] = uncertainty.sign * uncertainty.coulomb
        work[kernels.AMPLITUDE, :n] = uncertainty.amplitude
        work[kernels.FREQUENCY, 0] = uncertainty.w
        self.position, self.velocity = work[kernels.X, :n], work[kernels.X, n:]
        self.torque = work[kernels.TAU, :n]
        self.stage_q, self.stage_w = work[kernels.XS, :n], work[kernels.XS, n:]
        self.stage_torque = work[kernels.TOTAL, :n]
        self._begin, self._stage = kernels.rk4_begin, kernels.rk4_stage

    def __call__(self, acc, start, h, substeps, q, w, tau):
        """Run :func:`rk4`'s ``substeps`` steps of ``h`` from ``start``; returns (q, w)."""
        work, aba = self.work, self.aba
        begin, stage = self._begin, self._stage
        stage_q, stage_w, torque = self.stage_q, self.stage_w, self.stage_torque
        self.position[:] = q
        self.velocity[:] = w
        self.torque[:] = tau
        for i in range(substeps):
            t = start + i * h
            begin(work, t)
            stage(work, 0, aba(stage_q, stage_w, torque), t, h)
            stage(work, 1, aba(stage_q, stage_w, torque), t, h)
            stage(work, 2, aba(stage_q, stage_w, torque), t, h)
            stage(work, 3, aba(stage_q, stage_w, torque), t, h)
        return tuple(self.position.tolist()), tuple(self.velocity.tolist())


def rk4_two_joints(acc, start, h, substeps, q, w, tau):
    """:func:`rk4` unrolled for two joints on Python floats (the paper arm's fast path)."""
    q1, q2 = q
    w1, w2 = w
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(substeps):
        t = start + i * h
        th = t + hh
        a1, a2 = acc(t, (q1, q2), (w1, w2), tau)
        k2q1, k2q2 = w1 + hh * a1, w2 + hh * a2
        b1, b2 = acc(th, (q1 + hh * w1, q2 + hh * w2), (k2q1, k2q2), tau)
        k3q1, k3q2 = w1 + hh * b1, w2 + hh * b2
        c1, c2 = acc(th, (q1 + hh * k2q1, q2 + hh * k2q2), (k3q1, k3q2), tau)
        k4q1, k4q2 = w1 + h * c1, w2 + h * c2
        d1, d2 = acc(t + h, (q1 + h * k3q1, q2 + h * k3q2), (k4q1, k4q2), tau)
        q1 += h6 * (w1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        q2 += h6 * (w2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        w1 += h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        w2 += h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    return (q1, q2), (w1, w2)


def rk4_for(model):
    """Return the RK4 the plant runs: unrolled for a 2-joint terms() model, else rk4."""
    return rk4_two_joints if _model_joints(model) == 2 and hasattr(model, 'terms') else rk4


def _model_joints(model):
    n = getattr(model, 'n_joints', None)
    if not isinstance(n, int) or n < 1:
        raise TypeError(f'ArmPlant: the model {type(model).__name__} has no n_joints >= 1')
    if not hasattr(model, 'forward_dynamics') and not (n == 2 and hasattr(model, 'terms')):
        raise TypeError(f'ArmPlant: the model {type(model).__name__} has neither '
                        'forward_dynamics(q, qdot, tau) nor (2 joints) terms()')
    return n


def _per_joint(key, value, n_joints):
    """``value`` as a tuple of n_joints floats; a wrong length is refused by name."""
    values = tuple(float(v) for v in np.ravel(value)) if np.ndim(value) == 1 else None
    if values is None or len(values) != n_joints:
        parameter = ArmPlant.SETTINGS[key]
        raise ValueError(f'ArmPlant: {key!r} ({parameter}) has '
                         f'{np.size(value)} value(s) for {n_joints} joints (rule: a list of '
                         'one per joint)')
    return values


def _acceleration_for(model, uncertainty, n):
    """Return acc(t, q, qdot, tau) -> qddot (a sequence of n) solving Eq. (1) for ``model``."""
    joints = getattr(uncertainty, 'n_joints', n)
    if joints != n:
        raise ValueError(f'ArmPlant: the uncertainty has {joints} joints and the model {n} '
                         '(rule: the same; e.g. FrictionDisturbance(n_joints=n))')
    if type(model) is TwoLinkArm and type(uncertainty) is FrictionDisturbance:
        return _paper_arm_kernel(model, uncertainty)
    if n == 2 and hasattr(model, 'terms'):
        return _two_joint_acceleration(model, uncertainty)
    return _forward_dynamics_acceleration(model, uncertainty)


def _two_joint_acceleration(model, uncertainty):
    """Eq. (1) solved for qddot with a 2-joint model's terms() (closed-form 2x2 inverse)."""
    terms, torque = model.terms, uncertainty.torque

    def acc(t, q, w, tau):
        q1, q2 = q
        qd1, qd2 = w
        m11, m12, m22, h1, h2 = terms(q1, q2, qd1, qd2)
        f1, f2 = torque(t, q1, q2, qd1, qd2)
        r1 = tau[0] + f1 - h1
        r2 = tau[1] + f2 - h2
        inv_det = 1.0 / (m11 * m22 - m12 * m12)
        return (m22 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det

    return acc


def _forward_dynamics_acceleration(model, uncertainty):
    """Eq. (1) for n joints: qddot = forward_dynamics(q, qdot, tau + F) (UrdfArm: the ABA)."""
    forward_dynamics = (model.forward_dynamics_of_arrays()
                        if hasattr(model, 'forward_dynamics_of_arrays')
                        else model.forward_dynamics)
    joint_torque = uncertainty.joint_torque

    def acc(t, q, w, tau):     # arrays in and out, as rk4 calls it
        return forward_dynamics(q, w, tau + joint_torque(t, q, w))

    return acc


def paper_arm_acceleration(model, uncertainty):
    """
    Return acc(t, q1, q2, qd1, qd2, tau1, tau2) -> qddot for TwoLinkArm + FrictionDisturbance.

    Eq. (1) with Section 3.1's M, C (errata E1), G (E9) and F (E2, E3); the scalar form
    of the kernel the plant's :func:`rk4` calls.
    """
    kernel = _paper_arm_kernel(model, uncertainty)

    def acc(t, q1, q2, qd1, qd2, tau1, tau2):
        return kernel(t, (q1, q2), (qd1, qd2), (tau1, tau2))

    return acc


def _paper_arm_kernel(model, uncertainty):
    """
    Return acc(t, q, qdot, tau) -> qddot for TwoLinkArm + FrictionDisturbance.

    The same Eq. (1) as :func:`_two_joint_acceleration`, with every coefficient bound as
    a local (the plant's RK4 calls it four times per substep).
    """
    a1, a2, a3, g1c, g2c = model.a1, model.a2, model.a3, model.g1, model.g2
    g1_on_q1, c21_printed = model.g1_on_q1, model.c21_printed
    sign, b1, b2, f1c, f2c = (uncertainty.sign, uncertainty.b1, uncertainty.b2,
                              uncertainty.f1, uncertainty.f2)
    d1, d2, w, joint1_sgn = uncertainty.d1, uncertainty.d2, uncertainty.w, uncertainty.joint1_sgn
    cos, sin = math.cos, math.sin

    def acc(t, q, qd, tau):
        q1, q2 = q
        qd1, qd2 = qd
        c2 = cos(q2)
        s = a3 * sin(q2)
        c12 = g2c * cos(q1 + q2)
        m12 = a2 + a3 * c2
        m11 = a1 + 2.0 * a3 * c2
        gq = cos(q1) if g1_on_q1 else c2
        h1 = -s * qd2 * (2.0 * qd1 + qd2) + g1c * gq + c12
        h2 = s * (qd2 if c21_printed else qd1) * qd1 + c12
        v2 = qd1 if joint1_sgn else qd2
        swt = sin(w * t)
        r1 = tau[0] + sign * (b1 * qd1 + f1c * ((qd1 > 0.0) - (qd1 < 0.0))) + d1 * swt - h1
        r2 = tau[1] + sign * (b2 * qd2 + f2c * ((v2 > 0.0) - (v2 < 0.0))) + d2 * swt - h2
        inv_det = 1.0 / (m11 * a2 - m12 * m12)
        return (a2 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det

    return acc
