"""arviz InferenceData, the map mixture and the corner plot."""

import json
import warnings

import arviz as az
import matplotlib
import numpy as np
import pytest
from _sim import spot_data

import bayesmap as bm

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def result():
    _, ast, pho = spot_data(5, 0.7, n=50, seed=9, snr=40.0)
    model = bm.SurfaceModel(5, astrometry=ast, photometry=pho)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=12, nsteps=200, seed=2, progress=False)


def test_inference_data_contents_and_netcdf_round_trip(result, tmp_path):
    idata = result.to_inference_data()
    post = idata.posterior
    for name in ("beta", "inc_deg", "lam", "gamma", "kappa", "coeffs", "spot_lat_deg",
                 "spot_lon_deg"):
        assert name in post
    assert post["beta"].dims == ("chain", "draw") and post.sizes["chain"] == 12
    assert post["coeffs"].shape[-1] == 36
    l, m = bm.degrees_orders(5)
    np.testing.assert_array_equal(post["l"].values, l)
    np.testing.assert_array_equal(post["m"].values, m)
    np.testing.assert_allclose(post["inc_deg"].values, 90 - np.degrees(post["beta"].values))
    assert {"lp", "acceptance_rate"} <= set(idata.sample_stats.data_vars)
    assert {"x", "y", "flux"} <= set(idata.observed_data.data_vars)
    np.testing.assert_array_equal(idata.observed_data["flux"].values,
                                  result.model.channels[2].values)
    path = tmp_path / "post.nc"
    idata.to_netcdf(str(path))
    back = az.from_netcdf(str(path))
    np.testing.assert_array_equal(back.posterior["coeffs"].values, post["coeffs"].values)
    np.testing.assert_array_equal(back.posterior["m"].values, m)
    assert json.loads(back.posterior.attrs["bayesmap_run"])["model"]["L"] == 5


def test_arviz_summary_with_emcee_tau(result):
    table = bm.summary(result)
    assert {"beta", "inc_deg", "lam", "kappa"} <= set(table.index)
    assert np.all(table["tau_emcee"] > 0)
    kept = (result.nsteps - result.burn) * result.nwalkers
    assert table.loc["beta", "ess_emcee"] == pytest.approx(kept / result.tau["beta"])


def test_map_mixture_moments_match_brute_force(result):
    mp = bm.map_posterior(result, n_samples=30, seed=4, nlat=10, nlon=20)
    model = result.model
    rows = [result.space.arguments({k: v[i] for k, v in mp.params.items()}) for i in range(30)]
    # the mixture mean is the average of the conditional means
    means = np.array([model.posterior(**a).mean for a in rows])
    np.testing.assert_allclose(mp.mean, means.mean(0), rtol=1e-10, atol=1e-14)
    # the std map against Monte Carlo maps drawn from the mixture
    rng = np.random.default_rng(0)
    draws = np.concatenate([model.posterior(**a).draw(rng, 400) for a in rows])
    maps = bm.evaluate_grid(draws, mp.lat, mp.lon)
    np.testing.assert_allclose(mp.mean_map, maps.mean(0),
                               atol=5 * mp.std_map.max() / np.sqrt(draws.shape[0]))
    np.testing.assert_allclose(mp.std_map, maps.std(0), rtol=0.06)
    assert mp.draws.shape == (30, 36) and mp.spot_lat.shape == (30,)
    iv = mp.interval()
    assert iv["spot_lat_deg"][1] <= iv["spot_lat_deg"][0] <= iv["spot_lat_deg"][2]


def test_corner_plot_draws_free_parameters_and_truths(result):
    fig = bm.corner_plot(result, truths={"beta": 0.7, "lam": 100.0})
    assert len(fig.axes) == len(result.free) ** 2
    # corner draws truth lines: the beta panel has a vertical line at 0.7
    xs = [ln.get_xdata() for ln in fig.axes[0].get_lines()]
    assert any(np.allclose(x, 0.7) for x in xs if len(x))


def test_map_posterior_uses_the_run_files_draws(result):
    """By default the map posterior, its spot positions and coefficient draws are the run file's."""
    idata = result.to_inference_data()
    mp = bm.map_posterior(result, nlat=8, nlon=16)
    post = idata.posterior
    n = post.sizes["chain"] * post.sizes["draw"]
    assert mp.draws.shape == (n, 36)
    np.testing.assert_array_equal(mp.params["beta"], post["beta"].values.reshape(-1))
    np.testing.assert_allclose(np.degrees(mp.spot_lat), post["spot_lat_deg"].values.reshape(-1))
    np.testing.assert_array_equal(mp.draws, post["coeffs"].values.reshape(n, 36))


def test_summary_is_identical_after_a_round_trip_through_the_run_file(result, tmp_path):
    bm.save(result, tmp_path / "posterior.nc")
    back, _ = bm.load(tmp_path / "posterior.nc")
    assert back.stored and back.thin == result.default_thin() and back.start == result.burn
    a, b = bm.summary(result), bm.summary(back)
    assert list(a.index) == list(b.index) == ["beta", "inc_deg", "log10_lam", "lam", "kappa"]
    for col in ("median", "q5", "q95", "mean", "sd", "tau_emcee", "ess_emcee", "ess_bulk",
                "hdi_5%"):
        np.testing.assert_array_equal(a[col].values, b[col].values, err_msg=col)
    # the emcee ESS counts every kept step of the original run, not the stored draws
    kept = (result.nsteps - result.burn) * result.nwalkers
    assert b.loc["beta", "ess_emcee"] == pytest.approx(kept / result.tau["beta"])
    sa, sb = bm.summarize(result), bm.summarize(back)
    assert sa.spot == sb.spot and sa.medians == sb.medians


def test_the_report_path_reuses_the_map_posteriors_draws_exactly(result):
    """write_report computes the conditional posteriors once; the run file it writes is unchanged
    by that."""
    plain = result.to_inference_data()
    mp = bm.map_posterior(result, nlat=6, nlon=12)
    reused = result.to_inference_data(precomputed=(mp.draws, mp.spot_lat, mp.spot_lon))
    for name in ("coeffs", "spot_lat_deg", "spot_lon_deg"):
        np.testing.assert_array_equal(reused.posterior[name].values, plain.posterior[name].values)
    with pytest.raises(ValueError, match="precomputed draws"):
        result.to_inference_data(precomputed=(mp.draws[:3], mp.spot_lat, mp.spot_lon))
