"""Plots: drawn on the Agg backend, checked by what ends up on the axes."""

from __future__ import annotations

import sys
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection, QuadMesh
from matplotlib.figure import Figure
from matplotlib.image import AxesImage

import bayesmap as bm
from bayesmap.output import plots

L = 3
BETA = np.radians(52.0)
SPOT_LAT = np.radians(35.0)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def truth() -> np.ndarray:
    return bm.spot(L, 0.4, SPOT_LAT, 0.0, contrast=0.7)


@pytest.fixture(scope="module")
def model(truth: np.ndarray) -> bm.SurfaceModel:
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 3.0, 30))
    xy = bm.design_matrix(L, BETA, t, 1.0, 0.0, "astrometry") @ truth
    f = bm.design_matrix(L, BETA, t, 1.0, 0.0, "photometry") @ truth
    sx, sf = 2e-3, 2e-3
    ast = bm.AstrometricData(t, xy[:30] + sx * rng.standard_normal(30),
                             xy[30:] + sx * rng.standard_normal(30), sx)
    ph = bm.PhotometricData(t, f + sf * rng.standard_normal(30), sf)
    return bm.SurfaceModel(L, 1.0, 0.0, ast, ph)


@pytest.fixture(scope="module")
def result(model: bm.SurfaceModel) -> bm.SampleResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=8, nsteps=60, seed=0, progress=False)


@pytest.fixture(scope="module")
def map_post(result: bm.SampleResult) -> bm.MapPosterior:
    return bm.map_posterior(result, n_samples=30, nlat=20, nlon=40)


def _images(fig: Figure) -> list[AxesImage]:
    return [im for ax in fig.axes for im in ax.get_images()]


def _meshes(fig: Figure) -> list[QuadMesh]:
    return [c for ax in fig.axes if ax.name == "mollweide"
            for c in ax.collections if isinstance(c, QuadMesh)]


def test_matplotlib_is_imported_lazily() -> None:
    code = "import sys, bayesmap.output.plots; print('matplotlib' in sys.modules)"
    import subprocess

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------------ geometry oracle
def test_sky_to_body_centre_is_sub_observer_point() -> None:
    for beta, phase in ((0.3, 0.0), (BETA, 1.2), (-0.7, 4.0)):
        lat, lon = plots.sky_to_body(0.0, 0.0, beta, phase)
        assert lat == pytest.approx(beta)
        # sub-observer longitude decreases with time: -phase (wrapped)
        assert np.angle(np.exp(1j * (lon + phase))) == pytest.approx(0.0, abs=1e-12)


def test_sky_to_body_limb_and_pole() -> None:
    # equator-on at phase 0: sky +X (observer's right) is body +y (lon +90°), sky +Y is the north
    # pole
    lat, lon = plots.sky_to_body(1.0, 0.0, 0.0, 0.0)
    assert (lat, lon) == pytest.approx((0.0, np.pi / 2))
    lat, _ = plots.sky_to_body(0.0, 1.0, 0.0, 0.0)
    assert lat == pytest.approx(np.pi / 2)


def test_sky_to_body_rejects_points_off_the_disc() -> None:
    with pytest.raises(ValueError, match="inside the unit disc"):
        plots.sky_to_body(0.9, 0.9, 0.0, 0.0)


# ------------------------------------------------------------------ plot_map
def test_plot_map_mollweide_draws_the_evaluated_grid(truth: np.ndarray) -> None:
    fig = plots.plot_map(truth, nlat=12, nlon=24, title="spot")
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 2  # map + colour bar
    assert fig.axes[0].name == "mollweide"
    assert fig.axes[0].get_title() == "spot"
    (mesh,) = _meshes(fig)
    lat, lon = bm.lat_lon_grid(12, 24)
    data = np.asarray(mesh.get_array()).reshape(12, 24)
    np.testing.assert_allclose(data, bm.evaluate_grid(truth, lat, lon))


def test_plot_map_orthographic_orientation(truth: np.ndarray) -> None:
    """The spot's image sits where the rotation of CONVENTIONS.md puts it on the sky."""
    n0 = np.array([np.cos(SPOT_LAT), 0.0, np.sin(SPOT_LAT)])
    for phase in (0.0, np.pi / 2):
        fig = plots.plot_map(truth, kind="orthographic", beta=BETA, phase=phase, nlon=101)
        (im,) = _images(fig)
        img = im.get_array()
        assert img.shape == (101, 101)
        # outside / inside the disc
        assert img.mask[0, 0] and img.mask[-1, -1] and not img.mask[50, 50]
        assert np.all(np.isfinite(img.compressed()))
        # independent rotation of the spot centre: R_y(beta) R_z(phase) n0
        c, s = np.cos(phase), np.sin(phase)
        v = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ n0
        cb, sb = np.cos(BETA), np.sin(BETA)
        v = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]]) @ v
        i, j = np.unravel_index(np.argmin(img), img.shape)
        s_ = (np.arange(101) + 0.5) / 101 * 2 - 1
        assert s_[j] == pytest.approx(v[1], abs=0.06)  # sky X, columns, to the right
        assert s_[i] == pytest.approx(v[2], abs=0.06)  # sky Y, rows with origin="lower", up
        assert im.origin == "lower"
        assert fig.axes[0].get_xlabel().startswith("sky $X$")


def test_plot_map_into_given_axes_without_colorbar(truth: np.ndarray) -> None:
    fig0, ax = plt.subplots()
    fig = plots.plot_map(truth, kind="orthographic", ax=ax, colorbar=False, vmin=0.0, vmax=1.0,
                         nlon=20)
    assert fig is fig0 and len(fig.axes) == 1
    assert _images(fig)[0].get_clim() == (0.0, 1.0)


def test_plot_map_errors(truth: np.ndarray) -> None:
    with pytest.raises(ValueError, match="kind"):
        plots.plot_map(truth, kind="hammer")
    with pytest.raises(ValueError, match=r"\(L\+1\)\*\*2"):
        plots.plot_map(truth[:-1])
    with pytest.raises(ValueError, match="beta"):
        plots.plot_map(truth, kind="orthographic", beta=2.0)


# ------------------------------------------------------------------ plot_grid
def test_plot_grid_shows_values_with_label() -> None:
    lat, lon = bm.lat_lon_grid(6, 10)
    vals = np.outer(np.sin(lat), np.ones(10)) ** 2
    fig = plots.plot_grid(vals, lat, lon, label="std", title="sd map")
    (mesh,) = _meshes(fig)
    np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(6, 10), vals)
    assert fig.axes[1].get_xlabel() == "std"
    assert fig.axes[0].get_title() == "sd map"


def test_plot_grid_rejects_mismatched_shape() -> None:
    lat, lon = bm.lat_lon_grid(6, 10)
    with pytest.raises(ValueError, match=r"\(6, 10\)"):
        plots.plot_grid(np.zeros((10, 6)), lat, lon)


# ------------------------------------------------------------------ posterior maps
def test_plot_map_posterior_with_truth(map_post: bm.MapPosterior, truth: np.ndarray) -> None:
    fig = plots.plot_map_posterior(map_post, truth=truth)
    maps = [a for a in fig.axes if a.name == "mollweide"]
    assert [a.get_title() for a in maps] == ["truth", "posterior mean",
                                             "posterior std (uncertainty)"]
    assert len(fig.axes) == 6  # three maps, three colour bars
    meshes = _meshes(fig)
    assert len(meshes) == 3
    np.testing.assert_allclose(np.asarray(meshes[1].get_array()).reshape(map_post.mean_map.shape),
                               map_post.mean_map)
    np.testing.assert_allclose(np.asarray(meshes[2].get_array()).reshape(map_post.std_map.shape),
                               map_post.std_map)
    assert meshes[0].get_clim() == meshes[1].get_clim()  # truth and mean share a scale
    # the median darkest point is marked on mean and std panels, at the interval's median
    med_lat = map_post.interval()["spot_lat_deg"][0]
    for a in maps[1:]:
        marks = [ln for ln in a.get_lines() if ln.get_label().startswith("median darkest point")]
        assert len(marks) == 1
        assert np.degrees(marks[0].get_ydata()[0]) == pytest.approx(med_lat)
    # and its 90% interval as bars: latitude from q5 to q95, longitude across its (wrapped) range
    iv = map_post.interval()
    bars = [ln for ln in maps[1].get_lines() if ln.get_color() == "c" and ln.get_linestyle() == "-"]
    assert len(bars) == 2
    lon_bar, lat_bar = bars
    np.testing.assert_allclose(np.degrees(lat_bar.get_ydata()), iv["spot_lat_deg"][1:])
    lon = np.degrees(np.asarray(lon_bar.get_xdata(), dtype=float))
    assert np.all(np.abs(lon[np.isfinite(lon)]) <= 180.0)
    width = iv["spot_lon_deg"][2] - iv["spot_lon_deg"][1]
    steps = np.diff(lon)
    assert np.nansum(np.abs(steps)) == pytest.approx(width, rel=1e-9)


def test_plot_map_posterior_longitude_bar_breaks_at_the_antimeridian(
        map_post: bm.MapPosterior) -> None:
    from dataclasses import replace

    shifted = replace(map_post,
                      spot_lon=np.mod(map_post.spot_lon - np.median(map_post.spot_lon) + np.pi,
                                      2 * np.pi))
    fig = plots.plot_map_posterior(shifted)
    lon_bar = next(ln for ln in fig.axes[0].get_lines()
                   if ln.get_label().startswith("90% interval"))
    x = np.asarray(lon_bar.get_xdata(), dtype=float)
    assert np.isnan(x).sum() == 1  # one break where the bar crosses ±180°, no line across the map
    assert np.all(np.abs(np.diff(x)[np.isfinite(np.diff(x))]) < 0.1)


def test_plot_map_posterior_without_truth(map_post: bm.MapPosterior) -> None:
    fig = plots.plot_map_posterior(map_post)
    assert len([a for a in fig.axes if a.name == "mollweide"]) == 2
    assert all(np.all(np.isfinite(m.get_array())) for m in _meshes(fig))


# ------------------------------------------------------------------ data fit
def test_plot_data_fit_one_panel_per_channel(result: bm.SampleResult,
                                             map_post: bm.MapPosterior) -> None:
    fig = plots.plot_data_fit(result, map_post=map_post, n_draws=20)
    chans = result.model.channels
    assert len(fig.axes) == len(chans) == 3
    for ax, ch in zip(fig.axes, chans):
        assert ch.name in ax.get_title(loc="left")
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(bands) == 1
        median = [ln for ln in ax.get_lines() if ln.get_label().startswith("median")]
        assert len(median) == 1
        x, y = median[0].get_data()
        assert np.all((x >= 0) & (x <= 1)) and np.all(np.isfinite(y))
        # the data are folded on the period
        pts = next(ln for ln in ax.get_lines() if ln.get_linestyle() == "None")
        np.testing.assert_allclose(np.sort(pts.get_xdata()), np.sort(ch.times % 1.0))
        # a fit to 2e-3 noise: the median curve passes within a few sigma of the data on average
        chi2 = float(median[0].get_label().split("=")[1].rstrip(")"))
        assert 0.2 < chi2 < 5.0
    assert "phase" in fig.axes[-1].get_xlabel()


def test_plot_data_fit_computes_its_own_draws(result: bm.SampleResult) -> None:
    fig = plots.plot_data_fit(result, n_draws=10, seed=3)
    assert len(fig.axes) == 3


def test_plot_data_fit_along_scan_channel_predicted_at_data_times(truth: np.ndarray) -> None:
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 2, 25))
    psi = rng.uniform(0, np.pi, 25)
    proj = np.stack([np.sin(psi), np.cos(psi), 0 * psi], 1)
    vals = (bm.forward.projected_design(L, BETA, t, proj, 1.0, 0.0) @ truth
            + 1e-3 * rng.standard_normal(25))
    model = bm.SurfaceModel(L, 1.0, 0.0, channels=[bm.Channel.create("al", t, vals, 1e-3, proj)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=8, nsteps=30, seed=0, progress=False)
    fig = plots.plot_data_fit(res, n_draws=8)
    (median,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("median")]
    assert median.get_xdata().size == 25


def test_plot_data_fit_predicts_sky_channels_at_their_own_orientation(truth: np.ndarray) -> None:
    """The panel's prediction is the model's: Ω turns and θ★ scales along-scan rows.

    (The data-fit panel once predicted with the spin-frame design, ignoring both.)
    """
    t, psi, pf = bm.gaia_scan_law(400.0, n_pairs=20, rng=5)
    w = bm.observe_along_scan(truth, BETA, t, psi, position_angle=0.9, angular_radius=0.4,
                              sigma=1e-3, parallax_factor=pf, period=9.0, rng=6,
                              photocentre="linear")
    model = bm.SurfaceModel(L, 9.0, along_scan=w, angular_radius=0.4, nuisances=False)
    args = {"beta": BETA, "position_angle": 0.9, "angular_radius": 0.4, "period": 9.0}
    got = plots._predict(model, [args], truth[None], model.channels[0])[0]
    np.testing.assert_allclose(got, model.design(**args) @ truth, rtol=1e-12, atol=1e-15)
    chi2 = np.mean(((w.w - got) / w.sigma) ** 2)
    assert chi2 < 2.0  # the noise alone: the data were made at this Ω and θ★
    unturned = plots._predict(model, [{**args, "position_angle": 0.0}], truth[None],
                              model.channels[0])
    assert np.mean(((w.w - unturned[0]) / w.sigma) ** 2) > 10 * chi2


def test_plot_data_fit_rejects_zero_draws(result: bm.SampleResult) -> None:
    with pytest.raises(ValueError, match="n_draws"):
        plots.plot_data_fit(result, n_draws=0)


# ------------------------------------------------------------------ evidence
def test_plot_evidence_curves_normalised_and_truth_marked(model: bm.SurfaceModel) -> None:
    betas = np.linspace(0.0, np.pi / 2, 31)
    fig = plots.plot_evidence(model, betas, 10.0, 1.0, 3.0, truth=BETA)
    ax = fig.axes[0]
    logz, obj = ax.get_lines()[0], ax.get_lines()[1]
    np.testing.assert_allclose(logz.get_xdata(), np.degrees(betas))
    expect = bm.evidence_curve(model, betas, 10.0, 1.0, 3.0)
    np.testing.assert_allclose(logz.get_ydata(), expect - expect.max())
    m = np.asarray(model.misfit(betas, 10.0, 1.0, 3.0))
    np.testing.assert_allclose(obj.get_ydata(), -0.5 * (m - m.min()))
    assert max(logz.get_ydata()) == 0.0 and max(obj.get_ydata()) == 0.0
    vlines = [ln for ln in ax.get_lines() if ln.get_label().startswith("truth")]
    assert len(vlines) == 1 and vlines[0].get_xdata()[0] == pytest.approx(52.0)
    assert "beta" in ax.get_xlabel()


def test_plot_evidence_errors(model: bm.SurfaceModel) -> None:
    with pytest.raises(TypeError, match="SurfaceModel"):
        plots.plot_evidence("model", [0.1, 0.2], 1.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="at least 2"):
        plots.plot_evidence(model, [0.1], 1.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="beta"):
        plots.plot_evidence(model, [0.1, 3.0], 1.0, 1.0, 2.0)


# ------------------------------------------------------------------ corner
def test_plot_corner_has_a_panel_per_pair(result: bm.SampleResult) -> None:
    fig = plots.plot_corner(result, truths={"beta": BETA, "lam": 10.0})
    k = len(result.free)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == k * k


# ------------------------------------------------------------------ sensitivity
def test_plot_sensitivity_masks_zeros() -> None:
    fig = plots.plot_sensitivity(L, BETA)
    ims = _images(fig)
    assert len(ims) == 3
    for im, ch in zip(ims, ("x", "y", "flux")):
        B = np.abs(bm.forward.complex_sensitivity(L, BETA, ch))
        arr = im.get_array()
        assert arr.shape == (2 * L + 1, (L + 1) ** 2)
        # off-band entries (m != order of the column) are exact zeros, all masked
        assert np.all(arr.mask[B == 0])
        np.testing.assert_allclose(arr.compressed(), B[~arr.mask])
        assert np.all(B[arr.mask] <= 1e-12 * B.max())
    # the flux never sees the odd degrees l >= 3 (a known null space): all masked
    flux = ims[2].get_array()
    assert np.all(flux.mask[:, 9:16])
    # and X, Y do: the mask differs between channels
    assert not np.all(ims[0].get_array().mask[:, 9:16])


def test_plot_sensitivity_into_given_axes_and_errors() -> None:
    fig0, ax = plt.subplots()
    assert plots.plot_sensitivity(2, 0.3, channels=("flux",), ax=ax) is fig0
    with pytest.raises(ValueError, match="expected 2 axes"):
        plots.plot_sensitivity(2, 0.3, channels=("x", "y"), ax=ax)
    with pytest.raises(ValueError, match="channels"):
        plots.plot_sensitivity(2, 0.3, channels=("z",))
    with pytest.raises(ValueError, match="at least one channel"):
        plots.plot_sensitivity(2, 0.3, channels=())
