# The default robustness distribution (config/campaigns/robustness.yaml) without its
# encoder noise: per joint, independent, uniform; inertia +-20 % (M, C), mass +-10 % (G),
# viscous and Coulomb friction +-50 %.  The search distribution of config/tuned.yaml
# (docs/campaigns.md, "Tuning against the default distribution"): white noise on qdot
# makes the torque's total variation a measure of the noise passed through the gains
# (every tick adds |delta tau| of the noise), which no gain set brings under the bound at
# the default noise, so the search judges TV without it and the fresh Monte Carlo of
# the result runs with it.
inertia_scale: {uniform: [0.8, 1.2], per_joint: true}
mass_scale: {uniform: [0.9, 1.1], per_joint: true}
viscous_scale: {uniform: [0.5, 1.5], per_joint: true}
coulomb_scale: {uniform: [0.5, 1.5], per_joint: true}
