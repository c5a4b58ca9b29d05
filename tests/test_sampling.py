"""emcee over β and the hyperparameters: recovery, coverage, resumption, errors."""

import warnings

import numpy as np
import pytest
from _sim import spot_data

import bayesmap as bm
from bayesmap.inference import sampling
from bayesmap.inference.sampling import _Target


def _run(model, **kw):
    opts = {"nwalkers": 16, "nsteps": 300, "seed": 1, "progress": False}
    opts.update(kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, **opts)


@pytest.fixture(scope="module")
def joint():
    beta = 0.9
    _, ast, pho = spot_data(8, beta, n=80, seed=5, snr=30.0)
    return beta, ast, pho


def _interval(res, q=90):
    b = res.draws(thin=1, flat=True)["beta"]
    return np.percentile(b, [50 - q / 2, 50, 50 + q / 2])


def test_joint_run_covers_true_beta(joint):
    beta, ast, pho = joint
    res = _run(bm.SurfaceModel(8, astrometry=ast, photometry=pho), nsteps=500)
    lo, med, hi = _interval(res)
    assert lo <= beta <= hi
    assert hi - lo < 0.4  # < 0.2 for the exact posterior; the default tempering T = 4 doubles it
    # a single spot is not a typical GMRF draw: the prior pulls beta down slightly (README)
    assert abs(med - beta) < 0.06
    assert res.chain.shape == (500, 16, 3)  # the free parameters only
    assert res.free == ("beta", "log10_lam", "kappa")
    assert np.all(res.draws(thin=1)["gamma"] == 1.0)  # gamma fixed by default
    assert 0.1 < res.acceptance.mean() < 0.9


def test_photometry_alone_constrains_beta_worse_than_joint(joint):
    beta, ast, pho = joint
    res_j = _run(bm.SurfaceModel(8, astrometry=ast, photometry=pho), nsteps=500)
    res_p = _run(bm.SurfaceModel(8, photometry=pho), nsteps=500)
    lo_j, med_j, hi_j = _interval(res_j)
    lo_p, med_p, hi_p = _interval(res_p)
    # the paper's central claim: wider or more biased without astrometry
    assert (hi_p - lo_p) > (hi_j - lo_j) or abs(med_p - beta) > abs(med_j - beta)
    rms_j = np.sqrt(np.mean((res_j.draws(thin=1, flat=True)["beta"] - beta) ** 2))
    rms_p = np.sqrt(np.mean((res_p.draws(thin=1, flat=True)["beta"] - beta) ** 2))
    assert rms_p > rms_j


def test_beta_interval_coverage_over_prior_simulations():
    """Data drawn from the model's own prior: 90% intervals must cover ~90% of the time.

    The exact marginal posterior of β at the true hyperparameters is the evidence on a
    fine grid times p(β) ∝ cos β; 40 independent data sets give a binomial check.
    """
    rng = np.random.default_rng(7)
    L, n, lam, gamma, kappa = 5, 40, 30.0, 1.0, 2.0
    grid = np.linspace(0.0, np.pi / 2, 721)
    hits = 0
    trials = 40
    for _ in range(trials):
        beta = np.arcsin(rng.uniform())  # p(beta) ∝ cos beta
        a = bm.gmrf(L, lam, gamma, kappa, rng, mean_variance=1.0)
        t = np.sort(rng.uniform(0, 2, n))
        x, y = np.split(bm.design_matrix(L, beta, t) @ a, 2)
        f = bm.design_matrix(L, beta, t, kind="photometry") @ a
        s = 0.02
        model = bm.SurfaceModel(L, astrometry=bm.AstrometricData(t, x + s * rng.normal(size=n),
                                                                   y + s * rng.normal(size=n), s),
                                photometry=bm.PhotometricData(t, f + s * rng.normal(size=n), s),
                                mean_variance=1.0)
        logp = (np.asarray(model.log_evidence(grid, lam, gamma, kappa))
                + np.log(np.cos(grid) + 1e-300))
        p = np.exp(logp - logp.max())
        cdf = np.cumsum(p) / p.sum()
        lo, hi = np.interp([0.05, 0.95], cdf, grid)
        hits += lo <= beta <= hi
    # binomial(40, 0.9): mean 36, sd 1.9; accept [30, 40]
    assert hits >= 30, f"coverage {hits}/{trials}"


def test_same_seed_same_chain_different_seed_different(joint):
    _beta, ast, _pho = joint
    model = bm.SurfaceModel(6, astrometry=ast)
    a = _run(model, nsteps=60, seed=3)
    b = _run(model, nsteps=60, seed=3)
    c = _run(model, nsteps=60, seed=4)
    np.testing.assert_array_equal(a.chain, b.chain)
    assert not np.array_equal(a.chain, c.chain)


def test_resumed_run_equals_uninterrupted_run(joint, tmp_path):
    _beta, ast, pho = joint
    model = bm.SurfaceModel(6, astrometry=ast, photometry=pho)
    full = _run(model, nsteps=120, seed=5)
    path = tmp_path / "run.h5"
    part = _run(model, nsteps=50, seed=5, backend=path)  # stopped part-way
    assert part.nsteps == 50
    with pytest.warns(sampling.ResumeWarning, match="at step 50 of 120"):  # the API says so too
        resumed = _run(model, nsteps=120, seed=5, backend=path)
    np.testing.assert_array_equal(resumed.chain, full.chain)
    np.testing.assert_array_equal(resumed.log_prob, full.log_prob)
    with pytest.warns(sampling.ResumeWarning, match="at step 120 of 120"):
        again = _run(model, nsteps=120, seed=5, backend=path)  # complete: nothing re-run
    np.testing.assert_array_equal(again.chain, full.chain)


def test_resume_refuses_a_different_configuration(joint, tmp_path):
    _beta, ast, _pho = joint
    model = bm.SurfaceModel(6, astrometry=ast)
    path = tmp_path / "run.h5"
    _run(model, nsteps=20, seed=5, backend=path)
    with pytest.raises(bm.BackendMismatchError, match="seed: stored 5; this run 6"):
        _run(model, nsteps=40, seed=6, backend=path)
    with pytest.raises(bm.BackendMismatchError, match="nwalkers: stored 16; this run 20"):
        _run(model, nsteps=40, seed=5, backend=path, nwalkers=20)


def test_vectorised_log_probability_matches_rows(joint):
    _beta, ast, pho = joint
    model = bm.SurfaceModel(6, astrometry=ast, photometry=pho)
    target = _Target(model, bm.ParameterSpace.create(model.parameters))
    theta = np.array([[0.3, 2.0, 2.0], [1.0, 4.0, 3.0], [2.0, 4.0, 3.0], [0.5, 20.0, 2.0]])
    batch = target(theta)
    rows = [target(t[None])[0] for t in theta]
    # equal to rounding, not bit for bit: the batched contractions of the evidence may block
    # differently for another batch size (measured: 5e-16 relative); a resumed run repeats the
    # same batches
    np.testing.assert_allclose(batch, rows, rtol=1e-13, atol=0)
    assert batch[2] == -np.inf and batch[3] == -np.inf  # outside the prior bounds
    # normalised priors: cos(beta) on [0, pi/2], uniform log10_lam on [-4, 12] and kappa on [-1, 8]
    ref = (model.log_evidence(0.3, 100.0, 1.0, 2.0) + np.log(np.cos(0.3)) - np.log(16.0)
           - np.log(9.0))
    assert batch[0] == pytest.approx(ref)


def test_fixed_parameters_and_all_free(joint):
    _beta, ast, _pho = joint
    model = bm.SurfaceModel(5, astrometry=ast)
    res = _run(model, nsteps=40, fixed={"beta": 0.5, "lam": 100.0, "gamma": None})
    assert res.free == ("gamma", "kappa")
    d = res.draws(thin=1)
    assert (np.all(d["beta"] == 0.5) and np.allclose(d["log10_lam"], 2.0)
            and np.allclose(d["lam"], 100.0))
    res = _run(model, nsteps=40, fixed={"gamma": None})
    assert res.free == ("beta", "log10_lam", "gamma", "kappa")


def test_short_chain_warns(joint):
    _beta, ast, _pho = joint
    with pytest.warns(bm.ShortChainWarning, match="50 autocorrelation times"):
        bm.sample(bm.SurfaceModel(5, astrometry=ast), nwalkers=8, nsteps=30, seed=0, progress=False)


def test_sample_bad_input(joint):
    _beta, ast, _pho = joint
    model = bm.SurfaceModel(5, astrometry=ast)
    with pytest.raises(TypeError, match="SurfaceModel"):
        bm.sample(ast)
    with pytest.raises(ValueError, match="nwalkers >= 6 for 3 free parameter"):
        bm.sample(model, nwalkers=4, nsteps=10, progress=False)
    with pytest.raises(ValueError, match="fixed parameters among"):
        bm.sample(model, fixed={"alpha": 1.0}, progress=False)
    with pytest.raises(ValueError, match="lower < upper"):
        bm.sample(model, bounds={"kappa": (3.0, 1.0)}, progress=False)
    with pytest.raises(ValueError, match="bounds among the model's parameters"):
        bm.sample(model, bounds={"alpha": (1.0, 2.0)}, progress=False)
    with pytest.raises(TypeError, match="bayesmap prior"):
        bm.sample(model, priors={"kappa": (1.0, 2.0)}, progress=False)
    with pytest.raises(ValueError, match="either fixed or given a prior"):
        bm.sample(model, priors={"kappa": bm.Uniform(1, 2)}, fixed={"kappa": 1.5}, progress=False)
    with pytest.raises(ValueError, match="at least one free parameter"):
        bm.sample(model, fixed={"beta": 0.1, "lam": 1.0, "gamma": 1.0, "kappa": 2.0},
                  progress=False)
    with pytest.raises(ValueError, match="burn < nsteps"):
        bm.sample(model, nwalkers=8, nsteps=10, burn=10, progress=False)
    with pytest.raises(ValueError, match="fixed lam"):
        bm.sample(model, fixed={"lam": -1.0}, progress=False)


@pytest.mark.slow
def test_emcee_beta_quantiles_match_the_exact_grid_posterior_and_cover():
    """The sampler against the exact 1-D posterior: hyperparameters fixed, β sampled.

    For data drawn from the prior, emcee's β quantiles must match the quadrature of
    evidence × p(β) on a fine grid, and its 90% intervals must cover the truth at
    about the nominal rate (binomial(8, 0.9): P(hits <= 5) = 3.8%).
    """
    rng = np.random.default_rng(21)
    L, n, lam, kappa = 5, 40, 30.0, 2.0
    grid = np.linspace(0.0, np.pi / 2, 2001)
    hits = 0
    for trial in range(8):
        beta = np.arcsin(rng.uniform())
        a = bm.gmrf(L, lam, 1.0, kappa, rng, mean_variance=1.0)
        t = np.sort(rng.uniform(0, 2, n))
        x, y = np.split(bm.design_matrix(L, beta, t) @ a, 2)
        s = 0.02
        model = bm.SurfaceModel(L, astrometry=bm.AstrometricData(t, x + s * rng.normal(size=n),
                                                                   y + s * rng.normal(size=n), s),
                                mean_variance=1.0)
        res = _run(model, nwalkers=8, nsteps=700, seed=trial,
                   fixed={"lam": lam, "gamma": 1.0, "kappa": kappa},
                   tempering=1.0)  # the exact posterior: tempering would widen it by design
        q_mc = np.percentile(res.draws(thin=1, flat=True)["beta"], [5, 50, 95])
        logp = np.asarray(model.log_evidence(grid, lam, 1.0, kappa)) + np.log(np.cos(grid) + 1e-300)
        p = np.exp(logp - logp.max())
        cdf = np.cumsum(p) / p.sum()
        q_grid = np.interp([0.05, 0.5, 0.95], cdf, grid)
        width = q_grid[2] - q_grid[0]
        np.testing.assert_allclose(q_mc, q_grid, atol=0.15 * width + 0.01)
        hits += q_mc[0] <= beta <= q_mc[2]
    assert hits >= 6, f"coverage {hits}/8"


def test_fixed_merges_with_the_default_and_none_frees(joint):
    _, ast, _ = joint
    model = bm.SurfaceModel(5, astrometry=ast)
    res = _run(model, nsteps=30, fixed={"beta": 0.7})
    assert res.free == ("log10_lam", "kappa")  # gamma stays fixed at its default
    assert np.all(res.draws(thin=1)["gamma"] == 1.0)
    with pytest.raises(ValueError,
                       match=r"fixed beta in \[-1.5708, 1.5708\] \(β \[rad\]\); got 2.0"):
        bm.sample(model, fixed={"beta": 2.0}, progress=False)
    with pytest.raises(ValueError, match=r"as \(lower, upper\)"):
        bm.sample(model, bounds={"beta": (0.0, 1.0, 2.0)}, progress=False)


def test_resume_refuses_different_data_or_period(joint, tmp_path):
    _, ast, _ = joint
    path = tmp_path / "run.h5"
    _run(bm.SurfaceModel(5, astrometry=ast), nsteps=20, seed=5, backend=path)
    with pytest.raises(bm.BackendMismatchError, match="model.period: stored 1.0; this run 1.3"):
        _run(bm.SurfaceModel(5, period=1.3, astrometry=ast), nsteps=40, seed=5, backend=path)
    other = bm.AstrometricData(ast.times, ast.x * 1.01, ast.y, ast.sigma)
    with pytest.raises(bm.BackendMismatchError, match="data_sha256"):
        _run(bm.SurfaceModel(5, astrometry=other), nsteps=40, seed=5, backend=path)


def test_the_walkers_angles_stay_in_their_domain_through_long_runs_and_resumes(tmp_path) -> None:
    # the evidence is periodic in Ω but emcee's moves are not: unwrapped, the walkers' spread
    # in Ω grew geometrically (|Ω| ~ 1e21 after 500 steps on the real Gaia sample, overflow
    # past 2,000); wrapped after every step it stays within a step of [0, 2π)
    from pathlib import Path

    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    model = bm.SurfaceModel(2, 3.0, along_scan=bm.read_gaia_epoch_astrometry(sample),
                            angular_radius=0.1)
    run = tmp_path / "chain.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = bm.sample(model, nwalkers=16, nsteps=300, seed=4, progress=False, backend=run)
        longer = bm.sample(model, nwalkers=16, nsteps=600, seed=4, progress=False, backend=run)
    j = first.space.free.index("position_angle")
    for res in (first, longer):
        omega = res.chain[..., j]
        assert np.all((omega >= 0) & (omega < 2 * np.pi))
    # the run file's steps precede their wrap: a move or two from the domain, never growing
    import h5py

    with h5py.File(run) as f:
        stored = np.concatenate([np.asarray(g["chain"])[..., j].ravel() for g in f.values()
                                 if isinstance(g, h5py.Group) and "chain" in g])
    assert stored.size == 600 * 16 and np.abs(stored).max() < 40 * np.pi
    np.testing.assert_array_equal(longer.chain[:300], first.chain)  # resumed, not restarted
    assert np.isfinite(longer.tau["position_angle"])
