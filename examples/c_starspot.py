"""Astrometric signal of a single starspot over one rotation (paper Figs. "starspot", "starspot2").

Figure 1: an 8% R_star spot (latitude 30°, our choice: the caption gives none) seen at
sub-observer latitudes β from 0 (equator-on) to π/2 (pole-on).  Figure 2: a 10% R_star
spot at latitudes 0..60° seen at β = 30°.  Both at L = 25, contrast 0.7, unspotted
intensity 1, from ``bayesmap.spot`` and ``bayesmap.design_matrix``.

X and Y are first moments in stellar radii (CONVENTIONS.md); the photocentre is
(X, Y)/F, which for a small spot differs from (X, Y) by well under 1% (printed).

    python examples/c_starspot.py [--out DIR] [--fast]
"""

from _common import Timer, cli, save  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import numpy as np

import bayesmap as bm
from bayesmap.output import plots

CONTRAST = 0.7


def signals(L: int, coeffs: np.ndarray, beta: float, phase: np.ndarray) -> tuple[np.ndarray, ...]:
    """X, Y (stellar radii) and F over rotational phase (period 1, t0 = 0)."""
    n = phase.size
    xy = bm.design_matrix(L, beta, phase, kind="astrometry") @ coeffs
    f = bm.design_matrix(L, beta, phase, kind="photometry") @ coeffs
    return xy[:n], xy[n:], f


def sky_position(lat: float, lon: float, beta: float, phase: np.ndarray) -> np.ndarray:
    """Sky (depth toward observer, X, Y) of a body point, R = R_y(β) R_z(ω t) (CONVENTIONS.md)."""
    n = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    c, s = np.cos(2 * np.pi * phase), np.sin(2 * np.pi * phase)
    rz = np.stack([c * n[0] - s * n[1], s * n[0] + c * n[1], np.full_like(c, n[2])], axis=-1)
    cb, sb = np.cos(beta), np.sin(beta)
    depth = cb * rz[:, 0] + sb * rz[:, 2]
    sky_y = -sb * rz[:, 0] + cb * rz[:, 2]
    return np.stack([depth, rz[:, 1], sky_y], axis=-1)


def hidden(lat: float, radius: float, beta: float, phase: np.ndarray) -> np.ndarray:
    """True where the whole spot cap is behind the limb (centre more than 90° + cap radius away)."""
    depth = sky_position(lat, 0.0, beta, phase)[:, 0]
    return depth < -radius  # cos(90° + α) = -sin α = -radius


def draw_signals(axes, curves, phase, *, hidden_masks=None) -> None:
    """Three panels: X(t), Y(t) and the X-Y track, in units of 1e-3 R_star."""
    ax_x, ax_y, ax_xy = axes
    for (label, x, y), color, mask in zip(curves, [f"C{i}" for i in range(len(curves))],
                                          hidden_masks or [None] * len(curves)):
        ax_x.plot(phase, 1e3 * x, color=color, label=label)
        ax_y.plot(phase, 1e3 * y, color=color)
        ax_xy.plot(1e3 * x, 1e3 * y, color=color)
        if mask is not None and mask.any():
            d = np.diff(mask.astype(int))
            for idx, mk in ((np.flatnonzero(d == 1), "v"), (np.flatnonzero(d == -1) + 1, "^")):
                for k in idx:  # egress (v: spot leaves view) and ingress (^: spot returns)
                    for ax, xx, yy in ((ax_x, phase[k], 1e3 * x[k]), (ax_y, phase[k], 1e3 * y[k]),
                                       (ax_xy, 1e3 * x[k], 1e3 * y[k])):
                        ax.plot(xx, yy, mk, color="0.45", ms=6, zorder=5)
    for ax, lab in ((ax_x, r"$X$ [$10^{-3}R_*$]"), (ax_y, r"$Y$ [$10^{-3}R_*$]")):
        ax.set_xlabel(r"rotational phase $t/P$")
        ax.set_ylabel(lab)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
    ax_xy.set_xlabel(r"$X$ [$10^{-3}R_*$] (sky right)")
    ax_xy.set_ylabel(r"$Y$ [$10^{-3}R_*$] (sky up)")
    ax_xy.plot(0, 0, "k+", ms=8)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.grid(alpha=0.3)
    ax_x.legend(fontsize=8, loc="best")


def main(argv: list[str] | None = None) -> None:
    args = cli(__doc__, argv)
    clock = Timer()
    import matplotlib.pyplot as plt

    L = 12 if args.fast else 25
    phase = np.linspace(0.0, 1.0, 181 if args.fast else 721)
    npix = 120 if args.fast else 220  # orthographic image size (its cost grows as npix^2 L^2)
    print(f"L = {L}, {phase.size} epochs over one rotation (period 1, t0 = 0)")

    # ------------------------------------------------------------------ figure 1
    r1, lat1 = 0.08, np.radians(30.0)
    s1 = bm.spot(L, r1, lat1, 0.0, contrast=CONTRAST)
    betas = (0.0, np.pi / 8, np.pi / 4, 3 * np.pi / 8, np.pi / 2)
    curves = []
    print(f"\n8% R_star spot at latitude 30 deg, contrast {CONTRAST}: peak displacement vs beta")
    print(f"{'beta':>8} {'max|X|':>10} {'max|Y|':>10} {'max r':>10} {'min F':>8} "
          f"{'|XY/F - XY|/max':>16}")
    for b in betas:
        x, y, f = signals(L, s1, b, phase)
        r = np.hypot(x, y)
        pc_err = max(np.max(np.abs(x / f - x)), np.max(np.abs(y / f - y))) / r.max()
        print(f"{b:8.4f} {np.max(np.abs(x)):10.3e} {np.max(np.abs(y)):10.3e} {r.max():10.3e} "
              f"{f.min():8.5f} {pc_err:16.2e}")
        curves.append((rf"$\beta$ = {np.degrees(b):.1f}°", x, y))
    x, y, _ = signals(L, s1, np.pi / 2, phase)
    r = np.hypot(x, y)
    spread = r.max() - r.min()
    print(f"pole-on: |photocentre| = {r.mean():.6e} R_star, max - min = {spread:.1e} "
          f"(relative {spread / r.mean():.1e}); circular to 1e-10: {spread < 1e-10}")
    eq = signals(L, s1, 0.0, phase)
    eq0 = signals(L, bm.spot(L, r1, 0.0, 0.0, contrast=CONTRAST), 0.0, phase)
    ratio = np.max(np.abs(eq[1])) / np.max(np.abs(eq[0]))
    print(f"equator-on, spot at lat 30: max|Y| / max|X| = {ratio:.3f} "
          "(an arc: the spot is off the equator)")
    ratio0 = np.max(np.abs(eq0[1])) / np.max(np.abs(eq0[0]))
    print(f"equator-on, spot at lat 0:  max|Y| / max|X| = {ratio0:.1e} "
          "(back and forth along X only, as the paper describes)")

    fig = plt.figure(figsize=(15, 4.6), layout="constrained")
    gs = fig.add_gridspec(1, 4, width_ratios=[1.05, 1.2, 1.2, 1.0])
    ax0 = fig.add_subplot(gs[0])
    plots.plot_map(s1, kind="orthographic", beta=0.0, phase=0.0, ax=ax0, cmap="inferno", nlon=npix,
                   title=f"8% $R_*$ spot at lat 30°, L = {L}\nseen equator-on (β = 0), phase 0")
    axes = [fig.add_subplot(gs[k]) for k in (1, 2, 3)]
    draw_signals(axes, curves, phase)
    axes[0].set_title("photocentre X over one rotation")
    axes[1].set_title("photocentre Y over one rotation")
    axes[2].set_title("X–Y track (pole-on: a circle)")
    save(fig, args.out / "starspot.png")

    # ------------------------------------------------------------------ figure 2
    r2, beta2 = 0.10, np.radians(30.0)
    lats = np.radians([0.0, 15.0, 30.0, 45.0, 60.0])
    curves, masks = [], []
    print("\n10% R_star spot seen at beta = 30 deg: displacement vs spot latitude")
    print(f"{'lat':>5} {'max r':>10} {'rms r':>10} {'p2p X':>10} {'p2p Y':>10} {'hidden':>8} "
          f"{'max r while hidden / max r':>28}")
    for la in lats:
        s = bm.spot(L, r2, la, 0.0, contrast=CONTRAST)
        x, y, _ = signals(L, s, beta2, phase)
        rr = np.hypot(x, y)
        hid = hidden(la, r2, beta2, phase)
        leak = rr[hid].max() / rr.max() if hid.any() else float("nan")
        print(f"{np.degrees(la):5.0f} {rr.max():10.3e} {np.sqrt(np.mean(rr**2)):10.3e} "
              f"{np.ptp(x):10.3e} {np.ptp(y):10.3e} {hid.mean():8.1%} {leak:28.2e}")
        curves.append((rf"$\lambda$ = {np.degrees(la):.0f}°", x, y))
        masks.append(hid)
    print("(the peak |r| is the same for every latitude: it is reached where the spot is 45 deg "
          "from the disc")
    print(" centre, which every track here crosses.  The peak-to-peak X swing shrinks toward "
          "high latitude,")
    print(" but the rms |r| grows there because the spot stays in view longer; "
          "'less variation at higher")
    print(" latitude' (paper) holds for the X swing, not for every measure)")
    print("(while the spot is hidden the L-truncated signal is not exactly zero: "
          "that is the ringing of the")
    print(" degree-L expansion of a sharp cap; it shrinks as L grows)")

    fig = plt.figure(figsize=(15, 4.6), layout="constrained")
    gs = fig.add_gridspec(1, 4, width_ratios=[1.05, 1.2, 1.2, 1.0])
    ax0 = fig.add_subplot(gs[0])
    s_eq = bm.spot(L, r2, 0.0, 0.0, contrast=CONTRAST)
    plots.plot_map(s_eq, kind="orthographic", beta=beta2, phase=0.0, ax=ax0, cmap="inferno",
                   nlon=npix,
                   title=f"10% $R_*$ equatorial spot, L = {L}\nseen at β = 30°, phase 0")
    for i, la in enumerate(lats):  # where the other latitudes' spots would sit at phase 0
        p = sky_position(la, 0.0, beta2, np.zeros(1))[0]
        if p[0] > 0:
            ax0.annotate(f"{np.degrees(la):.0f}°", xy=(p[1], p[2]), xytext=(p[1] + 0.35, p[2]),
                         color=f"C{i}", fontsize=8, va="center",
                         arrowprops={"arrowstyle": "->", "color": f"C{i}", "lw": 1})
    axes = [fig.add_subplot(gs[k]) for k in (1, 2, 3)]
    draw_signals(axes, curves, phase, hidden_masks=masks)
    axes[0].set_title("X over one rotation (v egress, ^ ingress)")
    axes[1].set_title("Y over one rotation")
    axes[2].set_title("X–Y track, β = 30°")
    save(fig, args.out / "starspot2.png")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
