# Written by python -m cnf_fuzzy_ros.apps.drive_study (docs/drive_study.md):
# config/ur5e_drive_plant.yaml + config/ur5e_drive_study.yaml
# nominal model: the drive identified from the excitation bag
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
    model:
      armature: [0.10204239826495348, 0.10001191310184897, 0.0999646415605923, 0.019999013584411897, 0.02001319377553841, 0.02000406067969052]
      coulomb_friction: [2.499628083470363, 2.499997483449767, 2.500008644887501, 0.500003308379362, 0.5000024519141032, 0.5000001860291747]
      viscous_friction: [5.0006103350257325, 5.0000114113309655, 4.999964570737101, 0.9999953992363918, 1.0000143160471286, 0.9999996239707178]
    plant:
      armature: [0.1, 0.1, 0.1, 0.02, 0.02, 0.02]
      damping: [5.0, 5.0, 5.0, 1.0, 1.0, 1.0]
      engine: mujoco
      friction_loss: [2.5, 2.5, 2.5, 0.5, 0.5, 0.5]
    uncertainty:
      coulomb: 0.0
      disturbance_amplitude: 0.0
      viscous: 0.0
    watchdog:
      resume_ramp_time: 0.0
      safe_output: gravity
