"""Keplerian orbits marginalised with the map (bayesmap.model.orbits).

References built independently: Kepler's equation by bisection, the orbit on the sky from
the conventions' formulas with scipy's root finder, the nine-parameter weighted least
squares, and the dense Gaussian.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import optimize, stats

import bayesmap as bm

L, THETA, P_ROT = 3, 0.3, 3.1


def _kepler_by_bisection(M: float, e: float) -> float:
    m = (M + np.pi) % (2 * np.pi) - np.pi
    E = optimize.brentq(lambda x: x - e * np.sin(x) - m, -np.pi - 1, np.pi + 1, xtol=1e-16,
                        rtol=4 * np.finfo(float).eps, maxiter=500)
    return E + (M - m)


def _orbit_offsets(t: np.ndarray, P: float, e: float, M0: float, ti: tuple) -> tuple:
    """(Δα*, Δδ) of the photocentre from the conventions, Kepler solved per epoch by brentq."""
    A, B, F, G = ti
    E = np.array([_kepler_by_bisection(M0 + 2 * np.pi * tk / P, e) for tk in t])
    XK, YK = np.cos(E) - e, np.sqrt(1 - e**2) * np.sin(E)
    return B * XK + G * YK, A * XK + F * YK


def _star(rng: np.random.Generator, *, coeffs: np.ndarray | None, orbit: dict | None,
          sigma: float = 0.01, n_pairs: int = 40, motion: float = 1.0) -> bm.AlongScanData:
    t, psi, fpar = bm.gaia_scan_law(n_pairs=n_pairs, rng=rng)
    w = np.zeros(t.size)
    if coeffs is not None:
        w += THETA * bm.design_matrix(L, 0.6, t, period=P_ROT, kind="along_scan",
                                      position_angle=2.2, scan_angle=psi) @ coeffs
    if orbit is not None:
        da, dd = _orbit_offsets(t, orbit["P"], orbit["e"], orbit["M0"], orbit["ti"])
        w += da * np.sin(psi) + dd * np.cos(psi)
    w += motion * (4.0 * np.sin(psi) - 3.0 * np.cos(psi) + 12.0 * fpar + 0.002 * t * np.sin(psi))
    return bm.AlongScanData(t, w + sigma * rng.standard_normal(t.size), sigma, psi,
                            parallax_factor=fpar, unit="mas")


@pytest.mark.parametrize("e", [0.0, 0.3, 0.7, 0.9, 0.98])
def test_the_kepler_solver_is_exact_to_1e_12(e: float) -> None:
    M = np.random.default_rng(1).uniform(-30.0, 30.0, 400)
    E = bm.eccentric_anomaly(M, e)
    ref = np.array([_kepler_by_bisection(m, e) for m in M])
    assert np.max(np.abs(E - ref)) < 1e-12
    # vectorised over walkers: (K, 1) eccentricities against (K, N) anomalies
    batch = bm.eccentric_anomaly(np.stack([M, M]), np.array([[e], [0.5]]))
    np.testing.assert_array_equal(batch[0], E)


def test_campbell_elements_round_trip_through_thiele_innes() -> None:
    rng = np.random.default_rng(2)
    a0 = rng.uniform(0.01, 2.0, 200)
    inc = np.arccos(rng.uniform(-0.99, 0.99, 200))
    node = rng.uniform(0, np.pi, 200)
    peri = rng.uniform(0, 2 * np.pi, 200)
    back = bm.campbell(*bm.thiele_innes(a0, inc, node, peri))
    for got, want in zip(back, (a0, inc, node, peri)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # (ω + π, Ω + π) gives the same constants and the same elements back
    np.testing.assert_allclose(bm.thiele_innes(a0, inc, node + np.pi, peri + np.pi),
                               bm.thiele_innes(a0, inc, node, peri), atol=1e-12)


def test_the_planet_mass_solves_the_full_mass_function() -> None:
    # Jupiter around the Sun seen from 10 pc: a0 = (m/(M+m)) 5.2 AU, P = 11.86 yr
    m_j, a_au, P_yr, plx = 9.546e-4, 5.2026, 11.862, 100.0
    a0 = m_j / (1 + m_j) * a_au * plx
    assert bm.planet_mass(a0, plx, P_yr * 365.25, 1.0) == pytest.approx(m_j, rel=2e-3)
    # a companion not small against the star: the equation holds exactly
    a0s = np.array([5.0, 30.0, 200.0])
    m = bm.planet_mass(a0s, 50.0, 400.0, 0.8)
    year = 2 * np.pi / np.sqrt(1.3271244e20 / 1.495978707e11**3) / 86400  # days, Gaussian
    assert year == pytest.approx(365.2568983, abs=1e-6)
    f = (a0s / 50.0) ** 3 / (400.0 / year) ** 2
    np.testing.assert_allclose(m**3 / (0.8 + m) ** 2, f, rtol=1e-12)
    assert np.all(np.isnan(bm.planet_mass(1.0, [0.0, 5.0], 100.0, [1.0, 0.0])))


def test_with_the_map_off_the_orbit_and_nuisances_are_the_weighted_least_squares() -> None:
    rng = np.random.default_rng(3)
    orbit = {"P": 410.0, "e": 0.35, "M0": 1.1, "ti": (0.3, -0.2, 0.15, 0.25)}
    data = _star(rng, coeffs=None, orbit=orbit)
    comp = bm.KeplerOrbit(period_range=(50.0, 3000.0), thiele_innes_sd=1e4)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    args = {"beta": 0.6, "lam": 1e14, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2,
            "orbital_period": orbit["P"], "eccentricity": orbit["e"], "mean_anomaly": orbit["M0"]}
    post = model.nuisance_posterior(**args)
    # the nine-column weighted least squares, columns from the conventions
    t, psi = data.times, data.scan_angle
    E = np.array([_kepler_by_bisection(orbit["M0"] + 2 * np.pi * tk / orbit["P"], orbit["e"])
                  for tk in t])
    XK, YK = np.cos(E) - orbit["e"], np.sqrt(1 - orbit["e"] ** 2) * np.sin(E)
    names, five = data.nuisance_design()
    X = np.column_stack([five, XK * np.cos(psi), XK * np.sin(psi), YK * np.cos(psi),
                         YK * np.sin(psi)])
    Xw, yw = X / data.sigma[:, None], data.w / data.sigma
    cov = np.linalg.inv(Xw.T @ Xw)
    mean = cov @ Xw.T @ yw
    assert post.names == (*names, "thiele_innes_A", "thiele_innes_B", "thiele_innes_F",
                          "thiele_innes_G")
    np.testing.assert_allclose(post.mean, mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(post.cov, cov, rtol=1e-5, atol=1e-14)
    assert np.all(np.abs(post.mean[-4:] - orbit["ti"]) < 5 * np.sqrt(np.diag(cov))[-4:])


def test_with_spots_the_evidence_is_the_dense_gaussian() -> None:
    rng = np.random.default_rng(4)
    orbit = {"P": 700.0, "e": 0.5, "M0": 4.0, "ti": (0.05, 0.02, -0.04, 0.03)}
    # motions of the size of the signals keep the float64 reference itself exact (mas-size ones
    # make its yᵀC⁻¹y ~ 1e10 cancel against the Woodbury term at ~1e-6: tests/test_nuisances.py)
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=2e-3, n_pairs=30,
                 motion=1e-3)
    comp = bm.KeplerOrbit(period_range=(50.0, 3000.0), thiele_innes_sd=0.1)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    for P, e, M0 in ((700.0, 0.5, 4.0), (123.0, 0.1, 0.3), (2500.0, 0.9, 2.0)):
        args = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2,
                "orbital_period": P, "eccentricity": e, "mean_anomaly": M0}
        got = model.log_evidence(**args)
        t, psi = data.times, data.scan_angle
        E = np.array([_kepler_by_bisection(M0 + 2 * np.pi * tk / P, e) for tk in t])
        XK, YK = np.cos(E) - e, np.sqrt(1 - e**2) * np.sin(E)
        C = np.column_stack([XK * np.cos(psi), XK * np.sin(psi), YK * np.cos(psi),
                             YK * np.sin(psi)]) * 0.1
        A = model.design(0.6, 2.2, THETA)
        cov0 = (np.diag(data.sigma**2) + A @ np.diag(bm.prior_variance(L, 50.0, 1.0, 2.0)) @ A.T
                + C @ C.T)
        N = model.nuisances.columns * model.nuisances.sd
        Lc = np.linalg.cholesky(cov0)
        Gn = np.linalg.solve(Lc, N)
        u = Gn.T @ np.linalg.solve(Lc, model.y)
        Mn = np.eye(N.shape[1]) + Gn.T @ Gn
        ref = (float(stats.multivariate_normal(np.zeros(model.y.size), cov0).logpdf(model.y))
               - 0.5 * np.linalg.slogdet(Mn)[1] + 0.5 * float(u @ np.linalg.solve(Mn, u)))
        assert got == pytest.approx(ref, rel=1e-8), (P, e, M0)


def test_the_evidence_finds_an_injected_orbit_and_the_orbit_survives_a_run_file(tmp_path) -> None:
    rng = np.random.default_rng(5)
    orbit = {"P": 520.0, "e": 0.2, "M0": 2.0, "ti": (0.4, 0.1, -0.3, 0.2)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    comp = bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=1.0)
    lo, hi = comp.period_range
    assert lo < 520.0 < hi
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    periods = np.exp(np.linspace(np.log(100.0), np.log(2000.0), 400))
    base = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2}
    best = [max(model.log_evidence(**base, orbital_period=P, eccentricity=0.2,
                                   mean_anomaly=np.linspace(0, 2 * np.pi, 24, endpoint=False))
                ) for P in periods]
    assert abs(periods[int(np.argmax(best))] / 520.0 - 1) < 0.02
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=16, nsteps=60, seed=1, progress=False,
                        priors={"orbital_period": bm.Normal(520.0, 10.0)})
    path = tmp_path / "posterior.nc"
    bm.save(res, path)
    again, _ = bm.load(path)
    assert again.model.components[0].config() == comp.config()
    assert again.model.log_evidence(**base, orbital_period=500.0, eccentricity=0.1,
                                    mean_anomaly=1.0) == pytest.approx(
        model.log_evidence(**base, orbital_period=500.0, eccentricity=0.1, mean_anomaly=1.0),
        rel=1e-12)


def test_an_orbit_is_refused_where_it_cannot_act_and_out_of_its_domain() -> None:
    t = np.linspace(0.0, 100.0, 50)
    phot = bm.PhotometricData(t, np.ones(50), 0.01)
    with pytest.raises(ValueError, match="expected astrometry in frame sky for KeplerOrbit"):
        bm.SurfaceModel(2, 3.0, photometry=phot, components=[bm.KeplerOrbit()])
    with pytest.raises(ValueError, match="period range"):
        bm.KeplerOrbit(period_range=(0.0, 10.0))
    with pytest.raises(ValueError, match="thiele_innes_sd"):
        bm.KeplerOrbit(thiele_innes_sd=-1.0)
    data = _star(np.random.default_rng(6), coeffs=None, orbit=None)
    model = bm.SurfaceModel(2, P_ROT, along_scan=data, angular_radius=THETA,
                            components=[bm.KeplerOrbit(), bm.KeplerOrbit(index=2)])
    names = [p.name for p in model.parameters]
    assert {"orbital_period", "eccentricity_2", "mean_anomaly_2"} <= set(names)
    texts = {p.name: p.text for p in model.parameters}
    assert texts["orbital_period_2"].endswith("(planet 2)") and "planet" not in \
        texts["orbital_period"]
    assert np.isnan(bm.eccentric_anomaly(1.0, 1.2)) and np.isnan(bm.eccentric_anomaly(1.0, -0.1))
    base = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2,
            "orbital_period": 300.0, "mean_anomaly": 1.0, "orbital_period_2": 900.0,
            "eccentricity_2": 0.1, "mean_anomaly_2": 0.0}
    assert model.log_evidence(**base, eccentricity=1.0) == -np.inf
    assert model.log_evidence(**base, eccentricity=-0.1) == -np.inf
    assert np.isfinite(model.log_evidence(**base, eccentricity=0.5))
    with pytest.raises(ValueError, match="expected fixed eccentricity"):
        bm.ParameterSpace.create(model.parameters, fixed={"eccentricity": 1.2})


def test_the_thiele_innes_prior_implies_the_derived_orientation_prior() -> None:
    rng = np.random.default_rng(7)
    ti = rng.normal(0.0, 0.5, (4, 200_000))
    a0, inc, _, _ = bm.campbell(*ti)
    c = np.cos(inc)
    # the marginal of cos i: ∫ a³(1 − c²) exp(−a²(1 + c²)/2s²) da ∝ (1 − c²)/(1 + c²)²
    grid = np.linspace(-1, 1, 20001)
    cdf = np.cumsum((1 - grid**2) / (1 + grid**2) ** 2)
    cdf /= cdf[-1]
    assert stats.kstest(c, lambda x: np.interp(x, grid, cdf)).pvalue > 1e-3
    # and a0 at fixed c: a³ exp(−a²(1 + c²)/2s²), i.e. a²(1 + c²)/s² ~ χ²₄
    assert stats.kstest(a0**2 * (1 + c**2) / 0.25, stats.chi2(4).cdf).pvalue > 1e-3


def test_the_isotropic_reweighting_gives_uniform_cos_i_and_log_uniform_mass() -> None:
    from bayesmap.model.orbits import isotropic_weights

    rng = np.random.default_rng(8)
    sd, plx, P, Ms = 0.5, 20.0, 800.0, 0.9
    ti = rng.normal(0.0, sd, (4, 400_000))
    a0, inc, _, _ = bm.campbell(*ti)
    m = bm.planet_mass(a0, plx, P, Ms)
    lo, hi = np.percentile(m, [20, 80])  # a range the prior draws cover well
    w = isotropic_weights(a0, np.cos(inc), m, plx, P, Ms, sd, (lo, hi))
    assert w.sum() == pytest.approx(1.0) and np.all(w[(m < lo) | (m > hi)] == 0)
    n_eff = 1.0 / np.sum(w**2)
    assert n_eff > 1000

    def weighted_ks(x: np.ndarray, cdf) -> float:
        order = np.argsort(x)
        ecdf = np.cumsum(w[order])
        return float(np.max(np.abs(ecdf - cdf(x[order]))))

    bound = 2.0 / np.sqrt(n_eff)  # ~99.9% for a KS distance
    assert weighted_ks(np.cos(inc), lambda x: (x + 1) / 2) < bound
    logm = np.log(m)
    assert weighted_ks(logm, lambda x: np.clip((x - np.log(lo)) / np.log(hi / lo), 0, 1)) < bound


def test_planet_posterior_gives_the_campbell_elements_and_the_mass_of_a_run() -> None:
    from bayesmap.output.planets import planet_posterior, planet_table

    rng = np.random.default_rng(9)
    a0, inc, node, peri = 0.6, np.radians(60.0), np.radians(40.0), np.radians(100.0)
    ti = bm.thiele_innes(a0, inc, node, peri)
    orbit = {"P": 520.0, "e": 0.2, "M0": 2.0, "ti": ti}
    data = _star(rng, coeffs=None, orbit=orbit, sigma=0.01, n_pairs=60)
    comp = bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=1.0)
    model = bm.SurfaceModel(2, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=20, nsteps=300, seed=2, progress=False,
                        priors={"orbital_period": bm.Normal(520.0, 5.0),
                                "eccentricity": bm.Uniform(0.1, 0.3)})
    draws = planet_posterior(res, stellar_mass=bm.Normal(1.0, 0.05), max_draws=200)
    d = draws[1]
    assert np.median(d["a0_mas"]) == pytest.approx(a0, rel=0.1)
    assert np.median(d["inclination_deg"]) == pytest.approx(60.0, abs=10.0)
    expected = bm.planet_mass(a0, 12.0, 520.0, 1.0)  # the injected parallax is 12 mas
    assert np.median(d["mass"]) == pytest.approx(expected, rel=0.2)
    assert d["weight_isotropic"].sum() == pytest.approx(1.0)
    rows = planet_table(draws)
    assert {r["quantity"] for r in rows} >= {"a0_mas", "mass_mjup", "orbital_period"}


def test_the_cli_fits_a_planet_and_reports_its_mass(tmp_path, capsys) -> None:
    from bayesmap.cli import commands as cli
    from bayesmap.data.files import write_along_scan

    rng = np.random.default_rng(10)
    ti = bm.thiele_innes(0.6, np.radians(60.0), np.radians(40.0), np.radians(100.0))
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit={"P": 520.0, "e": 0.2, "M0": 2.0,
                                                                 "ti": ti}, n_pairs=50)
    write_along_scan(tmp_path / "as.csv", data)
    out = tmp_path / "run"
    code = cli.main(["fit", "--along-scan", str(tmp_path / "as.csv"), "--angular-radius", "0.3",
                     "--L", "2", "--period", str(P_ROT), "--out", str(out), "--nsteps", "80",
                     "--nwalkers", "20", "--planets", "1", "--stellar-mass", "0.9,0.05",
                     "--prior", "orbital_period=normal:520,5", "--thiele-innes-sd", "1"])
    assert code == 0
    page = (out / "report.html").read_text()
    assert "<h2>Planets</h2>" in page and "mass [M_Jup]" in page and "N(0.9, 0.05)" in page
    assert "not detected" not in page and "tempered posterior (T = 4)" in page
    assert "planet 1: P = 52" in capsys.readouterr().out  # the console's planet line
    res, _ = bm.load(out / "posterior.nc")
    assert res.model.components[0].stellar_mass == (0.9, 0.05)
    assert cli.main(["fit", "--along-scan", str(tmp_path / "as.csv"), "--angular-radius", "0.3",
                     "--L", "2", "--period", "3", "--out", str(out), "--stellar-mass", "0,1",
                     "--planets", "1"]) == 2
    assert "expected MEAN,SD, both positive" in capsys.readouterr().err


def test_the_cli_finds_a_planet_under_its_default_prior_and_gives_the_bayes_factor(
        tmp_path, capsys) -> None:
    """No period prior: the walkers start in the periodogram's modes; --bayes-factor samples the
    model without the planet and reports ln B; the report has the planets' figures."""
    import json

    from bayesmap.cli import commands as cli
    from bayesmap.data.files import write_along_scan

    rng = np.random.default_rng(10)
    ti = bm.thiele_innes(0.05, np.radians(60.0), np.radians(40.0), np.radians(100.0))
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit={"P": 210.0, "e": 0.1, "M0": 2.0,
                                                                 "ti": ti}, n_pairs=40)
    write_along_scan(tmp_path / "as.csv", data)
    out = tmp_path / "run"
    args = ["fit", "--along-scan", str(tmp_path / "as.csv"), "--angular-radius", "0.3", "--L", "2",
            "--period", str(P_ROT), "--out", str(out), "--nsteps", "200", "--nwalkers", "24",
            "--planets", "1", "--thiele-innes-sd", "0.1", "--tempering", "1"]
    assert cli.main([*args, "--bayes-factor"]) == 0
    printed = capsys.readouterr().out
    assert "ln B (planet against none) = " in printed
    res, _ = bm.load(out / "posterior.nc")
    assert abs(np.median(res.draws(flat=True)["orbital_period"]) / 210.0 - 1) < 0.02
    diag = json.loads((out / "diagnostics.json").read_text())
    assert diag["bayes_factor"]["log_bf"] > 10  # a 0.05 mas orbit against 0.01 mas noise
    assert abs(diag["planet_modes"]["1"][0]["period"] / 210.0 - 1) < 0.02
    assert diag["planet_modes"]["1"][0]["share"] > 0.9
    page = (out / "report.html").read_text()
    for text in ("Where the period may be", "The orbit", "evidence periodogram",
                 "orbit on the sky", "folded on the orbital period", "corner plot of P, e",
                 "strong evidence for the planet" if diag["bayes_factor"]["log_bf"] < 5
                 else "very strong evidence for the planet"):
        assert text in page, text
    for name in ("periodogram", "orbit_sky", "orbit_folded", "orbit_corner"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    # the report re-rendered from the run file alone keeps the Bayes factor
    bm.render_report(out)
    assert "ln B = " in (out / "report.html").read_text()
    assert cli.main([*args, "--planets", "2", "--bayes-factor"]) == 2
    assert "expected --bayes-factor with --planets 1" in capsys.readouterr().err
    assert cli.main([*args, "--bayes-factor", "--prior", "orbital_period=normal:210,5"]) == 2
    assert "with the orbit's default priors" in capsys.readouterr().err


def test_large_motions_take_the_residual_form_and_agree_with_the_rows(monkeypatch) -> None:
    # parallax and offsets of mas against 0.01 mas noise: yᵀD⁻¹y ~ 1e9, beyond the Gram route's
    # cancellation limit; the residual form must match whitening the rows of each set
    from bayesmap.model import engine as engine_module
    from bayesmap.model import evidence as ev

    rng = np.random.default_rng(11)
    orbit = {"P": 300.0, "e": 0.4, "M0": 0.5, "ti": (0.2, 0.1, -0.1, 0.3)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01, motion=3.0)
    comp = bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=1.0)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    eng = model.engine
    assert eng.data.chi2_0 + eng.data.vv > ev.CANCELLATION_SAFE
    K = 8
    args = {"beta": rng.uniform(-1, 1, K), "lam": 10 ** rng.uniform(0, 3, K), "gamma": 1.0,
            "kappa": rng.uniform(0, 4, K), "position_angle": rng.uniform(0, 6.28, K),
            "orbital_period": rng.uniform(100, 1000, K), "eccentricity": rng.uniform(0, 0.9, K),
            "mean_anomaly": rng.uniform(0, 6.28, K)}
    used = []
    real = engine_module.EvidenceEngine._component_whitened
    monkeypatch.setattr(engine_module.EvidenceEngine, "_component_whitened",
                        lambda self, C: used.append(C.shape[0]) or real(self, C))
    got = model.log_evidence(**args)
    assert sum(used) == K
    _, batch, _ = model.batch(**args)
    R = eng.frame(ev.prior_factor(*_factors(eng, batch), eng.layout, eng.r_map, eng.L), batch,
                  columns=True)
    C = eng.component_columns(batch)
    _, _, Ra = eng._augment(batch, eng.data.G, eng.data.h, R, C)
    for j in range(K):
        w = eng.whiten(P_ROT, C[j])
        q, d = ev.qr_terms(Ra[j:j + 1], w.Lg, w.v, w.chi2_0, eng.logdet_D)
        ref = -0.5 * (q[0] + d[0] + model.n_data * np.log(2 * np.pi))
        assert got[j] == pytest.approx(ref, rel=1e-10, abs=1e-7)


def _factors(eng, batch):
    p0, pf, phase = eng.factors(batch)
    return phase.real * p0, phase[None] * pf


def test_the_evidence_periodogram_peaks_at_the_injected_period() -> None:
    from bayesmap.model.orbits import orbit_periodogram

    rng = np.random.default_rng(12)
    orbit = {"P": 333.0, "e": 0.4, "M0": 1.0, "ti": (0.1, -0.15, 0.12, 0.05)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA,
                            components=[bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=1.0)])
    fixed = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2}
    periods = np.exp(np.linspace(np.log(50.0), np.log(2000.0), 300))
    pg = orbit_periodogram(model, periods, fixed=fixed)
    for key in ("max", "marginal"):
        best = pg["period"][int(np.argmax(pg[key]))]
        assert abs(best / 333.0 - 1) < 0.02, (key, best)
    assert np.all(pg["marginal"] <= pg["max"] + 1e-9)
    # the peak stands far above the rest of the grid
    away = np.abs(np.log(pg["period"] / 333.0)) > 0.1
    assert pg["max"].max() - pg["max"][away].max() > 20
    with pytest.raises(ValueError, match="expected eccentricities in"):
        orbit_periodogram(model, periods[:3], fixed=fixed, eccentricities=(1.2,))


def test_a_planet_on_the_real_sample_is_reported_as_not_detected(tmp_path) -> None:
    from pathlib import Path

    from bayesmap.output.report import write_report
    from bayesmap.output.summaries import summarize

    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    data = bm.read_gaia_epoch_astrometry(sample)
    model = bm.SurfaceModel(2, 3.0, along_scan=data, angular_radius=0.1,
                            components=[bm.KeplerOrbit.for_times(data.times)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=24, nsteps=300, seed=3, progress=False)
        d = summarize(res).diagnostics
        page = write_report(res, tmp_path).read_text()
    assert "orbital_period" in d.contraction
    P = res.draws(flat=True)["orbital_period"]
    assert np.percentile(P, 95) > 2 * np.percentile(P, 5)  # no period found
    assert "Planet 1: not detected: its period" in page
    assert "conditional on the planets existing" in page


def test_simulated_orbits_move_the_abscissae_as_the_conventions_say() -> None:
    rng = np.random.default_rng(3)
    t, psi, fpar = bm.gaia_scan_law(n_pairs=30, rng=rng)
    orbit = {"orbital_period": 300.0, "eccentricity": 0.6, "mean_anomaly": 1.3,
             "thiele_innes": (0.2, -0.1, 0.05, 0.3)}
    common = {"position_angle": 0.4, "angular_radius": 0.2, "sigma": 1e-12, "rng": 0,
              "parallax_factor": fpar, "period": 2.0}
    coeffs = bm.spot(L, 0.3, 0.5, 0.2)
    with_orbit = bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=[orbit], **common).w
    without = bm.observe_along_scan(coeffs, 0.5, t, psi, **common).w
    da, dd = _orbit_offsets(t, 300.0, 0.6, 1.3, orbit["thiele_innes"])  # brentq, independent
    np.testing.assert_allclose(with_orbit - without, da * np.sin(psi) + dd * np.cos(psi),
                               atol=1e-11)
    with pytest.raises(ValueError, match="expected an orbit with the keys"):
        bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=[{"period": 3.0}], **common)
    with pytest.raises(ValueError, match=r"expected eccentricity in \[0, 1\)"):
        bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=[{**orbit, "eccentricity": 1.0}],
                              **common)
    with pytest.raises(TypeError, match="expected orbits as a list of dicts"):
        bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=orbit, **common)
    with pytest.raises(TypeError, match="expected an orbit as a dict"):
        bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=[None], **common)
    with pytest.raises(ValueError, match="expected numbers for"):
        bm.observe_along_scan(coeffs, 0.5, t, psi, orbits=[{**orbit, "thiele_innes": "abcd"}],
                              **common)


def test_a_circular_orbit_s_evidence_does_not_depend_on_its_mean_anomaly() -> None:
    """The premise of the circular periodogram (bayesmap.orbit_modes): at e = 0, M₀ rotates the
    (cos M, sin M) pair within its own span and the i.i.d. Thiele–Innes prior is invariant."""
    rng = np.random.default_rng(4)
    orbit = {"P": 140.0, "e": 0.3, "M0": 0.7, "ti": (0.05, 0.02, -0.03, 0.04)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA,
                            components=[bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=0.1)])
    base = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2}
    M0 = np.linspace(0.0, 2 * np.pi, 9)
    for P in (37.0, 140.0, 900.0):
        z = model.log_evidence(**base, orbital_period=np.full(9, P), eccentricity=np.zeros(9),
                               mean_anomaly=M0)
        assert np.ptp(z) < 1e-8 * abs(z[0])
        ez = model.log_evidence(**base, orbital_period=np.full(9, P),
                                eccentricity=np.full(9, 0.5), mean_anomaly=M0)
        assert np.ptp(ez) > 1e-3  # not so for an eccentric orbit
    found = bm.orbit_modes(model, base, n_modes=3)
    assert abs(found.modes[0]["period"] / 140.0 - 1) < 0.01
    assert found.peak_height[0] > found.peak_height[1] + 20
    assert np.all(np.diff([m["log_evidence"] for m in found.modes]) <= 0)
    with pytest.raises(ValueError, match="expected a model with planet 2"):
        bm.orbit_modes(model, base, index=2)


def test_a_circular_orbit_fixed_by_the_user_gets_its_report(tmp_path) -> None:
    """e fixed (a common choice): the corner plot leaves the constant out instead of failing."""
    from bayesmap.output.report import write_report

    rng = np.random.default_rng(8)
    orbit = {"P": 260.0, "e": 0.0, "M0": 0.7, "ti": (0.05, 0.02, -0.03, 0.04)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA,
                            components=[bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=0.1)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=16, nsteps=60, seed=2, progress=False,
                        fixed={"eccentricity": 0.0})
        page = write_report(res, tmp_path).read_text()
    assert "corner plot of P, e and mass" in page and (tmp_path / "orbit_corner.png").is_file()
    assert abs(np.median(res.draws(flat=True)["orbital_period"]) / 260.0 - 1) < 0.02
