"""Figures of the sky orientation: the spin axis on the sky and along-scan residuals.

The sky is drawn north up, east left.  Split from :mod:`bayesmap.output.plots` by meaning:
these need sky-frame (along-scan) data.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.inference.results import SampleResult
from bayesmap.output.plots import _channel_unit, _legend_above, _linear_rows, _new_axes
from bayesmap.output.summaries import MapPosterior, circular_unwrap, map_posterior
from bayesmap.util import validate as _validate

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_along_scan_residuals", "plot_sky_orientation"]


def plot_sky_orientation(beta: ArrayLike, position_angle: ArrayLike, *, n_lines: int = 200,
                         ax: Axes | None = None) -> Figure:
    """The projected spin axis on the sky, north up and east left, for posterior samples of (β, Ω).

    Each line is one sample's projected axis through the star, of length cos β (the axis
    foreshortened); the dot marks the visible pole: filled for the north pole toward us
    (β > 0), open for the south pole (β < 0).  The bold line is the circular median of Ω.
    """
    import matplotlib.pyplot as plt

    b = _validate.real_array(beta, "beta", ndim=1)
    om = _validate.real_array(position_angle, "position_angle", ndim=1)
    if b.shape != om.shape or b.size == 0:
        raise ValueError(
            "expected beta and position_angle of one shape (K,), K >= 1; "
            f"got {b.shape}, {om.shape}"
        )
    fig, ax = _new_axes(ax, figsize=(4.6, 4.6))
    ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, color="0.5", lw=1.0))
    idx = np.linspace(0, b.size - 1, min(n_lines, b.size)).astype(int)
    for k in idx:  # east is to the left: x = -sin Ω, y = cos Ω for the +Y (north spin) direction
        ex, ny = -np.sin(om[k]) * np.cos(b[k]), np.cos(om[k]) * np.cos(b[k])
        ax.plot([-ex, ex], [-ny, ny], color="C0", alpha=0.05, lw=1.0)
    c = float(np.median(circular_unwrap(om, 2 * np.pi)))
    bm_ = float(np.median(b))
    ex, ny = -np.sin(c) * np.cos(bm_), np.cos(c) * np.cos(bm_)
    label = f"median Ω = {np.degrees(c) % 360:.1f}° (about the circular mean)"
    ax.plot([-ex, ex], [-ny, ny], color="C3", lw=2.5, label=label)
    ax.plot(ex, ny, "o", color="C3", ms=8, mfc="C3" if bm_ > 0 else "white", mew=2,
            label="north pole (visible)" if bm_ > 0 else "north pole end (south pole faces us)")
    # the arrows end at 1.02 + 0.1 + their heads' 0.06; the letters sit clear of the tips
    ax.annotate("N", (0, 1.21), ha="center", va="bottom", fontsize=12)
    ax.annotate("E", (-1.21, 0), va="center", ha="right", fontsize=12)
    ax.arrow(0.0, 1.02, 0.0, 0.1, head_width=0.04, head_length=0.06, color="k")
    ax.arrow(-1.02, 0.0, -0.1, 0.0, head_width=0.04, head_length=0.06, color="k")
    ax.set_xlim(-1.42, 1.42)
    ax.set_ylim(-1.42, 1.42)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("projected spin axis on the sky (north up, east left)", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.0), frameon=False)
    return fig


def plot_along_scan_residuals(
    result: SampleResult, nuisance_mean: ArrayLike, *, map_post: MapPosterior | None = None,
    n_draws: int = 60, seed: int = 0,
) -> Figure:
    """Along-scan data minus the nuisances' posterior mean, with the model, and the residuals.

    Both panels are against time.  Each of ``n_draws`` posterior samples gets one exact joint
    draw of the map and the nuisances (:meth:`~bayesmap.SurfaceModel.joint_posterior`) at its
    own (β, Ω, θ★): the prediction is the map's signal plus that draw's motion, so offsets
    traded between the map's m = 0 terms and the nuisances do not widen the band.  Top:
    w − N b̄ with the 90% range of the predictions minus N b̄ at each epoch; bottom:
    w − median prediction in units of σ.
    """
    import matplotlib.pyplot as plt

    model = result.model
    k = [i for i, c in enumerate(model.channels) if c.frame == "sky"]
    if not k:
        raise ValueError("expected a model with along-scan (sky-frame) data; got none")
    mp = map_posterior(result, n_samples=n_draws, seed=seed) if map_post is None else map_post
    rng = np.random.default_rng(seed)
    n = model.n_coeffs
    N = model.nuisances.columns
    shift = N @ _validate.real_array(nuisance_mean, "nuisance_mean", ndim=1)
    preds = []
    for j in range(min(n_draws, mp.draws.shape[0])):
        args = result.space.arguments({name: np.asarray(v[j]) for name, v in mp.params.items()})
        scalar = {a: float(v) for a, v in args.items()}
        z = model.joint_posterior(**scalar).draw(rng, 1)[0]
        A = model.design(**scalar)
        preds.append(A @ z[:n] + _linear_rows(model, scalar, z[n:]))  # nuisances, orbits
    lo, med, hi = np.percentile(np.array(preds), [5, 50, 95], axis=0)
    rows = np.cumsum([0] + [c.size for c in model.channels])
    # residuals in the noise model's σ at the median parameters (the formal σ without one)
    middle = result.space.arguments({name: np.asarray([np.median(v[: len(preds)])])
                                     for name, v in mp.params.items()})
    sd = model.noise_sd(**{a: float(np.ravel(v)[0]) for a, v in middle.items()})
    fig, axes = plt.subplots(2, 1, figsize=(9.0, 5.2), sharex=True, layout="constrained",
                             gridspec_kw={"height_ratios": [2, 1]})
    for i in k:
        c = model.channels[i]
        sl = slice(rows[i], rows[i + 1])
        y = c.values - shift[sl]
        axes[0].vlines(c.times, lo[sl] - shift[sl], hi[sl] - shift[sl], color="C1", lw=4, alpha=0.5,
                       label="model, 90% range")
        axes[0].errorbar(
            c.times, y, yerr=c.sigma, fmt="o", ms=2.5, color="0.2", ecolor="0.6", elinewidth=0.8,
            label="data − mean motion",
        )
        axes[1].plot(c.times, (c.values - med[sl]) / sd[sl], "o", ms=2.5, color="C0")
    handles, labels = axes[0].get_legend_handles_labels()
    _legend_above(axes[0], handles=handles[:2], labels=labels[:2])
    units = sorted({_channel_unit(model, i) for i in k})
    axes[0].set_ylabel(f"w − N b̄ [{', '.join(units)}]")
    axes[0].set_title("along-scan data less the mean motion", fontsize=10, loc="left")
    axes[1].axhline(0.0, color="k", lw=0.8)
    axes[1].set_ylabel("w − median model [σ]")
    if model.noise.active:
        axes[1].set_title("residuals in units of the noise model's σ (median parameters)",
                          fontsize=9, loc="left")
    axes[1].set_xlabel("time [d]")
    return fig
