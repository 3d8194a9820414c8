# The UR5e drive study's controller configuration (docs/drive_study.md) -- NOT the
# paper's, and not tuned for this study.  The gains are config/tuned_ur5e.yaml's, found
# by cnf_fuzzy_tune for cnf_af2 on the UR5e (docs/tuning.md; the command is in that
# file's header), copied unchanged (test/unit/test_drive_study.py checks they are equal).
# The any-arm defaults (docs/robots.md: alpha 3 1/s, rho 100) leave the drive's friction
# to a PD action far too soft for a light joint: with them and the drive given, cnf's
# wrists stick at each reversal (docs/drive_study.md).
# fuzzy.modification and fuzzy.scaling stay at none, as the tuner found the gains: the
# inertia scaling would multiply the tuned gamma per joint by max_j M_jj / M_ii.
# No F: the drive of config/ur5e_drive_plant.yaml is all the nominal model misses.
# watchdog: the safe output holds G(q), as a gravity-loaded arm needs.  No activation
# blend (resume_ramp_time 0): the tuned law adapts with gamma ~4000 and no modification,
# and during a 0.2 s blend from the safe output the arm lags the moving sine; the law
# then learns that lag as a bias and unlearns it over seconds (issue 20's "adaptation that
# does no harm").  Measured at the lifecycle merge in the realtime run: RMS e 0.022-0.024
# rad on the wrists with the blend, 0.0004 rad without.  The arm starts on the
# reference, so the law's first torque is near G(q): there is no jolt to blend away.
/**:
  ros__parameters:
    watchdog:
      safe_output: gravity
      resume_ramp_time: 0.0
    control:
      accel_limit: 121.60823917379508
      alpha: 21.847032828198657
      lyapunov_q: 899.0139408221493
      rho_amplitude: 7.016475773571052
      rho_decay: 1.268166128232707
    fuzzy:
      gamma: 4041.84956299179
      leakage_k1: 0.00011071391575197869
      width: 0.8556341381316134
    uncertainty:
      viscous: 0.0
      coulomb: 0.0
      disturbance_amplitude: 0.0
