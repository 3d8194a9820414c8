# Widened search space of cnf_fuzzy_tune for the paper arm's start (config/paper.yaml as
# the base): the study that asks how few ticks at the torque limit cnf_af1 / cnf_af2 can
# reach while meeting the other three bounds (docs/tuning.md, "The torque-limit bound").  The same
# parameters as paper_arm.yaml, each range one to two decades wider at both ends: a rho
# that hardly decays (rho_decay 0.1) or hardly acts (rho_amplitude 0.01), a sat_h down to
# 0.5 rad/s^2 (the acceleration command itself then cannot ask for the limit), a slow or
# very fast adaptation (gamma 0.1-1e7), leakage up to 1, |theta| bounded from 1, and one
# alpha up to 300.  Per-joint alpha and rho_form set_point are left out: they leave the
# batch simulator's compiled kernel (about 50x slower), and the set-point rho needs the
# error at a set-point change, which a sine reference does not have.
parameters:
  control.controller: {choices: [cnf_af1, cnf_af2]}
  control.alpha: {low: 1.0, high: 300.0, log: true}
  control.rho_amplitude: {low: 0.01, high: 5000.0, log: true, per_joint: true}
  control.rho_decay: {low: 0.1, high: 500.0, log: true, per_joint: true}
  control.accel_limit: {low: 0.5, high: 2000.0, log: true, per_joint: true}
  control.lyapunov_q: {low: 0.1, high: 10000.0, log: true}
  fuzzy.gamma: {low: 0.1, high: 10000000.0, log: true}
  fuzzy.width: {low: 0.01, high: 3.0, log: true}
  fuzzy.leakage_k1: {low: 0.0000001, high: 1.0, log: true}
  fuzzy.theta_max: {low: 1.0, high: 100000.0, log: true}
