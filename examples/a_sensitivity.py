"""Sensitivity matrices B(β) for astrometry X, Y and photometry (paper Fig. "general").

Each column of B^h(β) is one complex harmonic (l, m); its single non-zero entry, in row
m, is the rotated kernel [d^l(-β) k^h_l]_m: the amplitude of the e^{-imω(t-t0)} sinusoid
that the harmonic puts into channel h.  Shown at β = 0 (equator-on), 0.6 and π/2
(pole-on) for L = 7, with the selection rules of paper Sec. 2.3 checked numerically.

    python examples/a_sensitivity.py [--out DIR] [--fast]
"""

from _common import Timer, cli, save  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import numpy as np

import bayesmap as bm
from bayesmap.output import plots

BETAS = (0.0, 0.6, np.pi / 2)
CHANNELS = ("x", "y", "flux")


def observed(L: int, beta: float, channel: str, tol: float = 1e-12) -> set[tuple[int, int]]:
    """(l, m) pairs with a non-zero rotated kernel in ``channel``."""
    B = np.abs(bm.forward.complex_sensitivity(L, beta, channel))
    col = B.max(axis=0)
    l, m = bm.degrees_orders(L)
    return {(int(a), int(b)) for a, b, v in zip(l, m, col) if v > tol * B.max()}


def paper_rule(L: int, channel: str) -> set[tuple[int, int]]:
    """The paper's β = 0 selection rules (eq. k_summary; photometry from Cowan et al.)."""
    out = set()
    for l in range(L + 1):
        for m in range(-l, l + 1):
            a = abs(m)
            if channel == "x":
                ok = (l % 2 == 1 and a % 2 == 1) or (l == 2 and a == 2)
            elif channel == "y":
                ok = (l % 2 == 1 and a % 2 == 0) or (l == 2 and a == 1)
            else:
                ok = (l % 2 == 0 and a % 2 == 0) or (l == 1 and a == 1)
            if ok:
                out.add((l, m))
    return out


def lm_figure(L: int):
    """The same numbers in the paper's layout: a triangle with degree l up and order m across."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, LogNorm

    l_all, m_all = bm.degrees_orders(L)
    vals = {
        (b, c): np.abs(bm.forward.complex_sensitivity(L, b, c)).max(axis=0)
        for b in BETAS
        for c in CHANNELS
    }
    top = max(v.max() for v in vals.values())
    norm = LogNorm(vmin=1e-4 * top, vmax=top)
    fig, axes = plt.subplots(len(BETAS), len(CHANNELS), figsize=(12, 7.6), layout="constrained",
                             sharex=True, sharey=True)
    mm, ll = np.meshgrid(np.arange(-L, L + 1), np.arange(L + 1))
    impossible = (np.abs(mm) > ll).astype(float)  # |m| > l: no such harmonic (grey)
    grey = ListedColormap(["0.85"])
    extent = (-L - 0.5, L + 0.5, -0.5, L + 0.5)
    names = {"x": "astrometry X", "y": "astrometry Y", "flux": "photometry F"}
    for i, b in enumerate(BETAS):
        for j, c in enumerate(CHANNELS):
            img = np.full((L + 1, 2 * L + 1), np.nan)
            v = vals[(b, c)]
            keep = v > 1e-12 * top
            img[l_all[keep], m_all[keep] + L] = v[keep]
            ax = axes[i, j]
            ax.set_facecolor("white")
            ax.imshow(np.ma.masked_equal(impossible, 0), origin="lower", cmap=grey, extent=extent,
                      interpolation="nearest", aspect="auto")
            im = ax.imshow(np.ma.masked_invalid(img), origin="lower", cmap="viridis", norm=norm,
                           extent=extent, interpolation="nearest", aspect="auto")
            ax.set_title(f"{names[c]}, β = {b:.2f}", fontsize=10)
            if i == len(BETAS) - 1:
                ax.set_xlabel("order m")
            if j == 0:
                ax.set_ylabel("degree l")
            ax.set_xticks(range(-L, L + 1, 2))
            ax.set_yticks(range(L + 1))
    fig.colorbar(im, ax=axes, shrink=0.6, label=r"$|[d^l(-\beta)\,k^h_l]_m|$ (white: zero)")
    fig.suptitle(rf"Rotated kernels per harmonic $(l, m)$, L = {L} "
                 "(paper Fig. 'general' layout; grey: |m| > l)")
    return fig


def main(argv: list[str] | None = None) -> None:
    args = cli(__doc__, argv)
    clock = Timer()
    import matplotlib.pyplot as plt

    L = 7  # the paper's L; the matrices are tiny, so --fast changes nothing here
    n = bm.n_coeffs(L)
    print(f"L = {L}: B^h(beta) has shape (2L+1, (L+1)^2) = ({2 * L + 1}, {n})")

    print("\nnumber of observed harmonics (l, m) per channel:")
    print(f"{'beta':>8} " + " ".join(f"{c:>5}" for c in CHANNELS))
    for b in BETAS:
        print(f"{b:8.4f} " + " ".join(f"{len(observed(L, b, c)):5d}" for c in CHANNELS))

    print("\nbeta = 0 selection rules (paper Sec. 2.3):")
    for c in CHANNELS:
        got, rule = observed(L, 0.0, c), paper_rule(L, c)
        extra, missing = sorted(got - rule), sorted(rule - got)
        print(f"  {c:>4}: {len(got)} observed, matches paper rule: {got == rule}"
              + (f"; extra {extra}" if extra else "") + (f"; missing {missing}" if missing else ""))
    # X at m = 0 vanishes at every beta (the rotation-averaged photocentre lies on the spin axis)
    x06 = observed(L, 0.6, "x")
    print(f"  x at beta = 0.6 sees any m = 0 harmonic: {any(m == 0 for _, m in x06)}")
    even_astro = sorted({l for l, _ in observed(L, 0.6, "x") | observed(L, 0.6, "y") if l % 2 == 0})
    odd_flux = sorted({l for l, _ in observed(L, 0.6, "flux") if l % 2 == 1})
    print(f"  even degrees seen by astrometry at beta = 0.6: {even_astro} (paper: only l = 2)")
    print(f"  odd degrees seen by photometry at beta = 0.6: {odd_flux} (paper: only l = 1)")

    pole = np.pi / 2
    cx = bm.forward.complex_sensitivity(L, pole, "x")
    cy = bm.forward.complex_sensitivity(L, pole, "y")
    rows_x = sorted({int(r) - L for r in np.nonzero(np.abs(cx) > 1e-12 * np.abs(cx).max())[0]})
    rows_f = sorted({m for _, m in observed(L, pole, "flux")})
    print("\npole-on (beta = pi/2):")
    print(f"  astrometric sinusoid orders present: m = {rows_x} (paper: |m| = 1 only)")
    xy_diff = np.max(np.abs(np.abs(cx) - np.abs(cy)))
    print(f"  |B^x| == |B^y| to {xy_diff:.1e} (circular photocentre motion)")
    print(f"  photometric orders present: m = {rows_f} (paper: m = 0 only, a constant flux)")

    kx = np.abs(bm.forward.complex_sensitivity(L, 0.0, "x")).max(axis=0)
    l_all, _ = bm.degrees_orders(L)
    print("\nlargest |k^x| per odd degree at beta = 0 (sensitivity decays with l):")
    print("  " + ", ".join(f"l={l}: {kx[l_all == l].max():.4f}" for l in range(1, L + 1, 2)))

    fig, axes = plt.subplots(len(BETAS), len(CHANNELS), figsize=(14, 9.6), layout="constrained")
    for row, b in zip(axes, BETAS):
        plots.plot_sensitivity(L, b, channels=CHANNELS, ax=list(row))
    labels = {0.0: "equator-on", 0.6: "inclined", np.pi / 2: "pole-on"}
    for row, b in zip(axes, BETAS):
        row[0].set_ylabel(f"{labels[b]}, β = {b:.2f}\nrow m (sinusoid order)")
    fig.suptitle(rf"Sensitivity $|B^h(\beta)|$, L = {L}: one column per harmonic $(l, m)$, "
                 "white = not observed; grey lines separate degrees\n(linear scale; "
                 "sensitivity_lm.png shows the same values per (l, m) on a log scale)",
                 fontsize=12)
    save(fig, args.out / "sensitivity.png")
    save(lm_figure(L), args.out / "sensitivity_lm.png")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
