"""Shared simulation helpers for the inference tests (not collected as tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import bayesmap as bm

CLI_L = 3
CLI_SIM = ["--L", str(CLI_L), "--n-epochs", "30", "--radius", "0.3", "--snr", "40", "--seed", "1"]


def cli_fit_args(d: Path, out: Path, *extra: str, nsteps: int) -> list[str]:
    """``bayesmap fit`` of the files that ``bayesmap simulate ... CLI_SIM`` wrote to ``d``."""
    return ["fit", str(d / "astrometry.csv"), "--photometry", str(d / "photometry.csv"),
            "--L", str(CLI_L), "--period", "1", "--out", str(out), "--nwalkers", "8",
            "--nsteps", str(nsteps), *extra]


def spot_data(L: int, beta: float, *, n: int = 60, seed: int = 0, snr: float = 30.0,
              radius: float = 0.25, lat: float = 0.6, lon: float = 0.4, period: float = 1.0,
              t0: float = 0.0, photocentre: str = "exact"):
    """Joint astrometry + photometry of one spot; returns (truth coeffs, astrometry, photometry).

    ``photocentre`` as in :func:`bayesmap.observe`: "linear" gives data the linear model fits
    exactly (for numerical checks at SNRs where the 1 − F nonlinearity is many σ).
    """
    rng = np.random.default_rng(seed)
    a = bm.spot(L, radius, lat, lon)
    t = np.sort(rng.uniform(0.0, 3.0 * period, n))
    # the one simulator
    ast, pho, _ = bm.observe(a, beta, t, period=period, t0=t0, snr=snr, rng=rng,
                             photocentre=photocentre)
    return a, ast, pho
