import re
import warnings

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.data import channels


def test_astrometric_data_accepts_scalar_and_per_epoch_sigma(rng):
    t = np.sort(rng.uniform(0, 1, 10))
    d = bm.AstrometricData(t, rng.normal(size=10), rng.normal(size=10), 0.1)
    assert d.sigma.shape == (10,) and np.all(d.sigma == 0.1)
    s = rng.uniform(0.1, 0.2, 10)
    d2 = bm.AstrometricData(t, np.zeros(10), np.zeros(10), s, sigma_y=2 * s)
    np.testing.assert_array_equal(d2.sigma_y, 2 * s)
    cx, cy = d2.channels()
    np.testing.assert_array_equal(cx.projection[0], [1, 0, 0])
    np.testing.assert_array_equal(cy.projection[0], [0, 1, 0])
    assert len(d2) == 10


def test_mismatched_shapes_name_both_shapes():
    with pytest.raises(ValueError, match=r"x of shape \(5,\) matching times \(N=5\); got \(4,\)"):
        bm.AstrometricData(np.arange(5.0), np.zeros(4), np.zeros(5), 1.0)
    with pytest.raises(ValueError, match="flux of shape"):
        bm.PhotometricData(np.arange(5.0), np.zeros(6), 1.0)


def test_nan_rows_are_named_and_can_be_dropped():
    t = np.arange(6.0)
    x = np.array([0, 1, np.nan, 3, 4, 5.0])
    y = np.array([0, 1, 2, 3, np.inf, 5.0])
    with pytest.raises(ValueError, match=r"2 row\(s\): 2, 4"):
        bm.AstrometricData(t, x, y, 0.1)
    with pytest.warns(UserWarning, match="dropping 2 non-finite row"):
        d = bm.AstrometricData(t, x, y, 0.1, drop_nan=True)
    np.testing.assert_array_equal(d.times, [0, 1, 3, 5])


@pytest.mark.parametrize("sigma", [0.0, -1.0, [1, 1, 0]])
def test_sigma_must_be_positive(sigma):
    with pytest.raises(ValueError, match="sigma > 0"):
        bm.PhotometricData([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], sigma)


def test_empty_ragged_and_non_numeric_input():
    with pytest.raises(ValueError, match="at least one epoch"):
        bm.PhotometricData([], [], 1.0)
    with pytest.raises(ValueError, match="numeric"):
        bm.PhotometricData([0.0, 1.0], ["a", "b"], 1.0)
    with pytest.raises(ValueError, match="numeric"):
        bm.AstrometricData([0.0, 1.0], [[1.0], [1.0, 2.0]], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="times of shape"):
        bm.PhotometricData(np.zeros((2, 2)), np.zeros((2, 2)), 1.0)


def test_channel_projection_shapes(rng):
    t = np.arange(4.0)
    c = bm.Channel.create("scan", t, np.zeros(4), 1.0, [0.5, 0.5, 0.0])
    assert c.projection.shape == (4, 3)
    with pytest.raises(ValueError, match=r"projection of shape \(3,\) or \(N, 3\)"):
        bm.Channel.create("scan", t, np.zeros(4), 1.0, np.zeros((4, 2)))


def test_model_warns_when_epochs_cannot_resolve_L():
    d = bm.PhotometricData(np.linspace(0, 1, 8), np.ones(8), 0.01)
    with pytest.warns(bm.AliasingWarning, match="fewer than 2L\\+1 = 11"):
        bm.SurfaceModel(5, photometry=d)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bm.SurfaceModel(3, photometry=d)


def test_model_refuses_missing_or_wrong_data():
    with pytest.raises(ValueError, match="at least one of astrometry"):
        bm.SurfaceModel(3)
    with pytest.raises(TypeError, match="AstrometricData"):
        bm.SurfaceModel(3, astrometry=np.zeros(3))
    d = bm.PhotometricData(np.linspace(0, 1, 20), np.ones(20), 0.01)
    with pytest.raises(ValueError, match="period"):
        bm.SurfaceModel(3, period=0.0, photometry=d)
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.SurfaceModel(-1, photometry=d)


# ------------------------------------------------------------------ noise scale
@pytest.mark.parametrize("sigma", [1e-13, 1e-100, 1e-300, 5e-324, 1.01e100, 1e300])
def test_sigma_outside_the_accepted_range_is_refused(sigma):
    s = np.array([0.1, 0.1, sigma])
    msg = (rf"expected photometry sigma in \[1e-12, 1e\+100\]; got {re.escape(repr(sigma))} "
           r"at row 2; rescale the data")
    with pytest.raises(ValueError, match=msg):
        bm.PhotometricData([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], s)
    with pytest.raises(ValueError,
                       match=r"astrometry sigma_y in \[1e-12, 1e\+100\]; got .* at row 2.*µas"):
        bm.AstrometricData([0.0, 1.0, 2.0], np.zeros(3), np.zeros(3), 0.1, sigma_y=s)
    with pytest.raises(ValueError, match=r"scan sigma in \[1e-12, 1e\+100\]"):
        bm.Channel.create("scan", [0.0, 1.0, 2.0], np.zeros(3), s, [1.0, 0.0, 0.0])


def test_sigma_range_row_counts_rows_before_dropping_nan():
    with (pytest.warns(UserWarning, match="dropping 1"),
          pytest.raises(ValueError, match="got 1e-20 at row 3")):
        bm.PhotometricData(np.arange(4.0), [1.0, np.nan, 1.0, 1.0], [0.1, 0.1, 0.1, 1e-20],
                           drop_nan=True)


def test_sigma_range_edges_are_accepted():
    d = bm.PhotometricData([0.0, 1.0], [0.0, 0.0], [channels.SIGMA_MIN, channels.SIGMA_MAX])
    np.testing.assert_array_equal(d.sigma, [1e-12, 1e100])


@pytest.mark.parametrize(("value", "sigma"), [(1e100, 0.1), (-1e89, 1e-12), (1e300, 1e100)])
def test_values_too_many_sigmas_away_are_refused(value, sigma):
    with pytest.raises(ValueError, match=r"\|photometry flux\| / sigma <= 1e\+100 "
                                         r"\(its square enters chi\^2\)"
                                         r"; got .* at row 1; rescale"):
        bm.PhotometricData([0.0, 1.0], [0.0, value], sigma)
    with pytest.raises(ValueError, match=r"\|astrometry y\| / sigma"):
        bm.AstrometricData([0.0, 1.0], [0.0, 0.0], [0.0, value], sigma)
    with pytest.raises(ValueError, match=r"\|scan values\| / sigma"):
        bm.Channel.create("scan", [0.0, 1.0], [0.0, value], sigma, [1.0, 0.0, 0.0])


def _dense_whitened(model, beta, lam, gamma, kappa):
    """The dense Gaussian log N(y; 0, D + A Σ A^T) and the posterior mean, by an SVD of the
    explicitly rescaled design D^-½ A Σ^½ = U s V^T: C = D^½ (I + U s² U^T) D^½, so
    log|C| = log|D| + Σ log(1 + s²) and y^T C^-1 y = |ỹ|² - Σ s²/(1 + s²) (u·ỹ)², ỹ = D^-½ y.
    No Woodbury, no Cholesky of I + RᵀGR."""
    A = model.design(beta)
    sd = np.sqrt(bm.prior_variance(model.L, lam, gamma, kappa))
    sig = np.concatenate([c.sigma for c in model.channels])
    y = np.concatenate([c.values for c in model.channels])
    yt = y / sig
    U, s, Vt = np.linalg.svd((A / sig[:, None]) * sd[None, :], full_matrices=False)
    p = U.T @ yt
    quad = yt @ yt - np.sum(s**2 / (1 + s**2) * p**2)
    logdet = 2 * np.sum(np.log(sig)) + np.sum(np.log1p(s**2))
    mean = sd * (Vt.T @ (s / (1 + s**2) * p))
    return -0.5 * (quad + logdet + y.size * np.log(2 * np.pi)), mean


def _model(rng, sigma, n=25):
    t = np.sort(rng.uniform(0, 1, n))
    ast = bm.AstrometricData(t, sigma * rng.standard_normal(n), sigma * rng.standard_normal(n),
                             sigma)
    phot = bm.PhotometricData(t, sigma * rng.standard_normal(n), sigma)
    return bm.SurfaceModel(L=3, period=1.0, astrometry=ast, photometry=phot)


@pytest.mark.parametrize("sigma", [1e-12, 1e-6, 1.0, 1e50, 1e100])
def test_evidence_and_posterior_across_the_accepted_noise_range(rng, sigma):
    """Data values scale with sigma; every accepted sigma gives the dense Gaussian's log
    evidence."""
    model = _model(rng, sigma)
    args = (0.5, 1.0, 1.0, 3.0)
    logz = model.log_evidence(*args)
    ref, _ = _dense_whitened(model, *args)
    assert np.isfinite(logz)
    assert logz == pytest.approx(ref, rel=1e-8)
    post = model.posterior(*args)
    assert np.all(np.isfinite(post.mean)) and np.all(np.isfinite(post.cov))
    # here C = D + A Σ A^T is well conditioned: the textbook dense Gaussian as well
    if sigma >= 1.0:
        from scipy.stats import multivariate_normal

        A = model.design(0.5)
        C = np.diag(model.noise_variance) + (A * bm.prior_variance(3, 1.0, 1.0, 3.0)) @ A.T
        assert logz == pytest.approx(multivariate_normal(cov=C).logpdf(model.y), rel=1e-10)


def _check_posterior_mean(rng, sigma):
    model = _model(rng, sigma)
    _, ref = _dense_whitened(model, 0.5, 1.0, 1.0, 3.0)
    sd = np.sqrt(bm.prior_variance(3, 1.0, 1.0, 3.0))
    # Two m = 0 combinations are exactly unseen at β = 0.5 but come out of float64 at ~ε‖A‖; with
    # tiny noise that rounding is amplified to ~(ε/σ) sd in the mean, for the reference as well.
    atol = 1e-6 * np.max(np.abs(ref)) + np.finfo(float).eps / sigma * np.max(sd)
    np.testing.assert_allclose(model.posterior(0.5, 1.0, 1.0, 3.0).mean, ref, rtol=0, atol=atol)


@pytest.mark.parametrize("sigma", [1e-12, 1e-6, 1.0, 1e3])
def test_posterior_mean_matches_the_dense_gaussian(rng, sigma):
    _check_posterior_mean(rng, sigma)


@pytest.mark.parametrize("sigma", [1e10, 1e50, 1e100])
def test_posterior_mean_matches_the_dense_gaussian_for_uninformative_data(rng, sigma):
    """Weak data: the mean goes through S_q^-1 directly (Q1's absolute error would swamp it)."""
    _check_posterior_mean(rng, sigma)


@pytest.mark.parametrize("sigma", [1e-100, 1e-50])
def test_noise_below_the_accepted_range_gets_a_clear_error(rng, sigma):
    with pytest.raises(ValueError,
                       match=r"astrometry sigma in \[1e-12, 1e\+100\]; got .*; rescale the data"):
        _model(rng, sigma)
