"""
The one parameter schema shared by config/*.yaml, the ROS nodes and the offline simulator.

Every parameter is declared once here, with its default (the paper's value), unit,
description and validation rule.  ``config/paper.yaml`` is generated from this table
(``python -m cnf_fuzzy_ros.apps.parameter_file --write config/paper.yaml``) and a test checks that
the file and the table agree.  The ROS nodes declare their parameters from the same
table, with descriptors carrying the description and ranges.

The file layout is the ROS 2 parameter-file layout (``node: ros__parameters: ...``), so
one file serves ``--params-file`` and ``cnf_fuzzy_sim --config`` alike.
"""

from dataclasses import dataclass
import math
import os

import numpy as np
import yaml

PI = math.pi
#: The repository root when the package runs from its source tree (pip -e, tests).
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: Controller names accepted by ``control.controller`` (see controllers.CONTROLLERS).
CONTROLLER_NAMES = ('cnf', 'af', 'cnf_af1', 'cnf_af2')


class ConfigError(ValueError):
    """A configuration value broke a rule; the message names the parameter and the rule."""

    def __init__(self, problems):
        self.problems = list(problems)
        if len(self.problems) == 1:     # one problem, one line
            super().__init__(f'invalid configuration: {self.problems[0]}')
        else:
            super().__init__('invalid configuration:\n  ' + '\n  '.join(self.problems))


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: its ROS name, default, unit, rule and the nodes that declare it."""

    name: str
    default: object
    unit: str
    description: str
    nodes: tuple
    length: int = 0            # 0: scalar; n > 0: array of exactly n entries
    minimum: float = None
    maximum: float = None
    exclusive_minimum: bool = False
    choices: tuple = None
    integer: bool = False
    read_only: bool = False    # a ROS node refuses changes after start
    #: One value per joint: a number (every joint), one per joint, or [] (unset: the arm's
    #: default).  ``default`` is the paper arm's value, ``any_arm`` that of any other arm
    #: (a number, or a sentence saying how it is derived from the URDF).
    per_joint: bool = False
    any_arm: object = None

    @property
    def kind(self):
        """One of 'bool', 'int', 'float', 'str', 'float[]', 'str[]'."""
        sample = self.default[0] if isinstance(self.default, list) else self.default
        if isinstance(sample, bool):
            base = 'bool'
        elif self.integer:
            base = 'int'
        elif isinstance(sample, str):
            base = 'str'
        else:
            base = 'float'
        return base + ('[]' if self.length or self.per_joint else '')

    def rule(self):
        """Human-readable statement of the validation rule."""
        parts = []
        if self.length:
            parts.append(f'{self.length} entries')
        if self.name == 'joints':
            parts.append('distinct names')
        elif self.name == 'control.lyapunov_q':
            parts.append('one number, or (2n)^2 entries for n joints')
        elif self.per_joint:
            parts.append('one value for every joint or one per joint')
        if self.choices:
            parts.append('one of ' + ', '.join(self.choices))
        if self.minimum is not None:
            parts.append(('> ' if self.exclusive_minimum else '>= ') + f'{self.minimum:g}')
        if self.maximum is not None:
            parts.append(f'<= {self.maximum:g}')
        if self.kind in ('float', 'float[]'):
            parts.append('finite')
        return ', '.join(parts)


PLANT, CONTROLLER, TRAJECTORY, SIM = 'plant_sim', 'cnf_controller', 'trajectory_generator', 'sim'
ALL = (PLANT, CONTROLLER, TRAJECTORY, SIM)
MODEL_USERS = (PLANT, CONTROLLER, SIM)
#: Nodes that need to know the arm (its joints and limits), not only its dynamics.
ARM_USERS = (PLANT, CONTROLLER, TRAJECTORY, SIM)

#: Defaults of the CNF terms for an arm other than the paper's (docs/robots.md says why).
ANY_ARM_RHO_AMPLITUDE = 100.0
ANY_ARM_RHO_DECAY = 50.0
ANY_ARM_ACCEL_LIMIT = 50.0

SCHEMA = (
    ParameterSpec('joints', ['joint1', 'joint2'], '',
                  'Joint names, in the order of every per-joint array and of the effort '
                  "command.  model.source paper: the two joints' names; urdf: a subset of the "
                  "URDF's actuated joints, or [] for all of them in URDF order", ALL,
                  per_joint=True, any_arm="the URDF's actuated joints"),
    ParameterSpec('thread_priority', 0, '',
                  "SCHED_FIFO priority (1-99) of the node's threads, as ros2_control's "
                  'controller_manager sets for its update loop; 0 keeps normal scheduling.  '
                  'Needs CAP_SYS_NICE or an rtprio limit; without, a warning and normal '
                  'scheduling', (PLANT, CONTROLLER), minimum=0, maximum=99, integer=True,
                  read_only=True),
    # Which arm: the paper's closed form, or a URDF through Pinocchio
    ParameterSpec('model.source', 'paper', '',
                  'paper: the closed-form 2-joint arm of Section 3.1 (model.inertia_*, '
                  'model.gravity_*); urdf: the arm of model.urdf or robot_description, through '
                  'Pinocchio', ARM_USERS, choices=('paper', 'urdf'), read_only=True),
    ParameterSpec('model.urdf', '', '',
                  'model.source urdf: path of the URDF file (empty: robot_description)',
                  ARM_USERS, read_only=True),
    ParameterSpec('robot_description', '', '',
                  'model.source urdf with no model.urdf: the URDF text, as ros2_control takes '
                  'it; empty: the node waits for the /robot_description topic',
                  (PLANT, CONTROLLER, TRAJECTORY)),
    # Manipulator model, Section 3.1 (shared by the plant and the controller's nominal model)
    ParameterSpec('model.inertia_a1', 3.46, 'kg*m^2',
                  'M11 = a1 + 2 a3 cos(q2)', MODEL_USERS, minimum=0.0, exclusive_minimum=True),
    ParameterSpec('model.inertia_a2', 0.96, 'kg*m^2',
                  'M12 = a2 + a3 cos(q2), M22 = a2', MODEL_USERS, minimum=0.0,
                  exclusive_minimum=True),
    ParameterSpec('model.inertia_a3', 1.2, 'kg*m^2',
                  'Coupling inertia a3; C uses a3 sin(q2)', MODEL_USERS, minimum=0.0),
    ParameterSpec('model.gravity_g1', 2.5, 'N*m',
                  'G1 = g1 cos(first angle) + g2 cos(q1 + q2)', MODEL_USERS),
    ParameterSpec('model.gravity_g2', 12.0, 'N*m', 'G2 = g2 cos(q1 + q2)', MODEL_USERS),
    ParameterSpec('model.gravity_first_angle', 'q2', '',
                  'Angle in the first term of G1: q2 as printed (errata E9), q1 (textbook arm)',
                  MODEL_USERS, choices=('q2', 'q1')),
    ParameterSpec('model.coriolis_c21', 'corrected', '',
                  'C21 = a3 sin(q2) qdot1 (corrected, errata E1) or a3 sin(q2) qdot2 (printed)',
                  MODEL_USERS, choices=('corrected', 'printed')),
    # The controller's nominal drive (identified by cnf_fuzzy_identify, docs/identification.md;
    # used by the law: model/drive.py, docs/drive_and_adaptation.md)
    ParameterSpec('model.armature', [0.0, 0.0], 'kg*m^2',
                  "The controller's nominal drive: rotor inertia reflected to each joint, "
                  'M_n = M + diag(armature) in Eq. (2) / (5) (Pinocchio model.armature)',
                  MODEL_USERS, minimum=0.0, per_joint=True, any_arm=0.0),
    ParameterSpec('model.viscous_friction', [0.0, 0.0], 'N*m*s/rad',
                  "The controller's nominal drive: viscous friction b per joint; the law "
                  "adds + b qdot to cancel the plant's - b qdot (errata E2)",
                  MODEL_USERS, minimum=0.0, per_joint=True,
                  any_arm="the URDF's <dynamics damping>, else 0"),
    ParameterSpec('model.coulomb_friction', [0.0, 0.0], 'N*m',
                  "The controller's nominal drive: Coulomb friction c per joint; the law "
                  'adds + c sgn(qdot), sgn(0) = 0 (errata E2)',
                  MODEL_USERS, minimum=0.0, per_joint=True,
                  any_arm="the URDF's <dynamics friction>, else 0"),
    # Uncertainty F(q, qdot, t), Section 3.1 with errata E2, E3
    ParameterSpec('uncertainty.viscous', [15.0, 15.0], 'N*m*s/rad',
                  'Viscous friction coefficient per joint', (PLANT, SIM), minimum=0.0,
                  per_joint=True, any_arm='2 /s x M_ii(q(0)), the joint inertia'),
    ParameterSpec('uncertainty.coulomb', [6.0, 6.0], 'N*m',
                  'Coulomb friction level per joint', (PLANT, SIM), minimum=0.0,
                  per_joint=True, any_arm='2 rad/s^2 x M_ii(q(0))'),
    ParameterSpec('uncertainty.disturbance_amplitude', [0.05, 0.1], 'N*m',
                  'Amplitude of d(t) = a sin(w t) per joint', (PLANT, SIM),
                  per_joint=True, any_arm='0.5 rad/s^2 x M_ii(q(0))'),
    ParameterSpec('uncertainty.disturbance_frequency', 20.0, 'rad/s',
                  'Angular frequency w of d(t)', (PLANT, SIM), minimum=0.0),
    ParameterSpec('uncertainty.friction_sign', 'opposing', '',
                  'opposing: F = -(viscous + Coulomb) + d (errata E2); printed: F = +(...) + d',
                  (PLANT, SIM), choices=('opposing', 'printed')),
    ParameterSpec('uncertainty.coulomb_velocity', 'own', '',
                  "Velocity in joint 2's sgn(): own joint (errata E3) or joint1 (printed)",
                  (PLANT, SIM), choices=('own', 'joint1')),
    # CNF law, Eq. (2) and Eq. (5)
    ParameterSpec('control.controller', 'cnf_af2', '',
                  'Controller: cnf (Eq. 2), af (errata E10), cnf_af1 (Eq. 5 + law 1), '
                  'cnf_af2 (Eq. 5 + law 2)', (CONTROLLER, SIM), choices=CONTROLLER_NAMES),
    ParameterSpec('control.alpha', 3.0, '1/s', 'kp = alpha^2 I, kv = 2 alpha I (per joint)',
                  (CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True,
                  per_joint=True, any_arm=3.0),
    ParameterSpec('control.lyapunov_q', [50.0, 0.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.0,
                                         0.0, 0.0, 50.0, 0.0, 0.0, 0.0, 0.0, 50.0], '',
                  'Q of A^T P + P A = -Q on x = [e; edot]: (2n)^2 entries row-major, '
                  'symmetric positive definite, or one number q for Q = q I',
                  (CONTROLLER, SIM), per_joint=True, any_arm=50.0),
    ParameterSpec('control.lyapunov_solve', 'full', '',
                  'full: P of the whole 2n-state error system; per_joint: one 2x2 P_i per '
                  'joint (Q may not couple joints).  Both check the residual and P > 0',
                  (CONTROLLER, SIM), choices=('full', 'per_joint')),
    ParameterSpec('control.rho_amplitude', [600.0, 1500.0], '',
                  'rho_i = amplitude_i exp(-decay_i |edot_i|)', (CONTROLLER, SIM), minimum=0.0,
                  per_joint=True, any_arm=ANY_ARM_RHO_AMPLITUDE),
    ParameterSpec('control.rho_decay', [60.0, 47.0], 's/rad',
                  'Decay rate of rho_i in |edot_i|', (CONTROLLER, SIM), minimum=0.0,
                  per_joint=True, any_arm=ANY_ARM_RHO_DECAY),
    # Set-point rho of the CNF literature (docs/cnf_design.md; not in the paper)
    ParameterSpec('control.rho_form', 'paper', '',
                  'paper: rho_i = rho_amplitude_i exp(-rho_decay_i |edot_i|) (Section 3.1, '
                  'errata E13); set_point: rho_i = rho_amplitude_i exp(-rho_error_decay_i '
                  '|e_i| / |e_i(0)|), e(0) the error when the set point last changed '
                  '(docs/cnf_design.md)', (CONTROLLER, SIM), choices=('paper', 'set_point')),
    ParameterSpec('control.rho_error_decay', 5.0, '',
                  'control.rho_form set_point: alpha_i of exp(-alpha_i |e_i| / |e_i(0)|); '
                  'rho starts at rho_amplitude exp(-alpha) and rises to rho_amplitude at the '
                  'target (our choice, not a paper value)', (CONTROLLER, SIM), minimum=0.0,
                  per_joint=True, any_arm=5.0),
    ParameterSpec('control.accel_limit', [47.5, 30.0], 'rad/s^2',
                  'h of sat_h: acceleration command limit per joint (errata E5)',
                  (CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True,
                  per_joint=True, any_arm=ANY_ARM_ACCEL_LIMIT),
    ParameterSpec('control.torque_limit', [100.0, 50.0], 'N*m',
                  'u_max of the outer sat: joint torque limit (errata E5); the plant clamps too',
                  (PLANT, CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True,
                  per_joint=True, any_arm="the URDF's <limit effort> (required if 0)"),
    ParameterSpec('control.printed_double_kp', False, '',
                  'true: use the printed "- kp e - kp e" of Eq. (2) (errata E6)',
                  (CONTROLLER, SIM)),
    # Fuzzy logic system, Section 1 and 3.1, errata E7
    ParameterSpec('fuzzy.structure', 'paper', '',
                  'paper: 5 rules over all 2n inputs, theta 5 x n (errata E7); per_joint: '
                  'joint i has its own m x m rules on (e_i, edot_i), theta m^2 x n (errata E12)',
                  (CONTROLLER, SIM), choices=('paper', 'per_joint')),
    ParameterSpec('fuzzy.centers', [-PI / 6, -PI / 12, 0.0, PI / 12, PI / 6], 'rad',
                  'Centres of the Gaussian sets NB, NS, ZO, PS, PB (one rule per set)',
                  (CONTROLLER, SIM), length=5),
    ParameterSpec('fuzzy.width', PI / 24, 'rad',
                  'Width s of mu(x) = exp(-((x - c)/s)^2)', (CONTROLLER, SIM), minimum=0.0,
                  exclusive_minimum=True),
    ParameterSpec('fuzzy.theta_initial', [-2.0, -1.0, 0.0, 1.0, 2.0], 'rad/s^2',
                  'theta(0), one entry per rule; every joint column starts here',
                  (CONTROLLER, SIM), length=5),
    ParameterSpec('fuzzy.gamma', 20.0, '', 'Adaptation gain gamma of Eq. (9) and Eq. (10)',
                  (CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True),
    ParameterSpec('fuzzy.leakage_k1', 0.001, '', 'k1 of Eq. (10) (not printed; errata E4)',
                  (CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True),
    ParameterSpec('fuzzy.leakage_sign', 'corrected', '',
                  'Sign of the k1 term of Eq. (10): corrected (-, errata E4) or printed (+)',
                  (CONTROLLER, SIM), choices=('corrected', 'printed')),
    ParameterSpec('fuzzy.theta_max', 1.0e4, 'rad/s^2',
                  'Safety bound on every theta entry (not in the paper; no paper run reaches it)',
                  (CONTROLLER, SIM), minimum=0.0, exclusive_minimum=True),
    # Adaptation that does no harm (issue 20, item 4; not in the paper; off by default;
    # docs/drive_and_adaptation.md)
    ParameterSpec('fuzzy.modification', 'none', '',
                  'none: Eq. (9) / (10) at every tick, as the paper; dead_zone: joint i adapts '
                  'by Eq. (9) / (10) only while its model error |f_i| exceeds '
                  'fuzzy.dead_zone_i (f = M_n^-1 F, Eq. (1) solved over the last tick with '
                  "the nominal model), and inside the dead zone theta's column i relaxes "
                  'to 0 at fuzzy.relaxation_rate', (CONTROLLER, SIM),
                  choices=('none', 'dead_zone')),
    ParameterSpec('fuzzy.dead_zone', [0.1, 0.1], 'rad/s^2',
                  'fuzzy.modification dead_zone: the model error |f_i| at or below which joint '
                  'i does not adapt (in the units of fhat, so one value suits light and '
                  'heavy joints)', (CONTROLLER, SIM), minimum=0.0, per_joint=True,
                  any_arm=0.1),
    ParameterSpec('fuzzy.model_error_time_constant', 0.01, 's',
                  'fuzzy.modification dead_zone: time constant of the first-order low-pass '
                  'of the model error (0: none)', (CONTROLLER, SIM), minimum=0.0),
    ParameterSpec('fuzzy.relaxation_rate', 20.0, '1/s',
                  'fuzzy.modification dead_zone: sigma of d(theta_i)/dt = -sigma theta_i '
                  'inside the dead zone', (CONTROLLER, SIM), minimum=0.0,
                  exclusive_minimum=True),
    ParameterSpec('fuzzy.scaling', 'none', '',
                  'none: one fuzzy.gamma for every joint (the paper); inertia: joint i adapts '
                  'with gamma_i = gamma max_j M_n,jj / M_n,ii (M_n at the first tick), so '
                  'every joint learns the same torque per unit of error and a light '
                  "joint's friction, large in rad/s^2, is within reach", (CONTROLLER, SIM),
                  choices=('none', 'inertia')),
    ParameterSpec('fuzzy.projection_bound', [0.0, 0.0], 'N*m',
                  "Projection of theta (not in the paper): every entry of joint i's column "
                  'within +- projection_bound_i / M_n,ii(q at the first tick), a bound in '
                  'torque made one in rad/s^2 per joint; 0: none (fuzzy.theta_max only)',
                  (CONTROLLER, SIM), minimum=0.0, per_joint=True, any_arm=0.0),
    # Reference, Section 3.1 and errata E8
    ParameterSpec('reference.mode', 'sine', '',
                  'sine: q_d = offset + amplitude sin(frequency t + phase); step: set point; '
                  'excitation: a multisine within offset +- amplitude, the velocity limits '
                  'and reference.excitation_max_acceleration, to record a bag to identify '
                  'from (model/reference.py, docs/identification.md)',
                  (TRAJECTORY, SIM), choices=('sine', 'step', 'excitation')),
    ParameterSpec('reference.amplitude', [1.0, 1.0], 'rad',
                  'Sine amplitude per joint (excitation: the bound on |q_d - offset|)',
                  (TRAJECTORY, SIM), per_joint=True,
                  any_arm='0.5, less where the joint limits leave less room'),
    ParameterSpec('reference.frequency', [1.0, 1.0], 'rad/s', 'Sine angular frequency per joint',
                  (TRAJECTORY, SIM), minimum=0.0, per_joint=True, any_arm=1.0),
    ParameterSpec('reference.phase', [0.0, 0.0], 'rad', 'Sine phase per joint',
                  (TRAJECTORY, SIM), per_joint=True, any_arm=0.0),
    ParameterSpec('reference.offset', [0.0, 0.0], 'rad', 'Sine offset per joint',
                  (TRAJECTORY, SIM), per_joint=True,
                  any_arm='0, or the middle of the joint limits if 0 is not inside them'),
    ParameterSpec('reference.step_target', [1.0, 1.0], 'rad', 'Set point of the step mode',
                  (TRAJECTORY, SIM), per_joint=True, any_arm='offset + amplitude'),
    ParameterSpec('reference.excitation_base_frequency', 0.1, 'Hz',
                  'reference.mode excitation: base frequency f0; the harmonics are k f0, '
                  'k = 1 .. excitation_harmonics (period 1 / f0)', (TRAJECTORY, SIM),
                  minimum=0.0, exclusive_minimum=True),
    ParameterSpec('reference.excitation_harmonics', 5, '',
                  'reference.mode excitation: number K of harmonics of the base frequency '
                  'per joint (Schroeder phases, joint i delayed by i / n of the period)',
                  (TRAJECTORY, SIM), minimum=1, maximum=100, integer=True),
    ParameterSpec('reference.excitation_max_acceleration', [10.0, 10.0], 'rad/s^2',
                  'reference.mode excitation: bound on |qddot_d| per joint (keep it below '
                  'control.accel_limit, the room of sat_h)', (TRAJECTORY, SIM),
                  minimum=0.0, exclusive_minimum=True, per_joint=True, any_arm=10.0),
    ParameterSpec('reference.step_time', 0.0, 's',
                  'Time of the step; before it q_d = offset', (TRAJECTORY, SIM), minimum=0.0),
    ParameterSpec('reference.publish_rate', 1000.0, 'Hz',
                  'Rate of the reference point grid t_j = j / publish_rate (the points of '
                  'the windows, or one message per point with window_duration 0)',
                  (TRAJECTORY,), minimum=0.0, exclusive_minimum=True, read_only=True),
    ParameterSpec('reference.window_duration', 0.1, 's',
                  'Span of the grid points in one JointTrajectory window (from the point at '
                  'or before now); 0: single-point streaming, one message per grid point.  '
                  'Windows must overlap: window_duration >= 2 / window_rate and >= 1 / '
                  'publish_rate', (TRAJECTORY,), minimum=0.0, read_only=True),
    ParameterSpec('reference.window_rate', 20.0, 'Hz',
                  'Windows published per second (simulated time with use_sim_time, else '
                  'wall time); unused with window_duration 0', (TRAJECTORY,), minimum=0.0,
                  exclusive_minimum=True, read_only=True),
    # Simulation
    ParameterSpec('simulation.control_rate', 1000.0, 'Hz',
                  'Control rate: plant step period and controller tick', (PLANT, CONTROLLER, SIM),
                  minimum=0.0, exclusive_minimum=True, read_only=True),
    ParameterSpec('simulation.duration', 20.0, 's', 'Length of an offline run', (SIM,),
                  minimum=0.0, exclusive_minimum=True),
    # realtime is the safe default: only there does the controller's watchdog act (a
    # real driver does not wait for the controller); simulations ask for lockstep
    ParameterSpec('simulation.mode', 'realtime', '',
                  'realtime: the plant steps on a wall-clock timer at control_rate and the '
                  "controller's watchdog sends the safe output when inputs stop (for a real "
                  'robot); lockstep: the plant advances one period only after the command '
                  'answering its last state arrived (deterministic; the watchdog only '
                  'reports)', (PLANT, CONTROLLER),
                  choices=('lockstep', 'realtime'), read_only=True),
    ParameterSpec('simulation.lockstep_timeout', 1.0, 's',
                  'lockstep: wall time the plant waits for the answering command before it '
                  'holds the last command and counts a miss', (PLANT,), minimum=0.0,
                  exclusive_minimum=True),
    ParameterSpec('simulation.command_timeout', 0.1, 's',
                  'realtime: once commands came, after this much simulated time without a '
                  'good one the plant applies zero effort (torque off, as a drive watchdog '
                  'does) until the next command; 0 holds the last command forever', (PLANT,),
                  minimum=0.0),
    ParameterSpec('simulation.wait_for_subscribers', 1, '',
                  'lockstep: before t = 0 the plant waits until /joint_states has this many '
                  'subscribers and the command topic a publisher', (PLANT,), minimum=1,
                  integer=True),
    ParameterSpec('simulation.wait_for_internals_subscribers', 0, '',
                  'lockstep: the first step also waits until ~/internals has this many '
                  'subscribers (the bringup counts its monitor and recorder, so no step '
                  'goes unrecorded)', (CONTROLLER,), minimum=0, integer=True,
                  read_only=True),
    ParameterSpec('simulation.realtime_diagnostics_decimation', 10, '',
                  "realtime: the controller's ~/internals and the plant's ~/uncertainty are "
                  'published every N-th period (0: not at all), off the control path; '
                  'lockstep: every period regardless', (PLANT, CONTROLLER), minimum=0,
                  integer=True, read_only=True),
    # Gazebo publishes /clock at its publish_rate (default 10 Hz), not at the physics rate
    ParameterSpec('simulation.clock_rate', 100.0, 'Hz',
                  '/clock ticks per second of simulated time: plant_sim publishes /clock '
                  '(lockstep, or with use_sim_time) for the states t_k with k mod '
                  '(control_rate / clock_rate) = 0, and the trajectory generator sends what '
                  'is due on those ticks (give it the rate of whatever publishes /clock).  '
                  'Must divide control_rate; a window must reach a clock period past the '
                  'tick of the next; single points on /clock need a tick per grid point '
                  '(clock_rate >= reference.publish_rate)', (PLANT, TRAJECTORY),
                  minimum=0.0, exclusive_minimum=True, read_only=True),
    ParameterSpec('simulation.paused', False, '',
                  'The plant does not advance while true (it also holds t = 0 until false)',
                  (PLANT,)),
    ParameterSpec('simulation.stop_time', 0.0, 's',
                  'The plant publishes no state stamped at or after this simulated time '
                  '(0: runs forever)', (PLANT,), minimum=0.0),
    ParameterSpec('simulation.plant_substeps', 1, '',
                  'RK4 substeps per control period', (PLANT, SIM), minimum=1, integer=True),
    ParameterSpec('simulation.initial_position', [0.0, 0.0], 'rad',
                  'Plant initial q (errata E8)', (PLANT, SIM), per_joint=True,
                  any_arm='q_d(0), the reference at t = 0'),
    ParameterSpec('simulation.initial_velocity', [0.0, 0.0], 'rad/s',
                  'Plant initial qdot (errata E8)', (PLANT, SIM), per_joint=True, any_arm=0.0),
    ParameterSpec('simulation.command_delay', 0.0, 's',
                  'Offline: the plant runs with zero torque (brakes released, no command yet) '
                  "for this long, rounded to control periods, before the controller's first "
                  'tick, which is t = 0 of the run (0: the controller starts with the plant)',
                  (SIM,), minimum=0.0),
    ParameterSpec('simulation.divergence_position', 1000.0, 'rad',
                  '|q| beyond this stops a run as diverged', (PLANT, SIM), minimum=0.0,
                  exclusive_minimum=True),
    ParameterSpec('simulation.divergence_velocity', 1000.0, 'rad/s',
                  '|qdot| beyond this stops a run as diverged', (PLANT, SIM), minimum=0.0,
                  exclusive_minimum=True),
    # The plant's engine: the project's RK4 plant or MuJoCo (docs/mujoco.md)
    ParameterSpec('plant.engine', 'rk4', '',
                  "rk4: the project's plant (sim/plant.py, fixed-step RK4 on Eq. (1)); "
                  'mujoco: MuJoCo builds the arm from the same URDF (for model.source paper '
                  'config/robots/paper_arm.urdf) and steps it with F as a generalized force '
                  "(sim/mujoco_plant.py; pip install -e '.[mujoco]')", (PLANT, SIM),
                  choices=('rk4', 'mujoco'), read_only=True),
    ParameterSpec('plant.mujoco_integrator', 'rk4', '',
                  "plant.engine mujoco: MuJoCo's integrator, one step per control period / "
                  'simulation.plant_substeps: rk4 (mjINT_RK4), euler (semi-implicit) or '
                  'implicitfast', (PLANT, SIM), choices=('rk4', 'euler', 'implicitfast'),
                  read_only=True),
    ParameterSpec('plant.armature', [0.0, 0.0], 'kg*m^2',
                  'plant.engine mujoco: rotor inertia reflected to each joint, added to the '
                  'diagonal of M (MuJoCo joint armature)', (PLANT, SIM), minimum=0.0,
                  per_joint=True, any_arm=0.0),
    ParameterSpec('plant.damping', [0.0, 0.0], 'N*m*s/rad',
                  'plant.engine mujoco: viscous joint damping, torque -damping qdot (MuJoCo '
                  "joint damping), added to the URDF's <dynamics damping>", (PLANT, SIM),
                  minimum=0.0, per_joint=True, any_arm=0.0),
    ParameterSpec('plant.friction_loss', [0.0, 0.0], 'N*m',
                  'plant.engine mujoco: dry friction of each joint (MuJoCo frictionloss, a '
                  "soft constraint), added to the URDF's <dynamics friction>", (PLANT, SIM),
                  minimum=0.0, per_joint=True, any_arm=0.0),
    ParameterSpec('plant.joint_limits', False, '',
                  "plant.engine mujoco: enforce the URDF's <limit lower upper> as MuJoCo joint "
                  'limits (false: the joints move freely, as in the rk4 plant)', (PLANT, SIM),
                  read_only=True),
    ParameterSpec('plant.self_collision', False, '',
                  "plant.engine mujoco: contacts between the URDF's <collision> geometries of "
                  'links that are not parent and child (a mesh with a package:// path is '
                  'dropped); false: no contacts', (PLANT, SIM), read_only=True),
    # Real-robot safety of the controller node (not in the paper)
    ParameterSpec('watchdog.timeout', 0.05, 's',
                  'Joint states or reference older than this switch to the safe output',
                  (CONTROLLER,), minimum=0.0, exclusive_minimum=True),
    ParameterSpec('watchdog.safe_output', 'zero', '',
                  'Output while the watchdog is engaged: zero effort or gravity hold G(q)',
                  (CONTROLLER,), choices=('zero', 'gravity')),
    ParameterSpec('watchdog.resume_ramp_time', 0.2, 's',
                  'After fresh data returns, blend from the safe output to the law over this',
                  (CONTROLLER,), minimum=0.0),
    ParameterSpec('input.joint_states_reliability', 'reliable', '',
                  'QoS reliability of the /joint_states subscription: reliable, as '
                  "ros2_control's joint_state_broadcaster publishes; best_effort for a "
                  'driver that publishes sensor-data QoS', (CONTROLLER,),
                  choices=('reliable', 'best_effort'), read_only=True),
    ParameterSpec('input.plausible_limit', 1.0e4, 'rad, rad/s',
                  'Joint states or references beyond this magnitude are rejected',
                  (CONTROLLER,), minimum=0.0, exclusive_minimum=True),
    ParameterSpec('adaptive.theta_file', '', '',
                  'JSON file to load theta-hat from at start and save it to at shutdown '
                  '(empty: neither)', (CONTROLLER,)),
    ParameterSpec('adaptive.save_period', 1.0, 's',
                  'With adaptive.theta_file: also save theta-hat this often while running, so '
                  'a killed controller restarts from at most this old a theta (0: only at '
                  'shutdown)', (CONTROLLER,), minimum=0.0),
    # Metrics
    ParameterSpec('metrics.error_window_start', 5.0, 's',
                  'max |e| is taken after this time', (SIM,), minimum=0.0),
    ParameterSpec('metrics.settling_band', 0.02, 'rad',
                  'Settling time: last exit of |e| from this band', (SIM,), minimum=0.0,
                  exclusive_minimum=True),
)

SPECS = {spec.name: spec for spec in SCHEMA}


def defaults():
    """Return the paper arm's values as a flat ``{name: value}`` dict (fresh copies)."""
    return {s.name: (list(s.default) if isinstance(s.default, list)
                     else [s.default] * 2 if s.per_joint else s.default) for s in SCHEMA}


def specs_for(node):
    """Return the specs a given node declares (``node`` is one of the node names or 'sim')."""
    return [s for s in SCHEMA if node in s.nodes]


def _check_scalar(spec, value, where):
    kind = spec.kind.rstrip('[]')
    if kind == 'bool':
        if not isinstance(value, bool):
            return f'{where} = {value!r}: must be true or false'
        return None
    if kind == 'str':
        if not isinstance(value, str):
            return f'{where} = {value!r}: must be a string'
        if spec.choices and value not in spec.choices:
            return f'{where} = {value!r}: must be one of {", ".join(spec.choices)}'
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return f'{where} = {value!r}: must be a number'
    if kind == 'int' and int(value) != value:
        return f'{where} = {value!r}: must be an integer'
    if not math.isfinite(value):
        return f'{where} = {value!r}: must be finite (not NaN or inf)'
    if spec.minimum is not None:
        if spec.exclusive_minimum and not value > spec.minimum:
            return f'{where} = {value!r}: must be > {spec.minimum:g}'
        if not spec.exclusive_minimum and not value >= spec.minimum:
            return f'{where} = {value!r}: must be >= {spec.minimum:g}'
    if spec.maximum is not None and not value <= spec.maximum:
        return f'{where} = {value!r}: must be <= {spec.maximum:g}'
    return None


def check_value(name, value):
    """Return a problem message for one parameter value, or None if it is valid."""
    spec = SPECS.get(name)
    if spec is None:
        return f"unknown parameter '{name}'"
    where = f"parameter '{name}'"
    if spec.per_joint:
        if value is None:
            return None
        if spec.kind == 'float[]' and not isinstance(value, (str, bytes, list, tuple)) \
                and not hasattr(value, '__len__'):
            return _check_scalar(spec, value, where)
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            return (f'{where} = {value!r}: must be a number or a list of one per joint'
                    if spec.kind == 'float[]' else f'{where} = {value!r}: must be a list')
        for i, item in enumerate(value):
            problem = _check_scalar(spec, item, f'{where}[{i}]')
            if problem:
                return problem
        return None
    if spec.length:
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            return f'{where} = {value!r}: must be a list of {spec.length} entries'
        if len(value) != spec.length:
            return f'{where} has {len(value)} entries: must have {spec.length}'
        for i, item in enumerate(value):
            problem = _check_scalar(spec, item, f'{where}[{i}]')
            if problem:
                return problem
        return None
    return _check_scalar(spec, value, where)


def _normalise(spec, value):
    if value is None:
        return None
    if spec.per_joint and not hasattr(value, '__len__'):
        return _normalise_item(spec, value)
    if spec.length or spec.per_joint:
        return [_normalise_item(spec, v) for v in value]
    return _normalise_item(spec, value)


def _normalise_item(spec, value):
    kind = spec.kind.rstrip('[]')
    if kind == 'float':
        return float(value)
    if kind == 'int':
        return int(value)
    return value


def cross_check(values, given=None):
    """
    Rules that involve more than one parameter, before the arm is known; returns problems.

    ``given``: the names set by the caller (a node's declared parameters, a file's), for
    the rules between parameters of different nodes; None: every name.
    """
    problems = []
    joints = values['joints'] or []
    if len(set(joints)) != len(joints) or not all(joints):
        problems.append("parameter 'joints': names must be distinct and non-empty")
    if values['model.source'] == 'paper':
        a1, a2, a3 = (values[f'model.inertia_a{i}'] for i in (1, 2, 3))
        # det M = a1 a2 - a2^2 - a3^2 cos^2(q2) must stay > 0 for every q2
        if a1 * a2 - a2 * a2 - a3 * a3 <= 0.0:
            problems.append("parameters 'model.inertia_a1..a3': M(q) must be positive "
                            'definite for all q (need a1 a2 - a2^2 - a3^2 > 0)')
    problems.extend(clock_problems(values, given))
    problems.extend(window_problems(values, given))
    problems.extend(engine_problems(values))
    return problems


#: Parameters that only plant.engine mujoco models (sim/mujoco_plant.py).
MUJOCO_ONLY = ('plant.armature', 'plant.damping', 'plant.friction_loss', 'plant.joint_limits',
               'plant.self_collision', 'plant.mujoco_integrator')


def engine_problems(values):
    """Return the problems of MuJoCo-only parameters off their defaults with plant.engine rk4."""
    if values.get('plant.engine', 'rk4') != 'rk4':
        return []
    problems = []
    for name in MUJOCO_ONLY:
        value = values.get(name)
        spec = SPECS[name]
        if value is None or value == spec.default or (
                spec.per_joint and not any(float(v) for v in np.ravel(value))):
            continue
        problems.append(f"parameter '{name}' = {value!r}: the rk4 plant does not model it "
                        '(rule: its default with plant.engine rk4; or plant.engine: mujoco)')
    return problems


def clock_decimation(control_rate, clock_rate):
    """Return the control periods from one /clock tick to the next (control / clock rate)."""
    return max(1, int(round(control_rate / clock_rate)))


def _both_given(given, *names):
    return given is None or all(name in given for name in names)


def clock_problems(values, given=None):
    """
    Return the problems of simulation.clock_rate: its ticks lie on the control grid.

    control_rate / clock_rate must be a whole number >= 1, so that /clock goes out every
    N-th period.  Checked where both rates are given (plant_sim declares both; a file
    may set both): a node that takes only one of them does not refuse the other's default.
    """
    if not _both_given(given, 'simulation.clock_rate', 'simulation.control_rate'):
        return []
    clock, control = values['simulation.clock_rate'], values['simulation.control_rate']
    ratio = control / clock
    if round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio:
        return []
    return [f"parameter 'simulation.clock_rate' = {clock:g}: /clock ticks on the control "
            f'grid, need simulation.control_rate / clock_rate (= {ratio:.4g}) a whole '
            f'number >= 1 (control_rate {control:g} Hz)']


def single_point_clock_problems(values):
    """
    Return the problems of single-point streaming on /clock (the generator on sim time).

    With reference.window_duration 0 a message holds one point, and the points due at a
    clock tick go out at that tick: a tick per grid point, so that a lockstep controller
    has its point before the plant publishes the next state, one message at a time.
    Fewer ticks would send the points of each tick as one burst, more than a keep-last-10
    subscriber (the controller's) holds when it is busy: the oldest would be dropped.
    """
    clock, grid = values['simulation.clock_rate'], values['reference.publish_rate']
    if values['reference.window_duration'] > 0 or clock >= grid * (1.0 - 1e-9):
        return []
    return [f"parameter 'simulation.clock_rate' = {clock:g}: single points "
            '(reference.window_duration 0) on /clock need a tick per grid point, need '
            f'clock_rate >= reference.publish_rate = {grid:g} Hz (for plant_sim and '
            f'trajectory_generator alike; or windows)']


def window_step(values, given=None):
    """
    Return the simulated time from one window to the next [s] on a /clock of clock_rate.

    A window goes out at the first clock tick at or after the last one's time plus
    1 / window_rate: the window period rounded up to the clock period (where
    simulation.clock_rate is given with the windows, else the window period itself).
    """
    period = 1.0 / values['reference.window_rate']
    if not _both_given(given, 'simulation.clock_rate', 'reference.window_duration',
                       'reference.window_rate'):
        return period
    clock = values['simulation.clock_rate']
    return math.ceil(period * clock - 1e-9) / clock


def window_problems(values, given=None):
    """
    Return the problems of the reference windows: they must overlap.

    With reference.window_duration > 0 every window holds at least two grid points
    (window_duration >= 1 / publish_rate), and every grid time lies in at least two
    windows (window_duration >= 2 / window_rate), so one late window leaves the
    controller with points to go on.  On /clock (where simulation.clock_rate is given
    with the windows) a window also reaches a clock period past the next one's tick
    (window_duration >= :func:`window_step` + 1 / clock_rate), so the points never run
    out before the next window (a lockstep step waits for its point).
    """
    duration = values['reference.window_duration']
    if not duration > 0:
        return []
    rate, grid = values['reference.window_rate'], values['reference.publish_rate']
    step = window_step(values, given)
    reach = step + 1.0 / values['simulation.clock_rate'] if step > 1.0 / rate * (
        1.0 + 1e-9) else 0.0
    problems = []
    if duration < reach * (1.0 - 1e-9) and reach > 2.0 / rate:
        problems.append(f"parameter 'reference.window_duration' = {duration:g}: windows must "
                        f'overlap, need window_duration >= a window step plus a clock period '
                        f'= {reach:g} s (a step: 1 / reference.window_rate = {1.0 / rate:g} s '
                        f'rounded up to the /clock period 1 / simulation.clock_rate = '
                        f"{1.0 / values['simulation.clock_rate']:g} s; or 0 for single "
                        f'points)')
    elif duration * rate < 2.0 - 1e-9:
        problems.append(f"parameter 'reference.window_duration' = {duration:g}: windows must "
                        f'overlap, need window_duration >= 2 / reference.window_rate '
                        f'= {2.0 / rate:g} s (or 0 for single points)')
    if duration * grid < 1.0 - 1e-9:
        problems.append(f"parameter 'reference.window_duration' = {duration:g}: a window "
                        f'needs two grid points, need window_duration >= 1 / '
                        f'reference.publish_rate = {1.0 / grid:g} s')
    return problems


class Config(dict):
    """
    A validated flat ``{name: value}`` mapping of every schema parameter, for one arm.

    Every per-joint value has one entry per joint of :attr:`joints`; :attr:`arm` is the
    robot_model.Arm (its dynamics model, joints and limits).
    """

    def __init__(self, values, arm=None):
        super().__init__(values)
        self.arm = arm

    def array(self, name):
        return np.asarray(self[name], dtype=float)

    @property
    def dt(self):
        return 1.0 / self['simulation.control_rate']

    @property
    def joints(self):
        return tuple(self['joints'])

    @property
    def n_joints(self):
        return len(self['joints'])

    @property
    def model(self):
        """Return the arm's dynamics model: TwoLinkArm (model.source paper) or UrdfArm."""
        return self.arm.model


def checked_values(overrides=None, strict=True):
    """
    Merge ``overrides`` onto the defaults and check them; return the flat values.

    Every value is checked against its rule, then the rules between parameters.
    Per-joint values left unset stay None: the arm gives them
    (model.robot_model.make_config, which resolves the arm and returns the
    :class:`Config`).  Raises :class:`ConfigError` listing every problem; an unknown
    name is a problem when ``strict``.
    """
    values = {s.name: None if s.per_joint else s.default for s in SCHEMA}
    values.update({name: list(value) for name, value in values.items()
                   if isinstance(value, list)})
    problems = []
    for name, value in (overrides or {}).items():
        problem = check_value(name, value)
        if problem:
            if name in SPECS or strict:
                problems.append(problem)
            continue
        values[name] = _normalise(SPECS[name], value)
    if not problems:
        problems.extend(cross_check(values, set(overrides or {})))
    if problems:
        raise ConfigError(problems)
    return values


def _flatten(tree, prefix=''):
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_parameter_file(path, node=None):
    """
    Read a ROS 2 parameter file into a flat ``{name: value}`` dict.

    Sections ``/**`` and, if given, ``node`` (or ``/node``) are merged, node last.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise ConfigError([f'cannot read parameter file {path}: {error.strerror}']) from None
    except yaml.YAMLError as error:
        raise ConfigError([f'parameter file {path} is not valid YAML: {error}']) from None
    if not isinstance(document, dict):
        raise ConfigError([f'parameter file {path}: expected "node_name: ros__parameters: ..."'])
    flat = {}
    wanted = ['/**'] + ([node, '/' + node] if node else [])
    for section in wanted:
        body = document.get(section)
        if body is None:
            continue
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ConfigError([f'parameter file {path}: section {section!r} '
                               'has no ros__parameters'])
        flat.update(_flatten(body['ros__parameters'] or {}))
    if not flat and not any(s in document for s in wanted):
        raise ConfigError([f"parameter file {path}: no '/**' section"
                           + (f" and no '{node}' section" if node else '')])
    return flat


def yaml_value(value):
    """Return ``value`` as the parameter files write it (YAML flow style)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, list):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    return repr(float(value)) if isinstance(value, float) else str(value)


def render_parameter_file():
    """Return the text of config/paper.yaml: every parameter, its unit and rule."""
    lines = [
        "# The paper's configuration (Section 3.1 with the errata readings of README).",
        '# Generated from cnf_fuzzy_ros/params/schema.py:',
        '#   python -m cnf_fuzzy_ros.apps.parameter_file --write config/paper.yaml',
        '# The same file serves --params-file for every node and --config for cnf_fuzzy_sim.',
        '/**:',
        '  ros__parameters:',
    ]
    group = None
    for spec in SCHEMA:
        head, _, leaf = spec.name.rpartition('.')
        if head != group:
            group = head
            if head:
                lines.append(f'    {head}:')
        indent = '      ' if head else '    '
        unit = f' [{spec.unit}]' if spec.unit else ''
        lines.append(f'{indent}# {spec.description}{unit}; rule: {spec.rule() or "any"}')
        lines.append(f'{indent}{leaf}: {yaml_value(spec.default)}')
    return '\n'.join(lines) + '\n'


def shipped_file(*parts, option=None):
    """
    Return a file the package ships under config/: the source tree's, else share/'s.

    ``parts`` are the path below the repository root (``'config', 'paper.yaml'``).  A
    source checkout finds it next to the package; a colcon or pip install under
    share/cnf_fuzzy_ros.  Neither: ConfigError, which names ``option`` to pass instead.
    """
    source = os.path.join(SOURCE_ROOT, *parts)
    if os.path.isfile(source):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        share = os.path.join(get_package_share_directory('cnf_fuzzy_ros'), *parts)
    except (ImportError, LookupError, OSError, ValueError):
        share = None
    if share and os.path.isfile(share):
        return share
    hint = f'; pass {option}' if option else ''
    raise ConfigError([f"no {'/'.join(parts)} next to the package or in its share "
                       f'directory{hint}'])


#: The UR5e's URDF among config/robots/ (the 6-joint arm of the benchmarks and docs).
UR5E_URDF = 'ur5e.urdf'


def robot_file(name):
    """Return config/robots/``name``, a URDF the package ships (see :func:`shipped_file`)."""
    return shipped_file('config', 'robots', name)


def default_config():
    """Return config/paper.yaml (see :func:`shipped_file`)."""
    return shipped_file('config', 'paper.yaml', option='--config')
