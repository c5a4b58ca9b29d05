"""Benchmark: building astrometric design matrices with ``bayesmap.design_matrix``.

Run from the repository root::

    python benchmarks/bench_forward.py            # full grid, a few minutes
    python benchmarks/bench_forward.py --quick    # L=10, N in {100, 1000}; a few seconds
                                                  # (CI smoke test)
    python benchmarks/bench_forward.py --out benchmarks/output/forward.json

For every case (degree L, number of epochs N, one β or 64 β at once) it reports

* ``design_matrix``: seconds for
  ``bayesmap.design_matrix(L, beta, times, period, t0, kind="astrometry")``;
* ``factorized``: seconds for ``bayesmap.factorized(...)``, the ``(W, B)`` pair the inference code
  uses instead of the full matrix (always timed);
* ``matmul``: seconds for ``factorized`` plus ``np.matmul(W, B)``, the same dense product through
  BLAS, as a reference for how much of ``design_matrix`` is its einsum;
* ``fill``: seconds to allocate and write an array of the output's size (``np.empty`` + ``fill``),
  a memory-traffic floor for any method that returns the full matrix;
* ``baseline``: seconds for a straightforward per-element construction written here (below),
  independent of bayesmap's vectorisation; and the speedup ``baseline / design_matrix``.

When the full 64-β output (64 x 2N x (L+1)^2 float64) would exceed ``--max-bytes`` (2e9 by default),
``design_matrix`` and ``matmul`` are not run: the case is "factorised only" and says why.

The baseline is slow.  Its per-β set-up (``d^l(-β) k_l`` for every degree) is timed in full; its
rows are timed on the first k epochs (k chosen so the timed part takes at least
``--baseline-min-time`` seconds, or all N) and scaled linearly to N.  Such figures are marked
"extrapolated from k rows".  β-independent tables (kernels, the real-to-complex matrix) and
bayesmap's own caches are warmed before timing, for both sides.

Timing uses ``time.perf_counter``; each figure is the best of 5 (best of 3 for calls over 1 s;
best of 3 with --quick), each sample looping a fast call until it lasts 0.2 s (0.02 s with --quick).
This is a benchmark, not a test: only the correctness check of the baseline asserts.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import bayesmap as bm

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

CHANNELS = ("x", "y")  # kind="astrometry": rows 0..N-1 are X(t_k), rows N..2N-1 are Y(t_k)
PERIOD = 1.37
T0 = 0.21
N_BETA_MANY = 64


# ---------------------------------------------------------------------------------------------
# Baseline: the definition, one epoch, one degree and one row at a time.
# ---------------------------------------------------------------------------------------------
class Baseline:
    r"""Per-element design matrix from its definition.

    .. math::

        A[t, (l, m)] = \sum_{m'} \mathrm{Re}\big(e^{-im'\omega\tau}\,
                       [d^l(-\beta)\,k_l]_{m'}\,U_{m', (l, m)}\big),\qquad \tau = t - t_0,

    where ``U`` maps real coefficients to complex ones (``s = U a``), read off
    ``bayesmap.real_to_complex`` applied to unit vectors.  ``U`` is block-diagonal by degree,
    so for each epoch and degree the 2l+1 elements of that degree come from one explicit
    sum over m' (a (2l+1)x(2l+1) broadcast product, not a BLAS call, so the baseline is
    single-threaded like ``design_matrix``).  Python loops run over β, epochs and degrees;
    every row is built separately.  Nothing here uses bayesmap's trigonometric tables or its
    W·B factorisation.
    """

    def __init__(self, L: int) -> None:
        self.L = L
        n = (L + 1) ** 2
        # real_to_complex works on the last axis: row j of the result is U @ e_j, i.e. column j
        # of U.
        U = bm.real_to_complex(np.eye(n)).T
        blocks = [slice(l * l, (l + 1) ** 2) for l in range(L + 1)]
        self.U_blocks = [np.ascontiguousarray(U[b, b]) for b in blocks]
        off_block = U.copy()
        for l, blk in enumerate(self.U_blocks):
            off_block[l * l : (l + 1) ** 2, l * l : (l + 1) ** 2] = 0.0
            assert blk.shape == (2 * l + 1, 2 * l + 1)
        assert not np.any(off_block), "real_to_complex should not mix degrees"
        self.kernels = {ch: np.asarray(bm.kernels.kernel(L, ch)) for ch in CHANNELS}

    def rotated_kernels(self, beta: float) -> list[list[ComplexArray]]:
        """Per-β set-up: ``c[h][l] = d^l(-β) k^h_l`` for each channel and degree."""
        out: list[list[ComplexArray]] = [[] for _ in CHANNELS]
        for l in range(self.L + 1):
            d = bm.wigner_d(l, -beta)
            for h, ch in enumerate(CHANNELS):
                k_l = self.kernels[ch][l * l : (l + 1) ** 2]
                out[h].append((d * k_l[None, :]).sum(axis=1))  # Σ_{m'} d_{m m'} k_{m'}, no BLAS
        return out

    def rows(self, c: list[list[ComplexArray]], times: FloatArray, period: float,
             t0: float) -> FloatArray:
        """Rows of one β's design matrix for ``times``: shape (2 * len(times), n)."""
        L = self.L
        N = times.size
        omega = 2.0 * np.pi / period
        A = np.empty((len(CHANNELS) * N, (L + 1) ** 2))
        for i, t in enumerate(times):
            tau = float(t) - t0
            for h in range(len(CHANNELS)):
                row = A[h * N + i]
                for l in range(L + 1):
                    mp = np.arange(-l, l + 1)
                    phase = np.exp(-1j * mp * omega * tau)  # e^{-i m' ω τ}
                    v = phase * c[h][l]
                    # Σ_{m'} v_{m'} U_{m',(l,m)} for all m, summed explicitly (no BLAS: OpenBLAS
                    # threads zgemv for l >= 48 and thrashes on a busy machine).
                    row[l * l : (l + 1) ** 2] = (v[:, None] * self.U_blocks[l]).sum(axis=0).real
        return A

    def design_matrix(self, betas: FloatArray, times: FloatArray, period: float,
                      t0: float) -> FloatArray:
        """Shape (len(betas), 2N, n)."""
        return np.stack([self.rows(self.rotated_kernels(float(b)), times, period, t0)
                         for b in betas])


def check_baseline(tol: float = 1e-12) -> dict[str, Any]:
    """Assert that the baseline equals ``bayesmap.design_matrix`` on a small case."""
    rng = np.random.default_rng(12345)
    L, N = 7, 23
    times = np.sort(rng.uniform(-3.0, 40.0, N))
    betas = np.array([-np.pi / 2, -0.9, 0.0, 0.37, 1.2, np.pi / 2])
    base = Baseline(L)
    ref = base.design_matrix(betas, times, PERIOD, T0)
    got_many = bm.design_matrix(L, betas, times, PERIOD, T0, kind="astrometry")
    got_one = np.stack([bm.design_matrix(L, float(b), times, PERIOD, T0, kind="astrometry")
                        for b in betas])
    err = max(float(np.max(np.abs(ref - got_many))), float(np.max(np.abs(ref - got_one))))
    assert ref.shape == got_many.shape == (betas.size, 2 * N, (L + 1) ** 2), (ref.shape,
                                                                              got_many.shape)
    assert err <= tol, f"baseline and design_matrix differ by {err:.3e} > {tol:.0e}"
    return {"L": L, "N": N, "n_beta": int(betas.size), "max_abs_diff": err, "tolerance": tol,
            "max_abs_element": float(np.max(np.abs(ref)))}


# ---------------------------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------------------------
# Sample length and repeats for bayesmap's calls; --quick shortens them (see main).
TIMING = {"min_sample": 0.2, "repeats": 5}


def best_time(fn: Callable[[], object], *, min_sample: float | None = None,
              repeats: int | None = None, slow: float = 1.0,
              slow_repeats: int = 3) -> dict[str, Any]:
    """Best per-call seconds of ``fn`` over several samples, looping fast calls within a sample."""
    min_sample = TIMING["min_sample"] if min_sample is None else min_sample
    repeats = int(TIMING["repeats"] if repeats is None else repeats)
    t = time.perf_counter()
    fn()
    first = time.perf_counter() - t
    if first >= slow:
        samples = [first]
        for _ in range(slow_repeats - 1):
            t = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t)
        return {"seconds": min(samples), "calls_per_sample": 1, "samples": len(samples)}
    number = max(1, math.ceil(min_sample / max(first, 1e-7)))
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return {"seconds": best, "calls_per_sample": number, "samples": repeats}


def time_baseline(L: int, betas: FloatArray, times: FloatArray, min_time: float) -> dict[str, Any]:
    """Baseline seconds for all β and all N epochs; rows extrapolated from a subset if slow."""
    base = Baseline(L)  # β-independent tables, outside the timing (bayesmap caches its own too)
    N = times.size
    setup = best_time(lambda: [base.rotated_kernels(float(b)) for b in betas], min_sample=0.02,
                      repeats=3)
    cs = [base.rotated_kernels(float(b)) for b in betas]

    def run(k: int) -> None:
        for c in cs:
            base.rows(c, times[:k], PERIOD, T0)

    # Estimate the per-epoch cost (all β) on a few epochs, then pick k for >= min_time.
    probe = min(N, 8)
    t = time.perf_counter()
    run(probe)
    per_epoch = (time.perf_counter() - t) / probe
    k = min(N, max(probe, math.ceil(min_time / per_epoch)))
    rows = best_time(lambda: run(k), min_sample=0.0, repeats=3, slow=0.0, slow_repeats=3)
    row_seconds = rows["seconds"] * N / k
    return {
        "seconds": setup["seconds"] + row_seconds,
        "setup_seconds": setup["seconds"],
        "row_seconds": row_seconds,
        "epochs_timed": k,  # of N, each for every β: 2 * k * len(betas) matrix rows
        "matrix_rows_timed": 2 * k * betas.size,
        "extrapolated": k < N,
        "note": (f"extrapolated from {k} rows (epochs {k} of {N}, each for {betas.size} β x "
                 "2 channels)"
                 if k < N else "all rows timed"),
    }


# ---------------------------------------------------------------------------------------------
# Cases
# ---------------------------------------------------------------------------------------------
def run_case(L: int, N: int, n_beta: int, rng: np.random.Generator, max_bytes: float,
             baseline_min_time: float) -> dict[str, Any]:
    times = np.sort(rng.uniform(0.0, 60.0 * PERIOD, N))  # random, non-uniform epochs
    if n_beta == 1:
        beta: float | FloatArray = float(rng.uniform(-np.pi / 2, np.pi / 2))
        betas = np.array([beta])
    else:
        betas = rng.uniform(-np.pi / 2, np.pi / 2, n_beta)
        beta = betas
    n = bm.n_coeffs(L)
    full_bytes = n_beta * len(CHANNELS) * N * n * 8
    W, B = bm.forward.factorized(L, beta, times, PERIOD, T0, kind="astrometry")
    fact_bytes = W.nbytes + B.nbytes
    del W, B
    bm.design_matrix(L, beta, times[:3], PERIOD, T0, kind="astrometry")  # warm bayesmap's caches

    out: dict[str, Any] = {
        "L": L, "N": N, "n_beta": n_beta, "n_coeffs": n,
        "full_bytes": full_bytes, "factorized_bytes": fact_bytes,
    }
    out["factorized"] = best_time(lambda: bm.forward.factorized(L, beta, times, PERIOD, T0,
                                                                kind="astrometry"))
    if full_bytes > max_bytes:
        out["factorized_only"] = True
        out["reason"] = (f"full output {n_beta}x{2 * N}x{n} float64 = {full_bytes / 1e9:.2f} GB "
                         f"> {max_bytes / 1e9:.1f} GB; not allocated")
        out["design_matrix"] = None
        out["matmul"] = None
        out["fill"] = None
    else:
        out["factorized_only"] = False
        out["design_matrix"] = best_time(
            lambda: bm.design_matrix(L, beta, times, PERIOD, T0, kind="astrometry"))

        def matmul() -> object:
            W, B = bm.forward.factorized(L, beta, times, PERIOD, T0, kind="astrometry")
            return np.matmul(W, B)  # (..., 2, N, n): same numbers as design_matrix, via BLAS

        out["matmul"] = best_time(matmul)
        shape = (n_beta, len(CHANNELS) * N, n)
        out["fill"] = best_time(lambda: np.empty(shape).fill(1.0))
    out["baseline"] = time_baseline(L, betas, times, baseline_min_time)
    base_s = out["baseline"]["seconds"]
    out["speedup"] = (None if out["design_matrix"] is None
                      else base_s / out["design_matrix"]["seconds"])
    # Not like-for-like ((W, B) is not A), but it is what the inference code pays instead of A.
    out["speedup_vs_factorized"] = base_s / out["factorized"]["seconds"]
    return out


def machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {
        "date_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "bayesmap": bm.__version__,
        "platform": platform.platform(),
        "nproc": (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                  else os.cpu_count()),
        "loadavg_at_end": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "blas_thread_env": {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                       "MKL_NUM_THREADS") if k in os.environ},
    }
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True,
                               timeout=10).stdout
        info["cpu"] = next((ln.split(":", 1)[1].strip() for ln in lscpu.splitlines()
                            if ln.startswith("Model name")), None)
    except (OSError, subprocess.SubprocessError):
        info["cpu"] = None
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        info["blas"] = f"{blas.get('name')} {blas.get('version')}"
    except (TypeError, KeyError, AttributeError):
        info["blas"] = None
    return info


def _fmt_s(x: float | None) -> str:
    if x is None:
        return "—"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 1:
        return f"{x:.2f}"
    if x >= 1e-3:
        return f"{x * 1e3:.3g} ms"
    return f"{x * 1e6:.3g} µs"


def markdown_table(cases: list[dict[str, Any]]) -> str:
    head = ("| L | N | β | full A | `design_matrix` | `factorized` (W, B) | W@B via `np.matmul` "
            "| alloc + fill floor | per-element baseline | speedup (baseline / `design_matrix`) |\n"
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    lines = []
    for c in cases:
        base = c["baseline"]
        base_txt = _fmt_s(base["seconds"]) + (
            f" (extrapolated from {base['epochs_timed']}/{c['N']} epochs)"
            if base["extrapolated"] else "")
        if c["factorized_only"]:
            dm = f"factorised only ({c['full_bytes'] / 1e9:.1f} GB > limit)"
            sp = "—"
        else:
            dm = _fmt_s(c["design_matrix"]["seconds"])
            sp = f"{c['speedup']:.3g}×"
        mm = _fmt_s(c["matmul"]["seconds"]) if c["matmul"] else "—"
        fill = _fmt_s(c["fill"]["seconds"]) if c["fill"] else "—"
        size = c["full_bytes"]
        size_txt = f"{size / 1e9:.2f} GB" if size >= 1e8 else f"{size / 1e6:.3g} MB"
        lines.append(f"| {c['L']} | {c['N']} | {c['n_beta']} | {size_txt} | {dm} | "
                     f"{_fmt_s(c['factorized']['seconds'])} | {mm} | {fill} | {base_txt} | {sp} |")
    return head + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="L=10, N in {100, 1000} only (a few seconds)")
    p.add_argument("--out", type=Path, default=None,
                   help="write results as JSON here (e.g. benchmarks/output/forward.json)")
    p.add_argument("--max-bytes", type=float, default=2e9,
                   help="largest full design matrix to allocate, in bytes (default 2e9)")
    p.add_argument("--baseline-min-time", type=float, default=None,
                   help="seconds of baseline rows to time before extrapolating "
                        "(default 0.5; 0.05 with --quick)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    Ls, Ns = ((10,), (100, 1000)) if args.quick else ((10, 25, 50), (100, 1000, 10000))
    min_time = (args.baseline_min_time if args.baseline_min_time is not None
                else (0.05 if args.quick else 0.5))
    if args.quick:
        TIMING.update(min_sample=0.02, repeats=3)
    rng = np.random.default_rng(args.seed)

    t_start = time.perf_counter()
    load_start = os.getloadavg() if hasattr(os, "getloadavg") else None
    check = check_baseline()
    print(f"baseline check: L={check['L']}, N={check['N']}, {check['n_beta']} β: "
          f"max |baseline - design_matrix| = {check['max_abs_diff']:.2e} "
          f"(<= {check['tolerance']:.0e})",
          flush=True)
    cases = []
    for L in Ls:
        for N in Ns:
            for n_beta in (1, N_BETA_MANY):
                t = time.perf_counter()
                c = run_case(L, N, n_beta, rng, args.max_bytes, min_time)
                cases.append(c)
                dm = ("factorised only" if c["factorized_only"]
                      else f"{c['design_matrix']['seconds']:.3e} s")
                print(f"L={L:2d} N={N:5d} nβ={n_beta:2d}: design_matrix {dm}, factorized "
                      f"{c['factorized']['seconds']:.3e} s, baseline "
                      f"{c['baseline']['seconds']:.3e} s "
                      f"({c['baseline']['note']})  [{time.perf_counter() - t:.1f} s]", flush=True)
    info = machine_info()
    info["loadavg_at_start"] = load_start
    print()
    print(markdown_table(cases))
    print(f"machine: {info['nproc']} CPUs, {info['cpu']}; Python {info['python']}, "
          f"numpy {info['numpy']}, "
          f"BLAS {info['blas']}; {info['date_utc']}; total {time.perf_counter() - t_start:.0f} s; "
          f"load average start {load_start}, end {info['loadavg_at_end']}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        result = {
            "benchmark": "forward",
            "kind": "astrometry",
            "period": PERIOD,
            "t0": T0,
            "quick": args.quick,
            "seed": args.seed,
            "max_bytes": args.max_bytes,
            "baseline_min_time": min_time,
            "timing": dict(TIMING),
            "machine": info,
            "baseline_check": check,
            "total_seconds": time.perf_counter() - t_start,
            "cases": cases,
        }
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
