"""Throughput of a seeded fit: this checkout against a release, in one run, same machine.

Usage::

    python benchmarks/bench_throughput.py [--release 73eef60] [--quick] [--rounds 3]
                                          [--out benchmarks/output/throughput.json]

The release is exported with ``git archive`` into a temporary folder and imported from there
(``PYTHONPATH``) by a worker process; this checkout runs in an identical worker.  Both use
this interpreter and its packages, one BLAS thread, and alternate round by round so that
load on the shared machine hits both alike.  Two set-ups:

* ``joint`` — L = 10, 100 epochs of x, y and flux, the default GMRF model (the fit of
  ``bench_inference.py``);
* ``gaia`` — L = 6, 140 along-scan abscissae in mas with the five astrometric nuisances,
  free θ★ and Ω, plus 140 flux epochs: the sky-frame path.

Measured per set-up: the evidence per walker for 16 parameter sets at once (emcee's
half-ensemble, taken from the end of a short fit), the wall time of
``bm.sample(model, nwalkers=32, nsteps=..., seed=0)``, and the largest difference between the
two chains (0.0 means bit-identical) and between the two evidences.  Ratios, not absolute
times, are the figures of merit: ratio = release time / this checkout's time, so > 1 is faster.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# The worker: builds a set-up with the bayesmap on its path, times it and saves the chain.
# It uses only API that the release and this checkout share.
WORKER = r'''
import json, sys, time, warnings
import numpy as np
import bayesmap as bm

setup, nsteps, sets_path, chain_path = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]


def joint():
    rng = np.random.default_rng(1)
    L, n = 10, 100
    a = bm.spot(L, 0.2, 0.6, 0.3)
    t = np.sort(rng.uniform(0, 5, n))
    x, y = np.split(bm.design_matrix(L, 0.8, t) @ a, 2)
    f = bm.design_matrix(L, 0.8, t, kind="photometry") @ a
    s = 1e-3
    ast = bm.AstrometricData(t, x + s * rng.normal(size=n), y + s * rng.normal(size=n), s)
    pho = bm.PhotometricData(t, f + s * rng.normal(size=n), s)
    return bm.SurfaceModel(L, astrometry=ast, photometry=pho), {}


def gaia():
    L, P = 6, 12.3
    a = bm.spot(L, 0.3, 0.5, 0.4)
    t, psi, pf = bm.gaia_scan_law(1826.0, n_pairs=70, rng=2)
    w = bm.observe_along_scan(a, 0.6, t, psi, position_angle=0.7, angular_radius=0.3,
                              sigma=0.01, parallax_factor=pf, period=P, rng=3,
                              photocentre="linear")
    f = bm.design_matrix(L, 0.6, t, P, kind="photometry") @ a
    pho = bm.PhotometricData(t, f + 1e-3 * np.random.default_rng(4).normal(size=t.size), 1e-3)
    model = bm.SurfaceModel(L, P, along_scan=w, photometry=pho, angular_radius=0.3)
    return model, {"priors": {"angular_radius": bm.LogUniform(0.05, 2.0)}}


model, options = {"joint": joint, "gaia": gaia}[setup]()
out = {"bayesmap": bm.__file__, "version": bm.__version__}
with warnings.catch_warnings():
    warnings.simplefilter("ignore", bm.ShortChainWarning)
    if sets_path == "-":  # make the parameter sets: the end of a short fit
        res = bm.sample(model, nwalkers=32, nsteps=200, seed=5, progress=False, **options)
        sets = res.space.arguments(res.space.unpack(res.chain[-1][:16]))
        json.dump({k: np.asarray(v).tolist() for k, v in sets.items()}, open(chain_path, "w"))
        print(json.dumps(out))
        sys.exit(0)
    sets = {k: np.asarray(v) for k, v in json.load(open(sets_path)).items()}
    z = np.asarray(model.log_evidence(**sets))
    best, reps = np.inf, 0
    for _ in range(5):
        reps = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.3:
            model.log_evidence(**sets)
            reps += 1
        best = min(best, (time.perf_counter() - t0) / reps)
    t0 = time.perf_counter()
    res = bm.sample(model, nwalkers=32, nsteps=nsteps, seed=0, progress=False, **options)
    out["fit_s"] = time.perf_counter() - t0
out["evidence_us_per_walker"] = 1e6 * best / z.size
out["acceptance"] = float(np.mean(res.acceptance))
np.save(chain_path, res.chain)
np.save(chain_path + ".logz.npy", z)
print(json.dumps(out))
'''


def export(release: str, into: Path) -> Path:
    """The release's tree, by ``git archive`` (no worktree bookkeeping left behind)."""
    into.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", release], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def run_worker(tree: Path, setup: str, nsteps: int, sets: str, chain: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-c", WORKER, setup, str(nsteps), sets, str(chain)],
                          check=False, env=env, capture_output=True, text=True,
                          cwd=tempfile.gettempdir())
    if done.returncode:
        raise RuntimeError(f"worker for {tree} failed:\n{done.stderr[-3000:]}")
    info = json.loads(done.stdout.strip().splitlines()[-1])
    if not info["bayesmap"].startswith(str(tree)):
        raise RuntimeError(f"expected bayesmap from {tree}; the worker imported {info['bayesmap']}")
    return info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--release", default="73eef60", help="git revision to compare against")
    ap.add_argument("--quick", action="store_true", help="200 steps per fit instead of 2000")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--setups", default="joint,gaia")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    nsteps = 200 if args.quick else 2000
    out: dict = {"release": args.release, "nsteps": nsteps, "machine": {
        "python": platform.python_version(), "numpy": np.__version__, "cpus": os.cpu_count(),
        "platform": platform.platform(), "load_before": os.getloadavg(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"release": export(args.release, Path(tmp) / "release"), "checkout": ROOT}
        for setup in args.setups.split(","):
            sets = Path(tmp) / f"{setup}-sets.json"
            run_worker(ROOT, setup, nsteps, "-", sets)
            rounds = []
            for r in range(args.rounds):
                got = {}
                order = ("release", "checkout") if r % 2 == 0 else ("checkout", "release")
                for who in order:
                    chain = Path(tmp) / f"{setup}-{who}.npy"
                    got[who] = run_worker(trees[who], setup, nsteps, str(sets), chain)
                    got[who]["chain"] = np.load(chain)
                    got[who]["logz"] = np.load(str(chain) + ".logz.npy")
                old, new = got["release"], got["checkout"]
                row = {
                    "evidence_us_release": old["evidence_us_per_walker"],
                    "evidence_us_checkout": new["evidence_us_per_walker"],
                    "evidence_ratio": old["evidence_us_per_walker"] / new["evidence_us_per_walker"],
                    "fit_s_release": old["fit_s"], "fit_s_checkout": new["fit_s"],
                    "fit_ratio": old["fit_s"] / new["fit_s"],
                    "chain_max_abs_diff": float(np.max(np.abs(old["chain"] - new["chain"]))),
                    "logz_max_abs_diff": float(np.max(np.abs(old["logz"] - new["logz"]))),
                    "acceptance": (old["acceptance"], new["acceptance"]),
                }
                rounds.append(row)
                print(setup, json.dumps(row), flush=True)
            best = {
                "evidence_ratio": min(r["evidence_us_release"] for r in rounds)
                / min(r["evidence_us_checkout"] for r in rounds),
                "fit_ratio": min(r["fit_s_release"] for r in rounds)
                / min(r["fit_s_checkout"] for r in rounds),
                "chain_max_abs_diff": max(r["chain_max_abs_diff"] for r in rounds),
            }
            out[setup] = {"rounds": rounds, "best": best}
            print(setup, "best-of-rounds", json.dumps(best), flush=True)
    out["machine"]["load_after"] = os.getloadavg()
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
