"""
The simulated arm on MuJoCo (``plant.engine: mujoco``), and the choice of plant engine.

    M(q) qddot + C(q, qdot) qdot + G(q) = tau + F(q, qdot, t) + drive + constraints

:func:`plant_for` returns the plant ``plant.engine`` names: sim.plant.ArmPlant (rk4,
the default) or :class:`MujocoPlant`.  Both have the interface the offline loop
(sim/simulation.py) and plant_sim (ros/plant_node.py) use: step(tau, period),
state, position, velocity, applied, clamp, time and Diverged.  ROS-free; MuJoCo (PyPI
``mujoco-core``, the ``mujoco`` extra) is imported only when a MuJoCo plant is built.

Building the model (sim/mujoco_model.py).  MuJoCo builds the arm from the same URDF as
the controller's model (``model.urdf`` or ``robot_description``; for ``model.source:
paper`` config/robots/paper_arm.urdf) through ``mujoco.MjSpec.from_string``, with the
drive of ``plant.*``, a clamped motor on every kept joint and the integrator of
``plant.mujoco_integrator``.

The paper's F (model/uncertainty.py) is a generalized force (sim/mujoco_forces.py): its
viscous term is MuJoCo joint damping, the rest ``qfrc_applied``, held over each substep
as the torque is held.

One step (:meth:`MujocoPlant.step`): ArmPlant's clamp, ``ctrl`` = the clamped torque
(a finite command is clamped by the motors' ctrlrange, which is the same min/max; a
non-finite entry becomes 0 through ArmPlant.clamp first), then per substep
``qfrc_applied`` as above, ``mj_forward`` and the integrator (``mj_RungeKutta(m, d,
4)``, ``mj_Euler`` or ``mj_implicit``: what ``mj_step`` runs after its own
``mj_forward``), then ArmPlant's divergence check on the integer clock.
MuJoCo's auto-reset is off, so a diverging arm is reported, not restarted.

What it reports.  ``applied`` is MuJoCo's ``actuator_force`` of the step, the force
the motors actually applied after the clamp (what a joint_state_broadcaster reports as
measured effort).  The true uncertainty of a step is the lumped one, Eq. (1) solved for
F with the controller's nominal model (M, C, G of ``cfg.model``, with the drive of
model.armature, model.viscous_friction and model.coulomb_friction when one is given,
model/drive.py) and MuJoCo's acceleration qddot at the step's start (``qacc`` after the
first ``mj_forward``):

    F_lumped = M(q) qddot + C(q, qdot) qdot + G(q) - tau_applied

F on the torque side, as errata E2 reads Eq. (1): with no drive, no constraint and a
nominal model equal to MuJoCo's, F_lumped is the applied F; otherwise it also holds the
drive, the contacts and any model error, everything the nominal model misses.

The paper arm.  Errata E9: the printed G1 = g1 cos q2 + g2 cos(q1 + q2) is the gradient
of no potential, so no URDF holds it (and E1's printed C21 is no Christoffel term);
paper_arm.urdf has G1 = g1 cos q1.  With a printed reading configured
(``model.gravity_first_angle: q2``, the default, or ``model.coriolis_c21: printed``)
the plant adds h_urdf - h_reading (h = C qdot + G of the two TwoLinkArm readings) to
qfrc_applied, sampled with F, so that the arm is the configured one.  The URDF holds
the paper's a1..a3, g1, g2; other values are refused (give the arm as a URDF instead).
"""

import math

from cnf_fuzzy_ros.model.drive import nominal_model_of
from cnf_fuzzy_ros.params import settings
from cnf_fuzzy_ros.params.checks import engine_problems
from cnf_fuzzy_ros.params.parameter_files import shipped_file
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.mujoco_forces import force_of, inverse_dynamics_of
from cnf_fuzzy_ros.sim.mujoco_forces import paper_reading_correction, RecordedUncertainty
from cnf_fuzzy_ros.sim.mujoco_forces import split_viscous
from cnf_fuzzy_ros.sim.mujoco_model import add_drive, import_mujoco, integrator_of
from cnf_fuzzy_ros.sim.mujoco_model import INTEGRATORS, keep_joints, one_line
from cnf_fuzzy_ros.sim.mujoco_model import paper_arm_problems, PAPER_ARM_URDF, urdf_spec
from cnf_fuzzy_ros.sim.plant import ArmPlant, Diverged
import numpy as np

__all__ = ['Diverged', 'import_mujoco', 'MujocoPlant', 'plant_for', 'rk4_problems']

INF = math.inf

#: The drive, per joint: schema parameter -> MuJoCo joint attribute.
DRIVE = {'plant.armature': 'armature', 'plant.damping': 'damping',
         'plant.friction_loss': 'frictionloss'}


def rk4_problems(cfg):
    """Return the problems of MuJoCo-only parameters off their defaults with plant.engine rk4."""
    return engine_problems(cfg)


def plant_for(cfg, model, uncertainty, model_error=None, log=None, record=False):
    """
    Return the plant of ``cfg``'s ``plant.engine`` for the arm ``model`` and its F.

    rk4: ArmPlant of ``model_error.plant_model(model)`` and ``plant_uncertainty`` with
    the offset initial state (as sim/simulation.py builds it); mujoco:
    :meth:`MujocoPlant.from_config` with the same model error.  ``model`` is the
    controller's nominal model either way.  ``log`` takes MuJoCo's info line (default:
    stderr); ``record`` keeps each step's acceleration for :meth:`MujocoPlant.series_uncertainty`.
    Raises ConfigError (one line per problem).
    """
    perturbed = model_error is not None and not model_error.is_nominal()
    if cfg.get('plant.engine', 'rk4') == 'mujoco':
        # the lumped uncertainty is what the controller's nominal model misses: its drive too
        return MujocoPlant.from_config(cfg, nominal_model_of(cfg, model), uncertainty,
                                       model_error if perturbed else None, log, record)
    problems = rk4_problems(cfg)
    if perturbed:
        problems += [f'model error {name!r} = {getattr(model_error, name)!r}: a MuJoCo joint '
                     'scale (rule: only with plant.engine: mujoco, else 1)'
                     for name in model_error.mujoco_scales()]
    if problems:
        raise ConfigError(problems)
    if not perturbed:
        return ArmPlant.from_config(cfg, model, uncertainty)
    plant = ArmPlant.from_config(cfg, model_error.plant_model(model),
                                 model_error.plant_uncertainty(uncertainty))
    plant.state = model_error.initial_state(plant.state, plant.n_joints)
    return plant


class MujocoPlant:
    """
    The arm of a URDF stepped by MuJoCo, with ArmPlant's interface (module docstring).

    ``urdf_path`` or ``urdf_text`` gives the URDF (``source`` names it in messages);
    ``nominal`` is the controller's model (the lumped uncertainty's M, C, G),
    ``uncertainty`` the F applied (module docstring), ``joints`` the kept joints
    (None: every actuated joint), in the order of every per-joint value.
    ``bias_correction(q, qdot)`` (or None) is added to F; ``inertia_scale`` s_I and
    ``mass_scale`` s_m scale every body's mass and inertia by s_I and gravity by
    s_m / s_I (model/model_error.py's meaning).  Settings (:data:`SETTINGS`) left out
    take their schema defaults; torque_limit then the URDF's effort limits, the
    initial state and the drive zeros.  Bad input raises ConfigError.
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = dict(ArmPlant.SETTINGS, armature='plant.armature', damping='plant.damping',
                    friction_loss='plant.friction_loss', joint_limits='plant.joint_limits',
                    self_collision='plant.self_collision',
                    integrator='plant.mujoco_integrator')
    _PER_JOINT = ('torque_limit', 'initial_position', 'initial_velocity', 'armature',
                  'damping', 'friction_loss')

    def __init__(self, urdf_path=None, urdf_text=None, *, nominal, uncertainty, joints=None,
                 source=None, bias_correction=None, inertia_scale=1.0, mass_scale=1.0,
                 joint_scales=None, log=None, record=False, **given):
        mujoco = self._mujoco = import_mujoco()
        value = settings.resolve(self.SETTINGS, given, 'MujocoPlant')
        self.source = source or (f"'model.urdf' ({urdf_path})" if urdf_path is not None
                                 else "'robot_description'")
        self.nominal = nominal
        self.uncertainty = uncertainty
        spec = urdf_spec(mujoco, urdf_path, urdf_text, self.source, log)
        kept = keep_joints(spec, joints, self.source)
        n = self.n_joints = len(kept)
        for key in self._PER_JOINT:
            if given.get(key) is None:
                value[key] = None
        limits = value['torque_limit']
        if limits is None:
            limits = [float(j.actfrcrange[1]) for j in kept]
        self.torque_limit = _per_joint('torque_limit', limits, n)
        if not all(0.0 < limit < math.inf for limit in self.torque_limit):
            raise ConfigError([f"parameter 'control.torque_limit' is {list(self.torque_limit)} "
                               'for the MuJoCo plant (rule: finite and > 0 for every joint)'])
        drive = {key: _per_joint(key, [0.0] * n if value[key] is None else value[key], n)
                 for key in ('armature', 'damping', 'friction_loss')}
        for key, values in drive.items():
            if not all(0.0 <= v < math.inf for v in values):
                raise ConfigError([f"parameter '{self.SETTINGS[key]}' is {list(values)} "
                                   '(rule: finite and >= 0 for every joint)'])
        self.substeps = int(value['substeps'])
        if self.substeps < 1:
            raise ConfigError([f"parameter 'simulation.plant_substeps' is {self.substeps} "
                               '(rule: >= 1)'])
        self.divergence_position = float(value['divergence_position'])
        self.divergence_velocity = float(value['divergence_velocity'])
        self.joint_limits = bool(value['joint_limits'])
        self.self_collision = bool(value['self_collision'])
        self.integrator = value['integrator']
        self.drive = drive
        # F's viscous term -b qdot is joint damping, evaluated at every stage as the rk4
        # plant evaluates F; the rest of F is qfrc_applied, sampled per substep
        viscous, applied_f = split_viscous(uncertainty, n)
        add_drive(mujoco, spec, kept, drive, self.torque_limit, self.joint_limits, viscous,
                  joint_scales)
        #: the armature the drive adds to M's diagonal (times the model error's scale)
        self.drive_armature = (drive['armature'] if joint_scales is None else
                               [a * s for a, s in zip(drive['armature'], joint_scales[0])])
        spec.option.integrator = getattr(mujoco.mjtIntegrator, INTEGRATORS[self.integrator])
        try:
            m = spec.compile()
        except ValueError as error:
            raise ConfigError([f'{self.source}: MuJoCo cannot compile it ({one_line(error)})'
                               ]) from None
        self.mj_model, self.mj_data = m, mujoco.MjData(m)
        self._configure_options(mujoco, m)
        self.inertia_scale, self.mass_scale = float(inertia_scale), float(mass_scale)
        if inertia_scale != 1.0 or mass_scale != 1.0:
            m.body_mass[1:] *= inertia_scale
            m.body_inertia[1:] *= inertia_scale
            m.opt.gravity[:] = m.opt.gravity * (mass_scale / inertia_scale)
        self.joints = tuple(j.name for j in kept)
        self._qpos = np.array([m.jnt_qposadr[m.joint(name).id] for name in self.joints])
        self._dofs = np.array([m.jnt_dofadr[m.joint(name).id] for name in self.joints])
        self._direct = (list(self._qpos) == list(range(n)) == list(self._dofs)
                        and m.nq == m.nv == n)
        self._forward = mujoco.mj_forward
        self._integrate, self._integrate_arguments = integrator_of(mujoco, self.integrator)
        d = self.mj_data
        # views into MjData's buffers, made once (each attribute access makes a new one)
        self._views = (d.qpos, d.qvel, d.qacc, d.qfrc_applied, d.ctrl, d.actuator_force)
        self._h = m.opt.timestep
        self._force = force_of(applied_f, bias_correction, n,
                               d.qfrc_applied if self._direct else None)
        self.bias_correction = bias_correction
        self._inverse_dynamics = inverse_dynamics_of(nominal)
        self.time_ns = 0
        self.last_period, self.last_period_ns = 0.0, 0
        self.applied = (0.0,) * n
        self.record = record
        self.steps = []          # with record: (qddot at the start, applied) of each step
        self._last = None        # the last step's (q, qdot, qddot at the start, applied)
        start = [0.0] * n
        self.state = (_per_joint('initial_position', start if value['initial_position'] is None
                                 else value['initial_position'], n)
                      + _per_joint('initial_velocity', start if value['initial_velocity'] is None
                                   else value['initial_velocity'], n))

    @classmethod
    def from_config(cls, cfg, model, uncertainty, model_error=None, log=None, record=False):
        """
        Build the MuJoCo plant of ``cfg`` (a schema Config) for the nominal ``model``.

        The URDF is ``model.urdf``, else ``robot_description``, else (model.source paper)
        config/robots/paper_arm.urdf with the reading correction of the module docstring.
        ``model_error`` scales the bodies and F and offsets the initial state as
        model/model_error.py does for the rk4 plant (one inertia and mass scale for every
        body), and multiplies each joint's armature, damping and friction loss by its
        armature_scale, damping_scale and frictionloss_scale (ModelError.mujoco_arguments).
        """
        given = settings.from_config(cls.SETTINGS, cfg)
        scales = {}
        if model_error is not None:
            uncertainty = model_error.plant_uncertainty(uncertainty)
            scales = model_error.mujoco_arguments(int(getattr(model, 'n_joints', 2)))
        correction = None
        if cfg.arm is not None and cfg.arm.is_paper:
            path = shipped_file(*PAPER_ARM_URDF)
            source = f'{"/".join(PAPER_ARM_URDF)} (model.source paper)'
            correction = paper_reading_correction(cfg, model_error)
            plant = cls(path, nominal=model, uncertainty=uncertainty, source=source,
                        bias_correction=correction, log=log, record=record, **scales,
                        **given)
            problems = paper_arm_problems(plant.mj_model, plant.drive_armature,
                                          plant.inertia_scale, plant.mass_scale, cfg)
            if problems:
                raise ConfigError(problems)
        elif cfg['model.urdf']:
            plant = cls(cfg['model.urdf'], nominal=model, uncertainty=uncertainty,
                        joints=cfg.joints, log=log, record=record, **scales, **given)
        else:
            plant = cls(urdf_text=cfg['robot_description'], nominal=model,
                        uncertainty=uncertainty, joints=cfg.joints, log=log, record=record,
                        **scales, **given)
        if model_error is not None:
            plant.state = model_error.initial_state(plant.state, plant.n_joints)
        return plant

    def _configure_options(self, mujoco, m):
        """No auto-reset; no contacts without self_collision; no constraint solver unneeded."""
        flags = mujoco.mjtDisableBit
        disabled = flags.mjDSBL_AUTORESET
        if not self.self_collision:
            disabled |= flags.mjDSBL_CONTACT
        if not (self.self_collision or self.joint_limits or np.any(m.dof_frictionloss > 0)):
            disabled |= flags.mjDSBL_CONSTRAINT
        m.opt.disableflags |= disabled

    # ArmPlant's rules, shared: the clamp, the divergence bounds and the integer clock.
    clamp = ArmPlant.clamp
    check_bounds = ArmPlant.check_bounds
    time = ArmPlant.time

    @property
    def state(self):
        """Return (q_1..q_n, qd_1..qd_n), the state after the last step."""
        return self._state

    @state.setter
    def state(self, state):
        n = self.n_joints
        state = tuple(float(x) for x in state)
        if len(state) != 2 * n:
            raise ValueError(f'MujocoPlant: a state of {len(state)} values for {n} joints '
                             '(rule: n positions, then n velocities)')
        d = self.mj_data
        d.qpos[self._qpos] = state[:n]
        d.qvel[self._dofs] = state[n:]
        self._state = state

    @property
    def position(self):
        """Return q, a tuple of n joint angles [rad]."""
        return self._state[:self.n_joints]

    @property
    def velocity(self):
        """Return qdot, a tuple of n joint rates [rad/s]."""
        return self._state[self.n_joints:]

    def step(self, tau, period):
        """
        Apply ``tau`` (clamped, zero-order hold) for ``period`` seconds; returns the state.

        Raises :class:`Diverged` if the state becomes non-finite or exceeds the bounds.
        """
        m, d = self.mj_model, self.mj_data
        substeps = self.substeps
        if period != self.last_period:
            self.last_period, self.last_period_ns = period, int(round(period * 1e9))
            self._h = m.opt.timestep = period / substeps
        h = self._h
        qpos, qvel, qacc, qfrc, ctrl, motor = self._views
        if len(tau) == self.n_joints and -INF < sum(tau) < INF:
            ctrl[:] = tau         # all finite: the motors' ctrlrange is ArmPlant's clamp
        else:
            ctrl[:] = self.clamp(tau)         # non-finite entries become 0, or ValueError
        start = self.time_ns / 1e9
        forward, integrate, force = self._forward, self._integrate, self._force
        arguments = self._integrate_arguments
        start_state = self._state
        direct = self._direct
        d.time = start            # MuJoCo advances it by h per substep
        for i in range(substeps):
            if force is None:
                pass
            elif direct:
                value = force(start + i * h, qpos, qvel)
                if value is not qfrc:
                    qfrc[:] = value
            else:
                qfrc[self._dofs] = force(start + i * h, qpos[self._qpos], qvel[self._dofs])
            forward(m, d)
            if i == 0:
                acceleration = qacc.tolist() if direct else qacc[self._dofs].tolist()
                self.applied = applied = tuple(motor.tolist())
            integrate(m, d, *arguments)
        self.time_ns += self.last_period_ns
        if direct:
            q, w = qpos.tolist(), qvel.tolist()
        else:
            q, w = qpos[self._qpos].tolist(), qvel[self._dofs].tolist()
        self._state = tuple(q + w)
        self._last = (start_state, acceleration, applied)
        if self.record:
            self.steps.append((acceleration, applied))
        self.check_bounds(q, w)
        return self._state

    def lumped_uncertainty(self, q, qdot, qddot, applied):
        """Return F_lumped = M(q) qddot + C(q, qdot) qdot + G(q) - tau_applied (nominal model)."""
        return np.asarray(self._inverse_dynamics(q, qdot, qddot), dtype=float) - \
            np.asarray(applied, dtype=float)

    def last_uncertainty(self):
        """Return F_lumped at the state the last step started from (None before a step)."""
        if self._last is None:
            return None
        state, acceleration, applied = self._last
        n = self.n_joints
        return self.lumped_uncertainty(state[:n], state[n:], acceleration, applied)

    def series_uncertainty(self):
        """
        Return the recorded steps' F_lumped as an uncertainty for sim.simulation.build_series.

        Its ``torque_series(t, q, qdot)`` gives row k the F_lumped of step k (q, qdot the
        state step k started from, as the offline loop logs them).
        """
        return RecordedUncertainty(self)


def _per_joint(key, value, n):
    values = tuple(float(v) for v in np.ravel(value)) if np.ndim(value) == 1 else None
    if values is None or len(values) != n:
        parameter = MujocoPlant.SETTINGS[key]
        raise ConfigError([f"parameter '{parameter}' has {np.size(value)} value(s) for {n} "
                           'joints (rule: one per joint)'])
    return values
