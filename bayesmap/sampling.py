r"""emcee over the inclination and the prior hyperparameters (paper Sec. 3.2, made Bayesian).

Parameters and default priors (all independent):

* ``beta`` — latitude of the sub-observer point, isotropic orientation:
  :math:`p(\beta)\propto\cos\beta` on [0, π/2] (i.e. :math:`p(i)\propto\sin i`).
* ``lam`` — sampled as :math:`\log_{10}\lambda`, uniform on [-4, 12].
* ``gamma`` — uniform on [0.5, 20].  **Fixed at 1 by default**: the prior depends on
  (λ, γ) only through :math:`\gamma^\kappa/\lambda`, so γ is not identifiable (see
  :mod:`bayesmap.prior`).  Pass ``fixed={"gamma": None}`` to sample it anyway.
* ``kappa`` — uniform on [1, 8] (κ > 1 as in the paper).

Any parameter can be fixed with ``fixed={"name": value}`` (merged into the default
``{"gamma": 1.0}``; ``None`` frees a parameter); bounds are changed with
``bounds={"log10_lam": (lo, hi), ...}``.

The default proposal mixes emcee's differential-evolution moves (see :func:`sample`).
The log-probability is vectorised (``emcee`` ``vectorize=True``): one evidence call
evaluates every walker.  Walkers start at the highest-probability points of a seeded
prior draw, which keeps separate β modes alive.  Runs are reproducible from ``seed``
(emcee's own RandomState is seeded; no global state is touched) and resumable: with
``backend="run.h5"`` every step is written to emcee's HDF5 backend together with the
random state, and calling :func:`sample` again with the same file continues to
``nsteps`` exactly as an uninterrupted run would.
"""

from __future__ import annotations

import hashlib
import logging
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import emcee
import numpy as np

from bayesmap import _validate
from bayesmap._blas import small_matrix_blas
from bayesmap._types import FloatArray
from bayesmap.linear import SurfaceModel

log = logging.getLogger(__name__)

PARAMS = ("beta", "log10_lam", "gamma", "kappa")
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "beta": (0.0, np.pi / 2),
    "log10_lam": (-4.0, 12.0),
    "gamma": (0.5, 20.0),
    "kappa": (1.0, 8.0),
}
DEFAULT_FIXED: dict[str, float] = {"gamma": 1.0}

__all__ = ["DEFAULT_BOUNDS", "DEFAULT_FIXED", "PARAMS", "SampleResult", "ShortChainWarning", "sample"]


class ShortChainWarning(UserWarning):
    """The chain is shorter than 50 integrated autocorrelation times."""


def _canonical_fixed(fixed: Mapping[str, float | None] | None) -> dict[str, float]:
    """Merge ``fixed`` into the defaults; a value of ``None`` frees a parameter."""
    src: dict[str, float | None] = {**DEFAULT_FIXED, **(fixed or {})}
    out: dict[str, float] = {}
    for name, value in src.items():
        if name not in ("beta", "lam", "gamma", "kappa", "log10_lam"):
            raise ValueError(f"expected fixed parameters among ('beta', 'lam', 'gamma', 'kappa'); got {name!r}")
        if value is None:
            continue
        if name == "lam":
            out["log10_lam"] = float(np.log10(_validate.positive_scalar(value, "fixed lam")))
        elif name == "gamma":
            out[name] = _validate.positive_scalar(value, "fixed gamma")
        else:
            out[name] = _validate.finite_scalar(value, f"fixed {name}")
    if "beta" in out and abs(out["beta"]) > np.pi / 2:
        raise ValueError(f"expected fixed beta in [-pi/2, pi/2] (radians); got {out['beta']}")
    return out


def _bounds(bounds: Mapping[str, tuple[float, float]] | None) -> dict[str, tuple[float, float]]:
    out = dict(DEFAULT_BOUNDS)
    for name, bd in (bounds or {}).items():
        if name not in PARAMS:
            raise ValueError(f"expected bounds for parameters among {PARAMS}; got {name!r}")
        if len(bd) != 2:
            raise ValueError(f"expected bounds of {name} as (lower, upper); got {bd!r}")
        lo, hi = (_validate.finite_scalar(v, f"bound of {name}") for v in bd)
        if not lo < hi:
            raise ValueError(f"expected lower < upper bound for {name}; got ({lo}, {hi})")
        out[name] = (lo, hi)
    if out["beta"][0] < -np.pi / 2 or out["beta"][1] > np.pi / 2:
        raise ValueError(f"expected beta bounds inside [-pi/2, pi/2]; got {out['beta']}")
    if out["gamma"][0] <= 0:
        raise ValueError(f"expected gamma bounds > 0; got {out['gamma']}")
    return out


@dataclass(frozen=True)
class _Target:
    """The vectorised log posterior over the free parameters."""

    model: SurfaceModel
    free: tuple[str, ...]
    fixed: dict[str, float]
    bounds: dict[str, tuple[float, float]]

    def full(self, theta: FloatArray) -> FloatArray:
        """(K, n_free) -> (K, 4) in PARAMS order."""
        theta = np.atleast_2d(theta)
        out = np.empty((theta.shape[0], len(PARAMS)))
        for j, name in enumerate(PARAMS):
            out[:, j] = theta[:, self.free.index(name)] if name in self.free else self.fixed[name]
        return out

    def log_prior(self, full: FloatArray) -> FloatArray:
        lp = np.zeros(full.shape[0])
        for j, name in enumerate(PARAMS):
            lo, hi = self.bounds[name]
            if name in self.free:
                lp[(full[:, j] < lo) | (full[:, j] > hi)] = -np.inf
        if "beta" in self.free:
            with np.errstate(divide="ignore"):
                lp = lp + np.log(np.clip(np.cos(full[:, 0]), 0.0, None))
        return lp

    def __call__(self, theta: FloatArray) -> FloatArray:
        full = self.full(theta)
        lp = self.log_prior(full)
        ok = np.isfinite(lp)
        out = np.full(lp.shape, -np.inf)
        if ok.any():
            f = full[ok]
            ev = self.model.log_evidence(f[:, 0], 10.0 ** f[:, 1], f[:, 2], f[:, 3])
            out[ok] = lp[ok] + np.asarray(ev)
        return out

    def prior_draws(self, rng: np.random.Generator, n: int) -> FloatArray:
        cols = []
        for name in self.free:
            lo, hi = self.bounds[name]
            if name == "beta":  # inverse CDF of cos(beta) on [lo, hi]
                u = rng.uniform(np.sin(lo), np.sin(hi), n)
                cols.append(np.arcsin(u))
            else:
                cols.append(rng.uniform(lo, hi, n))
        return np.stack(cols, axis=1)


@dataclass
class SampleResult:
    """The outcome of :func:`sample`.

    Attributes
    ----------
    model : SurfaceModel
    chain : ndarray (nsteps, nwalkers, 4)
        Every parameter in ``PARAMS`` order (``beta, log10_lam, gamma, kappa``), fixed ones
        repeated.
    log_prob : ndarray (nsteps, nwalkers)
    acceptance : ndarray (nwalkers,)
    free, fixed, bounds : the parameterisation used.
    tau : dict
        Integrated autocorrelation time (steps) of each free parameter after ``burn``.
    burn : int
        Steps discarded by default in summaries.
    seed : int
    """

    model: SurfaceModel
    chain: FloatArray
    log_prob: FloatArray
    acceptance: FloatArray
    free: tuple[str, ...]
    fixed: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    tau: dict[str, float]
    burn: int
    seed: int

    @property
    def nsteps(self) -> int:
        return int(self.chain.shape[0])

    @property
    def nwalkers(self) -> int:
        return int(self.chain.shape[1])

    def params(self, *, discard: int | None = None, thin: int = 1, flat: bool = False) -> dict[str, FloatArray]:
        """Samples as ``{"beta", "lam", "log10_lam", "gamma", "kappa", "inc_deg"}``.

        Shapes are (draws, walkers), or flattened with ``flat=True``.
        """
        d = self.burn if discard is None else int(discard)
        c = self.chain[d::thin]
        out = {name: c[..., j] for j, name in enumerate(PARAMS)}
        out["lam"] = 10.0 ** out["log10_lam"]
        out["inc_deg"] = 90.0 - np.degrees(out["beta"])
        if flat:
            out = {k: v.reshape(-1) for k, v in out.items()}
        return out

    def free_samples(self, *, discard: int | None = None, thin: int = 1) -> FloatArray:
        """Flat (n, n_free) array of the free parameters (for corner plots)."""
        p = self.params(discard=discard, thin=thin, flat=True)
        return np.stack([p[name] for name in self.free], axis=1)

    def map_posterior(self, *, n_samples: int = 200, seed: int | None = None, nlat: int = 60,
                      nlon: int = 120) -> Any:
        """The mixture posterior of the map; see :func:`bayesmap.summaries.map_posterior`."""
        from bayesmap.summaries import map_posterior

        return map_posterior(self, n_samples=n_samples, seed=self.seed if seed is None else seed,
                             nlat=nlat, nlon=nlon)

    def to_inference_data(self, **kwargs: Any) -> Any:
        """arviz ``InferenceData``; see :func:`bayesmap.summaries.to_inference_data`."""
        from bayesmap.summaries import to_inference_data

        return to_inference_data(self, **kwargs)

    def corner(self, **kwargs: Any) -> Any:
        """Corner plot of the free parameters; see :func:`bayesmap.summaries.corner_plot`."""
        from bayesmap.summaries import corner_plot

        return corner_plot(self, **kwargs)


def _initial_state(target: _Target, nwalkers: int, rng: np.random.Generator) -> FloatArray:
    n = max(40 * nwalkers, 1000)
    cand = target.prior_draws(rng, n)
    lp = np.concatenate([target(chunk) for chunk in np.array_split(cand, -(-n // 256))])  # bounded memory
    order = np.argsort(-lp)
    best = cand[order[:nwalkers]]
    if not np.all(np.isfinite(lp[order[:nwalkers]])):
        raise ValueError("could not find starting points with finite probability; check the data and bounds")
    # a small jitter keeps walkers distinct even if candidates coincide
    width = np.array([0.01 * (target.bounds[nm][1] - target.bounds[nm][0]) for nm in target.free])
    jitter = rng.normal(0.0, 1e-3, best.shape) * width
    lo = np.array([target.bounds[nm][0] for nm in target.free])
    hi = np.array([target.bounds[nm][1] for nm in target.free])
    return np.clip(best + jitter, lo, hi)


def sample(model: SurfaceModel, nwalkers: int = 32, nsteps: int = 2000, seed: int = 0,
           progress: bool = True, *, fixed: Mapping[str, float] | None = None,
           bounds: Mapping[str, tuple[float, float]] | None = None, backend: str | os.PathLike[str] | None = None,
           burn: int | None = None, moves: Any = None) -> SampleResult:
    """Sample β and the hyperparameters with emcee, the map marginalised analytically.

    Parameters
    ----------
    model : SurfaceModel
    nwalkers : int
        At least twice the number of free parameters.
    nsteps : int
        Total number of steps (with a backend: the total the file should hold).
    seed : int
        Seeds the starting points and emcee's random state.
    progress : bool
        emcee's progress bar.
    fixed : dict, optional
        ``{"beta"|"lam"|"gamma"|"kappa": value}``, merged into the default
        ``{"gamma": 1.0}``; a value of ``None`` frees a parameter (``{"gamma": None}``
        samples all four).
    bounds : dict, optional
        Uniform-prior bounds by name in ``PARAMS`` (``log10_lam`` for λ).
    backend : path, optional
        HDF5 file for emcee's backend; an existing file with fewer steps is resumed.
    burn : int, optional
        Steps discarded in summaries (default ``nsteps // 4``).
    moves : emcee moves, optional
        Default: differential evolution (80%) and its snooker variant (20%), which on
        this posterior gives autocorrelation times about 2.5x shorter than emcee's
        stretch move (measured: τ ≈ 12-15 vs 30-40 steps for the L = 10 joint fit).

    Returns
    -------
    SampleResult

    Warns
    -----
    ShortChainWarning
        When the kept chain is shorter than 50 autocorrelation times.
    """
    if not isinstance(model, SurfaceModel):
        raise TypeError(f"expected a SurfaceModel; got {type(model).__name__}")
    fx = _canonical_fixed(fixed)
    bd = _bounds(bounds)
    free = tuple(p for p in PARAMS if p not in fx)
    if not free:
        raise ValueError("expected at least one free parameter; every parameter was fixed")
    nwalkers = _validate.degree(nwalkers, "nwalkers")
    nsteps = _validate.degree(nsteps, "nsteps")
    seed = _validate.degree(seed, "seed")
    if nwalkers < 2 * len(free):
        raise ValueError(f"expected nwalkers >= 2 x {len(free)} free parameters; got {nwalkers}")
    if nsteps < 1:
        raise ValueError(f"expected nsteps >= 1; got {nsteps}")
    burn = nsteps // 4 if burn is None else _validate.degree(burn, "burn")
    if burn >= nsteps:
        raise ValueError(f"expected burn < nsteps={nsteps}; got {burn}")
    target = _Target(model, free, fx, bd)
    rng = np.random.default_rng(seed)
    be = None
    done = 0
    if backend is not None:
        be = emcee.backends.HDFBackend(os.fspath(backend))
        if be.initialized and be.iteration > 0:
            if be.shape != (nwalkers, len(free)):
                raise ValueError(
                    f"expected backend {os.fspath(backend)!r} to hold {nwalkers} walkers x {len(free)} "
                    f"parameters; it holds {be.shape}")
            stored = _read_config(be)
            now = _config(free, fx, bd, seed, model)
            if stored is not None and stored != now:
                raise ValueError(f"backend {os.fspath(backend)!r} was written by a run with a different "
                                 f"configuration or data: stored {stored}; this run {now}")
            done = be.iteration
        else:
            be.reset(nwalkers, len(free))
            _write_config(be, _config(free, fx, bd, seed, model))
    if moves is None:
        moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    sampler = emcee.EnsembleSampler(nwalkers, len(free), target, vectorize=True, backend=be, moves=moves)
    with small_matrix_blas():
        if done == 0:
            sampler.random_state = np.random.RandomState(seed).get_state()
            p0 = _initial_state(target, nwalkers, rng)
            sampler.run_mcmc(p0, nsteps, progress=progress)
        elif done < nsteps:
            log.info("resuming %s at step %d of %d", backend, done, nsteps)
            sampler.run_mcmc(None, nsteps - done, progress=progress)
    chain_free = sampler.get_chain()[:nsteps]
    log_prob = sampler.get_log_prob()[:nsteps]
    full = target.full(chain_free.reshape(-1, len(free))).reshape(chain_free.shape[:2] + (len(PARAMS),))
    with np.errstate(invalid="ignore", divide="ignore"):  # a walker-constant chain has no τ
        tau_arr = np.asarray(emcee.autocorr.integrated_time(chain_free[burn:], tol=0, quiet=True))
    tau_arr = np.where(np.isfinite(tau_arr), tau_arr, np.inf)
    tau = {name: float(t) for name, t in zip(free, tau_arr)}
    kept = nsteps - burn
    if kept < 50 * max(tau_arr):
        warnings.warn(
            f"the chain after burn-in ({kept} steps) is shorter than 50 autocorrelation times "
            f"(max tau = {max(tau_arr):.1f}); run longer before trusting the intervals",
            ShortChainWarning, stacklevel=2)
    acc = sampler.backend.accepted / max(sampler.backend.iteration, 1)
    return SampleResult(model, full, log_prob, np.asarray(acc, dtype=float), free, fx, bd, tau, burn, seed)


def _config(free: tuple[str, ...], fixed: dict[str, float], bounds: dict[str, tuple[float, float]],
            seed: int, model: SurfaceModel) -> str:
    """Everything a resumed run must share with the stored one, including a digest of the data."""
    digest = hashlib.sha256()
    for c in model.channels:
        for arr in (c.times, c.values, c.sigma, c.projection):
            digest.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return repr({"free": free, "fixed": sorted(fixed.items()), "bounds": sorted(bounds.items()),
                 "seed": seed, "L": model.L, "period": model.period, "t0": model.t0,
                 "mean_variance": model.mean_variance, "data_sha256": digest.hexdigest()[:16]})


def _write_config(be: emcee.backends.HDFBackend, cfg: str) -> None:
    with be.open("a") as f:
        f[be.name].attrs["bayesmap_config"] = cfg


def _read_config(be: emcee.backends.HDFBackend) -> str | None:
    with be.open() as f:
        v = f[be.name].attrs.get("bayesmap_config")
    return None if v is None else str(v)
