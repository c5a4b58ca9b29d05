"""Throughput of one joint fit: today's evidence (frozen copy) against the package's, in one run.

Usage::

    python benchmarks/bench_throughput.py [--quick] [--rounds 2] [--out benchmarks/output/throughput.json]

Issue 10, item 5(a).  The baseline is :class:`_baseline_evidence.BaselineModel`: the same
model and data, its per-evaluation numerics copied verbatim from commit 920e03f (prior factor
by pivoted Gram–Schmidt, dense R, S = RᵀGR with a Cholesky when diag(S) < 1e8, QR of
[[LgᵀR, v], [I, 0]] otherwise).  Measured, interleaved old/new so that load on the shared
machine hits both alike, all with one BLAS thread:

* the evidence per walker for 16 parameter sets at once (emcee's half-ensemble) drawn near
  the posterior of the fit below, and the largest |Δ log Z| between old and new;
* the wall time of the full joint fit, ``bm.sample(model, nwalkers=32, nsteps=2000)``,
  L = 10, N = 100 epochs of x, y and flux (the set-up of ``bench_inference.py``).

Ratios, not absolute times, are the figures of merit.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

import bayesmap as bm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _baseline_evidence import BaselineModel
from bench_inference import simulate


def per_call(fn, n, repeats=5):
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def fit(model, nsteps):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        t = time.perf_counter()
        res = bm.sample(model, nwalkers=32, nsteps=nsteps, seed=0, progress=False)
        return time.perf_counter() - t, res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    nsteps = 200 if args.quick else 2000
    ast, pho = simulate(10, 100, seed=1)
    new = bm.SurfaceModel(10, astrometry=ast, photometry=pho)
    old = BaselineModel(10, astrometry=ast, photometry=pho)
    out: dict = {"machine": {"python": platform.python_version(), "numpy": np.__version__,
                             "cpus": os.cpu_count(), "load": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M UTC",
                                                                                                   time.gmtime())}}
    # parameter sets near the posterior: the last step of a short fit
    _, res = fit(new, 300)
    theta = res.chain[-1][:16]  # (16 walkers, n_free)
    pars = res.space.arguments(res.space.unpack(theta))
    K = 16
    with threadpool_limits(limits=1, user_api="blas"):
        diff = float(np.max(np.abs(new.log_evidence(**pars) - old.log_evidence(**pars))))
        n = 20 if args.quick else 100
        t_old, t_new = [], []
        for _ in range(3):
            t_old.append(per_call(lambda: old.log_evidence(**pars), n))
            t_new.append(per_call(lambda: new.log_evidence(**pars), n))
    out["evidence"] = {"K": K, "old_us_per_walker": 1e6 * min(t_old) / K, "new_us_per_walker": 1e6 * min(t_new) / K,
                       "ratio": min(t_old) / min(t_new), "max_abs_diff_logZ": diff}
    print(out["evidence"], flush=True)
    walls = []
    for _ in range(args.rounds):
        w_old, r_old = fit(old, nsteps)
        w_new, r_new = fit(new, nsteps)
        walls.append({"old_s": w_old, "new_s": w_new, "ratio": w_old / w_new,
                      "chain_max_abs_diff": float(np.max(np.abs(r_old.chain - r_new.chain))),
                      "acceptance_old": float(r_old.acceptance.mean()), "acceptance_new": float(r_new.acceptance.mean())})
        print(walls[-1], flush=True)
    out["fit"] = {"nsteps": nsteps, "nwalkers": 32, "L": 10, "N_epochs": 100, "rounds": walls,
                  "ratio_best": min(w["old_s"] for w in walls) / min(w["new_s"] for w in walls)}
    print(out["fit"]["ratio_best"])
    if args.out:
        os.makedirs(os.path.dirname(args.out), exist_ok=True)
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
