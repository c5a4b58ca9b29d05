"""The noise model for real data: σ² → s²σ² + ε² per channel kind, in the exact evidence.

Every evidence is checked against the dense Gaussian N(y; 0, D(s, ε) + A Σ Aᵀ [+ N S Nᵀ])
built from :func:`bayesmap.design_matrix` and the data's own σ, never from the engine.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

import bayesmap as bm
from bayesmap.model import noise as noise_module

L, BETA, LAM, GAMMA, KAPPA, P = 3, 0.6, 40.0, 1.0, 2.0, 1.3


def _joint(seed: int = 0, uniform: bool = False, **kw: object) -> bm.SurfaceModel:
    """Astrometry and photometry of a spotted star with σ that vary row by row (or not)."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 8.0, 70))
    a = bm.spot(L, 0.4, 0.5, 0.2)
    x, y, f = (bm.design_matrix(L, BETA, t, period=P, kind=k) @ a for k in ("x", "y", "flux"))
    sa = np.full(t.size, 4e-3) if uniform else rng.uniform(2e-3, 6e-3, t.size)
    sf = np.full(t.size, 3e-3) if uniform else rng.uniform(1e-3, 5e-3, t.size)
    # the data's noise is 1.4x and 2e-3 above what their σ say
    ax = x + 1.4 * sa * rng.standard_normal(t.size)
    ay = y + 1.4 * sa * rng.standard_normal(t.size)
    ff = f + np.hypot(sf, 2e-3) * rng.standard_normal(t.size)
    return bm.SurfaceModel(L, period=P, astrometry=bm.AstrometricData(t, ax, ay, sa),
                           photometry=bm.PhotometricData(t, ff, sf), **kw)


def _dense(model: bm.SurfaceModel, variance: np.ndarray, period: float = P,
           lam: float = LAM) -> float:
    A = model.design(BETA, period=period)
    C = np.diag(variance) + A @ np.diag(bm.prior_variance(L, lam, GAMMA, KAPPA)) @ A.T
    return float(stats.multivariate_normal(np.zeros(model.y.size), C).logpdf(model.y))


def _variance(model: bm.SurfaceModel, s_ast: float, s_pho: float, e_pho: float) -> np.ndarray:
    sigma = np.sqrt(model.noise_variance)
    n = model.channels[0].size
    scale = np.concatenate([np.full(2 * n, s_ast), np.full(n, s_pho)])
    excess = np.concatenate([np.zeros(2 * n), np.full(n, e_pho)])
    return (scale * sigma) ** 2 + excess**2


@pytest.mark.parametrize("uniform", [False, True])
@pytest.mark.parametrize(("s_ast", "s_pho", "e_pho"), [(1.0, 1.0, 0.0), (1.4, 0.7, 2e-3),
                                                      (0.3, 3.0, 1e-2)])
def test_noise_scale_and_excess_evidence_is_the_dense_gaussian(uniform: bool, s_ast: float,
                                                               s_pho: float, e_pho: float) -> None:
    model = _joint(uniform=uniform, noise_scale=True, excess_noise=["photometry"])
    assert [p.name for p in model.parameters][-3:] == [
        "noise_scale_astrometry", "noise_scale_photometry", "excess_noise_photometry"]
    got = model.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA,
                             noise_scale_astrometry=s_ast, noise_scale_photometry=s_pho,
                             excess_noise_photometry=e_pho)
    variance = _variance(model, s_ast, s_pho, e_pho)
    # the dense float64 reference itself loses ~5e-10 at s = 0.3 (C ill-conditioned) ...
    assert got == pytest.approx(_dense(model, variance), rel=1e-9)
    # ... and the standard engine on channels whose σ are the rescaled ones (its certified
    # fixed-period path) agrees to rounding
    n, sd = model.channels[0].size, np.sqrt(variance)
    rescaled = [bm.Channel.create(c.name, c.times, c.values, sd[i * n:(i + 1) * n], c.projection,
                                  kind=c.kind) for i, c in enumerate(model.channels)]
    ref = bm.SurfaceModel(L, period=P, channels=rescaled)
    assert got == pytest.approx(ref.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA),
                                rel=1e-11)


def test_uniform_sigma_makes_one_block_per_kind_and_distinct_sigma_one_per_value() -> None:
    for uniform, blocks in ((True, 2), (False, 1 + 70)):
        model = _joint(uniform=uniform, noise_scale=True, excess_noise=["photometry"])
        assert model.engine.noise_layout.n_blocks == blocks


def test_a_batch_of_noise_parameters_equals_one_at_a_time_and_the_row_form(monkeypatch) -> None:
    model = _joint(noise_scale=["astrometry"], excess_noise=["photometry"])
    s = np.array([0.5, 1.0, 2.0, 1.3])
    e = np.array([0.0, 1e-3, 5e-3, 2e-2])
    args = {"beta": BETA, "lam": LAM, "gamma": GAMMA, "kappa": KAPPA}
    batch = model.log_evidence(**args, noise_scale_astrometry=s, excess_noise_photometry=e)
    one = [model.log_evidence(**args, noise_scale_astrometry=a, excess_noise_photometry=b)
           for a, b in zip(s, e)]
    np.testing.assert_allclose(batch, one, rtol=1e-10)
    monkeypatch.setattr(noise_module, "STACK_MAX", 0)  # the per-set row form, no stack
    rows = _joint(noise_scale=["astrometry"], excess_noise=["photometry"])
    assert not rows.engine.noise_layout.stacked
    np.testing.assert_allclose(
        rows.log_evidence(**args, noise_scale_astrometry=s, excess_noise_photometry=e), batch,
        rtol=1e-10)


def test_unit_noise_equals_the_model_without_a_noise_model() -> None:
    plain = _joint()
    noisy = _joint(noise_scale=True, excess_noise=True)
    args = {"beta": BETA, "lam": LAM, "gamma": GAMMA, "kappa": KAPPA}
    assert noisy.log_evidence(**args, noise_scale_astrometry=1.0, noise_scale_photometry=1.0,
                              excess_noise_astrometry=0.0, excess_noise_photometry=0.0) == \
        pytest.approx(plain.log_evidence(**args), rel=1e-10)


def test_noise_at_another_period_is_the_dense_gaussian() -> None:
    model = _joint(noise_scale=True, excess_noise=["photometry"])
    got = model.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA, period=1.1 * P,
                             noise_scale_astrometry=1.2, noise_scale_photometry=0.8,
                             excess_noise_photometry=3e-3)
    ref = _dense(model, _variance(model, 1.2, 0.8, 3e-3), period=1.1 * P)
    assert got == pytest.approx(ref, rel=1e-10)


def test_noise_with_gaia_nuisances_is_the_dense_gaussian() -> None:
    rng = np.random.default_rng(3)
    n, theta = 90, 0.3
    t = np.sort(rng.uniform(-600.0, 600.0, n))
    psi = rng.uniform(-np.pi, np.pi, n)
    fpar = np.sin(2 * np.pi * t / 365.25 + 0.3) * np.sin(psi + 0.5)
    sigma = rng.uniform(1e-3, 3e-3, n)
    w = theta * bm.design_matrix(L, 0.6, t, period=3.1, kind="along_scan", position_angle=2.2,
                                 scan_angle=psi) @ bm.spot(L, 0.3, 0.5, 0.2)
    data = bm.AlongScanData(t, w + 1.5 * sigma * rng.standard_normal(n), sigma, psi,
                            parallax_factor=fpar)
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=theta,
                            noise_scale=True, excess_noise=True)
    s, e = 1.3, 1.5e-3
    got = model.log_evidence(beta=0.6, lam=LAM, gamma=GAMMA, kappa=KAPPA, position_angle=2.2,
                             noise_scale_along_scan=s, excess_noise_along_scan=e)
    A = model.design(0.6, 2.2, theta, period=3.1)
    N = model.nuisances.columns * model.nuisances.sd
    C = (np.diag((s * sigma) ** 2 + e**2) + A @ np.diag(bm.prior_variance(L, LAM, GAMMA, KAPPA))
         @ A.T)
    # the broad nuisances by the determinant lemma and Woodbury around a dense Cholesky of C
    Lc = np.linalg.cholesky(C)
    Gn = np.linalg.solve(Lc, N)
    u = Gn.T @ np.linalg.solve(Lc, model.y)
    M = np.eye(N.shape[1]) + Gn.T @ Gn
    ref = (float(stats.multivariate_normal(np.zeros(n), C).logpdf(model.y))
           - 0.5 * np.linalg.slogdet(M)[1] + 0.5 * float(u @ np.linalg.solve(M, u)))
    assert got == pytest.approx(ref, rel=1e-9)


def test_the_posterior_under_the_noise_model_is_the_dense_conditional() -> None:
    model = _joint(noise_scale=True, excess_noise=["photometry"])
    args = {"beta": BETA, "lam": LAM, "gamma": GAMMA, "kappa": KAPPA,
            "noise_scale_astrometry": 1.4, "noise_scale_photometry": 0.9,
            "excess_noise_photometry": 2e-3}
    post = model.posterior(**args)
    A = model.design(BETA)
    Dinv = 1.0 / _variance(model, 1.4, 0.9, 2e-3)
    S_inv = np.diag(1.0 / bm.prior_variance(L, LAM, GAMMA, KAPPA))
    cov = np.linalg.inv(S_inv + A.T @ (Dinv[:, None] * A))
    np.testing.assert_allclose(post.cov, cov, rtol=1e-8, atol=1e-12 * np.abs(cov).max())
    np.testing.assert_allclose(post.mean, cov @ (A.T @ (Dinv * model.y)), rtol=1e-8,
                               atol=1e-10 * np.abs(post.mean).max())


def test_the_evidence_recovers_an_understated_sigma() -> None:
    # σ stated 1.4x too small for the astrometry and 2e-3 of excess on the photometry: the
    # evidence over a grid of (s, ε), the rest at the truth, peaks near them (90 rows a kind)
    model = _joint(seed=4, noise_scale=["astrometry"], excess_noise=["photometry"])
    s = np.linspace(0.8, 2.2, 57)
    e = np.linspace(0.0, 6e-3, 61)
    logz = model.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA,
                              noise_scale_astrometry=s[:, None], excess_noise_photometry=e[None])
    post = np.exp(logz - logz.max())
    ps, pe = post.sum(axis=1), post.sum(axis=0)
    mean_s, mean_e = float(s @ ps / ps.sum()), float(e @ pe / pe.sum())
    sd_s = float(np.sqrt(((s - mean_s) ** 2) @ ps / ps.sum()))
    sd_e = float(np.sqrt(((e - mean_e) ** 2) @ pe / pe.sum()))
    assert abs(mean_s - 1.4) < 3 * sd_s and sd_s < 0.15
    assert abs(mean_e - 2e-3) < 3 * sd_e and sd_e < 1.5e-3


def test_noise_parameters_are_declared_with_priors_units_and_a_config() -> None:
    model = _joint(noise_scale=["photometry"], excess_noise=["astrometry"])
    by_name = {p.name: p for p in model.parameters}
    scale, excess = by_name["noise_scale_photometry"], by_name["excess_noise_astrometry"]
    assert scale.domain == (0.0, np.inf) and scale.fixed is None
    assert "R★" in excess.text and excess.prior.sd == pytest.approx(
        3 * np.median(model.channels[0].sigma))
    cfg = model.config()
    assert cfg["noise"] == {"noise_scale": ["photometry"], "excess_noise": ["astrometry"]}
    again = bm.SurfaceModel.from_config(cfg, model.channels)
    args = {"beta": BETA, "lam": LAM, "gamma": GAMMA, "kappa": KAPPA,
            "noise_scale_photometry": 1.2, "excess_noise_astrometry": 1e-3}
    assert again.log_evidence(**args) == model.log_evidence(**args)
    # out of the domain: −inf, never NaN
    assert model.log_evidence(**{**args, "noise_scale_photometry": 0.0}) == -np.inf
    assert model.log_evidence(**{**args, "excess_noise_astrometry": -1e-3}) == -np.inf
    with pytest.raises(ValueError, match="expected noise_scale for channel kinds"):
        _joint(noise_scale=["along_scan"])
    with pytest.raises(ValueError, match="noise_scale_photometry"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA,
                           excess_noise_astrometry=1e-3)


def test_real_gaia_data_under_the_noise_model_stay_on_the_certified_cholesky(monkeypatch) -> None:
    # the five nuisances' broad priors put diag(S) near 1e10; the Jacobi-scaled certificate keeps
    # those sets off the O(N r²) QR, and the result is the standard engine's on rescaled σ
    from pathlib import Path

    from bayesmap.model import engine as engine_module

    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    data = bm.read_gaia_epoch_astrometry(sample)
    model = bm.SurfaceModel(3, 3.0, along_scan=data, angular_radius=0.1, noise_scale=True,
                            excess_noise=True)
    rng = np.random.default_rng(2)
    K = 16
    args = {"beta": rng.uniform(-1.2, 1.2, K), "lam": 10 ** rng.uniform(0, 4, K), "gamma": 1.0,
            "kappa": rng.uniform(0, 4, K), "position_angle": rng.uniform(0, 6.28, K),
            "noise_scale_along_scan": rng.uniform(0.8, 1.6, K),
            "excess_noise_along_scan": rng.uniform(0.0, 0.1, K)}
    calls = []
    real_qr = engine_module.ev.qr_terms
    monkeypatch.setattr(engine_module.ev, "qr_terms",
                        lambda *a, **k: calls.append(1) or real_qr(*a, **k))
    got = model.log_evidence(**args)
    assert len(calls) == 0
    for k in range(4):
        sd = np.sqrt((args["noise_scale_along_scan"][k] * data.sigma) ** 2
                     + args["excess_noise_along_scan"][k] ** 2)
        rescaled = bm.AlongScanData(data.times, data.w, sd, data.scan_angle, data.parallax_factor,
                                    unit="mas")
        ref = bm.SurfaceModel(3, 3.0, along_scan=rescaled, angular_radius=0.1)
        one = {n: (v[k] if np.ndim(v) else v) for n, v in args.items()
               if not n.startswith(("noise", "excess"))}
        assert got[k] == pytest.approx(ref.log_evidence(**one), rel=1e-11, abs=1e-8)


def _parallax_interval(model: bm.SurfaceModel, fixed: dict, s_grid: np.ndarray | None
                       ) -> tuple[float, float]:
    """The exact 90% interval of the parallax at fixed (β, Ω, λ, κ): the mixture over the
    noise scale's grid posterior (log-uniform prior: uniform on the log grid), or σ exact."""
    if s_grid is None:
        post = model.nuisance_posterior(**fixed)
        j = post.names.index("parallax")
        return (post.mean[j] - 1.6449 * post.std[j], post.mean[j] + 1.6449 * post.std[j])
    logz = model.log_evidence(**fixed, noise_scale_along_scan=s_grid)
    w = np.exp(logz - logz.max())
    w /= w.sum()
    from scipy import stats as st

    parts = []
    for s, wk in zip(s_grid, w):
        if wk > 1e-6:
            post = model.nuisance_posterior(**fixed, noise_scale_along_scan=float(s))
            j = post.names.index("parallax")
            parts.append((wk, post.mean[j], post.std[j]))
    wk, m, sd = (np.array(v) for v in zip(*parts))
    xs = np.linspace((m - 6 * sd).min(), (m + 6 * sd).max(), 4001)
    cdf = np.sum(wk[:, None] * st.norm.cdf((xs[None] - m[:, None]) / sd[:, None]), axis=0)
    cdf /= cdf[-1]
    return float(np.interp(0.05, cdf, xs)), float(np.interp(0.95, cdf, xs))


def test_the_noise_scale_makes_parallax_intervals_honest_when_sigma_is_understated() -> None:
    # Gaia-like data of a spotted star (a spot, not a draw from the prior) whose stated σ is
    # 1.5x too small: with σ taken as exact the 90% parallax intervals cover ~73% (|z| <
    # 1.645/1.5; measured 0.727 on 300 stars); with the noise scale marginalised, ~90%
    rng = np.random.default_rng(7)
    truth = bm.spot(3, 0.35, 0.6, 0.4)
    s_grid = np.exp(np.linspace(np.log(0.7), np.log(3.0), 48))
    hits_exact = hits_noise = 0
    n_stars = 200
    for _ in range(n_stars):
        t, psi, fpar = bm.gaia_scan_law(n_pairs=30, rng=rng)
        parallax = float(rng.uniform(2.0, 20.0))
        data = bm.observe_along_scan(truth, 0.5, t, psi, sigma=0.06, angular_radius=0.2,
                                     parallax_factor=fpar, period=4.1, position_angle=1.0,
                                     astrometric={"parallax": parallax, "pmra": 5.0}, rng=rng)
        stated = bm.AlongScanData(data.times, data.w, data.sigma / 1.5, data.scan_angle,
                                  data.parallax_factor)
        fixed = {"beta": 0.5, "lam": 30.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 1.0}
        exact = bm.SurfaceModel(3, 4.1, along_scan=stated, angular_radius=0.2)
        noisy = bm.SurfaceModel(3, 4.1, along_scan=stated, angular_radius=0.2, noise_scale=True)
        lo, hi = _parallax_interval(exact, fixed, None)
        hits_exact += lo <= parallax <= hi
        lo, hi = _parallax_interval(noisy, fixed, s_grid)
        hits_noise += lo <= parallax <= hi
    # binomial sd at n = 200: 0.021 at 0.9, 0.031 at 0.73
    assert 0.82 <= hits_noise / n_stars <= 0.97, hits_noise
    assert hits_exact / n_stars <= 0.82, hits_exact
