"""Tests for the exact photocentre: observe's (X, Y)/F and bayesmap.model.photocentre's
relinearisation.

Oracles: brute-force quadrature of the visible hemisphere (``_oracles.oracle_design``) for
the exact observable; the old linear formula of ``observe`` written out here for the
bit-for-bit check; the dense Gaussian log N(y; 0, D + A Σ Aᵀ + N S Nᵀ) (scipy) with the
astrometric rows divided by a flux computed densely here, for the relinearised evidence;
and the truth of simulated 30% R★ spots for the bias.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _oracles import oracle_design
from scipy import stats

import bayesmap as bm
from bayesmap.model.photocentre import (
    astrometric_channels,
    divide_by_flux,
    map_parameters,
    mean_flux,
    relinearize,
)


def _spot_times(n: int, seed: int) -> np.ndarray:
    return np.sort(np.random.default_rng(seed).uniform(0.0, 3.0, n))


def _small_joint():
    """A 30% spot at L = 3, 20 epochs of joint data, its model and a parameter set near the
    truth."""
    L = 3
    t = _spot_times(20, 3)
    ast, ph, _ = bm.observe(bm.spot(L, 0.3, 0.5, 0.0), 0.6, t, snr=100.0, rng=3)
    return (t, ast, ph, bm.SurfaceModel(L, 1.0, 0.0, ast, ph),
            {"beta": 0.6, "lam": 10.0, "gamma": 1.0, "kappa": 2.0})


# ----------------------------------------------------------------------- the simulator
def test_exact_photocentre_matches_quadrature():
    L, beta, P, t0 = 5, 0.6, 1.3, 0.2
    c = bm.spot(L, 0.35, 0.5, 1.0, contrast=0.8)
    t = _spot_times(15, 1)
    ast, ph, _ = bm.observe(c, beta, t, period=P, t0=t0, snr=50.0, noise=False)
    o = oracle_design(L, beta, t, P, t0)
    F = o["flux"] @ c
    np.testing.assert_allclose(ph.flux, F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ast.x, (o["x"] @ c) / F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ast.y, (o["y"] @ c) / F, rtol=0, atol=1e-12)
    lin, _, _ = bm.observe(c, beta, t, period=P, t0=t0, snr=50.0, noise=False, photocentre="linear")
    # the two modes really differ
    assert np.max(np.abs(ast.x - lin.x)) > 1e-3 * np.max(np.abs(lin.x))


def test_exact_along_scan_matches_quadrature():
    L, beta, om, theta = 4, -0.4, 1.1, 0.3
    c = bm.spot(L, 0.3, 0.2, -0.5)
    t, psi, f = bm.gaia_scan_law(n_pairs=10, rng=2)
    d = bm.observe_along_scan(c, beta, t, psi, position_angle=om, angular_radius=theta, sigma=1e-9,
                              parallax_factor=f, astrometric={"parallax": 5.0}, rng=3)
    o = oracle_design(L, beta, t, 1.0, 0.0)
    w = (theta * (np.sin(om - psi) * (o["x"] @ c) + np.cos(om - psi) * (o["y"] @ c))
         / (o["flux"] @ c))
    # the motion is not divided by F
    np.testing.assert_allclose(d.w, w + 5.0 * f, rtol=0, atol=1e-8)


def test_linear_mode_reproduces_the_old_data_bit_for_bit():
    """The formula of observe before the photocentre option, written out: same σ, same noise
    draws."""
    L, beta, snr = 6, 0.9, 40.0
    c = bm.spot(L, 0.25, 0.4, 0.3)
    t = _spot_times(30, 4)
    ast, ph, sig = bm.observe(c, beta, t, snr=snr, rng=7, photocentre="linear")
    A = bm.design_matrix(L, beta, t, kind="astrometry")
    Fm = bm.design_matrix(L, beta, t, kind="photometry")
    mod = c.copy()
    mod[0] = 0.0
    n = t.size
    sx, sy, sf = (float(np.linalg.norm(mu)) / snr
                  for mu in ((A @ mod)[:n], (A @ mod)[n:], Fm @ mod))
    e = np.random.default_rng(7).standard_normal((3, n))
    xy = A @ c
    assert np.array_equal(ast.x, xy[:n] + sx * e[0]) and np.array_equal(ast.y, xy[n:] + sy * e[1])
    assert np.array_equal(ph.flux, Fm @ c + sf * e[2])
    assert sig == {"sigma_x": sx, "sigma_y": sy, "sigma_flux": sf}
    # the exact mode keeps σ and the noise draws: only the signal changes
    ex, ph2, sig2 = bm.observe(c, beta, t, snr=snr, rng=7)
    assert sig2 == sig and np.array_equal(ph2.flux, ph.flux)
    np.testing.assert_allclose(ex.x - sx * e[0], xy[:n] / (Fm @ c), rtol=1e-12, atol=1e-15)


def test_linear_along_scan_is_the_old_signal():
    c = bm.spot(4, 0.3, 0.5, 0.0)
    t, psi, _ = bm.gaia_scan_law(n_pairs=8, rng=4)
    d = bm.observe_along_scan(c, 0.4, t, psi, position_angle=1.2, angular_radius=0.3, sigma=1e-3,
                              rng=5, photocentre="linear")
    w = 0.3 * bm.design_matrix(4, 0.4, t, kind="along_scan", position_angle=1.2, scan_angle=psi) @ c
    assert np.array_equal(d.w, w + 1e-3 * np.random.default_rng(5).standard_normal(t.size))


def test_simulator_errors():
    c = bm.spot(4, 0.3, 0.5, 0.0)
    t = _spot_times(12, 0)
    with pytest.raises(ValueError, match="photocentre in"):
        bm.observe(c, 0.5, t, photocentre="first-order")
    with pytest.raises(ValueError, match="photocentre in"):
        bm.observe_along_scan(c, 0.5, t, np.zeros(t.size), sigma=1.0, photocentre="approx")
    no_mean = c.copy()
    no_mean[0] = 0.0  # the paper's mean-free maps have F ≈ 0 or < 0: no photocentre
    with pytest.raises(ValueError, match=r"F\(t\) > 0 at every epoch"):
        bm.observe(no_mean, 0.5, t)
    with pytest.raises(ValueError, match=r"F\(t\) > 0 at every epoch"):
        bm.observe_along_scan(no_mean, 0.5, t, np.zeros(t.size), sigma=1.0)
    bm.observe(no_mean, 0.5, t, photocentre="linear")  # the first moments are still defined


# ----------------------------------------------------------------------- relinearisation
def _dense_log_evidence(A: np.ndarray, var: np.ndarray, y: np.ndarray, noise: np.ndarray,
                        N: np.ndarray | None = None, nsd: np.ndarray | None = None) -> float:
    C = np.diag(noise) + (A * var) @ A.T
    if N is not None and nsd is not None:
        C += (N * nsd**2) @ N.T
    return float(stats.multivariate_normal(np.zeros(y.size), C).logpdf(y))


def _dense_mean(A: np.ndarray, var: np.ndarray, y: np.ndarray, noise: np.ndarray, N=None,
                nsd=None) -> np.ndarray:
    J = A if N is None else np.concatenate([A, N], axis=1)
    s2 = var if N is None else np.concatenate([var, nsd**2])
    C = np.diag(noise) + (J * s2) @ J.T
    return (s2 * (J.T @ np.linalg.solve(C, y)))[: A.shape[1]]


def test_relinearized_evidence_is_the_dense_gaussian_with_divided_rows():
    L, beta = 3, 0.7
    c = bm.spot(L, 0.35, 0.4, 0.2)
    t = _spot_times(20, 5)
    ast, ph, _ = bm.observe(c, beta, t, snr=80.0, rng=1)
    base = bm.SurfaceModel(L, 1.0, 0.0, ast, ph)
    p = {"beta": 0.65, "lam": 3.0, "gamma": 1.0, "kappa": 2.0}
    rel = relinearize(base, p, iterations=1, refit=False)
    o = oracle_design(L, p["beta"], t, 1.0, 0.0)
    A = np.concatenate([o["x"], o["y"], o["flux"]])
    y = np.concatenate([ast.x, ast.y, ph.flux])
    noise = np.concatenate([ast.sigma, ast.sigma_y, ph.sigma]) ** 2
    var = bm.prior_variance(L, p["lam"], p["gamma"], p["kappa"])
    Fbar = np.asarray(rel.photocentre["mean_flux"][0])  # the evidence is exact given F̄ ...
    # ... which is right
    np.testing.assert_allclose(Fbar, o["flux"] @ _dense_mean(A, var, y, noise), rtol=1e-9)
    for b in (0.2, 0.65, 1.3):
        ob = oracle_design(L, b, t, 1.0, 0.0)
        Ad = np.concatenate([ob["x"] / Fbar[:, None], ob["y"] / Fbar[:, None], ob["flux"]])
        want = _dense_log_evidence(Ad, var, y, noise)
        assert (rel.log_evidence(b, p["lam"], p["gamma"], p["kappa"])
                == pytest.approx(want, rel=1e-9))
        assert (base.log_evidence(b, p["lam"], p["gamma"], p["kappa"])
                != pytest.approx(want, abs=1e-3))


def test_relinearized_along_scan_evidence_is_the_dense_gaussian():
    L, beta, om, theta = 3, -0.5, 2.0, 0.3
    c = bm.spot(L, 0.35, -0.2, 0.4)
    t, psi, f = bm.gaia_scan_law(n_pairs=15, rng=6)
    scan = bm.observe_along_scan(c, beta, t, psi, position_angle=om, angular_radius=theta,
                                 sigma=2e-3, parallax_factor=f,
                                 astrometric={"parallax": 3.0, "pmra": 1.0}, rng=7)
    ft = np.linspace(0.0, 3.0, 25)
    ph = bm.observe(c, beta, ft, snr=100.0, rng=8)[1]
    # nuisance priors 1x (not 1e3x) the data's scale keep the dense covariance well conditioned
    base = bm.SurfaceModel(L, along_scan=scan, photometry=ph, angular_radius=theta,
                           nuisance_scale=1.0)
    p = {"beta": beta, "lam": 2.0, "gamma": 1.0, "kappa": 2.0, "position_angle": om,
         "angular_radius": theta}
    rel = relinearize(base, p, iterations=1, refit=False)
    assert astrometric_channels(base) == [1]  # photometry first, then the along-scan channel
    var = bm.prior_variance(L, p["lam"], p["gamma"], p["kappa"])
    y = np.concatenate([ph.flux, scan.w])
    noise = np.concatenate([ph.sigma, scan.sigma]) ** 2
    N, nsd = base.nuisances.columns, base.nuisances.sd

    def design(b: float, o_: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        of, oa = oracle_design(L, b, ft, 1.0, 0.0), oracle_design(L, b, t, 1.0, 0.0)
        Aw = theta * (np.sin(o_ - psi)[:, None] * oa["x"] + np.cos(o_ - psi)[:, None] * oa["y"])
        return of["flux"], Aw, oa["flux"]

    AF, Aw, AFw = design(beta, om)
    Fbar = np.asarray(rel.photocentre["mean_flux"][1])
    np.testing.assert_allclose(Fbar,
                               AFw @ _dense_mean(np.concatenate([AF, Aw]), var, y, noise, N, nsd),
                               rtol=1e-9)
    for b, o_ in ((beta, om), (-0.9, 0.5)):
        AF, Aw, _ = design(b, o_)
        want = _dense_log_evidence(np.concatenate([AF, Aw / Fbar[:, None]]), var, y, noise, N, nsd)
        got = rel.log_evidence(b, p["lam"], p["gamma"], p["kappa"], position_angle=o_)
        # the dense Gaussian over ~2000 d of phases is itself good to ~1e-7 here (two builds of the
        # same model differ by 6e-9; the dense value moves by 1.5e-7 with rounding in its inputs)
        assert got == pytest.approx(want, rel=3e-9)


def test_astrometry_only_relinearisation_warns_and_works():
    L = 4
    c = bm.spot(L, 0.3, 0.5, 0.0)
    ast, _, _ = bm.observe(c, 0.6, _spot_times(40, 2), snr=100.0, rng=3)
    m = bm.SurfaceModel(L, astrometry=ast)
    p = {"beta": 0.6, "lam": 10.0, "gamma": 1.0, "kappa": 2.0}
    with pytest.warns(UserWarning, match="without photometry"):
        rel = relinearize(m, p, iterations=1, refit=False)
    # astrometry never sees l = 0: F̄ is the l >= 1 mean map's flux on a unit photosphere
    # (a_00 = sqrt(4 pi))
    mean = m.posterior(**p).mean
    mean[0] = np.sqrt(4 * np.pi)
    F = np.asarray(rel.photocentre["mean_flux"][0])
    np.testing.assert_allclose(F, oracle_design(L, 0.6, ast.times, 1.0, 0.0)["flux"] @ mean,
                               rtol=1e-12)
    true_F = bm.design_matrix(L, 0.6, ast.times, kind="photometry") @ c
    assert np.all(F > 0.9) and np.corrcoef(F, true_F)[0, 1] > 0.9  # it follows the true light curve


def test_relinearizing_a_relinearized_model_starts_from_its_linear_channels():
    t, _, _, base, p = _small_joint()
    once = relinearize(base, p, iterations=1, refit=False)
    for c0, c1 in zip(base.channels, once.linear_channels()):
        np.testing.assert_allclose(c1.projection, c0.projection, rtol=1e-15, atol=0)
    F = [np.full(t.size, 0.9), np.full(t.size, 0.9), None]
    a, b = divide_by_flux(base, F), divide_by_flux(once, F)
    np.testing.assert_allclose(b.channels[0].projection, a.channels[0].projection, rtol=1e-15)
    np.testing.assert_array_equal(a.channels[0].projection[:, 0], 1 / 0.9)
    np.testing.assert_array_equal(a.channels[2].projection, base.channels[2].projection)


def test_relinearized_model_survives_a_run_file(tmp_path):
    L = 3
    c = bm.spot(L, 0.3, 0.5, 0.0)
    ast, ph, _ = bm.observe(c, 0.6, _spot_times(30, 3), snr=100.0, rng=3)
    with pytest.warns(UserWarning, match="relinearisation stopped after 2 iterations"):
        rel = relinearize(bm.SurfaceModel(L, 1.0, 0.0, ast, ph), iterations=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(rel, nwalkers=8, nsteps=20, seed=1, progress=False)
    bm.save(res, tmp_path / "run.nc")
    back = bm.load(tmp_path / "run.nc")[0].model
    assert type(back) is bm.RelinearizedModel
    assert back.config() == rel.config()
    for c0, c1 in zip(rel.channels, back.channels):
        np.testing.assert_array_equal(c1.projection, c0.projection)
    args = (np.array([0.3, 0.6, 1.1]), 10.0, 1.0, 2.0)
    np.testing.assert_array_equal(back.log_evidence(*args), rel.log_evidence(*args))


def test_relinearize_errors():
    t, ast, ph, m, p = _small_joint()
    L = m.L
    with pytest.raises(ValueError, match="iterations >= 1"):
        relinearize(m, p, iterations=0)
    with pytest.raises(ValueError, match="only photometry"):
        relinearize(bm.SurfaceModel(L, photometry=ph), p)
    mixed = bm.Channel.create("mix", t, ast.x, 0.1, [1.0, 0.0, 0.5])
    with pytest.raises(ValueError, match="not both"):
        relinearize(bm.SurfaceModel(L, channels=[mixed]), p)
    good = np.ones(t.size)
    for bad, msg in ((np.where(np.arange(t.size) == 3, np.nan, 1.0), "finite mean flux F > 0"),
                     (np.where(np.arange(t.size) == 5, -0.1, 1.0), "finite mean flux F > 0"),
                     (np.zeros(t.size), "finite mean flux F > 0"),
                     (np.ones(t.size - 1), r"shape \(20,\)")):
        with pytest.raises(ValueError, match=msg):
            divide_by_flux(m, [bad, good, None])
    with pytest.raises(ValueError, match="one flux entry per channel"):
        divide_by_flux(m, [good, good])
    with pytest.raises(ValueError, match="None \\(it is not astrometric\\)"):
        divide_by_flux(m, [good, good, good])
    with pytest.raises(ValueError, match="an array of mean fluxes"):
        divide_by_flux(m, [None, good, None])
    # a light curve whose mean map is darker than black: F̄ <= 0 is refused, not divided by
    dark = bm.PhotometricData(t, np.full(t.size, -0.5), 0.01)
    with pytest.raises(ValueError, match="finite mean flux F > 0"):
        relinearize(bm.SurfaceModel(L, 1.0, 0.0, ast, dark), p, refit=False)
    with pytest.raises(ValueError, match="mode 'exact'"):
        bm.RelinearizedModel.from_config(m.config(), m.channels)


def test_mean_flux_is_the_flux_of_the_posterior_mean():
    t, _, _, m, p = _small_joint()
    o = oracle_design(m.L, 0.6, t, 1.0, 0.0)
    np.testing.assert_allclose(mean_flux(m, p, t), o["flux"] @ m.posterior(**p).mean, rtol=1e-12)


# ----------------------------------------------------------------------- the bias
BETA_GRID = np.linspace(0.0, np.pi / 2, 721)


def _beta_fit(model: bm.SurfaceModel) -> tuple[float, float]:
    """(MAP β, sd of β on a grid at the MAP hyperparameters with prior cos β)."""
    p = map_parameters(model)
    lz = (np.asarray(model.log_evidence(BETA_GRID, p["lam"], p["gamma"], p["kappa"]))
          + np.log(np.cos(BETA_GRID) + 1e-300))
    w = np.exp(lz - lz.max())
    w /= w.sum()
    return p["beta"], float(np.sqrt(w @ (BETA_GRID - w @ BETA_GRID) ** 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_relinearisation_removes_the_beta_bias_of_a_30_percent_spot(seed):
    """Exact (X, Y)/F data of a 30% R★ spot (latitude 60°, SNR 300): the linear fit's β moves by
    more than its error, the relinearised fit's does not.

    The bias is measured against the same fit of the same data simulated with
    ``photocentre="linear"`` (same σ, same noise draws): that isolates the linearisation
    from the noise and the prior's pull, which move all fits alike (here by ~2 σ_β, because
    σ_β at the MAP hyperparameters is narrower than the full posterior; so the truth is
    checked only loosely).  Measured: linear +1.7–1.8 σ_β, relinearised 0.01 σ_β, seeds 0–3.
    """
    L, beta = 10, 0.7
    rng = np.random.default_rng(100 + seed)
    a = bm.spot(L, 0.30, np.radians(60.0), 0.3)
    t = np.sort(rng.uniform(0.0, 3.0, 100))
    state = rng.bit_generator.state
    ast, ph, _ = bm.observe(a, beta, t, snr=300.0, rng=rng)
    rng.bit_generator.state = state
    ast_l, ph_l, _ = bm.observe(a, beta, t, snr=300.0, rng=rng, photocentre="linear")
    b_ref, _ = _beta_fit(bm.SurfaceModel(L, 1.0, 0.0, ast_l, ph_l))
    lin = bm.SurfaceModel(L, 1.0, 0.0, ast, ph)
    b_lin, s_lin = _beta_fit(lin)
    b_rel, s_rel = _beta_fit(relinearize(lin, iterations=3))
    assert b_lin - b_ref > 1.2 * s_lin, (b_lin, b_ref, s_lin)  # β̂ high, as in the README table
    assert abs(b_rel - b_ref) < 0.2 * s_rel, (b_rel, b_ref, s_rel)
    assert abs(b_rel - beta) < 3.0 * s_rel and abs(b_rel - beta) < abs(b_lin - beta)


# ----------------------------------------------------------------------- the command line
def test_cli_fit_photocentre_exact_relinearises_and_records_it(sim, tmp_path, capsys):
    from _sim import cli_fit_args

    from bayesmap.cli import commands as cli

    truth = __import__("json").loads((sim / "truth.json").read_text())
    # bayesmap simulate writes the exact photocentre by default
    assert truth["photocentre"] == "exact"
    out = tmp_path / "fit"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert cli.main(cli_fit_args(sim, out, "--photocentre", "exact", nsteps=12)) == 0
    stdout = capsys.readouterr().out
    assert ("relinearising the photocentre" in stdout
            and "mean flux F over the astrometric epochs" in stdout)
    res, idata = bm.load(out / "posterior.nc")
    assert type(res.model) is bm.RelinearizedModel and res.model.photocentre["mode"] == "exact"
    flux = np.asarray(res.model.photocentre["mean_flux"][0])
    np.testing.assert_allclose(res.model.channels[0].projection[:, 0], 1.0 / flux, rtol=1e-15)
    np.testing.assert_array_equal(idata.constant_data["x_projection"].values[:, 0], 1.0 / flux)
    # photometry alone cannot be relinearised: one clear line, status 2
    code = cli.main(["fit", "--photocentre", "exact", "--photometry", str(sim / "photometry.csv"),
                     "--L", "3", "--period", "1", "--out", str(tmp_path / "ph"), "--nsteps", "5",
                     "--nwalkers", "8"])
    err = capsys.readouterr().err
    assert code == 2 and "expected astrometry or RVs with --photocentre exact" in err


def test_cli_simulate_linear_photocentre_is_the_old_data(tmp_path):
    from _sim import CLI_SIM

    from bayesmap.cli import commands as cli
    from bayesmap.data import files as io

    assert cli.main(["simulate", "--out", str(tmp_path / "e"), *CLI_SIM]) == 0
    assert cli.main(["simulate", "--out", str(tmp_path / "l"), *CLI_SIM,
                     "--photocentre", "linear"]) == 0
    e, lin = (io.read_astrometry(tmp_path / d / "astrometry.csv") for d in ("e", "l"))
    ph = io.read_photometry(tmp_path / "e" / "photometry.csv")
    np.testing.assert_array_equal(ph.flux,
                                  io.read_photometry(tmp_path / "l" / "photometry.csv").flux)
    assert not np.allclose(e.x, lin.x, rtol=1e-4, atol=0)
