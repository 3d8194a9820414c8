"""
The schema's parameters of a run: the reference, the simulation, the plant engine, safety.

The second part of the one parameter table (params/schema.py joins it after
params/arm_and_law_parameters.py, the order of config/paper.yaml): ``reference.*``,
``simulation.*``, ``plant.*``, the controller node's ``watchdog.*``, ``input.*`` and
``adaptive.*``, and ``metrics.*``.  Each entry is a params.parameter_spec.ParameterSpec.
"""

from cnf_fuzzy_ros.params.parameter_spec import CONTROLLER, ParameterSpec, PLANT, SIM
from cnf_fuzzy_ros.params.parameter_spec import TRAJECTORY

#: The parameters of the reference, the simulation, the plant, safety and metrics, in file order.
RUN = (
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
    ParameterSpec('autostart', False, '',
                  'Configure and activate at start by itself (true), or wait unconfigured '
                  'for the lifecycle transitions, as a ros2_control controller waits for its '
                  'spawner (false; cnf_fuzzy_lifecycle or ros2 lifecycle set)', (CONTROLLER,),
                  read_only=True),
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
