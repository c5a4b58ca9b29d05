"""Campaigns: many fits on Dask or a process pool, simulation-based calibration, galleries."""
