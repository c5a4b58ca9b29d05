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
which misspecification inflates less than the T = 1 one (the study in the README measures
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

__all__ = ["BayesFactor", "NestedEvidence", "nested_evidence", "planet_bayes_factor",
           "without_planets"]

#: Kass & Raftery (1995) on ln B: below 1 "not worth more than a bare mention", to 3
#: "positive", to 5 "strong", above "very strong".
_SCALE = ((1.0, "no evidence worth mentioning"), (3.0, "positive evidence"),
          (5.0, "strong evidence"), (np.inf, "very strong evidence"))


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
        """The Kass–Raftery reading of ln B, for the planets (or against them if ln B < 0)."""
        b = self.log_bf
        words = next(w for top, w in _SCALE if abs(b) < top)
        side = "for the planet(s)" if b > 0 else "against the planet(s)"
        return words if abs(b) < 1.0 else f"{words} {side}"

    def to_dict(self) -> dict[str, Any]:
        return {"log_bf": self.log_bf, "log_bf_err": self.log_bf_err, "verdict": self.verdict,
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
