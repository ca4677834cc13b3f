"""Experiments: benchmarks, sweeps, reports and their results."""
