"""Real data reported honestly: prior-dominated quantities, the misfit and the noise model.

The real sample is ESA's Gaia DR4 epoch astrometry of one source (tests/data/gaiasupdate,
672 CCD values, no detectable spot); the strongly constrained case is a simulated star.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.cli import commands as cli
from bayesmap.output import diagnostics
from bayesmap.output.report import DIAGNOSTICS_FILE, write_report
from bayesmap.output.summaries import circular_centred, summarize
from bayesmap.sphere.harmonics import basis

SAMPLE = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
# ESA's source update of the sample (gaiasupdate's tests): mas and mas/yr
ESA = {"parallax": 3.07244859, "pmra": -9.89371411, "pmdec": 6.01353995}


@pytest.fixture(scope="module")
def real_runs() -> dict[str, tuple[bm.SampleResult, object]]:
    data = bm.read_gaia_epoch_astrometry(SAMPLE)
    out = {}
    for name, kw in (("formal", {}), ("scale", {"noise_scale": True}),
                     ("excess", {"excess_noise": True})):
        model = bm.SurfaceModel(3, 3.0, along_scan=data, angular_radius=0.1, **kw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # short chains
            res = bm.sample(model, nwalkers=24, nsteps=400, seed=1, progress=False)
            out[name] = (res, summarize(res))
    return out


def test_the_real_sample_is_prior_dominated_and_misfit_with_exact_sigma(real_runs) -> None:
    _, summ = real_runs["formal"]
    d = summ.diagnostics
    assert {"beta", "position_angle", "log10_lam", "map"} <= set(d.prior_dominated)
    assert d.map_z < 1.0
    (w,) = d.misfit
    assert w.n == 672 and 1.70 < w.ratio < 1.80  # the WLS χ²/dof of the five nuisances: 1.75
    assert w.verdict() == "too large"
    text = " ".join(d.statements())
    assert "beta: prior-dominated" in text and "map: prior-dominated" in text
    assert "noise_scale=True" in text  # suggests the noise parameters
    assert summ.table.loc["inc_deg", "constraint"] == "prior-dominated"


@pytest.mark.parametrize("which", ["scale", "excess"])
def test_a_noise_model_widens_the_nuisances_to_match_the_misfit(real_runs, which: str) -> None:
    formal = real_runs["formal"][1]
    noisy = real_runs[which][1]
    (w,) = noisy.diagnostics.misfit
    assert 0.95 < w.ratio_noise < 1.06 and not w.verdict(noise=True)
    for name, esa in ESA.items():
        m0, sd0, _, _ = formal.nuisances[name]
        m1, sd1, _, _ = noisy.nuisances[name]
        # sqrt(1.75) = 1.32 for a scale; an excess noise weighs the precise CCDs less
        assert 1.15 < sd1 / sd0 < 1.5, (name, sd1 / sd0)
        assert abs(m1 - esa) < sd1 and abs(m0 - esa) < sd0 * 1.05, (name, m0, m1, esa)


def test_the_report_and_cli_say_prior_dominated_and_show_no_spot(real_runs, tmp_path, capsys
                                                               ) -> None:
    res, _ = real_runs["formal"]
    path = write_report(res, tmp_path)
    page = path.read_text()
    assert "prior-dominated" in page and "No spot location" in page
    assert "<th>darkest point</th>" not in page and "of the mean map" not in page  # spot table
    assert "χ²/dof (formal σ)" in page
    data = json.loads((tmp_path / DIAGNOSTICS_FILE).read_text())
    assert {"beta", "map"} <= set(data["prior_dominated"])
    assert 1.70 < data["misfit"][0]["chi2_per_dof"] < 1.80
    cli._print_result(res, None, path, "timing")
    out = capsys.readouterr().out
    assert "note: beta: prior-dominated" in out and "note: map: prior-dominated" in out
    line = next(s for s in out.splitlines() if s.startswith("position angle"))
    median, lo, hi = (float(v) for v in
                      [line.split("= ")[1].split("°")[0],
                       line.split("interval ")[1].split("°")[0],
                       line.split(" to ")[1].split("°")[0]])
    assert lo <= median <= hi and 0.0 <= median < 360.0


def test_a_strongly_constrained_star_is_not_prior_dominated(tmp_path) -> None:
    L, beta = 5, np.radians(40.0)
    truth = bm.spot(L, radius=0.3, lat=np.radians(30.0), lon=0.5, contrast=0.8)
    t = np.sort(np.random.default_rng(3).uniform(0.0, 4.0, 150))
    ast, phot, _ = bm.observe(truth, beta, t, snr=200, rng=4)
    model = bm.SurfaceModel(L, period=1.0, astrometry=ast, photometry=phot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=500, seed=2, progress=False)
        d = summarize(res).diagnostics
    assert "beta" not in d.prior_dominated and "map" not in d.prior_dominated
    assert d.contraction["beta"] > 0.9 and d.map_z > 5
    assert all(not m.verdict() for m in d.misfit)  # simulated with exact σ
    assert all(0.8 < m.ratio < 1.25 for m in d.misfit)
    # the report's spot table formats the stored per-draw spot positions
    text = write_report(res, tmp_path).read_text()
    spot = text.split("<h2>Spot location</h2>")[1].split("<h2>")[0]
    assert "No spot location" not in spot and "latitude [deg]" in spot
    import arviz as az

    lat = az.from_netcdf(tmp_path / "posterior.nc").posterior["spot_lat_deg"].values.ravel()
    lo, med, hi = np.percentile(lat, [5, 50, 95])
    assert f"<td>{med:.1f}</td><td>{lo:.1f}</td><td>{hi:.1f}</td>" in spot
    constraints = text.split("<h2>What the data constrain</h2>")[1].split("<h2>")[0]
    assert "beta: prior-dominated" not in constraints and "map: prior-dominated" not in constraints


def test_fitted_prediction_and_leverage_are_the_dense_hat_matrix() -> None:
    rng = np.random.default_rng(5)
    n, L = 60, 3
    t = np.sort(rng.uniform(-500.0, 500.0, n))
    psi = rng.uniform(-np.pi, np.pi, n)
    fpar = np.sin(2 * np.pi * t / 365.25) * np.sin(psi + 0.4)
    sigma = rng.uniform(1e-3, 3e-3, n)
    w = 0.3 * bm.design_matrix(L, 0.5, t, period=2.7, kind="along_scan", position_angle=1.0,
                               scan_angle=psi) @ bm.spot(L, 0.3, 0.4, 0.1)
    data = bm.AlongScanData(t, w + sigma * rng.standard_normal(n) + 0.02 * np.sin(psi), sigma,
                            psi, parallax_factor=fpar)
    model = bm.SurfaceModel(L, period=2.7, along_scan=data, angular_radius=0.3, noise_scale=True)
    args = {"beta": 0.5, "lam": 30.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 1.0,
            "noise_scale_along_scan": 1.3}
    fit = model.fitted(**args)
    X = np.concatenate([model.design(0.5, 1.0, 0.3), model.nuisances.columns], axis=1)
    prior = np.concatenate([bm.prior_variance(L, 30.0, 1.0, 2.0), model.nuisances.sd**2])
    D = (1.3 * sigma) ** 2
    cov = np.linalg.inv(np.diag(1.0 / prior) + X.T @ (X / D[:, None]))
    H = X @ cov @ X.T / D[None, :]
    np.testing.assert_allclose(fit.sigma, 1.3 * sigma, rtol=1e-12)
    np.testing.assert_allclose(fit.leverage, np.diag(H), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fit.prediction, H @ model.y, rtol=1e-6,
                               atol=1e-6 * np.abs(model.y).max())


def test_the_map_significance_is_the_largest_mean_over_sd() -> None:
    L = 3
    n = (L + 1) ** 2
    a = bm.spot(L, 0.4, 0.3, 0.0)
    cov = np.eye(n) * 1e-4
    z = diagnostics.map_significance(a, cov, L)
    # brute force on a finer grid, degree 0 removed
    lat, lon = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 181), np.linspace(-np.pi, np.pi, 361),
                           indexing="ij")
    Y = basis(L, lat, lon).copy()
    Y[..., 0] = 0.0
    ref = np.max(np.abs(Y @ a) / np.sqrt(np.einsum("ijn,ijn->ij", Y, Y) * 1e-4))
    assert z == pytest.approx(ref, rel=0.02)
    assert diagnostics.map_significance(np.zeros(n), cov, L) == 0.0


def test_circular_medians_lie_inside_their_intervals() -> None:
    angles = np.concatenate([np.linspace(300.0, 359.0, 50), np.linspace(0.0, 60.0, 50)])
    for shift in (0.0, 180.0, -720.0):
        v = circular_centred(angles + shift, 360.0, 0.0)
        lo, med, hi = np.percentile(v, [5, 50, 95])
        assert 0.0 <= med < 360.0 and lo <= med <= hi and hi - lo < 130.0


def test_periods_the_epochs_cannot_sample_warn_why() -> None:
    t = np.linspace(0.0, 10.0, 50)
    phot = bm.PhotometricData(t, np.ones(50), 0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bm.SurfaceModel(2, 1.0, photometry=phot)
    with pytest.warns(bm.AliasingWarning, match="shorter than twice the smallest spacing"):
        bm.SurfaceModel(2, 1e-9, photometry=phot)
    with pytest.warns(bm.AliasingWarning, match="longer than 100 times the span"):
        bm.SurfaceModel(2, 1e30, photometry=phot)


def test_gaia_data_in_mas_without_an_angular_radius_are_refused() -> None:
    data = bm.read_gaia_epoch_astrometry(SAMPLE)
    assert data.unit == "mas"
    with pytest.raises(ValueError, match="expected angular_radius"):
        bm.SurfaceModel(3, 3.0, along_scan=data)


def test_the_cli_samples_the_noise_model_and_says_so(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    code = cli.main(["fit", "--gaia", str(SAMPLE), "--angular-radius", "0.1", "--L", "2",
                     "--period", "3.0", "--out", str(out), "--nsteps", "120", "--nwalkers", "16",
                     "--excess-noise", "--noise-scale", "along_scan"])
    assert code == 0
    text = capsys.readouterr().out
    assert "with the sampled noise model χ²/dof" in text
    res, _ = bm.load(out / "posterior.nc")
    assert {"noise_scale_along_scan", "excess_noise_along_scan"} <= set(res.free)


def test_a_prior_dominated_map_is_drawn_on_one_scale_without_a_spot(real_runs) -> None:
    from bayesmap.output.plots import plot_map_posterior, shared_range

    mp = real_runs["formal"][1].map
    fig = plot_map_posterior(mp, prior_dominated=True)
    (mean_img,), (std_img,) = (ax.collections or ax.images for ax in fig.axes[:2])
    lo, hi = shared_range(mp)
    assert mean_img.get_clim() == pytest.approx((lo, hi))
    assert std_img.get_clim() == pytest.approx((0.0, hi - lo))  # the same intensity per colour
    assert hi - lo > 20 * np.ptp(mp.mean_map)  # the mean's prior noise is flat on that scale
    assert not any(line.get_label().startswith("median darkest") for ax in fig.axes
                   for line in ax.get_lines())
    free = plot_map_posterior(mp)  # constrained maps keep their own scales and the spot
    assert free.axes[0].collections[0].get_clim()[1] < hi
    assert any(line.get_label().startswith("median darkest") for ax in free.axes
               for line in ax.get_lines())


def test_an_orientation_known_modulo_half_a_turn_is_not_called_prior_dominated() -> None:
    # along-scan data alone: Ω and Ω + π fit equally (a dark spot or a bright one), so the
    # posterior has two modes half a turn apart; θ's circular variance calls that the prior,
    # 2θ's does not
    L, beta, omega = 3, np.radians(40.0), 1.0
    truth = bm.spot(L, radius=0.3, lat=np.radians(30.0), lon=0.5, contrast=0.8)
    t, psi, fpar = bm.gaia_scan_law(rng=1)
    clean = bm.observe_along_scan(truth, beta, t, psi, position_angle=omega, angular_radius=0.1,
                                  sigma=1e-12, parallax_factor=fpar, period=3.0, rng=3)
    sigma = float(np.sqrt(np.mean(clean.w**2))) / 20
    data = bm.observe_along_scan(truth, beta, t, psi, position_angle=omega, angular_radius=0.1,
                                 sigma=sigma, parallax_factor=fpar, period=3.0, rng=3)
    model = bm.SurfaceModel(L, 3.0, along_scan=data, angular_radius=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=800, seed=0, progress=False)
    pairs = diagnostics._contractions(res)
    assert pairs["position_angle"][0] < 0.5 < pairs["position_angle"][1]
    assert diagnostics.half_turn_only(res) == ("position_angle",)
    assert diagnostics.parameter_contraction(res)["position_angle"] > 0.5
    om = res.draws(flat=True)["position_angle"]
    near = np.minimum(np.abs(np.angle(np.exp(1j * (om - omega)))),
                      np.abs(np.angle(np.exp(1j * (om - omega - np.pi)))))
    assert np.median(near) < 0.3  # the two modes sit at the truth and half a turn from it


def test_the_models_warnings_reach_the_report(tmp_path) -> None:
    t = np.linspace(0.0, 10.0, 40)
    phot = bm.PhotometricData(t, 1.0 + 0.01 * np.sin(t), 0.01)
    with pytest.warns(bm.AliasingWarning, match="shorter than twice"):
        model = bm.SurfaceModel(2, 1e-9, photometry=phot)
    assert any("shorter than twice" in n for n in model.notes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=8, nsteps=40, seed=0, progress=False)
        page = write_report(res, tmp_path).read_text()
    assert "The model warns: period 1e-09 is shorter than twice" in page
    # a model rebuilt from the run file keeps the note without warning again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again, _ = bm.load(tmp_path / "posterior.nc")
    assert any("shorter than twice" in n for n in again.model.notes)


def test_the_data_figures_use_the_noise_models_sigma(real_runs) -> None:
    from bayesmap.output.plots import plot_data_fit
    from bayesmap.output.skyplots import plot_along_scan_residuals

    for which, spread in (("formal", (1.2, 1.45)), ("scale", (0.9, 1.1))):
        res, summ = real_runs[which]
        fig = plot_data_fit(res, map_post=summ.map, n_draws=40, seed=0)
        labels = [line.get_label() for ax in fig.axes for line in ax.get_lines()]
        assert any(("noise model" in lbl) == (which == "scale") and "χ²/N" in lbl
                   for lbl in labels), labels
        nmean = np.array([summ.nuisances[n][0] for n in res.model.nuisances.names])
        fig = plot_along_scan_residuals(res, nmean, map_post=summ.map, n_draws=40, seed=0)
        resid = fig.axes[1].get_lines()[0].get_ydata()
        assert spread[0] < np.std(resid) < spread[1], (which, np.std(resid))


def test_what_the_reader_drops_is_said_as_a_bayesmap_note(tmp_path, capsys) -> None:
    lines = SAMPLE.read_text().splitlines()
    head, first = lines[0], lines[1]
    start = first.index('"(') + 2  # the first transit's centroid_pos_al array
    cells = first[start:].split(", ", 2)
    lines[1] = first[:start] + cells[0] + ", NaN, " + cells[2]  # its second (used) CCD value
    bad = tmp_path / "nan.csv"
    bad.write_text("\n".join([head, *lines[1:]]) + "\n")
    code = cli.main(["fit", "--gaia", str(bad), "--angular-radius", "0.1", "--L", "2",
                     "--period", "3.0", "--out", str(tmp_path / "run"), "--nsteps", "40",
                     "--nwalkers", "12"])
    assert code == 0
    err = capsys.readouterr().err
    assert "bayesmap: warning: UserWarning:" in err
    assert "dropping 1 CCD value(s) with used_by_agis_al true" in err and "table rows 0" in err


@pytest.mark.parametrize(("extra", "message"), [
    (["--noise-scale", "--prior", "noise_scale_along_scan=uniform:-5,-1"],
     "expected the prior of 'noise_scale_along_scan'"),
    (["--noise-scale", "--fixed", "noise_scale_along_scan=0"], "expected fixed noise_scale"),
    (["--fixed", "noise_scale_along_scan=1.3"], "needs a noise model"),
])
def test_bad_noise_settings_are_refused_before_anything_is_written(tmp_path, capsys, extra,
                                                                   message) -> None:
    out = tmp_path / "run"
    code = cli.main(["fit", "--gaia", str(SAMPLE), "--angular-radius", "0.1", "--L", "2",
                     "--period", "3.0", "--out", str(out), "--nsteps", "40", *extra])
    assert code != 0
    captured = capsys.readouterr()
    assert message in captured.err, captured.err
    assert "fitting" not in captured.out and not out.exists()
