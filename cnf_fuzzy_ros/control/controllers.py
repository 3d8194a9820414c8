"""
The four controllers of Section 3 behind one interface, selected by name.

With e = q - q_d, x = [e1, e2, edot1, edot2], v = B^T P x and rho_i = a_i exp(-b_i |edot_i|):

``cnf``      Eq. (2):  tau = sat[M(q) sat_h(qdd_d - kv edot - kp e - rho v) + C qdot + G]
``af``       errata E10:  tau = sat[M(q)(qdd_d - kv edot - kp e - fhat) + C qdot + G], law 1
``cnf_af1``  Eq. (5) with adaptive law 1, Eq. (9):
             tau = sat[M(q)(sat_h(qdd_d - kv edot - kp e - rho v) - fhat) + C qdot + G]
``cnf_af2``  Eq. (5) with adaptive law 2, Eq. (10), sign per errata E4.

For n joints (a URDF arm) the same laws hold with per-joint gains, rho, sat_h and
torque limits, P from the full 2n system or per joint (2x2 blocks), and theta 5 x n
(``fuzzy.structure: paper``, E7) or m^2 x n (``per_joint``, one system per joint, E12).
The paper arm (TwoLinkArm, 2 joints, equal gains, paper structure) keeps its scalar
fast path; any other arm takes the numpy path (M from the model's ``inertia``, C qdot
+ G from its ``bias``).

The nominal model may carry a drive (model/drive.py, issue 20 item 2): M_n = M +
diag(armature) and h_n = C qdot + G + b qdot + c sgn(qdot) take the place of M and
C qdot + G above.  The adaptive law may be modified so that it does no harm where the
nominal model is right (issue 20 item 4, ``fuzzy.modification`` dead_zone: joint i
adapts only while its model error f_i = (M_n^-1 F)_i, measured over the last tick, is
outside the dead zone, and relaxes to 0 inside it; ``fuzzy.projection_bound``: theta's
column i projected onto a box).  Both run on the n-joint law only.  With every drive
value 0 and the modifications off (the paper's configuration, ``is_paper_law``) the
model is the rigid arm itself and the law is the paper's, bit for bit.

fhat = theta^T xi(x) estimates f = M^-1 F (see fuzzy.py).  The digital implementation
holds tau for one tick and integrates theta once per tick by explicit Euler, after
fhat has been computed from the current theta.  Beyond the paper, every theta entry is
kept within +-theta_max (a safety bound that no paper run reaches) and a NaN torque
raises FloatingPointError instead of being returned.
"""

from dataclasses import dataclass
import math

from cnf_fuzzy_ros.control import cnf_law, fuzzy
from cnf_fuzzy_ros.model import drive, robot_model
from cnf_fuzzy_ros.model.manipulator import ManipulatorModel, TwoLinkArm
from cnf_fuzzy_ros.params import settings
from cnf_fuzzy_ros.params.schema import CONTROLLER_NAMES, SPECS
import numpy as np


@dataclass(frozen=True)
class ControllerKind:
    """What one controller name switches on."""

    cnf_terms: bool       # rho term and sat_h of Eq. (2)/(5)
    adaptive_law: str     # None, 'gradient' (Eq. 9) or 'leakage' (Eq. 10)
    summary: str


#: name -> ControllerKind; the names are the schema's (one list), the kinds in that order.
CONTROLLERS = dict(zip(CONTROLLER_NAMES, (
    ControllerKind(True, None, 'cnf: original CNF, Eq. (2), no compensation'),
    ControllerKind(False, 'gradient',
                   'af: computed-torque PD with adaptive fuzzy compensation (errata E10)'),
    ControllerKind(True, 'gradient', 'cnf_af1: new controller 1, Eq. (5) with law 1, Eq. (9)'),
    ControllerKind(True, 'leakage', 'cnf_af2: new controller 2, Eq. (5) with law 2, Eq. (10)'),
), strict=True))


class TrackingController:
    """
    One instance of a named controller; its only state is its own theta.

    :meth:`step` takes measured q, qdot and the reference q_d, qdot_d, qddot_d (each a
    sequence of n floats, n = ``model.n_joints``) and the tick ``dt`` [s], and returns
    the torque, a tuple of n [N*m].  After a step the internals are attributes:
    ``error`` (e_1..e_n, edot_1..edot_n), ``v`` (B^T P x), ``fhat``, ``compensation``
    (M(q) fhat, the torque the compensator cancels), ``rho``, ``accel_saturated`` and
    ``torque_saturated`` (per joint), and the property ``theta_norm``.

    ``fast_path`` None picks the scalar path wherever it applies; False forces the numpy
    path (the n-joint code, e.g. to check it on the paper arm against the scalar one).
    The keyword settings are those of :data:`SETTINGS`; one left out (or None) takes the
    default of its schema parameter: the paper's value on the paper arm, the schema's
    any-arm default on another (torque limits then from the model's ``effort_limits``).
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = {
        'alpha': 'control.alpha', 'lyapunov_q': 'control.lyapunov_q',
        'lyapunov_solve': 'control.lyapunov_solve',
        'rho_amplitude': 'control.rho_amplitude', 'rho_decay': 'control.rho_decay',
        'accel_limit': 'control.accel_limit', 'torque_limit': 'control.torque_limit',
        'fuzzy_structure': 'fuzzy.structure',
        'fuzzy_centers': 'fuzzy.centers', 'fuzzy_width': 'fuzzy.width',
        'theta_initial': 'fuzzy.theta_initial', 'gamma': 'fuzzy.gamma',
        'leakage_k1': 'fuzzy.leakage_k1', 'leakage_sign': 'fuzzy.leakage_sign',
        'printed_double_kp': 'control.printed_double_kp', 'theta_max': 'fuzzy.theta_max',
        'rho_form': 'control.rho_form', 'rho_error_decay': 'control.rho_error_decay',
        **drive.DRIVE_PARAMETERS,
        'modification': 'fuzzy.modification', 'dead_zone': 'fuzzy.dead_zone',
        'model_error_time_constant': 'fuzzy.model_error_time_constant',
        'relaxation_rate': 'fuzzy.relaxation_rate', 'projection_bound': 'fuzzy.projection_bound',
        'scaling': 'fuzzy.scaling',
    }

    def __init__(self, name, model=None, fast_path=None, **given):
        if name not in CONTROLLERS:
            raise ValueError(f"unknown controller '{name}': choose one of "
                             + ', '.join(CONTROLLERS))
        rigid = self.rigid_model = model if model is not None else TwoLinkArm()
        n = self.n_joints = int(getattr(rigid, 'n_joints', 2))
        paper_arm = isinstance(rigid, ManipulatorModel)
        value = settings.resolve(self.SETTINGS, given, 'TrackingController')
        if not paper_arm:
            _any_arm_defaults(value, given, rigid)
        # the nominal drive (model/drive.py): M_n, h_n; the rigid arm itself when it is 0
        self.drive = {key: cnf_law.broadcast_per_joint(value[key], n, name)
                      for key, name in drive.DRIVE_PARAMETERS.items()}
        self.model = drive.nominal_model(rigid, *self.drive.values())
        self.name = name
        self.kind = CONTROLLERS[name]
        alpha = cnf_law.broadcast_per_joint(value['alpha'], n, 'control.alpha')
        kp, kv = cnf_law.cnf_gains_per_joint(alpha, n)
        if value['printed_double_kp']:
            kp = 2.0 * kp
        q = np.reshape(robot_model.lyapunov_q(value['lyapunov_q'], n), (2 * n, 2 * n))
        if value['lyapunov_solve'] == 'per_joint':
            self.p = cnf_law.lyapunov_p_per_joint(*cnf_law.cnf_gains_per_joint(alpha, n), q)
        else:
            self.p = cnf_law.lyapunov_p_full(*cnf_law.cnf_gains_per_joint(alpha, n), q)
        self.btp = self.p[n:].copy()                              # B^T P, n x 2n
        self.kp_vec, self.kv_vec = np.diag(kp).copy(), np.diag(kv).copy()

        def per_joint(key):
            return cnf_law.broadcast_per_joint(value[key], n, self.SETTINGS[key])
        self.rho_a_vec, self.rho_b_vec = per_joint('rho_amplitude'), per_joint('rho_decay')
        # rho_form set_point (docs/cnf_design.md) runs on the n-joint path only
        self.rho_form = value['rho_form']
        if self.rho_form not in cnf_law.RHO_FORMS:
            raise ValueError(f'rho_form must be one of {cnf_law.RHO_FORMS}')
        self._rho_c_vec = per_joint('rho_error_decay')
        self.h_vec = per_joint('accel_limit')
        self._limit_vec = per_joint('torque_limit')
        if not np.all(self._limit_vec > 0.0) or not np.all(self.h_vec > 0.0):
            raise ValueError('TrackingController: torque_limit and accel_limit must be > 0 '
                             'for every joint')
        self.torque_limit = tuple(float(v) for v in self._limit_vec)
        centers = [float(c) for c in value['fuzzy_centers']]
        if len(centers) != 5:
            raise ValueError('the fuzzy system has five rules (errata E7); '
                             f'got {len(centers)} centres')
        self.fuzzy_centers = tuple(centers)
        self.fuzzy_width = float(value['fuzzy_width'])
        self.fuzzy_structure = value['fuzzy_structure']
        if self.fuzzy_structure not in fuzzy.FUZZY_STRUCTURES:
            raise ValueError(f'fuzzy_structure must be one of {fuzzy.FUZZY_STRUCTURES}')
        self.theta_initial = fuzzy.initial_theta(self.fuzzy_structure, value['theta_initial'],
                                                 n, len(centers))
        self.gamma = float(value['gamma'])
        self.leakage_k1 = float(value['leakage_k1'])
        self.leak_sign = -1.0 if value['leakage_sign'] == 'corrected' else 1.0
        self.theta_max = float(value['theta_max'])
        # xi depends on x only through sum(x) (E12); the one implementation is in fuzzy.py
        self._rule_weights = fuzzy.rule_weights_of_sum(2 * n, self.fuzzy_centers,
                                                       self.fuzzy_width)
        # beyond the paper (issue 20, item 4): only a law with a compensator is modified
        self.modification = value['modification']
        self._dead_zone_vec = per_joint('dead_zone')
        self._projection_vec = per_joint('projection_bound')
        self.model_error_time_constant = float(value['model_error_time_constant'])
        self.relaxation_rate = float(value['relaxation_rate'])
        if (np.any(self._dead_zone_vec < 0.0) or np.any(self._projection_vec < 0.0)
                or not self.model_error_time_constant >= 0.0
                or not self.relaxation_rate > 0.0):
            raise ValueError('TrackingController: dead_zone, projection_bound and '
                             'model_error_time_constant must be >= 0, relaxation_rate > 0')
        compensating = self.kind.adaptive_law is not None
        self.dead_zone_on = compensating and self.modification == 'dead_zone'
        self.projection_on = compensating and bool(np.any(self._projection_vec > 0.0))
        self.scaling = value['scaling']
        self.scaling_on = compensating and self.scaling == 'inertia'
        can_be_fast = (paper_arm and n == 2 and self.fuzzy_structure == 'paper'
                       and self.kp_vec[0] == self.kp_vec[1] and self.rho_form == 'paper'
                       and self.is_paper_law)
        if fast_path and not can_be_fast:
            raise ValueError('TrackingController: the scalar fast path needs the paper arm '
                             '(a 2-joint ManipulatorModel), equal gains, the paper '
                             'fuzzy structure and the paper rho, and no drive in the model '
                             'nor modification of the adaptive law')
        self.fast_path = can_be_fast if fast_path is None else bool(fast_path)
        if self.fast_path:
            self._p_rows = tuple(float(v) for v in self.btp.ravel())
            self._kp, self._kv = float(self.kp_vec[0]), float(self.kv_vec[0])
            self._rho_a = tuple(float(v) for v in self.rho_a_vec)
            self._rho_b = tuple(float(v) for v in self.rho_b_vec)
            self._h = tuple(float(v) for v in self.h_vec)
        else:
            self._compile_n_joint_law()
        self.reset()

    @classmethod
    def from_config(cls, cfg, name=None, model=None):
        """Build the controller named ``name`` (default ``control.controller``) from a Config."""
        if model is None:
            model = cfg.model if getattr(cfg, 'arm', None) is not None \
                else TwoLinkArm.from_config(cfg)
        return cls(name or cfg['control.controller'], model,
                   **settings.from_config(cls.SETTINGS, cfg))

    @property
    def is_paper_law(self):
        """Say whether no option beyond the paper's law is on: no drive, no modification."""
        return self.model is self.rigid_model and not self.modified

    @property
    def modified(self):
        """Say whether a dead zone, a projection or a scaling changes the adaptive law."""
        return self.dead_zone_on or self.projection_on or self.scaling_on

    @property
    def has_compensator(self):
        return self.kind.adaptive_law is not None

    def _compile_n_joint_law(self):
        # imported here: the paper arm's fast path never needs Numba
        from cnf_fuzzy_ros.control import joint_space_kernels as kernels
        kernels.warm_up()      # load the compiled code now, not in the first control step
        self.step = self._step_n
        self._dynamics = _inertia_and_bias(self.model)
        self._control_law = kernels.control_law
        # set_point: the kernel's rho = a exp(-0 |edot|) = a, with a set before each tick
        decay = self.rho_b_vec if self.rho_form == 'paper' else np.zeros(self.n_joints)
        self._gains = np.ascontiguousarray(np.vstack([
            self.kp_vec, self.kv_vec, self.rho_a_vec, decay, self.h_vec,
            self._limit_vec]))
        if self.rho_form == 'set_point':
            self.step = self._step_set_point
        self.btp = np.ascontiguousarray(self.btp)
        self._centers_array = np.array(self.fuzzy_centers)
        law = {None: kernels.LAW_NONE, 'gradient': kernels.LAW_GRADIENT,
               'leakage': kernels.LAW_LEAKAGE}[self.kind.adaptive_law]
        structure = (kernels.STRUCTURE_PAPER if self.fuzzy_structure == 'paper'
                     else kernels.STRUCTURE_PER_JOINT)
        modify = ((kernels.MODIFY_DEAD_ZONE if self.dead_zone_on else 0)
                  | (kernels.MODIFY_PROJECTION if self.projection_on else 0)
                  | (kernels.MODIFY_SCALING if self.scaling_on else 0))
        self._flags = np.array([int(self.kind.cnf_terms), law, structure, modify],
                               dtype=np.int64)
        self._scalars = np.array([0.0, self.gamma, self.leakage_k1, self.leak_sign,
                                  self.theta_max, self.fuzzy_width,
                                  self.model_error_time_constant, self.relaxation_rate])
        self._out = np.zeros(9 * self.n_joints + 1)
        self._robust = np.zeros((kernels.ROBUST_ROWS + self.n_joints, self.n_joints))
        self._robust[kernels.ROBUST_DEAD_ZONE] = self._dead_zone_vec
        self._robust[kernels.ROBUST_TORQUE_BOUND] = self._projection_vec
        self._robust_rows = (kernels.ROBUST_BOUND, kernels.ROBUST_ERROR,
                             kernels.ROBUST_ADAPTING, kernels.ROBUST_STATUS)

    def reset(self):
        """Restore theta to theta(0) and clear the internals."""
        n = self.n_joints
        if self.fast_path:
            self._th1 = [float(v) for v in self.theta_initial[:, 0]]
            self._th2 = [float(v) for v in self.theta_initial[:, 1]]
        else:
            self._theta = np.ascontiguousarray(self.theta_initial, dtype=float).copy()
            self._theta_norm = float(np.linalg.norm(self._theta))
            bound, error, adapting, status = self._robust_rows
            self._robust[bound] = np.nan        # the box is set from M_n at the first tick
            self._robust[(error, adapting, status), :] = 0.0
        self.model_error = (0.0,) * n
        self.adapting = (not self.dead_zone_on,) * n
        self._set_point, self._e_start = None, np.zeros(n)
        self.error = (0.0,) * (2 * n)
        self.v = self.fhat = self.compensation = self.rho = (0.0,) * n
        self.accel_saturated = self.torque_saturated = (False,) * n

    def restart_model_error(self):
        """
        Forget the last tick of the dead zone's model error (after a gap in the ticks).

        The next tick then has no previous one to measure the model error against: no
        evidence, f = 0 (joint_space_kernels._model_error).  The controller node calls it
        when its watchdog engages, since the plant got the safe output, not this law's.
        """
        if not self.fast_path:
            self._robust[self._robust_rows[3], 0] = 0.0

    @property
    def theta(self):
        """theta-hat as a (rules, joints) array (a copy)."""
        if self.fast_path:
            return np.column_stack([self._th1, self._th2])
        return self._theta.copy()

    @theta.setter
    def theta(self, value):
        value = np.asarray(value, dtype=float)
        if value.shape != self.theta_initial.shape or not np.all(np.isfinite(value)):
            raise ValueError(f'theta must be a finite array of shape {self.theta_initial.shape}')
        if self.fast_path:
            self._th1 = [float(v) for v in value[:, 0]]
            self._th2 = [float(v) for v in value[:, 1]]
        else:
            self._theta = np.ascontiguousarray(value, dtype=float).copy()
            self._theta_norm = float(np.linalg.norm(value))

    @property
    def theta_norm(self):
        """Frobenius norm of theta-hat (0 for ``cnf``, which has no compensator)."""
        if not self.has_compensator:
            return 0.0
        if self.fast_path:
            return math.hypot(*self._th1, *self._th2)
        return self._theta_norm

    def step(self, q, qdot, q_ref, qdot_ref, qddot_ref, dt):
        """One control tick; returns (tau1, tau2).  See the class and module docstrings."""
        q1, q2 = q[0], q[1]
        qd1, qd2 = qdot[0], qdot[1]
        e1 = q1 - q_ref[0]
        e2 = q2 - q_ref[1]
        ed1 = qd1 - qdot_ref[0]
        ed2 = qd2 - qdot_ref[1]
        p = self._p_rows
        v1 = p[0] * e1 + p[1] * e2 + p[2] * ed1 + p[3] * ed2
        v2 = p[4] * e1 + p[5] * e2 + p[6] * ed1 + p[7] * ed2
        kp, kv = self._kp, self._kv
        u1 = qddot_ref[0] - kv * ed1 - kp * e1
        u2 = qddot_ref[1] - kv * ed2 - kp * e2
        sat1 = sat2 = False
        if self.kind.cnf_terms:
            r1 = self._rho_a[0] * math.exp(-self._rho_b[0] * abs(ed1))
            r2 = self._rho_a[1] * math.exp(-self._rho_b[1] * abs(ed2))
            u1 -= r1 * v1
            u2 -= r2 * v2
            h1, h2 = self._h
            if u1 > h1:
                u1, sat1 = h1, True
            elif u1 < -h1:
                u1, sat1 = -h1, True
            if u2 > h2:
                u2, sat2 = h2, True
            elif u2 < -h2:
                u2, sat2 = -h2, True
            self.rho = (r1, r2)
        law = self.kind.adaptive_law
        if law is not None:
            # xi = w / total (E7); 1 / total is folded into fhat and the theta update
            (w0, w1, w2, w3, w4), total = self._rule_weights(e1 + e2 + ed1 + ed2)
            inv = 1.0 / total
            t0, t1, t2, t3, t4 = self._th1
            z0, z1, z2, z3, z4 = self._th2
            f1 = (t0 * w0 + t1 * w1 + t2 * w2 + t3 * w3 + t4 * w4) * inv
            f2 = (z0 * w0 + z1 * w1 + z2 * w2 + z3 * w3 + z4 * w4) * inv
            u1 -= f1
            u2 -= f2
            g = self.gamma * dt * inv
            gv1, gv2 = g * v1, g * v2
            keep = 1.0
            if law == 'leakage':
                keep += self.leak_sign * dt * self.leakage_k1 * self.gamma * math.sqrt(
                    e1 * e1 + e2 * e2 + ed1 * ed1 + ed2 * ed2)
            self._th1 = [keep * t0 + gv1 * w0, keep * t1 + gv1 * w1, keep * t2 + gv1 * w2,
                         keep * t3 + gv1 * w3, keep * t4 + gv1 * w4]
            self._th2 = [keep * z0 + gv2 * w0, keep * z1 + gv2 * w1, keep * z2 + gv2 * w2,
                         keep * z3 + gv2 * w3, keep * z4 + gv2 * w4]
            tm = self.theta_max
            if (max(self._th1) > tm or min(self._th1) < -tm or max(self._th2) > tm
                    or min(self._th2) < -tm):
                self._project_theta()
            self.fhat = (f1, f2)
        m11, m12, m22, c1, c2 = self.model.terms(q1, q2, qd1, qd2)
        if law is not None:
            self.compensation = (m11 * f1 + m12 * f2, m12 * f1 + m22 * f2)
        tau1 = m11 * u1 + m12 * u2 + c1
        tau2 = m12 * u1 + m22 * u2 + c2
        lim1, lim2 = self.torque_limit
        tsat1 = tsat2 = False
        if tau1 > lim1:
            tau1, tsat1 = lim1, True
        elif tau1 < -lim1:
            tau1, tsat1 = -lim1, True
        if tau2 > lim2:
            tau2, tsat2 = lim2, True
        elif tau2 < -lim2:
            tau2, tsat2 = -lim2, True
        if tau1 != tau1 or tau2 != tau2:
            raise FloatingPointError(f'{self.name}: torque is NaN for q={q}, qdot={qdot}')
        self.error = (e1, e2, ed1, ed2)
        self.v = (v1, v2)
        self.accel_saturated = (sat1, sat2)
        self.torque_saturated = (tsat1, tsat2)
        return tau1, tau2

    def _step_n(self, q, qdot, q_ref, qdot_ref, qddot_ref, dt):
        """One control tick for n joints: M and C qdot + G from the model, the law compiled."""
        n = self.n_joints
        inputs = np.array((*q, *qdot, *q_ref, *qdot_ref, *qddot_ref), dtype=float)
        inertia, bias = self._dynamics(inputs[:n], inputs[n:2 * n])
        scalars = self._scalars
        scalars[0] = dt
        out = self._out
        self._control_law(inputs, self._gains, self.btp, inertia, bias, self._theta,
                          self._centers_array, self._flags, scalars, out, self._robust)
        values = out.tolist()
        if not math.isfinite(sum(values[7 * n:8 * n])):
            raise self.torque_not_finite(q, qdot)
        if self.dead_zone_on:
            _, error, adapting, _ = self._robust_rows
            self.model_error = tuple(self._robust[error].tolist())
            self.adapting = tuple(map(bool, self._robust[adapting].tolist()))
        return self.take_outputs(values)

    def _step_set_point(self, q, qdot, q_ref, qdot_ref, qddot_ref, dt):
        """One tick with the set-point rho: e(0) taken when q_d changes, then the n-joint law."""
        e = np.asarray(q, dtype=float) - np.asarray(q_ref, dtype=float)
        reference = tuple(q_ref)
        if reference != self._set_point:
            self._set_point, self._e_start = reference, e
        self._gains[2] = cnf_law.set_point_gain(e, self._e_start, self.rho_a_vec,
                                                self._rho_c_vec)
        return self._step_n(q, qdot, q_ref, qdot_ref, qddot_ref, dt)

    def torque_not_finite(self, q, qdot):
        return FloatingPointError(f'{self.name}: torque is not finite for q={tuple(q)}, '
                                  f'qdot={tuple(qdot)}')

    def compiled_law(self):
        """
        Return the n-joint law's arrays for a caller that runs the kernels itself, or None.

        (gains, B^T P, theta, centres, flags, scalars, out, robust) as
        joint_space_kernels.control_law takes them, for the offline loop of
        sim/simulation.py, which sets scalars[0] = dt; theta and robust are updated in
        place.  None on the scalar fast path.  The caller hands the last ``out`` to
        :meth:`take_outputs`.
        """
        if self.fast_path or self.rho_form == 'set_point':
            return None
        return (self._gains, self.btp, self._theta, self._centers_array, self._flags,
                self._scalars, self._out, self._robust)

    def take_outputs(self, values):
        """Set the internals from control_law's ``out`` (a list); returns the torque."""
        n = self.n_joints
        torque = tuple(values[7 * n:8 * n])
        self.error = tuple(values[:2 * n])
        self.v = tuple(values[2 * n:3 * n])
        if self.kind.adaptive_law is not None:
            self.fhat = tuple(values[3 * n:4 * n])
            self.compensation = tuple(values[4 * n:5 * n])
            self._theta_norm = values[9 * n]
        if self.kind.cnf_terms:
            self.rho = tuple(values[5 * n:6 * n])
            self.accel_saturated = tuple(map(bool, values[6 * n:7 * n]))
        self.torque_saturated = tuple(map(bool, values[8 * n:9 * n]))
        return torque

    def _project_theta(self):
        # Safety bound, not in the paper: every entry of theta stays in [-theta_max, theta_max]
        # (non-finite entries become 0), so fhat and tau stay finite for absurd inputs.
        tm = self.theta_max

        def bound(t):
            return min(tm, max(-tm, t)) if t == t else 0.0
        self._th1 = [bound(t) for t in self._th1]
        self._th2 = [bound(t) for t in self._th2]

    def gravity_hold(self, q):
        """Safe output G(q), clamped to the torque limits (used by the watchdog)."""
        if self.fast_path:
            _, _, _, g1, g2 = self.model.terms(q[0], q[1], 0.0, 0.0)
            lim1, lim2 = self.torque_limit
            return cnf_law.clip(g1, lim1)[0], cnf_law.clip(g2, lim2)[0]
        g = np.asarray(self.model.gravity(np.asarray(q, dtype=float)), dtype=float)
        return tuple(np.clip(g, -self._limit_vec, self._limit_vec).tolist())


def _any_arm_defaults(value, given, model):
    """Keywords left out take the any-arm defaults; torque limits from the model's URDF."""
    for key, name in TrackingController.SETTINGS.items():
        if given.get(key) is not None:
            continue
        if key == 'torque_limit' and hasattr(model, 'effort_limits'):
            value[key] = list(model.effort_limits)
        elif name in drive.DRIVE_PARAMETERS.values():     # the URDF's <dynamics>, else 0
            value[key] = drive.urdf_dynamics_defaults(model)[name]
        elif SPECS[name].per_joint and isinstance(SPECS[name].any_arm, (int, float)):
            value[key] = SPECS[name].any_arm


def _inertia_and_bias(model):
    """Return f(q, qdot) -> (M(q), C(q, qdot) qdot + G(q)) for the model's interface."""
    if hasattr(model, 'bias'):
        inertia, bias = model.inertia, model.bias
        return lambda q, qdot: (inertia(q), bias(q, qdot))
    terms = model.terms

    def two_joint(q, qdot):
        m11, m12, m22, h1, h2 = terms(q[0], q[1], qdot[0], qdot[1])
        return np.array([[m11, m12], [m12, m22]]), np.array([h1, h2])
    return two_joint


def equation_step(ctrl, theta, q, qdot, q_ref, qdot_ref, qddot_ref, dt, memory=None):
    """
    Evaluate one tick of ``ctrl``'s law from the array functions of the equations.

    A readable composition of cnf_law and fuzzy (Eq. (2), (4), (5), (9), (10)) used as
    the oracle for TrackingController.step in tests and as the numpy baseline in the
    benchmark.  ``theta`` is theta-hat before the tick; returns (tau, theta after).
    The paper's rho only: the set-point rho needs e(0), a state of the controller.

    With a drive the nominal model is cnf_law.nominal_drive's (M + diag(a), h + b qdot +
    c sgn(qdot)).  With a modification of the adaptive law (issue 20, item 4) the law
    has a state besides theta: ``memory``, a dict the caller keeps from tick to tick
    (start with {}), updated in place: the last tick ('previous': qdot, tau, M_n, h_n),
    the filtered model error, the projection's box and gamma's factors per joint
    (fuzzy.model_error_sample, filter_model_error, dead_zone_step, project_box).
    """
    if ctrl.rho_form != 'paper':
        raise ValueError('equation_step: rho_form paper only (the set-point rho keeps e(0))')
    modified = ctrl.modified
    if modified and memory is None:
        raise ValueError('equation_step: a modified adaptive law needs memory (a dict)')
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    n = q.size
    e, edot = q - np.asarray(q_ref, float), qdot - np.asarray(qdot_ref, float)
    x = np.concatenate([e, edot])
    v = ctrl.p[n:] @ x                                             # B^T P x
    kp, kv = ctrl.kp_vec, ctrl.kv_vec
    u, _ = cnf_law.commanded_acceleration(e, edot, qddot_ref, kp, kv, v, ctrl.rho_a_vec,
                                          ctrl.rho_b_vec, ctrl.h_vec, ctrl.kind.cnf_terms)
    rigid = ctrl.rigid_model
    m = rigid.inertia(q)
    h = rigid.coriolis(q, qdot) @ qdot + rigid.gravity(q)
    if ctrl.model is not rigid:   # the drive: M + diag(a), h + b qdot + c sgn(qdot)
        m, h = cnf_law.nominal_drive(m, h, qdot, ctrl.drive['armature'],
                                     ctrl.drive['viscous_friction'],
                                     ctrl.drive['coulomb_friction'])
    theta_next = theta
    fhat = np.zeros(n)
    if ctrl.kind.adaptive_law is not None:
        structure = ctrl.fuzzy_structure
        if structure == 'paper':
            xi = fuzzy.fuzzy_basis(x, ctrl.fuzzy_centers, ctrl.fuzzy_width)
        else:
            xi = fuzzy.structure_basis(structure, x, ctrl.fuzzy_centers, ctrl.fuzzy_width)
        fhat = fuzzy.structure_output(structure, theta, xi)
        rate = fuzzy.structure_rate(structure, ctrl.kind.adaptive_law, xi, v, theta,
                                    np.linalg.norm(x), ctrl.gamma, ctrl.leakage_k1,
                                    ctrl.leak_sign)
        if modified and memory.get('gamma_scale') is None:   # M_n,ii at the first tick
            memory['gamma_scale'] = (np.max(np.diag(m)) / np.diag(m) if ctrl.scaling_on
                                     else np.ones(n))
        if ctrl.scaling_on:     # gamma_i = gamma max_j M_jj / M_ii: Eq. (9) / (10) per joint
            rate = rate * memory['gamma_scale'][None, :]
        if ctrl.dead_zone_on:
            error = _equation_model_error(ctrl, memory, qdot, m, h, dt)
            adapting = np.abs(error) > ctrl._dead_zone_vec
            theta_next = fuzzy.dead_zone_step(theta, rate, adapting, ctrl.relaxation_rate, dt)
        else:
            theta_next = theta + dt * rate
        if ctrl.projection_on:
            if memory.get('bounds') is None:      # the box in rad/s^2: B_i / M_n,ii at the start
                torque = ctrl._projection_vec
                memory['bounds'] = np.where(torque > 0.0, torque / np.where(
                    torque > 0.0, np.diag(m), 1.0), np.inf)
            theta_next = fuzzy.project_box(theta_next, memory['bounds'])
    tau, _ = cnf_law.joint_torque(m, h, u, fhat, ctrl.torque_limit)
    if modified:
        memory['previous'] = (qdot, np.asarray(tau, dtype=float), m, h) if dt > 0.0 else None
    return tau, theta_next


def _equation_model_error(ctrl, memory, qdot, m, h, dt):
    """Return the filtered model error of equation_step's memory after this tick."""
    error = memory.get('model_error', np.zeros(qdot.size))
    if dt > 0.0:
        previous = memory.get('previous')
        if previous is None:              # no tick to compare with: no evidence
            error = np.zeros(qdot.size)
        else:
            qdot_previous, tau_previous, m_previous, h_previous = previous
            sample = fuzzy.model_error_sample(qdot, qdot_previous, dt, m, m_previous, h,
                                              h_previous, tau_previous)
            error = fuzzy.filter_model_error(error, sample, dt, ctrl.model_error_time_constant)
    memory['model_error'] = error
    return error
