"""Sky orientation: celestial and along-scan design matrices against a brute-force oracle."""

from __future__ import annotations

import numpy as np
import pytest
from _oracles import oracle_design
from scipy import stats

import bayesmap as bm

L, PERIOD, T0 = 5, 1.37, 0.41
TIMES = np.sort(np.random.default_rng(11).uniform(-2.0, 5.0, 9))
PSI = np.random.default_rng(12).uniform(-np.pi, np.pi, TIMES.size)


def _sky_oracle(beta: float, omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the visible hemisphere (X, Y moments), then rotate onto the sky
    (CONVENTIONS.md)."""
    o = oracle_design(L, beta, TIMES, PERIOD, T0)
    east = -o["x"] * np.cos(omega) + o["y"] * np.sin(omega)
    north = o["x"] * np.sin(omega) + o["y"] * np.cos(omega)
    w = east * np.sin(PSI)[:, None] + north * np.cos(PSI)[:, None]  # w = Δα* sin ψ + Δδ cos ψ
    return east, north, w


@pytest.mark.parametrize("beta", [-0.7, 0.0, 0.5, np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("omega", [0.0, 1.0, 2.5, 5.5])
def test_celestial_and_along_scan_match_the_oracle(beta: float, omega: float) -> None:
    east, north, w = _sky_oracle(beta, omega)
    cel = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="celestial", position_angle=omega)
    scale = np.max(np.abs(np.concatenate([east, north])))
    np.testing.assert_allclose(cel, np.concatenate([east, north]), rtol=0, atol=1e-10 * scale)
    al = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="along_scan", position_angle=omega,
                          scan_angle=PSI)
    np.testing.assert_allclose(al, w, rtol=0, atol=1e-10 * scale)


def test_position_angle_zero_puts_y_north_and_x_west() -> None:
    A = bm.design_matrix(L, 0.4, TIMES, PERIOD, T0)
    cel = bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="celestial", position_angle=0.0)
    n = TIMES.size
    np.testing.assert_allclose(cel[n:], A[n:], atol=1e-15)  # Δδ = Y
    np.testing.assert_allclose(cel[:n], -A[:n], atol=1e-15)  # Δα* = -X: +X points west
    # a scan along north (ψ = 0) measures Δδ; along east (ψ = π/2) measures Δα*
    np.testing.assert_allclose(bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="along_scan",
                                                position_angle=0.7, scan_angle=np.zeros(n)),
                               bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="celestial",
                                                position_angle=0.7)[n:], atol=1e-15)


def test_sky_kinds_vectorise_over_beta() -> None:
    betas = np.array([-0.3, 0.2, 1.0])
    many = bm.design_matrix(L, betas, TIMES, kind="along_scan", position_angle=3.0, scan_angle=PSI)
    for k, b in enumerate(betas):
        np.testing.assert_array_equal(many[k], bm.design_matrix(L, b, TIMES, kind="along_scan",
                                                                position_angle=3.0,
                                                                scan_angle=PSI))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"kind": "celestial", "position_angle": 7.0}, r"position_angle in \[0, 2π\)"),
    ({"kind": "celestial", "position_angle": -0.1}, r"position_angle in \[0, 2π\)"),
    ({"kind": "celestial", "position_angle": np.nan}, "finite"),
    ({"kind": "along_scan"}, "expected scan_angle of shape"),
    ({"kind": "along_scan", "scan_angle": np.zeros(3)}, r"scan_angle of shape \(9,\)"),
    ({"kind": "along_scan", "scan_angle": np.full(9, 7.0)}, r"scan_angle in \[-2π, 2π\)"),
    ({"kind": "celestial", "scan_angle": np.zeros(9)}, "no scan_angle"),
])
def test_sky_kinds_refuse_bad_angles(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        bm.design_matrix(L, 0.3, TIMES, **kwargs)


# ------------------------------------------------------------------ the position angle in the model
def _along_scan_channel(t: np.ndarray, psi: np.ndarray, w: np.ndarray, sigma: float) -> bm.Channel:
    """Along-scan data as a sky-frame channel: w = −sin ψ X'' + cos ψ Y'' (CONVENTIONS.md)."""
    proj = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
    return bm.Channel.create("w", t, w, sigma, proj, frame="sky")


def _simulate(rng: np.random.Generator, L: int, beta: float, omega: float, n: int = 60,
              sigma: float = 2e-3, coeffs: np.ndarray | None = None, lam: float = 30.0,
              kappa: float = 2.0):
    t = np.sort(rng.uniform(0.0, 4.0, n))
    psi = rng.uniform(-np.pi, np.pi, n)
    a = bm.gmrf(L, lam, 1.0, kappa, rng, mean_variance=1.0) if coeffs is None else coeffs
    w = bm.design_matrix(L, beta, t, kind="along_scan", position_angle=omega, scan_angle=psi) @ a
    f = bm.design_matrix(L, beta, t, kind="photometry") @ a
    ch = _along_scan_channel(t, psi, w + sigma * rng.standard_normal(n), sigma)
    ph = bm.PhotometricData(t, f + sigma * rng.standard_normal(n), sigma)
    return ch, ph, a


def test_sky_model_declares_the_full_sphere_and_the_position_angle() -> None:
    ch, ph, _ = _simulate(np.random.default_rng(1), 4, 0.5, 2.0)
    model = bm.SurfaceModel(4, channels=[ch], photometry=ph, mean_variance=1.0)
    assert [p.name for p in model.parameters] == ["beta", "position_angle", "log10_lam", "gamma",
                                                  "kappa", "period"]
    assert model.parameters[0].prior == bm.Cosine(-np.pi / 2, np.pi / 2)
    spin = bm.SurfaceModel(4, photometry=ph)
    assert "position_angle" not in [p.name for p in spin.parameters]
    with pytest.raises(ValueError, match="position_angle = 0"):
        spin.log_evidence(0.5, 10.0, 1.0, 2.0, position_angle=1.0)
    ast = bm.AstrometricData(ch.times, ch.values, ch.values, 1e-3)
    with pytest.raises(ValueError, match="one frame"):
        bm.SurfaceModel(4, astrometry=ast, channels=[ch])


@pytest.mark.parametrize("beta", [-1.2, -0.3, 0.0, 0.8, np.pi / 2])
@pytest.mark.parametrize("omega", [0.4, 3.9])
def test_sky_evidence_equals_the_dense_gaussian(beta: float, omega: float) -> None:
    rng = np.random.default_rng(3)
    ch, ph, _ = _simulate(rng, 4, 0.7, 1.3)
    model = bm.SurfaceModel(4, 1.0, 0.0, channels=[ch], photometry=ph, mean_variance=1.0)
    # the model stacks photometry first, then the extra channels
    A = np.vstack([bm.design_matrix(4, beta, ph.times, kind="photometry"),
                   bm.design_matrix(4, beta, ch.times, kind="along_scan", position_angle=omega,
                                    scan_angle=np.arctan2(-ch.projection[:, 0],
                                                          ch.projection[:, 1]))])
    C = np.diag(np.concatenate([ph.sigma, ch.sigma]) ** 2) + A @ np.diag(
        bm.prior_variance(4, 30.0, 1.0, 2.0, mean_variance=1.0)) @ A.T
    ref = stats.multivariate_normal(np.zeros(A.shape[0]), C).logpdf(
        np.concatenate([ph.flux, ch.values]))
    got = model.log_evidence(beta, 30.0, 1.0, 2.0, position_angle=omega)
    assert got == pytest.approx(ref, rel=1e-9)
    np.testing.assert_allclose(model.design(beta, omega), A, atol=1e-14)


def test_photometry_alone_cannot_see_the_position_angle_or_the_sign_of_beta() -> None:
    """CONVENTIONS.md: photometry cannot tell (β, Ω) from (−β, Ω + π); astrometry can."""
    rng = np.random.default_rng(5)
    ch, ph, _ = _simulate(rng, 4, 0.6, 1.0, sigma=1e-3)
    phot = bm.SurfaceModel(4, photometry=ph, mean_variance=1.0, sky_orientation=True)
    omegas = np.linspace(0.0, 6.0, 7)
    z = phot.log_evidence(0.6, 30.0, 1.0, 2.0, omegas)
    np.testing.assert_allclose(z, z[0], rtol=1e-12)  # Ω unconstrained
    # β → −β symmetric
    assert phot.log_evidence(-0.6, 30.0, 1.0, 2.0) == pytest.approx(
        phot.log_evidence(0.6, 30.0, 1.0, 2.0), rel=1e-10)
    joint = bm.SurfaceModel(4, channels=[ch], photometry=ph, mean_variance=1.0)
    right = joint.log_evidence(0.6, 30.0, 1.0, 2.0, 1.0)
    mirrored = joint.log_evidence(-0.6, 30.0, 1.0, 2.0, 1.0 + np.pi)
    assert right - mirrored > 10.0  # astrometry sees the sense in which the photocentre turns


def _grid_posterior(model: bm.SurfaceModel, nb: int = 61, no: int = 48):
    betas = np.linspace(-np.pi / 2, np.pi / 2, nb)
    omegas = np.arange(no) * (2 * np.pi / no)
    B, O = np.meshgrid(betas, omegas, indexing="ij")
    logp = np.asarray(model.log_evidence(B, 30.0, 1.0, 2.0, O)) + np.log(np.cos(B) + 1e-300)
    p = np.exp(logp - logp.max())
    return betas, omegas, p / p.sum()


def test_exact_grid_posterior_of_beta_and_omega_covers_over_prior_simulations() -> None:
    """20 isotropic spin axes and GMRF maps: the exact (β, Ω) posterior's 90% regions cover ~90%."""
    rng = np.random.default_rng(8)
    hits_b = hits_o = 0
    trials = 20
    for _ in range(trials):
        beta = float(np.arcsin(rng.uniform(-1, 1)))
        omega = float(rng.uniform(0, 2 * np.pi))
        ch, ph, _ = _simulate(rng, 4, beta, omega, n=50, sigma=3e-3)
        betas, omegas, p = _grid_posterior(bm.SurfaceModel(4, channels=[ch], photometry=ph,
                                                           mean_variance=1.0))
        cdf = np.cumsum(p.sum(axis=1))
        lo, hi = np.interp([0.05, 0.95], cdf, betas)
        hits_b += lo - 0.03 <= beta <= hi + 0.03  # one grid step of slack
        po = p.sum(axis=0)  # Ω: the 90% highest-density set on the circle
        order = np.argsort(-po)
        keep = order[: np.searchsorted(np.cumsum(po[order]), 0.9) + 1]
        nearest = int(np.argmin(np.abs(np.angle(np.exp(1j * (omegas - omega))))))
        hits_o += nearest in keep
    # binomial(20, 0.9): P(hits <= 14) = 1.1%
    assert hits_b >= 15 and hits_o >= 15, (hits_b, hits_o)


def test_emcee_matches_the_exact_posterior_of_beta_and_omega_and_finds_the_sign(tmp_path) -> None:
    """β and Ω sampled (hyperparameters fixed) against the exact grid posterior of the same data."""
    import warnings

    rng = np.random.default_rng(4)
    beta, omega = -0.7, 4.2
    ch, ph, _ = _simulate(rng, 4, beta, omega, n=60, sigma=2e-3)
    model = bm.SurfaceModel(4, channels=[ch], photometry=ph, mean_variance=1.0)
    betas, omegas, p = _grid_posterior(model, nb=181, no=120)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=16, nsteps=800, seed=1, progress=False,
                        fixed={"lam": 30.0, "gamma": 1.0, "kappa": 2.0},
                        tempering=1.0)  # the exact posterior
    d = res.draws(thin=1, flat=True)
    q_grid = np.interp([0.05, 0.5, 0.95], np.cumsum(p.sum(axis=1)), betas)
    q_mc = np.percentile(d["beta"], [5, 50, 95])
    np.testing.assert_allclose(q_mc, q_grid, atol=0.15 * (q_grid[2] - q_grid[0]) + 0.02)
    assert q_mc[2] < 0 and q_grid[2] < 0  # the south pole faces us, and both see it
    # Ω: circular mean and spread of the marginal
    z_grid = np.sum(p.sum(axis=0) * np.exp(1j * omegas))
    z_mc = np.mean(np.exp(1j * d["position_angle"]))
    assert abs(np.angle(z_mc / z_grid)) < 0.1 and abs(abs(z_mc) - abs(z_grid)) < 0.05
    assert abs(np.angle(z_grid * np.exp(-1j * omega))) < 0.3
    # wrapped, never a wall
    assert np.all((d["position_angle"] >= 0) & (d["position_angle"] < 2 * np.pi))
    bm.save(res, tmp_path / "posterior.nc")
    back, idata = bm.load(tmp_path / "posterior.nc")
    assert (back.model.sky and "position_angle" in idata.posterior
            and "position_angle_deg" in idata.posterior)
    np.testing.assert_array_equal(bm.summary(back).values, bm.summary(res).values)


def test_along_scan_data_feeds_the_model_through_its_sky_channel() -> None:
    rng = np.random.default_rng(6)
    t = np.sort(rng.uniform(0.0, 3.0, 50))
    psi = rng.uniform(-np.pi, np.pi, 50)
    a = bm.spot(4, 0.3, 0.5, 0.0)
    w = bm.design_matrix(4, 0.5, t, kind="along_scan", position_angle=1.0, scan_angle=psi) @ a
    data = bm.AlongScanData(t, w + 1e-4 * rng.standard_normal(50), 1e-4, psi)
    model = bm.SurfaceModel(4, along_scan=data, nuisances=False)
    assert model.sky and [c.frame for c in model.channels] == ["sky"]
    assert bm.SurfaceModel(4, along_scan=data).nuisances.names == ("ra_offset", "dec_offset",
                                                                   "pmra", "pmdec")
    ch = _along_scan_channel(t, psi, data.w, 1e-4)
    same = bm.SurfaceModel(4, channels=[ch])
    args = (np.array([0.5, -0.5]), 1e3, 1.0, 2.0, np.array([1.0, 1.0 + np.pi]))
    np.testing.assert_array_equal(model.log_evidence(*args), same.log_evidence(*args))
    z = model.log_evidence(*args)
    assert z[0] - z[1] > 100  # the mirrored orientation is excluded by the astrometry
    with pytest.raises(TypeError, match="AlongScanData"):
        bm.SurfaceModel(4, along_scan=ch)


def test_astrometry_alone_cannot_tell_a_dark_spot_at_omega_from_a_bright_one_at_omega_plus_pi(
) -> None:
    """(β, Ω + π) with the map's l >= 1 part negated gives identical abscissae; photometry breaks
    it."""
    rng = np.random.default_rng(9)
    t, psi, fpar = bm.gaia_scan_law(n_pairs=30, rng=rng)
    a = bm.spot(5, 0.3, 0.5, 0.2)
    data = bm.observe_along_scan(a, -0.6, t, psi, position_angle=1.2, angular_radius=0.3,
                                 sigma=1e-3, parallax_factor=fpar, period=3.1, rng=rng)
    flipped = -a
    flipped[0] = a[0]
    w = lambda c, om: 0.3 * bm.design_matrix(5, -0.6, t, period=3.1, kind="along_scan",
                                             position_angle=om, scan_angle=psi) @ c
    np.testing.assert_allclose(w(a, 1.2), w(flipped, 1.2 + np.pi), atol=1e-15)
    alone = bm.SurfaceModel(5, 3.1, along_scan=data, angular_radius=0.3)
    assert alone.log_evidence(-0.6, 1e2, 1.0, 2.0, 1.2) == pytest.approx(
        alone.log_evidence(-0.6, 1e2, 1.0, 2.0, 1.2 + np.pi), abs=1e-8)
    f = bm.design_matrix(5, -0.6, t, period=3.1, kind="photometry") @ a
    ph = bm.PhotometricData(t, f + 1e-3 * rng.standard_normal(t.size), 1e-3)
    joint = bm.SurfaceModel(5, 3.1, along_scan=data, photometry=ph, angular_radius=0.3)
    assert (joint.log_evidence(-0.6, 1e2, 1.0, 2.0, 1.2)
            - joint.log_evidence(-0.6, 1e2, 1.0, 2.0, 1.2 + np.pi) > 20)
