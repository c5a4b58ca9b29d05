r"""Calibration on stars that are not prior draws: the checks of a gallery's fits.

Simulation-based calibration (:mod:`bayesmap.campaign.sbc`) proves the sampler right on data the
model assumes.  Real spots are neither GMRF draws nor band-limited, and there the question
is whether the intervals a user reads still cover the truth.  This module gives

* (in :mod:`bayesmap.campaign.gallery`) ``gallery_configs`` and ``gallery_tasks``: a seeded
  gallery of one- and two-spot stars (radii, latitudes, β, SNR drawn over given ranges),
  simulated at a high degree ``L_sim`` — not band-limited at the fit's L — as campaign tasks
  (:mod:`bayesmap.campaign.runner`);
* :func:`map_checks`: for one finished fit and its truth, whether the 90% intervals of the
  spot latitude and longitude cover the true spot centre, and the fraction of the surface
  (area-weighted) on which the band-limited truth lies within ±z σ of the posterior mean
  map (z = 1.645 for 90%);
* :func:`coverage_table`: the coverage of a set of campaign records, per data mode.

The band-limited truth is the true map's expansion truncated at the fit's L: the part of
the star the model can represent, and what its std map claims to bound.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from scipy.stats import norm

from bayesmap.sphere.harmonics import band_limit, basis, degree_of
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["coverage_table", "grid_beta_interval", "map_checks", "pixel_coverage"]


def pixel_coverage(lat: FloatArray, lon: FloatArray, mean_map: FloatArray, std_map: FloatArray,
                   truth: FloatArray, *, level: float = 0.9, min_lat: float = -np.pi / 2) -> float:
    """Area-weighted fraction of the grid (above ``min_lat``) where |truth − mean| ≤ z σ,
    z = Φ⁻¹((1+level)/2).

    ``truth`` is the band-limited true map as real coefficients ((L+1)² of them); ``mean_map``
    and ``std_map`` are (nlat, nlon) on the grid ``lat``, ``lon`` (radians).
    """
    level = _level(level)
    lat, lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    mean_map, std_map = np.asarray(mean_map, dtype=float), np.asarray(std_map, dtype=float)
    if mean_map.shape != (lat.size, lon.size) or std_map.shape != mean_map.shape:
        raise ValueError("expected mean and std maps of shape (nlat, nlon) = "
                         f"({lat.size}, {lon.size}); got {mean_map.shape} and {std_map.shape}")
    if not np.all(std_map >= 0):
        raise ValueError("expected a std map >= 0 everywhere; it has negative or NaN values")
    if not -np.pi / 2 <= float(min_lat) < np.max(lat):
        raise ValueError(f"expected min_lat in [-pi/2, {np.max(lat):.4f}) (radians); got {min_lat}")
    truth = np.asarray(truth, dtype=float).reshape(-1)
    return _covered_area(lat, basis(degree_of(truth.size), lat[:, None], lon[None, :]) @ truth,
                         mean_map, std_map, level, min_lat)


def _covered_area(lat: FloatArray, truth_map: FloatArray, mean_map: FloatArray, std_map: FloatArray,
                  level: float, min_lat: float) -> float:
    """:func:`pixel_coverage` of checked input, the truth already evaluated on the grid."""
    z = float(norm.ppf(0.5 + level / 2))
    inside = np.abs(truth_map - mean_map) <= z * std_map
    w = np.broadcast_to(np.cos(lat)[:, None] * (lat[:, None] > min_lat), inside.shape)
    return float(np.sum(w * inside) / np.sum(w))


def _count(n: Any, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"expected {name} as an integer >= 1; got {n!r}")
    return int(n)


def _level(level: Any) -> float:
    v = _validate.finite_scalar(level, "level")
    if not 0.0 < v < 1.0:
        raise ValueError("expected a credible level as a fraction in (0, 1), e.g. 0.9; "
                         f"got {level}")
    return v


def map_checks(result: Any, truth: Mapping[str, Any], *, level: float = 0.9, n_samples: int = 200,
               seed: int = 0) -> dict[str, Any]:
    """Spot-location and pixel coverage of one fit against its simulation's truth.

    ``truth`` holds ``coeffs`` (band-limited at the fit's L) and ``spot_lat_deg``,
    ``spot_lon_deg`` (the centre of the scored spot).  Returns the interval and whether it
    covers, for the spot from each draw (:func:`bayesmap.sphere.spots.spot_position`, the
    package's estimate) and from the conditional means alone (``*_centre``, the estimate
    before the map's conditional error was added); the pixel coverage over the whole
    surface and over the latitudes ever visible at the posterior-median β; and the
    area-weighted mean std and |error| of the map.
    """
    from bayesmap.output.summaries import map_posterior, spot_interval

    level = _level(level)
    missing = [k for k in ("coeffs", "spot_lat_deg", "spot_lon_deg") if truth.get(k) is None]
    if missing:
        raise ValueError("expected a truth with coeffs, spot_lat_deg and spot_lon_deg; "
                         f"missing {missing}")
    mp = map_posterior(result, n_samples=_count(n_samples, "n_samples"), seed=seed,
                       nlat=36, nlon=72)
    lat_t, lon_t = float(truth["spot_lat_deg"]), float(truth["spot_lon_deg"])
    out: dict[str, Any] = {}
    for tag, la, lo in (("", mp.spot_lat, mp.spot_lon), ("_centre", mp.centre_lat, mp.centre_lon)):
        iv = spot_interval(la, lo, level)
        m, a, b = iv["spot_lat_deg"]
        lm, l1, l2 = iv["spot_lon_deg"]
        # the interval's unwrapping centre
        c = float(np.degrees(np.angle(np.mean(np.exp(1j * lo)))))
        dl = (lon_t - c + 180.0) % 360.0 - 180.0 + c
        out[f"spot_lat{tag}"] = [m, a, b]
        out[f"spot_lon{tag}"] = [lm, l1, l2]
        out[f"spot_lat_covered{tag}"] = bool(a <= lat_t <= b)
        out[f"spot_lon_covered{tag}"] = bool(l1 <= dl <= l2)
    t = band_limit(truth["coeffs"], int(result.model.L))
    # once, for all three checks
    t_map = basis(int(result.model.L), mp.lat[:, None], mp.lon[None, :]) @ t
    beta_med = float(np.median(mp.params["beta"]))
    out["pixel_coverage"] = _covered_area(mp.lat, t_map, mp.mean_map, mp.std_map, level, -np.pi / 2)
    out["pixel_coverage_visible"] = _covered_area(mp.lat, t_map, mp.mean_map, mp.std_map, level,
                                                  beta_med - np.pi / 2)
    w = np.cos(mp.lat)[:, None] * np.ones_like(mp.mean_map)
    err = np.abs(t_map - mp.mean_map)
    out["map_std"] = float(np.sum(w * mp.std_map) / np.sum(w))
    out["map_abs_error"] = float(np.sum(w * err) / np.sum(w))
    return out


def coverage_table(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Per data mode: number of fits, β coverage, median |Δβ| (rad), spot and pixel coverage."""
    rows: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        if not isinstance(r, Mapping):
            raise TypeError("expected campaign records (dicts, "
                            "bayesmap.campaign.runner.read_records); "
                            f"got {type(r).__name__}")
        if r.get("status") == "done" and "checks" in r and "truth" in r:
            rows.setdefault(str(r.get("mode", "joint")), []).append(r)
    out = {}
    for mode, rs in rows.items():
        beta = [(r["truth"]["beta"], r["stats"]["beta"]) for r in rs]
        ch = [r["checks"] for r in rs]
        out[mode] = {
            "n": len(rs),
            "beta_coverage": float(np.mean([s["q5"] <= b <= s["q95"] for b, s in beta])),
            "beta_abs_error_median": float(np.median([abs(s["median"] - b) for b, s in beta])),
            "beta_width_median": float(np.median([s["q95"] - s["q5"] for _, s in beta])),
            **{k: float(np.mean([c[k] for c in ch])) for k in
               ("spot_lat_covered", "spot_lon_covered", "spot_lat_covered_centre",
                "spot_lon_covered_centre", "pixel_coverage", "pixel_coverage_visible")},
        }
    return out


def grid_beta_interval(result: Any, *, level: float = 0.9,
                       shape: tuple[int, int, int] = (61, 31, 25),
                       margin: float = 1.0) -> tuple[float, float, float]:
    """Median and central ``level`` interval of β from the exact posterior on a grid (the
    sampler's check).

    The free parameters must be (β, log10_lam, kappa), as in the default model.  The grid spans the
    run's draws widened by ``margin`` times their range on each side (clipped to the prior's
    support); the log posterior (prior + exact evidence) is evaluated at every node and
    summed over the hyperparameters.  Independent of emcee: it checks the sampler, not the model.
    """
    from bayesmap.inference.sampling import _Target

    free = tuple(result.space.free)
    if free != ("beta", "log10_lam", "kappa"):
        raise ValueError(f"expected the free parameters ('beta', 'log10_lam', 'kappa'); got {free}")
    x = result.free_samples()
    axes = []
    for j, (name, n) in enumerate(zip(free, shape)):
        lo, hi = float(np.min(x[:, j])), float(np.max(x[:, j]))
        w = hi - lo
        plo, phi = float(result.space.priors[name].lo), float(result.space.priors[name].hi)
        axes.append(np.linspace(max(lo - margin * w, plo), min(hi + margin * w, phi), n))
    B, G, K = np.meshgrid(*axes, indexing="ij")
    target = _Target(result.model, result.space, result.tempering)
    theta = np.stack([B.ravel(), G.ravel(), K.ravel()], axis=-1)
    lp = np.concatenate(
        [target(c) for c in np.array_split(theta, max(1, theta.shape[0] // 512))]
    ).reshape(B.shape)
    p = np.exp(lp - np.max(lp)).sum(axis=(1, 2))
    cdf = np.cumsum(p) / np.sum(p)
    b = axes[0]
    q = np.interp([0.5 * (1 - level), 0.5, 0.5 * (1 + level)], cdf, b)
    return float(q[1]), float(q[0]), float(q[2])
