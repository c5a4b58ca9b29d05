"""Linearisation bias of the photocentre: the linear model, relinearisation and multiplying by
the photometry.

Data: ``bayesmap.observe`` with the exact photocentre (X, Y)/F (its default), one dark
spot (contrast 0.7) of radius 5, 10, 20, 30, 40% R★ at latitudes 20°, 45°, 60° (longitude
0.3 rad), β = 0.7 rad (40°), L = 10, N = 100 random epochs over 3 rotations, joint
astrometry + photometry at SNR 30, 100, 300 per channel; two noise seeds per latitude.

Fits (the fast path, not emcee: :func:`bayesmap.model.photocentre.map_parameters`, the maximum of
prior × evidence over β, log10 λ and κ, γ = 1 fixed, as ``bayesmap fit`` samples them):

* ``ref``: the linear model on the *same* data simulated with ``photocentre="linear"``
  (same σ and noise draws): no linearisation error at all, only noise and the prior's
  pull, i.e. the floor the other fits should reach;
* ``linear``: the package's linear model, first moments X, Y, on the exact data;
* ``relin``: :func:`bayesmap.model.photocentre.relinearize` (3 iterations, refitting each time);
* ``mult``: the other option, astrometry multiplied by the simultaneous photometry,
  x·f ≈ X, with the noise propagated to first order, σ² = σ_x² f² + x² σ_f² (its
  correlation with the flux channel, x σ_f², cannot be held by the model and is dropped).

Scores per fit: Δβ = β̂ − β (degrees); the linearisation shift (β̂ − β̂_ref) / σ_β, with
σ_β the sd of the β posterior at the fitted hyperparameters (on a grid, prior cos β; it
is narrower than the full posterior, which also integrates over λ and κ); the spot-latitude
error of the darkest point of the posterior-mean map (``bayesmap.darkest_point``); the map
error ‖â − a‖₂ / ‖a − a_unspotted‖₂ (coefficients, i.e. L2 over the sphere by Parseval,
relative to the spot's own deficit map).  Each table cell is the mean over the 6 data sets.

Outputs ``photocentre_bias.csv``, ``photocentre_bias.md`` (the README table) and
``photocentre_bias.png``.

    python examples/i_photocentre_bias.py [--out DIR] [--fast] [--jobs N]

``--fast``: radii 10% and 30%, SNR 100, one latitude and seed.
"""

import _common as C  # noqa: I001 (first: it limits BLAS threads before numpy loads)

import csv
import itertools
import platform
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import bayesmap as bm
from bayesmap.model.photocentre import map_parameters, relinearize

L, N, BETA, LON = 10, 100, 0.7, 0.3
RADII = (0.05, 0.10, 0.20, 0.30, 0.40)
SNRS = (30.0, 100.0, 300.0)
LATS = (20.0, 45.0, 60.0)
SEEDS = (0, 1)
METHODS = ("ref", "linear", "relin", "mult")
FIELDS = ("radius", "snr", "lat_deg", "seed", "method", "beta_deg", "dbeta_deg", "sigma_beta_deg",
          "z_beta", "shift", "lat_fit_deg", "dlat_deg", "map_err", "iterations")
BETA_GRID = np.linspace(0.0, np.pi / 2, 361)


def beta_sd(model: bm.SurfaceModel, p: dict) -> float:
    """sd of β on a grid, the hyperparameters at the fit, prior cos β."""
    lz = (np.asarray(model.log_evidence(BETA_GRID, p["lam"], p["gamma"], p["kappa"]))
          + np.log(np.cos(BETA_GRID) + 1e-300))
    w = np.exp(lz - lz.max())
    w /= w.sum()
    mu = float(w @ BETA_GRID)
    return float(np.sqrt(w @ (BETA_GRID - mu) ** 2))


def score(model: bm.SurfaceModel, p: dict, truth: np.ndarray, lat: float) -> dict:
    mean = model.posterior(**p).mean
    flat, _ = bm.darkest_point(mean, p["beta"])
    deficit = truth.copy()
    deficit[0] -= np.sqrt(4 * np.pi)
    sd = beta_sd(model, p)
    return {"beta_deg": np.degrees(p["beta"]), "dbeta_deg": np.degrees(p["beta"] - BETA),
            "sigma_beta_deg": np.degrees(sd), "z_beta": (p["beta"] - BETA) / sd,
            "lat_fit_deg": np.degrees(flat[0]), "dlat_deg": np.degrees(flat[0]) - lat,
            "map_err": float(np.linalg.norm(mean - truth) / np.linalg.norm(deficit))}


def multiplied(ast: bm.AstrometricData, ph: bm.PhotometricData) -> bm.AstrometricData:
    """x·f, y·f with first-order noise; needs photometry at the astrometric epochs."""
    if not np.array_equal(ast.times, ph.times):
        raise ValueError("multiplying by the photometry needs simultaneous epochs")
    f = ph.flux
    sx = np.sqrt(ast.sigma**2 * f**2 + ast.x**2 * ph.sigma**2)
    sy = np.sqrt(ast.sigma_y**2 * f**2 + ast.y**2 * ph.sigma**2)
    return bm.AstrometricData(ast.times, ast.x * f, ast.y * f, sx, sigma_y=sy)


def run(job: tuple) -> list[dict]:
    radius, snr, lat, seed = job
    rng = np.random.default_rng([seed, int(radius * 100), int(snr), int(lat)])
    truth = bm.spot(L, radius, np.radians(lat), LON, contrast=0.7)
    times = np.sort(rng.uniform(0.0, 3.0, N))
    state = rng.bit_generator.state
    ast, ph, _ = bm.observe(truth, BETA, times, snr=snr, rng=rng)
    rng.bit_generator.state = state  # the same noise draws for the linear data
    ast_l, ph_l, _ = bm.observe(truth, BETA, times, snr=snr, rng=rng, photocentre="linear")
    rows = []
    base = {"radius": radius, "snr": snr, "lat_deg": lat, "seed": seed}
    ref = bm.SurfaceModel(L, 1.0, 0.0, ast_l, ph_l)
    rows.append({**base, "method": "ref", **score(ref, map_parameters(ref), truth, lat),
                 "iterations": 0})
    lin = bm.SurfaceModel(L, 1.0, 0.0, ast, ph)
    p_lin = map_parameters(lin)
    rows.append({**base, "method": "linear", **score(lin, p_lin, truth, lat), "iterations": 0})
    rel = relinearize(lin, p_lin, iterations=3)
    p_rel = map_parameters(rel)
    rows.append({**base, "method": "relin", **score(rel, p_rel, truth, lat),
                 "iterations": rel.photocentre["iterations"]})
    mul = bm.SurfaceModel(L, 1.0, 0.0, multiplied(ast, ph), ph)
    p_mul = map_parameters(mul)
    rows.append({**base, "method": "mult", **score(mul, p_mul, truth, lat), "iterations": 0})
    for r in rows:
        r["shift"] = (r["beta_deg"] - rows[0]["beta_deg"]) / r["sigma_beta_deg"]
    return rows


def table(rows: list[dict], radii: tuple, snrs: tuple) -> str:
    def cell(r: float, s: float, key: str, fmt: str, methods: tuple = METHODS) -> str:
        vals = []
        for m in methods:
            v = [row[key] for row in rows
                 if row["radius"] == r and row["snr"] == s and row["method"] == m]
            vals.append(format(float(np.mean(v)), fmt))
        return " / ".join(vals)

    out = [("| spot radius | SNR | σ_β [deg] | Δβ [deg]: ref / linear / relin / mult | "
            "shift (β̂ − β̂_ref)/σ_β: linear / relin / mult | "
            "Δlat [deg]: ref / linear / relin / mult | map error: ref / linear / relin / mult |"),
           "|---|---|---|---|---|---|---|"]
    for r, s in itertools.product(radii, snrs):
        out.append(f"| {r:.0%} | {s:g} | {cell(r, s, 'sigma_beta_deg', '.2f', ('ref',))} | "
                   f"{cell(r, s, 'dbeta_deg', '+.2f')} | "
                   f"{cell(r, s, 'shift', '+.2f', METHODS[1:])} | "
                   f"{cell(r, s, 'dlat_deg', '+.1f')} | {cell(r, s, 'map_err', '.3f')} |")
    return "\n".join(out)


def figure(rows: list[dict], radii: tuple, snrs: tuple, path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(snrs), figsize=(4 * len(snrs), 3.4), squeeze=False, sharey=True)
    for ax, s in zip(axes[0], snrs):
        for m, mk in zip(METHODS[1:], "os^"):
            z = [np.mean([row["shift"] for row in rows if row["radius"] == r and row["snr"] == s
                          and row["method"] == m]) for r in radii]
            ax.plot(np.array(radii) * 100, z, marker=mk, label=m)
        ax.axhspan(-1, 1, color="0.9")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"SNR {s:g}")
        ax.set_xlabel("spot radius [% R★]")
    axes[0, 0].set_ylabel("mean (β̂ − β̂_ref) / σ_β")
    axes[0, 0].legend()
    fig.tight_layout()
    C.save(fig, path)


def main() -> None:
    args = C.cli(__doc__, jobs=(int, 2, "worker processes"))
    radii, snrs, lats, seeds = (((0.10, 0.30), (100.0,), (45.0,), (0,)) if args.fast
                                else (RADII, SNRS, LATS, SEEDS))
    jobs = list(itertools.product(radii, snrs, lats, seeds))
    timer = C.Timer()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as ex:
                rows = [r for rs in ex.map(run, jobs) for r in rs]
        else:
            rows = [r for job in jobs for r in run(job)]
    with open(args.out / "photocentre_bias.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, FIELDS)
        w.writeheader()
        w.writerows(rows)
    md = table(rows, radii, snrs)
    cells = f"mean over {len(lats) * len(seeds)} data sets per row"
    (args.out / "photocentre_bias.md").write_text(md + "\n")
    print(md)
    print(cells)
    print(f"{len(jobs)} data sets in {timer} on {platform.machine()} with {args.jobs} worker(s)")
    figure(rows, radii, snrs, args.out / "photocentre_bias.png")


if __name__ == "__main__":
    main()
