# The paper's configuration (Section 3.1 with the errata readings of README).
# Generated from cnf_fuzzy_ros/params/schema.py:
#   python -m cnf_fuzzy_ros.apps.parameter_file --write config/paper.yaml
# The same file serves --params-file for every node and --config for cnf_fuzzy_sim.
/**:
  ros__parameters:
    # Joint names, in the order of every per-joint array and of the effort command.  model.source paper: the two joints' names; urdf: a subset of the URDF's actuated joints, or [] for all of them in URDF order; rule: distinct names
    joints: [joint1, joint2]
    # SCHED_FIFO priority (1-99) of the node's threads, as ros2_control's controller_manager sets for its update loop; 0 keeps normal scheduling.  Needs CAP_SYS_NICE or an rtprio limit; without, a warning and normal scheduling; rule: >= 0, <= 99
    thread_priority: 0
    model:
      # paper: the closed-form 2-joint arm of Section 3.1 (model.inertia_*, model.gravity_*); urdf: the arm of model.urdf or robot_description, through Pinocchio; rule: one of paper, urdf
      source: paper
      # model.source urdf: path of the URDF file (empty: robot_description); rule: any
      urdf: ''
    # model.source urdf with no model.urdf: the URDF text, as ros2_control takes it; empty: the node waits for the /robot_description topic; rule: any
    robot_description: ''
    model:
      # M11 = a1 + 2 a3 cos(q2) [kg*m^2]; rule: > 0, finite
      inertia_a1: 3.46
      # M12 = a2 + a3 cos(q2), M22 = a2 [kg*m^2]; rule: > 0, finite
      inertia_a2: 0.96
      # Coupling inertia a3; C uses a3 sin(q2) [kg*m^2]; rule: >= 0, finite
      inertia_a3: 1.2
      # G1 = g1 cos(first angle) + g2 cos(q1 + q2) [N*m]; rule: finite
      gravity_g1: 2.5
      # G2 = g2 cos(q1 + q2) [N*m]; rule: finite
      gravity_g2: 12.0
      # Angle in the first term of G1: q2 as printed (errata E9), q1 (textbook arm); rule: one of q2, q1
      gravity_first_angle: q2
      # C21 = a3 sin(q2) qdot1 (corrected, errata E1) or a3 sin(q2) qdot2 (printed); rule: one of corrected, printed
      coriolis_c21: corrected
      # The controller's nominal drive: rotor inertia reflected to each joint, M_n = M + diag(armature) in Eq. (2) / (5) (Pinocchio model.armature) [kg*m^2]; rule: one value for every joint or one per joint, >= 0, finite
      armature: [0.0, 0.0]
      # The controller's nominal drive: viscous friction b per joint; the law adds + b qdot to cancel the plant's - b qdot (errata E2) [N*m*s/rad]; rule: one value for every joint or one per joint, >= 0, finite
      viscous_friction: [0.0, 0.0]
      # The controller's nominal drive: Coulomb friction c per joint; the law adds + c sgn(qdot), sgn(0) = 0 (errata E2) [N*m]; rule: one value for every joint or one per joint, >= 0, finite
      coulomb_friction: [0.0, 0.0]
    uncertainty:
      # Viscous friction coefficient per joint [N*m*s/rad]; rule: one value for every joint or one per joint, >= 0, finite
      viscous: [15.0, 15.0]
      # Coulomb friction level per joint [N*m]; rule: one value for every joint or one per joint, >= 0, finite
      coulomb: [6.0, 6.0]
      # Amplitude of d(t) = a sin(w t) per joint [N*m]; rule: one value for every joint or one per joint, finite
      disturbance_amplitude: [0.05, 0.1]
      # Angular frequency w of d(t) [rad/s]; rule: >= 0, finite
      disturbance_frequency: 20.0
      # opposing: F = -(viscous + Coulomb) + d (errata E2); printed: F = +(...) + d; rule: one of opposing, printed
      friction_sign: opposing
      # Velocity in joint 2's sgn(): own joint (errata E3) or joint1 (printed); rule: one of own, joint1
      coulomb_velocity: own
    control:
      # Controller: cnf (Eq. 2), af (errata E10), cnf_af1 (Eq. 5 + law 1), cnf_af2 (Eq. 5 + law 2); rule: one of cnf, af, cnf_af1, cnf_af2
      controller: cnf_af2
      # kp = alpha^2 I, kv = 2 alpha I (per joint) [1/s]; rule: one value for every joint or one per joint, > 0, finite
      alpha: 3.0
      # Q of A^T P + P A = -Q on x = [e; edot]: (2n)^2 entries row-major, symmetric positive definite, or one number q for Q = q I; rule: one number, or (2n)^2 entries for n joints, finite
      lyapunov_q: [50.0, 0.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.0, 0.0, 0.0, 50.0]
      # full: P of the whole 2n-state error system; per_joint: one 2x2 P_i per joint (Q may not couple joints).  Both check the residual and P > 0; rule: one of full, per_joint
      lyapunov_solve: full
      # rho_i = amplitude_i exp(-decay_i |edot_i|); rule: one value for every joint or one per joint, >= 0, finite
      rho_amplitude: [600.0, 1500.0]
      # Decay rate of rho_i in |edot_i| [s/rad]; rule: one value for every joint or one per joint, >= 0, finite
      rho_decay: [60.0, 47.0]
      # paper: rho_i = rho_amplitude_i exp(-rho_decay_i |edot_i|) (Section 3.1, errata E13); set_point: rho_i = rho_amplitude_i exp(-rho_error_decay_i |e_i| / |e_i(0)|), e(0) the error when the set point last changed (docs/cnf_design.md); rule: one of paper, set_point
      rho_form: paper
      # control.rho_form set_point: alpha_i of exp(-alpha_i |e_i| / |e_i(0)|); rho starts at rho_amplitude exp(-alpha) and rises to rho_amplitude at the target (our choice, not a paper value); rule: one value for every joint or one per joint, >= 0, finite
      rho_error_decay: 5.0
      # h of sat_h: acceleration command limit per joint (errata E5) [rad/s^2]; rule: one value for every joint or one per joint, > 0, finite
      accel_limit: [47.5, 30.0]
      # u_max of the outer sat: joint torque limit (errata E5); the plant clamps too [N*m]; rule: one value for every joint or one per joint, > 0, finite
      torque_limit: [100.0, 50.0]
      # Simulation or bench only, never on a robot: true accepts a control.torque_limit above a URDF arm's <limit effort>; false (default) refuses it at start, naming the joint and both numbers; rule: any
      allow_torque_limit_above_urdf: false
      # true: use the printed "- kp e - kp e" of Eq. (2) (errata E6); rule: any
      printed_double_kp: false
    fuzzy:
      # paper: 5 rules over all 2n inputs, theta 5 x n (errata E7); per_joint: joint i has its own m x m rules on (e_i, edot_i), theta m^2 x n (errata E12); rule: one of paper, per_joint
      structure: paper
      # Centres of the Gaussian sets NB, NS, ZO, PS, PB (one rule per set) [rad]; rule: 5 entries, finite
      centers: [-0.5235987755982988, -0.2617993877991494, 0.0, 0.2617993877991494, 0.5235987755982988]
      # Width s of mu(x) = exp(-((x - c)/s)^2) [rad]; rule: > 0, finite
      width: 0.1308996938995747
      # theta(0), one entry per rule; every joint column starts here [rad/s^2]; rule: 5 entries, finite
      theta_initial: [-2.0, -1.0, 0.0, 1.0, 2.0]
      # Adaptation gain gamma of Eq. (9) and Eq. (10); rule: > 0, finite
      gamma: 20.0
      # k1 of Eq. (10) (not printed; errata E4); rule: > 0, finite
      leakage_k1: 0.001
      # Sign of the k1 term of Eq. (10): corrected (-, errata E4) or printed (+); rule: one of corrected, printed
      leakage_sign: corrected
      # Safety bound on every theta entry (not in the paper; no paper run reaches it) [rad/s^2]; rule: > 0, finite
      theta_max: 10000.0
      # none: Eq. (9) / (10) at every tick, as the paper; dead_zone: joint i adapts by Eq. (9) / (10) only while its model error |f_i| exceeds fuzzy.dead_zone_i (f = M_n^-1 F, Eq. (1) solved over the last tick with the nominal model), and inside the dead zone theta's column i relaxes to 0 at fuzzy.relaxation_rate; rule: one of none, dead_zone
      modification: none
      # fuzzy.modification dead_zone: the model error |f_i| at or below which joint i does not adapt (in the units of fhat, so one value suits light and heavy joints) [rad/s^2]; rule: one value for every joint or one per joint, >= 0, finite
      dead_zone: [0.1, 0.1]
      # fuzzy.modification dead_zone: time constant of the first-order low-pass of the model error (0: none) [s]; rule: >= 0, finite
      model_error_time_constant: 0.01
      # fuzzy.modification dead_zone: sigma of d(theta_i)/dt = -sigma theta_i inside the dead zone [1/s]; rule: > 0, finite
      relaxation_rate: 20.0
      # none: one fuzzy.gamma for every joint (the paper); inertia: joint i adapts with gamma_i = gamma max_j M_n,jj / M_n,ii (M_n at the first tick), so every joint learns the same torque per unit of error and a light joint's friction, large in rad/s^2, is within reach; rule: one of none, inertia
      scaling: none
      # Projection of theta (not in the paper): every entry of joint i's column within +- projection_bound_i / M_n,ii(q at the first tick), a bound in torque made one in rad/s^2 per joint; 0: none (fuzzy.theta_max only) [N*m]; rule: one value for every joint or one per joint, >= 0, finite
      projection_bound: [0.0, 0.0]
    reference:
      # sine: q_d = offset + amplitude sin(frequency t + phase); step: set point; excitation: a multisine within offset +- amplitude, the velocity limits and reference.excitation_max_acceleration, to record a bag to identify from (model/reference.py, docs/identification.md); rule: one of sine, step, excitation
      mode: sine
      # Sine amplitude per joint (excitation: the bound on |q_d - offset|) [rad]; rule: one value for every joint or one per joint, finite
      amplitude: [1.0, 1.0]
      # Sine angular frequency per joint [rad/s]; rule: one value for every joint or one per joint, >= 0, finite
      frequency: [1.0, 1.0]
      # Sine phase per joint [rad]; rule: one value for every joint or one per joint, finite
      phase: [0.0, 0.0]
      # Sine offset per joint [rad]; rule: one value for every joint or one per joint, finite
      offset: [0.0, 0.0]
      # Set point of the step mode [rad]; rule: one value for every joint or one per joint, finite
      step_target: [1.0, 1.0]
      # reference.mode excitation: base frequency f0; the harmonics are k f0, k = 1 .. excitation_harmonics (period 1 / f0) [Hz]; rule: > 0, finite
      excitation_base_frequency: 0.1
      # reference.mode excitation: number K of harmonics of the base frequency per joint (Schroeder phases, joint i delayed by i / n of the period); rule: >= 1, <= 100
      excitation_harmonics: 5
      # reference.mode excitation: bound on |qddot_d| per joint (keep it below control.accel_limit, the room of sat_h) [rad/s^2]; rule: one value for every joint or one per joint, > 0, finite
      excitation_max_acceleration: [10.0, 10.0]
      # Time of the step; before it q_d = offset [s]; rule: >= 0, finite
      step_time: 0.0
      # Rate of the reference point grid t_j = j / publish_rate (the points of the windows, or one message per point with window_duration 0) [Hz]; rule: > 0, finite
      publish_rate: 1000.0
      # Span of the grid points in one JointTrajectory window (from the point at or before now); 0: single-point streaming, one message per grid point.  Windows must overlap: window_duration >= 2 / window_rate and >= 1 / publish_rate [s]; rule: >= 0, finite
      window_duration: 0.1
      # Windows published per second (simulated time with use_sim_time, else wall time); unused with window_duration 0 [Hz]; rule: > 0, finite
      window_rate: 20.0
    simulation:
      # Control rate: plant step period and controller tick [Hz]; rule: > 0, finite
      control_rate: 1000.0
      # Length of an offline run [s]; rule: > 0, finite
      duration: 20.0
      # realtime: the plant steps on a wall-clock timer at control_rate and the controller's watchdog sends the safe output when inputs stop (for a real robot); lockstep: the plant advances one period only after the command answering its last state arrived (deterministic; the watchdog only reports); rule: one of lockstep, realtime
      mode: realtime
      # lockstep: wall time the plant waits for the answering command before it holds the last command and counts a miss [s]; rule: > 0, finite
      lockstep_timeout: 1.0
      # realtime: once commands came, after this much simulated time without a good one the plant applies zero effort (torque off, as a drive watchdog does) until the next command; 0 holds the last command forever [s]; rule: >= 0, finite
      command_timeout: 0.1
      # lockstep: before t = 0 the plant waits until /joint_states has this many subscribers and the command topic a publisher; rule: >= 1
      wait_for_subscribers: 1
      # lockstep: the first step also waits until ~/internals has this many subscribers (the bringup counts its monitor and recorder, so no step goes unrecorded); rule: >= 0
      wait_for_internals_subscribers: 0
      # realtime: the controller's ~/internals and the plant's ~/uncertainty are published every N-th period (0: not at all), off the control path; lockstep: every period regardless; rule: >= 0
      realtime_diagnostics_decimation: 10
      # /clock ticks per second of simulated time: plant_sim publishes /clock (lockstep, or with use_sim_time) for the states t_k with k mod (control_rate / clock_rate) = 0, and the trajectory generator sends what is due on those ticks (give it the rate of whatever publishes /clock).  Must divide control_rate; a window must reach a clock period past the tick of the next; single points on /clock need a tick per grid point (clock_rate >= reference.publish_rate) [Hz]; rule: > 0, finite
      clock_rate: 100.0
      # The plant does not advance while true (it also holds t = 0 until false); rule: any
      paused: false
      # The plant publishes no state stamped at or after this simulated time (0: runs forever) [s]; rule: >= 0, finite
      stop_time: 0.0
      # RK4 substeps per control period; rule: >= 1
      plant_substeps: 1
      # Plant initial q (errata E8) [rad]; rule: one value for every joint or one per joint, finite
      initial_position: [0.0, 0.0]
      # Plant initial qdot (errata E8) [rad/s]; rule: one value for every joint or one per joint, finite
      initial_velocity: [0.0, 0.0]
      # Offline: the plant runs with zero torque (brakes released, no command yet) for this long, rounded to control periods, before the controller's first tick, which is t = 0 of the run (0: the controller starts with the plant) [s]; rule: >= 0, finite
      command_delay: 0.0
      # |q| beyond this stops a run as diverged [rad]; rule: > 0, finite
      divergence_position: 1000.0
      # |qdot| beyond this stops a run as diverged [rad/s]; rule: > 0, finite
      divergence_velocity: 1000.0
    plant:
      # rk4: the project's plant (sim/plant.py, fixed-step RK4 on Eq. (1)); mujoco: MuJoCo builds the arm from the same URDF (for model.source paper config/robots/paper_arm.urdf) and steps it with F as a generalized force (sim/mujoco_plant.py; pip install -e '.[mujoco]'); rule: one of rk4, mujoco
      engine: rk4
      # plant.engine mujoco: MuJoCo's integrator, one step per control period / simulation.plant_substeps: rk4 (mjINT_RK4), euler (semi-implicit) or implicitfast; rule: one of rk4, euler, implicitfast
      mujoco_integrator: rk4
      # plant.engine mujoco: rotor inertia reflected to each joint, added to the diagonal of M (MuJoCo joint armature) [kg*m^2]; rule: one value for every joint or one per joint, >= 0, finite
      armature: [0.0, 0.0]
      # plant.engine mujoco: viscous joint damping, torque -damping qdot (MuJoCo joint damping), added to the URDF's <dynamics damping> [N*m*s/rad]; rule: one value for every joint or one per joint, >= 0, finite
      damping: [0.0, 0.0]
      # plant.engine mujoco: dry friction of each joint (MuJoCo frictionloss, a soft constraint), added to the URDF's <dynamics friction> [N*m]; rule: one value for every joint or one per joint, >= 0, finite
      friction_loss: [0.0, 0.0]
      # plant.engine mujoco: enforce the URDF's <limit lower upper> as MuJoCo joint limits (false: the joints move freely, as in the rk4 plant); rule: any
      joint_limits: false
      # plant.engine mujoco: contacts between the URDF's <collision> geometries of links that are not parent and child (a mesh with a package:// path is dropped); false: no contacts; rule: any
      self_collision: false
    # Configure and activate at start by itself (true), or wait unconfigured for the lifecycle transitions, as a ros2_control controller waits for its spawner (false; cnf_fuzzy_lifecycle or ros2 lifecycle set); rule: any
    autostart: false
    watchdog:
      # Joint states or reference older than this switch to the safe output [s]; rule: > 0, finite
      timeout: 0.05
      # Output while the watchdog is engaged: zero effort or gravity hold G(q); rule: one of zero, gravity
      safe_output: zero
      # After fresh data returns, blend from the safe output to the law over this [s]; rule: >= 0, finite
      resume_ramp_time: 0.2
    input:
      # QoS reliability of the /joint_states subscription: reliable, as ros2_control's joint_state_broadcaster publishes; best_effort for a driver that publishes sensor-data QoS; rule: one of reliable, best_effort
      joint_states_reliability: reliable
      # Joint states or references beyond this magnitude are rejected [rad, rad/s]; rule: > 0, finite
      plausible_limit: 10000.0
    adaptive:
      # JSON file to load theta-hat from at start and save it to at shutdown (empty: neither); rule: any
      theta_file: ''
      # With adaptive.theta_file: also save theta-hat this often while running, so a killed controller restarts from at most this old a theta (0: only at shutdown) [s]; rule: >= 0, finite
      save_period: 1.0
    metrics:
      # max |e| is taken after this time [s]; rule: >= 0, finite
      error_window_start: 5.0
      # Settling time: last exit of |e| from this band [rad]; rule: > 0, finite
      settling_band: 0.02
