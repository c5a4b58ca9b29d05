"""Surface and inclination reconstructions (paper Fig. "recon", gallery panels 9.1 and 9.2).

Two surfaces, as in the paper, each a dark spot (contrast 0.7) plus a small GMRF
component (20% of the spot's coefficient norm), mean set to zero, at L = 10:

* ``small_midlat``  - 8% R_star spot at latitude 35°, β = 52° (inclination i = 38°);
* ``toi3884_like``  - 30% R_star spot at latitude 50°, β = 6° (i = 84°).

N = 100 epochs at random times over 3 rotations (P = 1), the same epochs for astrometry
and photometry.  Noise: none ("noiseless", σ = 1e-6 × signal rms per channel, see
``_common.py``), SNR = 100 and SNR = 10 with SNR = ||μ_h||₂/σ_h per channel (X, Y, F).
For each, astrometry only, photometry only and both are fitted two ways:

* **Bayesian** (bayesmap): emcee over β, λ and κ (γ fixed at 1; the map is marginalised
  analytically), 32 walkers; posterior mean and std maps of the map mixture.
* **grid-MAP** (the paper's estimator): β̂ minimising the penalised misfit on a 1° grid at
  the paper's λ = 1e-4, γ = 2, κ = 1 (the paper's "α = 1" is κ).

Printed per run: β true, β̂ (grid-MAP), β posterior median and 90% interval, whether it
covers the truth, the spot-latitude error of the posterior-mean (dlat) and grid-MAP
(dlat_g) maps, and the relative MSE of both maps (definitions in ``_common.py``).

    python examples/f_reconstruct.py [--out DIR] [--fast]

Full run: 18 emcee runs of 1600 steps (~4-6 min on 2 cores).  ``--fast``: L = 6,
40 epochs, 60 steps, noiseless σ = 1e-2 × rms (results then mean little; it checks
the pipeline).
"""

import _common as C  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import numpy as np

import bayesmap as bm
from bayesmap.output import plots

CASES = {
    "small_midlat": {"radius": 0.08, "lat": 35.0, "beta": 52.0, "label": r"8% $R_*$ spot, lat 35°"},
    "toi3884_like": {"radius": 0.30, "lat": 50.0, "beta": 6.0,
                     "label": r"TOI-3884-like 30% $R_*$ spot, lat 50°"},
}
SNRS = (None, 100.0, 10.0)
GMRF_SEED = 2


def snr_name(snr: float | None) -> str:
    return "noiseless" if snr is None else f"snr{snr:g}"


def thin_colorbar(ax, nbins: int = 4) -> None:
    """Fewer ticks on the horizontal colour bar plot_grid attached to ``ax`` (they overlap
    otherwise)."""
    from matplotlib.ticker import MaxNLocator

    for coll in ax.collections:
        if coll.colorbar is not None:
            coll.colorbar.ax.xaxis.set_major_locator(MaxNLocator(nbins))


def mark(ax, truth_latlon, est_latlon) -> None:
    ax.plot(np.radians(truth_latlon[1]), np.radians(truth_latlon[0]), "x", color="w", ms=8, mew=2)
    ax.plot(np.radians(est_latlon[1]), np.radians(est_latlon[0]), "+", color="c", ms=10, mew=2)


def grid_figure(case: str, spec: dict, snr: float | None, truth: np.ndarray, outs: list[C.Outcome]):
    """Rows: data mode; columns: truth, posterior mean, posterior std (Mollweide)."""
    import matplotlib.pyplot as plt

    mp0 = outs[0].map_post
    lat, lon = mp0.lat, mp0.lon
    tmap = bm.evaluate_grid(truth, lat, lon)
    vmin, vmax = float(tmap.min()), float(tmap.max())
    smax = float(max(o.std_map.max() for o in outs))
    fig = plt.figure(figsize=(15, 10.2), layout="constrained")
    i_true = 90.0 - spec["beta"]
    t_pos = C.darkest_latitude(truth)
    for r, o in enumerate(outs):
        mp = o.map_post
        ax = fig.add_subplot(3, 3, 3 * r + 1, projection="mollweide")
        plots.plot_grid(tmap, lat, lon, ax=ax, vmin=vmin, vmax=vmax, label="intensity",
                        title=f"truth, i = {i_true:.0f}° (β = {spec['beta']:.0f}°)")
        ax.plot(np.radians(t_pos[1]), np.radians(t_pos[0]), "x", color="w", ms=8, mew=2)
        thin_colorbar(ax)
        ax.text(-0.12, 0.5, o.mode, transform=ax.transAxes, rotation=90, va="center", ha="center",
                fontsize=13, weight="bold")
        ax = fig.add_subplot(3, 3, 3 * r + 2, projection="mollweide")
        plots.plot_grid(mp.mean_map, lat, lon, ax=ax, vmin=vmin, vmax=vmax,
                        label="intensity (truth's scale)",
                        title=f"{o.mode}: posterior mean\ni = {o.inc_med:.1f}° "
                              f"[{o.inc_lo:.1f}, {o.inc_hi:.1f}] (90%), true {i_true:.0f}°")
        mark(ax, t_pos, C.darkest_latitude(mp.mean))
        thin_colorbar(ax)
        ax = fig.add_subplot(3, 3, 3 * r + 3, projection="mollweide")
        plots.plot_grid(o.std_map, lat, lon, ax=ax, cmap="viridis", vmin=0.0, vmax=smax,
                        label="posterior std (mean level excluded)",
                        title=f"posterior std;  grid-MAP i = {90 - o.beta_gridmap:.0f}°\n"
                              f"rel. MSE: mean {o.rel_mse:.2f}, grid-MAP {o.rel_mse_gridmap:.2g}")
        ax.plot(np.radians(t_pos[1]), np.radians(t_pos[0]), "x", color="w", ms=8, mew=2)
        thin_colorbar(ax)
    noise = "noiseless" if snr is None else f"SNR = {snr:g} per channel"
    fig.suptitle(f"{spec['label']}, true β = {spec['beta']:.0f}°, "
                 f"L = {outs[0].map_post.mean.size ** 0.5 - 1:.0f}, "
                 f"{noise}.   × true spot, + darkest point of the posterior mean", fontsize=12)
    return fig


def overview_figure(results: dict, truths: dict, L: int):
    """Paper Fig. "recon" layout: noiseless truth and posterior means on the disc, one row per
    surface."""
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    fig, axes = plt.subplots(len(CASES), 4, figsize=(16, 4.4 * len(CASES)), layout="constrained")
    npix = 160
    for r, (case, spec) in enumerate(CASES.items()):
        truth = truths[case]
        outs = results[(case, None)]
        lat, lon = bm.lat_lon_grid(90, 180)
        tmap = bm.evaluate_grid(truth, lat, lon)
        vmin, vmax = float(tmap.min()), float(tmap.max())
        b = np.radians(spec["beta"])
        plots.plot_map(truth, kind="orthographic", beta=b, ax=axes[r, 0], vmin=vmin, vmax=vmax,
                       nlon=npix, colorbar=False,
                       title=f"truth, β = {spec['beta']:.0f}°\n{spec['label']}")
        for k, o in enumerate(outs, start=1):
            plots.plot_map(o.map_post.mean, kind="orthographic", beta=np.radians(o.beta_med),
                           ax=axes[r, k], vmin=vmin, vmax=vmax, nlon=npix, colorbar=False,
                           title=f"{o.mode} (posterior mean at median β)\n"
                                 f"β = {o.beta_med:.1f}° [{o.beta_lo:.1f}, {o.beta_hi:.1f}]; "
                                 f"grid-MAP {o.beta_gridmap:.0f}°")
        fig.colorbar(ScalarMappable(Normalize(vmin, vmax), "inferno"), ax=axes[r, :], shrink=0.85,
                     label="intensity (mean removed)")
    fig.suptitle(f"Noiseless reconstructions, L = {L} (truth's colour scale; phase 0, spot on "
                 "the central meridian; + north pole)", fontsize=12)
    return fig


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv)
    clock = C.Timer()
    if args.fast:
        L, N, nsteps, n_map, grid, n_grid = 6, 40, 60, 20, (30, 60), 31
    else:
        L, N, nsteps, n_map, grid, n_grid = 10, 100, 1600, 100, (60, 120), 91
    nl_frac = C.NOISELESS_FRACTION
    times = np.sort(np.random.default_rng(0).uniform(0.0, 3.0, N))
    print(f"L = {L}, N = {N} epochs over 3 rotations, emcee 32 walkers x {nsteps} steps "
          f"(burn {nsteps // 4})")
    print(f"noiseless: sigma = {nl_frac:g} x rms per channel; "
          f"grid-MAP at lambda = {C.PAPER_LAM:g}, gamma = {C.PAPER_GAMMA:g}, "
          f"kappa = {C.PAPER_KAPPA:g}")
    results: dict = {}
    truths: dict = {}
    n_short = 0
    for ic, (case, spec) in enumerate(CASES.items()):
        truth = C.spot_surface(L, spec["radius"], np.radians(spec["lat"]), seed=GMRF_SEED)
        truths[case] = truth
        beta = np.radians(spec["beta"])
        signal = C.simulate(L, beta, times, truth)
        norms = ", ".join(f"|{k}| = {np.linalg.norm(v):.3e}" for k, v in signal.items())
        print(f"\n=== {case}: {spec['label'].replace('$R_*$', 'R_star')}, "
              f"beta = {spec['beta']:.0f} deg (i = {90 - spec['beta']:.0f} deg); {norms}")
        print(C.table_header())
        for isnr, snr in enumerate(SNRS):
            outs = []
            for mode in C.MODES:
                model, _ = C.make_model(L, beta, times, truth, mode, snr,
                                        np.random.default_rng(100 + 10 * ic + isnr),
                                        noiseless_fraction=nl_frac)
                o = C.reconstruct(model, truth, beta, np.radians(spec["lat"]), mode=mode, snr=snr,
                                  nsteps=nsteps, seed=1, n_map=n_map, nlat=grid[0], nlon=grid[1],
                                  n_grid=n_grid)
                n_short += o.short_chain
                print(C.table_row(o) + f"  ({o.seconds:.0f} s)")
                outs.append(o)
            results[(case, snr)] = outs
            C.save(grid_figure(case, spec, snr, truth, outs),
                   args.out / f"recon_{case}_{snr_name(snr)}.png")
    C.save(overview_figure(results, truths, L), args.out / "recon_overview.png")
    print("\ncolumns: b_grid = grid-MAP beta-hat, b_med and 90% CI from emcee (deg); "
          "cov = CI covers the truth;")
    print("dlat / dlat_g = spot-latitude error of the posterior-mean / grid-MAP map (deg); "
          "relMSE / rMSE_g =")
    print("|a_hat - a|^2 / |a|^2; tau = largest autocorrelation time (steps)")
    if n_short:
        print(f"* {n_short} of {len(results) * 3} chains are shorter than 50 tau after burn-in "
              "(emcee's conservative rule; ShortChainWarning)")
    by_mode = {m: [o for outs in results.values() for o in outs if o.mode == m] for m in C.MODES}
    print("\nsummary per mode over both surfaces and all noise levels:")
    for m, os_ in by_mode.items():
        print(f"  {m:<11} median |beta error| emcee "
              f"{np.median([abs(o.beta_err) for o in os_]):5.1f} deg, "
              f"grid-MAP {np.median([abs(o.beta_gridmap - o.beta_true) for o in os_]):5.1f} deg; "
              f"90% CI covers truth {sum(o.covered for o in os_)}/{len(os_)}; median |dlat| "
              f"{np.median([abs(o.spot_lat_mean - o.spot_lat_true) for o in os_]):4.1f} deg; "
              f"median rel. MSE {np.median([o.rel_mse for o in os_]):.2f} "
              f"(grid-MAP {np.median([o.rel_mse_gridmap for o in os_]):.2g})")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
