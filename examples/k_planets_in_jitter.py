"""Planets in the jitter: injection and recovery by the orbit alone, the joint model and photometry.

Two cases, each with injections of a planet on an isotropic orbit around a spotted star:

* ``sun_earth``: a Sun-like star at 10 pc (θ★ = 0.465 mas, P_rot = 25.4 d, M★ ~ N(1, 0.05))
  with an Earth-mass planet at P = 365.25 d (a₀ ≈ 0.30 µas), seen by a sub-µas mission
  (200 along-scan epochs in 100 pairs over 5 years, σ = 0.2 µas), with 1-3 spots of radius
  0.04-0.12 R★ giving a photocentre jitter of ~0.1-1 µas;
* ``mdwarf_jupiter``: an active M dwarf at 5 pc (R★ = 0.4 R☉, θ★ = 0.372 mas, P_rot = 4 d,
  M★ ~ N(0.4, 0.04)) with a Jupiter-mass planet at P = 50 d (a₀ ≈ 0.093 mas), on the real
  scan law of the ESA Gaia DR4 epoch-astrometry sample in ``tests/data`` (its 672 CCD rows
  in 71 transits, their times, scan angles, parallax factors and σ ≈ 0.1 mas), with 1-3
  spots of radius 0.15-0.35 R★ (jitter ~0.01-0.04 mas).

The spots are circular caps expanded to L = 15; every fit uses L = 4, so no truth is a
draw of the fitted prior.  Each injection is fitted three ways on the same data:

* (a) ``white``: the orbit, the five astrometric parameters and an excess-noise term
  ``excess_noise_along_scan`` (half-normal) in quadrature, no map, T = 1: what Gaia orbit
  fitters do;
* (b) ``joint``: the orbit with the marginalised map (β, Ω, λ, κ sampled), at the
  package's default tempering T = 4;
* (c) ``joint_phot``: (b) with a simultaneous light curve (σ_F = 5e-5 for the Sun, 1e-3 per
  transit for the M dwarf).

All share the orbit's priors: P log-uniform over the case's range, e uniform on [0, 0.95],
M₀ uniform, and N(0, s²) Thiele–Innes constants.  The mass comes from
``bayesmap.output.planets.planet_posterior`` (the full mass function, the marginalised
parallax, the stellar-mass prior).  The false-positive rate comes from spot-only data
(no planet) of each case: the Bayes factor of one planet against none with the same
model, priors and tempering, for (a) and (b), as the mean over the no-planet posterior of
the orbit's evidence ratio integrated on a grid
(``bayesmap.inference.nested.periodogram_bayes_factor``, checked against dynesty in the
tests): nested sampling itself needs ~10⁵ sequential evaluations for these narrow,
multi-modal period posteriors.  (b) at T = 4 (``joint_T4``, the package's default
tempering) is fitted for the first ``--tempered-draws`` injections.

Each record is a JSON file in ``--out``/records, so an interrupted run resumes where it
stopped.  ``--draws`` injections and ``--nulls`` spot-only stars per case:

    PYTHONPATH=. python examples/k_planets_in_jitter.py --draws 50 --nulls 8 --jobs 2
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import _common as C
import numpy as np

import bayesmap as bm
from bayesmap.inference.nested import periodogram_bayes_factor, without_planets
from bayesmap.output.planets import EARTH_MASS, JUPITER_MASS, planet_posterior

HERE = Path(__file__).resolve().parent
SAMPLE = HERE.parent / "tests" / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
MAS_PER_RAD = 206264806.2
AU_M, PC_M, RSUN_M = 1.495978707e11, 3.0857e16, 6.957e8
L_TRUTH, L_FIT = 15, 4
MODELS = ("white", "joint", "joint_phot", "joint_T4")

CASES: dict[str, dict[str, Any]] = {
    "sun_earth": {"distance_pc": 10.0, "radius_rsun": 1.0, "rotation": 25.4,
                  "stellar_mass": (1.0, 0.05), "planet_mass": EARTH_MASS, "orbital_period": 365.25,
                  "period_range": (30.0, 3000.0), "thiele_innes_sd": 1e-3, "sigma": 2e-4,
                  "spot_radius": (0.04, 0.12), "phot_sigma": 5e-5, "scan": "sub_uas"},
    "mdwarf_jupiter": {"distance_pc": 5.0, "radius_rsun": 0.4, "rotation": 4.0,
                       "stellar_mass": (0.4, 0.04), "planet_mass": JUPITER_MASS,
                       "orbital_period": 50.0, "period_range": (20.0, 1000.0),
                       "thiele_innes_sd": 0.3, "sigma": None, "spot_radius": (0.3, 0.6),
                       "phot_sigma": 1e-3, "scan": "gaia_sample"},
}


# ----------------------------------------------------------------------------- the stars
def scan_of(case: dict[str, Any], rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """(times, scan angles, parallax factors, σ) of the case's scan law."""
    if case["scan"] == "gaia_sample":
        real = bm.read_gaia_epoch_astrometry(SAMPLE)
        return real.times, real.scan_angle, real.parallax_factor, real.sigma
    t, psi, fpar = bm.gaia_scan_law(1826.0, n_pairs=100, ecliptic_latitude=0.4, rng=rng)
    return t, psi, fpar, np.full(t.size, case["sigma"])


def transit_times(t: np.ndarray) -> np.ndarray:
    """One photometric epoch per transit: the mean time of each group of rows < 0.1 d apart."""
    cut = np.flatnonzero(np.diff(np.sort(t)) > 0.1) + 1
    return np.array([g.mean() for g in np.split(np.sort(t), cut)])


def simulate(case_name: str, draw: int, with_planet: bool) -> dict[str, Any]:
    """One star of the case: its data, its truth."""
    case = CASES[case_name]
    rng = np.random.default_rng([list(CASES).index(case_name), draw, int(with_planet)])
    theta = case["radius_rsun"] * RSUN_M / (case["distance_pc"] * PC_M) * MAS_PER_RAD
    parallax = 1000.0 / case["distance_pc"]
    t, psi, fpar, sigma = scan_of(case, rng)
    beta = np.arcsin(rng.uniform(-1, 1))  # an isotropic spin axis
    omega = rng.uniform(0, 2 * np.pi)
    k = int(rng.integers(1, 4))
    coeffs = bm.spots(L_TRUTH, rng.uniform(*case["spot_radius"], k),
                      np.arcsin(rng.uniform(-np.sin(1.0), np.sin(1.0), k)),
                      rng.uniform(0, 2 * np.pi, k), contrast=rng.uniform(0.4, 0.8, k))
    m_star = float(bm.Normal(*case["stellar_mass"]).truncate(0, np.inf)
                   .sample_quantiles(rng.uniform()))
    truth: dict[str, Any] = {"beta": beta, "position_angle": omega, "stellar_mass": m_star,
                             "spots": k}
    orbits = []
    if with_planet:
        mp, P = case["planet_mass"], case["orbital_period"]
        a_rel = ((m_star + mp) * (P / 365.25) ** 2) ** (1 / 3)  # AU
        a0 = a_rel * mp / (m_star + mp) * parallax  # mas
        inc, node, peri = np.arccos(rng.uniform(-1, 1)), rng.uniform(0, np.pi), \
            rng.uniform(0, 2 * np.pi)
        e, M0 = rng.uniform(0.0, 0.4), rng.uniform(0, 2 * np.pi)
        A, B, F, G = bm.thiele_innes(a0, inc, node, peri)
        orbits.append({"orbital_period": P, "eccentricity": e, "mean_anomaly": M0,
                       "thiele_innes": (float(A), float(B), float(F), float(G))})
        truth.update(mass=mp, a0_mas=a0, orbital_period=P, eccentricity=e)
    motion = {"ra_offset": 0.3, "dec_offset": -0.2, "parallax": parallax, "pmra": -120.0,
              "pmdec": 340.0}
    common = {"position_angle": omega, "angular_radius": theta, "sigma": 1e-12,
              "parallax_factor": fpar, "period": case["rotation"], "rng": 0}
    clean = bm.observe_along_scan(coeffs, beta, t, psi, astrometric=motion, orbits=orbits,
                                  **common).w
    spots_only = bm.observe_along_scan(coeffs, beta, t, psi, **common).w
    values = clean + sigma * rng.standard_normal(t.size)  # each row at its own σ
    data = bm.AlongScanData(t, values, sigma, psi, parallax_factor=fpar, unit="mas")
    tp = transit_times(t)
    flux = bm.design_matrix(L_TRUTH, beta, tp, period=case["rotation"], kind="photometry") @ coeffs
    phot = bm.PhotometricData(tp, flux + case["phot_sigma"] * rng.standard_normal(tp.size),
                              case["phot_sigma"])
    truth["jitter_mas"] = float(np.std(spots_only))
    truth["sigma_mas"] = float(np.median(sigma))
    return {"scan": data, "phot": phot, "truth": truth, "theta": theta}


# ----------------------------------------------------------------------------- the fits
def build(case_name: str, star: dict[str, Any], kind: str, planets: int = 1
          ) -> tuple[bm.SurfaceModel, dict[str, Any], float]:
    """The model (a), (b) or (c) of ``kind``, its fixed parameters and its tempering."""
    case = CASES[case_name]
    comps = [bm.KeplerOrbit(1, case["period_range"], thiele_innes_sd=case["thiele_innes_sd"],
                            stellar_mass=case["stellar_mass"])][:planets]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind == "white":
            model = bm.SurfaceModel(0, case["rotation"], along_scan=star["scan"],
                                    angular_radius=star["theta"], components=comps,
                                    excess_noise=["along_scan"])
            fixed = {"beta": 0.5, "position_angle": 1.0, "log10_lam": 0.0, "kappa": 2.0}
            return model, fixed, 1.0
        model = bm.SurfaceModel(L_FIT, case["rotation"], along_scan=star["scan"],
                                photometry=star["phot"] if kind == "joint_phot" else None,
                                angular_radius=star["theta"], components=comps)
    return model, {}, bm.inference.sampling.DEFAULT_TEMPERING if kind == "joint_T4" else 1.0


def weighted_quantiles(x: np.ndarray, w: np.ndarray, q: tuple[float, ...]) -> list[float]:
    order = np.argsort(x)
    cdf = np.cumsum(w[order]) / np.sum(w)
    return [float(np.interp(v, cdf, x[order])) for v in q]


def injection(case_name: str, draw: int, kind: str, nsteps: int) -> dict[str, Any]:
    star = simulate(case_name, draw, True)
    model, fixed, T = build(case_name, star, kind)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=nsteps, seed=draw, progress=False, fixed=fixed,
                        tempering=T)
        post = planet_posterior(res, max_draws=400, seed=draw)[1]
    out: dict[str, Any] = {"case": case_name, "draw": draw, "model": kind, "tempering": T,
                           "seconds": time.perf_counter() - t0, "truth": star["truth"]}
    for key in ("mass", "a0_mas", "orbital_period", "eccentricity"):
        out[key] = [float(v) for v in np.percentile(post[key], [5, 50, 95])]
    w = post["weight_isotropic"]
    out["mass_isotropic"] = weighted_quantiles(post["mass"], w, (0.05, 0.5, 0.95))
    out["acceptance"] = float(np.mean(res.acceptance))
    return out


def null(case_name: str, draw: int, kind: str, nsteps: int) -> dict[str, Any]:
    """ln B of a planet on a spot-only star: the no-planet model's run, then
    :func:`bayesmap.inference.nested.periodogram_bayes_factor` over 4 of its draws
    (6 × 12 points in e and M₀ at each frequency)."""
    star = simulate(case_name, 1000 + draw, False)
    model, fixed, T = build(case_name, star, kind)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res0 = bm.sample(without_planets(model), nwalkers=24, nsteps=nsteps, seed=draw,
                         progress=False, fixed=fixed, tempering=T)
        bf = periodogram_bayes_factor(model, res0, n_draws=4, eccentricities=6,
                                      mean_anomalies=12, seed=draw)
    return {"case": case_name, "draw": draw, "model": kind, "tempering": T,
            "seconds": time.perf_counter() - t0, "truth": star["truth"], **bf}


def run_task(task: tuple[str, str, int, str, int], folder: str) -> str:
    what, case_name, draw, kind, size = task
    return C.record(Path(folder) / f"{what}_{case_name}_{draw:03d}_{kind}.json",
                    lambda: (injection if what == "inj" else null)(case_name, draw, kind, size))


# ----------------------------------------------------------------------------- the table
def table(records: list[dict[str, Any]]) -> str:
    rows = [("| case | model | n | mass: median rel. error | 90% coverage | 90% width / truth | "
             "isotropic-weighted coverage | P within 5% | a₀ coverage | false positives "
             "(ln B > 3) | median ln B, spot-only |"),
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for case_name in CASES:
        for kind in MODELS:
            inj = [r for r in records if r["case"] == case_name and r["model"] == kind
                   and "mass" in r]
            nul = [r for r in records if r["case"] == case_name and r["model"] == kind
                   and "log_bf" in r]
            if not inj and not nul:
                continue
            cells = [case_name, kind, str(len(inj))]
            if inj:
                m = np.array([r["mass"] for r in inj])
                mi = np.array([r["mass_isotropic"] for r in inj])
                a0 = np.array([r["a0_mas"] for r in inj])
                truth = np.array([r["truth"]["mass"] for r in inj])
                a0t = np.array([r["truth"]["a0_mas"] for r in inj])
                P = np.array([r["orbital_period"][1] / r["truth"]["orbital_period"] for r in inj])
                cells += [f"{np.median(np.abs(m[:, 1] / truth - 1)):.3f}",
                          f"{np.mean((m[:, 0] <= truth) & (truth <= m[:, 2])):.2f}",
                          f"{np.median((m[:, 2] - m[:, 0]) / truth):.3f}",
                          f"{np.mean((mi[:, 0] <= truth) & (truth <= mi[:, 2])):.2f}",
                          f"{np.mean(np.abs(P - 1) < 0.05):.2f}",
                          f"{np.mean((a0[:, 0] <= a0t) & (a0t <= a0[:, 2])):.2f}"]
            else:
                cells += ["—"] * 6
            if nul:
                lb = np.array([r["log_bf"] for r in nul])
                cells += [f"{np.sum(lb > 3)}/{lb.size}", f"{np.median(lb):.2f}"]
            else:
                cells += ["—", "—"]
            rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def write_csv(records: list[dict[str, Any]], path: Path) -> None:
    """One row per record: the truth and the intervals (injections) or ln B (spot-only)."""
    import csv

    cols = ["kind", "case", "draw", "model", "tempering", "jitter_mas", "sigma_mas",
            "mass_true", "mass_q5", "mass_q50", "mass_q95", "mass_iso_q5", "mass_iso_q50",
            "mass_iso_q95", "a0_true", "a0_q5", "a0_q50", "a0_q95", "period_q5", "period_q50",
            "period_q95", "log_bf", "log_bf_err", "seconds"]
    with path.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(cols)
        for r in records:
            t = r["truth"]
            inj = "mass" in r
            row = ["injection" if inj else "spot-only", r["case"], r["draw"], r["model"],
                   r["tempering"], t["jitter_mas"], t["sigma_mas"], t.get("mass", ""),
                   *(r["mass"] if inj else [""] * 3), *(r["mass_isotropic"] if inj else [""] * 3),
                   t.get("a0_mas", ""), *(r["a0_mas"] if inj else [""] * 3),
                   *(r["orbital_period"] if inj else [""] * 3), r.get("log_bf", ""),
                   r.get("log_bf_err", ""), round(r["seconds"], 1)]
            out.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])


def figure(records: list[dict[str, Any]], path: Path) -> None:
    """The 90% intervals of mass / truth per injection, sorted by the median, per model."""
    import matplotlib.pyplot as plt

    cases = [c for c in CASES if any(r["case"] == c and "mass" in r for r in records)]
    fig, axes = plt.subplots(len(cases), len(MODELS), figsize=(3.2 * len(MODELS),
                             2.8 * len(cases)), squeeze=False, sharey=True,
                             layout="constrained")
    for i, c in enumerate(cases):
        for j, kind in enumerate(MODELS):
            ax = axes[i, j]
            inj = [r for r in records if r["case"] == c and r["model"] == kind and "mass" in r]
            if inj:
                m = np.array([r["mass_isotropic"] for r in inj]) / \
                    np.array([r["truth"]["mass"] for r in inj])[:, None]
                order = np.argsort(m[:, 1])
                x = np.arange(len(inj))
                hit = (m[order, 0] <= 1) & (m[order, 2] >= 1)
                ax.vlines(x, m[order, 0], m[order, 2], color=np.where(hit, "C0", "C3"), lw=1.2)
                ax.plot(x, m[order, 1], ".", color="k", ms=3)
                ax.set_title(f"{c}, {kind}: {hit.mean():.0%} cover", fontsize=8, loc="left")
            ax.axhline(1.0, color="k", lw=0.8)
            ax.set_yscale("log")
            ax.set_xlabel("injection (sorted)", fontsize=8)
        axes[i, 0].set_ylabel("mass / truth (90%, isotropic)", fontsize=8)
    C.save(fig, path)


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv, draws=(int, 50, "injections per case"),
                 nulls=(int, 20, "spot-only stars per case"), jobs=(int, 1, "processes"),
                 nsteps=(int, 1500, "emcee steps per fit"),
                 tempered_draws=(int, 20, "injections per case also fitted at T = 4"),
                 cases=(str, ",".join(CASES), "comma-separated cases"))
    if args.fast:
        args.draws, args.nulls, args.nsteps, args.tempered_draws = 1, 1, 120, 0
        args.cases = "sun_earth"
    folder = args.out / "planets_in_jitter"
    folder.mkdir(parents=True, exist_ok=True)
    cases = [c for c in args.cases.split(",") if c]
    tasks = [("inj", c, d, k, args.nsteps) for d in range(args.draws) for c in cases
             for k in MODELS if k != "joint_T4" or d < args.tempered_draws]
    tasks += [("null", c, d, k, args.nsteps // 2) for d in range(args.nulls) for c in cases
              for k in ("white", "joint")]
    records = C.run_records(run_task, tasks, folder, args.jobs)
    C.write_study(args.out, "planets_in_jitter", records, table, write_csv, figure)


if __name__ == "__main__":
    main()
