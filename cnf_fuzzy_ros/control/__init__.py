"""The control law: CNF gains and rho, the fuzzy system, the four controllers."""
