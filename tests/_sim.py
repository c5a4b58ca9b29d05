"""Shared simulation helpers for the inference tests (not collected as tests)."""

from __future__ import annotations

import numpy as np

import bayesmap as bm


def spot_data(L: int, beta: float, *, n: int = 60, seed: int = 0, snr: float = 30.0, radius: float = 0.25,
              lat: float = 0.6, lon: float = 0.4, period: float = 1.0, t0: float = 0.0,
              mean_variance: float = bm.prior.DEFAULT_MEAN_VARIANCE):
    """Joint astrometry + photometry of one spot; returns (truth coeffs, astrometry, photometry)."""
    rng = np.random.default_rng(seed)
    a = bm.spot(L, radius, lat, lon)
    t = np.sort(rng.uniform(0.0, 3.0 * period, n))
    A = bm.design_matrix(L, beta, t, period, t0, kind="astrometry")
    F = bm.design_matrix(L, beta, t, period, t0, kind="photometry")
    xa, ya = np.split(A @ a, 2)
    f = F @ a
    sa = np.linalg.norm(xa) / snr
    sp = np.linalg.norm(f - f.mean()) / snr
    ast = bm.AstrometricData(t, xa + sa * rng.standard_normal(n), ya + sa * rng.standard_normal(n), sa)
    pho = bm.PhotometricData(t, f + sp * rng.standard_normal(n), sp)
    return a, ast, pho
