"""Benchmark: the evidence under the noise model (bayesmap.model.noise), against σ exact.

Usage::

    python benchmarks/bench_noise.py [--quick] [--out benchmarks/output/noise.json]

In one run, 32 walkers evaluated in one vectorised call on two data sets:

* **gaia**: ESA's real DR4 sample (tests/data/gaiasupdate, 672 CCD values, 672 distinct σ),
  along-scan with the five nuisances, L = 5;
* **joint**: simulated astrometry and photometry, N = 2000 epochs (6000 rows), L = 10.

For each, per call:

* exact: the model without a noise model (its fixed-period fast path);
* scale: a sampled noise scale per kind (one block Gram per kind);
* excess, uniform σ: an excess noise on data whose σ is uniform within each kind (one block);
* excess, distinct σ: an excess noise on the data's own σ (one block per distinct σ);
* excess, rows: the same, with the Gram formed per walker from the rows (``STACK_MAX = 0``).

Figures of merit, in the same run: each ÷ exact.  The issue asks for the form that costs
least to be found and its cost stated; these are the numbers.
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
from bayesmap.model import noise as noise_module

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_forward import best_time

SAMPLE = Path(__file__).resolve().parent.parent / "tests" / "data" / "gaiasupdate" / \
    "epoch_astrometry_sample.csv"


def _gaia(uniform: bool) -> dict[str, object]:
    data = bm.read_gaia_epoch_astrometry(SAMPLE)
    if uniform:
        data = bm.AlongScanData(data.times, data.w, np.full(len(data), np.median(data.sigma)),
                                data.scan_angle, data.parallax_factor, unit="mas")
    return {"along_scan": data, "angular_radius": 0.1}


def _joint(n: int, uniform: bool) -> dict[str, object]:
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 60.0, n))
    ast, ph, _ = bm.observe(bm.spot(10, 0.3, 0.5, 0.2), 0.6, t, snr=50.0, rng=rng)
    if not uniform:  # σ that differ row by row
        ast = bm.AstrometricData(t, ast.x, ast.y, ast.sigma * rng.uniform(0.5, 1.5, n))
        ph = bm.PhotometricData(t, ph.flux, ph.sigma * rng.uniform(0.5, 1.5, n))
    return {"astrometry": ast, "photometry": ph}


def _case(name: str, L: int, period: float, data: dict[str, object], K: int,
          rng: np.random.Generator) -> dict[str, float]:
    args = {"beta": rng.uniform(-1.0, 1.0, K), "lam": 10 ** rng.uniform(1, 3, K),
            "gamma": 1.0, "kappa": rng.uniform(1, 4, K)}
    kinds = ["along_scan"] if "along_scan" in data else ["astrometry", "photometry"]
    if "along_scan" in data:
        args["position_angle"] = rng.uniform(0, 2 * np.pi, K)
    scale = {f"noise_scale_{k}": rng.uniform(0.8, 1.5, K) for k in kinds}
    excess = {f"excess_noise_{k}": rng.uniform(0.0, 0.05, K) for k in kinds}
    exact = bm.SurfaceModel(L, period, **data)
    scaled = bm.SurfaceModel(L, period, noise_scale=True, **data)
    with_excess = bm.SurfaceModel(L, period, excess_noise=True, **data)
    out = {"blocks_excess": with_excess.engine.noise_layout.n_blocks,
           "exact_s": best_time(lambda: exact.log_evidence(**args))["seconds"],
           "scale_s": best_time(lambda: scaled.log_evidence(**args, **scale))["seconds"],
           "excess_s": best_time(lambda: with_excess.log_evidence(**args, **excess))["seconds"]}
    saved = noise_module.STACK_MAX
    noise_module.STACK_MAX = 0
    try:
        rows = bm.SurfaceModel(L, period, excess_noise=True, **data)
    finally:
        noise_module.STACK_MAX = saved
    out["rows_s"] = best_time(lambda: rows.log_evidence(**args, **excess))["seconds"]
    for k in ("scale", "excess", "rows"):
        out[f"{k}_ratio"] = out[f"{k}_s"] / out["exact_s"]
    print(f"{name:28s} blocks {out['blocks_excess']:5d}  exact {out['exact_s'] * 1e3:7.2f} ms  "
          f"scale ×{out['scale_ratio']:5.2f}  excess ×{out['excess_ratio']:5.2f}  "
          f"rows ×{out['rows_ratio']:6.2f}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="joint data of N = 300")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args()
    K = 32
    n = 300 if args.quick else 2000
    rng = np.random.default_rng(1)
    out: dict[str, object] = {"walkers": K,
                              "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, "
                                         f"{platform.python_version()}"}
    with threadpool_limits(1):
        for name, L, period, data in (
                ("gaia (672, distinct σ)", 5, 3.0, _gaia(False)),
                ("gaia (672, uniform σ)", 5, 3.0, _gaia(True)),
                (f"joint ({3 * n} rows, distinct σ)", 10, 1.0, _joint(n, False)),
                (f"joint ({3 * n} rows, uniform σ)", 10, 1.0, _joint(n, True))):
            out[name] = _case(name, L, period, data, K, rng)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
