"""Figures as rendered: every drawn text inside the figure, every axis with its unit.

Each figure function of ``bayesmap.output.plots`` and ``bayesmap.output.skyplots`` is drawn
at its default size on Agg; the texts checked are those matplotlib actually draws (tick
labels outside the view limits are laid out but never drawn).
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Iterator

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

import bayesmap as bm
from bayesmap.output import plots, skyplots

L = 3
BETA = np.radians(52.0)

#: The fixed arguments of an evidence curve of the along-scan model with a noise model.
NOISY_ARGS = {"lam": 6.63e3, "gamma": 1.0, "kappa": 3.52, "position_angle": 2.13,
              "angular_radius": 0.1, "period": 3.0, "noise_scale_along_scan": 1.234,
              "excess_noise_along_scan": 0.0567}

#: Axis labels of dimensionless quantities, which carry no unit.
DIMENSIONLESS = {"coefficient index n = l² + l + m", "row m"}


@pytest.fixture(autouse=True)
def _close_figures() -> Iterator[None]:
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def truth() -> np.ndarray:
    return bm.spot(L, 0.4, np.radians(35.0), 0.0, contrast=0.7)


def _sample(model: bm.SurfaceModel) -> bm.SampleResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=12, nsteps=30, seed=0, progress=False)


@pytest.fixture(scope="module")
def spin(truth: np.ndarray) -> bm.SampleResult:
    """Astrometry X, Y in stellar radii and photometry."""
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 3.0, 30))
    xy = bm.design_matrix(L, BETA, t, 1.0, 0.0, "astrometry") @ truth
    f = bm.design_matrix(L, BETA, t, 1.0, 0.0, "photometry") @ truth
    s = 2e-3
    ast = bm.AstrometricData(t, xy[:30] + s * rng.standard_normal(30),
                             xy[30:] + s * rng.standard_normal(30), s)
    ph = bm.PhotometricData(t, f + s * rng.standard_normal(30), s)
    return _sample(bm.SurfaceModel(L, 1.0, 0.0, ast, ph))


def _along_scan_model(truth: np.ndarray, angular_radius: float | None,
                      **kwargs: object) -> bm.SurfaceModel:
    t, psi, pf = bm.gaia_scan_law(400.0, n_pairs=20, rng=5)
    w = bm.observe_along_scan(truth, BETA, t, psi, position_angle=0.9,
                              angular_radius=1.0 if angular_radius is None else angular_radius,
                              sigma=1e-3, parallax_factor=pf, period=9.0, rng=6,
                              photocentre="linear")
    return bm.SurfaceModel(L, 9.0, along_scan=w, angular_radius=angular_radius, **kwargs)


@pytest.fixture(scope="module")
def sky(truth: np.ndarray) -> bm.SampleResult:
    """Along-scan astrometry in mas (a model with θ★) and the five astrometric nuisances."""
    return _sample(_along_scan_model(truth, 0.4))


@pytest.fixture(scope="module")
def noisy_sky(truth: np.ndarray) -> bm.SurfaceModel:
    """Along-scan data with a noise scale and an excess noise: many fixed arguments."""
    return _along_scan_model(truth, 0.4, noise_scale=True, excess_noise=True)


def _drawn_texts(fig: Figure, monkeypatch: pytest.MonkeyPatch) -> list[Text]:
    """The non-empty texts that a draw of ``fig`` renders, in the order drawn."""
    drawn: list[Text] = []
    original = Text.draw

    def recording(self: Text, renderer: object) -> None:
        if self.get_visible() and self.get_text().strip():
            drawn.append(self)
        original(self, renderer)

    with monkeypatch.context() as m:
        m.setattr(Text, "draw", recording)
        fig.canvas.draw()
    return drawn


def _outside(fig: Figure, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    box = fig.bbox
    out = []
    for t in _drawn_texts(fig, monkeypatch):
        e = t.get_window_extent(renderer)
        if e.x0 < box.x0 - 0.5 or e.y0 < box.y0 - 0.5 or e.x1 > box.x1 + 0.5 \
                or e.y1 > box.y1 + 0.5:
            out.append(f"{t.get_text()!r} at {np.round(e.extents, 1).tolist()} "
                       f"(figure {box.width:.0f} × {box.height:.0f})")
    return out


def _figures(spin: bm.SampleResult, sky: bm.SampleResult, noisy_sky: bm.SurfaceModel,
             truth: np.ndarray) -> dict[str, Callable[[], Figure]]:
    """Every figure function of plots.py and skyplots.py, as the report calls them."""
    spin_post = bm.map_posterior(spin, n_samples=20, nlat=20, nlon=40)
    sky_post = bm.map_posterior(sky, n_samples=20, nlat=20, nlon=40)
    betas = np.linspace(-np.pi / 2, np.pi / 2, 31)
    d = sky.draws(flat=True)
    nmean = np.zeros(sky.model.nuisances.size)
    return {
        "map_mollweide": lambda: plots.plot_map(truth, title="spot"),
        "map_orthographic": lambda: plots.plot_map(truth, kind="orthographic", beta=BETA),
        "grid": lambda: plots.plot_grid(*_grid(truth), label="intensity [unspotted = 1]"),
        "map_posterior": lambda: plots.plot_map_posterior(spin_post, truth=truth),
        "map_posterior_sky": lambda: plots.plot_map_posterior(sky_post),
        "disc_views": lambda: plots.plot_disc_views(spin_post, BETA, truth=truth),
        "data_fit": lambda: plots.plot_data_fit(spin, map_post=spin_post, n_draws=10),
        "data_fit_sky": lambda: plots.plot_data_fit(sky, map_post=sky_post, n_draws=10),
        "evidence": lambda: plots.plot_evidence(spin.model, betas[15:], 10.0, 1.0, 3.0,
                                                truth=BETA),
        "evidence_sky": lambda: plots.plot_evidence(
            sky.model, betas, 10.0, 1.0, 3.0, position_angle=0.9, angular_radius=0.4,
            period=9.0),
        "evidence_noisy_sky": lambda: plots.plot_evidence(noisy_sky, betas, truth=BETA,
                                                          **NOISY_ARGS),
        "sensitivity": lambda: plots.plot_sensitivity(L, BETA),
        "sky_orientation": lambda: skyplots.plot_sky_orientation(d["beta"], d["position_angle"]),
        "along_scan": lambda: skyplots.plot_along_scan_residuals(sky, nmean, map_post=sky_post,
                                                                 n_draws=10),
    }


def _grid(truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lat, lon = bm.lat_lon_grid(20, 40)
    return bm.evaluate_grid(truth, lat, lon), lat, lon


FIGURES = ["map_mollweide", "map_orthographic", "grid", "map_posterior", "map_posterior_sky",
           "disc_views", "data_fit", "data_fit_sky", "evidence", "evidence_sky",
           "evidence_noisy_sky", "sensitivity", "sky_orientation", "along_scan"]


@pytest.fixture(scope="module")
def figures(spin: bm.SampleResult, sky: bm.SampleResult, noisy_sky: bm.SurfaceModel,
            truth: np.ndarray) -> dict[str, Callable[[], Figure]]:
    return _figures(spin, sky, noisy_sky, truth)


def test_every_figure_function_is_checked(figures: dict[str, Callable[[], Figure]]) -> None:
    assert sorted(figures) == sorted(FIGURES)
    drawn = {n.removeprefix("plot_") for n in (*plots.__all__, *skyplots.__all__)
             if n.startswith("plot_")} - {"corner"}  # corner.py's layout, not ours
    covered = {"map", "grid", "map_posterior", "disc_views", "data_fit", "evidence",
               "sensitivity", "sky_orientation", "along_scan_residuals"}
    assert drawn == covered


@pytest.mark.parametrize("name", FIGURES)
def test_every_drawn_text_lies_inside_the_figure(
        name: str, figures: dict[str, Callable[[], Figure]],
        monkeypatch: pytest.MonkeyPatch) -> None:
    fig = figures[name]()
    assert _outside(fig, monkeypatch) == []


def test_evidence_title_of_many_arguments_is_wrapped_inside_the_figure(
        noisy_sky: bm.SurfaceModel, monkeypatch: pytest.MonkeyPatch) -> None:
    """The title of a model with θ★, Ω, P and noise parameters once ran off both sides."""
    fig = plots.plot_evidence(noisy_sky, np.linspace(-1.0, 1.0, 11), **NOISY_ARGS)
    assert _outside(fig, monkeypatch) == []
    title = fig.axes[0].get_title()
    assert "\n" in title
    # every argument with its unit: Ω in degrees, θ★ in mas, P in days (along-scan times)
    flat = title.replace("\n", " ")
    for part in ("λ = 6.63e+03", "Ω = 122.0°", "θ★ = 0.1 mas", "P = 3 d", "= 1.23",
                 "= 0.0567 mas"):
        assert part in flat


def _labels(fig: Figure) -> list[str]:
    return [s for ax in fig.axes for s in (ax.get_xlabel(), ax.get_ylabel()) if s]


@pytest.mark.parametrize("name", FIGURES)
def test_every_axis_label_carries_a_unit(name: str,
                                         figures: dict[str, Callable[[], Figure]]) -> None:
    for label in _labels(figures[name]()):
        if label not in DIMENSIONLESS:
            assert "[" in label and label.rstrip().endswith("]") or "] " in label, label
            assert "data unit" not in label


def test_along_scan_axes_are_in_mas_for_a_model_with_an_angular_radius(
        sky: bm.SampleResult) -> None:
    fig = plots.plot_data_fit(sky, n_draws=5)
    assert fig.axes[0].get_ylabel() == "along-scan $w$ [mas]"
    fig = skyplots.plot_along_scan_residuals(sky, np.zeros(sky.model.nuisances.size), n_draws=5)
    assert fig.axes[0].get_ylabel() == "w − N b̄ [mas]"


def test_along_scan_axes_are_in_stellar_radii_without_an_angular_radius(
        truth: np.ndarray) -> None:
    res = _sample(_along_scan_model(truth, None))
    fig = plots.plot_data_fit(res, n_draws=5)
    assert fig.axes[0].get_ylabel() == "along-scan $w$ [R★]"
    fig = skyplots.plot_along_scan_residuals(res, np.zeros(res.model.nuisances.size), n_draws=5)
    assert fig.axes[0].get_ylabel() == "w − N b̄ [R★]"


def test_spin_frame_axes_units(spin: bm.SampleResult) -> None:
    fig = plots.plot_data_fit(spin, n_draws=5)
    assert [ax.get_ylabel() for ax in fig.axes] == ["$X$ [R★]", "$Y$ [R★]",
                                                    "flux $F$ [unspotted = 1]"]
    assert "[cycles]" in fig.axes[-1].get_xlabel()


def test_channel_unit_of_mixed_and_extension_kinds() -> None:
    t = np.linspace(0.0, 1.0, 12)
    mixed = bm.Channel.create("m", t, np.zeros(12), 1e-3, np.tile([1.0, 0.0, 1.0], (12, 1)))
    xonly = bm.Channel.create("a", t, np.zeros(12), 1e-3, np.tile([0.0, 1.0, 0.0], (12, 1)))
    model = bm.SurfaceModel(L, 1.0, 0.0, channels=[mixed, xonly], angular_radius=0.5)
    assert plots._channel_unit(model, 0) == "X, Y in mas; F in unspotted = 1"
    assert plots._axis_label(model, 1) == "a [mas]"


def test_colour_bars_carry_units(truth: np.ndarray) -> None:
    for fig in (plots.plot_map(truth), plots.plot_map(truth, kind="orthographic"),
                plots.plot_sensitivity(L, BETA)):
        bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
        assert bars
        for ax in bars:
            label = ax.get_xlabel() or ax.get_ylabel()
            assert label.endswith("]"), label


def test_legends_sit_off_the_data(spin: bm.SampleResult, sky: bm.SampleResult) -> None:
    """Data-fit and along-scan legends above the axes, the sky legend below: none covers
    a data point."""
    figs = [plots.plot_data_fit(spin, n_draws=5),
            skyplots.plot_along_scan_residuals(sky, np.zeros(sky.model.nuisances.size),
                                               n_draws=5)]
    d = sky.draws(flat=True)
    figs.append(skyplots.plot_sky_orientation(d["beta"], d["position_angle"]))
    for fig in figs:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        for ax in fig.axes:
            leg = ax.get_legend()
            if leg is not None:
                assert not leg.get_window_extent(r).overlaps(ax.get_window_extent(r))


def test_mollweide_labels_are_spread_out(truth: np.ndarray,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Longitude labels every 60° do not touch; latitude labels skip ±75° (under the title)."""
    fig = plots.plot_map(truth)
    texts = _drawn_texts(fig, monkeypatch)
    r = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    lon = [t for t in texts if t.get_text() in {"-120°", "-60°", "0°", "60°", "120°"}
           and t.get_fontsize() == 7 and t.get_ha() == "center"]
    assert len(lon) == 5
    boxes = sorted((t.get_window_extent(r) for t in lon), key=lambda b: b.x0)
    assert all(a.x1 + 5 < b.x0 for a, b in itertools.pairwise(boxes))
    assert not any(t.get_text() in {"75°", "-75°", "−75°"} for t in texts)
