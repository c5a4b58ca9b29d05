"""Shared simulation helpers for the inference tests (not collected as tests)."""

from __future__ import annotations

import numpy as np

import bayesmap as bm


def spot_data(L: int, beta: float, *, n: int = 60, seed: int = 0, snr: float = 30.0, radius: float = 0.25,
              lat: float = 0.6, lon: float = 0.4, period: float = 1.0, t0: float = 0.0):
    """Joint astrometry + photometry of one spot; returns (truth coeffs, astrometry, photometry)."""
    rng = np.random.default_rng(seed)
    a = bm.spot(L, radius, lat, lon)
    t = np.sort(rng.uniform(0.0, 3.0 * period, n))
    ast, pho, _ = bm.observe(a, beta, t, period=period, t0=t0, snr=snr, rng=rng)  # the one simulator
    return a, ast, pho
