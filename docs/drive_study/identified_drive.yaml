# Nominal drive identified from a bag (docs/identification.md), for the controller's
# model.armature, model.viscous_friction, model.coulomb_friction:
#   python -m cnf_fuzzy_ros.apps.drive_study (the identification API on the excitation bag)
# bag: WORK/excitation/bags/20261224_151021_cnf_af2; URDF: config/robots/ur5e.urdf; torque from the effort
# joints, in the order of every list: shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint
# model (model/identification.py, Eq. (I1)): tau_i = [M(q) qddot + C qdot + G]_i
#   + armature_i qddot_i + viscous_i qdot_i + coulomb_i sgn(qdot_i)
# estimate +- standard error; condition number of the column-scaled regressor (refused above 100); residual:
#   shoulder_pan_joint: armature 0.102042 +- 9.6e-05 kg*m^2, viscous 5.00061 +- 0.00058 N*m*s/rad, coulomb 2.49963 +- 0.00034 N*m
#     condition number 4.19, residual 0.0206 N*m RMS (0.389 % of the torque), 18100 of 20000 samples
#   shoulder_lift_joint: armature 0.100012 +- 2.2e-06 kg*m^2, viscous 5.00001 +- 1.2e-05 N*m*s/rad, coulomb 2.5 +- 7.1e-06 N*m
#     condition number 4.16, residual 0.000434 N*m RMS (0.0082 % of the torque), 17944 of 20000 samples
#   elbow_joint: armature 0.0999646 +- 1.2e-06 kg*m^2, viscous 4.99996 +- 7.9e-06 N*m*s/rad, coulomb 2.50001 +- 4.7e-06 N*m
#     condition number 4.27, residual 0.000277 N*m RMS (0.00521 % of the torque), 17716 of 20000 samples
#   wrist_1_joint: armature 0.019999 +- 4.5e-07 kg*m^2, viscous 0.999995 +- 2.8e-06 N*m*s/rad, coulomb 0.500003 +- 1.7e-06 N*m
#     condition number 4.32, residual 9.71e-05 N*m RMS (0.00906 % of the torque), 17622 of 20000 samples
#   wrist_2_joint: armature 0.0200132 +- 2.2e-06 kg*m^2, viscous 1.00001 +- 1.6e-05 N*m*s/rad, coulomb 0.500002 +- 9.4e-06 N*m
#     condition number 4.5, residual 0.000514 N*m RMS (0.0482 % of the torque), 16707 of 20000 samples
#   wrist_3_joint: armature 0.0200041 +- 1.3e-08 kg*m^2, viscous 1 +- 9.5e-08 N*m*s/rad, coulomb 0.5 +- 4.3e-08 N*m
#     condition number 4.48, residual 2.11e-06 N*m RMS (0.000226 % of the torque), 13167 of 20000 samples
/**:
  ros__parameters:
    model:
      armature: [0.10204239826495348, 0.10001191310184897, 0.0999646415605923, 0.019999013584411897, 0.02001319377553841, 0.02000406067969052]
      viscous_friction: [5.0006103350257325, 5.0000114113309655, 4.999964570737101, 0.9999953992363918, 1.0000143160471286, 0.9999996239707178]
      coulomb_friction: [2.499628083470363, 2.499997483449767, 2.500008644887501, 0.500003308379362, 0.5000024519141032, 0.5000001860291747]
