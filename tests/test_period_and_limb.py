"""The model with limb darkening and a free period: the evidence against the dense Gaussian and
against a model built at that period, both paths of the frequency sums against the rows, the
physical support, and recovery of a sampled period at its Fisher width."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import bayesmap as bm
from bayesmap.model.gram import PeriodGram, whiten

L = 4
P_TRUE = 1.7


def _data(law=(), *, n=70, seed=0, span=12.0, snr=40.0, period=P_TRUE, L_sim=L):
    """Joint data of a spot with limb darkening ``law`` (noise at SNR per channel)."""
    rng = np.random.default_rng(seed)
    c = bm.spot(L_sim, 0.3, 0.5, 0.4)
    t = np.sort(rng.uniform(0.0, span, n))
    A = bm.design_matrix(L_sim, 0.6, t, period, kind="astrometry", limb_darkening=law)
    F = bm.design_matrix(L_sim, 0.6, t, period, kind="photometry", limb_darkening=law)
    xy, f = A @ c, F @ c
    mod = c.copy()
    mod[0] = 0
    sx, sy = (float(np.linalg.norm(v)) / snr for v in ((A @ mod)[:n], (A @ mod)[n:]))
    sf = float(np.linalg.norm(F @ mod)) / snr
    e = rng.standard_normal((3, n))
    ast = bm.AstrometricData(t, xy[:n] + sx * e[0], xy[n:] + sy * e[1], sx, sigma_y=sy)
    return c, ast, bm.PhotometricData(t, f + sf * e[2], sf)


def _dense(model, beta, lam, kappa, period, law):
    A = np.concatenate([bm.design_matrix(model.L, beta, c.times, period,
                                         kind="astrometry" if c.name != "flux" else "photometry",
                                         limb_darkening=law)[
                            (slice(None, c.size) if c.name == "x" else slice(c.size, None))
                            if c.name != "flux" else slice(None)]
                        for c in model.channels])
    S = bm.prior_variance(model.L, lam, 1.0, kappa)
    C = np.diag(np.concatenate([c.sigma for c in model.channels]) ** 2) + (A * S) @ A.T
    return multivariate_normal(np.zeros(C.shape[0]), C).logpdf(model.y)


@pytest.mark.parametrize("law", [(), (0.5,), (0.4, 0.25)])
@pytest.mark.parametrize("period", [P_TRUE, 1.7004, 1.9])
def test_evidence_with_limb_darkening_and_any_period_is_the_dense_gaussian(law, period):
    _, ast, ph = _data(law)
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph, limb_darkening=law)
    for beta, lam, kappa in ((0.6, 1e3, 3.0), (-0.3, 10.0, 2.0)):
        got = model.log_evidence(beta, lam, 1.0, kappa, period=period)
        # the dense Gaussian itself is good to ~1e-7 here (measured: a model built at that period
        # agrees with the free-period evidence to 1e-9)
        assert got == pytest.approx(_dense(model, beta, lam, kappa, period, law),
                                    rel=1e-9, abs=1e-7)


def test_free_period_equals_a_model_built_at_that_period():
    _, ast, ph = _data((0.3, 0.2))
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph, limb_darkening=(0.3, 0.2))
    periods = np.array([P_TRUE, P_TRUE * (1 + 1e-5), P_TRUE * 1.002, 1.5, 2.3])
    beta = np.linspace(-1.0, 1.2, periods.size)
    got = model.log_evidence(beta, 300.0, 1.0, 2.5, period=periods)
    for P, b, g in zip(periods, beta, got):
        ref = bm.SurfaceModel(L, P, astrometry=ast, photometry=ph, limb_darkening=(0.3, 0.2))
        assert g == pytest.approx(ref.log_evidence(b, 300.0, 1.0, 2.5), abs=1e-8)
        post, post_ref = (model.posterior(b, 300.0, 1.0, 2.5, period=P),
                          ref.posterior(b, 300.0, 1.0, 2.5))
        np.testing.assert_allclose(post.mean, post_ref.mean, atol=1e-10)


def test_free_period_with_sky_frame_data_and_nuisances():
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.0, 600.0, 90))
    psi = rng.uniform(-np.pi, np.pi, t.size)
    c = bm.spot(L, 0.3, 0.4, 1.0)
    data = bm.observe_along_scan(c, 0.5, t, psi, period=9.3, position_angle=1.1, angular_radius=0.3,
                                 sigma=0.002, rng=rng,
                                 parallax_factor=np.cos(2 * np.pi * t / 365.25))
    model = bm.SurfaceModel(L, 9.3, along_scan=data, angular_radius=0.3)
    for P in (9.3, 9.3002, 9.5):
        ref = bm.SurfaceModel(L, P, along_scan=data, angular_radius=0.3)
        got = model.log_evidence(0.5, 1e3, 1.0, 3.0, position_angle=1.1, period=P)
        assert got == pytest.approx(ref.log_evidence(0.5, 1e3, 1.0, 3.0, position_angle=1.1),
                                    abs=1e-8)


def test_frequency_sums_both_paths_match_the_rows():
    rng = np.random.default_rng(2)
    n, Lg = 60, 5
    t = np.sort(rng.uniform(-5.0, 40.0, n))
    sig, y = rng.uniform(0.5, 2.0, n), rng.standard_normal(n)
    proj = np.zeros((n, 3))
    proj[:20, 0], proj[20:40, 1], proj[40:, 2] = 1.0, 1.0, 1.0
    proj[20:40, 0] = rng.standard_normal(20)  # a row seeing two channels
    cols = rng.standard_normal((n, 2))
    pg = PeriodGram(Lg, t, sig, y, proj, cols, 0.3, 2 * np.pi / 2.0)
    for P in (2.0, 2.0005, 1.999, 2.2, 0.7):
        W = bm.forward.sinusoids(t, Lg, P, 0.3)
        rows = np.concatenate([(proj[:, :, None] * W[:, None, :]).reshape(n, -1), cols], axis=1)
        ref = whiten(rows, y, sig)
        for direct in (False, True):
            G, h = pg.gram(np.array([2 * np.pi / P]), direct=direct)
            np.testing.assert_allclose(G[0], ref.G, rtol=0, atol=1e-11 * np.abs(ref.G).max())
            np.testing.assert_allclose(h[0], ref.h, rtol=0, atol=1e-11 * np.abs(ref.h).max())
    near = 2 * np.pi / 2.0005
    np.testing.assert_allclose(pg.series(np.array([near])), pg.direct(np.array([near])),
                               rtol=0, atol=1e-11)


def test_unphysical_limb_darkening_is_outside_the_support():
    _, ast, ph = _data((0.4, 0.2))
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph, limb_darkening="quadratic")
    vals = model.log_evidence(0.5, 1e3, 1.0, 3.0, u1=np.array([0.4, 0.9, -0.1, 0.2]),
                              u2=np.array([0.2, 0.5, 0.3, -0.3]))
    # u1 + u2 > 1, u1 < 0, u1 + 2 u2 < 0
    assert np.isfinite(vals[0]) and np.all(vals[1:] == -np.inf)
    with pytest.raises(ValueError, match="physical limb darkening"):
        bm.SurfaceModel(L, P_TRUE, photometry=ph, limb_darkening=(0.9, 0.5))
    with pytest.raises(ValueError, match="limb_darkening"):
        bm.SurfaceModel(L, P_TRUE, photometry=ph, limb_darkening="cubic")
    with pytest.raises(ValueError, match="u1, u2"):
        model.log_evidence(0.5, 1e3, 1.0, 3.0)
    fixed = bm.SurfaceModel(L, P_TRUE, photometry=ph)
    with pytest.raises(ValueError, match="beyond the model's law"):
        fixed.log_evidence(0.5, 1e3, 1.0, 3.0, u1=0.3)
    assert model.log_evidence(0.5, 1e3, 1.0, 3.0, period=-1.0, u1=0.4, u2=0.2) == -np.inf


def test_a_free_period_needs_a_prior():
    _, ast, ph = _data()
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph)
    with pytest.raises(ValueError, match="expected a prior for the free parameter 'period'"):
        bm.sample(model, nwalkers=12, nsteps=5, seed=0, progress=False, fixed={"period": None})


def test_sampled_limb_darkening_prior_is_uniform_on_the_triangle():
    """Prior draws of (u1, u2) (start candidates) respect the triangle; its area is 1 in the
    (u1, u2) box."""
    space = bm.ParameterSpace.create(bm.SurfaceModel(L, P_TRUE, photometry=_data()[2],
                                                     limb_darkening="quadratic").parameters)
    u = space.draw(np.random.default_rng(0), 40000)[:, [space.free.index("u1"),
                                                        space.free.index("u2")]]
    inside = bm.kernels.physical_limb_darkening(u)
    assert abs(inside.mean() - 0.25) < 0.01  # triangle area 1 of the box's 4


def _fisher_sd_period(model, c, beta, lam, kappa, period, h=1e-6):
    """Fisher sd of P with the map marginalised under its prior (Gaussian, at the truth)."""
    def mu(P):
        return model.design(beta, period=P) @ c
    dmu = (mu(period + h) - mu(period - h)) / (2 * h)
    A = model.design(beta, period=period)
    J = np.concatenate([dmu[:, None], A], axis=1)
    Dinv = 1.0 / model.noise_variance
    info = J.T @ (J * Dinv[:, None])
    info[1:, 1:] += np.diag(1.0 / bm.prior_variance(model.L, lam, 1.0, kappa))
    return float(np.sqrt(np.linalg.inv(info)[0, 0]))


@pytest.mark.slow
def test_sampled_period_covers_the_truth_at_its_fisher_width():
    z, ratios = [], []
    for seed in range(4):
        c, ast, ph = _data(n=150, seed=seed, span=40.0, snr=60.0)
        model = bm.SurfaceModel(L, 1.702, astrometry=ast, photometry=ph)
        res = bm.sample(model, nwalkers=24, nsteps=1500, seed=seed, progress=False,
                        priors={"period": bm.Normal(1.702, 0.01)}, fixed={"kappa": 3.0},
                        tempering=1.0)  # the exact posterior, against the Fisher width
        P = res.draws()["period"]
        sd = float(np.std(P))
        fisher = _fisher_sd_period(model, c, 0.6, 1.0 / np.var(c[1:]), 3.0, P_TRUE)
        z.append((np.mean(P) - P_TRUE) / sd)
        ratios.append(sd / fisher)
    assert np.all(np.abs(z) < 3.0), z
    assert 0.6 < np.median(ratios) < 1.6, ratios


@pytest.mark.slow
def test_cli_fit_with_free_period_and_limb_darkening(tmp_path):
    from _sim import CLI_SIM, cli_fit_args

    from bayesmap.cli import commands as cli

    d = tmp_path / "sim"
    assert cli.main(["simulate", "--out", str(d), *CLI_SIM]) == 0
    args = cli_fit_args(d, tmp_path / "fit", "--limb-darkening", "quadratic",
                        "--prior", "period=normal:1,0.01",
                        "--nwalkers", "12", nsteps=30)
    assert cli.main(args) == 0
    res, idata = bm.load(tmp_path / "fit" / "posterior.nc")
    assert {"period", "u1", "u2"} <= set(res.free)
    assert {"period", "u1", "u2"} <= set(idata.posterior.data_vars)
    u = np.stack([idata.posterior["u1"].values.ravel(), idata.posterior["u2"].values.ravel()],
                 axis=-1)
    assert np.all(bm.kernels.physical_limb_darkening(u))
    html = (tmp_path / "fit" / "report.html").read_text()
    assert "rotation period P" in html and "limb darkening u₁" in html
    assert res.model.config()["limb_darkening"] == "quadratic"
    # a fixed law, freed from the command line; a bad law is refused with the expected form
    args = cli_fit_args(d, tmp_path / "fit2", "--limb-darkening", "0.4,0.2", "--fixed", "u2=free",
                        nsteps=20)
    assert cli.main(args) == 0
    res2, _ = bm.load(tmp_path / "fit2" / "posterior.nc")
    assert "u2" in res2.free and res2.fixed["u1"] == 0.4
    assert cli.main(cli_fit_args(d, tmp_path / "fit3", "--limb-darkening", "0.9,0.5",
                                 nsteps=5)) == 2
    assert cli.main(cli_fit_args(d, tmp_path / "fit4", "--limb-darkening", "cubic", nsteps=5)) == 2


def test_limb_darkening_is_recovered_by_the_evidence():
    """Joint data of a limb-darkened star: on a grid of (u1, u2) over the physical triangle, with
    the other parameters at their truth, the posterior puts the truth inside its 2-sigma region and
    the law without limb darkening far below it."""
    law = (0.55, 0.15)
    c = bm.spot(L, 0.3, 0.5, 0.4)
    t = np.sort(np.random.default_rng(5).uniform(0.0, 12.0, 300))
    ast, ph, _ = bm.observe(c, 0.6, t, period=P_TRUE, snr=300.0, rng=5, photocentre="linear",
                            limb_darkening=law)
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph, limb_darkening="quadratic")
    u1, u2 = np.meshgrid(np.linspace(0.0, 1.2, 61), np.linspace(-0.4, 0.6, 51), indexing="ij")
    ok = bm.kernels.physical_limb_darkening(np.stack([u1, u2], axis=-1))
    # λ by the evidence at the true law, on a grid (a spot is no GMRF draw: the λ of its own
    # variance is ~100x too strong a prior here, and then the prior, not the data, sets the law)
    lams = np.logspace(-4, 2, 13) / np.var(c[1:])
    lam = float(lams[np.argmax(model.log_evidence(0.6, lams, 1.0, 3.0, u1=law[0], u2=law[1]))])
    logz = np.where(ok, model.log_evidence(0.6, lam, 1.0, 3.0, u1=u1, u2=u2), -np.inf)
    p = np.exp(logz - logz.max())
    p /= p.sum()
    m1, m2 = np.sum(p * u1), np.sum(p * u2)
    s1, s2 = np.sqrt(np.sum(p * (u1 - m1) ** 2)), np.sqrt(np.sum(p * (u2 - m2) ** 2))
    assert abs(m1 - law[0]) < 2 * s1 + 0.02 and abs(m2 - law[1]) < 2 * s2 + 0.02, (m1, s1, m2, s2)
    none = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph).log_evidence(
        0.6, lam, 1.0, 3.0)
    assert logz.max() - none > 20.0


def test_trial_findings_are_refused_clearly():
    """From the user trial: a period prior with no mass, a law the model lacks, a black-limbed
    star."""
    _, ast, ph = _data()
    model = bm.SurfaceModel(L, P_TRUE, astrometry=ast, photometry=ph)
    with pytest.raises(ValueError, match="to have mass in"):
        bm.sample(model, nwalkers=12, nsteps=5, seed=0, progress=False,
                  priors={"period": bm.Normal(-1.0, 0.1)})
    with pytest.raises(ValueError, match="u1 needs a limb-darkening law"):
        bm.sample(model, nwalkers=12, nsteps=5, seed=0, progress=False, fixed={"u1": None})
    with pytest.warns(UserWarning, match="outside the central 99.8%"):
        bm.sample(model, nwalkers=12, nsteps=3, seed=0, progress=False,
                  priors={"period": bm.Normal(3.0, 0.01)})
    with pytest.raises(ValueError, match="non-negative profile"):
        bm.observe(bm.spot(L, 0.3, 0.5, 0.4), 0.6, np.linspace(0, 3, 20), limb_darkening=(1.5,))
    res = bm.sample(bm.SurfaceModel(L, P_TRUE, photometry=ph, limb_darkening="quadratic"),
                    nwalkers=12, nsteps=4, seed=0, progress=False)
    assert "walkers x 4 steps" in repr(res) and len(repr(res)) < 400
