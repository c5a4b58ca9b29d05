"""Benchmark: the evidence with a Keplerian orbit marginalised, against the same model without.

Usage::

    python benchmarks/bench_orbits.py [--quick] [--out benchmarks/output/orbits.json]

Gaia-like along-scan data (``bm.gaia_scan_law``) with the five nuisances, L = 5, 32 walkers
in one vectorised call, at N = 700 (a Gaia DR4 source) and N = 10⁴ CCD values:

* no planet: the fixed-period fast path;
* one planet: each walker its own (P, e, M₀), the four Thiele–Innes columns augmenting the
  Gram per walker (:mod:`bayesmap.model.engine`);
* the Kepler solve alone for the same batch (the columns' O(N) part);
* the evidence periodogram that starts the sampler (``bm.orbit_modes``: the circular
  periodogram over the prior's frequencies, then 4 peaks refined on 7 × 7 × 24 points).

Figures of merit, in the same run: planet ÷ no planet per call, at each N; the
periodogram's cost per grid point ÷ one walker's planet evaluation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import bayesmap as bm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_forward import best_time


def _data(n: int, rng: np.random.Generator) -> bm.AlongScanData:
    pairs = max(1, n // 20)  # ~10 CCD values per transit, two transits a pair
    t, psi, fpar = bm.gaia_scan_law(n_pairs=pairs, rng=rng)
    t = np.repeat(t, 10) + np.tile(np.arange(10) * 5e-5, t.size)
    psi, fpar = np.repeat(psi, 10), np.repeat(fpar, 10)
    keep = np.sort(rng.choice(t.size, min(n, t.size), replace=False))
    t, psi, fpar = t[keep], psi[keep], fpar[keep]
    w = 0.3 * bm.design_matrix(5, 0.6, t, period=3.1, kind="along_scan", position_angle=2.0,
                               scan_angle=psi) @ bm.spot(5, 0.3, 0.5, 0.2)
    w += 0.2 * np.sin(2 * np.pi * t / 400.0) * np.sin(psi) + 3.0 * fpar
    return bm.AlongScanData(t, w + 0.01 * rng.standard_normal(t.size), 0.01, psi,
                            parallax_factor=fpar, unit="mas")


def _case(n: int, K: int, rng: np.random.Generator) -> dict[str, float]:
    data = _data(n, rng)
    plain = bm.SurfaceModel(5, 3.1, along_scan=data, angular_radius=0.3)
    orbit = bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=1.0)
    planet = bm.SurfaceModel(5, 3.1, along_scan=data, angular_radius=0.3, components=[orbit])
    base = {"beta": rng.uniform(-1, 1, K), "lam": 10 ** rng.uniform(1, 3, K), "gamma": 1.0,
            "kappa": rng.uniform(1, 4, K), "position_angle": rng.uniform(0, 2 * np.pi, K)}
    kep = {"orbital_period": 10 ** rng.uniform(1.5, 3, K), "eccentricity": rng.uniform(0, 0.9, K),
           "mean_anomaly": rng.uniform(0, 2 * np.pi, K)}
    t_plain = best_time(lambda: plain.log_evidence(**base))["seconds"]
    t_planet = best_time(lambda: planet.log_evidence(**base, **kep))["seconds"]
    M = kep["mean_anomaly"][:, None] + 2 * np.pi * data.times[None] / kep["orbital_period"][:, None]
    e = kep["eccentricity"][:, None]
    t_kepler = best_time(lambda: bm.eccentric_anomaly(M, e))["seconds"]
    fixed = {k: float(np.ravel(v)[0]) for k, v in base.items()}
    found: list[bm.model.orbits.OrbitModes] = []
    t_modes = best_time(lambda: found.append(bm.orbit_modes(planet, fixed)), repeats=1)["seconds"]
    points = found[0].frequency.size + 4 * 7 * 7 * 24
    row = {"N": len(data), "no_planet_s": t_plain, "planet_s": t_planet, "kepler_s": t_kepler,
           "ratio": t_planet / t_plain, "periodogram_s": t_modes, "periodogram_points": points,
           "periodogram_point_per_walker": t_modes / points / (t_planet / K)}
    print(f"N = {len(data):6d}: no planet {t_plain * 1e3:7.2f} ms, one planet "
          f"{t_planet * 1e3:7.2f} ms (×{row['ratio']:.2f}), Kepler solve "
          f"{t_kepler * 1e3:6.2f} ms per {K}-walker call; periodogram {t_modes:.2f} s for "
          f"{points} points ({row['periodogram_point_per_walker']:.2f}× a walker's evaluation "
          "each)")
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="N = 700 only")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    K = 32
    out: dict[str, object] = {"L": 5, "walkers": K,
                              "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, "
                                         f"{platform.python_version()}"}
    with threadpool_limits(1):
        for n in (700,) if args.quick else (700, 10_000):
            row = _case(n, K, rng)
            out[f"N={row['N']}"] = row
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
