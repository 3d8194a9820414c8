# Written by python -m cnf_fuzzy_ros.apps.drive_study (docs/drive_study.md):
# config/ur5e_drive_plant.yaml + config/ur5e_drive_study.yaml
# + the reference.* of config/identification.yaml; the URDF-only model
/**:
  ros__parameters:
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
    plant:
      armature: [0.1, 0.1, 0.1, 0.02, 0.02, 0.02]
      damping: [5.0, 5.0, 5.0, 1.0, 1.0, 1.0]
      engine: mujoco
      friction_loss: [2.5, 2.5, 2.5, 0.5, 0.5, 0.5]
    reference:
      excitation_base_frequency: 0.1
      excitation_harmonics: 5
      excitation_max_acceleration: 10.0
      mode: excitation
    uncertainty:
      coulomb: 0.0
      disturbance_amplitude: 0.0
      viscous: 0.0
    watchdog:
      resume_ramp_time: 0.0
      safe_output: gravity
