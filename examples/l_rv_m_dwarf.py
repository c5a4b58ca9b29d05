"""An active M dwarf seen by Gaia-like astrometry, TESS-like photometry and ESPRESSO-like RVs.

The star: R★ = 0.5 R☉ at 5 pc (θ★ = 0.465 mas), P_rot = 3 d, so v_eq = 2πR★/P = 8.43 km/s,
known to 5% (the fits sample ``equatorial_velocity`` under N(8.43, 0.42) km/s, the
classic v sin i + P + R★ constraint on the inclination, inside the posterior).  Its
spots are circular caps expanded to L = 15; every fit uses L = 5, so no truth is a draw
of the fitted prior.  The channels:

* ``A``: Gaia DR4-like along-scan astrometry on the real scan law of the ESA epoch-astrometry
  sample in ``tests/data`` (672 CCD rows in 71 transits, σ ≈ 0.1 mas), with the five
  astrometric parameters marginalised and the position angle Ω sampled;
* ``F``: a TESS-like light curve, one 27-day sector binned to 2 h (324 points, σ = 5e-4);
* ``V``: ESPRESSO-like RVs, one per night on 40 of 60 nights, σ = 1 m/s, an ``rv_offset``
  marginalised.

**Part 1, every combination** (``--stars`` stars with one spot each, radius 0.2-0.4 rad,
contrast 0.4-0.8, |latitude| ≤ 60°, β in [0.15, 1.2] rad, Ω uniform), each fitted alone and in
every combination (A, F, V, AF, AV, FV, AFV), at T = 1 (the exact posterior) and at the
package's default tempering T = 4.  Reported: the error of the inclination i = 90° − |β| and
of the spot's |latitude| (the posterior's median less the truth: both mirror under
β → −β), their 90% coverage, and the RV jitter each fit predicts: the rms over the RV epochs
of the fit's RV, 1000 v_eq cos β X(t), for 200 exact map draws, against the star's
noiseless spot RV (the RV actually seen, less its 1 m/s noise), and the fraction of the RV
epochs at which that seen curve lies in the draws' pointwise 90% band.  Without V, v_eq is drawn
from its prior.

**Part 2, a planet on RV** (``--injections`` stars with 1-3 spots and a planet of K
uniform in 3-15 m/s, P log-uniform in 5-30 d, e uniform in 0-0.3): the orbit recovered by

* ``white``: the orbit, the RV offset and an RV excess noise (white jitter, half-normal),
  no map: what RV planet searches do without a stellar-activity model;
* ``joint``: the orbit with the marginalised map from all three channels, the RV
  excess noise kept (the map is L = 5: what it misses is noise).

Both at T = 1, P under a log-uniform prior on 2-100 d; the table gives K's median relative
error, its 90% coverage and width, and how often P is found within 5%.

Each record is a JSON file in ``--out``/records, so an interrupted run resumes:

    PYTHONPATH=. python examples/l_rv_m_dwarf.py --stars 10 --injections 50 --jobs 2
"""

from __future__ import annotations

import itertools
import time
import warnings
from pathlib import Path
from typing import Any

import _common as C
import numpy as np

import bayesmap as bm
from bayesmap.output.planets import planet_posterior

HERE = Path(__file__).resolve().parent
SAMPLE = HERE.parent / "tests" / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
MAS_PER_RAD, PC_M, RSUN_M = 206264806.2, 3.0857e16, 6.957e8
L_TRUTH, L_FIT = 15, 5
RADIUS_RSUN, DISTANCE_PC, P_ROT, M_STAR = 0.5, 5.0, 3.0, (0.5, 0.05)
THETA = RADIUS_RSUN * RSUN_M / (DISTANCE_PC * PC_M) * MAS_PER_RAD
V_EQ = 2 * np.pi * RADIUS_RSUN * RSUN_M / (P_ROT * 86400.0) / 1000.0  # km/s
V_PRIOR = bm.Normal(V_EQ, 0.05 * V_EQ)
PHOT_SIGMA, RV_SIGMA = 5e-4, 1.0
COMBINATIONS = ("A", "F", "V", "AF", "AV", "FV", "AFV")
PLANET_MODELS = ("white", "joint")
TEMPERINGS = (1.0, bm.inference.sampling.DEFAULT_TEMPERING)


# ----------------------------------------------------------------------------- the stars
def simulate(seed: tuple[int, ...], n_spots: int | None, planet: bool) -> dict[str, Any]:
    """One star: its three data sets and its truth (``n_spots`` None: 1-3 spots)."""
    rng = np.random.default_rng(seed)
    real = bm.read_gaia_epoch_astrometry(SAMPLE)
    beta, omega = rng.uniform(0.15, 1.2), rng.uniform(0, 2 * np.pi)
    k = int(rng.integers(1, 4)) if n_spots is None else n_spots
    lat = rng.uniform(-np.radians(60), np.radians(60), k)
    coeffs = bm.spots(L_TRUTH, rng.uniform(0.2, 0.4, k), lat, rng.uniform(0, 2 * np.pi, k),
                      contrast=rng.uniform(0.4, 0.8, k))
    truth: dict[str, Any] = {"beta": beta, "position_angle": omega, "spots": k,
                             "spot_lat_deg": float(np.degrees(lat[0]))}
    motion = {"ra_offset": 0.3, "dec_offset": -0.2, "parallax": 1000.0 / DISTANCE_PC,
              "pmra": -120.0, "pmdec": 340.0}
    w = bm.observe_along_scan(coeffs, beta, real.times, real.scan_angle, position_angle=omega,
                              angular_radius=THETA, sigma=1e-12, period=P_ROT,
                              parallax_factor=real.parallax_factor, astrometric=motion, rng=0).w
    scan = bm.AlongScanData(real.times, w + real.sigma * rng.standard_normal(real.times.size),
                            real.sigma, real.scan_angle, parallax_factor=real.parallax_factor,
                            unit="mas")
    tp = 100.0 + np.arange(0.0, 27.0, 1 / 12)
    flux = bm.design_matrix(L_TRUTH, beta, tp, period=P_ROT, kind="photometry") @ coeffs
    phot = bm.PhotometricData(tp, flux + PHOT_SIGMA * rng.standard_normal(tp.size), PHOT_SIGMA)
    nights = np.sort(rng.choice(60, 40, replace=False))
    t_rv = 90.0 + nights + rng.uniform(-0.1, 0.1, nights.size)
    orbits = []
    if planet:
        orbit = {"orbital_period": float(np.exp(rng.uniform(np.log(5.0), np.log(30.0)))),
                 "eccentricity": rng.uniform(0.0, 0.3), "mean_anomaly": rng.uniform(0, 2 * np.pi),
                 "semi_amplitude": rng.uniform(3.0, 15.0), "periastron": rng.uniform(0, 2 * np.pi)}
        orbits.append(orbit)
        truth.update(orbit)
    spot_rv = bm.observe_rv(coeffs, beta, t_rv, equatorial_velocity=V_EQ, sigma=RV_SIGMA,
                            period=P_ROT, noise=False)
    rv = bm.observe_rv(coeffs, beta, t_rv, equatorial_velocity=V_EQ, sigma=RV_SIGMA,
                       period=P_ROT, offset=-12.0, orbits=orbits, rng=rng)
    truth["spot_rv_rms"] = float(np.std(spot_rv.rv))
    truth["rv_rms"] = float(np.std(rv.rv))
    return {"A": scan, "F": phot, "V": rv, "spot_rv": spot_rv.rv, "truth": truth}


def model_of(star: dict[str, Any], channels: str, *, L: int = L_FIT,
             components: tuple[Any, ...] = (), excess: bool = False) -> bm.SurfaceModel:
    kw: dict[str, Any] = {}
    if "A" in channels:
        kw.update(along_scan=star["A"], angular_radius=THETA)
    if "F" in channels:
        kw["photometry"] = star["F"]
    if "V" in channels:
        kw.update(radial_velocity=star["V"], equatorial_velocity=V_PRIOR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.SurfaceModel(L, P_ROT, components=list(components),
                               excess_noise=["rv"] if excess else False, **kw)


def predicted_rv(res: bm.SampleResult, times: np.ndarray, seen: np.ndarray, seed: int
                 ) -> tuple[list[float], float]:
    """The fit's RV, 1000 v_eq cos β X, at ``times`` for 200 exact map draws (the linear form
    the fits use; the data are normalised to F ≈ 1, the truth is the exact X/F): the 5%, 50%
    and 95% of its rms over the epochs, and the fraction of epochs where the ``seen`` curve
    lies in the draws' pointwise 90% band (both about their means: the offset is free)."""
    post = bm.map_posterior(res, n_samples=200, seed=seed)
    rng = np.random.default_rng(seed)
    v = post.params.get("equatorial_velocity")
    if v is None:  # a fit without RVs: v_eq from its prior
        v = np.asarray(V_PRIOR.sample_quantiles(rng.uniform(size=post.draws.shape[0])))
    curves = np.array([bm.design_matrix(L_FIT, float(b), times, period=P_ROT, kind="rv",
                                        equatorial_velocity=float(vk)) @ a
                       for a, b, vk in zip(post.draws, post.params["beta"], v)])
    curves -= curves.mean(axis=1, keepdims=True)
    lo, hi = np.percentile(curves, [5, 95], axis=0)
    centred = seen - seen.mean()
    rms = np.std(curves, axis=1)
    return ([float(q) for q in np.percentile(rms, [5, 50, 95])],
            float(np.mean((lo <= centred) & (centred <= hi))))


def combination(draw: int, what: str, nsteps: int) -> dict[str, Any]:
    channels, T = what.split("_T")
    star = simulate((1, draw), 1, False)
    model = model_of(star, channels)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=nsteps, seed=draw, progress=False,
                        tempering=float(T))
        post = bm.map_posterior(res, n_samples=300, seed=draw)
        rv_rms, curve = predicted_rv(res, star["V"].times, star["spot_rv"], draw)
    beta = np.abs(post.params["beta"])
    lat = np.abs(np.degrees(post.spot_lat))
    return {"part": "combination", "draw": draw, "channels": channels, "tempering": float(T),
            "seconds": time.perf_counter() - t0, "truth": star["truth"],
            "abs_beta": [float(v) for v in np.percentile(beta, [5, 50, 95])],
            "abs_lat_deg": [float(v) for v in np.percentile(lat, [5, 50, 95])],
            "rv_rms": rv_rms, "rv_curve_covered": curve,
            "acceptance": float(np.mean(res.acceptance))}


def injection(draw: int, kind: str, nsteps: int) -> dict[str, Any]:
    star = simulate((2, draw), None, True)
    orbit = bm.KeplerOrbit(1, (2.0, 100.0), astrometry=False, radial_velocity=True,
                           semi_amplitude_sd=30.0, stellar_mass=M_STAR)
    if kind == "white":
        model = model_of(star, "V", L=0, components=(orbit,), excess=True)
        fixed = {"beta": 0.5, "log10_lam": 0.0, "kappa": 2.0, "equatorial_velocity": V_EQ}
    else:
        model, fixed = model_of(star, "AFV", components=(orbit,), excess=True), {}
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=nsteps, seed=draw, progress=False,
                        fixed=fixed, tempering=1.0)
        post = planet_posterior(res, max_draws=400, seed=draw)[1]
    out: dict[str, Any] = {"part": "planet", "draw": draw, "model": kind,
                           "seconds": time.perf_counter() - t0, "truth": star["truth"],
                           "acceptance": float(np.mean(res.acceptance))}
    for key in ("semi_amplitude", "orbital_period", "msini_mearth"):
        out[key] = [float(v) for v in np.percentile(post[key], [5, 50, 95])]
    return out


def run_task(task: tuple[Any, ...], folder: str) -> str:
    part, draw, what, nsteps = task
    return C.record(Path(folder) / f"{part}_{draw:03d}_{what}.json",
                    lambda: (combination if part == "combination" else injection)(
                        draw, what, nsteps))


# ----------------------------------------------------------------------------- the tables
def _covers(q: list[list[float]], truth: np.ndarray) -> float:
    a = np.asarray(q)
    return float(np.mean((a[:, 0] <= truth) & (truth <= a[:, 2])))


def tables(records: list[dict[str, Any]]) -> str:
    lines = [("| channels | T | n | inclination: median abs. error [deg] | 90% width [deg] | "
              "coverage | spot latitude (abs.): median abs. error [deg] | 90% width [deg] | "
              "coverage | predicted RV rms / seen: median | its 90% interval covers the seen | "
              "seen RV curve in the 90% band (epochs) |"),
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for T, ch in itertools.product(TEMPERINGS, COMBINATIONS):
        rs = [r for r in records if r["part"] == "combination" and r["channels"] == ch
              and r["tempering"] == T]
        if not rs:
            continue
        tb = np.abs([r["truth"]["beta"] for r in rs])
        tl = np.abs([r["truth"]["spot_lat_deg"] for r in rs])
        seen = np.array([r["truth"]["spot_rv_rms"] for r in rs])
        b = np.array([r["abs_beta"] for r in rs])
        la = np.array([r["abs_lat_deg"] for r in rs])
        rv = np.array([r["rv_rms"] for r in rs])
        lines.append("| " + " | ".join([
            ch, f"{T:g}", str(len(rs)), f"{np.degrees(np.median(np.abs(b[:, 1] - tb))):.1f}",
            f"{np.degrees(np.median(b[:, 2] - b[:, 0])):.1f}", f"{_covers(b.tolist(), tb):.2f}",
            f"{np.median(np.abs(la[:, 1] - tl)):.1f}", f"{np.median(la[:, 2] - la[:, 0]):.1f}",
            f"{_covers(la.tolist(), tl):.2f}", f"{np.median(rv[:, 1] / seen):.2f}",
            f"{_covers(rv.tolist(), seen):.2f}",
            f"{np.mean([r['rv_curve_covered'] for r in rs]):.2f}"]) + " |")
    lines += ["", ("| model | n | K: median rel. error | K 90% coverage | K 90% width / K | "
                   "P within 5% | median seconds |"), "|---|---|---|---|---|---|---|"]
    for kind in PLANET_MODELS:
        rs = [r for r in records if r["part"] == "planet" and r["model"] == kind]
        if not rs:
            continue
        K = np.array([r["semi_amplitude"] for r in rs])
        tK = np.array([r["truth"]["semi_amplitude"] for r in rs])
        P = np.array([r["orbital_period"][1] / r["truth"]["orbital_period"] for r in rs])
        lines.append("| " + " | ".join([
            kind, str(len(rs)), f"{np.median(np.abs(K[:, 1] / tK - 1)):.3f}",
            f"{_covers(K.tolist(), tK):.2f}", f"{np.median((K[:, 2] - K[:, 0]) / tK):.2f}",
            f"{np.mean(np.abs(P - 1) < 0.05):.2f}",
            f"{np.median([r['seconds'] for r in rs]):.0f}"]) + " |")
    return "\n".join(lines)


def write_csv(records: list[dict[str, Any]], path: Path) -> None:
    import csv

    cols = ["part", "draw", "model", "beta_true", "abs_beta_q5", "abs_beta_q50", "abs_beta_q95",
            "lat_true_deg", "abs_lat_q5", "abs_lat_q50", "abs_lat_q95", "spot_rv_rms",
            "rv_rms_q5", "rv_rms_q50", "rv_rms_q95", "rv_curve_covered", "K_true", "K_q5",
            "K_q50", "K_q95", "P_true", "P_q50", "seconds"]
    with path.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(cols)
        for r in records:
            t, comb = r["truth"], r["part"] == "combination"
            blank = [""] * 3
            row = [r["part"], r["draw"], f"{r['channels']}_T{r['tempering']:g}" if comb
                   else r["model"], t["beta"],
                   *(r["abs_beta"] if comb else blank), t["spot_lat_deg"],
                   *(r["abs_lat_deg"] if comb else blank), t["spot_rv_rms"],
                   *(r["rv_rms"] if comb else blank), r["rv_curve_covered"] if comb else "",
                   t.get("semi_amplitude", ""),
                   *(blank if comb else r["semi_amplitude"]), t.get("orbital_period", ""),
                   "" if comb else r["orbital_period"][1], round(r["seconds"], 1)]
            out.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])


def figure(records: list[dict[str, Any]], path: Path) -> None:
    """Left: predicted RV rms over seen, per combination; right: K / truth per injection."""
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained",
                                 gridspec_kw={"width_ratios": [1.2, 1]})
    for (j, ch), (k, T) in itertools.product(enumerate(COMBINATIONS), enumerate(TEMPERINGS)):
        rs = [r for r in records if r["part"] == "combination" and r["channels"] == ch
              and r["tempering"] == T]
        for i, r in enumerate(rs):
            q = np.array(r["rv_rms"]) / r["truth"]["spot_rv_rms"]
            x = j - 0.2 + 0.4 * k + (i - (len(rs) - 1) / 2) * 0.35 / max(len(rs), 1)
            hit = q[0] <= 1 <= q[2]
            ax.vlines(x, q[0], q[2], color=("C0", "C2")[k] if hit else "C3", lw=1.0,
                      label=f"T = {T:g}" if i == 0 and j == 0 else None)
            ax.plot(x, q[1], ".", color="k", ms=2)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_yscale("log")
    ax.set_xticks(range(len(COMBINATIONS)), COMBINATIONS)
    ax.set_xlabel("channels fitted")
    ax.set_ylabel("predicted spot RV rms / seen (90%)")
    ax.set_title("the RV jitter each fit predicts (red: misses the seen)", fontsize=9,
                 loc="left")
    ax.legend(fontsize=7, loc="upper right")
    for j, kind in enumerate(PLANET_MODELS):
        rs = [r for r in records if r["part"] == "planet" and r["model"] == kind]
        if not rs:
            continue
        K = np.array([r["semi_amplitude"] for r in rs]) / \
            np.array([r["truth"]["semi_amplitude"] for r in rs])[:, None]
        order = np.argsort(K[:, 1])
        x = np.arange(len(rs)) / max(len(rs), 1) + 1.1 * j
        hit = (K[order, 0] <= 1) & (K[order, 2] >= 1)
        bx.vlines(x, K[order, 0], K[order, 2], color=np.where(hit, f"C{j}", "C3"), lw=1.0)
        bx.plot(x, K[order, 1], ".", color="k", ms=2)
        bx.text(1.1 * j + 0.5, 0.97, f"{kind}: {hit.mean():.0%} cover", ha="center", va="top",
                transform=bx.get_xaxis_transform(), fontsize=8)
    bx.axhline(1.0, color="k", lw=0.8)
    bx.set_yscale("log")
    bx.set_xticks([])
    bx.set_xlabel("injection (sorted by the median), per model")
    bx.set_ylabel("K / truth (90%)")
    bx.set_title("a planet on the RV", fontsize=9, loc="left")
    C.save(fig, path)


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv, stars=(int, 10, "stars of part 1 (each in every combination)"),
                 injections=(int, 50, "planet injections of part 2"),
                 jobs=(int, 1, "processes"), nsteps=(int, 1200, "emcee steps per fit"))
    if args.fast:
        args.stars, args.injections, args.nsteps = 1, 1, 100
    folder = args.out / "rv_m_dwarf"
    folder.mkdir(parents=True, exist_ok=True)
    combos = COMBINATIONS if not args.fast else ("F", "AFV")
    tasks = [("combination", d, f"{ch}_T{T:g}", args.nsteps) for d, ch, T in
             itertools.product(range(args.stars), combos, TEMPERINGS)]
    tasks += [("planet", d, k, args.nsteps) for d, k in
              itertools.product(range(args.injections), PLANET_MODELS)]
    records = C.run_records(run_task, tasks, folder, args.jobs)
    C.write_study(args.out, "rv_m_dwarf", records, tables, write_csv, figure)


if __name__ == "__main__":
    main()
