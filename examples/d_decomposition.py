"""Row-space / null-space decomposition of a spotted surface (paper Fig. "decomposition").

The surface is the one of the paper's first reconstruction: an 8% R_star spot at latitude
35° (contrast 0.7) plus a small GMRF component (coefficient norm 20% of the spot's, the
paper's prior shape γ = 2, κ = 1), with the mean (l = 0) set to zero, at L = 10.  The
GMRF seed (2) is the one used in ``f_reconstruct.py``; it happens to give the paper's 33%.
The script also prints the spot alone (30%) and the spread over 50 seeds (~28-35%).
``bayesmap.decompose`` projects it onto Row(A(β)) and N(A(β)) of the astrometric forward
model at β = 0.91; the energy fractions are |row|²/|s|² and |null|²/|s|².

    python examples/d_decomposition.py [--out DIR] [--fast]
"""

from _common import Timer, cli, save, spot_surface  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import numpy as np

import bayesmap as bm
from bayesmap.output import plots
from bayesmap.forward.identifiability import default_times

L, BETA = 10, 0.91
RADIUS, LAT = 0.08, np.radians(35.0)
GMRF_FRACTION, SEED = 0.2, 2


def main(argv: list[str] | None = None) -> None:
    args = cli(__doc__, argv)
    clock = Timer()
    import matplotlib.pyplot as plt

    s = spot_surface(L, RADIUS, LAT, gmrf_fraction=GMRF_FRACTION, seed=SEED)
    d = bm.decompose(s, BETA, kind="astrometry")
    print(f"L = {L}, beta = {BETA}: rank A = {d.rank} of {bm.n_coeffs(L)} coefficients "
          f"(nullity {bm.n_coeffs(L) - d.rank})")
    print(f"spot + GMRF surface: row space {d.row_fraction:.1%}, null space {d.null_fraction:.1%} "
          "(paper: 33% / 67%)")
    A = bm.design_matrix(L, BETA, default_times(L), kind="astrometry")
    print(f"checks: |A s_null| / |A s| = {np.linalg.norm(A @ d.null) / np.linalg.norm(A @ s):.1e}, "
          f"row . null = {d.row @ d.null:.1e}, "
          f"|row + null - s| = {np.linalg.norm(d.row + d.null - s):.1e}")

    spot_only = bm.spot(L, RADIUS, LAT, 0.0)
    spot_only[0] = 0.0
    d0 = bm.decompose(spot_only, BETA)
    print(f"spot alone (no GMRF): row space {d0.row_fraction:.1%}, "
          f"null space {d0.null_fraction:.1%}")
    seeds = range(5 if args.fast else 50)
    surfaces = (spot_surface(L, RADIUS, LAT, gmrf_fraction=GMRF_FRACTION, seed=k) for k in seeds)
    fr = np.array([bm.decompose(surface, BETA).row_fraction for surface in surfaces])
    print(f"row fraction over GMRF seeds 0..{len(fr) - 1}: median {np.median(fr):.1%}, "
          f"range {fr.min():.1%} - {fr.max():.1%}  (the paper's 33% is for its one surface)")
    for k in (0.0, 0.1, 0.3, 0.5):
        dk = bm.decompose(spot_surface(L, RADIUS, LAT, gmrf_fraction=k, seed=SEED), BETA)
        print(f"  GMRF fraction {k:.1f}: row {dk.row_fraction:.1%}")

    l, _ = bm.degrees_orders(L)
    e_row = np.array([np.sum(d.row[l == k] ** 2) for k in range(L + 1)])
    e_null = np.array([np.sum(d.null[l == k] ** 2) for k in range(L + 1)])
    print("energy per degree (fraction of |s|^2): l: row / null")
    e = float(s @ s)
    print("  " + ", ".join(f"{k}: {e_row[k] / e:.3f}/{e_null[k] / e:.3f}" for k in range(1, L + 1)))

    nlat, nlon = (45, 90) if args.fast else (90, 180)
    lat, lon = bm.lat_lon_grid(nlat, nlon)
    maps = [bm.evaluate_grid(c, lat, lon) for c in (s, d.row, d.null)]
    vmax = float(max(np.abs(m).max() for m in maps))
    fig = plt.figure(figsize=(15, 7.6), layout="constrained")
    gs = fig.add_gridspec(2, 3, height_ratios=[1.0, 0.8])
    titles = ("surface (mean removed)\n|s|² = 100%",
              f"row space (measurable)\n{d.row_fraction:.0%} of |s|²",
              f"null space (invisible to astrometry)\n{d.null_fraction:.0%} of |s|²")
    for k, (m, t) in enumerate(zip(maps, titles)):
        ax = fig.add_subplot(gs[0, k], projection="mollweide")
        plots.plot_grid(m, lat, lon, ax=ax, cmap="RdBu_r", vmin=-vmax, vmax=vmax, title=t,
                        label="intensity - mean")
        ax.plot(0.0, LAT, "x", color="k", ms=7, mew=1.5)
    ax = fig.add_subplot(gs[1, :])
    ks = np.arange(1, L + 1)
    ax.bar(ks - 0.2, e_row[1:] / e, width=0.4, color="C0", label="row space")
    ax.bar(ks + 0.2, e_null[1:] / e, width=0.4, color="C7", label="null space")
    ax.set_xticks(ks)
    ax.set_xlabel("degree l")
    ax.set_ylabel(r"energy / $|s|^2$")
    ax.set_title("energy per degree: even l ≥ 4 are wholly null (astrometry sees odd l and l = 2); "
                 "odd l are split by the degeneracies within each order", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.suptitle(rf"Astrometric row/null-space decomposition, L = {L}, $\beta$ = {BETA} "
                 rf"({np.degrees(BETA):.0f}°); × marks the spot centre (lat 35°, lon 0)",
                 fontsize=12)
    save(fig, args.out / "decomposition.png")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
