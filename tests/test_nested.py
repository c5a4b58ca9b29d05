"""The Bayes factor of planets against none (bayesmap.inference.nested) against quadrature.

With β, the hyperparameters, Ω and e fixed, the evidence of the planet model is a
two-dimensional integral over (log P, M₀) of the exact marginal likelihood, which a
dense grid integrates; the model without planets has nothing free, so its evidence is
one exact evaluation.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.special import logsumexp
from test_orbits import P_ROT, THETA, L, _star

import bayesmap as bm
from bayesmap.inference.nested import nested_evidence, planet_bayes_factor, without_planets

ARGS = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2}
FIXED = {"beta": 0.6, "lam": 50.0, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2,
         "eccentricity": 0.2}
PRIOR = bm.LogUniform(400.0, 700.0)


def _model(amplitude: float, seed: int) -> bm.SurfaceModel:
    rng = np.random.default_rng(seed)
    orbit = {"P": 520.0, "e": 0.2, "M0": 2.0,
             "ti": tuple(amplitude * np.array([1.0, 0.25, -0.75, 0.5]))}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    comp = bm.KeplerOrbit.for_times(data.times, thiele_innes_sd=0.01)
    return bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])


def _quadrature_log_z(model: bm.SurfaceModel) -> float:
    """ln ∫ Z(P, M₀) π(P) π(M₀): trapezoid in log P (the prior is uniform there) and the
    periodic mean over M₀ (exact for a smooth periodic integrand)."""
    x = np.linspace(np.log(400.0), np.log(700.0), 3000)
    m = np.linspace(0.0, 2 * np.pi, 96, endpoint=False)
    xx, mm = (a.ravel() for a in np.meshgrid(x, m, indexing="ij"))
    z = np.concatenate([model.log_evidence(**ARGS, orbital_period=np.exp(xx[k:k + 8192]),
                                           eccentricity=np.full(xx[k:k + 8192].size, 0.2),
                                           mean_anomaly=mm[k:k + 8192])
                        for k in range(0, xx.size, 8192)]).reshape(x.size, m.size)
    over_m = logsumexp(z, axis=1) - np.log(m.size)
    top = over_m.max()
    return float(top + np.log(trapezoid(np.exp(over_m - top), x) / (x[-1] - x[0])))


@pytest.mark.parametrize("amplitude, sign", [(0.004, -1), (0.012, 1)])
def test_the_bayes_factor_matches_quadrature(amplitude: float, sign: int) -> None:
    model = _model(amplitude, seed=5)
    bf = planet_bayes_factor(model, priors={"orbital_period": PRIOR}, fixed=FIXED, nlive=200,
                             seed=1)
    ref = _quadrature_log_z(model) - float(without_planets(model).log_evidence(**ARGS))
    assert np.sign(ref) == sign  # one case for the planet, one against
    assert bf.none.log_z_err == 0.0 and bf.none.n_calls == 1  # nothing free: exact
    assert abs(bf.log_bf - ref) < max(3 * bf.log_bf_err, 0.05), (bf.log_bf, bf.log_bf_err, ref)
    assert bf.log_bf_err < 0.2
    d = bf.to_dict()
    assert d["log_bf"] == pytest.approx(bf.log_bf) and ("for" if sign > 0 else "against") in \
        bf.verdict or abs(bf.log_bf) < 1


def test_nested_evidence_is_seeded_and_refuses_bad_settings() -> None:
    model = _model(0.004, seed=5)
    kw = {"priors": {"orbital_period": PRIOR}, "fixed": FIXED, "nlive": 40}
    a, b = nested_evidence(model, seed=3, **kw), nested_evidence(model, seed=3, **kw)
    assert a.log_z == b.log_z and a.n_calls == b.n_calls
    assert a.free == ("orbital_period", "mean_anomaly")
    # tempering divides the log likelihood: a model with nothing free shows it exactly
    none = without_planets(model)
    fixed = {k: v for k, v in FIXED.items() if k != "eccentricity"}
    z1 = nested_evidence(none, fixed=fixed).log_z
    assert nested_evidence(none, fixed=fixed, tempering=4.0).log_z == pytest.approx(z1 / 4)
    with pytest.raises(ValueError, match="expected nlive >= 10"):
        nested_evidence(model, priors=kw["priors"], fixed=FIXED, nlive=5)
    with pytest.raises(ValueError, match="expected tempering T >= 1"):
        nested_evidence(model, priors=kw["priors"], fixed=FIXED, tempering=0.5)
    with pytest.raises(ValueError, match="expected a model with at least one KeplerOrbit"):
        planet_bayes_factor(none, fixed=fixed)
    from bayesmap.inference.nested import periodogram_bayes_factor

    with_planet = bm.sample(model, nwalkers=8, nsteps=4, seed=0, progress=False,
                            priors={"orbital_period": PRIOR}, fixed=FIXED, tempering=1.0)
    with pytest.raises(ValueError, match="expected null_result to be a run of the model without"):
        periodogram_bayes_factor(model, with_planet)


@pytest.mark.slow
def test_the_periodogram_bayes_factor_matches_nested_sampling() -> None:
    """With λ free in both models and (P, e, M₀) under the orbit's default priors, the
    expectation over the no-planet posterior of the orbit's grid integral agrees with
    dynesty's ratio of the two evidences."""
    import warnings

    from bayesmap.inference.nested import periodogram_bayes_factor

    rng = np.random.default_rng(5)
    orbit = {"P": 520.0, "e": 0.2, "M0": 2.0, "ti": (0.006, 0.0015, -0.0045, 0.003)}
    data = _star(rng, coeffs=bm.spot(L, 0.3, 0.5, 0.2), orbit=orbit, sigma=0.01)
    comp = bm.KeplerOrbit(1, (400.0, 700.0), thiele_innes_sd=0.01)
    model = bm.SurfaceModel(L, P_ROT, along_scan=data, angular_radius=THETA, components=[comp])
    fixed = {"beta": 0.6, "gamma": 1.0, "kappa": 2.0, "position_angle": 2.2}
    priors = {"log10_lam": bm.Uniform(0.0, 3.0)}
    bf = planet_bayes_factor(model, priors=priors, fixed=fixed, nlive=200, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        null = bm.sample(without_planets(model), nwalkers=8, nsteps=400, seed=1, progress=False,
                         priors=priors, fixed=fixed, tempering=1.0)
    grid = periodogram_bayes_factor(model, null, n_draws=24, oversample=8, seed=0)
    tol = 3 * np.hypot(bf.log_bf_err, grid["log_bf_err"]) + 0.05
    assert abs(grid["log_bf"] - bf.log_bf) < tol, (grid["log_bf"], grid["log_bf_err"], bf.log_bf,
                                                   bf.log_bf_err)
