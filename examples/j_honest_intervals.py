"""Honest uncertainties on real-like stars: the calibration study of issue 11, as campaigns.

A gallery of one- and two-spot stars (:func:`bayesmap.campaign.gallery.gallery_configs`: spot
radii 5-30% R_star, SNR 30-300 log-uniform, isotropic β, contrast 0.4-0.9), simulated at
degree L_sim = 30 — not band-limited at the fit's L = 10 — and observed at N = 100 random
epochs over 3 rotations (linear moments and flux, white noise), is fitted in several
*variants*, each a campaign in ``OUT/<variant>/`` (resumable: rerun the same command):

* ``before``   — the defaults before this study: κ ~ U(1, 8), no tempering (T = 1);
* ``kappa``    — κ ~ U(−1, 8), T = 1: the prior's range;
* ``bandlim``  — as ``kappa``, the truth band-limited at L: truncation above L;
* ``L15``, ``L20``, ``L30`` — as ``kappa``, fitted at L = 15, 20 and 30 (truth at 30, so
  ``L30`` truncates nothing): truncation, the other way;
* ``defaults`` — the package's defaults now (κ ~ U(−1, 8),
  T = bayesmap.inference.sampling.DEFAULT_TEMPERING = 4), for joint data, photometry alone
  and astrometry alone;
* ``phases``   — as ``bandlim``, but each l >= 1 coefficient's sign flipped at random: the
  spots' spectrum without their phase coherence (spot checks meaningless there).

The ``defaults`` fit all ``--n`` stars (32 walkers × 1200 steps), the diagnosis variants the
first ``--n-diagnosis`` with ``--diagnosis-steps`` (600: ~35 τ kept, enough for a 90% interval;
such chains are flagged short of 50 τ).
For ``kappa`` the exact grid posterior in β (hyperparameters summed on a grid,
:func:`bayesmap.campaign.calibration.grid_beta_interval`) is computed on the first ``--grid``
stars, to separate the sampler from the posterior.  Written: ``honest_intervals.csv`` (one row
per fit), ``honest_intervals.md`` (the table of the README) and ``honest_intervals.png``.

    python examples/j_honest_intervals.py [--out DIR] [--fast] [--jobs N] [--n 60]
        [--n-diagnosis 50] [--diagnosis-steps 600] [--grid 20]
        [--variants defaults,before,kappa,bandlim,L15,L20,L30,phases] [--confirm SEED:N,...]

``--fast``: 1 star, L = 4 (truth at 8), 40 epochs, 150 steps, two variants.

``--confirm 4049:60,5051:200``: instead, fresh galleries (seed:stars, drawn after T was fixed),
each fitted with ``before`` and ``defaults`` (joint data, 32 × 1200 steps both) in
``OUT/confirm-<seed>/``; prints β coverage and the paired median |Δβ| with a 90% bootstrap
interval of the ratio, per gallery and pooled, and writes ``honest_intervals_confirm.md``.
"""

import _common as C  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import csv
import warnings

import numpy as np

import bayesmap as bm
from bayesmap.campaign.calibration import coverage_table, grid_beta_interval
from bayesmap.campaign.runner import read_records, run_campaign
from bayesmap.campaign.gallery import gallery_configs, gallery_tasks

SEED = 2027  # the gallery; the tempering was chosen on an independent pilot gallery (seed 11)
WIDE = {"kind": "uniform", "lo": -1.0, "hi": 8.0}
NARROW = {"kind": "uniform", "lo": 1.0, "hi": 8.0}
#: (fit degree L, simulation degree L_sim, epochs N, sampler over GALLERY_SAMPLER): the study,
#: and --fast
FULL = (10, 30, 100, {})
FAST = (4, 8, 40, {"nwalkers": 16, "nsteps": 150, "burn": 50})


def variants(L: int, L_sim: int) -> dict[str, dict]:
    """name -> keyword arguments of :func:`gallery_tasks` (over the common ones)."""
    exact = {"tempering": 1.0}
    return {
        "before": {"sampler": {**exact, "priors": {"kappa": NARROW}}},
        "kappa": {"sampler": {**exact, "priors": {"kappa": WIDE}}},
        "bandlim": {"sampler": {**exact, "priors": {"kappa": WIDE}}, "band_limited": True},
        **{f"L{L + d}": {"sampler": {**exact, "priors": {"kappa": WIDE}}, "L": L + d}
           for d in (5, 10, 20)},
        "defaults": {"modes": ("joint", "photometry", "astrometry")},
        "phases": {"sampler": {**exact, "priors": {"kappa": WIDE}}, "band_limited": True,
                   "random_signs": True},
    }


def rows_of(name: str, tasks: list, records: list) -> list[dict]:
    out = []
    for t, r in zip(tasks, records):
        if r.get("status") != "done":
            continue
        b, s, c = r["truth"]["beta"], r["stats"]["beta"], r["checks"]
        sim = t.simulation
        width = s["q95"] - s["q5"]
        out.append({"variant": name, "id": t.id, "mode": sim["mode"], "L": t.model["L"], "beta": b,
                    "snr": sim["snr"], "radius": sim["spots"][0]["radius"],
                    "n_spots": len(sim["spots"]), "spot_lat_deg": r["truth"]["spot_lat_deg"],
                    "beta_med": s["median"], "beta_q5": s["q5"], "beta_q95": s["q95"],
                    "covered": int(s["q5"] <= b <= s["q95"]),
                    "z": (s["median"] - b) / (width / 3.29),
                    "kappa_med": r["stats"]["kappa"]["median"],
                    "spot_lat_covered": int(c["spot_lat_covered"]),
                    "spot_lon_covered": int(c["spot_lon_covered"]),
                    "spot_lat_covered_centre": int(c["spot_lat_covered_centre"]),
                    "pixel_coverage": c["pixel_coverage"], "seconds": r["wall_s"]})
    return out


def grid_check(folder, tasks: list, n: int) -> list[dict]:
    """emcee's 90% β interval against the exact grid posterior on the same data."""
    out = []
    for t in tasks[:n]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bm.ShortChainWarning)
            res, idata = bm.load(folder / "tasks" / t.id / "posterior.nc")
        b = float(bm.results.provenance(idata)["truth"]["beta"])
        med, lo, hi = grid_beta_interval(res)
        d = res.draws(flat=True)["beta"]
        e_lo, e_med, e_hi = np.percentile(d, [5, 50, 95])
        out.append({"id": t.id, "beta": b, "grid": (lo, med, hi), "emcee": (e_lo, e_med, e_hi),
                    "grid_covered": lo <= b <= hi, "emcee_covered": e_lo <= b <= e_hi})
        print(f"  grid {t.id}: beta {b:.3f}  grid [{lo:.3f}, {hi:.3f}]  "
              f"emcee [{e_lo:.3f}, {e_hi:.3f}]", flush=True)
    return out


def table(summaries: dict, grid: list[dict]) -> str:
    head = ("| variant | data | fits | β 90% coverage | median \\|Δβ\\| [rad] | "
            "median 90% width [rad] | spot-lat coverage (draws) | "
            "spot-lat coverage (means only) | spot-lon coverage | pixel coverage |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, by_mode in summaries.items():
        for mode, s in by_mode.items():
            lines.append(f"| {name} | {mode} | {s['n']} | {s['beta_coverage']:.2f} | "
                         f"{s['beta_abs_error_median']:.3f} | "
                         f"{s['beta_width_median']:.3f} | {s['spot_lat_covered']:.2f} | "
                         f"{s['spot_lat_covered_centre']:.2f} | {s['spot_lon_covered']:.2f} | "
                         f"{s['pixel_coverage']:.3f} |")
    if grid:
        g = np.mean([r["grid_covered"] for r in grid])
        e = np.mean([r["emcee_covered"] for r in grid])
        dm = np.median([abs(r["grid"][1] - r["emcee"][1]) for r in grid])
        note = (f"Grid posterior vs emcee (`kappa` variant, first {len(grid)} stars): "
                f"β coverage {g:.2f} (grid) vs {e:.2f} (emcee); "
                f"median |Δ median| = {dm:.4f} rad.")
        lines += ["", note]
    return "\n".join(lines)


def figure(rows: list[dict], summaries: dict):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), layout="constrained")
    labels, cov, lat, names = [], [], [], []
    for name, by_mode in summaries.items():
        for mode, s in by_mode.items():
            labels.append(f"{name}\n{mode}")
            cov.append(s["beta_coverage"])
            lat.append(s["spot_lat_covered"])
            names.append(name)
    x = np.arange(len(labels))
    for ax, vals, title, need in ((axes[0], cov, "90% β intervals covering the truth", 0.85),
                                  (axes[1], lat, "90% spot-latitude intervals covering the truth",
                                   0.80)):
        colors = ["0.7" if (ax is axes[1] and n == "phases") else "C3" if v < need else "C2"
                  for v, n in zip(vals, names)]
        ax.bar(x, vals, color=colors)
        ax.axhspan(0.85, 0.95, color="0.9", zorder=0, label="0.85-0.95")
        ax.axhline(0.9, color="k", ls="--", lw=1)
        for xi, v, n in zip(x, vals, names):
            text = "no spot" if (ax is axes[1] and n == "phases") else f"{v:.2f}"
            ax.text(xi, min(v, 0.97) + 0.03 if v < 0.86 or v > 0.94 else 0.6, text, ha="center",
                    fontsize=8)
        ax.set_xticks(x, labels, fontsize=7)
        ax.set_ylim(0, 1.1)
        ax.set_title(title)
    axes[0].legend(loc="lower left", fontsize=8)
    ax = axes[2]
    bins = np.linspace(-6, 6, 25)
    for name, color in (("before", "C3"), ("kappa", "C1"), ("defaults", "C2")):
        z = [r["z"] for r in rows if r["variant"] == name and r["mode"] == "joint"]
        if z:
            ax.hist(np.clip(z, -6, 6), bins=bins, histtype="step", lw=2, color=color,
                    label=f"{name} (joint)")
    ax.axvspan(-1.645, 1.645, color="0.9", zorder=0, label="inside the 90% interval")
    ax.set_xlabel("(median − true β) / (90% width / 3.29)")
    ax.set_ylabel("fits")
    ax.set_title("β error in units of the reported width")
    ax.legend(fontsize=8)
    return fig


def confirm(out, spec: str, jobs: int, fast: bool) -> str:
    """Coverage and paired accuracy of ``before`` against ``defaults`` on fresh galleries."""
    head = ("| gallery | stars | β coverage, before → defaults | "
            "median \\|Δβ\\| [rad], before → defaults | ratio (90% bootstrap) |")
    pairs, lines = [], [head, "|---|---:|---|---|---|"]
    rng = np.random.default_rng(0)

    def row(name: str, a: np.ndarray, b: np.ndarray, cov: str) -> str:
        idx = rng.integers(0, a.size, (4000, a.size))
        r = np.median(b[idx], axis=1) / np.median(a[idx], axis=1)
        return (f"| {name} | {a.size} | {cov} | {np.median(a):.4f} → {np.median(b):.4f} | "
                f"{np.median(b) / np.median(a):.2f} "
                f"[{np.percentile(r, 5):.2f}, {np.percentile(r, 95):.2f}] |")

    L, L_sim, N, small = FAST if fast else FULL
    spec_v = variants(L, L_sim)
    galleries = []
    for item in spec.split(","):
        parts = item.strip().split(":")
        if (len(parts) != 2 or not all(x.strip().isascii() and x.strip().isdigit() for x in parts)
                or not 1 <= int(parts[1]) <= 10_000):
            raise SystemExit("expected --confirm as seed:stars[,seed:stars...] with integers, "
                             "1 <= stars <= 10000 (e.g. 4049:60,5051:200); "
                             f"got {item!r} in {spec!r}")
        galleries.append((int(parts[0]), int(parts[1])))
    for seed, n in galleries:
        configs = gallery_configs(n, seed)
        err = {}
        for name in ("before", "defaults"):
            tasks = gallery_tasks(configs, L=L, L_sim=L_sim, n_epochs=N, prefix=f"{name}-",
                                  sampler={**small, **spec_v[name].get("sampler", {})})
            folder = out / f"confirm-{seed}" / name
            print(f"confirm {seed}: {name}, {len(tasks)} fits", flush=True)
            try:
                res = run_campaign(tasks, folder, n_workers=jobs, seed=seed, progress=not fast,
                                   kind="gallery", meta={"study": "honest intervals, confirmation",
                                                         "variant": name})
            except ValueError as exc:  # e.g. the folder holds another gallery of this seed
                raise SystemExit(f"--confirm {seed}:{n}: {exc}") from None
            if res.failed:
                print(f"  {res.failed} fits failed (see {folder / 'campaign.csv'}); "
                      "they are left out", flush=True)
            rows = rows_of(name, tasks, read_records(folder, tasks))  # the finished fits
            err[name] = {r["id"].split("-", 1)[1]: (abs(r["beta_med"] - r["beta"]), r["covered"])
                         for r in rows}
        # the stars both fitted, for every column
        common = sorted(set(err["before"]) & set(err["defaults"]))
        if not common:
            lines.append(f"| seed {seed} | 0 | no star fitted by both | | |")
            continue
        a = np.array([err["before"][k][0] for k in common])
        b = np.array([err["defaults"][k][0] for k in common])
        cov = {name: np.mean([err[name][k][1] for k in common]) for name in err}
        pairs.append((a, b))
        lines.append(row(f"seed {seed}", a, b, f"{cov['before']:.2f} → {cov['defaults']:.2f}"))
    if len(pairs) > 1:
        before, after = (np.concatenate(side) for side in zip(*pairs))
        lines.append(row(f"pooled ({len(pairs)} galleries)", before, after, ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv, jobs=(int, 2, "workers (default 2)"),
                 n=(int, 60, "stars (default 60)"),
                 n_diagnosis=(int, 50, ("stars of the diagnosis variants, the first of the gallery "
                                        "(default 50)")),
                 diagnosis_steps=(int, 600, ("emcee steps of the diagnosis variants "
                                             "(default 600, burn 1/4)")),
                 grid=(int, 20, "stars checked on the exact grid (default 20)"),
                 variants=(str, "defaults,before,kappa,bandlim,L15,L20,L30,phases",
                           "comma-separated variants"),
                 confirm=(str, "", ("seed:stars[,seed:stars]: fresh galleries, "
                                    "before vs defaults (joint)")))
    clock = C.Timer()
    if args.confirm:
        md = confirm(args.out, args.confirm, args.jobs, args.fast)
        (args.out / "honest_intervals_confirm.md").write_text(md + "\n")
        print(md)
        print(f"done in {clock}")
        return
    L, L_sim, N, sampler = FAST if args.fast else FULL
    if args.fast:
        n, names, n_grid = 1, ("kappa", "defaults"), 1
    else:
        n, names, n_grid = args.n, tuple(args.variants.split(",")), args.grid
    configs = gallery_configs(n, SEED)
    spec = variants(L, L_sim)
    unknown = sorted(set(names) - set(spec))
    if unknown:
        raise SystemExit(f"expected variants among {sorted(spec)}; got {unknown}")
    rows, summaries, grid = [], {}, []
    for name in names:
        kw = dict(spec[name])
        steps = {} if args.fast or name == "defaults" else {"nsteps": args.diagnosis_steps,
                                                             "burn": args.diagnosis_steps // 4}
        kw["sampler"] = {**sampler, **steps, **kw.get("sampler", {})}
        kw.setdefault("L", L)
        stars = (configs if name == "defaults"
                 else configs[:max(1, min(args.n_diagnosis, len(configs)))])
        tasks = gallery_tasks(stars, L_sim=L_sim, n_epochs=N, prefix=f"{name}-", **kw)
        folder = args.out / name
        print(f"{name}: {len(tasks)} fits", flush=True)
        run_campaign(tasks, folder, n_workers=args.jobs, seed=SEED, progress=not args.fast,
                     kind="gallery", meta={"study": "honest intervals", "variant": name})
        recs = read_records(folder, tasks)
        rows += rows_of(name, tasks, recs)
        summaries[name] = coverage_table(recs)
        if name == "kappa" and n_grid:
            grid = grid_check(folder, tasks, n_grid)
    with open(args.out / "honest_intervals.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    md = table(summaries, grid)
    (args.out / "honest_intervals.md").write_text(md + "\n")
    print(md)
    C.save(figure(rows, summaries), args.out / "honest_intervals.png")
    print(f"done in {clock}")


if __name__ == "__main__":
    main()
