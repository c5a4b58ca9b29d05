"""Helpers shared by the example scripts (not part of the bayesmap API).

* :func:`cli` — the ``--out DIR`` / ``--fast`` command line every example accepts, with
  matplotlib switched to the Agg backend.
* :func:`spot_surface` — the paper's test surfaces: one dark circular spot plus a small
  random GMRF component, with the mean (l = 0) coefficient set to zero as in the paper.
* :func:`record`, :func:`run_records`, :func:`write_study` — the studies' resumable JSON
  records, run on a process pool, and their table, CSV and figure.
* :func:`simulate` (noiseless signals, for printing), :func:`make_model` (data for one
  mode and signal-to-noise ratio, from :func:`bayesmap.observe`), :func:`reconstruct` —
  sample it with emcee and score the result
  (used by ``f_reconstruct.py`` and ``g_gallery.py``).

Definitions used throughout
---------------------------
SNR
    ``||mu_h||_2 / sigma_h`` for each channel h separately (X, Y and flux), as in the
    paper; ``sigma_h`` is the per-epoch noise standard deviation.
noiseless
    No noise is added, but the likelihood still needs a noise level: we use
    ``sigma_h = NOISELESS_FRACTION * rms(mu_h)`` with ``NOISELESS_FRACTION = 1e-6``
    (equivalent to SNR = 1e6 * sqrt(N), i.e. 1e7 for N = 100).
relative MSE
    ``||a_hat - a_true||^2 / ||a_true||^2`` over all real coefficients; by Parseval the
    same as the integrated squared map error over the integrated squared true map.
    (The paper quotes the absolute ||a_hat - a||^2.)
spot-latitude error
    Latitude of the darkest point of the estimated (posterior-mean or grid-MAP) map,
    minus the true spot latitude, in degrees (:func:`bayesmap.darkest_point`, ~0.4°).
"""

from __future__ import annotations

import os

# The matrices here are small (<= a few hundred rows); one BLAS thread is as fast on an idle
# machine and several times faster on a loaded one.  Import this module before numpy to
# apply it; an explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import bayesmap as bm

NOISELESS_FRACTION = 1e-6
#: the paper's grid-MAP hyperparameters (its "α = 1" is bayesmap's κ)
PAPER_LAM, PAPER_GAMMA, PAPER_KAPPA = 1e-4, 2.0, 1.0
MODES = ("astrometry", "photometry", "joint")


# ----------------------------------------------------------------------------- command line
def cli(doc: str, argv: list[str] | None = None, **extra: Any) -> argparse.Namespace:
    """Parse ``--out`` and ``--fast`` (plus ``extra`` name=(type, default, help)); use Agg."""
    ap = argparse.ArgumentParser(description=" ".join(doc.strip().split("\n\n")[0].split()))
    ap.add_argument("--out", type=Path, default=Path("examples/output"), help="output directory")
    ap.add_argument("--fast", action="store_true", help="small, quick run (for CI)")
    for name, (typ, default, helptext) in extra.items():
        ap.add_argument(f"--{name.replace('_', '-')}", type=typ, default=default, help=helptext)
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    args.out.mkdir(parents=True, exist_ok=True)
    return args


def save(fig: Any, path: Path, *, dpi: int = 130) -> Path:
    """Save and close a figure, and say so."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")
    return path


def record(path: Path, make: Callable[[], dict[str, Any]]) -> str:
    """A study's record at ``path``: ``make()`` written as JSON (atomically, so an interrupted
    run leaves no half-written record) unless it exists, which resumes a run.  Its name."""
    if not path.exists():
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(make(), default=float))
        os.replace(tmp, path)
    return path.name


def run_records(run_task: Callable[[Any, str], str], tasks: Sequence[Any], folder: Path,
                jobs: int) -> list[dict[str, Any]]:
    """Run ``run_task(task, folder)`` for every task (on ``jobs`` processes), then every record
    in ``folder``."""
    timer = Timer()
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            for name in pool.map(run_task, tasks, [str(folder)] * len(tasks)):
                print("done", name, timer, flush=True)
    else:
        for task in tasks:
            print("done", run_task(task, str(folder)), timer, flush=True)
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


def write_study(out: Path, name: str, records: list[dict[str, Any]],
                table: Callable[[list[dict[str, Any]]], str],
                write_csv: Callable[[list[dict[str, Any]], Path], None],
                figure: Callable[[list[dict[str, Any]], Path], None]) -> None:
    """A study's results from its records: ``name``.md (the table, also printed), .csv and
    .png in ``out``."""
    text = table(records)
    (out / f"{name}.md").write_text(text + "\n")
    write_csv(records, out / f"{name}.csv")
    figure(records, out / f"{name}.png")
    print(text)


class Timer:
    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __str__(self) -> str:
        return f"{time.perf_counter() - self.t0:.1f} s"


# ----------------------------------------------------------------------------- surfaces
def spot_surface(L: int, radius: float, lat: float, lon: float = 0.0, *, gmrf_fraction: float = 0.2,
                 seed: int = 0, contrast: float = 0.7) -> np.ndarray:
    """One dark spot (radians; radius as a fraction of R_star) plus a small GMRF component.

    The GMRF draw has the paper's prior shape (γ = 2, κ = 1) and is scaled so that its
    coefficient norm is ``gmrf_fraction`` times that of the spot (mean excluded).  The l = 0
    coefficient is then set to zero, as in the paper's figures.
    """
    s = bm.spot(L, radius, lat, lon, contrast=contrast)
    s[0] = 0.0
    if gmrf_fraction > 0:
        g = bm.gmrf(L, 1.0, PAPER_GAMMA, PAPER_KAPPA, rng=seed)
        g[0] = 0.0
        s = s + gmrf_fraction * np.linalg.norm(s) / np.linalg.norm(g) * g
    return s


def darkest_latitude(coeffs: np.ndarray) -> tuple[float, float]:
    """(lat, lon) in degrees of the darkest point of a map (bayesmap's one spot finder)."""
    lat, lon = bm.darkest_point(coeffs)
    return float(np.degrees(lat[0])), float(np.degrees(lon[0]))


# ----------------------------------------------------------------------------- data
def simulate(L: int, beta: float, times: np.ndarray, coeffs: np.ndarray) -> dict[str, np.ndarray]:
    """Noiseless X(t), Y(t) (stellar radii) and flux F(t) of a surface."""
    n = times.size
    xy = bm.design_matrix(L, beta, times, kind="astrometry") @ coeffs
    f = bm.design_matrix(L, beta, times, kind="photometry") @ coeffs
    return {"x": xy[:n], "y": xy[n:], "flux": f}


def make_model(
    L: int, beta: float, times: np.ndarray, coeffs: np.ndarray, mode: str, snr: float | None,
    rng: np.random.Generator, *, noiseless_fraction: float = NOISELESS_FRACTION,
) -> tuple[bm.SurfaceModel, dict[str, float]]:
    """SurfaceModel for one data mode, simulated by :func:`bayesmap.observe`.

    ``snr=None`` is noiseless.  The same noise realisation is used for a channel whatever the
    mode (``observe`` draws X, Y and flux noise in a fixed order).  Noiseless data have
    σ = ``noiseless_fraction`` × rms(μ) per channel, i.e. ``observe`` at
    SNR = √N / ``noiseless_fraction`` without noise.
    """
    if mode not in MODES:
        raise ValueError(f"expected mode in {MODES}; got {mode!r}")
    level = np.sqrt(times.size) / noiseless_fraction if snr is None else snr
    # the paper's surfaces have no l = 0 term (F ~ 0), so only the linearised observable exists
    ast, ph, sig = bm.observe(
        coeffs, beta, times, snr=level, rng=rng, noise=snr is not None, photocentre="linear"
    )
    kw: dict[str, Any] = {}
    if mode in ("astrometry", "joint"):
        kw["astrometry"] = ast
    if mode in ("photometry", "joint"):
        kw["photometry"] = ph
    sigma = {"x": sig["sigma_x"], "y": sig["sigma_y"], "flux": sig["sigma_flux"]}
    return bm.SurfaceModel(L, 1.0, 0.0, **kw), sigma


# ----------------------------------------------------------------------------- inference
def grid_map(model: bm.SurfaceModel, betas: np.ndarray) -> bm.GridMAP:
    """The paper's grid-MAP estimator at the paper's (λ, γ, κ)."""
    return bm.grid_map(model, betas, PAPER_LAM, PAPER_GAMMA, PAPER_KAPPA)


@dataclass
class Outcome:
    """Scores of one reconstruction (angles in degrees)."""

    mode: str
    snr: float | None
    beta_true: float
    beta_med: float
    beta_lo: float
    beta_hi: float
    beta_gridmap: float
    spot_lat_true: float
    spot_lat_mean: float
    spot_lat_gridmap: float
    rel_mse: float
    rel_mse_gridmap: float
    tau_max: float
    acceptance: float
    short_chain: bool
    seconds: float
    inc_med: float
    inc_lo: float
    inc_hi: float
    map_post: Any = field(repr=False, default=None)
    gridmap: Any = field(repr=False, default=None)
    # posterior std of I - mean level, on map_post's grid
    std_map: Any = field(repr=False, default=None)

    @property
    def covered(self) -> bool:
        return self.beta_lo <= self.beta_true <= self.beta_hi

    @property
    def beta_err(self) -> float:
        return self.beta_med - self.beta_true

    @property
    def snr_label(self) -> str:
        return "noiseless" if self.snr is None else f"{self.snr:g}"


def reconstruct(
    model: bm.SurfaceModel, truth: np.ndarray, beta_true: float, spot_lat_true: float, *,
    mode: str, snr: float | None, nsteps: int, nwalkers: int = 32, seed: int = 0,
    n_map: int = 100, nlat: int = 60, nlon: int = 120, n_grid: int = 91,
) -> Outcome:
    """emcee over (β, λ, κ) (γ fixed at 1) plus the paper's grid-MAP at fixed (λ, γ, κ)."""
    clock = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=nwalkers, nsteps=nsteps, seed=seed, progress=False)
    short = any(issubclass(w.category, bm.ShortChainWarning) for w in caught)
    for w in caught:  # re-emit anything unexpected
        if not issubclass(w.category, bm.ShortChainWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    mp = bm.map_posterior(res, n_samples=n_map, seed=seed, nlat=nlat, nlon=nlon)
    p = res.draws(flat=True)
    b_lo, b_med, b_hi = np.degrees(np.percentile(p["beta"], [5, 50, 95]))
    i_lo, i_med, i_hi = np.percentile(p["inc_deg"], [5, 50, 95])
    gm = grid_map(model, np.linspace(0.0, np.pi / 2, n_grid))
    e = float(truth @ truth)
    # std of the map without its l = 0 (mean-level) term: astrometry never sees the mean, so its
    # prior (sd 1 in intensity) would otherwise fill the whole std map
    Y = bm.basis(model.L, mp.lat[:, None], mp.lon[None, :])[..., 1:]
    var = np.einsum("ijn,nm,ijm->ij", Y, mp.cov[1:, 1:], Y, optimize=True)
    return Outcome(
        mode=mode, snr=snr, beta_true=float(np.degrees(beta_true)), beta_med=float(b_med),
        beta_lo=float(b_lo), beta_hi=float(b_hi), beta_gridmap=float(np.degrees(gm.beta_hat)),
        spot_lat_true=float(np.degrees(spot_lat_true)), spot_lat_mean=darkest_latitude(mp.mean)[0],
        spot_lat_gridmap=darkest_latitude(gm.coeffs)[0],
        rel_mse=float(np.sum((mp.mean - truth) ** 2) / e),
        rel_mse_gridmap=float(np.sum((gm.coeffs - truth) ** 2) / e),
        tau_max=float(max(res.tau.values())), acceptance=float(np.mean(res.acceptance)),
        short_chain=short, seconds=time.perf_counter() - clock,
        inc_med=float(i_med), inc_lo=float(i_lo), inc_hi=float(i_hi),
        map_post=mp, gridmap=gm, std_map=np.sqrt(np.clip(var, 0.0, None)),
    )


def table_header() -> str:
    return (f"{'mode':<11} {'SNR':>9} {'beta':>5} {'b_grid':>6} {'b_med':>6} {'90% CI':>13} "
            f"{'cov':>3} {'dlat':>6} {'dlat_g':>6} {'relMSE':>7} {'rMSE_g':>7} {'tau':>5}")


def table_row(o: Outcome) -> str:
    ci = f"[{o.beta_lo:5.1f},{o.beta_hi:5.1f}]"
    covered = "yes" if o.covered else "no"
    dlat = o.spot_lat_mean - o.spot_lat_true
    dlat_g = o.spot_lat_gridmap - o.spot_lat_true
    short = "*" if o.short_chain else ""
    return (f"{o.mode:<11} {o.snr_label:>9} {o.beta_true:5.1f} {o.beta_gridmap:6.1f} "
            f"{o.beta_med:6.1f} {ci:>13} {covered:>3} {dlat:+6.1f} {dlat_g:+6.1f} "
            f"{o.rel_mse:7.3f} {o.rel_mse_gridmap:7.3f} {o.tau_max:5.1f}{short}")
