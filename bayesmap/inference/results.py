r"""A run's results: :class:`SampleResult`, and the run file (``posterior.nc``) both ways.

This module owns the InferenceData schema.  :func:`to_inference_data` writes it and
:func:`from_inference_data` reads it back; :func:`save` and :func:`load` move it to and
from netCDF.  Nothing else in bayesmap builds or parses the schema.

Schema (version 1)
------------------
* ``posterior`` (chain = walker, draw = kept step): every model parameter by name
  (fixed ones repeated), their derived quantities (``inc_deg``, ``lam``), and with
  coefficient draws ``coeffs`` (coordinate ``coeff`` with ``l``, ``m``) and the spot
  position ``spot_lat_deg``, ``spot_lon_deg`` of each coefficient draw: the spot of its
  conditional mean map (the darkest visible point) moved by the draw's own conditional error
  (:func:`bayesmap.sphere.spots.spot_position`).
* ``sample_stats``: ``lp`` and ``acceptance_rate``.
* ``observed_data`` / ``constant_data``: each channel's values, times, σ and projection.
* attribute ``bayesmap_run`` of the posterior group (JSON): the schema version, the
  model class and :meth:`~bayesmap.SurfaceModel.config`, the parameter space (free,
  fixed, priors) and the run (``nsteps``, ``burn``, ``thin``, ``nwalkers``, ``seed``,
  ``tau``, ``moves``).  ``bayesmap_truth``, ``bayesmap_command``, ``bayesmap_created``
  and ``bayesmap_versions`` (JSON or text) are added by :func:`annotate`.

Thinning
--------
A :class:`SampleResult` holds the steps ``start, start + thin, ...`` of a run of
``nsteps`` steps, of which the first ``burn`` are discarded in summaries.  A fresh run
holds every step (``start = 0``, ``thin = 1``).  The run file keeps the steps after
burn-in at the default thinning :meth:`SampleResult.default_thin` (about τ/2, and at
most ~1000 draws), so a reloaded result has ``start = burn`` and ``thin`` > 1 — and
selects exactly the same draws, so its summaries are identical.  τ is in steps of the
original run, and the emcee ESS is ``(nsteps − burn) × nwalkers / τ`` in both.
"""

from __future__ import annotations

import importlib
import json
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesmap.data.channels import Channel
from bayesmap.inference.legacy import canonical_model_class, channel_kind
from bayesmap.model.parameters import ParameterSpace
from bayesmap.model.surface import SurfaceModel
from bayesmap.sphere.harmonics import degrees_orders
from bayesmap.sphere.spots import darkest_point, spot_position
from bayesmap.util import seeds as _random
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.files import atomic_path
from bayesmap.util.types import FloatArray, PathLike

SCHEMA_VERSION = 1
RUN_ATTR = "bayesmap_run"
MAX_STORED_DRAWS = 1000

__all__ = ["RunFileError", "SampleResult", "annotate", "from_inference_data", "load", "save",
           "to_inference_data"]


class RunFileError(ValueError):
    """A run file (``posterior.nc``) that cannot be read whole; the message names the file."""


@dataclass(frozen=True)
class SampleResult:
    """The outcome of :func:`bayesmap.sample`: plain frozen data.

    Attributes
    ----------
    model : SurfaceModel
    space : ParameterSpace
        Names, priors, free and fixed parameters.
    chain : ndarray (draws, walkers, n_free)
        Free parameters in ``space.free`` order, at steps ``start + thin * k``.
    log_prob : ndarray (draws, walkers)
    acceptance : ndarray (walkers,)
        Acceptance fraction of each walker over the whole run.
    tau : dict
        emcee's integrated autocorrelation time of each free parameter, in steps,
        measured after ``burn``.
    seed : int
    nsteps : int
        Steps the run made.
    burn : int
        Steps discarded in summaries.
    start, thin : int
        Step of ``chain[0]`` and steps between held draws (0 and 1 for a fresh run).
    moves : str
        The emcee moves used.
    stored : bool
        Read from a run file: its draws are the run file's, so :meth:`default_thin` is ``thin``.
    tempering : float
        T of :func:`bayesmap.sample`: the parameters' posterior used the evidence to the power 1/T.
    """

    model: SurfaceModel
    space: ParameterSpace
    chain: FloatArray
    log_prob: FloatArray
    acceptance: FloatArray
    tau: Mapping[str, float]
    seed: int
    nsteps: int
    burn: int
    start: int = 0
    thin: int = 1
    moves: str = ""
    stored: bool = False
    tempering: float = 1.0

    @property
    def nwalkers(self) -> int:
        """Number of emcee walkers."""
        return int(self.chain.shape[1])

    @property
    def free(self) -> tuple[str, ...]:
        """The sampled parameters' names, in the order of the chain's columns."""
        return self.space.free

    @property
    def fixed(self) -> Mapping[str, float]:
        """The fixed parameters and their values."""
        return self.space.fixed

    @property
    def kept_steps(self) -> int:
        """Steps after burn-in in the original run."""
        return self.nsteps - self.burn

    def __repr__(self) -> str:  # the chain itself would fill a notebook
        taus = ", ".join(f"{k} {v:.3g}" for k, v in self.tau.items())
        return (f"SampleResult({self.model!r}, free={list(self.free)}, "
                f"{self.nwalkers} walkers x {self.nsteps} steps, "
                f"burn {self.burn}, seed {self.seed}, tau: {taus})")

    def default_thin(self) -> int:
        """The run file's thinning: about τ/2, and enough for ≤ ~1000 draws in all.

        For a result read from a run file, the thinning it was stored with.
        """
        if self.stored:
            return self.thin
        finite = [t for t in self.tau.values() if np.isfinite(t)]
        t = max(1, int(np.ceil(max(finite) / 2))) if finite else 1
        t = max(t, int(np.ceil(self.kept_steps * self.nwalkers / MAX_STORED_DRAWS)))
        return self.thin * int(np.ceil(t / self.thin))

    def _rows(self, thin: int | None) -> np.ndarray:
        th = self.default_thin() if thin is None else int(thin)
        if th < 1 or th % self.thin:
            raise ValueError(f"expected thin to be a multiple of the stored thinning {self.thin}; "
                             f"got {th}")
        steps = self.start + self.thin * np.arange(self.chain.shape[0])
        return np.flatnonzero((steps >= self.burn) & ((steps - self.burn) % th == 0))

    def draws(self, *, thin: int | None = None, flat: bool = False,
              derived: bool = True) -> dict[str, FloatArray]:
        """Kept samples by name, shape (draws, walkers) or flat; fixed parameters repeated.

        ``thin=None`` is :meth:`default_thin`, the thinning of the run file (``thin=1``
        keeps every step after burn-in of a fresh run); with
        ``derived`` the derived quantities (``inc_deg``, ``lam``) are included.
        """
        c = self.chain[self._rows(thin)]
        named = self.space.unpack(c.reshape(-1, c.shape[-1]))
        out = self.space.derived(named) if derived else named
        shaped = {k: np.asarray(v).reshape(c.shape[:2]) for k, v in out.items()}
        return {k: v.reshape(-1) for k, v in shaped.items()} if flat else shaped

    def log_probs(self, *, thin: int | None = None) -> FloatArray:
        """Log posterior of the kept samples, (draws, walkers)."""
        return self.log_prob[self._rows(thin)]

    def free_samples(self, *, thin: int | None = None) -> FloatArray:
        """Flat (n, n_free) array of the kept free parameters (for corner plots); ``thin`` as in
        :meth:`draws`."""
        c = self.chain[self._rows(thin)]
        return c.reshape(-1, c.shape[-1])

    def to_inference_data(self, **kwargs: Any) -> Any:
        """arviz ``InferenceData``; see :func:`to_inference_data`."""
        return to_inference_data(self, **kwargs)


# ------------------------------------------------------------------------------ to InferenceData
def _channel_key(model: SurfaceModel, i: int) -> str:
    ch = model.channels[i]
    return f"{ch.name}_{i}" if sum(c.name == ch.name for c in model.channels) > 1 else ch.name


def _observed(model: SurfaceModel) -> tuple[dict[str, FloatArray], dict[str, FloatArray],
                                            dict[str, list[str]]]:
    obs: dict[str, FloatArray] = {}
    const: dict[str, FloatArray] = {}
    dims: dict[str, list[str]] = {}
    for i, ch in enumerate(model.channels):
        key = _channel_key(model, i)
        d = f"{key}_epoch"
        obs[key] = np.asarray(ch.values)
        const[f"{key}_time"] = np.asarray(ch.times)
        const[f"{key}_sigma"] = np.asarray(ch.sigma)
        const[f"{key}_projection"] = np.asarray(ch.projection)
        dims[key] = [d]
        for suffix in ("time", "sigma"):
            dims[f"{key}_{suffix}"] = [d]
        dims[f"{key}_projection"] = [d, "observable"]
    if model.nuisances.size:
        const["nuisance_columns"] = np.asarray(model.nuisances.columns)
        dims["nuisance_columns"] = ["nuisance_row", "nuisance"]
    return obs, const, dims


def run_record(result: SampleResult, thin: int) -> dict[str, Any]:
    """The ``bayesmap_run`` attribute: everything needed to rebuild the result."""
    cls = type(result.model)
    return {
        "schema": SCHEMA_VERSION,
        "model_class": f"{cls.__module__}:{cls.__qualname__}",
        "model": result.model.config(),
        "parameters": result.space.to_dict(),
        "channels": [_channel_key(result.model, i) for i in range(len(result.model.channels))],
        "channel_frames": [c.frame for c in result.model.channels],
        "channel_kinds": [c.kind for c in result.model.channels],
        "run": {"nsteps": result.nsteps, "burn": result.burn, "thin": thin,
                "nwalkers": result.nwalkers, "seed": result.seed, "tau": dict(result.tau),
                "moves": result.moves, "acceptance": [float(a) for a in result.acceptance],
                "tempering": float(result.tempering)},
    }


def conditional_moments(model: SurfaceModel, arguments: Mapping[str, FloatArray],
                        rng: np.random.Generator, *, second_moment: bool = False
                        ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Conditional posterior mean and one exact draw of the coefficients at each of K parameter
    sets.

    ``arguments`` maps the model's arguments to (K,) arrays.  Returns means (K, n), draws
    (K, n) and, with ``second_moment``, Σ_k (Cov_k + μ_k μ_kᵀ) for the mixture covariance.
    """
    K = int(np.size(next(iter(arguments.values()))))
    n = model.n_coeffs
    means = np.empty((K, n))
    draws = np.empty_like(means)
    second = np.zeros((n, n)) if second_moment else None
    with small_matrix_blas():
        for i in range(K):
            post = model.posterior(**{k: float(np.asarray(v).reshape(-1)[i])
                                      for k, v in arguments.items()})
            means[i] = post.mean
            draws[i] = post.draw(rng, 1)[0]
            if second is not None:
                second += post.cov + np.outer(post.mean, post.mean)
    return means, draws, second


def spot_and_draws(result: SampleResult, named: Mapping[str, FloatArray],
                   rng: np.random.Generator, *, second_moment: bool = False
                   ) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray],
                              tuple[FloatArray, FloatArray], FloatArray | None]:
    """Conditional means, one exact draw each, the spots and the second moment.

    The spots are (lat, lon) in radians: each draw's (:func:`bayesmap.sphere.spots.spot_position`),
    then each conditional mean's darkest visible point, which that step starts from.
    """
    means, draws, second = conditional_moments(result.model, result.space.arguments(named), rng,
                                               second_moment=second_moment)
    centres = darkest_point(means, named["beta"])
    return means, draws, spot_position(means, draws, named["beta"], start=centres), centres, second


def to_inference_data(result: SampleResult, *, thin: int | None = None, coeff_draws: bool = True,
                      seed: int | None = None,
                      precomputed: tuple[FloatArray, FloatArray, FloatArray] | None = None) -> Any:
    """arviz ``InferenceData`` of a run, in the schema of this module.

    ``thin=None`` is :meth:`SampleResult.default_thin`; pass ``thin=1`` to keep every
    step after burn-in (each also gets an exact coefficient draw with ``coeff_draws``).
    Coefficient draws use the ``coeffs`` stream of ``seed`` (default: the run's seed),
    independent of the streams of the starting points and of emcee.  ``precomputed``
    passes (draws, spot_lat, spot_lon) already made for these samples in walker-major
    order, e.g. by :func:`bayesmap.map_posterior` with the same ``thin`` and seed, which
    makes exactly these (the report does so instead of computing them twice).
    """
    import arviz as az

    model, space = result.model, result.space
    th = result.default_thin() if thin is None else int(thin)
    d = result.draws(thin=th)
    post: dict[str, FloatArray] = {k: np.swapaxes(v, 0, 1) for k, v in d.items()}  # (chain, draw)
    dims: dict[str, list[str]] = {}
    coords: dict[str, Any] = {"observable": ["x", "y", "flux"]}
    if coeff_draws:
        rng = np.random.default_rng(_random.stream(result.seed if seed is None else seed, "coeffs"))
        nchain, ndraw = post[space.names[0]].shape
        named = {n: post[n].reshape(-1) for n in space.names}
        if precomputed is None:
            _, draws, (slat, slon), _, _ = spot_and_draws(result, named, rng)
        else:
            draws, slat, slon = (np.asarray(a, dtype=float) for a in precomputed)
            if (draws.shape != (nchain * ndraw, model.n_coeffs)
                    or {slat.shape, slon.shape} != {(nchain * ndraw,)}):
                raise ValueError("expected precomputed draws of shape "
                                 f"({nchain * ndraw}, {model.n_coeffs}); got {draws.shape}")
        post["coeffs"] = draws.reshape(nchain, ndraw, model.n_coeffs)
        post["spot_lat_deg"] = np.degrees(slat).reshape(nchain, ndraw)
        post["spot_lon_deg"] = np.degrees(slon).reshape(nchain, ndraw)
        dims["coeffs"] = ["coeff"]
        coords["coeff"] = np.arange(model.n_coeffs)
    lp = np.swapaxes(result.log_probs(thin=th), 0, 1)
    acc = np.broadcast_to(result.acceptance[:, None], lp.shape).copy()
    obs, const, odims = _observed(model)
    dims.update(odims)
    attrs = {RUN_ATTR: json.dumps(run_record(result, th)), "inference_library": "bayesmap+emcee"}
    with warnings.catch_warnings():
        # walkers are the chains: short thinned runs have more chains than draws, which is fine
        warnings.filterwarnings("ignore", message="More chains .* than draws", category=UserWarning)
        idata = az.from_dict(posterior=post, sample_stats={"lp": lp, "acceptance_rate": acc},
                             observed_data=obs, constant_data=const, coords=coords, dims=dims)
    if coeff_draws:
        l, m = degrees_orders(model.L)
        idata.posterior = idata.posterior.assign_coords(l=("coeff", l), m=("coeff", m))
    idata.posterior.attrs.update(attrs)
    return idata


def annotate(idata: Any, *, truth: Mapping[str, Any] | None = None, command: str | None = None,
             versions: Mapping[str, str] | None = None, created: str | None = None,
             bayes_factor: Mapping[str, Any] | None = None) -> Any:
    """Add provenance to the run file's attributes (JSON for structured values); returns
    ``idata``.  ``bayes_factor`` is :meth:`bayesmap.inference.nested.BayesFactor.to_dict` of
    the run's planets, computed on the same model and priors."""
    attrs = idata.posterior.attrs
    if truth:
        attrs["bayesmap_truth"] = json.dumps(dict(truth))
    if bayes_factor:
        attrs["bayesmap_bayes_factor"] = json.dumps(dict(bayes_factor))
    if command is not None:
        attrs["bayesmap_command"] = str(command)
    if versions is not None:
        attrs["bayesmap_versions"] = json.dumps(dict(versions))
    if created is not None:
        attrs.setdefault("bayesmap_created", created)
    return idata


def provenance(idata: Any) -> dict[str, Any]:
    """The annotations of :func:`annotate`: ``truth`` and ``versions`` parsed, the rest as text."""
    a = idata.posterior.attrs
    out: dict[str, Any] = {"command": a.get("bayesmap_command"),
                           "created": a.get("bayesmap_created")}
    for key in ("truth", "versions", "bayes_factor"):
        try:
            out[key] = dict(json.loads(a[f"bayesmap_{key}"]))
        except (KeyError, TypeError, ValueError):
            out[key] = {}
    return out


# ------------------------------------------------------------------------------ from InferenceData
def _model_class(path: str) -> type[SurfaceModel]:
    module, _, qual = canonical_model_class(path).partition(":")
    try:
        obj: Any = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise ValueError(f"expected the model class {path!r} to be importable") from None
    if not (isinstance(obj, type) and issubclass(obj, SurfaceModel)):
        raise TypeError(f"expected {path!r} to be a SurfaceModel class; got {obj!r}")
    return obj


def _channels(idata: Any, keys: list[str], frames: list[str] | None = None,
              kinds: list[str] | None = None) -> list[Channel]:
    for group in ("observed_data", "constant_data"):
        if not hasattr(idata, group):
            raise ValueError(f"expected an {group} group; the file has {list(idata.groups())}")
    chans: list[Channel] = []
    for key in keys:
        try:
            values = idata.observed_data[key].values
            t, s, p = (idata.constant_data[f"{key}_{v}"].values
                       for v in ("time", "sigma", "projection"))
        except KeyError as exc:
            raise ValueError(f"expected the values, time, sigma and projection of channel {key!r}; "
                             f"missing {exc}") from None
        name = key.rsplit("_", 1)[0] if key[-1].isdigit() else key
        frame = frames[len(chans)] if frames else "spin"
        # files before kinds: inferred
        kind = kinds[len(chans)] if kinds else channel_kind(name, frame)
        chans.append(Channel.create(name, t, values, s, p, frame=frame, kind=kind))
    if not chans:
        raise ValueError("expected at least one observed channel; got none")
    return chans


def from_inference_data(idata: Any) -> SampleResult:
    """Rebuild the :class:`SampleResult` (model and kept chain) of a run from its InferenceData.

    Raises ``ValueError`` if it was not written by bayesmap, or is incomplete: a missing
    group, attribute or variable, a wrong shape, or non-finite parameters.
    """
    if not hasattr(idata, "posterior"):
        raise ValueError("expected a posterior group written by bayesmap.to_inference_data; "
                         "got none")
    post = idata.posterior
    if RUN_ATTR not in post.attrs:
        raise ValueError(f"expected the attribute {RUN_ATTR!r} written by "
                         f"bayesmap.to_inference_data; got attributes {sorted(post.attrs)}")
    try:
        rec = json.loads(post.attrs[RUN_ATTR])
        run = rec["run"]
        if int(rec["schema"]) != SCHEMA_VERSION:
            raise ValueError(f"expected run-file schema {SCHEMA_VERSION}; got {rec['schema']}")
        cls = _model_class(str(rec["model_class"]))
        cols = (idata.constant_data["nuisance_columns"].values
                if "nuisance_columns" in idata.constant_data else None)
        chans = _channels(idata, list(rec["channels"]), rec.get("channel_frames"),
                          rec.get("channel_kinds"))
        model = cls.from_config(rec["model"], chans, cols)
        space = ParameterSpace.from_dict(model.parameters, rec["parameters"])
        nsteps, burn, thin, nwalkers = (int(run[k]) for k in ("nsteps", "burn", "thin", "nwalkers"))
        tau = {str(k): float(v) for k, v in dict(run["tau"]).items()}
        acceptance = np.asarray(run["acceptance"], dtype=float)
    except (KeyError, TypeError, json.JSONDecodeError) as exc:
        # TypeError: also a foreign model class
        raise ValueError(f"expected a complete {RUN_ATTR!r} record; "
                         f"it is malformed ({exc!r})") from None
    missing = [n for n in space.free if n not in post]
    if missing:
        raise ValueError(f"expected posterior variables {list(space.free)}; missing {missing}")
    chain = np.stack([np.asarray(post[n].values, dtype=float) for n in space.free], axis=-1)
    ndraw = -(-(nsteps - burn) // thin)
    if chain.shape[:2] != (nwalkers, ndraw):
        raise ValueError("expected posterior draws of shape (walkers, draws) = "
                         f"({nwalkers}, {ndraw}); got {chain.shape[:2]}: the file is incomplete")
    if not np.all(np.isfinite(chain)):
        raise ValueError("expected finite posterior samples; the file holds NaN or inf")
    if not hasattr(idata, "sample_stats") or "lp" not in idata.sample_stats:
        raise ValueError("expected sample_stats with 'lp'; the file has none")
    lp = np.asarray(idata.sample_stats["lp"].values, dtype=float)
    if lp.shape != (nwalkers, ndraw) or acceptance.shape != (nwalkers,):
        raise ValueError(f"expected lp of shape ({nwalkers}, {ndraw}) and one acceptance per "
                         f"walker; got {lp.shape} and {acceptance.shape}")
    for name in ("coeffs", "spot_lat_deg", "spot_lon_deg"):
        if name in post and not np.all(np.isfinite(post[name].values)):
            raise ValueError(f"expected finite {name!r}; the file holds NaN or inf")
    if "coeffs" in post and post["coeffs"].shape != (nwalkers, ndraw, model.n_coeffs):
        raise ValueError(f"expected coeffs of shape ({nwalkers}, {ndraw}, {model.n_coeffs}); got "
                         f"{post['coeffs'].shape}")
    return SampleResult(model, space, np.swapaxes(chain, 0, 1), np.swapaxes(lp, 0, 1),
                        acceptance, tau, int(run["seed"]), nsteps, burn, start=burn, thin=thin,
                        moves=str(run.get("moves", "")), stored=True,
                        tempering=float(run.get("tempering", 1.0)))


# ------------------------------------------------------------------------------ files
def save(result_or_idata: SampleResult | Any, path: PathLike) -> Any:
    """Write a run to netCDF atomically (:func:`bayesmap.util.files.atomic_path`).

    An interrupted save leaves any previous file at ``path`` intact.  Returns the
    InferenceData written.
    """
    idata = (to_inference_data(result_or_idata) if isinstance(result_or_idata, SampleResult)
             else result_or_idata)
    from_inference_data(idata)  # refuse to write something that cannot be read back
    with atomic_path(path) as tmp:
        idata.to_netcdf(os.fspath(tmp))
    return idata


def load(path: PathLike) -> tuple[SampleResult, Any]:
    """Read a run file whole: ``(SampleResult, InferenceData)``.

    Raises
    ------
    FileNotFoundError
        No such file.
    RunFileError
        A file that is not netCDF, is truncated or corrupted, or is incomplete; the
        message names the file.  Every group is read into memory here, so a damaged
        file fails now rather than half-way through a report.
    """
    import arviz as az

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FileNotFoundError(p)
    try:
        idata = az.from_netcdf(p)
        for group in idata.groups():
            idata[group].load()
    except Exception as exc:  # noqa: BLE001 - h5py, netCDF and xarray raise many kinds:
        # name the file
        raise RunFileError(f"{p}: cannot be read as a bayesmap run file "
                           f"({type(exc).__name__}: {exc})") from None
    try:
        result = from_inference_data(idata)
    except ValueError as exc:
        raise RunFileError(f"{p}: {exc}") from None
    return result, idata
