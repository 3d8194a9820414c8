"""Studies over many runs: Monte Carlo, tuning, the step study, round-off, scale-out."""
