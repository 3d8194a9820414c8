"""Benchmarks of the package: the controller step, runs, DDS, bags and campaigns."""
