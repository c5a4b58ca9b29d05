r"""What the data said: how far the posterior moved from the prior, and how well the model fits.

Real data can be silent.  A Gaia source without a detectable spot gives a posterior of the
inclination equal to its prior, and a map that is the prior's noise; a summary that prints
medians and intervals, and a report that draws a mean map and a spot table, then look like a
measurement.  This module measures, for each quantity, whether the data moved it, and the
report, the summary and the CLI say "prior-dominated" in those words when they did not.

**Parameters: the posterior contraction** (Schad, Betancourt & Vasishth 2021),

.. math:: c = 1 - \mathrm{Var}_\mathrm{post}/\mathrm{Var}_\mathrm{prior},

the fraction of the prior's variance that the data removed (1: pinned down, 0: the prior).
The prior's variance is that of the prior the run used, truncated to the parameter's domain
and bounds, from its quantiles on a grid of 4,000 points (no random draws); under a
log-uniform prior (a scale: an orbital period, a noise scale) both variances are of the
logarithm, so a posterior flat in log P over most of the prior's decades is prior-dominated.
For an angle (the position angle Ω) both variances are circular, 1 − |E e^{iθ}|, and c is the
larger of the contractions of θ and of 2θ: astrometry alone leaves two modes half a turn
apart (a dark spot at Ω, a bright one at Ω + π), which the first calls prior-dominated though
the data fixed the axis; such an angle is reported as constrained only modulo half a turn.
A parameter is **prior-dominated when c < 0.5**: its posterior sd is more than 1/√2 ≈ 71% of
the prior's.
Under tempering T the posterior is wider by design; c is that of the tempered posterior.

**The map: the largest feature significance.**  Each point x of the surface gets
:math:`z(x) = |\bar I(x)|/\mathrm{sd}\,I(x)` for the map less its mean intensity (degree 0),
from the mixture posterior's mean and covariance; the map is **prior-dominated when max z < 3
and the spot is not located**: nowhere does the posterior mean stand three posterior sd from
zero, and the longitudes of the draws' darkest points are spread round the star (their
circular concentration |E e^{iφ}| is below 0.5).  The second test is needed because the
pointwise sd holds the null space's prior variance: at L = 10 the demo's well-located spot
(longitude concentration 0.95, latitude 17°–54°) has max z ≈ 1.6, while ESA's spot-free
Gaia sample gives 0.02 and 0.02.  (A variance ratio does not serve for the map either: the
null space of light-curve and astrometric mapping stays at the prior however good the data.)

**Misfit: χ²/dof per channel** of the posterior-mean model (map, nuisances and components
at the posterior medians of the parameters), with the formal σ, and with the noise model's σ
when the run samples one.  A channel's degrees of freedom are N_c − Σ H_ii, its rows' share
of the hat matrix's trace (:meth:`bayesmap.SurfaceModel.fitted`).  A χ² above the 99.9%
point of its χ² distribution says the data scatter more than their σ (σ underestimated,
excess noise, or signal the model lacks); below the 0.1% point, less (σ overestimated).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import stats

from bayesmap.inference.results import SampleResult
from bayesmap.model.distributions import LogUniform
from bayesmap.sphere.harmonics import basis, lat_lon_grid
from bayesmap.util.types import FloatArray

__all__ = [
    "CONTRACTION_MIN",
    "MAP_Z_MIN",
    "SPOT_CONCENTRATION_MIN",
    "ChannelMisfit",
    "Diagnostics",
    "channel_misfit",
    "diagnose",
    "half_turn_only",
    "map_significance",
    "parameter_contraction",
]

#: Below this posterior contraction a parameter is prior-dominated.
CONTRACTION_MIN = 0.5
#: Below this largest feature significance (posterior mean / sd) the map is prior-dominated.
MAP_Z_MIN = 3.0
#: Below this circular concentration of the draws' darkest-point longitudes the spot is not
#: located (a uniform longitude gives 0; one located to ±40° about 0.8).
SPOT_CONCENTRATION_MIN = 0.5
#: χ² beyond these tail probabilities of its distribution is a misfit.
MISFIT_TAIL = 1e-3
_GRID = 4000


@dataclass(frozen=True)
class ChannelMisfit:
    """χ² of one channel's residuals from the posterior-mean model.

    ``chi2`` with the formal σ, ``chi2_noise`` with the noise model's σ (None without a noise
    model); ``dof`` = n − the rows' leverage.
    """

    channel: str
    kind: str
    n: int
    dof: float
    chi2: float
    chi2_noise: float | None = None

    @property
    def ratio(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def ratio_noise(self) -> float | None:
        if self.chi2_noise is None:
            return None
        return self.chi2_noise / self.dof if self.dof > 0 else float("nan")

    def verdict(self, noise: bool = False) -> str:
        """"too large", "too small" or "" for the χ² (``noise``: with the noise model's σ); ""
        with less than one degree of freedom left, which cannot be judged (a χ² with dof → 0
        puts its mass at 0, so any residual would read as "too large")."""
        chi2 = self.chi2_noise if noise and self.chi2_noise is not None else self.chi2
        if not self.dof >= 1:
            return ""
        if stats.chi2.sf(chi2, self.dof) < MISFIT_TAIL:
            return "too large"
        if stats.chi2.cdf(chi2, self.dof) < MISFIT_TAIL:
            return "too small"
        return ""


@dataclass(frozen=True)
class Diagnostics:
    """:func:`diagnose`: contraction by parameter, the map's significance, the misfits, and the
    statements they make."""

    contraction: Mapping[str, float]
    map_z: float
    misfit: tuple[ChannelMisfit, ...]
    noise_model: bool
    half_turn: tuple[str, ...] = ()
    #: the circular concentration |E e^{iφ}| of the draws' darkest-point longitudes
    spot_concentration: float = 0.0

    @property
    def prior_dominated(self) -> tuple[str, ...]:
        """The free parameters (and "map") that the data did not constrain."""
        out = [n for n, c in self.contraction.items() if not c >= CONTRACTION_MIN]
        if self.map_prior_dominated:
            out.append("map")
        return tuple(out)

    @property
    def map_prior_dominated(self) -> bool:
        """No feature stands 3 sd out, and the darkest point's longitude is not located."""
        return not self.map_z >= MAP_Z_MIN and not self.spot_concentration >= SPOT_CONCENTRATION_MIN

    def statements(self) -> list[str]:
        """One plain sentence per prior-dominated quantity and per misfit."""
        out = []
        for n, c in self.contraction.items():
            if not c >= CONTRACTION_MIN:
                out.append(f"{n}: prior-dominated (the data removed {max(c, 0.0):.0%} of the "
                           "prior's variance)")
        for n in self.half_turn:
            out.append(f"{n}: constrained only modulo half a turn (two modes 180° apart: "
                       "astrometry alone cannot tell a dark spot at Ω from a bright one at Ω + π; "
                       "photometry can)")
        if self.map_prior_dominated:
            out.append(f"map: prior-dominated (no feature is detected: the largest "
                       f"|posterior mean|/sd on the surface is {self.map_z:.2f} < {MAP_Z_MIN:g}, "
                       "and the darkest point's longitude is spread round the star, "
                       f"concentration {self.spot_concentration:.2f} < "
                       f"{SPOT_CONCENTRATION_MIN:g})")
        for m in self.misfit:
            out += misfit_statements(m, self.noise_model)
        return out


def misfit_statements(m: ChannelMisfit, noise_model: bool) -> list[str]:
    verdict = m.verdict()
    if not verdict:
        return []
    where = f"channel {m.channel!r} ({m.kind}, {m.n} values)"
    if verdict == "too small":
        return [(f"{where}: χ²/dof = {m.ratio:.2f} with the formal σ, below its 0.1% point: "
                 "the data scatter less than their σ say (σ overestimated?)")]
    text = (f"{where}: χ²/dof = {m.ratio:.2f} with the formal σ, beyond its 99.9% point: the "
            "data scatter more than their σ say")
    if not noise_model:
        text += ("; the intervals assume σ exact and are too narrow: sample a noise scale or "
                 "an excess noise (SurfaceModel(noise_scale=True) or excess_noise=True; "
                 "CLI --noise-scale / --excess-noise)")
    elif m.ratio_noise is not None:
        text += f"; with the sampled noise model χ²/dof = {m.ratio_noise:.2f}"
        if m.verdict(noise=True):
            text += f", still {m.verdict(noise=True)}"
    return [text]


def _variance(x: FloatArray, periodic: tuple[float, float] | None, harmonic: int = 1) -> float:
    if periodic is None:
        return float(np.var(x))
    lo, hi = periodic
    k = 2 * np.pi * harmonic / (hi - lo)
    return float(1.0 - np.abs(np.mean(np.exp(1j * k * x))))


def _contractions(result: SampleResult) -> dict[str, tuple[float, float]]:
    """(contraction, contraction of the doubled angle) of each free parameter (the second NaN
    for a parameter that is not an angle)."""
    space = result.space
    draws = result.draws(thin=None, flat=True)
    q = (np.arange(_GRID) + 0.5) / _GRID
    out = {}
    for name in space.free:
        p = space[name]
        periodic = p.domain if p.periodic else None
        prior_draws = np.asarray(space.priors[name].sample_quantiles(q), dtype=float)
        post_draws = np.asarray(draws[name], dtype=float)
        if isinstance(space.priors[name], LogUniform):  # a scale: its variance in log
            prior_draws, post_draws = np.log(prior_draws), np.log(post_draws)
        pair = []
        for harmonic in (1, 2) if periodic else (1,):
            prior = _variance(prior_draws, periodic, harmonic)
            post = _variance(post_draws, periodic, harmonic)
            pair.append(1.0 - post / prior if prior > 0 else float("nan"))
        out[name] = (pair[0], pair[1] if len(pair) > 1 else float("nan"))
    return out


def parameter_contraction(result: SampleResult, pairs: Mapping[str, tuple[float, float]] | None
                          = None) -> dict[str, float]:
    """1 − Var_post/Var_prior of each free parameter; for an angle the larger of the circular
    contractions of θ and of 2θ, so that two modes half a turn apart (the (β, Ω + π)
    degeneracy of astrometry alone) count as constrained.  ``pairs``: :func:`_contractions`
    already computed."""
    pairs = _contractions(result) if pairs is None else pairs
    return {n: float(np.nanmax(pair)) for n, pair in pairs.items()}


def half_turn_only(result: SampleResult, pairs: Mapping[str, tuple[float, float]] | None = None
                   ) -> tuple[str, ...]:
    """The angles constrained only modulo half a turn: 2θ contracts, θ does not."""
    pairs = _contractions(result) if pairs is None else pairs
    return tuple(n for n, (one, two) in pairs.items()
                 if not one >= CONTRACTION_MIN and two >= CONTRACTION_MIN)


def map_significance(mean: FloatArray, cov: FloatArray, L: int, *, nlat: int = 60,
                     nlon: int = 120) -> float:
    """max over the surface of |mean|/sd of the map less its degree-0 part."""
    m = np.array(mean, dtype=float)
    C = np.array(cov, dtype=float)
    m[0] = 0.0
    C[0, :] = 0.0
    C[:, 0] = 0.0
    lat, lon = lat_lon_grid(nlat, nlon)
    Y = basis(L, lat[:, None], lon[None, :])
    var = np.einsum("ijn,nm,ijm->ij", Y, C, Y, optimize=True)
    mu = np.abs(Y @ m)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(var > 0, mu / np.sqrt(np.clip(var, 0.0, None)), 0.0)
    return float(np.max(z))


def channel_misfit(result: SampleResult, medians: Mapping[str, float]) -> tuple[ChannelMisfit, ...]:
    """:class:`ChannelMisfit` of every channel at the posterior ``medians``."""
    model, space = result.model, result.space
    named = {n: np.asarray([medians[n]]) for n in space.names if n in medians}
    args = {k: float(np.ravel(v)[0]) for k, v in space.arguments(named).items()}
    fit = model.fitted(**args)
    formal = np.sqrt(model.noise_variance)
    out, o = [], 0
    noise = model.noise.active
    for c, kind in zip(model.channels, model.kinds):
        rows = slice(o, o + c.size)
        r = model.y[rows] - fit.prediction[rows]
        out.append(ChannelMisfit(
            c.name, kind.name, c.size, float(c.size - np.sum(fit.leverage[rows])),
            float(np.sum((r / formal[rows]) ** 2)),
            float(np.sum((r / fit.sigma[rows]) ** 2)) if noise else None))
        o += c.size
    return tuple(out)


def diagnose(result: SampleResult, mean: FloatArray, cov: FloatArray,
             medians: Mapping[str, float], spot_lon: FloatArray | None = None) -> Diagnostics:
    """Contraction, the map's significance (from the mixture ``mean``, ``cov``), the misfits and
    the concentration of the draws' darkest-point longitudes ``spot_lon`` (radians)."""
    concentration = 0.0 if spot_lon is None or np.size(spot_lon) == 0 else \
        float(np.abs(np.mean(np.exp(1j * np.asarray(spot_lon, dtype=float)))))
    pairs = _contractions(result)
    return Diagnostics(parameter_contraction(result, pairs),
                       map_significance(mean, cov, result.model.L),
                       channel_misfit(result, medians), result.model.noise.active,
                       half_turn_only(result, pairs), concentration)
