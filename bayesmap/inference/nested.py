r"""The evidence of a whole model, and Bayes factors, by nested sampling (dynesty).

:meth:`bayesmap.SurfaceModel.log_evidence` is exact at fixed parameters: the map, the
nuisances and the linear parts of the components (a planet's Thiele–Innes constants) are
marginalised analytically.  What is left to integrate is the sampled parameters,

.. math:: Z = \int p(y \mid \theta)^{1/T}\, \pi(\theta)\, d\theta,

over θ = (β, λ, κ, ..., P, e, M₀) under the priors of the run's
:class:`~bayesmap.model.parameters.ParameterSpace`, which :func:`nested_evidence` does with
dynesty's nested sampler: each free parameter is mapped from the unit cube by its prior's
quantile function, an angle with a uniform prior on its full circle is declared periodic,
and a point outside a joint constraint of the space (the limb-darkening triangle) gets no
likelihood.  With nothing free, Z is one exact evaluation.

:func:`planet_bayes_factor` compares a model with planets to the same model without them
(the same data, priors, fixed values and tempering): ln B = ln Z_planets − ln Z_none, with
the map marginalised in both.  Its uncertainty is dynesty's, the two runs' added in
quadrature.  With T > 1 the two evidences are those of the tempered likelihood, the one
the run's intervals come from; that ratio is a power-likelihood ("safe") Bayes factor,
which misspecification inflates less than the T = 1 one (the study in the docs measures
the rate of false detections of both).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesmap.model.distributions import Prior, Uniform
from bayesmap.model.parameters import ParameterSpace
from bayesmap.model.surface import SurfaceModel
from bayesmap.util import seeds as _random
from bayesmap.util import validate as _validate
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.types import FloatArray

__all__ = ["DETECTION_LOG_BF", "BayesFactor", "NestedEvidence", "nested_evidence",
           "periodogram_bayes_factor", "planet_bayes_factor", "verdict", "without_planets"]

#: Kass & Raftery (1995) on ln B: below 1 "not worth more than a bare mention", to 3
#: "positive", to 5 "strong", above "very strong".
_SCALE = ((1.0, "no evidence worth mentioning"), (3.0, "positive evidence"),
          (5.0, "strong evidence"), (np.inf, "very strong evidence"))


#: ln B above which the report calls a planet detected ("strong" on the Kass–Raftery scale)
DETECTION_LOG_BF = 3.0


def verdict(log_bf: float) -> str:
    """The Kass–Raftery reading of ln B, for the planets (or against them if ln B < 0)."""
    words = next(w for top, w in _SCALE if abs(log_bf) < top)
    side = "for the planet(s)" if log_bf > 0 else "against the planet(s)"
    return words if abs(log_bf) < 1.0 else f"{words} {side}"


@dataclass(frozen=True)
class NestedEvidence:
    """ln Z of one model over its free parameters, with dynesty's uncertainty."""

    log_z: float
    log_z_err: float
    n_calls: int
    free: tuple[str, ...]
    n_live: int
    tempering: float


@dataclass(frozen=True)
class BayesFactor:
    """ln B of planets against none: ``planets.log_z − none.log_z``."""

    planets: NestedEvidence
    none: NestedEvidence

    @property
    def log_bf(self) -> float:
        return self.planets.log_z - self.none.log_z

    @property
    def log_bf_err(self) -> float:
        return float(np.hypot(self.planets.log_z_err, self.none.log_z_err))

    @property
    def verdict(self) -> str:
        return verdict(self.log_bf)

    def to_dict(self) -> dict[str, Any]:
        return {"log_bf": self.log_bf, "log_bf_err": self.log_bf_err, "verdict": self.verdict,
                "method": (f"dynesty nested sampling, {self.planets.n_live} live points, "
                           f"{self.planets.n_calls + self.none.n_calls} evaluations"),
                "log_z_planets": self.planets.log_z, "log_z_planets_err": self.planets.log_z_err,
                "log_z_none": self.none.log_z, "log_z_none_err": self.none.log_z_err,
                "tempering": self.planets.tempering, "n_live": self.planets.n_live,
                "calls": self.planets.n_calls + self.none.n_calls}


def without_planets(model: SurfaceModel) -> SurfaceModel:
    """The same model (data, prior, nuisances, noise, other components) with no orbits."""
    from bayesmap.model.orbits import KeplerOrbit

    config = model.config()
    config["components"] = [c.config() for c in model.components
                            if not isinstance(c, KeplerOrbit)]
    return type(model).from_config(config, model.channels, model.nuisances.columns)


def _is_full_circle(space: ParameterSpace, name: str) -> bool:
    p, prior = space[name], space.priors[name]
    return bool(p.periodic and isinstance(prior, Uniform)
                and (prior.lo, prior.hi) == tuple(p.domain))


def nested_evidence(model: SurfaceModel, *, priors: Mapping[str, Prior] | None = None,
                    fixed: Mapping[str, float | None] | None = None,
                    bounds: Mapping[str, tuple[float, float]] | None = None,
                    nlive: int = 300, dlogz: float = 0.1, seed: int = 0,
                    tempering: float = 1.0, maxcall: int | None = None) -> NestedEvidence:
    """ln Z of ``model`` over the parameters :func:`bayesmap.sample` would sample with the
    same ``priors``, ``fixed`` and ``bounds``.

    Parameters
    ----------
    nlive : int
        dynesty's live points (its error on ln Z shrinks as 1/√nlive).
    dlogz : float
        Stop when the live points could add less than this to ln Z.
    seed : int
        Seeds dynesty's generator (the ``nested`` stream).
    tempering : float
        T >= 1: integrate p(y | θ)^(1/T) (module notes).
    maxcall : int, optional
        A cap on likelihood calls (a capped run's ln Z is not converged; its error says so
        only in part).
    """
    import dynesty

    if not isinstance(model, SurfaceModel):
        raise TypeError(f"expected a SurfaceModel; got {type(model).__name__}")
    nlive = _validate.degree(nlive, "nlive")
    if nlive < 10:
        raise ValueError(f"expected nlive >= 10 live points; got {nlive}")
    seed = _validate.degree(seed, "seed")
    tempering = _validate.finite_scalar(tempering, "tempering")
    if tempering < 1.0:
        raise ValueError(f"expected tempering T >= 1; got {tempering}")
    dlogz = _validate.positive_scalar(dlogz, "dlogz")
    space = ParameterSpace.create(model.parameters, priors=priors, fixed=fixed, bounds=bounds,
                                  allow_empty=True)
    free = space.free
    with small_matrix_blas():
        if not free:
            args = space.arguments(space.unpack(np.zeros((1, 0))))
            value = float(np.ravel(model.log_evidence(**args))[0]) / tempering
            return NestedEvidence(value, 0.0, 1, (), 0, tempering)
        calls = [0]

        def transform(u: Any) -> Any:
            return np.array([float(space.priors[n].sample_quantiles(u[i]))
                             for i, n in enumerate(free)])

        def loglike(theta: Any) -> float:
            calls[0] += 1
            named = space.unpack(theta[None])
            if not np.isfinite(space.log_prior(named)[0]):
                return -1e300
            ev = float(np.ravel(model.log_evidence(**space.arguments(named)))[0])
            return ev / tempering if np.isfinite(ev) else -1e300

        periodic = [i for i, n in enumerate(free) if _is_full_circle(space, n)] or None
        rng = np.random.default_rng(_random.stream(seed, "nested"))
        sampler = dynesty.NestedSampler(loglike, transform, len(free), nlive=nlive,
                                        periodic=periodic, rstate=rng)
        sampler.run_nested(dlogz=dlogz, print_progress=False, maxcall=maxcall)
        res = sampler.results
    return NestedEvidence(float(res.logz[-1]), float(res.logzerr[-1]), int(calls[0]), free,
                          nlive, tempering)


def planet_bayes_factor(model: SurfaceModel, **kwargs: Any) -> BayesFactor:
    """ln B of ``model``'s planets against none, each evidence by :func:`nested_evidence`
    with the same keyword arguments; the orbits' own priors, fixed values and bounds are
    dropped for the model without them."""
    from bayesmap.model.orbits import KeplerOrbit

    if not any(isinstance(c, KeplerOrbit) for c in model.components):
        raise ValueError("expected a model with at least one KeplerOrbit; it has none")
    none = without_planets(model)
    own = {p.name for p in model.parameters} - {p.name for p in none.parameters}
    own |= {p.argument for p in model.parameters if p.name in own}
    reduced: dict[str, Any] = dict(kwargs)
    for key in ("priors", "fixed", "bounds"):
        if isinstance(kwargs.get(key), Mapping):
            reduced[key] = {n: v for n, v in kwargs[key].items() if n not in own}
    return BayesFactor(nested_evidence(model, **kwargs), nested_evidence(none, **reduced))


def periodogram_bayes_factor(model: SurfaceModel, null_result: Any, *, n_draws: int = 8,
                             oversample: float = 5.0, eccentricities: int = 10,
                             mean_anomalies: int = 16, seed: int = 0, screen: float = 40.0,
                             batch: int = 4096) -> dict[str, Any]:
    r"""ln B of one planet against none by quadrature over its orbit, for many stars.

    With θ the parameters both models share and φ = (P, e, M₀) the orbit's,

    .. math:: B = \frac{\int \pi(\theta) Z_1(\theta)\, d\theta}{\int \pi(\theta) Z_0(\theta)\,
              d\theta} = \mathrm{E}_{p_0(\theta \mid y)}\left[R(\theta)\right],\quad
              R(\theta) = \int \pi(\phi) \left(\frac{Z_1(\theta, \phi)}{Z_0(\theta)}\right)^{1/T}
              d\phi,

    an identity: the expectation is over the posterior of the model *without* the planet
    (``null_result``, a run of :func:`without_planets` of ``model`` at tempering T).  R is
    integrated on a grid: frequencies spaced by 1/(``oversample`` × span) under the
    log-uniform period prior of the orbit (trapezoid in ln P), the midpoints of
    ``eccentricities`` bins of its uniform e prior, and ``mean_anomalies`` points of the
    circle; the expectation is the mean over ``n_draws`` posterior draws, with its standard
    error.  Each draw costs one batched evaluation per grid point, which makes this far
    cheaper than nested sampling for a narrow, multi-modal period posterior; it assumes the
    default priors of the orbit (log-uniform P, uniform e and M₀) and one planet.

    A screen saves most of the grid when a peak stands out: the circular orbit (one
    evaluation per frequency, its evidence independent of M₀) is evaluated first, and the
    (e, M₀) grid only at frequencies whose circular ratio lies within ``screen`` nats of the
    best one (and their neighbours); elsewhere the circular value stands for the (e, M₀)
    mean.  Those frequencies then add at most n_f e^(−screen + g) relative to the total,
    if no eccentric orbit there gains more than g nats over the circular one (n_f the
    number of frequencies; with the default 40 nats and g = 10, below 1e-9 for 10⁴
    frequencies).  Returns ``{"log_bf", "log_bf_err", "verdict", "method", "tempering",
    "draws", "grid"}``.
    """
    from bayesmap.model.orbits import KeplerOrbit, _period_grid, orbit_log_evidence

    orbits = [c for c in model.components if isinstance(c, KeplerOrbit)]
    if len(orbits) != 1:
        raise ValueError(f"expected a model with one KeplerOrbit; it has {len(orbits)}")
    if any(isinstance(c, KeplerOrbit) for c in getattr(null_result.model, "components", ())):
        raise ValueError("expected null_result to be a run of the model without planets "
                         "(bm.sample(without_planets(model))); got a run with an orbit")
    orbit = orbits[0]
    lo, hi = orbit.period_range
    times = np.concatenate([c.times for c in model.channels])
    f = _period_grid(times, lo, hi, oversample)
    w = np.gradient(f) / f / np.log(hi / lo)  # trapezoid-like weights in ln P
    w[[0, -1]] *= 0.5
    e_hi = float(model.parameters[[p.name for p in model.parameters].index("eccentricity")]
                 .prior.hi)
    ee = (np.arange(int(eccentricities)) + 0.5) * e_hi / int(eccentricities)
    mm = np.linspace(0.0, 2 * np.pi, int(mean_anomalies), endpoint=False)
    T = float(null_result.tempering)
    flat = null_result.draws(thin=None, flat=True, derived=False)
    total = next(iter(flat.values())).size
    rng = np.random.default_rng(_random.stream(seed, "nested"))
    pick = rng.choice(total, min(int(n_draws), total), replace=False)
    args = null_result.space.arguments({k: v[pick] for k, v in flat.items()})
    none = null_result.model

    def logz(one: dict[str, float], P: FloatArray, e: FloatArray, M0: FloatArray) -> FloatArray:
        return orbit_log_evidence(model, one, P, e, M0, suffix=orbit.suffix, batch=batch)

    log_r, evaluated = [], 0
    with small_matrix_blas():
        for i in range(pick.size):
            one = {k: float(np.ravel(v)[i]) for k, v in args.items()}
            z0 = float(np.ravel(none.log_evidence(**one))[0])
            per_f = (logz(one, 1.0 / f, np.zeros(f.size), np.zeros(f.size)) - z0) / T
            near = per_f >= np.max(per_f) - screen
            near |= np.r_[near[1:], False] | np.r_[False, near[:-1]]
            F, E, M = (a.ravel() for a in np.meshgrid(f[near], ee, mm, indexing="ij"))
            z = (logz(one, 1.0 / F, E, M).reshape(F.size // (ee.size * mm.size), -1) - z0) / T
            over = np.max(z, axis=1)
            per_f[near] = over + np.log(np.mean(np.exp(z - over[:, None]), axis=1))
            evaluated += f.size + F.size
            top = float(np.max(per_f))
            log_r.append(top + float(np.log(np.sum(w * np.exp(per_f - top)))))
    lr = np.array(log_r)
    top = float(np.max(lr))
    ratio = np.exp(lr - top)
    mean = float(np.mean(ratio))
    se = float(np.std(ratio, ddof=1) / np.sqrt(ratio.size)) if ratio.size > 1 else np.inf
    log_bf = top + float(np.log(mean))
    return {"log_bf": log_bf, "log_bf_err": se / mean, "verdict": verdict(log_bf),
            "method": (f"quadrature over the orbit ({f.size} frequencies × {ee.size} e × "
                       f"{mm.size} M₀ where within {screen:g} nats of the best circular orbit; "
                       f"{evaluated} evaluations) averaged over {pick.size} draws of the "
                       "no-planet posterior"),
            "tempering": T, "draws": lr.tolist(), "grid": evaluated}
