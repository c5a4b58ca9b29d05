"""The evidence and posterior against dense, independent computations."""

import mpmath
import numpy as np
import pytest
from _sim import spot_data

import bayesmap as bm

PERIOD, T0 = 1.3, 0.2


def _dense_design(L, beta, ast, pho):
    """Stacked A from bm.design_matrix, independent of SurfaceModel's factorisation."""
    blocks = []
    if ast is not None:
        blocks.append(bm.design_matrix(L, beta, ast.times, PERIOD, T0, kind="astrometry"))
    if pho is not None:
        blocks.append(bm.design_matrix(L, beta, pho.times, PERIOD, T0, kind="photometry"))
    return np.vstack(blocks)


def _stack(ast, pho):
    y, s = [], []
    if ast is not None:
        y += [ast.x, ast.y]
        s += [ast.sigma, ast.sigma_y]
    if pho is not None:
        y.append(pho.flux)
        s.append(pho.sigma)
    return np.concatenate(y), np.concatenate(s)


def _dense_log_evidence(A, y, sigma, var):
    """log N(y; 0, D + A Σ A^T) by a dense Cholesky of the whitened N x N covariance.

    Where the whitened covariance is too ill-conditioned for float64 (a rank-deficient A
    with a huge prior variance), the same dense formula is evaluated with mpmath.
    """
    C = (A * var) @ A.T / np.outer(sigma, sigma) + np.eye(y.size)
    if np.linalg.cond(C) > 1e8:
        return _mp_log_evidence(A, y, sigma, var)
    ch = np.linalg.cholesky(C)
    z = np.linalg.solve(ch, y / sigma)
    return -0.5 * (z @ z + 2 * np.log(np.diag(ch)).sum() + 2 * np.log(sigma).sum()
                   + y.size * np.log(2 * np.pi))


def _mp_log_evidence(A, y, sigma, var, dps=30):
    mpmath.mp.dps = dps
    Am = mpmath.matrix(A.tolist())
    C = Am * mpmath.diag([mpmath.mpf(v) for v in var]) * Am.T
    for i in range(y.size):
        C[i, i] += mpmath.mpf(sigma[i]) ** 2
    ch = mpmath.cholesky(C)
    z = mpmath.lu_solve(ch, mpmath.matrix(y.tolist()))
    return float(-0.5 * (sum(zi**2 for zi in z)
                         + 2 * sum(mpmath.log(ch[i, i]) for i in range(y.size))
                         + y.size * mpmath.log(2 * mpmath.pi)))


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(5)
    L = 6
    a = bm.spot(L, 0.25, 0.5, 1.0)
    ta = np.sort(rng.uniform(0, 4, 30))
    tp = np.sort(rng.uniform(0, 3, 24))  # different times per channel
    A = bm.design_matrix(L, 0.7, ta, PERIOD, T0)
    F = bm.design_matrix(L, 0.7, tp, PERIOD, T0, kind="photometry")
    sa = rng.uniform(5e-4, 2e-3, ta.size)  # per-epoch sigma
    sp = rng.uniform(1e-3, 3e-3, tp.size)
    x, y = np.split(A @ a, 2)
    ast = bm.AstrometricData(ta, x + sa * rng.normal(size=ta.size),
                             y + sa * rng.normal(size=ta.size), sa, sigma_y=1.5 * sa)
    pho = bm.PhotometricData(tp, F @ a + sp * rng.normal(size=tp.size), sp)
    return L, ast, pho


@pytest.mark.parametrize("mode", ["astrometry", "photometry", "joint"])
@pytest.mark.parametrize("beta", [0.0, 0.45, 1.1, np.pi / 2])
@pytest.mark.parametrize("lam", [1e-2, 1.0, 1e2, 1e4, 1e6])
def test_evidence_equals_dense_gaussian(data, mode, beta, lam):
    L, ast, pho = data
    ast_ = ast if mode in ("astrometry", "joint") else None
    pho_ = pho if mode in ("photometry", "joint") else None
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast_, photometry=pho_)
    var = bm.prior_variance(L, lam, 2.0, 2.5)
    y, s = _stack(ast_, pho_)
    ref = _dense_log_evidence(_dense_design(L, beta, ast_, pho_), y, s, var)
    assert model.log_evidence(beta, lam, 2.0, 2.5) == pytest.approx(ref, rel=1e-9, abs=1e-8)


@pytest.mark.parametrize("beta", [0.0, 0.5, np.pi / 2])
def test_evidence_at_tiny_lambda_against_high_precision(beta):
    """λ = 1e-6 makes C ill-conditioned beyond float64; mpmath gives the reference."""
    _, ast, pho = spot_data(4, 0.6, n=14, seed=2, snr=20.0)
    model = bm.SurfaceModel(4, 1.0, 0.0, astrometry=ast, photometry=pho)
    A = np.vstack([bm.design_matrix(4, beta, ast.times),
                   bm.design_matrix(4, beta, pho.times, kind="photometry")])
    y, s = _stack(ast, pho)
    var = bm.prior_variance(4, 1e-6, 1.0, 2.0)
    ref = _mp_log_evidence(A, y, s, var, dps=40)
    assert model.log_evidence(beta, 1e-6, 1.0, 2.0) == pytest.approx(ref, rel=1e-10)


def test_evidence_is_finite_and_smooth_over_ten_decades(data):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    lam = np.logspace(-5, 7, 121)
    for beta in (0.0, 0.8, np.pi / 2):
        ev = np.asarray(model.log_evidence(beta, lam, 1.0, 2.0))
        assert np.all(np.isfinite(ev))
        # a smooth function of log λ: second differences small compared with the range
        assert np.max(np.abs(np.diff(ev, 2))) < 0.05 * (ev.max() - ev.min()) + 1.0


def test_out_of_support_gives_minus_inf_never_nan(data):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    out = model.log_evidence([2.0, 0.3, 0.3, 0.3, np.nan, 0.3], [1, -1, 1, 1, 1, np.inf],
                             [1, 1, 0, 1, 1, 1], [1, 1, 1, np.nan, 1, 1])
    assert np.all(out == -np.inf)
    assert model.log_evidence(-np.pi / 2, 1.0, 1.0, 1.0) > -np.inf


def test_batched_evidence_equals_single_calls(data):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    b = np.array([0.0, 0.3, 0.9, 1.5])
    lam = np.array([1e-1, 1e1, 1e3, 1e5])
    k = np.array([1.5, 2.0, 3.0, 4.0])
    batch = model.log_evidence(b, lam, 1.0, k)
    single = [model.log_evidence(bi, li, 1.0, ki) for bi, li, ki in zip(b, lam, k)]
    np.testing.assert_allclose(batch, single, rtol=1e-12)


@pytest.mark.parametrize("beta", [0.0, 0.6, np.pi / 2])
def test_posterior_matches_dense_formulas(data, beta):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    post = model.posterior(beta, 1e3, 1.0, 2.0)
    A = _dense_design(L, beta, ast, pho)
    y, s = _stack(ast, pho)
    var = bm.prior_variance(L, 1e3, 1.0, 2.0)
    P = np.diag(1 / var) + A.T @ (A / s[:, None] ** 2)
    cov = np.linalg.inv(P)
    mean = cov @ (A.T @ (y / s**2))
    np.testing.assert_allclose(post.mean, mean, rtol=1e-8, atol=1e-10 * np.abs(mean).max())
    np.testing.assert_allclose(post.cov, cov, rtol=1e-7, atol=1e-9 * np.abs(cov).max())


def test_posterior_draws_have_the_posterior_covariance(data):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    post = model.posterior(0.6, 1e3, 1.0, 2.0)
    n = 10_000
    d = post.draw(np.random.default_rng(0), n)
    emp = np.cov(d.T)
    sd = post.std
    # standard error of a sample covariance element: sqrt((C_ii C_jj + C_ij^2) / n)
    se = np.sqrt((np.outer(sd, sd) ** 2 + post.cov**2) / n)
    assert np.max(np.abs(emp - post.cov) / se) < 5.5
    assert np.max(np.abs(d.mean(0) - post.mean) / (sd / np.sqrt(n))) < 5.5
    # reproducible from the seed
    np.testing.assert_array_equal(post.draw(3, 5), post.draw(3, 5))


def test_grid_map_objective_is_the_penalised_misfit(data):
    L, ast, pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast, photometry=pho)
    betas = np.linspace(0, np.pi / 2, 31)
    g = bm.grid_map(model, betas, 1e3, 1.0, 2.0)
    i = 12
    A = _dense_design(L, betas[i], ast, pho)
    y, s = _stack(ast, pho)
    var = bm.prior_variance(L, 1e3, 1.0, 2.0)
    shat = model.posterior(betas[i], 1e3, 1.0, 2.0).mean
    direct = np.sum(((y - A @ shat) / s) ** 2) + np.sum(shat**2 / var)
    assert g.objective[i] == pytest.approx(direct, rel=1e-8)
    assert g.beta_hat == betas[np.argmin(g.objective)]
    np.testing.assert_allclose(g.coeffs, model.posterior(g.beta_hat, 1e3, 1.0, 2.0).mean)
    np.testing.assert_allclose(g.log_evidence, bm.evidence_curve(model, betas, 1e3, 1.0, 2.0))


@pytest.mark.parametrize("beta_true", [0.3, 0.9, 1.3])
def test_evidence_peaks_near_the_true_inclination(beta_true):
    L = 8
    _, ast, pho = spot_data(L, beta_true, n=80, seed=11, snr=80.0)
    model = bm.SurfaceModel(L, astrometry=ast, photometry=pho)
    betas = np.linspace(0, np.pi / 2, 181)
    lam = np.logspace(-1, 6, 29)
    ev = np.asarray(model.log_evidence(betas[:, None], lam[None, :], 1.0, 2.0))
    i, _ = np.unravel_index(np.argmax(ev), ev.shape)
    assert abs(betas[i] - beta_true) < 0.12


def test_along_scan_channel_equals_dense(rng):
    L = 5
    t = np.sort(rng.uniform(0, 3, 40))
    psi = rng.uniform(0, 2 * np.pi, 40)
    proj = np.stack([np.sin(psi), np.cos(psi), np.zeros(40)], axis=1)
    a = bm.spot(L, 0.3, 0.4, 0.0)
    A = bm.forward.projected_design(L, 0.5, t, proj)
    s = 1e-3
    ch = bm.Channel.create("along_scan", t, A @ a + s * rng.normal(size=40), s, proj)
    model = bm.SurfaceModel(L, channels=[ch])
    var = bm.prior_variance(L, 1e2, 1.0, 2.0)
    ref = _dense_log_evidence(A, ch.values, np.full(40, s), var)
    assert model.log_evidence(0.5, 1e2, 1.0, 2.0) == pytest.approx(ref, rel=1e-9)


def test_posterior_bad_input(data):
    L, ast, _pho = data
    model = bm.SurfaceModel(L, PERIOD, T0, astrometry=ast)
    with pytest.raises(ValueError, match="beta in"):
        model.posterior(2.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="lam"):
        model.posterior(0.2, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="at least one beta"):
        bm.grid_map(model, [], 1.0, 1.0, 1.0)


def test_posterior_with_tiny_noise_and_weak_prior_matches_stacked_least_squares():
    """σ ≪ signal with the paper's λ = 1e-4: I + VΣVᵀ rounds to an indefinite matrix if formed.

    The posterior mean must still equal the regularised least-squares solution of the
    stacked system [A/σ; Σ^{-1/2}] a ≈ [y/σ; 0], solved here by an SVD (independent).
    """
    # linear data: at SNR 1e6 the exact photocentre's 1 − F misfit is ~1e4 σ, which worsens the
    # conditioning this numerical check was calibrated for (the claim is about the solver)
    _, ast, pho = spot_data(8, 0.9, n=100, seed=1, snr=1e6, photocentre="linear")
    model = bm.SurfaceModel(8, astrometry=ast, photometry=pho)
    post = model.posterior(0.9, 1e-4, 2.0, 1.0)
    A = model.design(0.9)
    w = 1.0 / np.sqrt(model.noise_variance)
    var = bm.prior_variance(8, 1e-4, 2.0, 1.0)
    M = np.vstack([A * w[:, None], np.diag(1.0 / np.sqrt(var))])
    ref = np.linalg.lstsq(M, np.concatenate([model.y * w, np.zeros(var.size)]), rcond=None)[0]
    # the problem itself has condition ~1e9: an mpmath solve puts both at ~2e-6 of the maximum
    assert np.max(np.abs(post.mean - ref)) < 2e-5 * np.max(np.abs(ref))
    assert np.all(np.isfinite(post.draw(0, 4)))
    g = bm.grid_map(model, np.linspace(0, np.pi / 2, 19), 1e-4, 2.0, 1.0)
    assert np.all(np.isfinite(g.coeffs))


@pytest.mark.parametrize(("sigma_ast", "sigma_flux"), [(1e-6, 1.0), (1.0, 1e-6), (1e-3, 1e-3)])
def test_evidence_and_posterior_with_channel_noise_a_million_apart(sigma_ast, sigma_flux):
    """Astrometry in the wrong units, or a near-noiseless channel, must not bias anything.

    (Found in review: a rank cut on the unscaled Gram dropped the noisier channel, and the
    y^T D^-1 y - w^T S^-1 w form cancelled for a precise channel; mpmath is the reference.)
    """
    rng = np.random.default_rng(3)
    L, n = 4, 40
    t = np.sort(rng.uniform(0, 3, n))
    a = bm.spot(L, 0.3, 0.5, 0.2)
    x, y = np.split(bm.design_matrix(L, 0.7, t) @ a, 2)
    f = bm.design_matrix(L, 0.7, t, kind="photometry") @ a
    ast = bm.AstrometricData(t, x + sigma_ast * rng.normal(size=n),
                             y + sigma_ast * rng.normal(size=n), sigma_ast)
    pho = bm.PhotometricData(t, f + sigma_flux * rng.normal(size=n), sigma_flux)
    model = bm.SurfaceModel(L, astrometry=ast, photometry=pho)
    A = model.design(0.7)
    var = bm.prior_variance(L, 1e2, 1.0, 2.0)
    ref = _mp_log_evidence(A, model.y, np.sqrt(model.noise_variance), var, dps=40)
    assert model.log_evidence(0.7, 1e2, 1.0, 2.0) == pytest.approx(ref, rel=1e-10)
    post = model.posterior(0.7, 1e2, 1.0, 2.0)
    P = np.diag(1 / var) + A.T @ (A / model.noise_variance[:, None])
    mean = np.linalg.solve(P, A.T @ (model.y / model.noise_variance))
    sd = np.sqrt(np.diag(np.linalg.inv(P)))
    assert np.max(np.abs(post.mean - mean)) < 1e-5 * np.max(np.abs(mean))
    np.testing.assert_allclose(post.std, sd, rtol=1e-5)
