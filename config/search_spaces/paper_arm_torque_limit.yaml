# Search space of cnf_fuzzy_tune for the torque-limit bound on the paper arm
# (config/paper.yaml as the base; docs/tuning.md, "The torque-limit bound").  The widened
# ranges of paper_arm_start.yaml, and two levers that space could not express:
# * control.alpha per joint: the start's catch-up is limited by joint 2's torque (50 N*m
#   against its gravity, friction and joint 1's acceleration through M12), so the joints
#   want different loop gains; unequal gains now run in the batch kernel.
# * fuzzy.theta_initial per entry: theta(0), the paper's own prior of the fuzzy term.
#   At t = 0 the arm is at rest and q_d moves at 1 rad/s, so sum(x) = -2 and one rule
#   fires; its theta(0) sets fhat(0), which enters the torque outside sat_h and can
#   hold back (or add to) the PD's kick before the adaptation has learnt anything.  The
#   range +-100 rad/s^2 covers the friction of Section 3.1 seen as an acceleration
#   (M^-1 F reaches ~80 rad/s^2 on joint 2 at 1 rad/s).  One column for both joints
#   (the paper structure, errata E7).
# Not here: fuzzy.centers (per_entry works for it too, five more dimensions for a TPE
# budget of about a thousand trials), control.rho_form set_point (the n-joint path; its
# e(0) is the error at a set-point change, 0 for this sine at t = 0).
parameters:
  control.controller: {choices: [cnf_af1, cnf_af2]}
  control.alpha: {low: 1.0, high: 300.0, log: true, per_joint: true}
  control.rho_amplitude: {low: 0.01, high: 5000.0, log: true, per_joint: true}
  control.rho_decay: {low: 0.1, high: 500.0, log: true, per_joint: true}
  control.accel_limit: {low: 0.5, high: 2000.0, log: true, per_joint: true}
  control.lyapunov_q: {low: 0.1, high: 10000.0, log: true}
  fuzzy.gamma: {low: 0.1, high: 10000000.0, log: true}
  fuzzy.width: {low: 0.01, high: 3.0, log: true}
  fuzzy.leakage_k1: {low: 0.0000001, high: 1.0, log: true}
  fuzzy.theta_max: {low: 1.0, high: 100000.0, log: true}
  fuzzy.theta_initial: {low: -100.0, high: 100.0, per_entry: true}
