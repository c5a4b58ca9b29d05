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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _stats

from bayesmap.forward.design import design_matrix
from bayesmap.model.priors import prior_variance

__all__ = ["Uniformity", "ecdf_band", "fixed_sigma", "plot_sbc", "rank_bins", "ranks_of_truth",
           "uniformity"]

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
