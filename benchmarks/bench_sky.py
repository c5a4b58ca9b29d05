"""Benchmark: the evidence with the position angle Ω, the angular radius θ★ and the five nuisances.

Usage::

    python benchmarks/bench_sky.py [--quick] [--out benchmarks/output/sky.json]

In one run, at L = 10 and for N = 100, 1000 and 10 000 epochs (each of astrometry and
photometry), 32 walkers evaluated in one vectorised call:

* baseline: today's fixed-Ω model, 2-D astrometry (X, Y per epoch) plus photometry;
* sky: along-scan data (one abscissa per epoch at a Gaia-like scan angle) plus
  photometry, with Ω and θ★ varying per walker and the five standard nuisances
  (offsets, parallax, proper motion) marginalised.

Figures of merit, both ratios measured in the same run: sky / baseline per call (goal
≤ 2×) and the sky cost at N = 10⁴ over N = 100 (independence of N).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import numpy as np

import bayesmap as bm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_forward import best_time


def _models(L: int, n: int, rng: np.random.Generator) -> tuple[bm.SurfaceModel, bm.SurfaceModel]:
    c = bm.spot(L, 0.3, 0.5, 0.2)
    t = np.sort(rng.uniform(-900.0, 900.0, n))
    ast, ph, _ = bm.observe(c, 0.6, t, period=3.1, snr=50.0, rng=rng)
    base = bm.SurfaceModel(L, 3.1, 0.0, ast, ph)
    psi = rng.uniform(-np.pi, np.pi, n)
    fpar = np.sin(2 * np.pi * t / 365.25) * np.sin(psi)
    scan = bm.observe_along_scan(c, 0.6, t, psi, position_angle=2.0, angular_radius=0.3,
                                 sigma=1e-3, parallax_factor=fpar, period=3.1,
                                 astrometric={"parallax": 20.0}, rng=rng)
    sky = bm.SurfaceModel(L, 3.1, 0.0, photometry=ph, along_scan=scan, angular_radius=0.3)
    return base, sky


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="N = 100 and 1000 only, short timings")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args()
    L, K = 10, 32
    sizes = (100, 1000) if args.quick else (100, 1000, 10000)
    rng = np.random.default_rng(0)
    beta = rng.uniform(-1.2, 1.2, K)
    lam = 10 ** rng.uniform(1, 4, K)
    kappa = rng.uniform(1, 4, K)
    omega = rng.uniform(0, 2 * np.pi, K)
    theta = rng.uniform(0.25, 0.35, K)
    rows = []
    sky_100 = None
    for n in sizes:
        base, sky = _models(L, n, rng)
        tb = best_time(lambda m=base: m.log_evidence(np.abs(beta), lam, 1.0, kappa))["seconds"]
        ts = best_time(lambda m=sky: m.log_evidence(beta, lam, 1.0, kappa, omega, theta))["seconds"]
        sky_100 = ts if sky_100 is None else sky_100
        rows.append({"L": L, "N": n, "walkers": K, "baseline_ms_per_call": 1e3 * tb,
                     "sky_ms_per_call": 1e3 * ts, "sky_over_baseline": ts / tb,
                     "sky_cost_vs_N100": ts / sky_100})
        print(json.dumps(rows[-1]))
    meta = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "bayesmap": bm.__version__}
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=1)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
