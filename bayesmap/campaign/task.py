r"""One task of a campaign: its specification, and the function a worker runs for it.

A :class:`Task` is plain JSON-ready data: an ``id``; either ``data`` (paths of the
star's data files) or ``simulation`` (a simulation spec, see below); the model
configuration (``L``, ``period``, ``t0``, ``angular_radius``, ...); the sampler
configuration (``nwalkers``, ``nsteps``, ``burn``, ``priors``, ``fixed``); and for a
calibration study ``rank_draws``, the number of thinned posterior draws among which the
rank of each true value is taken.

:func:`execute` fits one task and writes, in ``<out>/tasks/<id>/``, first
``posterior.nc`` (through :func:`bayesmap.inference.results.save`, atomic) and then
``record.json`` (atomic): its status, timing, per-parameter summary, the marginalised
nuisances' summary (``nuisances``: Gaia offsets, parallax, proper motion) when the model has
them and, for a simulation, the truth and the ranks.  A record says ``done`` only once the
run file is whole, so a task killed at any moment is simply redone.  Any exception inside the task
(a corrupt data file, a bad configuration) is caught and recorded as ``failed`` with
its message; it never takes the campaign down.

Seeds
-----
The campaign seed *s* and the task's index *k* give the task the
:class:`numpy.random.SeedSequence` child ``SeedSequence(s).spawn(n)[k]``, built directly
as ``SeedSequence(s, spawn_key=(k,))`` (the same object, without making all *n*).  That
child spawns three streams: the simulation, the sampler's integer seed, and the choice
of rank draws.  A task's result therefore depends on (seed, index, spec) only, never on
the number of workers or the order of completion.

Simulation specs
----------------
``{"kind": "prior", "mode": "joint" | "photometry" | "astrometry", "n_epochs": 60,
"n_rotations": 3, "snr": 10}`` — simulation-based calibration: the parameters are drawn
from the fit's prior, the map from the GMRF prior at those values, and the data get
noise of a **fixed** σ per channel, which does not depend on the draw (see
:func:`bayesmap.campaign.sbc.fixed_sigma`).

``{"kind": "spot", "mode": ..., "beta": 0.6, "radius": 0.15, "lat_deg": 30, "lon_deg": 0,
"contrast": 0.7, "snr": 100, "n_epochs": 100, "n_rotations": 3}`` — one dark spot seen
at a given β, noise from :func:`bayesmap.observe`'s SNR definition (a gallery); optional
``"remove_mean": true`` (l = 0 set to zero; the data are then the linear first moments, as a
mean-free map has no photocentre), ``"photocentre": "exact" | "linear"`` (default exact) and
``"gmrf_fraction": f`` (plus a GMRF draw
of shape ``gmrf_gamma`` = 2, ``gmrf_kappa`` = 1 scaled to f times the spot's norm).

``{"kind": "spots", "mode": ..., "beta": 0.6, "snr": 100, "spots": [{"radius": 0.15,
"lat_deg": 30, "lon_deg": 0, "contrast": 0.7}, ...], "L_sim": 30, "smoothing": 0.02,
"n_epochs": 100, "n_rotations": 3}`` — a real-like star (:mod:`bayesmap.campaign.calibration`):
unit photosphere with dark spots, expanded to degree ``L_sim`` (above the fit's L: not
band-limited; edges tapered by ``smoothing`` radians), observed as the linear moments and
the flux; ``"random_signs": true`` flips each l >= 1 coefficient's sign at random.  The truth
keeps the map truncated at the fit's L and the first spot's centre, and the record gets
:func:`bayesmap.campaign.calibration.map_checks`.
"""

from __future__ import annotations

import json
import os
import platform
import time
import traceback
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bayesmap.data.channels import AstrometricData, PhotometricData
from bayesmap.model.distributions import prior_from_dict
from bayesmap.model.parameters import ParameterSpace
from bayesmap.model.surface import SurfaceModel
from bayesmap.sim.simulate import gmrf, observe, spot, spots
from bayesmap.sphere.harmonics import band_limit
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.files import atomic_write

__all__ = ["MODES", "RECORD_FILE", "RUN_FILE", "SBC_SAMPLER", "Task", "check_run_file", "execute",
           "load_record", "read_record", "sbc_tasks", "task_seed", "write_json"]

MODES = ("joint", "photometry", "astrometry")
RUN_FILE = "posterior.nc"
RECORD_FILE = "record.json"
_DATA_KEYS = ("astrometry", "photometry", "along_scan", "gaia")
_MODEL_KEYS = ("L", "period", "t0", "angular_radius", "mean_variance", "limb_darkening",
               "source_id", "noise_scale", "excess_noise", "planets", "stellar_mass",
               "stellar_mass_sd", "thiele_innes_sd")
_SAMPLER_KEYS = ("nwalkers", "nsteps", "burn", "priors", "fixed", "tempering")
#: the sampler of an SBC fit: 32 walkers x 1200 steps, burn 300 (τ ≈ 10-15 steps at L = 6:
#: ~70 τ kept), untempered: SBC checks the exact posterior on data the model assumes
SBC_SAMPLER = {"nwalkers": 32, "nsteps": 1200, "burn": 300, "tempering": 1.0}


@dataclass(frozen=True)
class Task:
    """One fit of a campaign; every field is JSON-ready (see the module notes)."""

    id: str
    model: Mapping[str, Any]
    sampler: Mapping[str, Any] = field(default_factory=dict)
    data: Mapping[str, str] = field(default_factory=dict)
    simulation: Mapping[str, Any] | None = None
    rank_draws: int | None = None
    coeff_draws: bool = True

    def __post_init__(self) -> None:
        tid = str(self.id)
        if not tid or tid in (".", "..") or any(c in tid for c in "/\\\0") or tid.strip() != tid:
            raise ValueError("expected a task id usable as a folder name (no slashes, not empty); "
                             f"got {self.id!r}")
        for what, given, known in (("model", self.model, _MODEL_KEYS),
                                   ("sampler", self.sampler, _SAMPLER_KEYS),
                                   ("data", self.data, _DATA_KEYS)):
            extra = sorted(set(given) - set(known))
            if extra:
                raise ValueError(f"task {tid!r}: expected {what} keys among {list(known)}; "
                                 f"got {extra}")
        if "L" not in self.model:
            raise ValueError(f"task {tid!r}: expected the model's degree 'L'")
        if bool(self.data) == (self.simulation is not None):
            raise ValueError(f"task {tid!r}: expected either data files or a simulation spec, not "
                             f"{'both' if self.data else 'neither'}")
        if (self.simulation is not None
                and self.simulation.get("kind") not in ("prior", "spot", "spots")):
            raise ValueError(f"task {tid!r}: expected a simulation kind 'prior', 'spot' or "
                             f"'spots'; got {self.simulation.get('kind')!r}")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Task:
        return cls(**dict(d))


def task_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The task's SeedSequence: ``SeedSequence(seed).spawn(n)[index]`` for any n > index."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


def write_json(path: Path, obj: Any) -> None:
    """Write JSON atomically (:func:`bayesmap.util.files.atomic_write`)."""
    atomic_write(path, json.dumps(obj, indent=1, allow_nan=True))


def read_record(folder: Path) -> dict[str, Any] | None:
    """A task's record, or None if it has none (or an unreadable one: the task is redone)."""
    return load_record(folder)[0]


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _hdf5_end(header: bytes) -> tuple[int, int] | None:
    """(base address, end-of-file address) from an HDF5 superblock (versions 0-3), or None."""
    if len(header) < 12 or not header.startswith(_HDF5_SIGNATURE):
        return None
    version = header[8]
    if version in (0, 1):
        size = header[13] if len(header) > 13 else 0
        start = 24 if version == 0 else 28
    elif version in (2, 3):
        size = header[9]
        start = 12
    else:
        return None
    if size not in (2, 4, 8) or len(header) < start + 3 * size:
        return None
    fields = [int.from_bytes(header[start + i * size:start + (i + 1) * size], "little")
              for i in range(3)]
    # v0/1: base, free-space, end of file; v2/3: base, superblock extension, end of file
    return fields[0], fields[2]


def check_run_file(path: Path) -> str | None:
    """Why the run file at ``path`` would not load, or None if it looks whole.

    Cheap (no data are read): the HDF5 signature, the end-of-file address that the
    superblock stores against the file's size (a truncated file is shorter), then the root
    group's metadata and its ``posterior`` and ``sample_stats`` groups through h5py
    (checksummed metadata: bytes overwritten there are caught too).  Damage inside a
    compressed data chunk is found only when the file is read whole
    (:func:`bayesmap.inference.results.load`).
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            header = fh.read(64)
    except FileNotFoundError:
        return "missing"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if size == 0:
        return "empty file (0 bytes)"
    end = _hdf5_end(header)
    if end is None:
        return f"not an HDF5 (netCDF-4) file: no valid superblock in its first {len(header)} bytes"
    base, eof = end
    if size < base + eof:
        return f"truncated: {size} bytes of the {base + eof} its header records"
    import h5py

    try:
        with h5py.File(path, "r") as h5:
            missing = [g for g in ("posterior", "sample_stats") if g not in h5]
    except Exception as exc:  # noqa: BLE001 - h5py raises OSError, RuntimeError, KeyError, ...
        return f"cannot be opened ({type(exc).__name__}: {exc})"
    if missing:
        return f"incomplete: no {' or '.join(missing)} group"
    return None


def load_record(folder: Path) -> tuple[dict[str, Any] | None, str | None]:
    """(record, problem) of a task folder: its record if it loads, and why its output would not.

    No ``record.json``: (None, None), the task has not finished.  A record that does not
    parse, or a ``done`` one whose ``posterior.nc`` fails :func:`check_run_file`: (the record
    or None, ``"record.json: ..."`` or ``"posterior.nc: ..."``), and the task is redone.
    """
    path = folder / RECORD_FILE
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        return None, None
    except OSError as exc:
        return None, f"{RECORD_FILE}: cannot be read ({exc.strerror or exc})"
    if not text.strip():
        return None, f"{RECORD_FILE}: empty file ({len(text)} bytes)"
    try:
        rec = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        return None, f"{RECORD_FILE}: not valid JSON ({exc})"
    if not isinstance(rec, dict) or not isinstance(rec.get("status"), str):
        return None, f"{RECORD_FILE}: expected a JSON object with a status"
    if rec["status"] == "done":
        problem = check_run_file(folder / RUN_FILE)
        if problem is not None:
            return rec, f"{RUN_FILE}: {problem}"
    return rec, None


def sbc_tasks(n: int, L: int, mode: str, *, n_epochs: int = 60, n_rotations: float = 3.0,
              snr: float = 10.0, rank_draws: int = 99, sampler: Mapping[str, Any] | None = None,
              period: float = 1.0, prefix: str = "sim") -> list[Task]:
    """The ``n`` tasks of an SBC study of one data mode (each draws its own truth from its seed)."""
    if mode not in MODES:
        raise ValueError(f"expected a data mode among {MODES}; got {mode!r}")
    if n < 1:
        raise ValueError(f"expected n >= 1 simulations; got {n}")
    spec = {"kind": "prior", "mode": mode, "n_epochs": int(n_epochs),
            "n_rotations": float(n_rotations), "snr": float(snr)}
    samp = {**SBC_SAMPLER, **dict(sampler or {})}
    width = len(str(n - 1))
    return [Task(f"{prefix}{k:0{width}d}", {"L": int(L), "period": float(period)}, samp,
                 simulation=spec, rank_draws=int(rank_draws), coeff_draws=False)
            for k in range(n)]


# ------------------------------------------------------------------------------ data
def _read_data(task: Task) -> dict[str, Any]:
    from bayesmap.data.files import read_along_scan, read_astrometry, read_photometry
    from bayesmap.data.gaia import read_gaia_epoch_astrometry

    d, m = task.data, task.model
    out: dict[str, Any] = {}
    if d.get("astrometry"):
        out["astrometry"] = read_astrometry(d["astrometry"], angular_radius=m.get("angular_radius"))
    if d.get("photometry"):
        out["photometry"] = read_photometry(d["photometry"])
    if d.get("along_scan"):
        out["along_scan"] = read_along_scan(d["along_scan"])
    if d.get("gaia"):
        sid = m.get("source_id")
        out["along_scan"] = read_gaia_epoch_astrometry(
            d["gaia"], source_id=None if sid is None else int(sid))
    if "along_scan" in out:
        if m.get("angular_radius") is None:
            raise ValueError(f"task {task.id!r}: along-scan data need the angular radius (mas)")
        out["angular_radius"] = float(m["angular_radius"])
    return out


def _model(task: Task, channels: Mapping[str, Any]) -> SurfaceModel:
    m = task.model
    extra: dict[str, Any] = {}
    if m.get("mean_variance") is not None:
        extra["mean_variance"] = float(m["mean_variance"])
    if m.get("limb_darkening"):
        ld = m["limb_darkening"]
        extra["limb_darkening"] = ld if isinstance(ld, str) else tuple(float(u) for u in ld)
    for name in ("noise_scale", "excess_noise"):  # True, or the channel kinds by name
        if m.get(name):
            extra[name] = m[name] if isinstance(m[name], (bool, str)) else list(m[name])
    if m.get("planets"):  # Keplerian orbits on the along-scan data (bayesmap.model.orbits)
        from bayesmap.model.orbits import KeplerOrbit

        scan = channels.get("along_scan")
        if scan is None:
            raise ValueError(f"task {task.id!r}: expected along-scan or Gaia data for planets; "
                             "an orbit moves the photocentre on the sky")
        host = (float(m.get("stellar_mass", 1.0)), float(m.get("stellar_mass_sd", 0.1)))
        extra["components"] = [KeplerOrbit.for_times(scan.times, index=k + 1, stellar_mass=host,
                                                     thiele_innes_sd=float(m.get(
                                                         "thiele_innes_sd", 10.0)))
                               for k in range(int(m["planets"]))]
    return SurfaceModel(int(m["L"]), float(m.get("period", 1.0)), float(m.get("t0", 0.0)),
                        **channels, **extra)


def _tempering(task: Task) -> dict[str, Any]:
    t = task.sampler.get("tempering")
    return {} if t is None else {"tempering": float(t)}


def _space_options(task: Task) -> dict[str, Any]:
    s = task.sampler
    return {"priors": {k: prior_from_dict(v) for k, v in dict(s.get("priors") or {}).items()},
            "fixed": dict(s.get("fixed") or {})}


def _times(spec: Mapping[str, Any], period: float, rng: np.random.Generator) -> np.ndarray:
    n = int(spec.get("n_epochs", 60))
    return np.sort(rng.uniform(0.0, float(spec.get("n_rotations", 3.0)) * period, n))


def _mode_channels(mode: str, ast: AstrometricData, ph: PhotometricData) -> dict[str, Any]:
    if mode not in MODES:
        raise ValueError(f"expected a data mode among {MODES}; got {mode!r}")
    return {"astrometry": ast if mode != "photometry" else None,
            "photometry": ph if mode != "astrometry" else None}


def _simulate(task: Task, rng: np.random.Generator) -> tuple[dict[str, Any], dict[str, Any]]:
    """(channels, truth) of a simulation spec."""
    from bayesmap.campaign.sbc import fixed_sigma

    spec = dict(task.simulation or {})
    L, period, t0 = (int(task.model["L"]), float(task.model.get("period", 1.0)),
                     float(task.model.get("t0", 0.0)))
    mode = str(spec.get("mode", "joint"))
    t = _times(spec, period, rng)
    if spec["kind"] == "spots":
        sp = list(spec["spots"])
        c = spots(int(spec.get("L_sim", 30)), [float(d["radius"]) for d in sp],
                  np.radians([float(d["lat_deg"]) for d in sp]),
                  np.radians([float(d.get("lon_deg", 0.0)) for d in sp]),
                  contrast=[float(d.get("contrast", 0.7)) for d in sp],
                  smoothing=float(spec.get("smoothing", 0.0)))
        if spec.get("random_signs"):  # the spot's spectrum without its phases: a Gaussian-like star
            c[1:] *= rng.choice([-1.0, 1.0], c.size - 1)
        beta = float(spec["beta"])
        ast, ph, _ = observe(c, beta, t, period=period, t0=t0, snr=float(spec.get("snr", 100.0)),
                             rng=rng, photocentre=str(spec.get("photocentre", "linear")))
        return _mode_channels(mode, ast, ph), {"beta": beta, "coeffs": band_limit(c, L).tolist(),
                                               "spot_lat_deg": float(sp[0]["lat_deg"]),
                                               "spot_lon_deg": float(sp[0].get("lon_deg", 0.0))}
    if spec["kind"] == "spot":
        c = spot(L, float(spec["radius"]), np.radians(float(spec["lat_deg"])),
                 np.radians(float(spec.get("lon_deg", 0.0))),
                 contrast=float(spec.get("contrast", 0.7)))
        if spec.get("remove_mean"):
            c[0] = 0.0
        frac = float(spec.get("gmrf_fraction", 0.0))
        if frac > 0:  # plus a small random GMRF component, scaled to a fraction of the spot's norm
            g = gmrf(L, 1.0, float(spec.get("gmrf_gamma", 2.0)),
                     float(spec.get("gmrf_kappa", 1.0)), rng)
            g[0] = 0.0
            c = c + frac * np.linalg.norm(c[1:]) / np.linalg.norm(g) * g
        beta = float(spec["beta"])
        # the exact photocentre (X, Y)/F unless asked otherwise; a mean-free map has none (F <= 0)
        mode_pc = str(spec.get("photocentre", "linear" if spec.get("remove_mean") else "exact"))
        ast, ph, _ = observe(c, beta, t, period=period, t0=t0, snr=float(spec.get("snr", 50.0)),
                             rng=rng, photocentre=mode_pc)
        return _mode_channels(mode, ast, ph), {"beta": beta, "coeffs": c.tolist()}
    # "prior": parameters from the fit's prior, the map from the model's map prior, fixed noise
    probe = _model(task, _mode_channels(mode, *observe(spot(L, 0.3, 0.5, 0.0), 0.5, t,
                                                       period=period, t0=t0)[:2]))
    space = ParameterSpace.create(probe.parameters, **_space_options(task))
    named = space.unpack(space.draw(rng, 1))
    truth = {k: float(np.ravel(v)[0]) for k, v in named.items()}
    args = space.arguments({k: np.ravel(v) for k, v in named.items()})
    c = probe.prior.draw(L, {a: float(np.ravel(args[a])[0]) for a in probe.prior.arguments}, rng)
    # SBC simulates the model's own likelihood: the linear observable (a prior draw may have F <= 0)
    clean, cleanf, _ = observe(c, truth["beta"], t, period=period, t0=t0, noise=False,
                               photocentre="linear")
    sx, sy, sf = fixed_sigma(L, t.size, n_rotations=float(spec.get("n_rotations", 3.0)),
                             period=period, snr=float(spec.get("snr", 10.0)))
    e = rng.standard_normal((3, t.size))
    ast = AstrometricData(t, clean.x + sx * e[0], clean.y + sy * e[1], sx, sigma_y=sy)
    ph = PhotometricData(t, cleanf.flux + sf * e[2], sf)
    truth["coeffs"] = c.tolist()
    return _mode_channels(mode, ast, ph), truth


# ------------------------------------------------------------------------------ the worker
def _stats(result: Any, idata: Any) -> dict[str, dict[str, float]]:
    from bayesmap.output.summaries import summary

    table = summary(result, idata)
    return {n: {"median": float(table.loc[n, "median"]), "q5": float(table.loc[n, "q5"]),
                "q95": float(table.loc[n, "q95"]), "tau": float(table.loc[n, "tau_emcee"]),
                "ess": float(table.loc[n, "ess_emcee"]),
                "contraction": float(table.loc[n, "contraction"])} for n in result.space.free}


def _planets(result: Any) -> dict[str, dict[str, float]]:
    """Each planet's period, eccentricity, a₀, inclination and mass (median and 90%), as
    ``planet<k>_<quantity>`` (:mod:`bayesmap.output.planets`); empty without orbits."""
    from bayesmap.output.planets import orbits_of, planet_posterior, planet_table

    if not orbits_of(result):
        return {}
    keep = ("orbital_period", "eccentricity", "a0_mas", "inclination_deg", "mass_mjup")
    return {f"planet{r['planet']}_{r['quantity']}": {k: r[k] for k in ("median", "q5", "q95")}
            for r in planet_table(planet_posterior(result, max_draws=200))
            if r["quantity"] in keep}


def _misfit(result: Any) -> dict[str, float]:
    """χ²/dof of each channel's residuals from the posterior-mean model, with the formal σ
    (:mod:`bayesmap.output.diagnostics`)."""
    from bayesmap.output.diagnostics import channel_misfit
    from bayesmap.output.summaries import posterior_medians

    return {m.channel: m.ratio for m in channel_misfit(result, posterior_medians(result))}


def _nuisances(result: Any) -> dict[str, dict[str, float]]:
    """The marginalised linear nuisances (Gaia: ra_offset, dec_offset, parallax, pmra, pmdec):
    name -> mean, sd, q5, q95 of their mixture posterior; empty for a model without any."""
    from bayesmap.output.summaries import nuisance_summary

    table = nuisance_summary(result)
    return {n: dict(zip(("mean", "sd", "q5", "q95"), map(float, v)))
            for n, v in (table or {}).items()}


def _fit(task: Task, folder: Path, child: np.random.SeedSequence) -> dict[str, Any]:
    from bayesmap.campaign.sbc import ranks_of_truth
    from bayesmap.inference.results import annotate, save, to_inference_data
    from bayesmap.inference.sampling import ShortChainWarning, sample

    sim_ss, fit_ss, rank_ss = child.spawn(3)
    fit_seed = int(fit_ss.generate_state(1)[0])
    truth: dict[str, Any] = {}
    if task.simulation is not None:
        channels, truth = _simulate(task, np.random.default_rng(sim_ss))
    else:
        channels = _read_data(task)
    model = _model(task, {k: v for k, v in channels.items() if v is not None})
    s = task.sampler
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ShortChainWarning)
        res = sample(model, nwalkers=int(s.get("nwalkers", 32)), nsteps=int(s.get("nsteps", 2000)),
                     seed=fit_seed, progress=False,
                     burn=None if s.get("burn") is None else int(s["burn"]),
                     **_space_options(task), **_tempering(task))
    short = any(issubclass(w.category, ShortChainWarning) for w in caught)
    idata = to_inference_data(res, coeff_draws=task.coeff_draws)
    if truth:
        annotate(idata, truth=truth)
    save(idata, folder / RUN_FILE)
    rec: dict[str, Any] = {"free": list(res.space.free), "stats": _stats(res, idata),
                           "fit_seed": fit_seed, "nwalkers": res.nwalkers, "nsteps": res.nsteps,
                           "burn": res.burn, "acceptance": float(np.mean(res.acceptance)),
                           "short_chain": short}
    rec["misfit"] = _misfit(res)
    nuis = _nuisances(res)
    if nuis:
        rec["nuisances"] = nuis
    planets = _planets(res)
    if planets:
        rec["planets"] = planets
    if truth:
        rec["truth"] = {k: v for k, v in truth.items() if k != "coeffs"}
    if task.simulation is not None and task.simulation.get("kind") == "spots":
        from bayesmap.campaign.calibration import map_checks

        rec["mode"] = str(task.simulation.get("mode", "joint"))
        rec["checks"] = map_checks(res, truth, seed=int(rank_ss.generate_state(1)[0]))
    if task.rank_draws:
        rec["ranks"] = ranks_of_truth(res, rec["truth"], int(task.rank_draws),
                                      np.random.default_rng(rank_ss))
        rec["rank_draws"] = int(task.rank_draws)
    return rec


def execute(task_dict: Mapping[str, Any], index: int, seed: int, out_dir: str) -> dict[str, Any]:
    """Fit one task (a :meth:`Task.to_dict`) and write its run file and record; returns the record.

    Runs in a worker process: BLAS is held to one thread for the whole task (unless the
    user set a thread count), and nothing it raises escapes — a failure is a record.
    """
    t_start = time.time()
    clock = time.perf_counter()
    tid = str(task_dict.get("id"))
    folder = Path(out_dir) / "tasks" / tid
    rec: dict[str, Any] = {"id": tid, "index": int(index), "seed": int(seed), "started": t_start,
                           "host": platform.node(), "pid": os.getpid()}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for stale in folder.glob(".*.part"):  # left by a task killed mid-write
            stale.unlink()
        task = Task.from_dict(task_dict)
        with small_matrix_blas():
            rec.update(_fit(task, folder, task_seed(seed, index)))
        rec.update(status="done", error="")
    except Exception as exc:  # noqa: BLE001 - any failure of one task is recorded, not raised
        rec.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc(limit=8))
    rec["wall_s"] = time.perf_counter() - clock
    rec["finished"] = time.time()
    try:
        write_json(folder / RECORD_FILE, rec)
    except OSError as exc:
        rec.update(status="failed", error=f"cannot write the record: {exc}")
    return rec
