"""Named parameters: priors, the parameter space, and a new parameter added in one place."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from scipy import integrate, stats

import bayesmap as bm
from bayesmap.model.parameters import Parameter, prior_from_dict
from bayesmap.model.surface import Posterior

PRIORS = [bm.Uniform(1.0, 8.0), bm.LogUniform(0.1, 30.0), bm.Normal(2.37, 0.01),
          bm.Normal(0.0, 1.0, 0.5, 3.0), bm.Cosine(0.0, np.pi / 2), bm.Cosine(-0.4, 1.2)]


# ------------------------------------------------------------------ priors
@pytest.mark.parametrize("prior", PRIORS, ids=repr)
def test_prior_density_is_normalised_and_its_draws_follow_it(prior: bm.parameters.Prior) -> None:
    lo = prior.lo if np.isfinite(prior.lo) else prior.mu - 12 * prior.sd
    hi = prior.hi if np.isfinite(prior.hi) else prior.mu + 12 * prior.sd
    mass = integrate.quad(lambda x: float(np.exp(prior.log_prob(x))), lo, hi,
                          points=[(lo + hi) / 2], limit=200)[0]
    # a truncated Normal is normalised up to a constant
    if not isinstance(prior, bm.Normal) or not prior.finite:
        assert mass == pytest.approx(1.0, rel=1e-6)
    x = prior.sample(np.random.default_rng(0), 4000)
    assert np.all((x >= prior.lo) & (x <= prior.hi))
    grid = np.linspace(lo, hi, 4001)
    pdf = np.exp(prior.log_prob(grid))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    assert stats.kstest(x, lambda v: np.interp(v, grid, cdf)).pvalue > 1e-3
    if np.isfinite(prior.hi):
        assert prior.log_prob(prior.hi + 1.0) == -np.inf
    assert prior.log_prob(np.nan) == -np.inf
    assert prior_from_dict(json.loads(json.dumps(prior.to_dict()))) == prior


def test_prior_errors() -> None:
    with pytest.raises(ValueError, match="lo < hi"):
        bm.Uniform(3.0, 1.0)
    with pytest.raises(ValueError, match="finite Uniform"):
        bm.Uniform(0.0, np.inf)
    with pytest.raises(ValueError, match="0 < lo < hi"):
        bm.LogUniform(0.0, 1.0)
    with pytest.raises(ValueError, match="Normal sd"):
        bm.Normal(1.0, 0.0)
    with pytest.raises(ValueError, match=r"inside \[-pi/2, pi/2\]"):
        bm.Cosine(0.0, 2.0)
    with pytest.raises(ValueError, match="overlap"):
        bm.Uniform(0.0, 1.0).truncate(2.0, 3.0)
    with pytest.raises(ValueError, match="prior kind"):
        prior_from_dict({"kind": "cauchy", "lo": 0, "hi": 1})


# ------------------------------------------------------------------ the space
def test_space_unpacks_packs_and_converts_by_name() -> None:
    model_params = tuple(bm.PARAMETERS[n] for n in ("beta", "log10_lam", "gamma", "kappa"))
    space = bm.ParameterSpace.create(model_params, priors={"kappa": bm.Normal(3.0, 1.0)},
                                     fixed={"lam": 1e3})
    assert space.free == ("beta", "kappa") and space.fixed == {"gamma": 1.0, "log10_lam": 3.0}
    theta = np.array([[0.1, 2.0], [0.2, 3.0]])
    named = space.unpack(theta)
    np.testing.assert_array_equal(named["kappa"], [2.0, 3.0])
    np.testing.assert_array_equal(named["log10_lam"], [3.0, 3.0])
    np.testing.assert_array_equal(space.pack(named), theta)
    args = space.arguments(named)
    assert set(args) == {"beta", "lam", "gamma", "kappa"} and np.allclose(args["lam"], 1e3)
    d = space.derived(named)
    np.testing.assert_allclose(d["inc_deg"], 90 - np.degrees([0.1, 0.2]))
    # a Normal on kappa is truncated to nothing (kappa's domain is the real line); on beta to the
    # sphere
    lp = space.log_prior({"beta": np.array([0.5, 2.0]), "kappa": np.array([3.0, 3.0])})
    assert np.isfinite(lp[0]) and lp[1] == -np.inf
    beta_normal = bm.ParameterSpace.create(model_params, priors={"beta": bm.Normal(1.5, 1.0)})
    assert beta_normal.priors["beta"].hi == pytest.approx(np.pi / 2)
    back = bm.ParameterSpace.from_dict(model_params, json.loads(json.dumps(space.to_dict())))
    assert back == space


def test_space_errors() -> None:
    params = bm.SurfaceModel.parameters
    with pytest.raises(ValueError, match="fixed parameters among"):
        bm.ParameterSpace.create(params, fixed={"alpha": 1.0})
    with pytest.raises(ValueError, match="priors among"):
        bm.ParameterSpace.create(params, priors={"alpha": bm.Uniform(0, 1)})
    with pytest.raises(ValueError, match=r"fixed gamma in"):
        bm.ParameterSpace.create(params, fixed={"gamma": -1.0})
    with pytest.raises(ValueError, match="inside its domain"):
        bm.ParameterSpace.create(params, bounds={"beta": (-2.0, 1.0)})
    with pytest.raises(ValueError, match="a prior on 'log10_lam'"):
        # not silently in log10
        bm.ParameterSpace.create(params, priors={"lam": bm.Uniform(100.0, 1000.0)})
    with pytest.raises(ValueError, match="fixed once"):
        bm.ParameterSpace.create(params, fixed={"lam": 1e3, "log10_lam": 5.0})
    assert (bm.ParameterSpace.create(params, bounds={"lam": (100.0, 1e6)}).priors["log10_lam"]
            == bm.Uniform(2, 6))
    with pytest.raises(ValueError, match="3 free values"):
        bm.ParameterSpace.create(params).unpack(np.zeros((2, 2)))


def test_positional_and_named_calls_agree() -> None:
    t = np.linspace(0.0, 3.0, 40)
    ast, ph, _ = bm.observe(bm.spot(4, 0.3, 0.5, 0.0), 0.7, t, snr=30.0, rng=0)
    model = bm.SurfaceModel(4, astrometry=ast, photometry=ph)
    a = model.log_evidence(0.7, 1e3, 1.0, 3.0)
    b = model.log_evidence(beta=0.7, lam=1e3, gamma=1.0, kappa=3.0)
    assert a == b
    assert [p.name for p in model.parameters] == ["beta", "log10_lam", "gamma", "kappa", "period"]


# ------------------------------------------------------------------ a new parameter in one place
NOISE_SCALE = Parameter("noise_scale", bm.LogUniform(0.2, 5.0), (0.0, np.inf), r"$s_\sigma$",
                        "noise scale s (× quoted σ)", open_bounds=(True, False))


@dataclasses.dataclass(frozen=True)
class _ScaledPosterior(Posterior):
    """The base posterior with its covariance (and its draws' spread) multiplied by s²."""

    scale: float = 1.0

    def draw(self, rng: np.random.Generator | int, size: int = 1) -> np.ndarray:
        return self.mean + self.scale * (super().draw(rng, size) - self.mean)


class ToyModel(bm.SurfaceModel):
    """The base model plus one sampled parameter: a common scale s of every quoted σ.

    C = s²D + AΣAᵀ = s²(D + AΣ'Aᵀ) with Σ' = Σ/s², i.e. λ' = λ s² (exact for astrometry,
    which never sees the l = 0 term and its separate prior variance); so the evidence is the
    base one at λ' with its quadratic form divided by s² and log|C| raised by 2N log s,
    and the conditional posterior is the base one at λ' with the covariance times s².
    This class and NOISE_SCALE are the whole change: sampling, InferenceData, summaries,
    plots, the report and the run file take the new parameter from the declaration.
    """

    parameters = (*bm.SurfaceModel.parameters, NOISE_SCALE)

    def _base_terms(self, beta, lam, gamma, kappa, noise_scale, period):
        s = np.asarray(noise_scale, dtype=float)
        shape, batch, _ = self.batch(beta=beta, lam=np.asarray(lam) * s * s, gamma=gamma,
                                     kappa=kappa, period=period)
        quad, logdet = self.engine.terms_of(batch)
        return quad, logdet, np.broadcast_to(s, shape).ravel(), shape

    def log_evidence(self, beta, lam, gamma, kappa, noise_scale=1.0, period=None):  # type: ignore[override]
        quad, logdet, s, shape = self._base_terms(beta, lam, gamma, kappa, noise_scale, period)
        n = self.n_data
        out = -0.5 * (quad / s**2 + logdet + 2 * n * np.log(s) + n * np.log(2 * np.pi))
        return out.reshape(shape)

    def misfit(self, beta, lam, gamma, kappa, noise_scale=1.0, period=None):  # type: ignore[override]
        quad, _, s, shape = self._base_terms(beta, lam, gamma, kappa, noise_scale, period)
        return (quad / s**2).reshape(shape)

    def posterior(self, beta, lam, gamma, kappa, noise_scale=1.0, period=None):  # type: ignore[override]
        s = float(noise_scale)
        base = super().posterior(beta, lam * s * s, gamma, kappa, period=period)
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(Posterior)}
        fields["cov"] = base.cov * s * s
        return _ScaledPosterior(**fields, scale=s)


@pytest.fixture(scope="module")
def toy_run() -> tuple[ToyModel, bm.SampleResult]:
    L, beta = 4, 0.8
    t = np.sort(np.random.default_rng(1).uniform(0.0, 3.0, 80))
    coeffs = bm.spot(L, 0.3, 0.5, 0.2)
    clean, _, sig = bm.observe(coeffs, beta, t, snr=40.0, rng=2, noise=False)
    e = np.random.default_rng(3).standard_normal((3, t.size))
    # the quoted σ is half the true noise: the toy parameter must find s ≈ 2
    ast = bm.AstrometricData(t, clean.x + 2 * sig["sigma_x"] * e[0],
                             clean.y + 2 * sig["sigma_y"] * e[1],
                             sig["sigma_x"], sigma_y=sig["sigma_y"])
    model = ToyModel(L, astrometry=ast)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=16, nsteps=500, seed=4, progress=False)
    return model, res


def test_toy_evidence_is_the_dense_gaussian(toy_run: tuple[ToyModel, bm.SampleResult]) -> None:
    model, _ = toy_run
    A = model.design(0.8)
    s = 1.7
    C = (s * s * np.diag(model.noise_variance)
         + A @ np.diag(bm.prior_variance(4, 1e3, 1.0, 3.0)) @ A.T)
    ref = stats.multivariate_normal(np.zeros(A.shape[0]), C).logpdf(model.y)
    assert model.log_evidence(0.8, 1e3, 1.0, 3.0, s) == pytest.approx(ref, rel=1e-9)
    assert model.log_evidence(0.8, 1e3, 1.0, 3.0, 1.0) == pytest.approx(
        bm.SurfaceModel.log_evidence(model, 0.8, 1e3, 1.0, 3.0), rel=1e-12)


def test_a_new_parameter_flows_through_sampling_summaries_plots_and_the_run_file(
        toy_run: tuple[ToyModel, bm.SampleResult], tmp_path: Path) -> None:
    _model, res = toy_run
    assert res.free == ("beta", "log10_lam", "kappa", "noise_scale")
    s = res.draws(flat=True)["noise_scale"]
    lo, hi = np.percentile(s, [5, 95])
    assert lo < 2.0 < hi and lo > 1.3  # recovers the true scale and excludes the quoted one
    table = bm.summary(res)
    assert "noise_scale" in table.index and table.loc["noise_scale", "tau_emcee"] > 0
    fig = bm.corner_plot(res, truths={"noise_scale": 2.0})
    assert any(ax.get_xlabel() == r"$s_\sigma$" for ax in fig.axes)
    path = bm.write_report(res, tmp_path, truth={"noise_scale": 2.0, "beta": 0.8})
    text = path.read_text(encoding="utf-8")
    assert "noise scale s (× quoted σ)" in text
    back, idata = bm.load(tmp_path / "posterior.nc")
    assert isinstance(back.model, ToyModel) and "noise_scale" in idata.posterior
    np.testing.assert_array_equal(bm.summary(back).values, table.values)
    assert bm.render_report(tmp_path).read_text(encoding="utf-8").count("noise scale s") == 1
