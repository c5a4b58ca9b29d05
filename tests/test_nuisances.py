"""Linear nuisances and angular units: offsets, parallax, proper motion and θ★ in the exact
evidence."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

import bayesmap as bm
from bayesmap.output import summaries

L = 4
THETA = 0.3  # mas: a nearby M dwarf


def _gaia_like(rng: np.random.Generator, *, n: int = 80, beta: float = 0.6, omega: float = 2.2,
               nuisance: dict | None = None, sigma: float = 2e-3, theta: float = THETA,
               coeffs: np.ndarray | None = None) -> tuple[bm.AlongScanData, np.ndarray]:
    """Along-scan data in mas: a spotted star turned by Ω and scaled by θ★, plus the five
    nuisances."""
    t = np.sort(rng.uniform(-600.0, 600.0, n))  # days from J2017.5
    psi = rng.uniform(-np.pi, np.pi, n)
    fpar = np.sin(2 * np.pi * t / 365.25 + 0.3) * np.sin(psi + 0.5)
    a = bm.spot(L, 0.3, 0.5, 0.2) if coeffs is None else coeffs
    w = theta * bm.design_matrix(L, beta, t, period=3.1, kind="along_scan", position_angle=omega,
                                 scan_angle=psi) @ a
    clean = bm.AlongScanData(t, np.zeros(n), sigma, psi, parallax_factor=fpar)
    names, N = clean.nuisance_design()
    b = np.array([(nuisance or {}).get(k, 0.0) for k in names])
    y = w + N @ b + sigma * rng.standard_normal(n)
    return bm.AlongScanData(t, y, sigma, psi, parallax_factor=fpar), b


def _dense(model: bm.SurfaceModel, beta: float, omega: float, theta: float, lam: float) -> float:
    """log N(y; 0, C0 + N S Nᵀ), C0 = D + A Σ Aᵀ dense, with explicit nuisance columns N.

    The broad nuisance prior makes C0 + N S Nᵀ too ill-conditioned to factor directly, so the
    nuisances are added by the determinant lemma and Woodbury around a dense Cholesky of C0.
    """
    A = model.design(beta, omega, theta)
    C0 = np.diag(model.noise_variance) + A @ np.diag(bm.prior_variance(L, lam, 1.0, 2.0)) @ A.T
    base = float(stats.multivariate_normal(np.zeros(model.y.size), C0).logpdf(model.y))
    Lc = np.linalg.cholesky(C0)
    G = np.linalg.solve(Lc, model.nuisances.columns * model.nuisances.sd)  # C0^-½ N S^½
    u = G.T @ np.linalg.solve(Lc, model.y)
    M = np.eye(G.shape[1]) + G.T @ G
    return base - 0.5 * np.linalg.slogdet(M)[1] + 0.5 * float(u @ np.linalg.solve(M, u))


def test_the_five_standard_nuisances_are_marginalised_by_default() -> None:
    data, _ = _gaia_like(np.random.default_rng(0))
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    assert model.nuisances.names == ("ra_offset", "dec_offset", "parallax", "pmra", "pmdec")
    assert {p.name: p.fixed for p in model.parameters}["angular_radius"] == THETA
    # fixed at the given value unless given a prior


@pytest.mark.parametrize(("beta", "omega", "theta"), [(0.6, 2.2, THETA), (-0.9, 5.0, 0.5),
                                                      (0.0, 0.3, 0.2), (np.pi / 2, 1.0, THETA)])
def test_evidence_with_nuisances_and_theta_equals_the_dense_gaussian(beta: float, omega: float,
                                                                     theta: float) -> None:
    # nuisances of the size of the spot signal keep the float64 reference itself exact (with
    # mas-size ones its y^T C0^-1 y ~ 1e9 cancels against the Woodbury term at ~1e-6; see the next
    # test for those)
    data, _ = _gaia_like(np.random.default_rng(1),
                         nuisance={"ra_offset": 3e-3, "parallax": 1e-2, "pmdec": -4e-2})
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    got = model.log_evidence(beta, 1e2, 1.0, 2.0, omega, theta)
    assert got == pytest.approx(_dense(model, beta, omega, theta, 1e2), rel=1e-8)


def test_evidence_with_large_nuisance_signals_against_high_precision() -> None:
    """Parallax and proper motion of tens of mas against µas noise: mpmath at 40 digits is the
    reference."""
    import mpmath as mp

    data, _ = _gaia_like(np.random.default_rng(1), n=40,
                         nuisance={"ra_offset": 3.0, "parallax": 12.0, "pmdec": -40.0})
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    beta, omega = 0.6, 2.2
    A = model.design(beta, omega, THETA)
    N = model.nuisances.columns
    C = (np.diag(model.noise_variance) + A @ np.diag(bm.prior_variance(L, 1e2, 1.0, 2.0)) @ A.T)
    with mp.workdps(40):
        Cm = mp.matrix(C.tolist()) + mp.matrix(N.tolist()) \
            * mp.diag([mp.mpf(v) ** 2 for v in model.nuisances.sd]) \
            * mp.matrix(N.T.tolist())
        Lm = mp.cholesky(Cm)
        z = mp.lu_solve(Lm, mp.matrix(model.y.tolist()))
        logdet = 2 * mp.fsum(mp.log(Lm[i, i]) for i in range(Lm.rows))
        ref = float(-0.5 * (mp.fsum(zi**2 for zi in z) + logdet + len(model.y) * mp.log(2 * mp.pi)))
    assert model.log_evidence(beta, 1e2, 1.0, 2.0, omega, THETA) == pytest.approx(ref, rel=1e-8)


def test_with_the_map_switched_off_the_nuisances_are_the_weighted_least_squares_solution() -> None:
    truth = {"ra_offset": 1.5, "dec_offset": -0.7, "parallax": 25.0, "pmra": 110.0, "pmdec": -60.0}
    data, b = _gaia_like(np.random.default_rng(2), nuisance=truth, theta=1e-9)
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    post = model.nuisance_posterior(0.6, 1e30, 1.0, 2.0, 2.2)  # λ = 1e30: no map
    names, N = data.nuisance_design()
    Wt = N / data.sigma[:, None]
    cov = np.linalg.inv(Wt.T @ Wt)  # the WLS formal covariance
    mean = cov @ (Wt.T @ (data.w / data.sigma))
    assert post.names == names
    np.testing.assert_allclose(post.mean, mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(post.cov, cov, rtol=1e-5)
    # and it recovers the truth within its errors
    assert np.all(np.abs(post.mean - b) < 5 * post.std)


def test_the_nuisances_are_recovered_alongside_the_map() -> None:
    truth = {"ra_offset": 0.8, "dec_offset": -1.1, "parallax": 30.0, "pmra": -75.0, "pmdec": 20.0}
    data, b = _gaia_like(np.random.default_rng(3), nuisance=truth)
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    post = model.nuisance_posterior(0.6, 1e2, 1.0, 2.0, 2.2)
    z = (post.mean - b) / post.std
    assert np.all(np.abs(z) < 4), z
    m = model.posterior(0.6, 1e2, 1.0, 2.0, 2.2)
    assert m.mean.shape == (bm.n_coeffs(L),) and m.draw(0, 3).shape == (3, bm.n_coeffs(L))


def test_theta_and_nuisances_survive_the_run_file(tmp_path) -> None:
    data, _ = _gaia_like(np.random.default_rng(4), nuisance={"parallax": 10.0})
    model = bm.SurfaceModel(L, period=3.1, along_scan=data, angular_radius=THETA)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=16, nsteps=60, seed=2, progress=False,
                        priors={"angular_radius": bm.Normal(THETA, 0.03, 0.0, 1.0)})
    assert "angular_radius" in res.free
    bm.save(res, tmp_path / "posterior.nc")
    back, idata = bm.load(tmp_path / "posterior.nc")
    assert (back.model.nuisances.names == model.nuisances.names
            and back.model.angular_radius == THETA)
    np.testing.assert_array_equal(back.model.nuisances.columns, model.nuisances.columns)
    args = (0.6, 1e2, 1.0, 2.0, 2.2, 0.31)
    assert back.model.log_evidence(*args) == model.log_evidence(*args)
    assert "angular_radius" in idata.posterior


def test_nuisance_and_angular_radius_errors() -> None:
    data, _ = _gaia_like(np.random.default_rng(5))
    plain = bm.SurfaceModel(L, period=3.1, along_scan=data, nuisances=False)
    with pytest.raises(ValueError, match="no angular_radius for a model in stellar radii"):
        plain.log_evidence(0.3, 1e2, 1.0, 2.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="has none"):
        plain.nuisance_posterior(0.3, 1e2, 1.0, 2.0, 1.0)
    with pytest.raises(ValueError, match="one value per stacked data row"):
        bm.SurfaceModel(L, along_scan=data, nuisance_columns={"jump": np.ones(3)})
    with pytest.raises(ValueError, match="all zero"):
        bm.SurfaceModel(L, along_scan=data, nuisance_columns={"jump": np.zeros(len(data))})
    with pytest.raises(ValueError, match="angular_radius"):
        bm.SurfaceModel(L, along_scan=data, angular_radius=-1.0)
    extra = bm.SurfaceModel(L, along_scan=data,
                            nuisance_columns={"jump": (data.times > 0).astype(float)})
    assert extra.nuisances.names[-1] == "jump"


def _prior_star(rng: np.random.Generator, L_: int, lam: float, n_pairs: int, motion) -> tuple:
    """An isotropic spin axis, a GMRF map, ``motion(rng)`` nuisances: joint along-scan + photometry
    model."""
    beta, omega = float(np.arcsin(rng.uniform(-1, 1))), float(rng.uniform(0, 2 * np.pi))
    truth = motion(rng)
    t, psi, fpar = bm.gaia_scan_law(n_pairs=n_pairs, rng=rng)
    a = bm.gmrf(L_, lam, 1.0, 2.0, rng, mean_variance=1.0)
    # data from the model under test (a coverage check): the linear observable; a prior draw's
    # flux can also be <= 0, where the exact photocentre is undefined
    data = bm.observe_along_scan(a, beta, t, psi, position_angle=omega, angular_radius=THETA,
                                 sigma=3e-3, parallax_factor=fpar, period=3.1, astrometric=truth,
                                 rng=rng, photocentre="linear")
    f = bm.design_matrix(L_, beta, t, period=3.1, kind="photometry") @ a
    ph = bm.PhotometricData(t, f + 3e-3 * rng.standard_normal(t.size), 3e-3)
    model = bm.SurfaceModel(L_, period=3.1, along_scan=data, photometry=ph, angular_radius=THETA,
                            mean_variance=1.0)
    return beta, omega, truth, model


def test_joint_gaia_like_fits_cover_beta_omega_parallax_and_proper_motion() -> None:
    """20 isotropic spin axes, GMRF maps, parallax and proper motion on a Gaia-like scan pattern.

    The exact posterior at fixed hyperparameters: (β, Ω) on a grid, and the nuisances as the
    mixture over that grid of their conditional Gaussians.  Each 90% interval must cover
    its truth at about the nominal rate (binomial(20, 0.9): P(hits <= 14) = 1.1%).
    """
    from scipy.special import ndtr

    rng = np.random.default_rng(12)
    lam, L_, trials = 30.0, 4, 20
    hits = {"beta": 0, "position_angle": 0, "parallax": 0, "pmra": 0, "pmdec": 0}
    betas = np.linspace(-np.pi / 2, np.pi / 2, 61)
    omegas = np.arange(48) * (2 * np.pi / 48)
    B, O = np.meshgrid(betas, omegas, indexing="ij")
    for _ in range(trials):
        beta, omega, truth, model = _prior_star(rng, L_, lam, 40, lambda r: {
            "ra_offset": r.normal(0, 0.5), "dec_offset": r.normal(0, 0.5),
            "parallax": r.uniform(5, 60),
            "pmra": r.normal(0, 100), "pmdec": r.normal(0, 100)})
        logp = np.asarray(model.log_evidence(B, lam, 1.0, 2.0, O)) + np.log(np.cos(B) + 1e-300)
        p = np.exp(logp - logp.max())
        p /= p.sum()
        lo, hi = np.interp([0.05, 0.95], np.cumsum(p.sum(axis=1)), betas)
        hits["beta"] += lo - 0.03 <= beta <= hi + 0.03
        po = p.sum(axis=0)
        keep = np.argsort(-po)[: np.searchsorted(np.cumsum(np.sort(po)[::-1]), 0.9) + 1]
        hits["position_angle"] += (
            int(np.argmin(np.abs(np.angle(np.exp(1j * (omegas - omega)))))) in keep)
        # nuisances: the mixture over the grid points that hold 99.9% of the mass
        order = np.argsort(-p.ravel())
        top = order[: np.searchsorted(np.cumsum(p.ravel()[order]), 0.999) + 1]
        w = p.ravel()[top] / p.ravel()[top].sum()
        posts = [model.nuisance_posterior(B.ravel()[i], lam, 1.0, 2.0, O.ravel()[i]) for i in top]
        for name in ("parallax", "pmra", "pmdec"):
            j = posts[0].names.index(name)
            cdf = sum(wi * ndtr((truth[name] - q.mean[j]) / q.std[j]) for wi, q in zip(w, posts))
            hits[name] += 0.05 <= cdf <= 0.95
    print("coverage over", trials, "simulations:", hits)
    assert all(h >= 15 for h in hits.values()), hits


@pytest.mark.slow
def test_emcee_joint_fits_cover_beta_omega_and_the_parallax_over_20_simulations() -> None:
    """The sampler, not only the exact grid: 20 Gaia-like data sets drawn from the prior, emcee over
    (β, Ω) at fixed hyperparameters, and the nuisances from the mixture over the kept draws."""
    import warnings

    rng = np.random.default_rng(21)
    lam, L_, trials = 30.0, 3, 20
    hits = {"beta": 0, "position_angle": 0, "parallax": 0}
    for _ in range(trials):
        beta, omega, truth, model = _prior_star(rng, L_, lam, 30, lambda r: {
            "parallax": r.uniform(5, 60), "pmra": r.normal(0, 100), "pmdec": r.normal(0, 100)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bm.ShortChainWarning)
            res = bm.sample(model, nwalkers=16, nsteps=400, seed=int(rng.integers(1 << 30)),
                            progress=False, fixed={"lam": lam, "gamma": 1.0, "kappa": 2.0})
        d = res.draws(flat=True)
        lo, hi = np.percentile(d["beta"], [5, 95])
        hits["beta"] += lo <= beta <= hi
        # Ω: central interval about the circular mean
        c = np.angle(np.mean(np.exp(1j * d["position_angle"])))
        lo, hi = np.percentile(np.angle(np.exp(1j * (d["position_angle"] - c))), [5, 95])
        hits["position_angle"] += lo <= np.angle(np.exp(1j * (omega - c))) <= hi
        s = summaries.nuisance_summary(res, max_draws=100)
        assert s is not None
        hits["parallax"] += s["parallax"][2] <= truth["parallax"] <= s["parallax"][3]
    print("coverage over", trials, "simulations:", hits)
    assert all(h >= 15 for h in hits.values()), hits


@pytest.mark.parametrize("L_", [4, 5, 8])
@pytest.mark.parametrize("beta", [0.0, 0.5, np.pi / 2])
def test_a_y_offset_is_degenerate_with_the_m0_y_row_except_pole_on(L_: int, beta: float) -> None:
    t = np.sort(np.random.default_rng(0).uniform(0.0, 3.0, 60))
    n = t.size
    A = bm.design_matrix(L_, beta, t)
    ox = np.r_[np.ones(n), np.zeros(n)][:, None]
    oy = np.r_[np.zeros(n), np.ones(n)][:, None]

    def rank(M: np.ndarray) -> int:
        return int(np.linalg.matrix_rank(M, tol=1e-9 * np.linalg.norm(M, 2)))

    r = rank(A)
    # X has no m = 0 part: an X offset is always identified
    assert rank(np.hstack([A, ox])) == r + 1
    pole_on = np.isclose(beta, np.pi / 2)
    assert rank(np.hstack([A, oy])) == r + (1 if pole_on else 0)  # Y's m = 0 row absorbs a Y offset
    assert rank(np.hstack([A, ox, oy])) == r + (2 if pole_on else 1)
