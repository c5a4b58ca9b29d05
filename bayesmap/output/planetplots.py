r"""The figures of the planets' report section: the periodogram, the orbit on the sky, the
residuals folded on the orbital period, and the corner plot of (P, e, mass).

The orbit figures are drawn at the run's most probable stored sample: there the joint
conditional mean of the map, the nuisances and every orbit's Thiele–Innes constants
(:meth:`~bayesmap.SurfaceModel.joint_posterior`) gives each row's prediction, and a
planet's *data* are each row's value less everything but that planet's orbit.  A sky-frame
row measures the offset along its direction u = (−p_x, p_y) in (Δα*, Δδ) (the scan direction
(sin ψ, cos ψ) for Gaia), so on the sky each row is a short segment from the orbit model's
position at its epoch, along u, to where the row puts the photocentre.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesmap.inference.results import SampleResult
from bayesmap.model.orbits import OrbitModes, orbit_modes, orbit_offsets
from bayesmap.output.planets import orbits_of
from bayesmap.util.types import FloatArray

__all__ = ["OrbitFit", "RowFit", "mode_table", "orbit_fit", "periodograms", "plot_orbit_corner",
           "plot_orbit_folded", "plot_orbit_sky", "plot_periodograms"]


@dataclass(frozen=True)
class RowFit:
    """One planet's orbit on one family of rows (the sky-frame astrometry, or the RVs): each
    row's epoch, the orbit's prediction, the row less everything else, and its sd."""

    times: FloatArray
    model: FloatArray
    data: FloatArray
    sigma: FloatArray
    unit: str
    label: str

    @property
    def size(self) -> int:
        return int(self.times.size)


@dataclass(frozen=True)
class OrbitFit:
    """One planet at the run's most probable sample: its elements, its linear constants'
    conditional mean, and its orbit on the sky-frame rows (``sky``, with each row's
    direction) and on the RV rows (``rv``); a family the orbit does not move is empty."""

    index: int
    elements: dict[str, Any]
    direction: FloatArray  # (N_sky, 2): each sky row's unit vector in (Δα*, Δδ)
    sky: RowFit
    rv: RowFit


def _best_arguments(result: SampleResult) -> dict[str, float]:
    lp = np.asarray(result.log_probs(), dtype=float).ravel()
    free = result.free_samples()
    named = result.space.unpack(free[int(np.nanargmax(np.where(np.isfinite(lp), lp, -np.inf)))]
                                [None])
    return {a: float(np.ravel(v)[0]) for a, v in result.space.arguments(named).items()}


def orbit_fit(result: SampleResult) -> list[OrbitFit]:
    """Every planet's :class:`OrbitFit` at the most probable stored sample."""
    model = result.model
    args = _best_arguments(result)
    post = model.joint_posterior(**args)
    z = np.asarray(post.mean)
    n = model.n_coeffs
    _, batch, _ = model.batch(dict(args))
    C = model.engine.component_columns(batch)
    assert C is not None
    C = C[0]
    k = model.nuisances.size
    names = list(model.engine.component_names)
    total = model.design(**args) @ z[:n] + model.nuisances.columns @ z[n:n + k] + C @ z[n + k:]
    rows = np.cumsum([0] + [c.size for c in model.channels])

    def rows_where(keep: Any) -> FloatArray:
        return np.concatenate([np.arange(rows[i], rows[i + 1]) for i, c in
                               enumerate(model.channels) if keep(c)] + [np.zeros(0, int)])
    sky = rows_where(lambda c: c.frame == "sky")
    rv = rows_where(lambda c: c.kind == "rv")
    proj = np.concatenate([c.projection for c in model.channels])[sky]
    direction = np.stack([-proj[:, 0], proj[:, 1]], axis=1)
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = direction / np.where(norm > 0, norm, 1.0)
    times = np.concatenate([c.times for c in model.channels])
    sigma = model.noise_sd(**args)
    unit = "mas" if model.angular_radius is not None else "R★"
    out = []
    for orbit in orbits_of(result):
        cols = np.array([names.index(c) for c in orbit.names])
        own = C[:, cols] @ z[n + k + cols]
        rest = model.y - total + own
        s = orbit.suffix
        ti = [names.index(f"thiele_innes_{c}{s}") for c in "ABFG"] if orbit.astrometry else []
        elements = {"orbital_period": args[f"orbital_period{s}"],
                    "eccentricity": args[f"eccentricity{s}"],
                    "mean_anomaly": args[f"mean_anomaly{s}"],
                    "thiele_innes": tuple(float(v) for v in z[n + k + np.array(ti, int)]),
                    "reference_epoch": orbit.reference_epoch}
        sky_rows = sky if orbit.astrometry else sky[:0]
        rv_rows = rv if orbit.radial_velocity else rv[:0]
        out.append(OrbitFit(orbit.index, elements, direction[:sky_rows.size],
                            RowFit(times[sky_rows], own[sky_rows], rest[sky_rows],
                                   sigma[sky_rows], unit, "along the row"),
                            RowFit(times[rv_rows], own[rv_rows], rest[rv_rows],
                                   sigma[rv_rows], "m/s", "RV")))
    return out


def periodograms(result: SampleResult, oversample: float = 5.0) -> list[OrbitModes]:
    """Each planet's circular periodogram and modes (:func:`bayesmap.orbit_modes`) at the most
    probable stored sample's other parameters, over its period prior's central 99.98%."""
    args = _best_arguments(result)
    out = []
    for orbit in orbits_of(result):
        s = orbit.suffix
        fixed = {a: v for a, v in args.items()
                 if a not in (f"orbital_period{s}", f"eccentricity{s}", f"mean_anomaly{s}")}
        for name in (f"eccentricity{s}", f"mean_anomaly{s}"):
            if name not in result.space.free:
                fixed[name] = args[name]
        prior = result.space.priors.get(f"orbital_period{s}")
        lo, hi = orbit.period_range
        if prior is not None:
            q = prior.sample_quantiles((1e-4, 1 - 1e-4))
            lo, hi = max(float(q[0]), 1e-9), float(q[1])
        out.append(orbit_modes(result.model, fixed, index=orbit.index, period_range=(lo, hi),
                               oversample=oversample))
    return out


def mode_table(found: OrbitModes, draws: Mapping[str, FloatArray]) -> list[dict[str, Any]]:
    """Per mode of ``found``: its period, e, peak height, and the share of the posterior's
    draws nearest to it in frequency (within 3 grid steps), with their mass's median and 90%
    interval when ``draws`` (one planet's, :func:`bayesmap.output.planets.planet_posterior`)
    hold masses."""
    step = float(found.frequency[1] - found.frequency[0])
    f = 1.0 / np.asarray(draws["orbital_period"], dtype=float)
    centres = np.array([1.0 / m["period"] for m in found.modes])
    nearest = np.argmin(np.abs(f[:, None] - centres[None, :]), axis=1)
    close = np.abs(f - centres[nearest]) < 3 * step
    rows = []
    for j, (m, h) in enumerate(zip(found.modes, found.peak_height)):
        inside = close & (nearest == j)
        row: dict[str, Any] = {"period": m["period"], "eccentricity": m["eccentricity"],
                               "height": float(h), "share": float(np.mean(inside))}
        if "mass" in draws and inside.any():
            mass = np.asarray(draws["mass"], dtype=float)[inside]
            row["mass"] = [float(v) for v in np.percentile(mass, [5, 50, 95])]
        rows.append(row)
    return rows


def plot_periodograms(found: list[OrbitModes]) -> Any:
    """ln Z against period, one panel per planet, the modes marked."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(found), 1, figsize=(10.0, 2.6 * len(found)), squeeze=False,
                             layout="constrained")
    for ax, pg in zip(axes[:, 0], found):
        floor = float(np.median(pg.log_evidence))
        ax.plot(1.0 / pg.frequency, pg.log_evidence - floor, color="C0", lw=0.8)
        for j, (m, h) in enumerate(zip(pg.modes, pg.peak_height)):
            ax.plot(m["period"], h, "v", color="C3", ms=6)
            ax.annotate(str(j + 1), (m["period"], h), textcoords="offset points",
                        xytext=(0, 5), ha="center", fontsize=8, color="C3")
        ax.text(1.01, 1.0, "\n".join(f"{j + 1}: {m['period']:.5g} d, e = {m['eccentricity']:.2f}"
                                     for j, m in enumerate(pg.modes)),
                transform=ax.transAxes, va="top", ha="left", fontsize=7, color="C3")
        top = max([float(np.max(pg.log_evidence - floor)), *pg.peak_height])
        ax.set_ylim(top=top + 0.15 * (top - float(np.min(pg.log_evidence - floor))))
        ax.set_xscale("log")
        ax.set_ylabel("ln Z − median")
        ax.set_title(f"planet {pg.index}: evidence periodogram of circular orbits (line); "
                     "marks: its peaks refined in P, e, M₀", fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("orbital period [d]")
    return fig


def plot_orbit_sky(fits: list[OrbitFit]) -> Any | None:
    """Each planet's orbit on the sky (east left) with the rows' orbit-only data; ``None``
    when no orbit moves the astrometry."""
    import matplotlib.pyplot as plt

    fits = [f for f in fits if f.sky.size]
    if not fits:
        return None
    fig, axes = plt.subplots(1, len(fits), figsize=(4.6 * len(fits), 4.6), squeeze=False,
                             layout="constrained")
    for ax, fit in zip(axes[0], fits):
        el = fit.elements
        grid = el["reference_epoch"] + np.linspace(0.0, el["orbital_period"], 400)
        orbit = {k: el[k] for k in ("orbital_period", "eccentricity", "mean_anomaly",
                                    "thiele_innes")}
        da, dd = orbit_offsets(grid, orbit, el["reference_epoch"])
        pa, pd = orbit_offsets(fit.sky.times, orbit, el["reference_epoch"])
        resid = fit.sky.data - fit.sky.model
        ex, ey = pa + resid * fit.direction[:, 0], pd + resid * fit.direction[:, 1]
        ax.plot(np.stack([pa, ex]), np.stack([pd, ey]), color="0.6", lw=0.6)
        ax.plot(ex, ey, "o", ms=2.0, color="0.25", label="rows: model + residual along scan")
        ax.plot(da, dd, color="C3", lw=1.4, label="orbit at the most probable sample")
        ax.plot([0], [0], "+", color="k", ms=8)
        ax.invert_xaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"Δα* [{fit.sky.unit}] (east left)")
        ax.set_ylabel(f"Δδ [{fit.sky.unit}]")
        ax.set_title(f"planet {fit.index}: P = {el['orbital_period']:.4g} d, "
                     f"e = {el['eccentricity']:.2f}", fontsize=9, loc="left")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
    return fig


def plot_orbit_folded(fits: list[OrbitFit]) -> Any:
    """Each planet's orbit-only data and model against orbital phase, and the residuals: a
    column per planet and family of rows (along the scan, RV)."""
    import matplotlib.pyplot as plt

    panels = [(fit, rows) for fit in fits for rows in (fit.sky, fit.rv) if rows.size]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.8 * len(panels), 4.8), squeeze=False,
                             sharex="col", layout="constrained",
                             gridspec_kw={"height_ratios": [2, 1]})
    for j, (fit, rows) in enumerate(panels):
        el = fit.elements
        phase = np.mod((rows.times - el["reference_epoch"]) / el["orbital_period"]
                       + el["mean_anomaly"] / (2 * np.pi), 1.0)
        top, bottom = axes[0, j], axes[1, j]
        top.errorbar(phase, rows.data, yerr=rows.sigma, fmt="o", ms=2.0, color="0.25",
                     ecolor="0.75", elinewidth=0.6, label="data less map, nuisances, others")
        top.plot(phase, rows.model, ".", ms=3.0, color="C3", label="orbit model on each row")
        top.set_ylabel(f"{rows.label} [{rows.unit}]")
        top.set_title(f"planet {fit.index} ({rows.label}): folded on "
                      f"P = {el['orbital_period']:.4g} d", fontsize=9, loc="left")
        top.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 1.32), frameon=False)
        bottom.plot(phase, (rows.data - rows.model) / rows.sigma, "o", ms=2.0, color="C0")
        bottom.axhline(0.0, color="k", lw=0.8)
        bottom.set_ylabel("residual [σ]")
        bottom.set_xlabel("mean anomaly / 2π")
    return fig


def plot_orbit_corner(draws: Mapping[int, Mapping[str, FloatArray]]) -> Any | None:
    """The corner plot of (P, e, mass) of each planet (the astrometric mass with a parallax, m sin i
    on RV, a₀ with neither); a fixed
    quantity is left out, and P or the mass spread over more than a factor 10 is drawn in
    log₁₀.  ``None`` if nothing varies."""
    import corner

    cols, labels = [], []
    for index, d in draws.items():
        sizes = [(k, lab) for k, lab in (("mass_mjup", "M [M_Jup]"),
                                         ("msini_mjup", "M sin i [M_Jup]")) if k in d] \
            or [("a0_mas", "a₀ [mas]")]
        for key, label in (("orbital_period", "P [d]"), ("eccentricity", "e"), *sizes):
            if key not in d:
                continue
            v = np.asarray(d[key], dtype=float)
            ok = v[np.isfinite(v)]
            if ok.size < 2 or np.ptp(ok) <= 1e-12 * max(1.0, float(np.max(np.abs(ok)))):
                continue  # fixed, or one value: nothing to draw
            if key != "eccentricity" and np.min(ok) > 0 and np.max(ok) > 10 * np.min(ok):
                v, label = np.log10(v), f"log₁₀ {label}"
            cols.append(v)
            labels.append(f"{label} ({index})" if len(draws) > 1 else label)
    if not cols:
        return None
    data = np.stack(cols, axis=1)
    data = data[np.all(np.isfinite(data), axis=1)]
    return corner.corner(data, labels=labels, quantiles=(0.05, 0.5, 0.95), show_titles=True,
                         title_fmt=".3g", title_kwargs={"fontsize": 8},
                         label_kwargs={"fontsize": 9})
