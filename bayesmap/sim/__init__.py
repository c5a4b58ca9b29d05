"""Simulated stars and data: spots, GMRF maps, observations, and jitter amplitudes for planning."""
