# The robustness distribution before issue 23 (kept for comparison; the committed records
# made before it name config/campaigns/robustness.yaml): the plant's
# inertia (M and C) within +-20 % of the controller's model, its friction coefficients
# (viscous and Coulomb) within +-50 %, uniform and independent; nothing else differs.
# Read by cnf_fuzzy_montecarlo --distribution (the default) and campaigns.distributions.
inertia_scale: {uniform: [0.8, 1.2]}
viscous_scale: {uniform: [0.5, 1.5]}
coulomb_scale: {uniform: [0.5, 1.5]}
