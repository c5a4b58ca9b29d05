r"""Simulation-based calibration (SBC; Talts et al. 2018) of the sampler, as a campaign.

Each simulation draws the parameters θ̃ from the fit's prior (β, log₁₀ λ, κ, and any
other free parameter of the model), the map from the GMRF prior at θ̃
(:func:`bayesmap.gmrf`), and data with noise of a **fixed** σ per channel; then it fits
with :func:`bayesmap.sample` and takes the rank of each θ̃ among ``rank_draws`` posterior
draws, thinned to about one per autocorrelation time and chosen at random.  If the
posterior is right, every rank is uniform on 0..``rank_draws``.

Why the noise is fixed.  The model's likelihood has a known σ.  If σ were set from the
drawn signal (e.g. :func:`bayesmap.observe`'s SNR = ‖μ‖/σ), the data's noise would
depend on θ̃ and the map, and the model's posterior would not be the posterior of that
generative process: SBC would flag a correct sampler.  :func:`fixed_sigma` takes σ from
the signal *expected* under the prior at its median parameters, a number that depends
on the design (L, times) only.

The tasks of a study are :func:`bayesmap.campaign.task.sbc_tasks`; this module holds
the statistics.  Uniformity is tested twice (:func:`uniformity`):

* χ² on the rank histogram in ``bins`` equal bins (p > 0.01 passes);
* the simultaneous 95% band of the ECDF of the fractional ranks (Säilynoja, Bürkner and
  Vehtari 2022), computed by arviz (``arviz.stats.ecdf_utils.ecdf_confidence_band``,
  the same band that ``arviz.plot_ecdf`` draws).

**What a pass means depends on the number of simulations.**  :func:`sbc_power` finds, by
simulating rank sets from a known miscalibrated posterior, the smallest miscalibration the
two tests together catch with 80% probability at that N: intervals too narrow by a factor
k (the fitted posterior's sd is the right one over k; its nominal 90% interval then covers
2Φ(1.645/k) − 1) and a shift of the posterior by δ of its sds.  :func:`verdict` states the
result with N, the bins and those figures, and below :data:`MIN_SIMULATIONS` says that there
are not enough simulations to judge.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _stats

from bayesmap.forward.design import design_matrix
from bayesmap.model.priors import prior_variance

__all__ = ["MIN_SIMULATIONS", "Power", "Uniformity", "ecdf_band", "fixed_sigma", "plot_sbc",
           "rank_bins", "ranks_of_truth", "sbc_power", "summary_lines", "uniformity", "verdict"]

# the default prior's medians (β: cos prior on [0, π/2])
_TYPICAL = {"beta": np.pi / 6, "lam": 1e4, "kappa": 4.5}


def fixed_sigma(L: int, n_epochs: int, *, n_rotations: float = 3.0, period: float = 1.0,
                snr: float = 10.0) -> tuple[float, float, float]:
    """σ of X, Y and flux: the rms signal expected under the prior at its median parameters, over
    ``snr``.

    The expected squared signal of channel h, E‖A_h s‖² = tr(A_h V A_hᵀ), is exact for
    s ~ N(0, V) with V the prior variance at β = π/6, λ = 10⁴, γ = 1, κ = 4.5 (the
    default prior's medians), the l = 0 term left out, on ``n_epochs`` evenly spaced
    epochs over ``n_rotations`` periods.  It depends on the design's size only: every
    simulation of a study has the same σ, whatever its draw and its random epochs.
    """
    t = np.linspace(0.0, n_rotations * period, int(n_epochs), endpoint=False)
    v = prior_variance(L, _TYPICAL["lam"], 1.0, _TYPICAL["kappa"])
    v[0] = 0.0
    n = t.size
    A = design_matrix(L, _TYPICAL["beta"], t, period, 0.0, "astrometry")
    F = design_matrix(L, _TYPICAL["beta"], t, period, 0.0, "photometry")
    rms = [float(np.sqrt(np.sum(M**2 * v) / n)) for M in (A[:n], A[n:], F)]
    return rms[0] / snr, rms[1] / snr, rms[2] / snr


def ranks_of_truth(result: Any, truth: Mapping[str, float], n_draws: int, rng: np.random.Generator
                   ) -> dict[str, int]:
    """Rank of each free parameter's true value among ``n_draws`` thinned posterior draws.

    The chain after burn-in is thinned to one step per ⌈τ_max⌉ (about independent
    draws); ``n_draws`` of them are chosen at random.  Raises ``ValueError`` if fewer
    remain.
    """
    finite = [t for t in result.tau.values() if np.isfinite(t)]
    thin = max(1, int(np.ceil(max(finite)))) if finite else 1
    draws = result.draws(thin=thin * result.thin, flat=True, derived=False)
    total = next(iter(draws.values())).size
    if total < n_draws:
        raise ValueError(f"expected at least {n_draws} thinned draws for the ranks; the chain "
                         f"gives {total} (thin {thin}): run more steps or walkers")
    pick = rng.choice(total, n_draws, replace=False)
    return {n: int(np.sum(draws[n][pick] < truth[n])) for n in result.space.free}


def rank_bins(n_sims: int, n_values: int) -> int:
    """Histogram bins: the most among the divisors of ``n_values`` with ≥ 10 expected counts each
    (≥ 2)."""
    divs = [b for b in range(2, n_values + 1) if n_values % b == 0 and n_sims / b >= 10]
    return max(divs) if divs else 2 if n_values % 2 == 0 else 1


@dataclass(frozen=True)
class Uniformity:
    """The uniformity tests of one parameter's ranks."""

    name: str
    n: int
    bins: int
    counts: tuple[int, ...]
    chi2: float
    p_value: float
    ecdf_inside: bool
    max_excursion: float  # the largest |ECDF − CDF| outside the band (0 if inside)

    @property
    def passed(self) -> bool:
        return self.p_value > 0.01 and self.ecdf_inside


def ecdf_band(n_sims: int, n_values: int, prob: float = 0.95, seed: int = 0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eval points, lower, upper) of the simultaneous ECDF band of ``n_sims`` uniform ranks on
    0..n_values−1.

    Fractional ranks z = rank / n_values; the band is arviz's optimised simultaneous band
    (Säilynoja et al. 2022) at the support points.
    """
    from arviz.stats.ecdf_utils import ecdf_confidence_band

    z = np.arange(n_values) / n_values
    cdf = (np.arange(n_values) + 1.0) / n_values
    lo, hi = ecdf_confidence_band(n_sims, z, cdf, prob=prob, method="optimized", random_state=seed)
    return z, np.asarray(lo), np.asarray(hi)


def uniformity(name: str, ranks: Sequence[int], n_values: int, *, bins: int | None = None,
               prob: float = 0.95) -> Uniformity:
    """χ² of the rank histogram and whether the ECDF lies in the simultaneous band of level
    ``prob`` (95%)."""
    r = np.asarray(ranks, dtype=int)
    if r.size < 2 or r.min() < 0 or r.max() >= n_values:
        raise ValueError(f"expected at least 2 ranks in 0..{n_values - 1}; got {r.size} in "
                         f"[{r.min() if r.size else '-'}, {r.max() if r.size else '-'}]")
    b = rank_bins(r.size, n_values) if bins is None else int(bins)
    counts = np.bincount(r * b // n_values, minlength=b)
    chi2, p = _stats.chisquare(counts)
    _, lo, hi = ecdf_band(r.size, n_values, prob)
    ecdf = np.searchsorted(np.sort(r), np.arange(n_values), side="right") / r.size
    out = np.maximum(lo - ecdf, ecdf - hi)
    return Uniformity(name, int(r.size), b, tuple(int(c) for c in counts), float(chi2), float(p),
                      bool(np.all(out <= 1e-12)), float(max(out.max(), 0.0)))


def plot_sbc(ranks: Mapping[str, Sequence[int]], n_values: int, title: str = "") -> Any:
    """Rank histograms (top, with the 99% band of a uniform count) and ECDF differences with the
    95% band."""
    import arviz as az
    import matplotlib.pyplot as plt

    names = list(ranks)
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 6.4), squeeze=False,
                             layout="constrained")
    for j, name in enumerate(names):
        u = uniformity(name, ranks[name], n_values)
        ax = axes[0, j]
        r = np.asarray(ranks[name])
        edges = np.arange(u.bins + 1) * n_values / u.bins
        lo, hi = _stats.binom.ppf([0.005, 0.995], u.n, 1.0 / u.bins)
        ax.axhspan(lo, hi, color="0.85", label="99% of a uniform bin")
        ax.axhline(u.n / u.bins, color="0.4", lw=1)
        ax.hist(r, bins=edges, color="C0", edgecolor="white")
        ax.set_title(f"{name}: χ² = {u.chi2:.1f} ({u.bins - 1} dof), p = {u.p_value:.3f}",
                     fontsize=10)
        ax.set_xlabel(f"rank of the truth among {n_values - 1} draws")
        ax.set_ylabel("simulations")
        ax.legend(fontsize=8, loc="lower right")
        z, *_ = ecdf_band(u.n, n_values)
        ax2 = axes[1, j]
        az.plot_ecdf(r / n_values, eval_points=z,
                     cdf=lambda x: (np.floor(np.asarray(x) * n_values + 1e-9) + 1) / n_values,
                     difference=True, confidence_bands="optimized", ci_prob=0.95, ax=ax2,
                     random_state=0)
        ax2.set_title(f"ECDF − uniform CDF, 95% band: {'inside' if u.ecdf_inside else 'OUTSIDE'}",
                      fontsize=10)
        ax2.set_xlabel("fractional rank")
    fig.suptitle(title)
    return fig


#: below this many simulations a rank test cannot tell a calibrated posterior from a badly
#: miscalibrated one (fewer than 10 expected counts in each of 2 bins): no verdict is given
MIN_SIMULATIONS = 20
_LEVEL = 0.8  # the detection probability at which the power is quoted
_Z90 = 1.6448536269514722  # the 95% normal quantile: a central 90% interval is ±1.645 sd


@dataclass(frozen=True)
class Power:
    """The smallest miscalibrations detected with probability ``level`` by :func:`uniformity`'s
    tests at ``n`` simulations (``inf``: none within the range searched, k ≤ 100, δ ≤ 10)."""

    n: int
    n_values: int
    bins: int
    level: float
    narrow: float  # intervals too narrow by this factor (posterior sd = right sd / narrow)
    bias: float  # posterior shifted by this many of its sds
    replicates: int

    @property
    def coverage90(self) -> float:
        """Actual coverage of a nominal 90% interval that is ``narrow`` times too narrow."""
        return (float(2 * _stats.norm.cdf(_Z90 / self.narrow) - 1) if np.isfinite(self.narrow)
                else 0.0)

    def describe(self) -> str:
        """E.g. ``N = 200 simulations, 20 bins: detects (80%) intervals ≥ 1.25× too narrow (90%
        intervals covering ≤ 81%) or a shift ≥ 0.35 sd``."""
        head = f"N = {self.n} simulations, {self.bins} bins"
        if not np.isfinite(self.narrow):
            narrow = "cannot detect intervals even 100× too narrow"
        else:
            narrow = (f"detects ({self.level:.0%} power) intervals ≥ {self.narrow:.2g}× too narrow "
                      f"(90% intervals covering ≤ {self.coverage90:.0%})")
        bias = (f"a shift ≥ {self.bias:.2g} posterior sd" if np.isfinite(self.bias)
                else "no shift up to 10 sd")
        return f"{head}: {narrow} or {bias}; smaller miscalibration can go unseen"


def _detected(ranks: np.ndarray, n_values: int, bins: int, lo: np.ndarray,
              hi: np.ndarray) -> np.ndarray:
    """Per replicate (row of ``ranks``): does :func:`uniformity` fail (χ² p ≤ 0.01 or the ECDF
    leaves the band)?"""
    reps, n = ranks.shape
    offset = np.arange(reps)[:, None]
    per_value = np.bincount((ranks + offset * n_values).ravel(),
                            minlength=reps * n_values).reshape(reps, n_values)
    counts = per_value.reshape(reps, bins, n_values // bins).sum(axis=2) if (
        n_values % bins == 0) else np.bincount(
        (ranks * bins // n_values + offset * bins).ravel(), minlength=reps * bins
    ).reshape(reps, bins)
    expect = n / bins
    chi2 = ((counts - expect) ** 2 / expect).sum(axis=1)
    p = _stats.chi2.sf(chi2, bins - 1)
    ecdf = np.cumsum(per_value, axis=1) / n
    outside = np.any((lo - ecdf > 1e-12) | (ecdf - hi > 1e-12), axis=1)
    return ~(p > 0.01) | outside  # as Uniformity.passed (a NaN p fails)


def sbc_power(n: int, n_values: int, *, bins: int | None = None, level: float = _LEVEL,
              replicates: int = 400, seed: int = 0) -> Power:
    """The smallest miscalibrations :func:`uniformity` detects with probability ``level`` at ``n``
    simulations of ``n_values`` possible ranks (module notes).

    Each replicate draws ``n`` truths z ~ N(0, 1) in units of the right posterior's sd and
    the rank of each among ``n_values`` − 1 draws of a wrong posterior: N(0, 1/k²) (too
    narrow by k) or N(δ, 1) (shifted), i.e. rank ~ Binomial(n_values − 1, Φ(k z)) or
    Binomial(n_values − 1, Φ(z − δ)).  The same random numbers serve every k and δ, and a
    bisection finds where the fraction of replicates failing the tests reaches ``level``.
    """
    n, n_values = int(n), int(n_values)
    b = rank_bins(n, n_values) if bins is None else int(bins)
    _, lo, hi = ecdf_band(n, n_values)
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((replicates, n))
    w = rng.uniform(size=(replicates, n))
    draws = n_values - 1

    def rate(u: np.ndarray) -> float:
        ranks = _stats.binom.ppf(w, draws, np.clip(u, 0.0, 1.0)).astype(int)
        return float(np.mean(_detected(np.clip(ranks, 0, draws), n_values, b, lo, hi)))

    def smallest(make: Any, top: float, bottom: float, log: bool) -> float:
        if rate(make(top)) < level:
            return float("inf")
        a, c = bottom, top
        for _ in range(14):
            mid = float(np.sqrt(a * c)) if log else 0.5 * (a + c)
            if rate(make(mid)) >= level:
                c = mid
            else:
                a = mid
        return c

    narrow = smallest(lambda k: _stats.norm.cdf(k * z), 100.0, 1.0, True)
    bias = smallest(lambda d: _stats.norm.cdf(z - d), 10.0, 0.0, False)
    return Power(n, n_values, b, level, narrow, bias, replicates)


def verdict(u: Uniformity, power: Power | None = None) -> str:
    """The SBC statement for one parameter, always with its number of simulations and power.

    ``"not enough simulations to judge (N = 6 < 20)"`` below :data:`MIN_SIMULATIONS`;
    ``"NO: miscalibrated (...)"`` when a test fails; else ``"no miscalibration detected
    (N = ..., detects ...)"`` with :meth:`Power.describe`.
    """
    if u.n < MIN_SIMULATIONS or u.bins < 2:
        tail = f"; {power.describe()}" if power is not None else ""
        return (f"not enough simulations to judge (N = {u.n}, {u.bins} bins; a verdict "
                f"needs N ≥ {MIN_SIMULATIONS} and 2 bins or more){tail}")
    what = power.describe() if power is not None else f"N = {u.n} simulations, {u.bins} bins"
    if not u.passed:
        where = "inside" if u.ecdf_inside else "outside"
        return f"NO: miscalibrated (χ² p = {u.p_value:.3g}, ECDF {where} the band; {what})"
    return f"no miscalibration detected ({what})"


def summary_lines(ranks: Mapping[str, Sequence[int]], n_values: int,
                  powers: dict[tuple[int, int], Power] | None = None) -> list[str]:
    """One line per parameter, ``name: verdict`` (:func:`verdict`, with :func:`sbc_power` when the
    ranks allow a test); a single line if fewer than 2 simulations have finished.

    ``powers`` caches :func:`sbc_power` by (simulations, bins) and is filled here.
    """
    n = min((len(r) for r in ranks.values()), default=0)
    if n < 2:
        plural = "s" if n != 1 else ""
        line = (f"SBC: {n} finished simulation{plural}: not enough simulations to judge "
                f"(a verdict needs N ≥ {MIN_SIMULATIONS})")
        return [line]
    powers = {} if powers is None else powers
    lines = []
    for name, r in ranks.items():
        u = uniformity(name, r, n_values)
        if u.bins >= 2 and (u.n, u.bins) not in powers:
            powers[u.n, u.bins] = sbc_power(u.n, n_values, bins=u.bins)
        lines.append(f"{name}: {verdict(u, powers.get((u.n, u.bins)))}")
    return lines
