r"""Figures: surface maps, posterior maps, data fits, evidence curves, corner plots.

Every function returns the matplotlib ``Figure`` it drew on; single-panel functions
accept ``ax=`` to draw into an existing axes.  matplotlib is imported inside each
function, never at module import, so ``import bayesmap`` stays light.

Geometry (``shared/CONVENTIONS.md``).  The orthographic view shows the disc as seen by
the observer on +x: sky pixel (X, Y) inside the unit disc is the sky direction
:math:`\mathbf v = (\sqrt{1-X^2-Y^2}, X, Y)`, the body direction is
:math:`\mathbf n = R^{-1}\mathbf v` with :math:`R = R_y(\beta)R_z(\phi)`, and the image
shows :math:`I(\mathbf n)` with sky X to the right and sky Y up.  Mollweide maps show
longitude increasing to the right, which is the observer's left-to-right on the near
side at phase 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.data.channels import Channel
from bayesmap.forward.design import complex_sensitivity
from bayesmap.inference.results import SampleResult
from bayesmap.model.surface import SurfaceModel
from bayesmap.output.summaries import MapPosterior, corner_plot, map_posterior
from bayesmap.sphere.harmonics import degree_of, evaluate, evaluate_grid, lat_lon_grid
from bayesmap.sphere.spots import darkest_point
from bayesmap.util import seeds as _random
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure



__all__ = [
    "plot_corner",
    "plot_data_fit",
    "plot_disc_views",
    "plot_evidence",
    "plot_grid",
    "plot_map",
    "plot_map_posterior",
    "plot_sensitivity",
    "sky_to_body",
]

#: The unit of intensities and fluxes: those of the unspotted star (a unit map, F = 1).
UNSPOTTED = "unspotted = 1"
_INTENSITY = f"intensity [{UNSPOTTED}]"
_STAR = "R★"


def _position_unit(model: SurfaceModel, scale: str) -> str:
    """The unit of a first moment X or Y scaled by the parameter ``scale`` ('' for none)."""
    if scale == "angular_radius":
        return "mas" if model.angular_radius is not None else _STAR
    return _STAR if not scale else f"{_STAR} × {scale}"


def _channel_unit(model: SurfaceModel, index: int) -> str:
    """The unit of channel ``index``'s values, from its kind and the weights it uses.

    X and Y moments are in mas for a model with an angular radius θ★ (they are scaled by
    it), else in stellar radii R★; the flux is in units of the unspotted star's; a
    channel whose weights mix the two says which is which; a kind with a unit of its own
    (:class:`~bayesmap.ChannelKind`'s ``unit``, m/s for RV) has that.
    """
    ch, kind = model.channels[index], model.kinds[index]
    if kind.unit != "flux":  # a kind with a physical unit of its own (RV: m/s)
        return kind.unit
    pos, flux = set(), set()
    for col, term in kind.terms:
        if not np.any(ch.projection[:, col] != 0):
            continue
        if term.kernel == "f":
            flux.add(UNSPOTTED if not term.scale else f"{UNSPOTTED} (× {term.scale})")
        else:
            pos.add(_position_unit(model, term.scale))
    if pos and flux:
        return f"X, Y in {', '.join(sorted(pos))}; F in {', '.join(sorted(flux))}"
    return ", ".join(sorted(pos | flux)) or "no weights"


def _axis_label(model: SurfaceModel, index: int) -> str:
    """Channel ``index``'s axis label with its unit (:func:`_channel_unit`)."""
    ch = model.channels[index]
    unit = _channel_unit(model, index)
    kind = model.kinds[index].name
    if kind == "along_scan":
        return f"along-scan $w$ [{unit}]"
    if kind == "astrometry" and ch.name in ("x", "y"):
        return f"${ch.name.upper()}$ [{unit}]"
    if kind == "photometry":
        return f"flux $F$ [{unit}]"
    if kind == "rv":
        return f"RV{', ' + ch.name[3:] if ch.name != 'rv' else ''} [{unit}]"
    return f"{ch.name} [{unit}]"


def _time_unit(model: SurfaceModel) -> str:
    """' d' for a model with along-scan data (times in days), else '' (the data's unit)."""
    return " d" if any(k.name == "along_scan" for k in model.kinds) else ""


# ---------------------------------------------------------------------------- geometry
def _rot_y(b: float) -> FloatArray:
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(p: float) -> FloatArray:
    c, s = np.cos(p), np.sin(p)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation(beta: float, phase: float) -> FloatArray:
    """Active rotation R = R_y(β) R_z(φ), body → sky."""
    return _rot_y(beta) @ _rot_z(phase)


def sky_to_body(X: ArrayLike, Y: ArrayLike, beta: float,
                phase: float) -> tuple[FloatArray, FloatArray]:
    """Body latitude and longitude (radians) of the visible point at sky position (X, Y).

    ``X``, ``Y`` in stellar radii with ``X² + Y² <= 1``; ``beta`` the sub-observer
    latitude and ``phase`` = ω(t − t0), both radians.
    """
    Xa = _validate.real_array(X, "X")
    Ya = _validate.real_array(Y, "Y")
    Xa, Ya = np.broadcast_arrays(Xa, Ya)
    r2 = Xa**2 + Ya**2
    if np.any(r2 > 1.0 + 1e-12):
        raise ValueError("expected sky points inside the unit disc; "
                         f"got max X²+Y² = {float(np.max(r2))}")
    v = np.stack([np.sqrt(np.clip(1.0 - r2, 0.0, None)), Xa, Ya], axis=-1)
    R = _rotation(_validate.finite_scalar(beta, "beta"), _validate.finite_scalar(phase, "phase"))
    n = v @ R  # rows: R^T v = R^{-1} v
    lat = np.arcsin(np.clip(n[..., 2], -1.0, 1.0))
    lon = np.arctan2(n[..., 1], n[..., 0])
    return lat, lon


def _body_to_sky(n: FloatArray, beta: float, phase: float) -> FloatArray:
    return n @ _rotation(beta, phase).T


# ---------------------------------------------------------------------------- helpers
def _new_axes(ax: Axes | None, *, projection: str | None = None,
              figsize: tuple[float, float] = (7.0, 4.2)) -> tuple[Figure, Axes]:
    import matplotlib.pyplot as plt

    if ax is not None:
        return _root_figure(ax), ax
    fig = plt.figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot(projection=projection)


def _root_figure(ax: Axes) -> Figure:
    fig = ax.figure
    while getattr(fig, "figure", fig) is not fig:  # a SubFigure: climb to the Figure that saves
        fig = fig.figure
    return cast("Figure", fig)


def _legend_above(ax: Axes, **kwargs: Any) -> None:
    """The axes' legend in one row above its top right corner, off the data."""
    n = len(kwargs["labels"]) if "labels" in kwargs else len(ax.get_legend_handles_labels()[1])
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.2, frameon=False,
              fontsize=8, ncols=max(n, 1), **kwargs)


def _edges(centres: FloatArray, lo: float, hi: float) -> FloatArray:
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([lo, hi])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.clip(np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]]),
                   lo, hi)


def _cmap(name: Any, bad: str = "white") -> Any:
    import matplotlib

    cm = matplotlib.colormaps[name] if isinstance(name, str) else name
    return cm.with_extremes(bad=bad)


def _mollweide(ax: Axes | None, values: FloatArray, lat: FloatArray, lon: FloatArray, *, cmap: Any,
               vmin: float | None, vmax: float | None, title: str | None, colorbar: bool,
               label: str | None) -> Figure:
    fig, ax = _new_axes(ax, projection="mollweide")
    v = np.asarray(values, dtype=float)
    if v.shape != (lat.size, lon.size):
        raise ValueError(f"expected values of shape (nlat, nlon) = ({lat.size}, {lon.size}); "
                         f"got {v.shape}")
    mesh = ax.pcolormesh(_edges(lon, -np.pi, np.pi), _edges(lat, -np.pi / 2, np.pi / 2),
                         np.ma.masked_invalid(v), cmap=_cmap(cmap), vmin=vmin, vmax=vmax,
                         shading="flat", rasterized=True)
    import matplotlib.patheffects as pe
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax.grid(True, color="0.6", lw=0.4, alpha=0.6)
    ax.tick_params(axis="y", labelsize=7)
    # grid lines every 15° / 30°, labels every 30° of latitude and 60° of longitude: at
    # matplotlib's spacing the longitude labels touch and ±75° crowds the title
    ax.yaxis.set_major_formatter(FuncFormatter(
        lambda y, _: f"{round(np.degrees(y)):.0f}°" if round(np.degrees(y)) % 30 == 0 else ""))
    ax.xaxis.set_major_formatter(NullFormatter())
    for lon_deg in range(-120, 180, 60):  # on the map, above the marks, outlined for contrast
        ax.annotate(f"{lon_deg}°", (np.radians(lon_deg), 0.0), xytext=(0, 2),
                    textcoords="offset points", ha="center", va="bottom", fontsize=7, zorder=5,
                    path_effects=[pe.withStroke(linewidth=2, foreground="white")])
    if title is not None:
        ax.set_title(title)
    if colorbar:
        cb = fig.colorbar(mesh, ax=ax, orientation="horizontal", shrink=0.6, pad=0.06, aspect=30)
        if label:
            cb.set_label(label)
    return fig


def _check_coeffs(coeffs: ArrayLike) -> FloatArray:
    c = _validate.real_array(coeffs, "coeffs", ndim=1)
    degree_of(c.size)  # raises for a count that is not (L+1)**2
    return c


# ---------------------------------------------------------------------------- maps
def plot_map(coeffs: ArrayLike, *, kind: str = "mollweide", beta: float = 0.0, phase: float = 0.0,
             ax: Axes | None = None, cmap: Any = "inferno", vmin: float | None = None,
             vmax: float | None = None, title: str | None = None, colorbar: bool = True,
             nlat: int = 90, nlon: int = 180) -> Figure:
    """Draw a surface map.

    Parameters
    ----------
    coeffs : array_like, shape ((L+1)**2,)
        Real coefficients.
    kind : {"mollweide", "orthographic"}
        A latitude/longitude map, or the disc seen by the observer at sub-observer
        latitude ``beta`` and rotational phase ``phase`` = ω(t − t0) (radians); sky X
        to the right, sky Y up, with the equator (dashed), the prime meridian (dotted)
        and the north pole (+) where visible.
    ax : matplotlib Axes, optional
        For ``kind="mollweide"`` an axes made with ``projection="mollweide"``.
    nlat, nlon : int
        Grid resolution (the orthographic image is ``nlon`` × ``nlon`` pixels).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        Unknown ``kind`` or coefficients of the wrong length.
    """
    c = _check_coeffs(coeffs)
    if kind == "mollweide":
        lat, lon = lat_lon_grid(nlat, nlon)
        return _mollweide(ax, evaluate_grid(c, lat, lon), lat, lon, cmap=cmap, vmin=vmin, vmax=vmax,
                          title=title, colorbar=colorbar, label=_INTENSITY)
    if kind != "orthographic":
        raise ValueError(f"expected kind 'mollweide' or 'orthographic'; got {kind!r}")
    b = float(_validate.latitude_of_sub_observer(beta))
    ph = _validate.finite_scalar(phase, "phase")
    npix = _validate.degree(nlon, "nlon")
    if npix < 2:
        raise ValueError(f"expected nlon >= 2; got {npix}")
    s = (np.arange(npix) + 0.5) / npix * 2.0 - 1.0
    X, Y = np.meshgrid(s, s)  # rows: Y upward with origin="lower"
    inside = X**2 + Y**2 <= 1.0
    img = np.full(X.shape, np.nan)
    lat, lon = sky_to_body(X[inside], Y[inside], b, ph)
    img[inside] = evaluate(c, lat, lon)
    fig, ax = _new_axes(ax, figsize=(4.6, 4.2))
    im = ax.imshow(np.ma.masked_invalid(img), origin="lower", extent=(-1, 1, -1, 1),
                   cmap=_cmap(cmap), vmin=vmin, vmax=vmax, interpolation="nearest")
    t = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.3", lw=1.0)
    for n, style in ((np.stack([np.cos(t), np.sin(t), 0 * t], 1), "--"),  # equator
                     (np.stack([np.cos(t / 2 - np.pi / 2), 0 * t,
                                np.sin(t / 2 - np.pi / 2)], 1), ":")):
        v = _body_to_sky(n, b, ph)
        vis = np.where(v[:, 0] >= 0, 1.0, np.nan)
        ax.plot(v[:, 1] * vis, v[:, 2] * vis, style, color="0.75", lw=0.8)
    pole = _body_to_sky(np.array([0.0, 0.0, 1.0]), b, ph)
    if pole[0] > 0:
        ax.plot(pole[1], pole[2], "+", color="c", ms=9, mew=1.5)
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.set_xlabel(f"sky $X$ [{_STAR}]")
    ax.set_ylabel(f"sky $Y$ [{_STAR}]")
    ax.set_title(title if title is not None
                 else rf"$\beta$ = {np.degrees(b):.0f}°, phase = {np.degrees(ph) % 360:.0f}°")
    if colorbar:
        fig.colorbar(im, ax=ax, shrink=0.8, label=_INTENSITY)
    return fig


def plot_grid(values: ArrayLike, lat: ArrayLike, lon: ArrayLike, *, ax: Axes | None = None,
              cmap: Any = "inferno", vmin: float | None = None, vmax: float | None = None,
              title: str | None = None, colorbar: bool = True, label: str | None = None) -> Figure:
    """Mollweide image of a precomputed grid ``values`` of shape (nlat, nlon).

    ``lat`` (nlat,) and ``lon`` (nlon,) are the cell centres in radians, e.g. from
    :func:`bayesmap.lat_lon_grid`.  Raises ``ValueError`` on mismatched shapes.
    """
    la = _validate.real_array(lat, "lat", ndim=1)
    lo = _validate.real_array(lon, "lon", ndim=1)
    v = _validate.real_array(values, "values", ndim=2, allow_nan=True)
    return _mollweide(ax, v, la, lo, cmap=cmap, vmin=vmin, vmax=vmax, title=title,
                      colorbar=colorbar, label=label)


def _wrap_deg(x: ArrayLike) -> FloatArray:
    """Longitudes in degrees, wrapped into [-180, 180)."""
    return np.asarray((np.asarray(x, dtype=float) + 180.0) % 360.0 - 180.0)


def shared_range(map_post: MapPosterior) -> tuple[float, float]:
    """The intensity range of a prior-dominated map's mean panels: the mean intensity ± the
    largest posterior sd, so that the mean's variations are seen on the scale of its
    uncertainty."""
    centre = float(np.nanmean(map_post.mean_map))
    spread = float(np.nanmax(map_post.std_map))
    spread = spread if np.isfinite(spread) and spread > 0 else 1.0
    return centre - spread, centre + spread


def plot_map_posterior(map_post: MapPosterior, *, truth: ArrayLike | None = None,
                       cmap: Any = "inferno", prior_dominated: bool = False) -> Figure:
    """Truth (if given), posterior-mean and posterior-std maps of a :class:`~bayesmap.MapPosterior`.

    The posterior median of the darkest point (the spot) is marked with a cyan circle, its
    90% latitude and longitude intervals with cyan bars, and the darkest point of the truth
    with a white cross.  Truth and mean share one colour scale.

    ``prior_dominated`` (:mod:`bayesmap.output.diagnostics`): the mean and std panels share
    one intensity scale (the mean over :func:`shared_range`, the std over [0, 2 max sd], the
    same intensity per colour step) and no spot is marked: the darkest point of a map the
    data did not constrain is the prior's noise.
    """
    import matplotlib.pyplot as plt

    lat, lon = np.asarray(map_post.lat), np.asarray(map_post.lon)
    truth_map = None
    if truth is not None:
        truth_map = evaluate_grid(_check_coeffs(truth), lat, lon)
    npanel = 3 if truth_map is not None else 2
    fig = plt.figure(figsize=(5.2 * npanel, 4.1), layout="constrained")
    axes = [fig.add_subplot(1, npanel, k + 1, projection="mollweide") for k in range(npanel)]
    stack = [map_post.mean_map] + ([truth_map] if truth_map is not None else [])
    vmin = float(min(np.nanmin(s) for s in stack))
    vmax = float(max(np.nanmax(s) for s in stack))
    std_max = None
    if prior_dominated:
        lo, hi = shared_range(map_post)
        vmin, vmax, std_max = min(vmin, lo), max(vmax, hi), hi - lo
    k = 0
    if truth_map is not None:
        _mollweide(axes[0], truth_map, lat, lon, cmap=cmap, vmin=vmin, vmax=vmax, title="truth",
                   colorbar=True, label=_INTENSITY)
        tla, tlo = (float(v[0])
                    for v in darkest_point(_check_coeffs(np.asarray(truth, dtype=float))))
        axes[0].plot(tlo, tla, "X", mfc="w", mec="k", ms=9, mew=0.8)
        k = 1
    _mollweide(axes[k], map_post.mean_map, lat, lon, cmap=cmap, vmin=vmin, vmax=vmax,
               title="posterior mean" + (" (prior-dominated)" if prior_dominated else ""),
               colorbar=True, label=_INTENSITY)
    _mollweide(axes[k + 1], map_post.std_map, lat, lon, cmap="viridis", vmin=0.0, vmax=std_max,
               title="posterior std (uncertainty)" + (", same scale" if prior_dominated else ""),
               colorbar=True, label=f"std of intensity [{UNSPOTTED}]")
    if prior_dominated:
        fig.suptitle("prior-dominated map: mean and std on one intensity scale; no spot is "
                     "marked", fontsize=10)
        return fig
    (lat_m, la0, la1), (lon_m, lo0, lo1) = map_post.interval().values()  # degrees
    mla, lat_bar, mlo = np.radians(lat_m), np.radians([la0, la1]), np.radians(_wrap_deg(lon_m))
    arc = np.radians(_wrap_deg(np.linspace(lo0, lo1, 90)))
    # break the longitude bar where it wraps at ±180°
    arc[1:][np.abs(np.diff(arc)) > np.pi] = np.nan
    for a in axes[k:]:
        if truth_map is not None:
            a.plot(tlo, tla, "X", mfc="w", mec="k", ms=9, mew=0.8, label="true darkest point")
        a.plot(mlo, mla, "o", mfc="none", mec="c", ms=12, mew=2,
               label="median darkest point (posterior)")
        a.plot(arc, np.full_like(arc, mla), "c-", lw=1.5, label="90% interval of the spot position")
        a.plot(np.full(2, mlo), lat_bar, "c-", lw=1.5)
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9,
               frameon=False)
    return fig


def plot_disc_views(map_post: MapPosterior, beta: float, *, truth: ArrayLike | None = None,
                    phases_deg: Sequence[float] = (0.0, 90.0, 180.0, 270.0),
                    prior_dominated: bool = False) -> Figure:
    """The posterior-mean map (and the truth, if given) as the observer sees it at ``beta``, at
    several phases.  ``prior_dominated``: on the scale of :func:`shared_range`."""
    import matplotlib.pyplot as plt

    truth_c = None if truth is None else _check_coeffs(truth)
    rows = ([("posterior mean", map_post.mean)]
            + ([("truth", truth_c)] if truth_c is not None else []))
    phases = np.radians(np.asarray(phases_deg, dtype=float))
    fig, axes = plt.subplots(len(rows), phases.size,
                             figsize=(3.1 * phases.size + 0.1, 3.3 * len(rows)),
                             squeeze=False, layout="constrained")
    vals = [map_post.mean_map.ravel()]
    if truth_c is not None:
        vals.append(evaluate_grid(truth_c, map_post.lat, map_post.lon).ravel())
    vmin, vmax = float(min(v.min() for v in vals)), float(max(v.max() for v in vals))
    if prior_dominated:
        lo, hi = shared_range(map_post)
        vmin, vmax = min(vmin, lo), max(vmax, hi)
    for r, (label, c) in enumerate(rows):
        for k, ph in enumerate(phases):
            plot_map(c, kind="orthographic", beta=beta, phase=float(ph), ax=axes[r, k],
                     colorbar=False, vmin=vmin, vmax=vmax, nlon=120,
                     title=f"{label}, phase {np.degrees(ph):.0f}°")
            if k:
                axes[r, k].set_ylabel("")
    fig.colorbar(axes[0, 0].get_images()[0], ax=axes[:, -1].tolist(), shrink=0.8, label=_INTENSITY)
    fig.suptitle("disc seen by the observer at the posterior-median "
                 rf"$\beta$ = {np.degrees(beta):.1f}°"
                 r" (sky $X$ right, $Y$ up; + north pole)", fontsize=11)
    return fig


# ---------------------------------------------------------------------------- data
def _draws_and_params(result: SampleResult, map_post: MapPosterior | None, n_draws: int,
                      seed: int) -> tuple[FloatArray, list[dict[str, float]]]:
    """Coefficient draws and the model arguments of each (every parameter, by argument name)."""
    if map_post is None:
        map_post = map_posterior(result, n_samples=n_draws, seed=seed)
    draws = np.asarray(map_post.draws)
    idx = np.arange(draws.shape[0])
    if draws.shape[0] > n_draws:
        idx = np.sort(_random.generator(seed).choice(draws.shape[0], n_draws, replace=False))
    named = {n: np.asarray(v, dtype=float)[idx] for n, v in map_post.params.items()}
    arguments = result.space.arguments(named)
    per_draw = [{a: float(v[k]) for a, v in arguments.items()} for k in range(idx.size)]
    return draws[idx], per_draw


def _predict(model: SurfaceModel, arguments: list[dict[str, float]], draws: FloatArray,
             channel: Channel) -> FloatArray:
    """Each draw's map prediction on ``channel``'s rows at its own parameters, (K, N)."""
    return np.stack([model.predict(a, channels=[channel], **args)[0]
                     for a, args in zip(draws, arguments)])


def _has_linear_terms(model: SurfaceModel) -> bool:
    return bool(model.nuisances.size or model.components)


def _linear_rows(model: SurfaceModel, arguments: Mapping[str, float],
                 amplitudes: FloatArray) -> FloatArray:
    """The nuisances' and components' signal on the model's rows for the given amplitudes."""
    k = model.nuisances.size
    out = model.nuisances.columns @ amplitudes[:k]
    if model.components:
        _, batch, _ = model.batch(dict(arguments))
        C = model.engine.component_columns(batch)
        assert C is not None
        out = out + C[0] @ amplitudes[k:]
    return out


def _joint_predictions(model: SurfaceModel, arguments: list[dict[str, float]],
                       seed: int) -> FloatArray:
    """One exact joint draw of the map and the linear terms per sample, on the model's rows.

    The map's low orders trade with the nuisances and components (a mean level with an
    offset, say), so the band comes from joint draws, not from map draws alone.
    """
    rng = np.random.default_rng(seed)
    n = model.n_coeffs
    out = []
    for args in arguments:
        z = model.joint_posterior(**args).draw(rng, 1)[0]
        out.append(model.design(**args) @ z[:n] + _linear_rows(model, args, z[n:]))
    return np.array(out)


def plot_data_fit(result: SampleResult, *, map_post: MapPosterior | None = None, n_draws: int = 100,
                  seed: int = 0, channels: Sequence[int] | None = None) -> Figure:
    """Data and posterior-predictive median and 90% band, one panel per channel, folded on the
    period.

    Predictions use one exact coefficient draw per posterior sample, each at its own
    parameters (β, Ω, θ★, the period, the limb darkening, every kind's scale) through
    :meth:`~bayesmap.SurfaceModel.predict` (``map_post.draws`` and ``map_post.params`` if
    given, else ``map_posterior(result, n_samples=n_draws)``).  A model with linear
    nuisances or components shows the data less their conditional mean at the posterior
    median parameters, and its band comes from one exact joint draw of the map and the
    linear terms per sample (less the same mean), at the data times.  A channel whose
    weights change from epoch to epoch (e.g. along-scan astrometry) is also predicted at
    its data times only.  The legend gives χ²/N of the median prediction, with the formal σ
    and, under a noise model, with its σ at the median parameters (the report's table gives
    χ²/dof of the posterior-mean model).  ``channels`` picks channels by index (default: all).
    """
    import matplotlib.pyplot as plt

    model = result.model
    picked = list(range(len(model.channels))) if channels is None else [int(i) for i in channels]
    if not picked or any(not 0 <= i < len(model.channels) for i in picked):
        raise ValueError(f"expected channel indices among 0..{len(model.channels) - 1}; "
                         f"got {picked}")
    n_draws = _validate.degree(n_draws, "n_draws")
    if n_draws < 1:
        raise ValueError(f"expected n_draws >= 1; got {n_draws}")
    draws, arguments = _draws_and_params(result, map_post, n_draws, seed)
    middle = {a: float(np.median([args[a] for args in arguments])) for a in arguments[0]}
    joint = _has_linear_terms(model)
    if joint:  # the data less the linear terms' mean at the median parameters, as the draws
        mean = model.nuisance_posterior(**middle).mean
        linear = _linear_rows(model, middle, mean)
        everything = _joint_predictions(model, arguments, seed) - linear
    else:
        linear = np.zeros(model.y.size)
    rows = np.cumsum([0] + [c.size for c in model.channels])
    noise_sd = model.noise_sd(**middle)
    P, t0 = middle["period"], model.t0  # fold on the median period
    fig, axes = plt.subplots(len(picked), 1, figsize=(9.0, 2.3 * len(picked) + 0.6), sharex=True,
                             layout="constrained", squeeze=False)
    for ax, i in zip(axes[:, 0], picked):
        ch = model.channels[i]
        values = ch.values - linear[rows[i]:rows[i + 1]]
        phase = ((ch.times - t0) / P) % 1.0
        if joint:
            at_data = everything[:, rows[i]:rows[i + 1]]
        else:
            at_data = _predict(model, arguments, draws, ch)
        med_data = np.median(at_data, axis=0)
        chi2 = float(np.mean(((values - med_data) / ch.sigma) ** 2))
        fit_text = f"χ²/N = {chi2:.2f}"
        if model.noise.active:  # and with the noise model's σ at the median parameters
            sd = noise_sd[rows[i]:rows[i + 1]]
            fit_text += f" formal σ, {np.mean(((values - med_data) / sd) ** 2):.2f} noise model"
        if np.allclose(ch.projection, ch.projection[0]) and not joint:
            fine = np.linspace(0.0, 1.0, 301)
            grid = replace(ch, times=t0 + P * fine, values=np.zeros(fine.size),
                           sigma=np.ones(fine.size),
                           projection=np.tile(ch.projection[0], (fine.size, 1)))
            pred, xp = _predict(model, arguments, draws, grid), fine
        else:
            order = np.argsort(phase)
            pred, xp = at_data[:, order], phase[order]
        lo, med, hi = np.percentile(pred, [5, 50, 95], axis=0)
        label = "data − linear terms' mean" if joint else "data"
        ax.errorbar(phase, values, yerr=ch.sigma, fmt="o", ms=3, color="0.25", ecolor="0.6",
                    elinewidth=0.8, label=label, zorder=1)
        ax.fill_between(xp, lo, hi, color="C1", alpha=0.35, lw=0, label="90% band", zorder=2)
        ax.plot(xp, med, color="C1", lw=1.6, label=f"median ({fit_text})", zorder=3)
        ax.set_ylabel(_axis_label(model, i))
        ax.set_title(f"channel {ch.name!r} ({ch.size} epochs)", fontsize=10, loc="left")
        _legend_above(ax)
    tu = _time_unit(model)
    axes[-1, 0].set_xlabel(rf"rotational phase $((t - t_0)/P)$ mod 1 [cycles]   "
                           rf"(P = {P:g}{tu}, $t_0$ = {t0:g}{tu})")
    axes[-1, 0].set_xlim(0, 1)
    return fig


# ---------------------------------------------------------------------------- inclination
#: How the evidence plot's title writes the model's fixed arguments (symbol, unit).
_SYMBOLS = {"lam": ("λ", ""), "gamma": ("γ", ""), "kappa": ("κ", ""),
            "position_angle": ("Ω", "°"), "angular_radius": ("θ★", " mas"), "period": ("P", "")}


def _argument_text(model: SurfaceModel, name: str, value: float) -> str:
    """``symbol = value unit`` for a model argument: Ω in degrees, θ★ in mas, P in the data's
    time unit; other arguments by their parameter's label (and unit, if it names one)."""
    v = float(value)
    if name == "position_angle":
        return f"Ω = {np.degrees(v) % 360:.1f}°"
    if name == "period":
        return f"P = {v:.4g}{_time_unit(model)}"
    if name in _SYMBOLS:
        sym, unit = _SYMBOLS[name]
        return f"{sym} = {v:.3g}{unit}"
    p = next((q for q in model.parameters if q.argument == name), None)
    if p is None:
        return f"{name} = {v:.3g}"
    sym, _, rest = p.label.partition(" [")
    unit = rest.rstrip("]") if rest else p.text.partition("[")[2].partition("]")[0]
    return f"{sym} = {v:.3g}" + (f" {unit}" if unit else "")


def _wrapped(fig: Figure, parts: Sequence[str], fontsize: float, fraction: float = 0.85) -> str:
    """``parts`` joined by ", " into lines no wider than ``fraction`` of the figure, measured
    as rendered (a part wider than that gets a line of its own)."""
    limit = fraction * fig.bbox.width

    def width(text: str) -> float:
        probe = fig.text(0.0, 0.0, text, fontsize=fontsize)
        try:
            return float(probe.get_window_extent().width)
        finally:
            probe.remove()

    lines: list[str] = []
    for part in parts:
        if lines and width(f"{lines[-1]}, {part}") <= limit:
            lines[-1] = f"{lines[-1]}, {part}"
        else:
            lines.append(part)
    return ",\n".join(lines)


def plot_evidence(model: SurfaceModel, betas: ArrayLike, lam: float | None = None,
                  gamma: float | None = None, kappa: float | None = None, *,
                  truth: float | None = None, ax: Axes | None = None,
                  **arguments: float) -> Figure:
    r"""Log evidence and the paper's grid-MAP objective vs β, each relative to its maximum.

    Both curves are on a log-likelihood scale: :math:`\log Z(\beta) - \max\log Z` and
    :math:`-\tfrac12[\mathbf y^TC^{-1}\mathbf y - \min]` (the misfit without the Occam term).

    Parameters
    ----------
    model : SurfaceModel
    betas : array_like (K,)
        Grid of sub-observer latitudes, radians.
    lam, gamma, kappa, **arguments : float
        The model's other arguments, held fixed (by name).
    truth : float, optional
        True β in radians, marked with a vertical line.
    """
    named = {k: v for k, v in (("lam", lam), ("gamma", gamma), ("kappa", kappa)) if v is not None}
    named.update(arguments)
    if not isinstance(model, SurfaceModel):
        raise TypeError(f"expected a SurfaceModel; got {type(model).__name__}")
    b = _validate.latitude_of_sub_observer(_validate.real_array(betas, "betas", ndim=1))
    if b.size < 2:
        raise ValueError(f"expected at least 2 betas in the grid; got {b.size}")
    logz = np.asarray(model.log_evidence(beta=b, **named))
    obj = -0.5 * np.asarray(model.misfit(beta=b, **named))
    fig, ax = _new_axes(ax, figsize=(6.5, 3.8))
    deg = np.degrees(b)
    dz, do = logz - np.max(logz), obj - np.max(obj)
    ax.plot(deg, dz, color="C0", lw=1.8, label=r"log evidence $\log Z(\beta)$")
    ax.plot(deg, do, color="C2", lw=1.4, ls="--",
            label=r"grid-MAP objective $-\frac{1}{2}y^TC^{-1}y$")
    ax.plot(deg[np.argmax(dz)], 0.0, "o", color="C0", ms=5, clip_on=False)
    ax.plot(deg[np.argmax(do)], 0.0, "s", color="C2", ms=4, mfc="none", clip_on=False)
    if truth is not None:
        ax.axvline(np.degrees(float(truth)), color="k", lw=1.0, ls=":",
                   label=f"truth ({np.degrees(truth):.1f}°)")
    lowest = float(min(np.min(dz), np.min(do)))
    ax.set_ylim(max(lowest, -60.0) * 1.05 - 1.0, 0.05 * max(1.0, -max(lowest, -60.0)) + 0.5)
    ax.set_xlabel(r"sub-observer latitude $\beta$ [deg]")
    ax.set_ylabel("each curve less its maximum [nats]")
    parts = [_argument_text(model, k, v) for k, v in named.items()]
    if parts:
        parts[0] = f"at {parts[0]}"
        ax.set_title(_wrapped(fig, parts, 10), fontsize=10)
    ax.set_xlim(deg.min(), deg.max())
    def flip(x: Any) -> Any:
        return 90.0 - np.asarray(x)

    sec = ax.secondary_xaxis("top", functions=(flip, flip))
    sec.set_xlabel(r"inclination $i = 90° - \beta$ [deg]")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(True, alpha=0.3)
    return fig


def plot_corner(result: SampleResult, *, truths: dict[str, float] | None = None) -> Figure:
    """Corner plot of the free parameters (wraps :func:`bayesmap.corner_plot`); ``truths`` by
    name."""
    return corner_plot(result, truths=truths)


# ---------------------------------------------------------------------------- sensitivity
def plot_sensitivity(L: int, beta: float, *, channels: Sequence[str] = ("x", "y", "flux"),
                     ax: Axes | Sequence[Axes] | None = None) -> Figure:
    """Images of :math:`|B^h(\\beta)|` per channel (rows m = −L..L, columns the flat (l, m) index).

    Zeros are masked (white): exact zeros and entries at rounding level
    (``|B| <= 1e-12 max|B|``, e.g. the odd degrees l >= 3 of the flux).  ``ax`` is one axes
    per channel (a single axes for one channel).  Raises ``ValueError`` for an unknown
    channel or a mismatched ``ax``.
    """
    import matplotlib.pyplot as plt

    L = _validate.degree(L)
    chans = tuple(channels)
    if not chans:
        raise ValueError("expected at least one channel; got none")
    if ax is None:
        fig, axs = plt.subplots(1, len(chans), figsize=(4.2 * len(chans) + 0.8, 3.4), squeeze=False,
                                layout="constrained")
        axes = list(axs[0])
    else:
        axes = [ax] if not isinstance(ax, (list, tuple, np.ndarray)) else list(np.ravel(ax))
        if len(axes) != len(chans):
            raise ValueError(f"expected {len(chans)} axes for channels {chans}; got {len(axes)}")
        fig = _root_figure(axes[0])
    n = (L + 1) ** 2
    cm = _cmap("viridis")
    for a, ch in zip(axes, chans):
        B = np.abs(complex_sensitivity(L, beta, ch))
        shown = (np.ma.masked_less_equal(B, 1e-12 * float(B.max())) if B.max() > 0
                 else np.ma.masked_all(B.shape))
        im = a.imshow(shown, origin="lower", aspect="auto", cmap=cm,
                      extent=(-0.5, n - 0.5, -L - 0.5, L + 0.5), interpolation="nearest", vmin=0.0)
        for l in range(1, L + 1):
            a.axvline(l * l - 0.5, color="0.85", lw=0.5)
        a.set_xlabel("coefficient index n = l² + l + m")
        a.set_ylabel("row m")
        a.set_title(rf"$|B^{{{ch}}}(\beta={np.degrees(float(beta)):.0f}°)|$")
        unit = UNSPOTTED if ch == "flux" else _STAR
        fig.colorbar(im, ax=a, shrink=0.85, label=f"|B| [{unit} per unit coefficient]")
    return fig
