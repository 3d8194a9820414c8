# A tuned configuration -- NOT the paper's. Everything not listed keeps the paper value
# (config/paper.yaml / the schema defaults). Found by a small grid search over
# alpha in {3, 8, 15}, gamma in {20, 200}, rho scale in {1, 0.05} (see README, "Beyond the paper"):
# a 10x faster adaptation and a 20x smaller CNF nonlinear gain rho, which removes the
# discrete-time chatter of the rho term at 1 kHz.
/**:
  ros__parameters:
    fuzzy:
      gamma: 200.0
    control:
      rho_amplitude: [30.0, 75.0]
