"""Rank and nullity of A(β) vs L and β (paper Table 1 and Fig. "rank"), corrected.

Computes the rank of the astrometric, photometric and joint forward models numerically
(``bayesmap.rank``: singular values above 1e-9 of the largest, on 4L+4 uniform epochs)
and by counting orders and selection rules (``bayesmap.rank_by_counting`` and its closed
forms ``bayesmap.rank_formula``), and compares both with the paper's Table 1.

Near the pole the high-order sensitivities decay like powers of cos β, so at large L
the *numerical* rank falls below the structural (generic) rank well before β = π/2;
the last panel shows the smallest structural singular value against cos β.

    python examples/b_rank.py [--out DIR] [--fast]
"""

from _common import Timer, cli, save  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import numpy as np

import bayesmap as bm
from bayesmap.forward.identifiability import default_times

KINDS = ("astrometry", "photometry", "joint")
REGIMES = {"equator": 0.0, "interior": 0.6, "pole": np.pi / 2}
RTOL = 1e-9  # bayesmap.rank's default


def paper_rank(L: int, regime: str, kind: str) -> int:
    """Paper Table 1 (stated for L > 2)."""
    table = {
        "equator": (2 * L + 5, L + 2, 3 * L + 7),
        "interior": (4 * L - 2, 2 * L - 1, 6 * L - 3),
        "pole": (2, 1, 3),
    }
    return table[regime][KINDS.index(kind)]


def top_odd_degree(L: int) -> int:
    return L if L % 2 else L - 1


def smallest_structural_sv(L: int, beta: float) -> float:
    """Astrometry: σ_r / σ_1 with r the structural (interior) rank.

    Computed on the epochs bayesmap.rank uses.  Pole-on only |m| = 1 is seen; order m of the
    top odd degree fades like cos^{|m|-1} β, so the smallest structural singular value goes
    like cos^(l_top - 1) β.
    """
    A = bm.design_matrix(L, beta, default_times(L), kind="astrometry")
    s = np.linalg.svd(A, compute_uv=False)
    kind = "astrometry"
    r = bm.rank_by_counting(L, "interior", kind)
    return float(s[r - 1] / s[0])


def main(argv: list[str] | None = None) -> None:
    args = cli(__doc__, argv)
    clock = Timer()
    import matplotlib.pyplot as plt

    Lmax = 10 if args.fast else 20
    Ls = np.arange(1, Lmax + 1)
    L_beta = (10,) if args.fast else (10, 20)
    betas = np.linspace(0.0, np.pi / 2, 13 if args.fast else 61)

    num = {
        (L, g, k): bm.rank(int(L), b, kind=k)
        for L in Ls
        for g, b in REGIMES.items()
        for k in KINDS
    }
    cnt = {(L, g, k): bm.rank_by_counting(int(L), g, k) for L in Ls for g in REGIMES for k in KINDS}

    # ---------------------------------------------------------------- the table
    print("rank(A): numerical (bayesmap.rank at beta = 0, 0.6, pi/2); "
          "'!' marks a difference from the")
    print("rank derived by counting (bayesmap.rank_by_counting), "
          "'*' a difference from paper Table 1 (L > 2)")
    head = "  L  (L+1)^2 |" + "|".join(f" {g:^21} " for g in REGIMES)
    print(head)
    print("             |" + "|".join(" astro  photo  joint  " for _ in REGIMES))
    for L in Ls:
        cells = []
        for g in REGIMES:
            parts = []
            for k in KINDS:
                v = num[(L, g, k)]
                if v != cnt[(L, g, k)]:
                    flag = "!"
                elif L > 2 and v != paper_rank(int(L), g, k):
                    flag = "*"
                else:
                    flag = " "
                parts.append(f"{v:5d}{flag}")
            cells.append(" ".join(parts) + " ")
        print(f"{L:3d}  {(L + 1) ** 2:7d} |" + "|".join(" " + c for c in cells))
    mismatch = sum(num[key] != cnt[key] for key in num)
    print(f"numerical rank == counted rank in {len(num) - mismatch}/{len(num)} cases")

    print(f"\ncorrected Table 1 (bayesmap.rank_formula, L >= 5; verified above for L <= {Lmax}):")
    print(f"  {'regime':<9} {'kind':<11} {'L odd':>8} {'L even':>8} {'paper':>8}")
    sym = {
        ("equator", "astrometry"): ("2L+5", "2L+3", "2L+5"),
        ("equator", "photometry"): ("L+2", "L+3", "L+2"),
        ("equator", "joint"): ("3L+7", "3L+6", "3L+7"),
        ("interior", "astrometry"): ("4L-3", "4L-7", "4L-2"),
        ("interior", "photometry"): ("2L-1", "2L+1", "2L-1"),
        ("interior", "joint"): ("6L-4", "6L-6", "6L-3"),
        ("pole", "astrometry"): ("2", "2", "2"),
        ("pole", "photometry"): ("1", "1", "1"),
        ("pole", "joint"): ("3", "3", "3"),
    }
    for g in REGIMES:
        for k in KINDS:
            odd, even, paper = sym[(g, k)]
            ok = all(bm.rank_formula(L, g, k) == cnt[(L, g, k)] for L in Ls if L >= 5)
            if odd == paper and even == paper:
                note = ""
            elif odd == paper:
                note = "  <- differs for even L"
            else:
                note = "  <- differs"
            check = "" if ok else "  (formula != count!)"
            print(f"  {g:<9} {k:<11} {odd:>8} {even:>8} {paper:>8}{note}{check}")
    print("  why: the X row of order m = 0 vanishes at every beta "
          "(the rotation-averaged photocentre lies on")
    print("  the projected spin axis), so the interior astrometric rank is 4L-3, not 4L-2, "
          "for odd L; for even")
    print("  L the top degree l = L is invisible to astrometry (even l > 2) "
          "and visible to photometry.")
    print("  Joint = astrometry + photometry in every case (the two see complementary degrees).")

    # ------------------------------------------------------- numerical rank near the pole
    print(f"\nnumerical rank vs beta (rtol = {RTOL:g}) against the structural interior rank:")
    rb = {(L, k): np.array([bm.rank(L, b, kind=k) for b in betas]) for L in L_beta for k in KINDS}
    for L in L_beta:
        for k in KINDS:
            struct = bm.rank_by_counting(L, "interior", k)
            r = rb[(L, k)]
            inner = (betas > 0) & (betas < np.pi / 2)
            low = betas[inner][r[inner] < struct]
            if low.size:
                b_low = low.min()
                first = f"first below at beta = {b_low:.3f} rad ({np.degrees(b_low):.0f} deg)"
            else:
                first = "never below on this grid"
            print(f"  L = {L:2d} {k:<11}: structural {struct:3d}; {first}; at beta = 1.2: "
                  f"{bm.rank(L, 1.2, kind=k)}")
    Ls_sv = (5, 10) if args.fast else (5, 10, 15, 20)
    cosb = np.geomspace(0.02, np.cos(0.3), 14 if args.fast else 40)
    sv = {
        L: np.array([smallest_structural_sv(L, float(np.arccos(c))) for c in cosb])
        for L in Ls_sv
    }
    print("  astrometry: sigma_r/sigma_1 (r = structural rank) ~ cos(beta)^p near the pole, "
          "expected")
    print("  p = l_top - 1 with l_top the largest odd degree <= L "
          "(order m = l_top fades as cos^(m-1)):")
    for L in Ls_sv:
        fit = (cosb < 0.5) & (sv[L] > 1e-13)  # above the rounding floor
        p = np.polyfit(np.log(cosb[fit]), np.log(sv[L][fit]), 1)[0] if fit.sum() >= 3 else np.nan
        print(f"    L = {L:2d}: fitted p = {p:5.2f}, expected {top_odd_degree(L) - 1:2d}; "
              f"sigma_r/sigma_1 at beta = 1.2: {smallest_structural_sv(L, 1.2):.1e}")

    # ------------------------------------------- is col(A(beta)) invariant with beta?
    # Paper Sec. 2.5.2 argues the column space does not depend on beta, so beta is not
    # identifiable without a prior.  Test: fit noiseless data made at beta0 = 0.9 by least
    # squares at other beta; an invariant column space would fit exactly everywhere.
    Lc = 6 if args.fast else 10
    tc = np.sort(np.random.default_rng(0).uniform(0.0, 3.0, 4 * Lc + 4))
    sc = bm.gmrf(Lc, 1.0, 2.0, 1.0, rng=0)
    print(f"\ncolumn-space invariance (L = {Lc}, random GMRF surface, data at beta0 = 0.9): "
          "relative residual")
    print("of the best least-squares fit at other beta (0 = the data are in col A(beta)):")
    for k in KINDS[:2]:
        y = bm.design_matrix(Lc, 0.9, tc, kind=k) @ sc
        res = []
        for b in (0.3, 0.7, 0.85, 0.9, 0.95, 1.1, 1.4):
            A = bm.design_matrix(Lc, b, tc, kind=k)
            a = np.linalg.lstsq(A, y, rcond=1e-10)[0]
            res.append(f"{b:.2f}: {np.linalg.norm(A @ a - y) / np.linalg.norm(y):.0e}")
        print(f"  {k:<11} " + ", ".join(res))
    print("  photometry: invariant (away from the pole), as the paper says.  "
          "astrometry: NOT invariant -- at")
    print("  the orders reached by a single degree (the top odd degree's |m| >= l_top - 1) "
          "the X and Y rows are")
    print("  proportional with a beta-dependent ratio, so noiseless astrometry pins beta.  "
          "The misfit at a wrong")
    print("  beta is ~1e-5..1e-3 of the signal, so this matters only at SNR >~ 1e4; "
          "otherwise the prior is what")
    print("  constrains beta, as the paper argues.")

    # ---------------------------------------------------------------- figure
    colors = {"astrometry": "C0", "photometry": "C1", "joint": "C2"}
    styles = {"equator": ("o", "-"), "interior": ("s", "--"), "pole": ("^", ":")}
    fig, axes = plt.subplots(2, 2, figsize=(13, 9.5), layout="constrained")
    ax = axes[0, 0]
    ax.plot(Ls, (Ls + 1) ** 2, color="r", lw=2, label=r"$(L+1)^2$ (all harmonics)")
    for k in KINDS:
        for g, (mk, ls) in styles.items():
            nullity = [(L + 1) ** 2 - num[(L, g, k)] for L in Ls]
            ax.plot(Ls, nullity, marker=mk, ls=ls, ms=4, color=colors[k], label=f"{k}, {g}")
    ax.set_xlabel("maximum degree L")
    ax.set_ylabel(r"nullity $(L+1)^2 - \mathrm{rank}\,A(\beta)$")
    ax.set_title("null-space dimension (numerical)")
    ax.legend(fontsize=7, ncols=2)
    ax.grid(alpha=0.3)

    ax = axes[0, 1]
    for k in KINDS:
        for g, (mk, ls) in styles.items():
            ax.plot(Ls, [num[(L, g, k)] for L in Ls], marker=mk, ls="none", ms=5, color=colors[k])
            Lp = Ls[Ls > 2]
            paper_ranks = [paper_rank(int(L), g, k) for L in Lp]
            ax.plot(Lp, paper_ranks, ls=ls, lw=1, color=colors[k], alpha=0.6)
    for k in KINDS:
        ax.plot([], [], color=colors[k], lw=6, label=k)
    for g, (mk, ls) in styles.items():
        ax.plot([], [], color="k", marker=mk, ls=ls, lw=1,
                label=f"{g}: numerical (marker), paper (line)")
    ax.set_xlabel("maximum degree L")
    ax.set_ylabel(r"rank $A(\beta)$")
    ax.set_title(r"rank vs L at $\beta$ = 0, 0.6, $\pi/2$: numerical vs paper")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)

    ax = axes[1, 0]
    for L, lw in zip(L_beta, (1.2, 2.0)):
        for k in KINDS:
            ax.plot(np.degrees(betas), rb[(L, k)], color=colors[k], lw=lw, label=f"{k}, L = {L}")
            ax.axhline(bm.rank_by_counting(L, "interior", k), color=colors[k], lw=0.8, ls=":")
    ax.set_xlabel(r"sub-observer latitude $\beta$ [deg]  (0 = equator-on, 90 = pole-on)")
    ax.set_ylabel(r"numerical rank $A(\beta)$")
    ax.set_title("rank vs β (dotted: structural interior rank)")
    ax.legend(fontsize=7, ncols=2)
    ax.grid(alpha=0.3)

    ax = axes[1, 1]
    for i, L in enumerate(Ls_sv):
        ax.loglog(cosb, sv[L], "o-", ms=3, color=f"C{i}", label=f"L = {L}")
        p = top_odd_degree(L) - 1
        ax.loglog(cosb, sv[L][-1] * (cosb / cosb[-1]) ** p, ls=":", color=f"C{i}", lw=0.8)
    ax.axhline(RTOL, color="k", ls="--", lw=1, label=f"rank threshold rtol = {RTOL:g}")
    ax.set_xlabel(r"$\cos\beta$  (pole-on at the left)")
    ax.set_ylabel(r"$\sigma_r/\sigma_1$, r = structural rank")
    ax.set_title("astrometry: smallest structural singular value\n"
                 r"(dotted: $\propto\cos^{l_{top}-1}\beta$, "
                 r"$l_{top}$ = largest odd degree $\leq L$)", fontsize=10)
    ax.set_ylim(1e-18, 3.0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.suptitle("Identifiability of the surface: rank and nullity of the forward model",
                 fontsize=13)
    save(fig, args.out / "rank.png")
    print(f"runtime {clock}")


if __name__ == "__main__":
    main()
