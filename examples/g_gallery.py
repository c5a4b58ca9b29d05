"""Reconstruction gallery: accuracy and calibration over spot size, latitude, β and SNR —
a campaign.

The paper's online figure set (Fig. 9) shows reconstructions across spot configurations;
this runner scores them instead.  Grid (36 configurations): spot radius 0.08, 0.15, 0.25
R_star × latitude 30°, 50° × β = 0.3, 0.6, 1.2 rad × SNR = 100, 10 (per channel, as in
``f_reconstruct.py``), each fitted with astrometry, photometry and both (108 fits).  Each
surface is one spot (contrast 0.7) plus a small GMRF component, mean removed, L = 10,
N = 100 random epochs over 3 rotations.

**A campaign spec.**  Each (configuration, mode) is one :class:`bayesmap.campaign.task.Task`
with a ``"spot"`` simulation spec, run by :func:`bayesmap.campaign.runner.run_campaign` (dask
LocalCluster when installed, else a process pool; resumable: rerun the same command and
finished fits are kept) into ``OUT/campaign/``; ``bayesmap campaign report OUT/campaign``
renders its table and recovery plot.  Every task draws its own epochs, GMRF component
and noise from its SeedSequence child, so the three modes of a configuration see the same
surface shape but independent noise (the surface's GMRF component differs between
modes too; the spot does not).

Per fit: emcee (32 walkers × 1200 steps, burn 300; τ ≈ 14 steps, so the kept chain is
~60 τ; runs flagged by ``ShortChainWarning`` are counted), then, from each run file, the
paper's grid-MAP (λ = 1e-4, γ = 2, κ = 1) on the same data.  Tabulated: β error, whether
the 90% interval covers the truth (coverage fraction per mode), the spot-latitude error
and the relative map MSE (definitions in ``_common.py``).

Outputs ``gallery.csv`` and ``gallery_summary.png`` (and the campaign folder).

    python examples/g_gallery.py [--out DIR] [--fast] [--jobs N]

``--fast``: 2 configurations, L = 6, 40 epochs, 60 steps.  ``--jobs``: workers.
"""

import _common as C  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import csv
import itertools
import warnings

import numpy as np

import bayesmap as bm
from bayesmap.campaign.runner import read_records, run_campaign
from bayesmap.campaign.task import Task

RADII = (0.08, 0.15, 0.25)
LATS = (30.0, 50.0)
BETAS = (0.3, 0.6, 1.2)
SNRS = (100.0, 10.0)
FAST_CONFIGS = ((0.15, 30.0, 0.6, 100.0), (0.25, 50.0, 1.2, 10.0))
SEED = 2024

FIELDS = ("config", "radius", "lat_deg", "beta_rad", "beta_deg", "snr", "mode", "beta_med_deg",
          "beta_lo_deg", "beta_hi_deg", "covered", "beta_err_deg", "beta_gridmap_deg",
          "beta_gridmap_err_deg", "spot_lat_mean_deg", "spot_lat_err_deg", "spot_lat_gridmap_deg",
          "spot_lat_gridmap_err_deg", "rel_mse", "rel_mse_gridmap", "tau_max", "acceptance",
          "short_chain", "seconds")


def gallery_tasks(configs: tuple, settings: tuple) -> list[Task]:
    """The campaign spec: one task per (configuration, data mode)."""
    L, N, nsteps, _ = settings
    tasks = []
    for k, (radius, lat, beta, snr) in enumerate(configs):
        for mode in C.MODES:
            sim = {"kind": "spot", "mode": mode, "beta": beta, "radius": radius, "lat_deg": lat,
                   "lon_deg": 0.0, "contrast": 0.7, "snr": snr, "n_epochs": N, "n_rotations": 3.0,
                   "remove_mean": True, "gmrf_fraction": 0.2, "gmrf_gamma": C.PAPER_GAMMA,
                   "gmrf_kappa": C.PAPER_KAPPA}
            tasks.append(Task(f"c{k:02d}-{mode}", {"L": L, "period": 1.0},
                              {"nwalkers": 32, "nsteps": nsteps}, simulation=sim))
    return tasks


def score(task: Task, rec: dict, folder, k: int, n_map: int) -> dict:
    """One gallery row from a finished task's record and run file (plus the grid-MAP on its
    data)."""
    sim = task.simulation
    res, idata = bm.load(folder / "tasks" / task.id / "posterior.nc")
    truth = np.asarray(bm.results.provenance(idata)["truth"]["coeffs"])
    lat_true = float(sim["lat_deg"])
    st = rec["stats"]["beta"]
    b_med, b_lo, b_hi = (float(np.degrees(st[q])) for q in ("median", "q5", "q95"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        mp = bm.map_posterior(res, n_samples=n_map, seed=k, nlat=20, nlon=40)
    gm = C.grid_map(res.model, np.linspace(0.0, np.pi / 2, 91))
    e = float(truth @ truth)
    beta_deg = float(np.degrees(sim["beta"]))
    lat_mean, lat_grid = C.darkest_latitude(mp.mean)[0], C.darkest_latitude(gm.coeffs)[0]
    return {
        "config": k, "radius": sim["radius"], "lat_deg": lat_true, "beta_rad": sim["beta"],
        "beta_deg": round(beta_deg, 3), "snr": sim["snr"], "mode": sim["mode"],
        "beta_med_deg": b_med, "beta_lo_deg": b_lo, "beta_hi_deg": b_hi,
        "covered": int(b_lo <= beta_deg <= b_hi),
        "beta_err_deg": b_med - beta_deg, "beta_gridmap_deg": float(np.degrees(gm.beta_hat)),
        "beta_gridmap_err_deg": float(np.degrees(gm.beta_hat)) - beta_deg,
        "spot_lat_mean_deg": lat_mean, "spot_lat_err_deg": lat_mean - lat_true,
        "spot_lat_gridmap_deg": lat_grid, "spot_lat_gridmap_err_deg": lat_grid - lat_true,
        "rel_mse": float(np.sum((mp.mean - truth) ** 2) / e),
        "rel_mse_gridmap": float(np.sum((gm.coeffs - truth) ** 2) / e),
        "tau_max": max(s["tau"] for s in rec["stats"].values()), "acceptance": rec["acceptance"],
        "short_chain": int(rec["short_chain"]), "seconds": rec["wall_s"],
    }


def fmt_row(r: dict) -> str:
    return (f"{r['config']:3d} {r['radius']:5.2f} {r['lat_deg']:4.0f} {r['beta_deg']:5.1f} "
            f"{r['snr']:5.0f} {r['mode']:<11} {r['beta_med_deg']:6.1f} "
            f"[{r['beta_lo_deg']:5.1f},{r['beta_hi_deg']:5.1f}] "
            f"{'yes' if r['covered'] else 'no':>3} {r['beta_gridmap_deg']:6.1f} "
            f"{r['spot_lat_err_deg']:+6.1f} {r['rel_mse']:6.2f} {r['rel_mse_gridmap']:9.3g} "
            f"{r['seconds']:5.1f}")


def summary_figure(rows: list[dict], title: str):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5), layout="constrained")
    rng = np.random.default_rng(0)
    snr_color = {100.0: "C0", 10.0: "C3"}
    beta_marker = {0.3: "o", 0.6: "s", 1.2: "^"}

    def strip(ax, key, ylabel, *, log=False, absval=False):
        for i, m in enumerate(C.MODES):
            for r in (r for r in rows if r["mode"] == m):
                v = abs(r[key]) if absval else r[key]
                ax.plot(i + rng.uniform(-0.25, 0.25), v, beta_marker.get(r["beta_rad"], "o"), ms=5,
                        alpha=0.75, color=snr_color.get(r["snr"], "k"), mec="none")
            vals = [abs(r[key]) if absval else r[key] for r in rows if r["mode"] == m]
            ax.plot([i - 0.35, i + 0.35], [np.median(vals)] * 2, color="k", lw=2)
        ax.set_xticks(range(len(C.MODES)), C.MODES)
        ax.set_ylabel(ylabel)
        if log:
            ax.set_yscale("log")
        else:
            ax.axhline(0, color="0.6", lw=0.8)
        ax.grid(alpha=0.3, axis="y")

    strip(axes[0, 0], "beta_err_deg", r"$\hat\beta - \beta$ [deg] (emcee median)")
    axes[0, 0].set_title("inclination error, Bayesian (bar: median)")
    strip(axes[0, 1], "beta_gridmap_err_deg", r"$\hat\beta - \beta$ [deg] (grid-MAP)")
    axes[0, 1].set_title("inclination error, paper's grid-MAP (λ = 1e-4, γ = 2, κ = 1)")
    ymax = max(abs(r[k]) for r in rows for k in ("beta_err_deg", "beta_gridmap_err_deg")) + 3
    for a in axes[0, :2]:
        a.set_ylim(-ymax, ymax)

    ax = axes[0, 2]
    snrs = sorted({r["snr"] for r in rows}, reverse=True)
    width = 0.8 / max(len(snrs), 1)
    for j, snr in enumerate(snrs):
        fr, err = [], []
        for m in C.MODES:
            cov = [r["covered"] for r in rows if r["mode"] == m and r["snr"] == snr]
            p = float(np.mean(cov)) if cov else np.nan
            fr.append(p)
            # binomial sd (at least at 0.9)
            err.append(np.sqrt(max(p * (1 - p), 0.9 * 0.1) / max(len(cov), 1)))
        x = np.arange(len(C.MODES)) + (j - (len(snrs) - 1) / 2) * width
        ax.bar(x, fr, width=width, yerr=err, capsize=3, color=snr_color.get(snr, "k"), alpha=0.8,
               label=f"SNR {snr:g}")
        for xi, f in zip(x, fr):
            ax.text(xi, 0.02, f"{f:.2f}", ha="center", va="bottom", color="k", fontsize=9,
                    weight="bold")
    ax.axhline(0.9, color="k", ls="--", lw=1, label="nominal 0.90")
    ax.set_xticks(range(len(C.MODES)), C.MODES)
    ax.set_ylim(0, 1.25)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("fraction of 90% intervals covering the true β")
    ax.set_title("calibration of the β interval (error bar: binomial sd)")
    ax.legend(fontsize=8, loc="upper center", ncols=3)

    strip(axes[1, 0], "spot_lat_err_deg", "spot latitude error [deg] (posterior-mean map)")
    axes[1, 0].set_title("spot latitude from the darkest point of the posterior mean")
    strip(axes[1, 1], "rel_mse", r"relative MSE $|\hat a - a|^2/|a|^2$", log=True)
    for i, m in enumerate(C.MODES):  # grid-MAP for comparison: hollow
        for r in (r for r in rows if r["mode"] == m):
            axes[1, 1].plot(i + 0.38, r["rel_mse_gridmap"], "_", ms=9,
                            color=snr_color.get(r["snr"], "k"), alpha=0.6)
    axes[1, 1].axhline(1.0, color="0.5", ls=":", lw=1)
    axes[1, 1].set_title("map error: Bayesian mean (dots) vs grid-MAP (dashes at right)")

    ax = axes[1, 2]
    radii = sorted({r["radius"] for r in rows})
    for i, m in enumerate(C.MODES):
        med = [np.median([abs(r["beta_err_deg"]) for r in rows
                          if r["mode"] == m and r["radius"] == rad])
               for rad in radii]
        ax.plot(radii, med, "o-", color=f"C{i + 4}", label=m)
    ax.set_xlabel(r"spot radius [$R_*$]")
    ax.set_ylabel(r"median $|\hat\beta - \beta|$ [deg] (emcee)")
    ax.set_title("inclination error vs spot size")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    handles = [plt.Line2D([], [], ls="none", marker="o", color=c, label=f"SNR {s:g}")
               for s, c in snr_color.items()]
    handles += [plt.Line2D([], [], ls="none", marker=mk, color="0.3", label=f"β = {b:g} rad")
                for b, mk in beta_marker.items()]
    axes[0, 0].legend(handles=handles, fontsize=8, loc="upper left", ncols=2)
    fig.suptitle(title, fontsize=12)
    return fig


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv, jobs=(int, 1, "workers (default 1)"))
    clock = C.Timer()
    if args.fast:
        configs, settings = FAST_CONFIGS, (6, 40, 60, 20)
    else:
        configs, settings = tuple(itertools.product(RADII, LATS, BETAS, SNRS)), (10, 100, 1200, 40)
    L, N, nsteps, n_map = settings
    print(f"{len(configs)} configurations x {len(C.MODES)} modes; L = {L}, N = {N}, "
          f"emcee 32 x {nsteps} steps")
    tasks = gallery_tasks(configs, settings)
    folder = args.out / "campaign"
    res = run_campaign(tasks, folder, n_workers=args.jobs, seed=SEED, progress=False,
                       kind="gallery", meta={"example": "g_gallery.py", "fast": bool(args.fast)})
    print(f"campaign {folder}: {res.done} done, {res.failed} failed, {res.skipped} already done, "
          f"{res.seconds:.0f} s")
    print(f"{'cfg':>3} {'r':>5} {'lat':>4} {'beta':>5} {'SNR':>5} {'mode':<11} {'b_med':>6} "
          f"{'90% CI':>13} {'cov':>3} {'b_grid':>6} {'dlat':>6} {'relMSE':>6} "
          f"{'rMSE_grid':>9} {'sec':>5}")
    rows: list[dict] = []
    for j, (task, rec) in enumerate(zip(tasks, read_records(folder, [t.to_dict() for t in tasks]))):
        if rec["status"] != "done":
            print(f"{task.id}: {rec['status']} {rec.get('error', '')}")
            continue
        rows.append(score(task, rec, folder, j // len(C.MODES), n_map))
        print(fmt_row(rows[-1]), flush=True)

    path = args.out / "gallery.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    print(f"wrote {path}")

    print("\nsummary (medians; coverage = fraction of 90% intervals containing the true beta):")
    print(f"{'mode':<11} {'SNR':>5} {'n':>3} {'coverage':>8} {'|b_err|':>7} {'|b_err| grid':>12} "
          f"{'|dlat|':>6} {'relMSE':>6} {'relMSE grid':>11}")
    for m in C.MODES:
        for snr in sorted({r["snr"] for r in rows}, reverse=True) + [None]:
            sel = [r for r in rows if r["mode"] == m and (snr is None or r["snr"] == snr)]
            if not sel:
                continue
            def med(key: str, sel: list[dict] = sel) -> float:
                return float(np.median([abs(r[key]) for r in sel]))

            print(f"{m:<11} {'all' if snr is None else f'{snr:g}':>5} {len(sel):3d} "
                  f"{np.mean([r['covered'] for r in sel]):8.2f} {med('beta_err_deg'):7.1f} "
                  f"{med('beta_gridmap_err_deg'):12.1f} {med('spot_lat_err_deg'):6.1f} "
                  f"{med('rel_mse'):6.2f} {med('rel_mse_gridmap'):11.3g}")
    short = sum(r["short_chain"] for r in rows)
    print(f"{short}/{len(rows)} chains flagged by ShortChainWarning (kept chain < 50 tau); "
          f"median tau = {np.median([r['tau_max'] for r in rows]):.1f} steps")
    title = (f"Gallery: {len(configs)} configurations × 3 data modes (L = {L}, N = {N}, "
             f"32 walkers × {nsteps} steps); colour = SNR, marker = true β")
    C.save(summary_figure(rows, title), args.out / "gallery_summary.png")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
