# Search space of cnf_fuzzy_tune for the paper arm (config/paper.yaml as the base).
# Names are params/schema.py parameters; log: true samples the logarithm (the gains span
# decades); per_joint: true gives each joint its own Optuna parameter (NAME[0], NAME[1]).
# Why these: the paper run's error comes from a low loop gain (alpha) against joint 2's
# friction and from a slow fuzzy adaptation (gamma, width of the sets, leakage k1); its
# rough torque from the rho term chattering at ~1 kHz (rho amplitude and decay, scaled
# by P, i.e. lyapunov_q) and from sat_h (accel_limit).  The joints differ (joint 2 carries
# most of the friction per inertia), so rho and sat_h are per joint.  alpha is one value
# for both joints: only equal gains run in the batch simulator's compiled kernel (per-joint
# gains fall back to single runs, about 50x slower here).  fuzzy.theta_max bounds every
# theta entry, hence |fhat| (the rule weights sum to one): the estimate enters the torque
# outside sat_h, and in the first 0.1 s, with the arm at rest and edot = -1 rad/s, the
# adaptation drives it far past the friction it has to cancel (the torque then sits at
# its limit).  Both new controllers compete (control.controller).  Every range holds the
# paper's value.
parameters:
  control.controller: {choices: [cnf_af1, cnf_af2]}
  control.alpha: {low: 1.0, high: 100.0, log: true}
  control.rho_amplitude: {low: 0.1, high: 2000.0, log: true, per_joint: true}
  control.rho_decay: {low: 1.0, high: 200.0, log: true, per_joint: true}
  control.accel_limit: {low: 1.0, high: 1000.0, log: true, per_joint: true}
  control.lyapunov_q: {low: 1.0, high: 1000.0, log: true}
  fuzzy.gamma: {low: 1.0, high: 1000000.0, log: true}
  fuzzy.width: {low: 0.02, high: 1.0, log: true}
  fuzzy.leakage_k1: {low: 0.00001, high: 0.1, log: true}
  fuzzy.theta_max: {low: 10.0, high: 10000.0, log: true}
