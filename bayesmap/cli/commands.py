"""The ``bayesmap`` command line: demo, simulate, fit and report.

::

    bayesmap demo [--out DIR] [--fast] [--seed N]
    bayesmap simulate --out DIR [--L 10] [--radius 0.2] [--lat-deg 35] [--lon-deg 0]
                      [--contrast 0.7] [--beta-deg 52] [--n-epochs 100] [--n-rotations 3]
                      [--period 1] [--snr 50] [--seed 0] [--photocentre exact|linear]
    bayesmap fit ASTROMETRY.csv [--photometry FILE] --L 10 --period P [--t0 0] --out DIR
                 [--nwalkers 32] [--nsteps 2000] [--burn N] [--thin N] [--seed 0]
                 [--angular-radius R] [--fixed NAME=VALUE ...] [--prior NAME=KIND:A,B ...]
                 [--mean-variance V] [--photocentre linear|exact] [--truth truth.json] [--restart]
    bayesmap report DIR [--import MODULE ...]
    bayesmap campaign fit|sbc|status|report ...   (see bayesmap.cli.campaign)

``fit`` keeps its chain in ``OUT/chain.h5``.  Run again with the same data and options,
it **resumes** that chain (and says so); a chain written with other data or options is
refused with the field that differs.  ``--restart`` starts afresh and keeps the old
chain as ``chain.h5.bak``.  Ctrl-C stops with one line and leaves the chain and the
previous ``posterior.nc`` whole; rerun the same command to continue.

Bad input (a malformed data file, a bad option value, a missing file) prints one line
``bayesmap: error: ...`` to stderr and exits with status 2, without a traceback.

Simulations use :func:`bayesmap.observe` and its SNR definition.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shlex
import sys
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from bayesmap._version import __version__
from bayesmap.cli import campaign as cli_campaign
from bayesmap.cli.options import coefficients_option as _coefficients_option
from bayesmap.cli.options import fixed_option as _fixed_option
from bayesmap.cli.options import law_option as _law_option
from bayesmap.cli.options import nonneg_float as _nonneg_float
from bayesmap.cli.options import nonneg_int as _nonneg_int
from bayesmap.cli.options import pair_option as _pair_option
from bayesmap.cli.options import positive_float as _positive_float
from bayesmap.cli.options import positive_int as _positive_int
from bayesmap.cli.options import prior_option as _prior_option
from bayesmap.cli.options import tempering_option as _tempering_option
from bayesmap.data.channels import AstrometricData, PhotometricData
from bayesmap.data.files import (
    DataFileError,
    read_along_scan,
    read_astrometry,
    read_photometry,
    read_radial_velocity,
    write_astrometry,
    write_photometry,
)
from bayesmap.data.gaia import read_gaia_epoch_astrometry
from bayesmap.inference.results import SampleResult
from bayesmap.inference.sampling import DEFAULT_TEMPERING, MAX_TEMPERING, ResumeWarning, sample
from bayesmap.model.orbits import KeplerOrbit
from bayesmap.model.parameters import ParameterSpace
from bayesmap.model.photocentre import relinearize
from bayesmap.model.surface import SurfaceModel
from bayesmap.output.summaries import circular_centred
from bayesmap.sim.simulate import observe, spot
from bayesmap.sphere.kernels import physical_limb_darkening
from bayesmap.util.blas import small_matrix_blas

__all__ = ["main"]

PROG = "bayesmap"
CHAIN_FILE = "chain.h5"


class _UsageError(ValueError):
    """Bad command-line input found after argument parsing."""


# ------------------------------------------------------------------------------ runtime
def _progress_available() -> bool:
    return importlib.util.find_spec("tqdm") is not None


def _note(msg: str) -> None:
    print(f"{PROG}: {msg}", file=sys.stderr)


# ------------------------------------------------------------------------------ simulation
def _simulate(
    L: int, radius: float, lat_deg: float, lon_deg: float, contrast: float, beta_deg: float,
    n_epochs: int, n_rotations: float, period: float, snr: float, seed: int,
    photocentre: str = "exact", limb_darkening: tuple[float, ...] = (),
) -> tuple[AstrometricData, PhotometricData, dict[str, Any]]:
    if not -90.0 <= beta_deg <= 90.0:
        raise _UsageError(f"expected --beta-deg in [-90, 90]; got {beta_deg}")
    if not -90.0 <= lat_deg <= 90.0:
        raise _UsageError(f"expected --lat-deg in [-90, 90]; got {lat_deg}")
    if n_epochs < 1:
        raise _UsageError(f"expected --n-epochs >= 1; got {n_epochs}")
    if not n_rotations > 0 or not period > 0:
        raise _UsageError(f"expected --n-rotations and --period > 0; got {n_rotations}, {period}")
    rng = np.random.default_rng(seed)
    if limb_darkening and not bool(physical_limb_darkening(np.asarray(limb_darkening))):
        raise _UsageError(
            "expected physical limb darkening (linear: 0 <= u1 <= 1; quadratic: u1 >= 0, "
            f"u1 + u2 <= 1, u1 + 2 u2 >= 0); got {list(limb_darkening)}"
        )
    coeffs = spot(L, radius, np.radians(lat_deg), np.radians(lon_deg), contrast=contrast)
    times = np.sort(rng.uniform(0.0, n_rotations * period, n_epochs))
    beta = float(np.radians(beta_deg))
    ast, ph, sig = observe(
        coeffs, beta, times, period=period, t0=0.0, snr=snr, rng=rng, photocentre=photocentre,
        limb_darkening=limb_darkening,
    )
    truth = {
        "photocentre": photocentre, "L": L,
        "radius": radius, "spot_lat_deg": lat_deg, "spot_lon_deg": lon_deg, "contrast": contrast,
        "beta": beta, "beta_deg": beta_deg, "inc_deg": 90.0 - beta_deg,
        "period": period, "t0": 0.0, "n_epochs": n_epochs, "n_rotations": n_rotations,
        "snr": snr, "seed": seed, **sig,
        "coeffs": coeffs.tolist(),
        **{f"u{k + 1}": float(u) for k, u in enumerate(limb_darkening)},
    }
    return ast, ph, truth


_REPORT_TRUTH = (
    "beta", "lam", "gamma", "kappa", "period", "u1", "u2",
    "coeffs", "spot_lat_deg", "spot_lon_deg",
)


def _report_truth(truth: dict[str, Any], L: int) -> dict[str, Any]:
    out = {k: truth[k] for k in _REPORT_TRUTH if k in truth}
    if "coeffs" in out and len(out["coeffs"]) != (L + 1) ** 2:
        del out["coeffs"]  # simulated at another degree: cannot be drawn on the fitted grid
    return out


# ------------------------------------------------------------------------------ output
def _report_note(res: SampleResult, thin: int | None) -> None:
    th = res.default_thin() if thin is None else thin
    n = res.draws(thin=th)["beta"].size
    print(
        f"writing the report ({n} stored draws, each with an exact map draw; thin {th}) ...",
        flush=True,
    )


def _print_result(
    res: SampleResult, truth: dict[str, Any] | None, report: Path, timing: str
) -> None:
    p = res.draws(thin=None, flat=True)
    inc = np.percentile(p["inc_deg"], [5, 50, 95])
    beta = np.degrees(np.percentile(p["beta"], [5, 50, 95]))
    t_inc = f"; truth {90.0 - np.degrees(truth['beta']):.1f}°" if truth and "beta" in truth else ""
    t_beta = f"; truth {np.degrees(truth['beta']):.1f}°" if truth and "beta" in truth else ""
    print(f"inclination i = {inc[1]:.1f}° (90% interval {inc[0]:.1f}°–{inc[2]:.1f}°){t_inc}")
    print(f"sub-observer latitude beta = {beta[1]:.1f}° "
          f"(90% interval {beta[0]:.1f}°–{beta[2]:.1f}°){t_beta}")
    if "position_angle" in res.free:
        om = np.percentile(circular_centred(np.degrees(p["position_angle"]), 360.0, 0.0),
                           [5, 50, 95])
        wraps = " (the interval runs through 0°)" if om[0] < 0 or om[2] >= 360 else ""
        print(f"position angle of the spin axis Omega = {om[1]:.1f}° "
              f"(90% interval {om[0]:.1f}° to {om[2]:.1f}°{wraps}; north through east)")
    diagnostics = _diagnostics(report.parent)
    _print_planets(res, diagnostics.get("planets", []))
    for statement in diagnostics.get("statements", []):
        print(f"note: {statement}")
    taus = ", ".join(f"{k} {v:.0f}" for k, v in res.tau.items())
    print(f"{res.nwalkers} walkers x {res.nsteps} steps (burn-in {res.burn}, "
          f"tempering T = {res.tempering:g}), autocorrelation times: {taus}; {timing}")
    print(f"report: {report}")


def _print_planets(res: SampleResult, table: Sequence[Mapping[str, Any]]) -> None:
    """Each planet's period, K and m sin i (RV), a₀ and mass (astrometry) (medians and 90%
    intervals of the report's ``table``; the report says more)."""
    from bayesmap.output.planets import orbits_of

    if not orbits_of(res):
        return
    rows = {(int(r["planet"]), str(r["quantity"])): r for r in table}
    for orbit in orbits_of(res):
        parts = []
        for q, label, unit, fmt in (("orbital_period", "P", " d", ".4g"),
                                    ("semi_amplitude", "K", " m/s", ".3g"),
                                    ("msini_mjup", "m sin i", " M_Jup", ".3g"),
                                    ("mass_rv_mjup", "mass from K and i_orb", " M_Jup", ".3g"),
                                    ("a0_mas", "a0", " mas", ".3g"),
                                    ("mass_mjup", "mass", " M_Jup", ".3g")):
            r = rows.get((orbit.index, q))
            if r is not None:
                parts.append(f"{label} = {r['median']:{fmt}}{unit} "
                             f"(90%: {r['q5']:{fmt}}–{r['q95']:{fmt}})")
        print(f"planet {orbit.index}: " + ", ".join(parts)
              + " — conditional on the planet existing; see the report's Planets section")


def _diagnostics(out: Path) -> dict[str, Any]:
    """The report's ``diagnostics.json``: the statements (prior-dominated quantities, misfits)
    and the planets' table; empty if it does not load."""
    from bayesmap.output.report import DIAGNOSTICS_FILE

    try:
        data = json.loads((out / DIAGNOSTICS_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


@contextmanager
def _warnings_as_notes() -> Iterator[None]:
    """Print each warning at once as one ``bayesmap: warning: ...`` line, not at the end.

    Each text is printed once.
    """
    seen: set[str] = set()

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, ResumeWarning):
            text = str(message)
        else:
            text = f"warning: {category.__name__}: {message}"
        if text not in seen:
            seen.add(text)
            _note(text)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


def _use_agg() -> None:
    import matplotlib

    matplotlib.use("Agg")


# ------------------------------------------------------------------------------ commands
def _cmd_demo(args: argparse.Namespace, command: str) -> int:
    from bayesmap.output.report import write_report

    t_start = time.perf_counter()
    L, radius, lat, beta_deg, n, snr = 10, 0.08, 35.0, 52.0, 100, 50.0
    nwalkers, nsteps = (32, 400) if args.fast else (32, 2000)
    print(f"{PROG} demo: the paper's main example: a spot of radius {radius:.0%} R* "
          f"(contrast 0.7) at latitude {lat:g}°, beta = {beta_deg:g}° "
          f"(inclination {90 - beta_deg:g}°), L = {L}, N = {n} epochs over 3 rotations, "
          f"joint astrometry + photometry at SNR = {snr:g} per channel")
    ast, ph, truth = _simulate(L, radius, lat, 0.0, 0.7, beta_deg, n, 3.0, 1.0, snr, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_astrometry(out / "astrometry.csv", ast)
    write_photometry(out / "photometry.csv", ph)
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    model = SurfaceModel(L, 1.0, 0.0, ast, ph)
    print(f"fitting with emcee: {nwalkers} walkers x {nsteps} steps ...", flush=True)
    with _warnings_as_notes():
        res = sample(model, nwalkers=nwalkers, nsteps=nsteps, seed=args.seed, progress=False)
        t_fit = time.perf_counter()
        _report_note(res, None)
        report = write_report(res, out, truth=_report_truth(truth, L), command=command)
    t_end = time.perf_counter()
    _print_result(res, truth, report, f"fit {t_fit - t_start:.1f} s, report {t_end - t_fit:.1f} s")
    return 0


def _cmd_simulate(args: argparse.Namespace, command: str) -> int:
    ast, ph, truth = _simulate(
        args.L, args.radius, args.lat_deg, args.lon_deg, args.contrast, args.beta_deg,
        args.n_epochs, args.n_rotations, args.period, args.snr, args.seed,
        args.photocentre, tuple(args.limb_darkening),
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    truth["command"] = command
    paths = [
        write_astrometry(out / "astrometry.csv", ast),
        write_photometry(out / "photometry.csv", ph),
    ]
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    paths.append(out / "truth.json")
    print(f"wrote {', '.join(map(str, paths))}")
    print(f"noise sigma: x {truth['sigma_x']:.3g} R*, y {truth['sigma_y']:.3g} R*, "
          f"flux {truth['sigma_flux']:.3g}")
    return 0


def _read_truth(path: str | None) -> dict[str, Any] | None:
    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            truth = json.load(fh)
    except json.JSONDecodeError as exc:
        raise _UsageError(f"{path}, line {exc.lineno}: not valid JSON: {exc.msg}") from None
    if not isinstance(truth, dict):
        raise _UsageError(
            f"{path}: expected a JSON object of true parameters; got {type(truth).__name__}"
        )
    numeric_keys = (
        "beta", "beta_deg", "inc_deg", "lam", "gamma", "kappa", "spot_lat_deg", "spot_lon_deg"
    )
    for key in numeric_keys:
        if key in truth and not isinstance(truth[key], (int, float)):
            raise _UsageError(f"{path}: expected {key!r} to be a number; got {truth[key]!r}")
    coeffs = truth.get("coeffs")
    numeric_list = isinstance(coeffs, list) and all(isinstance(v, (int, float)) for v in coeffs)
    if coeffs is not None and not numeric_list:
        raise _UsageError(f"{path}: expected 'coeffs' to be a list of numbers")
    return truth


def _cmd_fit(args: argparse.Namespace, command: str) -> int:
    from bayesmap.output.report import write_report

    t_start = time.perf_counter()
    sky = args.gaia or args.along_scan
    if args.astrometry is None and not args.photometry and not sky and not args.rv:
        raise _UsageError(
            "expected an astrometry file, --gaia FILE, --along-scan FILE, --photometry FILE or "
            "--rv FILE; got none"
        )
    if sky and args.astrometry:
        raise _UsageError(
            "expected one kind of astrometry: a 2-D astrometry file or --gaia/--along-scan, "
            "not both"
        )
    if args.gaia and args.along_scan:
        raise _UsageError("expected --gaia or --along-scan, not both")
    priors = dict(args.prior)
    theta = args.angular_radius
    # the prior sets θ★; its centre is the nominal value
    if sky and theta is None and "angular_radius" in priors:
        pr = priors["angular_radius"]
        theta = float(getattr(pr, "mu", 0.5 * (pr.lo + pr.hi)))
    if sky and theta is None:
        raise _UsageError(
            "expected --angular-radius (mas), or --prior angular_radius=..., with --gaia or "
            "--along-scan: their positions are angles"
        )
    if args.source_id is not None and not args.gaia:
        raise _UsageError("expected --source-id only with --gaia")
    if args.angular_radius is not None and not (sky or args.astrometry):
        raise _UsageError(
            "expected --angular-radius only with astrometry (it scales positions, not flux)"
        )
    ast = scan = None
    with _warnings_as_notes():  # what the readers drop or doubt, as bayesmap notes
        if args.astrometry:
            ast = read_astrometry(args.astrometry, angular_radius=args.angular_radius)
        if args.gaia:
            scan = read_gaia_epoch_astrometry(args.gaia, source_id=args.source_id)
        elif args.along_scan:
            scan = read_along_scan(args.along_scan)
        ph = read_photometry(args.photometry) if args.photometry else None
        rv = read_radial_velocity(args.rv, drop_nan=True) if args.rv else None
    truth = _read_truth(args.truth)
    fixed = dict(args.fixed)
    out = Path(args.out)
    chain = out / CHAIN_FILE
    with _warnings_as_notes():
        extra: dict[str, Any] = {}
        if args.mean_variance is not None:
            extra["mean_variance"] = args.mean_variance
        extra["limb_darkening"] = args.limb_darkening
        # --noise-scale / --excess-noise: given alone, every kind; or the kinds named
        for name in ("noise_scale", "excess_noise"):
            value = getattr(args, name)
            if value is not None:
                extra[name] = True if not value else value
        # along-scan data stay in mas; θ★ scales the model (and may get a --prior)
        if scan is not None:
            extra.update(along_scan=scan, angular_radius=theta)
        if args.bayes_factor and args.planets != 1:
            raise _UsageError(f"expected --bayes-factor with --planets 1; got --planets "
                              f"{args.planets} (for several planets, or orbit priors of your "
                              "own: bayesmap.inference.nested.planet_bayes_factor, dynesty)")
        if args.bayes_factor and any(k.startswith(("orbital_period", "eccentricity",
                                                   "mean_anomaly")) for k in (*priors, *fixed)):
            own = [k for k in (*priors, *fixed)
                   if k.startswith(("orbital_period", "eccentricity", "mean_anomaly"))]
            raise _UsageError(f"expected --bayes-factor with the orbit's default priors (its grid "
                              f"integrates them); got --prior/--fixed on {', '.join(own)} (for "
                              "your own: bayesmap.inference.nested.planet_bayes_factor, dynesty)")
        if rv is not None:
            extra.update(radial_velocity=rv, **_velocities(args, priors))
        elif (args.equatorial_velocity is not None or args.convective_blueshift is not None
              or {"equatorial_velocity", "convective_blueshift"} & set(priors)):
            raise _UsageError("expected --equatorial-velocity, --convective-blueshift and their "
                              "--prior only with --rv FILE")
        if args.planets:
            if scan is None and rv is None:
                raise _UsageError("expected --gaia, --along-scan or --rv with --planets: an "
                                  "orbit moves the photocentre on the sky, or the star's RV")
            times = np.concatenate([d.times for d in (scan, rv) if d is not None])
            extra["components"] = [
                KeplerOrbit.for_times(times, index=k + 1, stellar_mass=args.stellar_mass,
                                      thiele_innes_sd=args.thiele_innes_sd,
                                      astrometry=scan is not None,
                                      radial_velocity=rv is not None,
                                      semi_amplitude_sd=args.semi_amplitude_sd)
                for k in range(args.planets)]
        model = SurfaceModel(args.L, args.period, args.t0, ast, ph, **extra)
        if args.photocentre == "exact":
            model = _relinearized(model, priors, fixed, args.seed)
        # the priors and fixed values checked before anything is printed or written
        ParameterSpace.create(model.parameters, priors=priors, fixed=fixed)
        out.mkdir(parents=True, exist_ok=True)
        if chain.exists() and args.restart:
            _note(f"starting afresh (--restart); the previous chain is kept as {chain}.bak")
        progress = _progress_available()
        print(f"fitting {model} with emcee: {args.nwalkers} walkers x {args.nsteps} steps; "
              f"chain in {chain}", flush=True)
        res = sample(
            model, nwalkers=args.nwalkers, nsteps=args.nsteps, seed=args.seed, progress=progress,
            priors=priors, fixed=fixed, backend=chain, restart=args.restart, burn=args.burn,
            tempering=args.tempering,
        )
        bf = _bayes_factor(model, res, args, priors, fixed) if args.bayes_factor else None
        t_fit = time.perf_counter()
        _report_note(res, args.thin)
        report_truth = _report_truth(truth, args.L) if truth else None
        report = write_report(res, out, truth=report_truth, command=command, thin=args.thin,
                              bayes_factor=bf)
    t_end = time.perf_counter()
    timing = f"reading and sampling {t_fit - t_start:.1f} s, report {t_end - t_fit:.1f} s"
    _print_result(res, truth, report, timing)
    return 0


def _velocities(args: argparse.Namespace, priors: Mapping[str, Any]) -> dict[str, Any]:
    """The RV's v_eq and δV_c for the model: fixed at the option's value, or the --prior given
    (sampled); v_eq must be one or the other."""
    out: dict[str, Any] = {}
    for name, value in (("equatorial_velocity", args.equatorial_velocity),
                        ("convective_blueshift", args.convective_blueshift)):
        if value is not None and name in priors:
            raise _UsageError(f"expected --{name.replace('_', '-')} or --prior {name}=..., not "
                              "both")
        if name in priors:
            out[name] = priors[name]
        elif value is not None:
            out[name] = value
    if "equatorial_velocity" not in out:
        raise _UsageError("expected --equatorial-velocity V (km/s, v_eq = 2 pi R*/P) or "
                          "--prior equatorial_velocity=normal:MEAN,SD with --rv: the RV's "
                          "rotational term is 1000 v_eq cos(beta) X")
    return out


def _bayes_factor(model: SurfaceModel, res: SampleResult, args: argparse.Namespace,
                  priors: Mapping[str, Any], fixed: Mapping[str, Any]) -> dict[str, Any]:
    """The planet's Bayes factor: the no-planet model sampled with the run's settings, then
    :func:`bayesmap.inference.nested.periodogram_bayes_factor` over 8 of its draws (6 × 12
    points in e and M₀ per frequency: minutes for a Gaia source's 700 rows)."""
    from bayesmap.inference.nested import periodogram_bayes_factor, without_planets

    print("the Bayes factor: sampling the model without the planet ...", flush=True)
    none = without_planets(model)
    null = sample(none, nwalkers=args.nwalkers, nsteps=args.nsteps, seed=args.seed,
                  progress=False, priors=priors, fixed=fixed, burn=args.burn,
                  tempering=args.tempering)
    print("the Bayes factor: integrating the orbit on its grid over 8 of those draws (minutes "
          "for a Gaia source) ...", flush=True)
    bf = periodogram_bayes_factor(model, null, n_draws=8, eccentricities=6, mean_anomalies=12,
                                  seed=args.seed)
    tempered = (f", both evidences of the likelihood tempered at T = {bf['tempering']:g} as the "
                "run's posterior (--tempering 1: the plain Bayes factor)"
                if bf["tempering"] != 1 else "")
    print(f"ln B (planet against none) = {bf['log_bf']:.2f} ± {bf['log_bf_err']:.2f}: "
          f"{bf['verdict']}{tempered}", flush=True)
    return bf


def _relinearized(
    model: SurfaceModel, priors: dict[str, Any], fixed: dict[str, Any], seed: int
) -> SurfaceModel:
    """``--photocentre exact``: the model relinearised about its mean flux.

    See :func:`bayesmap.model.photocentre.relinearize`.
    """
    if not any(np.any(c.projection[:, :2] != 0) for c in model.channels):
        raise _UsageError(
            "expected astrometry or RVs with --photocentre exact (it divides the positions "
            "and the RVs by the flux, not the flux itself)"
        )
    print("relinearising the photocentre (X, Y)/F"
          + (" and the RV" if any(k.name == "rv" for k in model.kinds) else "")
          + " about the mean flux (MAP fits) ...", flush=True)
    out = relinearize(model, iterations=3, priors=priors, fixed=fixed, rng=seed)
    rec = out.photocentre
    flux = np.concatenate([f for f in rec["mean_flux"] if f is not None])
    change = rec["flux_change"]
    last = "" if change is None else f"; last relative change {change:.1e}"
    which = " and ".join(w for w, has in (
        ("astrometric", any(k.astrometric for k in model.kinds)),
        ("RV", any(k.name == "rv" for k in model.kinds))) if has)
    print(f"mean flux F over the {which} epochs {flux.min():.4f} to {flux.max():.4f}, "
          f"after {rec['iterations']} iteration(s){last}", flush=True)
    return out


def _cmd_report(args: argparse.Namespace, command: str) -> int:
    import importlib

    from bayesmap.output.report import render_report

    for module in args.plugins:  # modules that register a run's own kinds, priors, components
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ValueError(f"expected --import {module} to be an importable module (on "
                             f"PYTHONPATH or installed); importing it failed: {exc}") from None
    print(f"report: {render_report(args.dir)}")
    return 0


# ------------------------------------------------------------------------------ parser
def _parser() -> argparse.ArgumentParser:
    description = (
        "Bayesian stellar surface maps and inclinations from astrometric jitter, light curves "
        "and radial velocities."
    )
    ap = argparse.ArgumentParser(prog=PROG, description=description)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    d = sub.add_parser("demo", help="simulate the paper's main example, fit it and write a report")
    d.add_argument("--out", default="bayesmap-demo",
                   help="output directory (default: bayesmap-demo)")
    d.add_argument("--fast", action="store_true", help="a short chain (a few hundred steps)")
    d.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")

    s = sub.add_parser("simulate",
                       help="write simulated astrometry.csv, photometry.csv and truth.json")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--L", type=_nonneg_int, default=10, help="maximum degree (default 10)")
    s.add_argument("--radius", type=_positive_float, default=0.2,
                   help="spot radius in R_star (default 0.2)")
    s.add_argument("--lat-deg", type=float, default=35.0,
                   help="spot latitude, degrees (default 35)")
    s.add_argument("--lon-deg", type=float, default=0.0,
                   help="spot longitude, degrees (default 0)")
    s.add_argument("--contrast", type=float, default=0.7,
                   help="fractional intensity deficit (default 0.7)")
    s.add_argument("--beta-deg", type=float, default=52.0,
                   help="sub-observer latitude, degrees (default 52)")
    s.add_argument("--n-epochs", type=_positive_int, default=100,
                   help="number of epochs (default 100)")
    s.add_argument("--n-rotations", type=_positive_float, default=3.0,
                   help="time span in periods (default 3)")
    s.add_argument("--period", type=_positive_float, default=1.0,
                   help="rotation period (default 1)")
    s.add_argument("--snr", type=_positive_float, default=50.0,
                   help="SNR = |signal|_2 / sigma per channel (default 50)")
    s.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    s.add_argument("--photocentre", choices=("exact", "linear"), default="exact",
                   help="exact (default): positions (X, Y)/F; linear: the first moments (X, Y)")
    s.add_argument("--limb-darkening", type=_coefficients_option, default=(), metavar="U1[,U2]",
                   help="limb darkening of the simulated star (polynomial law), e.g. 0.4,0.25 "
                   "(default none)")

    f = sub.add_parser(
        "fit", help="sample inclination and hyperparameters; write posterior.nc and a report"
    )
    f.add_argument("astrometry", nargs="?", default=None,
                   help="astrometry CSV (time, x, y, sigma or sigma_x, sigma_y); "
                   "omit for a photometry-only fit")
    f.add_argument("--photometry", help="photometry CSV (time, flux, sigma)")
    f.add_argument("--rv", metavar="FILE",
                   help="radial velocities CSV/ECSV (time, rv, sigma[, instrument]) in m/s, "
                   "positive receding; one offset per instrument is marginalised; rows with "
                   "NaN or empty cells are dropped with a note. Needs --equatorial-velocity or "
                   "--prior equatorial_velocity=...")
    f.add_argument("--equatorial-velocity", type=_positive_float, default=None, metavar="KM_S",
                   help="with --rv: v_eq = 2 pi R*/P in km/s, fixed (or sample it with "
                   "--prior equatorial_velocity=normal:MEAN,SD)")
    f.add_argument("--convective-blueshift", type=_nonneg_float, default=None, metavar="M_S",
                   help="with --rv: the quiet photosphere's convective blueshift in m/s, "
                   "fixed (default 0: none; sample it with --prior "
                   "convective_blueshift=uniform:0,500)")
    f.add_argument("--gaia", metavar="FILE",
                   help="Gaia DR4 EPOCH_ASTROMETRY file (CSV, ECSV, VOTable or FITS): "
                   "along-scan abscissae in mas, times in days from J2017.5; "
                   "needs --angular-radius (mas)")
    f.add_argument("--source-id", type=int, default=None,
                   help="the source in a --gaia file with several")
    f.add_argument("--along-scan", metavar="FILE",
                   help="along-scan CSV/ECSV (time [d], w, sigma, scan_angle [rad]"
                   "[, parallax_factor]), w and sigma in mas; needs --angular-radius (mas)")
    f.add_argument("--L", type=_nonneg_int, required=True, help="maximum degree")
    f.add_argument("--period", type=_positive_float, required=True,
                   help="rotation period (units of time)")
    f.add_argument("--t0", type=float, default=0.0, help="reference epoch (default 0)")
    f.add_argument("--out", required=True, help="output directory")
    f.add_argument("--nwalkers", type=_positive_int, default=32, help="emcee walkers (default 32)")
    f.add_argument("--nsteps", type=_positive_int, default=2000,
                   help="steps per walker (default 2000)")
    f.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    f.add_argument("--angular-radius", type=_positive_float, default=None,
                   help="angular stellar radius in the unit of the astrometry file (e.g. uas); "
                   "default: the file is in stellar radii. With --gaia/--along-scan: theta* in "
                   "mas, fixed unless given a --prior")
    f.add_argument("--burn", type=_nonneg_int, default=None,
                   help="steps discarded as burn-in (default nsteps/4)")
    f.add_argument("--tempering", type=_tempering_option, default=DEFAULT_TEMPERING, metavar="T",
                   help=f"evidence to the power 1/T, T in [1, {MAX_TEMPERING:g}], in the "
                   f"parameters' posterior (default {DEFAULT_TEMPERING:g}, calibrated on spotted "
                   "stars; 1: the exact posterior, right for GMRF-like surfaces)")
    f.add_argument("--thin", type=_positive_int, default=None,
                   help="keep every THIN-th step in posterior.nc "
                   "(default: about tau/2, at most ~1000 draws)")
    f.add_argument("--fixed", type=_fixed_option, action="append", default=[], metavar="NAME=VALUE",
                   help="fix a parameter (repeatable), e.g. --fixed kappa=3 or --fixed lam=1e4; "
                   "--fixed gamma=free samples gamma, which is fixed at 1 by default")
    f.add_argument("--prior", type=_prior_option, action="append", default=[],
                   metavar="NAME=KIND:A,B",
                   help="prior of a parameter (repeatable): uniform:LO,HI, loguniform:LO,HI, "
                   "normal:MEAN,SD or cosine:LO,HI, e.g. --prior kappa=uniform:0,8")
    f.add_argument("--limb-darkening", type=_law_option, default=(), metavar="LAW",
                   help="limb darkening of every channel: 'linear' or 'quadratic' (sampled, "
                   "physical priors) or U1[,U2] (fixed; --fixed u1=free samples it). "
                   "A free period: --prior period=normal:P,SD")
    f.add_argument("--mean-variance", type=_positive_float, default=None,
                   help="prior variance of the l = 0 coefficient "
                   "(default 4 pi: unit sd on the mean intensity)")
    f.add_argument("--photocentre", choices=("linear", "exact"), default="linear",
                   help="linear (default): fit the first moments (X, Y) and the RV's linear "
                   "form, i.e. F = 1; exact: fit (X, Y)/F and RV/F, relinearised about the "
                   "flux of the MAP mean map (3 iterations) before sampling; for large spots "
                   "or RVs of m/s precision, exact")
    f.add_argument("--noise-scale", nargs="*", default=None, metavar="KIND",
                   help="sample a noise scale s per channel kind (sigma -> s sigma; prior "
                   "log-uniform on [0.1, 10]): for real data whose errors are not exact. Alone: "
                   "every kind; or name them (along_scan, astrometry, photometry)")
    f.add_argument("--excess-noise", nargs="*", default=None, metavar="KIND",
                   help="sample an excess noise e per channel kind (sigma^2 -> sigma^2 + e^2, "
                   "as Gaia's astrometric excess noise; prior half-normal, scale 3x the median "
                   "sigma). Alone: every kind; or name them")
    f.add_argument("--planets", type=_nonneg_int, default=0, metavar="N",
                   help="fit N Keplerian orbits with the surface (along-scan data, RVs or "
                   "both): "
                   "orbital_period (log-uniform over the periods the epochs sample), "
                   "eccentricity (uniform on [0, 0.95]) and mean_anomaly sampled, the "
                   "Thiele-Innes constants marginalised; the 2nd planet's names end in _2")
    f.add_argument("--bayes-factor", action="store_true",
                   help="with --planets 1: the Bayes factor of the planet against none (the "
                   "no-planet model is sampled too, then the orbit integrated on a grid over "
                   "8 of its draws: minutes for a Gaia source), in the report")
    f.add_argument("--stellar-mass", type=_pair_option, default=(1.0, 0.1), metavar="MEAN,SD",
                   help="the host's mass in solar masses (a Gaussian) for the planets' masses "
                   "(default 1,0.1)")
    f.add_argument("--thiele-innes-sd", type=_positive_float, default=10.0, metavar="MAS",
                   help="prior sd of each Thiele-Innes constant in mas (default 10)")
    f.add_argument("--semi-amplitude-sd", type=_positive_float, default=100.0, metavar="M_S",
                   help="with --planets and --rv: prior sd of K cos(omega) and K sin(omega) "
                   "in m/s (default 100)")
    f.add_argument("--truth", default=None, help="truth.json of a simulation, shown in the report")
    g = f.add_mutually_exclusive_group()
    g.add_argument("--restart", action="store_true",
                   help=f"start afresh even if OUT/{CHAIN_FILE} holds a chain "
                   f"(kept as {CHAIN_FILE}.bak)")
    g.add_argument("--resume", action="store_true",
                   help=f"continue OUT/{CHAIN_FILE} (the default; kept for old scripts)")

    r = sub.add_parser("report", help="re-render DIR/report.html from DIR/posterior.nc")
    r.add_argument("dir", help="directory holding posterior.nc")
    r.add_argument("--import", dest="plugins", action="append", default=[], metavar="MODULE",
                   help="import MODULE first: it registers a custom channel kind, map prior or "
                        "component that the run uses (repeatable)")
    cli_campaign.add_parser(sub)
    return ap


_COMMANDS = {"demo": _cmd_demo, "simulate": _cmd_simulate, "fit": _cmd_fit, "report": _cmd_report,
             "campaign": cli_campaign.run}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 2 bad input)."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    try:
        args = parser.parse_args(args_list)
    except SystemExit as exc:  # --help, --version, or a usage error already printed by argparse
        return exc.code if isinstance(exc.code, int) else 2
    command = shlex.join([PROG, *args_list])
    _use_agg()
    try:
        with small_matrix_blas():
            return _COMMANDS[args.command](args, command)
    except KeyboardInterrupt:
        if args.command == "fit":
            where = (
                f" the chain so far is in {Path(args.out) / CHAIN_FILE}; "
                "rerun the same command to resume;"
            )
        elif args.command == "campaign":
            where = " finished campaign tasks are kept; rerun to continue;"
        else:
            where = ""
        _note(f"interrupted;{where} any earlier posterior.nc and report are unchanged")
        return 130
    except FileNotFoundError as exc:
        _note(f"error: no such file: {exc.filename}" if exc.filename else f"error: {exc}")
    except DataFileError as exc:
        _note(f"error: {exc}")
    except (ValueError, OSError, ImportError) as exc:
        _note(f"error: {exc}")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
