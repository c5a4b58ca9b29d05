r"""Posterior summaries: the map mixture, arviz InferenceData, corner plots.

**The map posterior is a mixture.** Given the sampled (β, λ, γ, κ)_k, the coefficients
are Gaussian with mean :math:`\mu_k` and covariance :math:`\Sigma_k`
(:meth:`bayesmap.SurfaceModel.posterior`).  Marginally they follow the equal-weight
mixture, whose mean and covariance are

.. math::

    \bar\mu = \langle\mu_k\rangle,\qquad
    \bar\Sigma = \langle\Sigma_k\rangle + \langle\mu_k\mu_k^T\rangle - \bar\mu\bar\mu^T,

and, the map being linear in the coefficients, the mean and standard-deviation maps
are :math:`Y\bar\mu` and :math:`\sqrt{\mathrm{diag}(Y\bar\Sigma Y^T)}` exactly — the
inclination uncertainty is included, not conditioned on a point estimate.  One exact
coefficient draw per retained sample gives the coefficient draws.

**Spot location.** For each retained sample the darkest point of the conditional mean
map :math:`E[I\mid\beta,\lambda,\gamma,\kappa,\mathbf y]` is found, among the latitudes
ever visible at that β (φ > β − π/2; the hidden cap is constrained by the prior alone).
Its spread is the uncertainty that the inclination and the hyperparameters put on the
spot position.  The minimum of a single coefficient *draw* is not used: draws carry the
prior's unconstrained small-scale structure everywhere, and their minima scatter over
the whole visible star (measured: a 90% interval of about −36° to 52° in latitude for
the demo's spot at 35°).

**On R-hat.** emcee's walkers are not independent chains: its ensemble moves (stretch,
differential evolution) couple them, so arviz's R-hat across walkers is not a convergence test.  bayesmap reports
emcee's integrated autocorrelation time τ per parameter and the effective sample size
(``nsteps × nwalkers / τ``), as emcee's documentation recommends; arviz's ESS is shown
for reference.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bayesmap._blas import small_matrix_blas
from bayesmap._types import FloatArray
from bayesmap.harmonics import basis, degrees_orders, lat_lon_grid

if TYPE_CHECKING:
    from bayesmap.sampling import SampleResult


__all__ = ["LABELS", "MapPosterior", "corner_plot", "map_posterior", "summary", "to_inference_data"]

LABELS = {"beta": r"$\beta$ [rad]", "log10_lam": r"$\log_{10}\lambda$", "gamma": r"$\gamma$",
          "kappa": r"$\kappa$"}


@dataclass(frozen=True)
class MapPosterior:
    """Mixture posterior of the surface.

    Attributes
    ----------
    lat, lon : ndarray (nlat,), (nlon,)  grid in radians
    mean_map, std_map : ndarray (nlat, nlon)
    mean, cov : ndarray (n,), (n, n)  mixture moments of the coefficients
    draws : ndarray (n_samples, n)  one exact coefficient draw per parameter sample
    params : ndarray (n_samples, 4)  the (beta, log10_lam, gamma, kappa) of each draw
    spot_lat, spot_lon : ndarray (n_samples,)  darkest visible point of each sample's
        conditional mean map (radians); see the module notes
    """

    lat: FloatArray
    lon: FloatArray
    mean_map: FloatArray
    std_map: FloatArray
    mean: FloatArray
    cov: FloatArray
    draws: FloatArray
    params: FloatArray
    spot_lat: FloatArray
    spot_lon: FloatArray

    def interval(self, q: float = 0.9) -> dict[str, tuple[float, float, float]]:
        """Median and central ``q`` interval of the spot latitude and longitude, in degrees."""
        lo, hi = 50 * (1 - q), 50 * (1 + q)
        lat = np.degrees(self.spot_lat)
        # longitude is circular: unwrap around the circular mean before taking quantiles
        c = np.angle(np.mean(np.exp(1j * self.spot_lon)))
        lon = np.degrees(c + np.angle(np.exp(1j * (self.spot_lon - c))))
        out = {}
        for name, v in (("spot_lat_deg", lat), ("spot_lon_deg", lon)):
            a, m, b = np.percentile(v, [lo, 50, hi])
            out[name] = (float(m), float(a), float(b))
        return out


def _darkest(coeffs: FloatArray, L: int, betas: FloatArray, nlat: int = 45,
             nlon: int = 90) -> tuple[FloatArray, FloatArray]:
    """Darkest point of each map among the latitudes ever visible at its β.

    A point at latitude φ comes into view at some phase iff φ > β − π/2.  The cap that
    never faces the observer is constrained by the prior alone; its random dark patches
    are not detections, so they are excluded.  A coarse (nlat × nlon) search is refined on
    a 21 × 21 grid spanning ± one coarse cell, so positions resolve to ~0.4° (not 4°).
    """
    coeffs = np.atleast_2d(coeffs)
    betas = np.asarray(betas, dtype=float).reshape(-1)
    lat, lon = lat_lon_grid(nlat, nlon)
    Y = basis(L, lat[:, None], lon[None, :]).reshape(-1, (L + 1) ** 2)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    vals = coeffs @ Y.T
    hidden = LA.ravel()[None, :] <= (betas[:, None] - np.pi / 2)
    idx = np.argmin(np.where(hidden, np.inf, vals), axis=1)
    lat0, lon0 = LA.ravel()[idx], LO.ravel()[idx]
    off = np.linspace(-1.0, 1.0, 21)
    out_lat, out_lon = np.empty_like(lat0), np.empty_like(lon0)
    for sl in np.array_split(np.arange(lat0.size), max(1, lat0.size // 100)):
        fla = np.clip(lat0[sl, None, None] + off[None, :, None] * (np.pi / nlat), -np.pi / 2, np.pi / 2)
        flo = lon0[sl, None, None] + off[None, None, :] * (2 * np.pi / nlon)
        fla, flo = np.broadcast_arrays(fla, flo)
        v = np.einsum("sijn,sn->sij", basis(L, fla, flo), coeffs[sl])
        v = np.where(fla <= betas[sl, None, None] - np.pi / 2, np.inf, v).reshape(len(sl), -1)
        k = np.argmin(v, axis=1)
        out_lat[sl] = fla.reshape(len(sl), -1)[np.arange(len(sl)), k]
        out_lon[sl] = np.angle(np.exp(1j * flo.reshape(len(sl), -1)[np.arange(len(sl)), k]))
    return out_lat, out_lon


def _retained(result: SampleResult, n_samples: int, rng: np.random.Generator) -> FloatArray:
    c = result.chain[result.burn:].reshape(-1, result.chain.shape[-1])
    idx = rng.choice(c.shape[0], size=min(n_samples, c.shape[0]), replace=False)
    return c[np.sort(idx)]


def _conditional_draws(model: Any, params: FloatArray, rng: np.random.Generator, *,
                       second_moment: bool = False) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Conditional posterior mean and one exact draw for each (β, log10 λ, γ, κ) row of ``params``.

    With ``second_moment`` also Σ_k (Cov_k + μ_k μ_kᵀ), for the mixture covariance.
    """
    n = model.n_coeffs
    means = np.empty((params.shape[0], n))
    draws = np.empty_like(means)
    second = np.zeros((n, n)) if second_moment else None
    with small_matrix_blas():
        for i, (b, ll, g, k) in enumerate(params):
            post = model.posterior(b, 10.0**ll, g, k)
            means[i] = post.mean
            draws[i] = post.draw(rng, 1)[0]
            if second is not None:
                second += post.cov + np.outer(post.mean, post.mean)
    return means, draws, second


def map_posterior(result: SampleResult, *, n_samples: int = 200, seed: int = 0, nlat: int = 60,
                  nlon: int = 120) -> MapPosterior:
    """Mixture mean/std maps and coefficient draws from ``n_samples`` retained samples."""
    rng = np.random.default_rng(seed)
    model = result.model
    params = _retained(result, n_samples, rng)
    means, draws, second = _conditional_draws(model, params, rng, second_moment=True)
    mean = means.mean(axis=0)
    cov = second / params.shape[0] - np.outer(mean, mean)
    lat, lon = lat_lon_grid(nlat, nlon)
    Y = basis(model.L, lat[:, None], lon[None, :])  # (nlat, nlon, n)
    mean_map = Y @ mean
    var_map = np.einsum("ijn,nm,ijm->ij", Y, cov, Y, optimize=True)
    slat, slon = _darkest(means, model.L, params[:, 0])
    return MapPosterior(lat, lon, mean_map, np.sqrt(np.clip(var_map, 0, None)), mean, cov, draws, params,
                        slat, slon)


def _observed(model: Any) -> tuple[dict[str, FloatArray], dict[str, FloatArray], dict[str, list[str]]]:
    obs: dict[str, FloatArray] = {}
    const: dict[str, FloatArray] = {}
    dims: dict[str, list[str]] = {}
    for i, ch in enumerate(model.channels):
        key = f"{ch.name}_{i}" if sum(c.name == ch.name for c in model.channels) > 1 else ch.name
        d = f"{key}_epoch"
        obs[key] = np.asarray(ch.values)
        const[f"{key}_time"] = np.asarray(ch.times)
        const[f"{key}_sigma"] = np.asarray(ch.sigma)
        const[f"{key}_projection"] = np.asarray(ch.projection)
        dims[key] = [d]
        dims[f"{key}_time"] = [d]
        dims[f"{key}_sigma"] = [d]
        dims[f"{key}_projection"] = [d, "observable"]
    return obs, const, dims


def to_inference_data(result: SampleResult, *, thin: int | None = None, coeff_draws: bool = True,
                      seed: int | None = None) -> Any:
    """arviz ``InferenceData`` of a run.

    ``posterior`` holds ``beta``, ``inc_deg``, ``lam``, ``log10_lam``, ``gamma``, ``kappa``
    (chain = walker, draw = step after burn-in).  By default the chain is thinned by about
    τ/2 and at most to ~1000 samples in all, since each sample also gets an exact
    coefficient draw; pass ``thin=1`` to keep every step.  With ``coeff_draws`` it also
    holds one exact conditional draw of the coefficients per sample (``coeffs`` with
    coordinates ``l`` and ``m``) and the spot position ``spot_lat_deg``/``spot_lon_deg`` (darkest
    visible point of each sample's conditional mean map).
    ``sample_stats`` has ``lp`` and ``acceptance_rate``; ``observed_data`` and
    ``constant_data`` the channels.  Attributes record L, period, t0, τ and the set-up,
    enough for ``bayesmap report`` to rebuild the model.
    """
    import arviz as az

    model = result.model
    if thin is None:
        finite = [t for t in result.tau.values() if np.isfinite(t)]
        thin = max(1, int(np.ceil(max(finite) / 2))) if finite else 1
        thin = max(thin, int(np.ceil((result.nsteps - result.burn) * result.nwalkers / 1000)))
    p = result.params(thin=thin)
    post: dict[str, FloatArray] = {k: np.swapaxes(v, 0, 1) for k, v in p.items()}  # (chain, draw)
    dims: dict[str, list[str]] = {}
    coords: dict[str, Any] = {}
    if coeff_draws:
        rng = np.random.default_rng(result.seed if seed is None else seed)
        nchain, ndraw = post["beta"].shape
        params = np.stack([post[k].reshape(-1) for k in ("beta", "log10_lam", "gamma", "kappa")], axis=1)
        means, draws, _ = _conditional_draws(model, params, rng)
        slat, slon = _darkest(means, model.L, params[:, 0])
        post["coeffs"] = draws.reshape(nchain, ndraw, model.n_coeffs)
        post["spot_lat_deg"] = np.degrees(slat).reshape(nchain, ndraw)
        post["spot_lon_deg"] = np.degrees(slon).reshape(nchain, ndraw)
        dims["coeffs"] = ["coeff"]
        coords["coeff"] = np.arange(model.n_coeffs)
    lp = np.swapaxes(result.log_prob[result.burn::thin], 0, 1)
    acc = np.broadcast_to(result.acceptance[:, None], lp.shape).copy()
    obs, const, odims = _observed(model)
    dims.update(odims)
    coords["observable"] = ["x", "y", "flux"]
    attrs = {
        "L": model.L, "period": model.period, "t0": model.t0, "mean_variance": model.mean_variance,
        "free": ",".join(result.free), "fixed": json.dumps(result.fixed),
        "bounds": json.dumps(result.bounds), "tau": json.dumps(result.tau), "burn": result.burn, "thin": thin, "nsteps": result.nsteps,
        "nwalkers": result.nwalkers, "seed": result.seed, "inference_library": "bayesmap+emcee",
    }
    with warnings.catch_warnings():
        # walkers are the chains: short thinned runs have more chains than draws, which is fine
        warnings.filterwarnings("ignore", message="More chains .* than draws", category=UserWarning)
        idata = az.from_dict(posterior=post, sample_stats={"lp": lp, "acceptance_rate": acc},
                             observed_data=obs, constant_data=const, coords=coords, dims=dims, attrs=attrs)
    if coeff_draws:
        l, m = degrees_orders(model.L)
        idata.posterior = idata.posterior.assign_coords(l=("coeff", l), m=("coeff", m))
    idata.posterior.attrs.update(attrs)  # group attributes survive the netCDF round trip
    return idata


def summary(result: SampleResult, idata: Any | None = None) -> Any:
    """arviz summary of β, inc_deg and the free hyperparameters, with emcee's τ and ESS added."""
    import arviz as az

    idata = result.to_inference_data(coeff_draws=False) if idata is None else idata
    names = ["beta", "inc_deg"] + [("lam" if n == "log10_lam" else n) for n in result.free if n != "beta"]
    table = az.summary(idata, var_names=names, hdi_prob=0.9, kind="all")
    kept = (result.nsteps - result.burn) * result.nwalkers
    taus, ess = [], []
    for name in table.index:
        key = {"inc_deg": "beta", "lam": "log10_lam"}.get(name, name)
        t = result.tau.get(key, np.nan)
        taus.append(t)
        ess.append(kept / t if np.isfinite(t) and t > 0 else np.nan)
    table["tau_emcee"] = taus
    table["ess_emcee"] = ess
    return table


def corner_plot(result: SampleResult, *, truths: dict[str, float] | None = None, discard: int | None = None,
                **kwargs: Any) -> Any:
    """Corner plot (corner.py) of the free parameters (β, log10 λ, γ, κ); ``truths`` by name.

    ``truths`` may give ``lam`` instead of ``log10_lam``.  Returns the matplotlib Figure.
    """
    import corner

    samples = result.free_samples(discard=discard)
    tr = None
    if truths:
        t = dict(truths)
        if "lam" in t and "log10_lam" not in t:
            t["log10_lam"] = float(np.log10(t.pop("lam")))
        tr = [t.get(name) for name in result.free]
    opts = {"labels": [LABELS[n] for n in result.free], "show_titles": True, "quantiles": [0.05, 0.5, 0.95],
            "title_fmt": ".3f"}
    opts.update(kwargs)
    return corner.corner(samples, truths=tr, **opts)
