"""Benchmark: the evidence with a free rotation period, against the fixed-period evidence.

Usage::

    python benchmarks/bench_period.py [--quick] [--out benchmarks/output/period.json]

In one run, at L = 10 and N = 10⁴ epochs of joint data (X, Y and flux per epoch, 3·10⁴
rows), 32 walkers evaluated in one vectorised call:

* fixed: the model's own period for every walker (the Gram projected once);
* free, near: each walker its own period within the posterior's reach (|ΔP/P| ≲ 1e-4 here,
  the sampling regime), by the moment series of :mod:`bayesmap.model.gram`;
* free, far: each walker's period 1–5% away (early burn-in), by the O(N·L) frequency sums;
* rows: the O(N·L²) alternative, G formed from the rows at each walker's period.

Figure of merit, in the same run: free (near) / fixed per call; the issue's goal is ≤ 5×.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import numpy as np
from threadpoolctl import threadpool_limits

import bayesmap as bm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_forward import best_time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="N = 1000, short timings")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args()
    L, K, P = 10, 32, 2.37
    n = 1000 if args.quick else 10000
    rng = np.random.default_rng(0)
    c = bm.spot(L, 0.3, 0.5, 0.2)
    t = np.sort(rng.uniform(0.0, 200 * P, n))  # 200 rotations
    ast, ph, _ = bm.observe(c, 0.6, t, period=P, snr=50.0, rng=rng)
    model = bm.SurfaceModel(L, P, 0.0, ast, ph)
    beta = rng.uniform(0.3, 1.0, K)
    lam = 10 ** rng.uniform(2, 4, K)
    kappa = rng.uniform(1, 4, K)
    near = P * (1 + rng.normal(0.0, 3e-5, K))
    far = P * (1 + rng.choice([-1, 1], K) * rng.uniform(0.01, 0.05, K))
    out: dict[str, object] = {"L": L, "N_epochs": n, "rows": 3 * n, "walkers": K,
                              "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, "
                                         f"{platform.python_version()}"}
    with threadpool_limits(1):
        # builds the frequency-sum tables once
        model.log_evidence(beta, lam, 1.0, kappa, period=near)
        fixed = best_time(lambda: model.log_evidence(beta, lam, 1.0, kappa))["seconds"]
        free_near = best_time(lambda: model.log_evidence(beta, lam, 1.0, kappa,
                                                         period=near))["seconds"]
        free_far = best_time(lambda: model.log_evidence(beta, lam, 1.0, kappa, period=far),
                             slow=0.5)["seconds"]
        gram = model._gram_at()
        rows_path = best_time(lambda: [model._project(float(p)) for p in far[:4]],
                              slow=0.5)["seconds"] * K / 4
    assert np.all(np.isfinite(model.log_evidence(beta, lam, 1.0, kappa, period=near)))
    check = bm.SurfaceModel(L, float(near[0]), 0.0, ast, ph)
    err = abs(model.log_evidence(beta[0], lam[0], 1.0, kappa[0], period=near[0])
              - check.log_evidence(beta[0], lam[0], 1.0, kappa[0]))
    out.update({"fixed_ms": 1e3 * fixed, "free_near_ms": 1e3 * free_near,
                "free_far_ms": 1e3 * free_far, "rows_path_ms": 1e3 * rows_path,
                "ratio_near": free_near / fixed, "ratio_far": free_far / fixed,
                "ratio_rows": rows_path / fixed, "abs_error_vs_model_at_that_period": err,
                "series_terms": int(gram.moments.shape[-1])})
    for k, v in out.items():
        print(f"{k:>36}: {v:.4g}" if isinstance(v, float) else f"{k:>36}: {v}")
    print("goal: free-period evidence <= 5x the fixed one: "
          f"{'met' if out['ratio_near'] <= 5 else 'NOT met'} "
          f"({out['ratio_near']:.2f}x)")
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
