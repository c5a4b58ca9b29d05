"""Jitter-amplitude planner (paper Sec. 3.1, Fig. "gaia").

Heat map of single-spot astrometric jitter at a given distance versus stellar radius and
spot radius, with the spot radius at which jitter equals the habitable-zone reflex motion
of 1, 3 and 10 Earth masses, and the spot radius reachable by an instrument precision.

    PYTHONPATH=. python examples/e_jitter_planner.py [--out DIR] [--precision-uas 7]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bayesmap.sim import jitter


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("examples/output"), help="output directory")
    ap.add_argument(
        "--fast", action="store_true", help="accepted for uniformity; the script is already fast"
    )
    ap.add_argument(
        "--distance-pc", type=float, default=10.0, help="stellar distance, pc (default 10)"
    )
    ap.add_argument(
        "--precision-uas", type=float, default=7.0, help="instrument precision, µas (default 7)"
    )
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import NullFormatter

    d = args.distance_pc
    alpha_sun = jitter.hz_reflex_amplitude_uas(1.0, d)
    f_sun = jitter.threshold_spot_fraction(1.0)
    print(f"R_sun / 1 pc = {jitter.SOLAR_RADIUS_AT_1PC_UAS:.2f} µas")
    print(
        f"alpha_HZ (Earth mass, Sun-like star, {d:g} pc) = {alpha_sun:.4f} µas "
        "(paper: 0.3 µas at 10 pc)"
    )
    print(
        f"threshold spot radius (R_star = 1) = {f_sun:.4f} R_star, coverage {f_sun**2:.2%} "
        "(paper: 3%, 0.1%)"
    )
    for r in (0.5, 1.7):
        f_r = jitter.threshold_spot_fraction(r)
        print(f"threshold spot radius (R_star = {r}) = {f_r:.4f} R_star")
    f_prec = jitter.spot_fraction_for_amplitude(args.precision_uas, 1.0, d)
    print(
        f"spot radius for {args.precision_uas:g} µas (R_star = 1, {d:g} pc) = {f_prec:.4f} R_star"
    )

    radius = np.linspace(0.5, 1.7, 241)
    spot = np.geomspace(0.01, 0.3, 241)
    grid = jitter.jitter_grid_uas(spot, radius, d)
    # jitter / alpha_HZ(1 M_earth)
    ratio = grid / jitter.hz_reflex_amplitude_uas(radius, d)[None, :]

    fig, ax = plt.subplots(figsize=(7.5, 5.6), layout="constrained")
    mesh = ax.pcolormesh(
        radius, spot, grid, norm=LogNorm(), cmap="magma", shading="auto", rasterized=True
    )
    fig.colorbar(mesh, ax=ax, pad=0.02, label=rf"single-spot jitter at {d:g} pc [$\mu$as]")
    masses = [1.0, 3.0, 10.0]
    cs = ax.contour(
        radius, spot, ratio, levels=masses, colors="cyan", linewidths=1.3, linestyles="--"
    )
    ax.clabel(cs, fmt={m: rf"$\alpha_{{\rm HZ}}$, {m:g} M$_\oplus$" for m in masses}, fontsize=8)
    cp = ax.contour(radius, spot, grid, levels=[args.precision_uas], colors="white", linewidths=1.8)
    precision_label = rf"precision {args.precision_uas:g} $\mu$as"
    ax.clabel(cp, fmt={args.precision_uas: precision_label}, fontsize=8)
    ax.set_yscale("log")
    ticks = [0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3]
    ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(r"stellar radius $R_\star$ [$R_\odot$]")
    ax.set_ylabel(r"spot radius $R_{\rm spot}/R_\star$")
    ax.set_title(
        rf"Single-spot astrometric jitter, $D = {d:g}$ pc, $C = {jitter.GAIA_G_CONTRAST}$",
        fontsize=11,
    )

    right = ax.secondary_yaxis("right", functions=(np.square, np.sqrt))
    right.set_ylabel(r"visible-disc coverage $f = (R_{\rm spot}/R_\star)^2$")
    p_exp = np.log(float(jitter.hz_period_yr(2.0))) / np.log(2.0)  # P = R^p_exp, power law
    top = ax.secondary_xaxis(
        "top",
        functions=(
            lambda r: 365.25 * np.abs(r) ** p_exp,
            lambda p: (np.abs(p) / 365.25) ** (1 / p_exp),
        ),
    )
    top.set_xlabel("HZ orbital period [days]")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "jitter_planner.png"
    fig.savefig(path, dpi=150)
    plt.close(fig)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
