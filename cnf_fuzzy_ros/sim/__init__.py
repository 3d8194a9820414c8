"""Simulation: plants, references, the offline closed loop, batches of runs."""
