"""Campaign throughput: fits per minute at 1 and 2 workers on a dask LocalCluster, in one run.

Usage::

    python benchmarks/bench_campaign.py [--fits 16] [--L 6] [--nsteps 1200]
        [--out benchmarks/output/campaign.json]

The same campaign (``--fits`` SBC-style joint fits: a prior draw, N = 60 epochs, 32
walkers x ``--nsteps`` steps, burn nsteps/4, via :func:`bayesmap.campaign.task.sbc_tasks`) runs
into a fresh folder once per worker count.  Timed per run: cluster start-up separately,
then the wall time from the first submit to the last record (``run_campaign``'s
``seconds``), and the sum of the tasks' own wall times (``wall_s`` in their records),
i.e. the core-seconds the fits took.  Throughput = fits / wall minutes.  The same seed
gives identical fits at both worker counts (asserted), so the two runs do the same work.

The load average before and after each run is printed: this machine is shared, and a
second worker only helps if a second core is free.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from bayesmap.campaign.runner import run_campaign
from bayesmap.campaign.task import sbc_tasks


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_once(n_workers: int, fits: int, L: int, nsteps: int, folder: Path) -> dict:
    from distributed import Client, LocalCluster

    tasks = sbc_tasks(fits, L, "joint",
                      sampler={"nwalkers": 32, "nsteps": nsteps, "burn": nsteps // 4})
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    with (LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                       dashboard_address=":0") as cluster,
          Client(cluster) as client):
        client.wait_for_workers(n_workers)
        startup = time.perf_counter() - t0
        res = run_campaign(tasks, folder, executor=client, seed=1, progress=False, kind="sbc")
    load1 = os.getloadavg()
    with open(folder / "campaign.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert res.done == fits, f"{res.failed} fits failed"
    core_s = sum(float(r["wall_s"]) for r in rows)
    return {"workers": n_workers, "fits": fits, "startup_s": startup, "wall_s": res.seconds,
            "fits_per_min": fits / res.seconds * 60.0, "task_seconds_sum": core_s,
            "task_seconds_mean": core_s / fits, "load_before": load0, "load_after": load1,
            "table": [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fits", type=int, default=16)
    ap.add_argument("--L", type=int, default=6)
    ap.add_argument("--nsteps", type=int, default=1200)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, 2):
            r = run_once(w, args.fits, args.L, args.nsteps, Path(tmp) / f"w{w}")
            print(f"{w} worker(s): {r['fits_per_min']:.1f} fits/min ({r['wall_s']:.1f} s for "
                  f"{r['fits']} fits; cluster start {r['startup_s']:.1f} s; mean task "
                  f"{r['task_seconds_mean']:.2f} s; load "
                  f"{r['load_before'][0]:.2f} -> {r['load_after'][0]:.2f})", flush=True)
            out.append(r)
    assert out[0]["table"] == out[1]["table"], "the fits differ between 1 and 2 workers"
    speedup = out[1]["fits_per_min"] / out[0]["fits_per_min"]
    # one worker: the wall seconds of one fit, scheduling included
    per_fit = out[0]["wall_s"] / args.fits
    gaia = 1e6 * per_fit / 1000.0
    print(f"scaling 1 -> 2 workers: {speedup:.2f}x (ideal 2x)")
    print(f"10^6 fits at {per_fit:.2f} core-s each on 1000 cores: {gaia / 3600:.2f} h "
          f"({1e6 * per_fit / 3600:.0f} core-hours), at perfect scaling")
    meta = {"date_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "cpu": _cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
            "L": args.L, "nsteps": args.nsteps, "speedup": speedup, "core_s_per_fit": per_fit,
            "gaia_1e6_on_1000_cores_h": gaia / 3600}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        for r in out:
            r.pop("table")
        Path(args.out).write_text(json.dumps({"meta": meta, "runs": out}, indent=1),
                                  encoding="utf-8")
    print(json.dumps(meta))


if __name__ == "__main__":
    main()
