# Search space of cnf_fuzzy_tune for the 6-DOF UR5e (--urdf config/robots/ur5e.urdf).
# The same parameters as paper_arm.yaml, one value for all six joints: per-joint values
# would give 28 dimensions, too many for a short budget.  The any-arm defaults
# (docs/robots.md) lie inside every range.
parameters:
  control.alpha: {low: 1.0, high: 30.0, log: true}
  control.rho_amplitude: {low: 0.1, high: 1000.0, log: true}
  control.rho_decay: {low: 1.0, high: 200.0, log: true}
  control.accel_limit: {low: 10.0, high: 1000.0, log: true}
  control.lyapunov_q: {low: 1.0, high: 1000.0, log: true}
  fuzzy.gamma: {low: 1.0, high: 100000.0, log: true}
  fuzzy.width: {low: 0.02, high: 1.0, log: true}
  fuzzy.leakage_k1: {low: 0.00001, high: 0.1, log: true}
