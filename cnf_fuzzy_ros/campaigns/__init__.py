"""Campaigns over many closed-loop runs: batch simulation, tuning, Monte Carlo, scale-out."""
