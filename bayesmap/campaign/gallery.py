r"""Galleries of real-like spotted stars as campaign tasks (the study of
:mod:`bayesmap.campaign.calibration`).

:func:`gallery_configs` draws reproducible one- and two-spot configurations;
:func:`gallery_tasks` turns them into :class:`~bayesmap.campaign.task.Task` objects of
simulation kind ``"spots"`` (truth expanded to ``L_sim`` above the fit's L), whose records
carry :func:`bayesmap.campaign.calibration.map_checks`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from bayesmap.campaign.calibration import _count
from bayesmap.campaign.task import MODES, Task
from bayesmap.util import validate as _validate

__all__ = ["GALLERY_SAMPLER", "gallery_configs", "gallery_tasks"]

#: the fit's sampler in a gallery: 32 walkers × 1200 steps, burn 300 (τ ≈ 15 at L = 10: ~60 τ kept)
GALLERY_SAMPLER = {"nwalkers": 32, "nsteps": 1200, "burn": 300}


def gallery_configs(n: int, seed: int, *, radius: tuple[float, float] = (0.05, 0.30),
                    snr: tuple[float, float] = (30.0, 300.0), two_spot_fraction: float = 0.5,
                    contrast: tuple[float, float] = (0.4, 0.9)) -> list[dict[str, Any]]:
    """``n`` random spot configurations, reproducible from ``seed``.

    β follows the isotropic prior on [0, π/2) (density cos β); the primary spot's radius is
    uniform in ``radius`` (fractions of R★), its latitude uniform in sin over the latitudes that
    come into view (above β − 90°, and within ±75°), its longitude uniform; SNR is log-uniform
    in ``snr``.  A fraction ``two_spot_fraction`` of stars get a second, smaller spot (radius
    0.4–0.8 of the first, anywhere), so that the darkest feature — the spot whose latitude is
    scored — stays the first one.
    """
    n = _count(n, "n (stars)")
    seed = _validate.degree(seed, "seed")
    for name, (lo, hi), low, high in (("radius", radius, 0.0, 1.0), ("snr", snr, 0.0, np.inf),
                                      ("contrast", contrast, -np.inf, 1.0)):
        if not (np.isfinite(lo) and np.isfinite(hi) and low < lo <= hi and hi <= high):
            raise ValueError(f"expected a {name} range (lo, hi) with {low:g} < lo <= hi "
                             f"<= {high:g}, finite; got ({lo}, {hi})")
    if not 0.0 <= float(two_spot_fraction) <= 1.0:
        raise ValueError(f"expected two_spot_fraction in [0, 1]; got {two_spot_fraction}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        beta = float(np.arcsin(rng.uniform(0.0, 1.0)))
        lo = max(np.degrees(beta) - 90.0 + 15.0, -75.0)
        lat = float(np.degrees(np.arcsin(rng.uniform(np.sin(np.radians(lo)),
                                                     np.sin(np.radians(75.0))))))
        r = float(rng.uniform(*radius))
        spots = [{"radius": r, "lat_deg": lat, "lon_deg": float(rng.uniform(-180, 180)),
                  "contrast": float(rng.uniform(*contrast))}]
        if rng.uniform() < two_spot_fraction:
            spots.append({"radius": max(radius[0], r * float(rng.uniform(0.4, 0.8))),
                          "lat_deg": float(np.degrees(np.arcsin(rng.uniform(-1, 1)))),
                          "lon_deg": float(rng.uniform(-180, 180)),
                          "contrast": float(rng.uniform(*contrast))})
        out.append({"beta": beta, "snr": float(np.exp(rng.uniform(*np.log(snr)))), "spots": spots})
    return out


def gallery_tasks(configs: Sequence[Mapping[str, Any]], *, L: int = 10,
                  modes: Iterable[str] = ("joint",), L_sim: int = 30, n_epochs: int = 100,
                  n_rotations: float = 3.0, smoothing: float = 0.02,
                  sampler: Mapping[str, Any] | None = None, model: Mapping[str, Any] | None = None,
                  band_limited: bool = False, random_signs: bool = False,
                  prefix: str = "g") -> list[Task]:
    """Campaign tasks of a gallery: one per (configuration, mode), kind ``"spots"``.

    ``band_limited`` simulates at the fit's L instead of ``L_sim`` (the control for truncation);
    ``random_signs`` flips the sign of each l >= 1 coefficient at random (the same spectrum, no
    spot: the control for the prior's Gaussianity);
    ``model`` and ``sampler`` are merged over the defaults (``{"L": L, "period": 1}`` and
    :data:`GALLERY_SAMPLER`), e.g. ``sampler={"priors": {"kappa": ...}}``.
    """
    modes = (modes,) if isinstance(modes, str) else tuple(modes)
    bad = [m for m in modes if m not in MODES]
    if bad or not modes or len(set(modes)) != len(modes):
        raise ValueError(f"expected distinct data modes among {MODES}; got {list(modes)}")
    L, L_sim, n_epochs = (_validate.degree(L, "L"), _validate.degree(L_sim, "L_sim"),
                          _count(n_epochs, "n_epochs"))
    if L_sim < L:
        raise ValueError("expected L_sim >= L (the truth above the fit's degree; "
                         f"band_limited=True for L_sim = L); got L_sim = {L_sim} < L = {L}")
    for k, cfg in enumerate(configs):
        missing = [key for key in ("beta", "snr", "spots") if key not in cfg]
        if missing or not cfg.get("spots"):
            raise ValueError(f"configuration {k}: expected keys beta, snr and a non-empty spots "
                             f"list (gallery_configs); missing {missing or ['spots']}")
    tasks = []
    for k, cfg in enumerate(configs):
        for mode in modes:
            sim = {"kind": "spots", "mode": mode, "beta": float(cfg["beta"]),
                   "snr": float(cfg["snr"]), "spots": [dict(s) for s in cfg["spots"]],
                   "L_sim": int(L) if band_limited else int(L_sim), "smoothing": float(smoothing),
                   "n_epochs": int(n_epochs), "n_rotations": float(n_rotations),
                   "random_signs": bool(random_signs)}
            tasks.append(Task(f"{prefix}{k:03d}-{mode}",
                              {"L": int(L), "period": 1.0, **dict(model or {})},
                              {**GALLERY_SAMPLER, **dict(sampler or {})}, simulation=sim,
                              coeff_draws=False))
    return tasks
