r"""Posterior summaries: the parameter table, the map mixture, the spot location, corner plots.

Everything here reads parameters by name from a :class:`~bayesmap.SampleResult` and
computes on the draws that the run file keeps (:meth:`SampleResult.default_thin`), so a
run and its reloaded ``posterior.nc`` give identical summaries.

**The map posterior is a mixture.** Given the sampled parameters θ_k, the coefficients
are Gaussian with mean :math:`\mu_k` and covariance :math:`\Sigma_k`
(:meth:`bayesmap.SurfaceModel.posterior`).  Marginally they follow the equal-weight
mixture, whose mean and covariance are

.. math::

    \bar\mu = \langle\mu_k\rangle,\qquad
    \bar\Sigma = \langle\Sigma_k\rangle + \langle\mu_k\mu_k^T\rangle - \bar\mu\bar\mu^T,

and, the map being linear in the coefficients, the mean and standard-deviation maps
are :math:`Y\bar\mu` and :math:`\sqrt{\mathrm{diag}(Y\bar\Sigma Y^T)}` exactly — the
inclination uncertainty is included, not conditioned on a point estimate.  One exact
coefficient draw per sample gives the coefficient draws; they are the same draws as the
run file's ``coeffs`` (same samples, same random stream).

**Spot location.**  For each sample the darkest point x₀ of the conditional mean map
:math:`E[I\mid\theta_k,\mathbf y]` is found among the latitudes ever visible at that β
(:func:`bayesmap.sphere.spots.darkest_point`); the sample's exact coefficient draw then moves
it by one Newton step of the draw's map from x₀ (:func:`bayesmap.sphere.spots.spot_position`).
The spread of x₀ alone is only the uncertainty that the inclination and the
hyperparameters put on the spot; the step adds the map's own conditional uncertainty,
to first order H⁻¹∇e for the conditional error e and the mean map's Hessian H, without
which the intervals were too narrow on simulated spots (docs, "Honest intervals").
The global minimum of a draw is not used: draws carry the prior's unconstrained
small-scale structure everywhere, and their minima scatter over the whole visible star
(measured: a 90% interval of about −36° to 52° in latitude for the demo's spot at 35°).

**On R-hat.** emcee's walkers are not independent chains: its ensemble moves couple
them, so arviz's R-hat across walkers is not a convergence test.  bayesmap reports
emcee's integrated autocorrelation time τ per parameter and the effective sample size
``(nsteps − burn) × nwalkers / τ``, as emcee's documentation recommends; arviz's ESS of
the thinned draws is shown for reference.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesmap.inference.results import SampleResult, spot_and_draws, to_inference_data
from bayesmap.output.diagnostics import (
    CONTRACTION_MIN,
    Diagnostics,
    diagnose,
    parameter_contraction,
)
from bayesmap.sphere.harmonics import basis, lat_lon_grid
from bayesmap.sphere.spots import darkest_point
from bayesmap.util import seeds as _random
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.types import FloatArray

__all__ = [
    "MapPosterior",
    "RunSummary",
    "circular_centred",
    "circular_unwrap",
    "corner_plot",
    "map_posterior",
    "nuisance_summary",
    "posterior_medians",
    "spot_interval",
    "summarize",
    "summary",
]


@dataclass(frozen=True)
class MapPosterior:
    """Mixture posterior of the surface.

    Attributes
    ----------
    lat, lon : ndarray (nlat,), (nlon,)  grid in radians
    mean_map, std_map : ndarray (nlat, nlon)
    mean, cov : ndarray (n,), (n, n)  mixture moments of the coefficients
    draws : ndarray (n_samples, n)  one exact coefficient draw per parameter sample
    params : dict of name -> ndarray (n_samples,)  the parameters of each draw
    spot_lat, spot_lon : ndarray (n_samples,)  spot position of each coefficient draw
        (radians): its conditional mean's darkest visible point, moved by the draw's
        conditional error; see the module notes
    centre_lat, centre_lon : ndarray (n_samples,)  darkest visible point of each sample's
        conditional mean map (radians): the spot without the map's conditional error
    """

    lat: FloatArray
    lon: FloatArray
    mean_map: FloatArray
    std_map: FloatArray
    mean: FloatArray
    cov: FloatArray
    draws: FloatArray
    params: Mapping[str, FloatArray]
    spot_lat: FloatArray
    spot_lon: FloatArray
    centre_lat: FloatArray
    centre_lon: FloatArray

    def interval(self, q: float = 0.9) -> dict[str, tuple[float, float, float]]:
        """Median and central ``q`` interval of the spot latitude and longitude, in degrees.

        ``q`` is a fraction in (0, 1), e.g. 0.9; ``spot_lat``/``spot_lon`` themselves are in
        radians.
        """
        is_fraction = (
            not isinstance(q, bool)
            and isinstance(q, (int, float, np.floating))
            and 0.0 < float(q) < 1.0
        )
        if not is_fraction:
            raise ValueError(f"expected q as a fraction in (0, 1), e.g. 0.9; got {q!r}")
        return spot_interval(self.spot_lat, self.spot_lon, float(q))

    def mean_map_darkest(self) -> tuple[float, float]:
        """Darkest point of the mixture mean map (degrees), on the whole sphere."""
        la, lo = darkest_point(self.mean)
        return float(np.degrees(la[0])), float(np.degrees(lo[0]))


def spot_interval(
    lat: FloatArray, lon: FloatArray, q: float
) -> dict[str, tuple[float, float, float]]:
    """(median, lower, upper) of the central ``q`` interval of spot positions.

    Positions come in radians and go out in degrees.  Longitude is circular: it is unwrapped
    about its circular mean (:func:`circular_unwrap`) before the quantiles are taken.
    """
    p = [50 * (1 - q), 50, 50 * (1 + q)]
    out = {}
    angles = (
        ("spot_lat_deg", np.asarray(lat)),
        ("spot_lon_deg", circular_centred(lon, 2 * np.pi, -np.pi)),
    )
    for name, v in angles:
        a, m, b = np.percentile(np.degrees(v), p)
        out[name] = (float(m), float(a), float(b))
    return out


def _samples(result: SampleResult, thin: int | None) -> dict[str, FloatArray]:
    """Parameters of the kept draws, walker-major (the order of the run file's chain × draw)."""
    d = result.draws(thin=thin, derived=False)
    return {k: np.swapaxes(v, 0, 1).reshape(-1) for k, v in d.items()}


def map_posterior(result: SampleResult, *, n_samples: int | None = None, seed: int | None = None,
                  thin: int | None = None, nlat: int = 60, nlon: int = 120) -> MapPosterior:
    """Mixture mean/std maps, coefficient draws and spot positions over the kept draws.

    By default every draw of the run file (``thin=None``) is used, with the same random
    stream as its ``coeffs``; ``n_samples`` takes a seeded random subset for speed.
    """
    if not isinstance(result, SampleResult):
        raise TypeError(f"expected a SampleResult; got {type(result).__name__}")
    s = result.seed if seed is None else seed
    named = _samples(result, thin)
    total = next(iter(named.values())).size
    if n_samples is not None and n_samples < total:
        subset_rng = np.random.default_rng(_random.stream(s, "subset"))
        pick = np.sort(subset_rng.choice(total, n_samples, replace=False))
        named = {k: v[pick] for k, v in named.items()}
    rng = np.random.default_rng(_random.stream(s, "coeffs"))
    means, draws, (slat, slon), (clat, clon), second = spot_and_draws(
        result, named, rng, second_moment=True
    )
    assert second is not None
    mean = means.mean(axis=0)
    cov = second / means.shape[0] - np.outer(mean, mean)
    lat, lon = lat_lon_grid(nlat, nlon)
    Y = basis(result.model.L, lat[:, None], lon[None, :])  # (nlat, nlon, n)
    var_map = np.einsum("ijn,nm,ijm->ij", Y, cov, Y, optimize=True)
    mean_map = Y @ mean
    std_map = np.sqrt(np.clip(var_map, 0, None))
    return MapPosterior(
        lat, lon, mean_map, std_map, mean, cov, draws, named, slat, slon, clat, clon
    )


def circular_unwrap(values: Any, period: float) -> FloatArray:
    """Angles unwrapped onto the period centred on their circular mean.

    Quantiles then mean something.  The result lies in [c − period/2, c + period/2) with c
    the circular mean; it may leave [0, period) — an interval "350°–10°" reads −10°–10°.
    """
    v = np.asarray(values, dtype=float)
    k = 2 * np.pi / period
    c = np.angle(np.mean(np.exp(1j * k * v))) / k
    return c + np.angle(np.exp(1j * k * (v - c))) / k


def _shortest_interval(values: FloatArray, mass: float) -> tuple[float, float]:
    """The shortest interval holding ``mass`` of the draws (the HDI of a unimodal sample)."""
    v = np.sort(np.asarray(values, dtype=float))
    k = max(1, int(np.ceil(mass * v.size)))
    if k >= v.size:
        return float(v[0]), float(v[-1])
    i = int(np.argmin(v[k - 1:] - v[: v.size - k + 1]))
    return float(v[i]), float(v[i + k - 1])


def circular_centred(values: Any, period: float, lowest: float) -> FloatArray:
    """:func:`circular_unwrap`, then shifted by whole periods so that the median lies in
    [lowest, lowest + period): a median and its interval printed from these are consistent
    (Ω = 267.9° with its 90% interval 108.8° to 430.9°, never −251.2° to 70.9°)."""
    v = circular_unwrap(values, period)
    if v.size == 0:
        return v
    return v - period * np.floor((np.median(v) - lowest) / period)


def _lowest(space: Any, name: str) -> float:
    lo = float(space[space.source(name)].domain[0])
    return float(np.degrees(lo)) if name.endswith("_deg") else lo


def _period_of(space: Any, name: str) -> float | None:
    """The period of a periodic parameter (radians) or of its derived degrees; None otherwise."""
    p = space[space.source(name)]
    if not p.periodic:
        return None
    span = p.domain[1] - p.domain[0]
    return float(np.degrees(span)) if name.endswith("_deg") else float(span)


def summary(result: SampleResult, idata: Any | None = None) -> Any:
    """Table (pandas) of every free parameter and its derived quantities.

    Columns: arviz's ``az.summary`` of the run file's draws (mean, sd, 90% HDI, ESS,
    ...; not R-hat, which treats emcee's walkers as independent chains), the median and
    the central 90% interval (``median``, ``q5``, ``q95``), and for an angle (the position
    angle) the mean, sd, HDI and quantiles on the range of :func:`circular_centred`; then
    emcee's τ (``tau_emcee``, steps) and ESS (``ess_emcee``); then the posterior contraction
    1 − Var_post/Var_prior of the row's parameter (``contraction``) and ``constraint``:
    ``"prior-dominated"`` below 0.5, else ``"data"`` (:mod:`bayesmap.output.diagnostics`).
    An angle's median lies in its domain and its quantiles about it (Ω = 268° with q5 = 109°
    and q95 = 431°, never −251°).  ``idata`` may pass the run's InferenceData to avoid
    rebuilding it.
    """
    import arviz as az

    if idata is None:
        with small_matrix_blas():
            idata = to_inference_data(result, coeff_draws=False)
    space = result.space
    names = []
    for n in space.free:
        names.append(n)
        names.extend(d.name for d in space[n].derived)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="More chains .* than draws", category=UserWarning)
        table = az.summary(idata, var_names=names, hdi_prob=0.9, kind="all", round_to="none")
    # emcee's walkers are not independent chains: arviz's R-hat over them says nothing
    table = table.drop(columns=[c for c in ("r_hat",) if c in table.columns])
    period = {n: _period_of(space, n) for n in names}
    vals = {n: np.asarray(idata.posterior[n].values, dtype=float).ravel() for n in names}
    # an angle: centre on its circular mean, so quantiles and moments mean something
    for n, per in period.items():
        if per is not None:
            vals[n] = circular_centred(vals[n], per, _lowest(space, n))
            table.loc[n, "mean"] = float(np.mean(vals[n]))
            table.loc[n, "sd"] = float(np.std(vals[n]))
            table.loc[n, ["hdi_5%", "hdi_95%"]] = _shortest_interval(vals[n], 0.9)
    q = {n: np.percentile(vals[n], [5, 50, 95]) for n in names}
    table["median"] = [q[n][1] for n in table.index]
    table["q5"] = [q[n][0] for n in table.index]
    table["q95"] = [q[n][2] for n in table.index]
    taus = [result.tau.get(space.source(n), np.nan) for n in table.index]
    table["tau_emcee"] = taus
    kept = result.kept_steps * result.nwalkers
    table["ess_emcee"] = [kept / t if np.isfinite(t) and t > 0 else np.nan for t in taus]
    # how far the data moved each parameter from its prior (bayesmap.output.diagnostics)
    contraction = parameter_contraction(result)
    table["contraction"] = [contraction.get(space.source(n), np.nan) for n in table.index]
    table["constraint"] = ["prior-dominated" if not c >= CONTRACTION_MIN else "data"
                           for c in table["contraction"]]
    return table


@dataclass(frozen=True)
class RunSummary:
    """What a report shows, computed once.

    The table, the map posterior, the spot and the warnings.
    """

    table: Any
    map: MapPosterior
    spot: Mapping[str, tuple[float, float, float]]
    spot_mean_map: tuple[float, float]
    short_chain: str | None
    medians: Mapping[str, float]
    nuisances: Mapping[str, tuple[float, float, float, float]] | None = None
    diagnostics: Diagnostics | None = None


def nuisance_summary(result: SampleResult, *, max_draws: int = 300, seed: int | None = None
                     ) -> dict[str, tuple[float, float, float, float]] | None:
    """Mixture posterior of the linear nuisances over the kept draws: name -> (mean, sd, 5%, 95%).

    The marginal posterior of each nuisance is the mixture, over the sampled parameters,
    of its conditional Gaussian (:meth:`~bayesmap.SurfaceModel.nuisance_posterior`);
    mean and sd are its exact moments and the interval comes from one exact draw per
    component (at most ``max_draws`` components, a seeded subset).  None without nuisances.
    """
    if not result.model.nuisances.size:
        return None
    named = _samples(result, None)
    total = next(iter(named.values())).size
    rng = np.random.default_rng(_random.stream(result.seed if seed is None else seed, "subset"))
    pick = np.sort(rng.choice(total, min(max_draws, total), replace=False))
    args = result.space.arguments({k: v[pick] for k, v in named.items()})
    means, variances, draws = [], [], []
    with small_matrix_blas():
        for i in range(pick.size):
            scalar = {k: float(np.ravel(v)[i]) for k, v in args.items()}
            post = result.model.nuisance_posterior(**scalar)
            means.append(post.mean)
            variances.append(post.std ** 2)
            draws.append(post.mean + post.std * rng.standard_normal(post.mean.size))
    m, v, d = np.array(means), np.array(variances), np.array(draws)
    mean = m.mean(axis=0)
    sd = np.sqrt(np.clip((v + m**2).mean(axis=0) - mean**2, 0.0, None))
    lo, hi = np.percentile(d, [5, 95], axis=0)
    return {name: (float(mean[j]), float(sd[j]), float(lo[j]), float(hi[j]))
            for j, name in enumerate(result.model.nuisances.names)}


def summarize(
    result: SampleResult, idata: Any | None = None, map_post: MapPosterior | None = None
) -> RunSummary:
    """Everything the report formats: :func:`summary`, :func:`map_posterior` and the spot location.

    ``map_post`` reuses a :func:`map_posterior` of the run file's draws already computed.
    """
    table = summary(result, idata)
    with small_matrix_blas():
        mp = map_posterior(result) if map_post is None else map_post
    finite = [t for t in result.tau.values() if np.isfinite(t)]
    short = None
    if finite and result.kept_steps < 50 * max(finite):
        short = (
            f"The chain after burn-in ({result.kept_steps} steps) is shorter than 50 "
            f"autocorrelation times (max τ = {max(finite):.1f} steps): run longer before "
            "trusting the intervals."
        )
    medians = posterior_medians(result)
    with small_matrix_blas():
        diag = diagnose(result, mp.mean, mp.cov, medians, mp.spot_lon)
    return RunSummary(
        table, mp, mp.interval(), mp.mean_map_darkest(), short, medians, nuisance_summary(result),
        diag,
    )


def posterior_medians(result: SampleResult) -> dict[str, float]:
    """The median of every parameter and derived quantity over the kept draws, an angle's
    about its circular mean (:func:`circular_centred`)."""
    medians = {}
    for k, v in result.draws(thin=None, flat=True).items():
        per = _period_of(result.space, k)
        medians[k] = float(np.median(v if per is None
                                     else circular_centred(v, per, _lowest(result.space, k))))
    return medians


def significant_digits(value: float, spread: float, *, least: int = 3) -> int:
    """Significant digits that show ``value`` to two digits of ``spread``.

    For example a period of 1.0004 ± 5e-4.
    """
    if not (np.isfinite(value) and np.isfinite(spread)) or value == 0 or spread <= 0:
        return least
    return int(max(least, min(12, np.ceil(np.log10(abs(value) / spread)) + 2)))


def _titles(fig: Any, samples: FloatArray, labels: list[str]) -> None:
    """Corner titles with decimals per parameter, and tick labels without matplotlib's offset.

    The decimals are enough for two digits of each parameter's spread (a period of
    1.7000 ± 5e-4); the offset is dropped because it overlaps the neighbouring panel.
    """
    n = samples.shape[1]
    axes = np.asarray(fig.axes).reshape(n, n)
    for j in range(n):
        q5, q50, q95 = np.percentile(samples[:, j], [5, 50, 95])
        spread = min(q95 - q50, q50 - q5)
        d = 3 if not spread > 0 else int(min(10, max(2, 1 - np.floor(np.log10(spread)))))
        axes[j, j].set_title(
            f"{labels[j]} = ${q50:.{d}f}"
            f"^{{+{q95 - q50:.{d}f}}}_{{-{q50 - q5:.{d}f}}}$"
        )
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            fmt = axis.get_major_formatter()
            if hasattr(fmt, "set_useOffset"):
                fmt.set_useOffset(False)


def corner_plot(
    result: SampleResult, *, truths: Mapping[str, float] | None = None, **kwargs: Any
) -> Any:
    """Corner plot (corner.py) of the free parameters after burn-in; ``truths`` by name.

    ``truths`` may give a model argument instead of the parameter (``lam`` for
    ``log10_lam``).  Returns the matplotlib Figure.
    """
    import corner

    space = result.space
    tr: list[float | None] | None = None
    if truths:
        tr = []
        for name in space.free:
            p = space[name]
            if truths.get(name) is not None:
                tr.append(float(truths[name]))
            elif truths.get(p.argument) is not None:
                tr.append(float(p.from_argument(np.asarray(float(truths[p.argument])))))
            else:
                tr.append(None)
    samples = result.free_samples().copy()
    labels = [space[n].label for n in space.free]
    opts: dict[str, Any] = {"labels": labels, "show_titles": False, "quantiles": [0.05, 0.5, 0.95]}
    opts.update(kwargs)
    for j, name in enumerate(space.free):
        per = _period_of(space, name)
        if per is not None:  # on the same range as the summary table (median in the domain)
            samples[:, j] = circular_centred(samples[:, j], per, _lowest(space, name))
            t_j = None if tr is None else tr[j]
            if tr is not None and t_j is not None:
                c = float(np.mean(samples[:, j]))
                tr[j] = c + float(np.angle(np.exp(1j * (t_j - c))))
    import logging

    # corner logs "Too few points to create valid contours" for a narrow or short chain
    quiet = logging.getLogger()
    level = quiet.level
    quiet.setLevel(max(level, logging.ERROR))
    try:
        fig = corner.corner(samples, truths=tr, **opts)
    finally:
        quiet.setLevel(level)
    if not opts.get("show_titles"):
        _titles(fig, samples, list(opts["labels"]))
    return fig
