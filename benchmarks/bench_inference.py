"""Benchmark the marginal likelihood and a full joint fit (issue: Bayesian inference).

Usage::

    python benchmarks/bench_inference.py [--quick] [--out benchmarks/output/inference.json]

Measures, in one run on one machine:

* ``SurfaceModel.log_evidence`` (one call, one parameter set) for L = 10, 20, 30 and
  N = 100 .. 1e5 joint epochs, against the dense Gaussian ``log N(y; 0, D + A Σ A^T)``
  (whitened Cholesky of the N x N covariance) where that fits in memory;
* the same per walker when 32 walkers are evaluated in one vectorised call;
* the wall time of a full joint fit, 32 walkers x 2000 steps, L = 10, N = 100.

Ratios, not absolute times, are the figures of merit: the machine is shared and noisy.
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

import bayesmap as bm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_forward import best_time as _best_time


def best_time(fn, *, min_time=0.3, repeats=5):
    """Best per-call seconds: the forward benchmark's timer, shared."""
    return _best_time(fn, min_sample=min_time, repeats=repeats)["seconds"]


def simulate(L, n, seed=0):
    rng = np.random.default_rng(seed)
    a = bm.spot(L, 0.2, 0.6, 0.3)
    t = np.sort(rng.uniform(0, 5, n))
    beta = 0.8
    x, y = np.split(bm.design_matrix(L, beta, t) @ a, 2)
    f = bm.design_matrix(L, beta, t, kind="photometry") @ a
    s = 1e-3
    ast = bm.AstrometricData(t, x + s * rng.normal(size=n), y + s * rng.normal(size=n), s)
    pho = bm.PhotometricData(t, f + s * rng.normal(size=n), s)
    return ast, pho


def dense_log_evidence(model, beta, lam, gamma, kappa):
    A = model.design(beta)
    var = bm.prior_variance(model.L, lam, gamma, kappa)
    sd = np.sqrt(model.noise_variance)
    C = (A * var) @ A.T / np.outer(sd, sd)
    C[np.diag_indices_from(C)] += 1.0
    ch = np.linalg.cholesky(C)
    z = np.linalg.solve(ch, model.y / sd)  # the dense baseline, on purpose
    return -0.5 * (z @ z + 2 * np.log(np.diag(ch)).sum() + np.log(model.noise_variance).sum()
                   + model.y.size * np.log(2 * np.pi))


def bench_evidence(Ls, Ns, dense_max_rows, rounds=7):
    """Per L: build every N's model, then time them interleaved (best of ``rounds``) so that
    load on the shared machine hits all sizes alike; N-independence is then a fair ratio."""
    rows = []
    args = (0.7, 1e3, 1.0, 2.0)
    b32 = np.linspace(0.1, 1.4, 32)
    for L in Ls:
        models = {}
        setup = {}
        for n in Ns:
            ast, pho = simulate(L, n)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", bm.AliasingWarning)
                t0 = time.perf_counter()
                models[n] = bm.SurfaceModel(L, astrometry=ast, photometry=pho)
                setup[n] = time.perf_counter() - t0
        single = {n: np.inf for n in Ns}
        batch = {n: np.inf for n in Ns}
        for _ in range(rounds):
            for n in Ns:
                m = models[n]
                single[n] = min(single[n], best_time(lambda m=m: m.log_evidence(*args),
                                                     min_time=0.1, repeats=1))
                batch[n] = min(batch[n], best_time(lambda m=m: m.log_evidence(b32, 1e3, 1.0, 2.0),
                                                   min_time=0.1, repeats=1) / 32)
        for n in Ns:
            model = models[n]
            row = {"L": L, "N_epochs": n, "rows": 3 * n, "setup_s": setup[n],
                   "evidence_s": single[n], "evidence_per_walker_32_s": batch[n],
                   "cost_vs_N100": single[n] / single[Ns[0]],
                   "batch_cost_vs_N100": batch[n] / batch[Ns[0]]}
            if 3 * n <= dense_max_rows:
                dense = best_time(lambda model=model: dense_log_evidence(model, *args),
                                  min_time=0.2, repeats=3)
                ref = dense_log_evidence(model, *args)
                row.update(dense_s=dense, speedup=dense / single[n],
                           speedup_per_walker=dense / batch[n],
                           rel_diff=float(abs(model.log_evidence(*args) - ref) / abs(ref)))
            rows.append(row)
            print({k: (round(v, 6) if isinstance(v, float) else v) for k, v in row.items()},
                  flush=True)
    return rows


def bench_fit(nsteps):
    ast, pho = simulate(10, 100, seed=1)
    model = bm.SurfaceModel(10, astrometry=ast, photometry=pho)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        t0 = time.perf_counter()
        res = bm.sample(model, nwalkers=32, nsteps=nsteps, seed=0, progress=False)
        wall = time.perf_counter() - t0
    return {"L": 10, "N_epochs": 100, "nwalkers": 32, "nsteps": nsteps, "wall_s": wall,
            "tau": res.tau, "acceptance": float(res.acceptance.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small sizes only (a smoke test)")
    ap.add_argument("--out", default="benchmarks/output/inference.json")
    args = ap.parse_args()
    if args.quick:
        ev = bench_evidence([10], [100, 1000], dense_max_rows=3000)
        fit = bench_fit(200)
    else:
        ev = bench_evidence([10, 20, 30], [100, 1000, 10_000, 100_000], dense_max_rows=6000)
        fit = bench_fit(2000)
    print(fit)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "python": platform.python_version(), "numpy": np.__version__, "cpus": os.cpu_count(),
            "machine": platform.processor() or platform.machine()}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump({"meta": meta, "evidence": ev, "fit": fit}, fh, indent=1)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
