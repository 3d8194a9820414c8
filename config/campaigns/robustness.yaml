# Model error of the robustness campaigns (issue 23, "Honest model error"), the default of
# cnf_fuzzy_montecarlo --distribution; every scale drawn per joint, independently,
# uniform (docs/campaigns.md, "The default robustness distribution", gives the reasons):
#   inertia +-20 % (M, C), mass +-10 % (G), viscous and Coulomb friction +-50 %;
#   encoder noise on: 1e-4 rad on q (about two counts of a 16-bit encoder, 2 pi / 2^16 =
#   9.6e-5 rad), 0.01 rad/s on qdot (a drive's filtered difference of it at 1 kHz).
# The former shared-scale distribution is config/campaigns/robustness_shared_scale.yaml.
inertia_scale: {uniform: [0.8, 1.2], per_joint: true}
mass_scale: {uniform: [0.9, 1.1], per_joint: true}
viscous_scale: {uniform: [0.5, 1.5], per_joint: true}
coulomb_scale: {uniform: [0.5, 1.5], per_joint: true}
position_noise: {constant: 1.0e-4}
velocity_noise: {constant: 0.01}
