# config/search_spaces/paper_arm.yaml with the controller left out: the study of the
# Pareto front of nominal against p95 (docs/tuning.md, "The front of nominal against p95")
# tunes cnf_af2 alone (cnf_fuzzy_tune --controller cnf_af2), the controller of
# config/tuned.yaml.  The ranges and their reasons are paper_arm.yaml's.
parameters:
  control.alpha: {low: 1.0, high: 100.0, log: true}
  control.rho_amplitude: {low: 0.1, high: 2000.0, log: true, per_joint: true}
  control.rho_decay: {low: 1.0, high: 200.0, log: true, per_joint: true}
  control.accel_limit: {low: 1.0, high: 1000.0, log: true, per_joint: true}
  control.lyapunov_q: {low: 1.0, high: 1000.0, log: true}
  fuzzy.gamma: {low: 1.0, high: 1000000.0, log: true}
  fuzzy.width: {low: 0.02, high: 1.0, log: true}
  fuzzy.leakage_k1: {low: 0.00001, high: 0.1, log: true}
  fuzzy.theta_max: {low: 10.0, high: 10000.0, log: true}
