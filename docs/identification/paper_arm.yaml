# Nominal drive identified from a bag (docs/identification.md), for the controller's
# model.armature, model.viscous_friction, model.coulomb_friction:
#   cnf_fuzzy_identify out/identify_paper/bags/20261224_083142_cnf_af2 --out docs/identification/paper_arm.yaml --json docs/identification/paper_arm.json --quiet
# bag: out/identify_paper/bags/20261224_083142_cnf_af2; URDF: config/robots/paper_arm.urdf; torque from the effort
# joints, in the order of every list: joint1, joint2
# model (model/identification.py, Eq. (I1)): tau_i = [M(q) qddot + C qdot + G]_i
#   + armature_i qddot_i + viscous_i qdot_i + coulomb_i sgn(qdot_i)
# estimate +- standard error; condition number of the column-scaled regressor (refused above 100); residual:
#   joint1: armature -0.000757994 +- 8.3e-05 kg*m^2, viscous 15.0015 +- 0.00061 N*m*s/rad, coulomb 5.99935 +- 0.00065 N*m
#     condition number 4.37, residual 0.0366 N*m RMS (0.169 % of the torque), 16793 of 20000 samples
#   joint2: armature 0.00116362 +- 0.00025 kg*m^2, viscous 14.984 +- 0.0025 N*m*s/rad, coulomb 6.0095 +- 0.0015 N*m
#     condition number 4.52, residual 0.0706 N*m RMS (0.482 % of the torque), 12889 of 20000 samples
# written as 0, the least the schema allows (>= 0), for the negative estimates of joint1 armature
/**:
  ros__parameters:
    model:
      armature: [0.0, 0.00116362060370764]
      viscous_friction: [15.001472099643367, 14.984014489220264]
      coulomb_friction: [5.9993526961262145, 6.009498097009029]
