"""Pure functions of a run's record: metrics, claims, result tolerances."""
