"""A run's report: ``posterior.nc``, PNG figures and one self-contained ``report.html``.

:func:`write_report` saves the run file (through :mod:`bayesmap.inference.results`, atomically)
and renders from it; :func:`render_report` re-renders from ``posterior.nc`` alone, so
the two give the same report.  The numbers come from :func:`bayesmap.output.summaries.summarize`
and the figures from :mod:`bayesmap.output.plots`; this module only formats them, into the
template ``templates/report.html`` (``string.Template``).

The HTML embeds the figures as base64 data URIs and uses no scripts or external files.
Everything is rendered in memory first; then ``posterior.nc``, the PNGs and
``report.html`` are each written to a temporary file and renamed.  An interrupt while
rendering leaves the previous files untouched, and none is ever left half-written.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
import platform
import re
import string
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bayesmap._version import __version__
from bayesmap.inference import results
from bayesmap.inference.nested import DETECTION_LOG_BF
from bayesmap.inference.results import SampleResult
from bayesmap.inference.sampling import DEFAULT_TEMPERING
from bayesmap.output.html import figure_png, html_table
from bayesmap.output.planets import JUPITER_MASS
from bayesmap.output.plots import (
    plot_corner,
    plot_data_fit,
    plot_disc_views,
    plot_evidence,
    plot_map_posterior,
)
from bayesmap.output.skyplots import plot_along_scan_residuals, plot_sky_orientation
from bayesmap.output.summaries import (
    MapPosterior,
    RunSummary,
    map_posterior,
    significant_digits,
    summarize,
)
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.files import atomic_write
from bayesmap.util.types import PathLike

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DIAGNOSTICS_FILE", "POSTERIOR_FILE", "REPORT_FILE", "render_report", "write_report"]

POSTERIOR_FILE = "posterior.nc"
REPORT_FILE = "report.html"
#: What the data constrain and how well they fit (:mod:`bayesmap.output.diagnostics`), as JSON.
DIAGNOSTICS_FILE = "diagnostics.json"
FIGURES = ("maps", "disc", "corner", "data_fit", "evidence")
_DPI = 100


def _template() -> string.Template:
    return string.Template(
        resources.files("bayesmap.output").joinpath("templates/report.html").read_text("utf-8"))


def _versions() -> dict[str, str]:
    import arviz
    import emcee
    import scipy

    return {"bayesmap": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "emcee": emcee.__version__, "arviz": arviz.__version__,
            "python": platform.python_version()}


# ------------------------------------------------------------------------------ figures
def _figures(res: SampleResult, summ: RunSummary, truth: Mapping[str, Any],
             planets: Mapping[int, Mapping[str, Any]], found: Sequence[Any]) -> dict[str, bytes]:
    coeffs = None if truth.get("coeffs") is None else np.asarray(truth["coeffs"], dtype=float)
    if coeffs is not None and coeffs.size != res.model.n_coeffs:
        coeffs = None  # a truth at another degree cannot be drawn on this grid
    med = summ.medians
    others: dict[str, Any] = {p.argument: float(p.to_argument(np.asarray(med[p.name])))
                              for p in res.space.parameters if p.name != "beta"}
    truths = {k: float(v) for k, v in truth.items() if isinstance(v, (int, float))}
    vague = summ.diagnostics is not None and summ.diagnostics.map_prior_dominated
    makers: dict[str, Callable[[], Figure | None]] = {
        "maps": lambda: plot_map_posterior(summ.map, truth=coeffs, prior_dominated=vague),
        "disc": lambda: plot_disc_views(summ.map, med["beta"], truth=coeffs,
                                        prior_dominated=vague),
        "corner": lambda: plot_corner(res, truths=truths or None),
        "data_fit": lambda: plot_data_fit(res, map_post=summ.map, n_draws=100, seed=res.seed),
        "evidence": lambda: plot_evidence(res.model,
                                          np.linspace(-np.pi / 2 if res.model.sky else 0.0,
                                                      np.pi / 2, 181),
                                          truth=truths.get("beta"), **others),
    }
    if res.model.sky:  # sky orientation and along-scan residuals
        d = res.draws(flat=True)
        makers["sky"] = lambda: plot_sky_orientation(d["beta"], d["position_angle"])
        if summ.nuisances is not None and any(c.frame == "sky" for c in res.model.channels):
            nmean = np.array([summ.nuisances[n][0] for n in res.model.nuisances.names])
            makers["along_scan"] = lambda: plot_along_scan_residuals(res, nmean, map_post=summ.map,
                                                                     seed=res.seed)
    if planets:
        from bayesmap.output import planetplots

        fits = planetplots.orbit_fit(res)
        makers.update(periodogram=lambda: planetplots.plot_periodograms(list(found)),
                      orbit_sky=lambda: planetplots.plot_orbit_sky(fits),
                      orbit_folded=lambda: planetplots.plot_orbit_folded(fits),
                      orbit_corner=lambda: planetplots.plot_orbit_corner(planets))
    figures = {name: make() for name, make in makers.items()}
    return {name: figure_png(fig, dpi=_DPI) for name, fig in figures.items() if fig is not None}


# ------------------------------------------------------------------------------ html
_SPOT_NOTE = (
    '<p class="small">Median and 90% interval, over the stored posterior samples, of the '
    "spot position of each sample's exact coefficient draw: the darkest point of the "
    "sample's conditional mean map (searched over the latitudes ever visible at its β), "
    "moved by one Newton step of the draw's map, so that the interval holds the map's own "
    "conditional uncertainty as well as what the inclination and the hyperparameters "
    "contribute (longitude is circular, unwrapped about its circular mean). The last "
    "column is the darkest point of the mixture posterior-mean map.</p>")


def _fmt_by_sd(x: Any, sd: Any) -> str:
    """``x`` to the decimal place of the second significant digit of ``sd`` (3.0724 ± 0.021)."""
    try:
        v, s = float(x), float(sd)
    except (TypeError, ValueError):
        return _fmt(x)
    if not np.isfinite(v):
        return "—"
    if not (np.isfinite(s) and s > 0) or abs(v) >= 1e7 or (v != 0 and abs(v) < 1e-4 and s < 1e-4):
        return _fmt(v, max(3, significant_digits(v, s)) if np.isfinite(s) and s > 0 else 4)
    decimals = int(max(0, 1 - np.floor(np.log10(s))))
    if v != 0:  # and never fewer than two significant digits of the value (λ's 5% of 1e-3)
        decimals = max(decimals, int(1 - np.floor(np.log10(abs(v)))))
    return f"{v:.{min(decimals, 12)}f}"


def _fmt_sd(sd: Any) -> str:
    """An sd to two significant digits, without an exponent between 1e-4 and 1e7 (Ω's sd of
    104° is "100", not "1e+02")."""
    try:
        s = float(sd)
    except (TypeError, ValueError):
        return _fmt(sd)
    if not np.isfinite(s) or s <= 0 or s >= 1e7 or s < 1e-4:
        return _fmt(s, 2)
    r = float(f"{s:.2g}")
    return f"{r:.{max(0, 1 - int(np.floor(np.log10(r))))}f}"


def _short_floats(text: str) -> str:
    """Long decimals in a text (a prior's bounds, 1.5707963267948966) to four digits."""
    return re.sub(r"-?\d+\.\d{5,}(?:e[+-]?\d+)?", lambda m: f"{float(m.group()):.4g}", text)


def _constraint_text(name: str, summ: RunSummary) -> str:
    d = summ.diagnostics
    if d is None or name not in d.contraction:
        return "—"
    c = d.contraction[name]
    words = "prior-dominated" if name in d.prior_dominated else "data"
    return f"{words} ({max(c, 0.0):.0%})" if np.isfinite(c) else words


def _nowrap(cell: str) -> str:
    return f'<span style="white-space:nowrap">{cell}</span>'


def _unit_of(name: str, res: SampleResult) -> str:
    """The unit of a linear nuisance: that of the rows it moves (per Julian year for proper
    motions)."""
    m = res.model
    col = m.nuisances.columns[:, m.nuisances.names.index(name)]
    edges = np.cumsum([0] + [c.size for c in m.channels])
    units = {m.unit_of(kind) for i, kind in enumerate(m.kinds)
             if np.any(col[edges[i]:edges[i + 1]] != 0)}
    unit = units.pop() if len(units) == 1 else "mixed"
    return f"{unit}/yr" if name.startswith("pm") else unit


def _misfit_table(summ: RunSummary) -> str:
    d = summ.diagnostics
    if d is None or not d.misfit:
        return ""
    noise = d.noise_model
    head = ["channel", "kind", "values", "dof", "χ²/dof (formal σ)"] + \
        (["χ²/dof (noise model)"] if noise else []) + ["verdict"]
    rows = []
    for m in d.misfit:
        verdict = m.verdict() or "consistent"
        if noise:
            verdict = f"formal σ: {verdict}; noise model: {m.verdict(noise=True) or 'consistent'}"
        rows.append([html.escape(m.channel), html.escape(m.kind), str(m.n), f"{m.dof:.1f}",
                     f"{m.ratio:.3f}"] + ([f"{m.ratio_noise:.3f}"] if noise else [])
                    + [html.escape(verdict)])
    return html_table(head, rows)


_PLANET_ROWS = (("orbital_period", "orbital period P [d]"), ("eccentricity", "eccentricity e"),
                ("a0_mas", "photocentre semi-major axis a₀ [mas]"),
                ("inclination_deg", "orbital inclination i [deg]"),
                ("node_deg", "ascending node Ω_orb [deg] (mod 180°)"),
                ("periastron_deg", "argument of periastron ω [deg]"),
                ("mass_mjup", "mass [M_Jup]"), ("mass_mearth", "mass [M_Earth]"),
                ("semi_amplitude", "RV semi-amplitude K [m/s]"),
                ("periastron_rv_deg", "argument of periastron ω from the RV [deg]"),
                ("msini_mjup", "minimum mass m sin i [M_Jup]"),
                ("msini_mearth", "minimum mass m sin i [M_Earth]"),
                ("mass_rv_mjup", "mass from K and i_orb [M_Jup]"),
                ("periastron_difference_deg", "ω(RV) − ω(astrometry) [deg] (mod 180°)"),
                ("semi_amplitude_astrometric", "K implied by a₀, i_orb, ϖ [m/s]"),
                ("semi_amplitude_ratio", "K / K implied by astrometry"))


_ASTROMETRIC_PLANET_NOTE = (
    " The Thiele–Innes constants become Campbell elements. Their Gaussian prior favours "
    "edge-on orbits (p(a₀, cos i) ∝ a₀³(1 − cos²i) exp[−a₀²(1 + cos²i)/2s²]); the last column "
    "reweights the masses to an isotropic orientation with a log-uniform mass "
    "(0.1 M_Earth to 0.08 M☉).")
_RV_PLANET_NOTE = (
    " On RV, (K cos ω, K sin ω) are drawn with the rest, under N(0, s²) each (K Rayleigh, ω "
    "uniform); m sin i solves the spectroscopic mass function with sin i = 1 (the true mass is "
    "at least this). With astrometry too, the two channels keep separate constants and are "
    "compared, not tied (a tie is nonlinear in the marginalised parallax): ω(RV) − "
    "ω(astrometry) near 0 (mod 180°) and K over the K implied by a₀, i_orb and ϖ near 1 mean "
    "one orbit explains both; the mass from K and i_orb needs no parallax.")


def _planet_notes(res: SampleResult, summ: RunSummary, indices: list[int],
                  bayes_factor: Mapping[str, Any] | None) -> list[str]:
    """What the Planets table must be read with: detection, convergence, tempering."""
    from bayesmap.output.planets import orbits_of

    d = summ.diagnostics
    notes = []
    draws = res.draws(flat=True)
    astrometric = any(o.astrometry for o in orbits_of(res))
    allowed = ("so a₀ and the mass below say how large an orbit the data allow, not that one "
               "exists (a Gaussian on the Thiele–Innes constants keeps a₀ > 0, p(a₀) ∝ a₀³ "
               "near zero, with or without a planet)." if astrometric else
               "so K and m sin i below say how large an orbit the data allow, not that one "
               "exists (a Gaussian on (K cos ω, K sin ω) keeps K > 0, p(K) ∝ K near zero, "
               "with or without a planet).")
    b = bayes_factor
    for k in indices:
        name = "orbital_period" + ("" if k == 1 else f"_{k}")
        lo, hi = np.percentile(draws[name], [5, 95])
        vague = d is not None and name in d.prior_dominated
        if vague or hi > 2 * lo:
            why = "its period is prior-dominated" if vague else \
                f"its period's 90% interval spans a factor {hi / lo:.0f} ({lo:.3g}–{hi:.3g} d)"
            notes.append(f"Planet {k}: not detected: {why}, so no orbit was found; " + allowed)
        elif b and b["log_bf"] < DETECTION_LOG_BF:
            notes.append(f"Planet {k}: not detected: its period is narrow ({lo:.4g}–{hi:.4g} d), "
                         f"but ln B = {b['log_bf']:.2f} < {DETECTION_LOG_BF:g}: the posterior "
                         "given a planet always finds the data's best peak, noise or not; "
                         + allowed)
        elif b:
            notes.append(f"Planet {k}: detected: its period is narrow ({lo:.4g}–{hi:.4g} d) and "
                         f"ln B = {b['log_bf']:.2f} ≥ {DETECTION_LOG_BF:g}"
                         + (f" (of the likelihood tempered at T = {b['tempering']:g})"
                            if b["tempering"] != 1 else "") + ".")
        else:
            notes.append(f"Planet {k}: detection not assessed: its period is narrow "
                         f"({lo:.4g}–{hi:.4g} d), but the posterior given a planet finds the "
                         "data's best peak whether or not it is a planet's; the Bayes factor "
                         "(bayesmap fit --bayes-factor) says which.")
    if b:
        notes.append(f"Bayes factor of the planet(s) against none, the map marginalised in both: "
                     f"ln B = {b['log_bf']:.2f} ± {b['log_bf_err']:.2f} ({b['verdict']}; "
                     f"{b['method']}"
                     + (f"; both evidences of the tempered likelihood, T = {b['tempering']:g}"
                        if b["tempering"] != 1 else "")
                     + f"). A planet is called detected at ln B ≥ {DETECTION_LOG_BF:g}.")
    else:
        notes.append("No Bayes factor of planet against none was computed (bayesmap fit "
                     "--bayes-factor, or bayesmap.inference.nested): every row is conditional "
                     "on the planets existing.")
    acc = float(np.nanmean(res.acceptance))
    stuck = [n for n, t in res.tau.items() if not np.isfinite(t)]
    if acc < 0.05 or stuck:
        notes.append(f"The chain has not converged (mean acceptance {acc:.1%}"
                     + (f"; τ undefined for {', '.join(stuck)}" if stuck else "") + "). "
                     + ("With several planets their labels can switch between modes: give "
                        "each a narrow period prior about its mode in the table below and run "
                        "longer." if len(indices) > 1 else
                        "Run longer, or give the period a narrow prior about a mode below."))
    if res.tempering != 1:
        notes.append(f"P, e and M₀ are from the tempered posterior (T = {res.tempering:g}), which "
                     "widens their intervals; the orbit's constants, and so its size, angles and "
                     "masses, are exact conditional draws at those values. --tempering 1 gives "
                     "the exact posterior"
                     + ("; in the planets-in-the-jitter study (docs) T = 4 made the masses' "
                        "intervals cover only 0.65–0.80, T = 1 0.84–0.96." if astrometric
                        else "."))
    if astrometric:
        notes.append("Read the masses of the last column: in the planets-in-the-jitter study "
                     "(docs) the Gaussian Thiele–Innes prior (its sd 3× a₀) biased a₀ and the "
                     "mass up and its 90% intervals covered 0.64–0.74 of the injections, the "
                     "isotropic reweighting's 0.84–0.96.")
        notes.append("Masses assume a dark companion: one above ~0.08 M☉ would shine, and move "
                     "the photocentre less than the star.")
    return notes


def _planets_section(res: SampleResult, summ: RunSummary,
                     draws: Mapping[int, Mapping[str, Any]],
                     modes: Mapping[int, list[dict[str, Any]]],
                     bayes_factor: Mapping[str, Any] | None, fields: Mapping[str, str]) -> str:
    """The planets' Campbell elements and masses, from their ``draws``
    (:func:`bayesmap.output.planets.planet_posterior`), the periodogram's ``modes``, the
    Bayes factor if computed, and the orbit figures."""
    from bayesmap.output.planets import orbits_of

    orbits = orbits_of(res)
    if not orbits:
        return ""
    rows = []
    for orbit in orbits:
        d = draws[orbit.index]
        for key, label in _PLANET_ROWS:
            if key not in d:
                continue
            v = np.asarray(d[key], dtype=float)
            v = v[np.isfinite(v)]
            if not v.size:
                continue
            lo, med, hi = np.percentile(v, [5, 50, 95])
            sd = float(np.std(v))
            iso = ""
            if key.startswith("mass") and "weight_isotropic" in d:
                w = np.asarray(d["weight_isotropic"])
                ok = np.isfinite(d[key])
                if w[ok].sum() > 0:
                    order = np.argsort(np.asarray(d[key])[ok])
                    cdf = np.cumsum(w[ok][order]) / w[ok].sum()
                    iso = _fmt_by_sd(float(np.asarray(d[key])[ok][order][np.searchsorted(
                        cdf, 0.5)]), sd)
            rows.append([str(orbit.index), html.escape(label), _fmt_by_sd(med, sd),
                         _fmt_by_sd(lo, sd), _fmt_by_sd(hi, sd), iso or "—"])
    ms = orbits[0].stellar_mass
    notes = "".join(f"<li>{html.escape(t)}</li>"
                    for t in _planet_notes(res, summ, [o.index for o in orbits], bayes_factor))
    mode_rows = [[str(k), _fmt(m["period"], 5), f"{m['eccentricity']:.2f}", f"{m['height']:.1f}",
                  f"{m['share']:.0%}",
                  (" – ".join(_fmt(v / JUPITER_MASS, 3) for v in (m["mass"][0], m["mass"][2]))
                   + f" (median {_fmt(m['mass'][1] / JUPITER_MASS, 3)})") if "mass" in m else "—"]
                 for k, rows in modes.items() for m in rows]

    def img(name: str, alt: str) -> str:
        key = f"fig_{name}"
        return (f'<img alt="{alt}" src="data:image/png;base64,{fields[key]}">'
                if key in fields else "")
    return ("<h2>Planets</h2>" + f'<div class="warn"><ul>{notes}</ul></div>'
            + html_table(["planet", "quantity", "median", "5%", "95%",
                          "median, isotropic prior (masses)"], rows, left=(0, 1))
            + '<p class="small">From each kept draw: an exact joint draw of the nuisances and '
            "the orbit's constants from their conditional Gaussian; masses from the full mass "
            f"function with M★ ~ N({ms[0]:g}, {ms[1]:g}) M☉."
            + (_ASTROMETRIC_PLANET_NOTE if any(o.astrometry for o in orbits) else "")
            + (_RV_PLANET_NOTE if any(o.radial_velocity for o in orbits) else "")
            + "</p><h3>Where the period may be</h3>" + img("periodogram", "evidence periodogram")
            + html_table(["planet", "mode P [d]", "e", "ln Z above the median", "posterior share",
                          "mass 90% [M_Jup] in the mode"], mode_rows)
            + '<p class="small">The circular evidence periodogram (the map, the nuisances and '
            "the orbit's constants marginalised) at the run's most probable sample, each "
            "peak refined in (P, e, M₀); the sampler's walkers started in the modes. A mode's "
            "share is the fraction of the posterior's draws within three grid steps of it in "
            "frequency; its mass interval is from those draws alone.</p>"
            + "<h3>The orbit</h3>" + img("orbit_sky", "orbit on the sky")
            + img("orbit_folded", "the orbit-only data folded on the orbital period")
            + '<p class="small">At the most probable sample: the conditional mean orbit, and '
            "each row less the map, the nuisances and the other orbits (on the sky: a segment "
            "along the row's scan direction from the orbit's position at its epoch).</p>"
            + img("orbit_corner", "corner plot of P, e and mass"))


def _constraint_section(summ: RunSummary) -> str:
    d = summ.diagnostics
    if d is None:
        return ""
    e = html.escape
    statements = d.statements()
    lines = "".join(f"<li>{e(t)}</li>" for t in statements)
    body = (f'<div class="warn"><ul>{lines}</ul></div>' if statements else
            '<p>Every sampled parameter and the map are constrained by the data, and every '
            "channel fits its noise.</p>")
    return (body + _misfit_table(summ)
            + '<p class="small">Prior-dominated: for a parameter, the data removed less than half '
            "of its prior variance (the % is 1 − posterior variance / prior variance, circular for "
            "an angle); for the map, nowhere on the surface does the posterior mean (less the "
            "mean intensity) stand 3 posterior sd from zero, and the darkest point's longitude "
            "is not located (circular concentration below 0.5). χ²/dof: the residuals of the "
            "posterior-mean model (map, nuisances and components at the posterior medians) in "
            "units of σ, per channel, with dof = values − the rows' leverage; a verdict is a χ² "
            "beyond the 0.1% tails of its χ² distribution. (The data-fit figure's χ²/N is that "
            "of the median predictive draw over all N values, so it differs a little.)</p>")


def _fmt(x: Any, nd: int = 4) -> str:
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return html.escape(str(x))
    return f"{v:.{nd}g}" if np.isfinite(v) else "—"


def _kv_table(rows: list[tuple[str, str]]) -> str:
    return "<table>" + "".join(f'<tr><th class="l">{k}</th><td class="l">{v}</td></tr>'
                               for k, v in rows) + "</table>"


def _truth_of(name: str, res: SampleResult, truth: Mapping[str, Any]) -> float | None:
    """The true value of a table row: given directly, or derived from its parameter's truth."""
    if isinstance(truth.get(name), (int, float)):
        return float(truth[name])
    src = res.space[res.space.source(name)]
    base = truth.get(src.name)
    if not isinstance(base, (int, float)) and isinstance(truth.get(src.argument), (int, float)):
        base = float(src.from_argument(np.asarray(float(truth[src.argument]))))
    if not isinstance(base, (int, float)):
        return None
    return float(res.space.derived({p.name: np.asarray(float(base))
                                    for p in res.space.parameters})[name])


def _part_text(config: Mapping[str, Any]) -> str:
    """A model part as its kind and settings, e.g. ``gmrf (mean_variance = 12.57)``."""
    settings = ", ".join(f"{k} = {_fmt(v) if isinstance(v, float) else v}"
                         for k, v in config.items() if k != "kind")
    return f"{config.get('kind', '?')} ({settings})" if settings else str(config.get("kind", "?"))


def _tempering_text(T: float) -> str:
    """The set-up table's tempering entry."""
    if T == 1:
        return "1 (the exact posterior)"
    if T == DEFAULT_TEMPERING:
        return f"{T:g} (evidence^(1/T); the default, calibrated on spotted stars)"
    return f"{T:g} (evidence^(1/T); not the calibrated default {DEFAULT_TEMPERING:g})"


def _html(res: SampleResult, summ: RunSummary, images: Mapping[str, bytes],
          truth: Mapping[str, Any], prov: Mapping[str, Any],
          planets: Mapping[int, Mapping[str, Any]], modes: Mapping[int, list[dict[str, Any]]],
          bayes_factor: Mapping[str, Any] | None) -> str:
    e = html.escape
    t = summ.table
    truths = {name: _truth_of(name, res, truth) for name in t.index}
    key = ""
    diag = summ.diagnostics
    if "inc_deg" in t.index:
        r = t.loc["inc_deg"]
        key = (f"Inclination <b>i = {r['median']:.1f}°</b> "
               f"(90% interval {r['q5']:.1f}°–{r['q95']:.1f}°)")
        if diag is not None and "beta" in diag.prior_dominated:
            key = ("Inclination: <b>prior-dominated</b>, the data do not constrain it (posterior "
                   f"median {r['median']:.1f}°, 90% interval {r['q5']:.1f}°–{r['q95']:.1f}°, "
                   "about the prior's)")
        if truths["inc_deg"] is not None:
            key += f"; truth {truths['inc_deg']:.1f}°"
    else:
        key = f"β fixed at {res.fixed.get('beta', float('nan')):.4g} rad"
    has_truth = any(v is not None for v in truths.values())
    head = ["parameter", "median", "5%", "95%", "mean", "sd", "constrained by",
            "τ (emcee, steps)", "ESS (emcee)", "ESS (arviz bulk)"]
    head += ["truth"] if has_truth else []
    rows = [[e(res.space.text(n)), _fmt_by_sd(r["median"], r["sd"]),
             _fmt_by_sd(r["q5"], r["sd"]), _fmt_by_sd(r["q95"], r["sd"]),
             _fmt_by_sd(r["mean"], r["sd"]), _fmt_sd(r["sd"]),
             _nowrap(e(_constraint_text(res.space.source(n), summ))),
             _fmt(r["tau_emcee"], 3), _fmt(r["ess_emcee"], 4), _fmt(r.get("ess_bulk"), 4)]
            + ([_fmt(truths[n])] if has_truth else []) for n, r in t.iterrows()]
    st = truth.get("spot_lat_deg"), truth.get("spot_lon_deg")
    show_t = any(v is not None for v in st)
    spot_rows = [[e(lbl), f"{m:.1f}", f"{lo:.1f}", f"{hi:.1f}", f"{pm:.1f}"]
                 + ([_fmt(tv, 3)] if show_t else [])
                 for (lbl, (m, lo, hi)), pm, tv in zip(
                     (("latitude [deg]", summ.spot["spot_lat_deg"]),
                      ("longitude [deg]", summ.spot["spot_lon_deg"])),
                     summ.spot_mean_map, st)]
    spot_head = (["darkest point", "median", "5%", "95%", "of the mean map"]
                 + (["truth"] if show_t else []))
    m = res.model
    chans = ", ".join(f"{c.name} ({c.size} epochs, median σ = {np.median(c.sigma):.3g} "
                      f"{m.unit_of(k)})"
                      for c, k in zip(m.channels, m.kinds))
    priors = _short_floats("; ".join(f"{n}: {res.space.priors[n]}" for n in res.free))
    time_unit = " d" if any(c.kind == "along_scan" for c in m.channels) else \
        " (units of the times)"
    if any(n in res.free for n in ("u1", "u2")):  # the model's support restricts (u1, u2) jointly
        priors += ("; (u1, u2) restricted to the physical triangle u1 ≥ 0, u1 + u2 ≤ 1, "
                   "u1 + 2 u2 ≥ 0"
                   if m.n_limb == 2 else "; u1 in [0, 1]")
    setup = [("degree L", str(m.L)), ("period P", _fmt(m.period) + time_unit),
             ("t0", _fmt(m.t0) + time_unit),
             ("channels", e(chans)),
             ("map prior", e(_part_text(m.prior.config()))),
             ("linear components", e(_short_floats("; ".join(_part_text(c.config())
                                                             for c in m.components)) or "none")),
             ("free parameters and priors", e(priors)),
             ("fixed", e(", ".join(f"{k} = {v:.4g}" for k, v in res.fixed.items()) or "none")),
             ("walkers × steps",
              f"{res.nwalkers} × {res.nsteps} (burn-in {res.burn}, stored thin {res.thin})"),
             ("moves", e(res.moves)), ("mean acceptance", _fmt(np.nanmean(res.acceptance), 3)),
             ("tempering T", e(_tempering_text(res.tempering))),
             ("seed", str(res.seed))]
    info = [("command", e(str(prov.get("command") or "(not recorded)"))),
            ("run date", e(str(prov.get("created") or ""))),
            ("rendered", _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")),
            ("file", e(str(prov["file"])))]
    ver_rows = [[e(k), e(str(prov["versions"].get(k, "—"))), e(v)] for k, v in _versions().items()]
    fields = {f"fig_{k}": base64.b64encode(v).decode("ascii") for k, v in images.items()}
    sky = ""
    if "sky" in images:
        vague = diag is not None and "position_angle" in diag.prior_dominated
        half = diag is not None and "position_angle" in diag.half_turn
        sky += ('<h2>Sky orientation</h2><p class="small">Position angle Ω of the projected '
                "spin axis, north through east; β &lt; 0 turns the south pole toward us."
                + (" <b>Ω is prior-dominated</b>: the red line is the median of a posterior "
                   "that is its prior, not a measured orientation." if vague else "")
                + (" <b>Ω is constrained only modulo 180°</b>: its two modes half a turn apart "
                   "are one axis seen with a dark spot or a bright one." if half else "")
                + "</p>"
                f'<img alt="spin axis on the sky" src="data:image/png;base64,{fields["fig_sky"]}">')
    if summ.nuisances:
        rows_n = [[e(n), e(_unit_of(n, res)), _fmt_by_sd(m, sd), _fmt_sd(sd), _fmt_by_sd(lo, sd),
                   _fmt_by_sd(hi, sd)] for n, (m, sd, lo, hi) in summ.nuisances.items()]
        sky += ("<h2>Linear nuisances</h2>"
                + html_table(["nuisance", "unit", "mean", "sd", "5%", "95%"], rows_n)
                + '<p class="small">Marginalised analytically with the map; the mixture over the '
                "posterior samples of each one's conditional Gaussian. Offsets and parallax in the "
                "data's unit (mas for Gaia), proper motions per Julian year.</p>")
    sky += _planets_section(res, summ, planets, modes, bayes_factor, fields)
    if "along_scan" in images:
        sky += ('<h2>Along-scan residuals</h2>'
                '<img alt="along-scan data and residuals against time" '
                f'src="data:image/png;base64,{fields["fig_along_scan"]}">')
    fields["sky_sections"] = sky
    fields["evidence_note"] = "" if res.tempering == 1 else e(
        " The log evidence (blue) is the evidence itself; the sampler used it to the power 1/T, "
        f"T = {res.tempering:g}.")
    fields["data_fit_section"] = (
        '<img alt="data with posterior predictive bands" src="data:image/png;base64,'
        f'{fields["fig_data_fit"]}">' if "fig_data_fit" in fields else
        '<p class="small">Along-scan data only: see "Along-scan residuals".</p>')
    warn = " ".join(f"The model warns: {n}." for n in res.model.notes)
    warn += " " + (summ.short_chain or "")
    if res.model.sky and "flux" not in res.model.used_channels:
        warn += (" Astrometry alone cannot tell a dark spot at position angle Ω from a bright "
                 "one at Ω + π (the abscissae are identical), so the mean map averages the two "
                 "and Ω may show two modes 180° apart: add photometry to fix the sign.")
    blind = [name for name, has in (
        ("astrometry", any(k.astrometric for k in res.model.kinds)),
        ("RVs", any(k.name == "rv" for k in res.model.kinds)
         and "flux_mu" not in res.model.used_channels)) if has]
    if "flux" not in res.model.used_channels and blind:
        warn += (f" Without photometry, {' and '.join(blind)} do not see the mean intensity "
                 "(degree 0): the maps' overall level is the prior's (zero), and only the "
                 "variations across the surface come from the data.")
    fields["warning"] = f'<p class="warn">{e(warn.strip())}</p>' if warn.strip() else ""
    if diag is not None and diag.map_prior_dominated:
        spot_section = (f'<p class="warn">No spot location: the map is prior-dominated (the '
                        f"largest |posterior mean|/sd on the surface is {diag.map_z:.2f} &lt; 3 "
                        "and the darkest point's longitude is spread round the star, "
                        f"concentration {diag.spot_concentration:.2f}), "
                        "so its darkest point is the prior's noise, not a spot. The maps below "
                        "share one intensity scale for that reason.</p>")
    else:
        spot_section = html_table(spot_head, spot_rows) + _SPOT_NOTE
    fields.update(key=key, summary_table=html_table(head, rows),
                  spot_section=spot_section, constraint_section=_constraint_section(summ),
                  setup_table=_kv_table(setup), provenance_table=_kv_table(info),
                  versions_table=html_table(["package", "version (run)", "version (render)"],
                                            ver_rows))
    return _template().substitute(fields)


# ------------------------------------------------------------------------------ public
def _render(res: SampleResult, idata: Any, out: Path, map_post: MapPosterior | None = None
            ) -> tuple[dict[str, bytes], str, str]:
    """The figures (PNG bytes), the HTML and the diagnostics (JSON) of a report, in memory:
    nothing is written here."""
    from bayesmap.output.planetplots import mode_table, periodograms
    from bayesmap.output.planets import planet_posterior

    with small_matrix_blas():
        summ = summarize(res, idata, map_post)
        prov = results.provenance(idata)
        prov["file"] = os.fspath(out / POSTERIOR_FILE)
        planets = planet_posterior(res)  # {} without orbits; shared by the HTML and the JSON
        found = periodograms(res) if planets else []
        images = _figures(res, summ, prov["truth"], planets, found)
    modes = {pg.index: mode_table(pg, planets[pg.index]) for pg in found}
    bf = prov.get("bayes_factor") or None
    return (images, _html(res, summ, images, prov["truth"], prov, planets, modes, bf),
            _diagnostics_json(summ, planets, modes, bf))


def _diagnostics_json(summ: RunSummary, planets: Mapping[int, Mapping[str, Any]],
                      modes: Mapping[int, list[dict[str, Any]]],
                      bayes_factor: Mapping[str, Any] | None) -> str:
    """What ``diagnostics.json`` holds: the statements, the contraction, the map's significance,
    the misfit of each channel and the planets' summaries (read by the CLI)."""
    from bayesmap.output.planets import planet_table

    d = summ.diagnostics
    if d is None:
        return "{}"
    return json.dumps({
        "planets": planet_table(planets),
        "planet_modes": {str(k): v for k, v in modes.items()},
        "bayes_factor": dict(bayes_factor) if bayes_factor else None,
        "prior_dominated": list(d.prior_dominated),
        "constrained_modulo_half_turn": list(d.half_turn),
        "contraction": {k: float(v) for k, v in d.contraction.items()},
        "map_max_significance": d.map_z,
        "misfit": [{"channel": m.channel, "kind": m.kind, "n": m.n, "dof": m.dof,
                    "chi2_per_dof": m.ratio, "chi2_per_dof_noise_model": m.ratio_noise,
                    "verdict": m.verdict() or "consistent",
                    "verdict_noise_model": (m.verdict(noise=True) or "consistent")
                    if d.noise_model else None} for m in d.misfit],
        "statements": d.statements()}, indent=2, allow_nan=True)


def _write_files(out: Path, images: Mapping[str, bytes], text: str, diagnostics: str) -> Path:
    for name, data in images.items():
        atomic_write(out / f"{name}.png", data)
    atomic_write(out / DIAGNOSTICS_FILE, diagnostics)
    path = out / REPORT_FILE
    atomic_write(path, text)
    return path


def _truth_dict(truth: Any) -> dict[str, Any]:
    if truth is None:
        return {}
    if not isinstance(truth, Mapping):
        raise TypeError("expected truth as a dict (beta, coeffs, lam, ...); "
                        f"got {type(truth).__name__}")
    out: dict[str, Any] = {}
    for k, v in truth.items():
        if k == "coeffs":
            if v is not None:
                out[k] = [float(x) for x in np.asarray(v, dtype=float).ravel()]
        elif isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
            out[k] = float(v)
        else:
            out[k] = v
    return out


def write_report(result_or_idata: SampleResult | Any, out_dir: PathLike, *,
                 truth: Mapping[str, Any] | None = None, command: str | None = None,
                 thin: int | None = None, bayes_factor: Mapping[str, Any] | None = None) -> Path:
    """Write ``posterior.nc``, the PNG figures and ``report.html`` into ``out_dir``.

    Parameters
    ----------
    result_or_idata : SampleResult or arviz.InferenceData
        A run, or its ``to_inference_data()``.
    out_dir : path
        Created if missing; existing report files are replaced (atomically).
    truth : dict, optional
        For simulations: any parameter by name (or model argument, e.g. ``lam``),
        ``coeffs``, ``spot_lat_deg``, ``spot_lon_deg``, shown next to the estimates
        (stored in ``posterior.nc``).
    command : str, optional
        The command line, for provenance.
    thin : int, optional
        Thinning of the stored draws (default :meth:`~bayesmap.SampleResult.default_thin`).
    bayes_factor : dict, optional
        The planets' Bayes factor (:mod:`bayesmap.inference.nested`: ``BayesFactor.to_dict()``
        or :func:`~bayesmap.inference.nested.periodogram_bayes_factor`), stored in
        ``posterior.nc`` and shown in the Planets section.

    Returns
    -------
    Path of ``report.html``.

    Raises
    ------
    TypeError
        ``truth`` not a dict.
    ValueError
        An InferenceData not written by bayesmap.
    """
    out = Path(os.fspath(out_dir))
    out.mkdir(parents=True, exist_ok=True)
    mp = None
    if isinstance(result_or_idata, SampleResult):
        # one pass of conditional posteriors serves the run file and the maps
        with small_matrix_blas():
            mp = map_posterior(result_or_idata, thin=thin)
            idata = results.to_inference_data(result_or_idata, thin=thin,
                                              precomputed=(mp.draws, mp.spot_lat, mp.spot_lon))
    else:
        idata = result_or_idata
    tr = _truth_dict(truth)
    # fail early, before writing, on a foreign InferenceData
    res = results.from_inference_data(idata)
    results.annotate(idata, truth=tr or None, command=command, versions=_versions(),
                     created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                     bayes_factor=bayes_factor)
    # everything first, so an interrupt leaves the old files whole
    images, text, diagnostics = _render(res, idata, out, mp)
    results.save(idata, out / POSTERIOR_FILE)
    return _write_files(out, images, text, diagnostics)


def render_report(out_dir: PathLike) -> Path:
    """Re-render ``report.html`` (and the PNGs) from ``out_dir/posterior.nc`` alone.

    Raises ``FileNotFoundError`` if there is no ``posterior.nc``, and
    :class:`bayesmap.inference.results.RunFileError` (naming the file) if it is corrupted,
    incomplete or not written by bayesmap; nothing is rendered then.
    """
    out = Path(os.fspath(out_dir))
    nc = out / POSTERIOR_FILE
    if not nc.is_file():
        raise FileNotFoundError(f"no {POSTERIOR_FILE} in {os.fspath(out)!r}; "
                                "run `bayesmap fit` first")
    res, idata = results.load(nc)
    return _write_files(out, *_render(res, idata, out))
