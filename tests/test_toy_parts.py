"""Three new model parts, each one module plus its registration (tests/toys/).

Each toy's evidence is checked against the dense Gaussian built independently from
:func:`bayesmap.design_matrix` (never from the engine), and its parameter is followed
through sampling, the summary, the corner plot, the run file and the report.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.cli import commands as cli
from tests.toys.ar1_prior import AR1Prior
from tests.toys.sinusoid import Sinusoid

L, BETA, LAM, GAMMA, KAPPA = 3, 0.7, 30.0, 1.0, 2.0
TIMES = np.sort(np.random.default_rng(11).uniform(0.0, 12.0, 90))


def _coefficients() -> np.ndarray:
    return bm.spot(L, 0.4, 0.6, 0.25)


def _dense_evidence(A: np.ndarray, cov: np.ndarray, noise: np.ndarray, y: np.ndarray,
                    mean: np.ndarray | None = None) -> float:
    """log N(y; A mean, D + A cov Aᵀ), formed densely in whitened units: D^{-1/2} C D^{-1/2}
    = I + G Gᵀ has eigenvalues ≥ 1, so its Cholesky factor stays exact however vague the
    prior (scipy's logpdf of C itself loses ~1e-9 with a prior sd 10× the data's)."""
    s = np.sqrt(noise)
    w, V = np.linalg.eigh(cov)
    G = (A @ (V * np.sqrt(np.clip(w, 0.0, None)))) / s[:, None]
    r = (y - (0.0 if mean is None else A @ mean)) / s
    Lc = np.linalg.cholesky(np.eye(y.size) + G @ G.T)
    z = np.linalg.solve(Lc, r)
    return float(-0.5 * (z @ z) - np.sum(np.log(np.diag(Lc))) - np.sum(np.log(s))
                 - 0.5 * y.size * np.log(2 * np.pi))


def _gmrf_cov(lam: float = LAM, gamma: float = GAMMA, kappa: float = KAPPA) -> np.ndarray:
    return np.diag(bm.prior_variance(L, lam, gamma, kappa))


# ------------------------------------------------------------------------------ the channel kind
def _scaled_x_model(gain: float = 2.0) -> bm.SurfaceModel:
    import tests.toys.scaled_x  # noqa: F401  (registers the kind)

    a = _coefficients()
    rng = np.random.default_rng(5)
    x = gain * bm.design_matrix(L, BETA, TIMES, kind="x") @ a
    f = bm.design_matrix(L, BETA, TIMES, kind="flux") @ a
    sx, sf = 0.05 * np.std(x), 0.05 * np.std(f)
    gx = bm.Channel.create("gx", TIMES, x + sx * rng.standard_normal(x.size), np.full(x.size, sx),
                           [1.0, 0.0, 0.0], kind="scaled_x")
    flux = bm.PhotometricData(TIMES, f + sf * rng.standard_normal(f.size), sf)
    return bm.SurfaceModel(L, photometry=flux, channels=[gx])


def test_scaled_x_kind_evidence_is_the_dense_gaussian() -> None:
    model = _scaled_x_model()
    assert [p.name for p in model.parameters] == ["beta", "log10_lam", "gamma", "kappa", "x_gain",
                                                  "period"]
    for beta, g in [(0.7, 2.0), (-0.3, 0.5), (1.2, 5.0)]:
        A = np.vstack([bm.design_matrix(L, beta, TIMES, kind="flux"),
                       g * bm.design_matrix(L, beta, TIMES, kind="x")])
        ref = _dense_evidence(A, _gmrf_cov(), model.noise_variance, model.y)
        got = model.log_evidence(beta=beta, lam=LAM, gamma=GAMMA, kappa=KAPPA, x_gain=g)
        assert got == pytest.approx(ref, rel=1e-9)
        np.testing.assert_allclose(model.design(beta=beta, x_gain=g), A, rtol=1e-12, atol=1e-14)
    # the gain is a scale of its own: the photometry alone does not feel it
    assert model.log_evidence(BETA, LAM, GAMMA, KAPPA, x_gain=0.0) == -np.inf


# ------------------------------------------------------------------------------ the prior family
def _ar1_cov(rho: float, lam: float = LAM, gamma: float = GAMMA,
             kappa: float = KAPPA) -> np.ndarray:
    """Dense Σ over the (l, m) coefficients: ρ^|l-l'| √(v_l v_l') between equal m, zero across m."""
    v = bm.prior_variance(L, lam, gamma, kappa)[[l * l + l for l in range(L + 1)]]
    n = (L + 1) ** 2
    index = [(l, m) for l in range(L + 1) for m in range(-l, l + 1)]
    cov = np.zeros((n, n))
    for i, (l, m) in enumerate(index):
        for j, (lp, mp) in enumerate(index):
            if m == mp:
                cov[i, j] = np.sqrt(v[l] * v[lp]) * rho ** abs(l - lp)
    return cov


def _ar1_model() -> bm.SurfaceModel:
    ast, flux, _ = bm.observe(_coefficients(), BETA, TIMES, snr=30.0, rng=6, photocentre="linear")
    return bm.SurfaceModel(L, astrometry=ast, photometry=flux, prior=AR1Prior(mean_intensity=1.0))


def _joint_design(model: bm.SurfaceModel, beta: float) -> np.ndarray:
    kinds = {"x": "x", "y": "y", "flux": "flux"}
    return np.vstack([bm.design_matrix(L, beta, c.times, kind=kinds[c.name])
                      for c in model.channels])


def test_ar1_prior_evidence_and_posterior_are_the_dense_gaussian() -> None:
    model = _ar1_model()
    assert model.prior.arguments == ("lam", "gamma", "kappa", "rho")
    mean = np.zeros((L + 1) ** 2)
    mean[0] = np.sqrt(4 * np.pi)
    for beta, rho in [(0.7, 0.6), (-1.1, -0.4), (0.2, 0.0)]:
        A = _joint_design(model, beta)
        cov = _ar1_cov(rho)
        ref = _dense_evidence(A, cov, model.noise_variance, model.y, mean)
        got = model.log_evidence(beta=beta, lam=LAM, gamma=GAMMA, kappa=KAPPA, rho=rho)
        assert got == pytest.approx(ref, rel=1e-9)
    # the conditional posterior in information form: (Σ⁻¹ + AᵀD⁻¹A)⁻¹, mean μ + that × AᵀD⁻¹(y − Aμ)
    A, cov = _joint_design(model, BETA), _ar1_cov(0.6)
    AtD = A.T / model.noise_variance
    post_cov = np.linalg.inv(np.linalg.inv(cov) + AtD @ A)
    post = model.posterior(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA, rho=0.6)
    np.testing.assert_allclose(post.mean, mean + post_cov @ AtD @ (model.y - A @ mean),
                               rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(post.cov, post_cov, rtol=1e-6, atol=1e-12)
    # ρ = 0 without the mean is the GMRF: the general path agrees with the fast one
    zero = bm.SurfaceModel(L, astrometry=model.astrometry, photometry=model.photometry,
                           prior=AR1Prior(mean_intensity=0.0))
    plain = bm.SurfaceModel(L, astrometry=model.astrometry, photometry=model.photometry)
    assert zero.log_evidence(BETA, LAM, GAMMA, KAPPA, 0.0) == pytest.approx(
        plain.log_evidence(BETA, LAM, GAMMA, KAPPA), rel=1e-11)
    assert model.log_evidence(BETA, LAM, GAMMA, KAPPA, rho=1.0) == -np.inf


# ------------------------------------------------------------------------------ the component
NU = 0.23


def _sinusoid_model() -> bm.SurfaceModel:
    ast, flux, _ = bm.observe(_coefficients(), BETA, TIMES, snr=30.0, rng=7, photocentre="linear")
    amp = 3.0 * np.std(ast.x)
    x = ast.x + amp * np.sin(2 * np.pi * NU * TIMES + 0.4)
    ast = bm.AstrometricData(TIMES, x, ast.y, ast.sigma, sigma_y=ast.sigma_y)
    return bm.SurfaceModel(L, astrometry=ast, photometry=flux, components=[Sinusoid(("x",))])


def test_sinusoid_component_evidence_and_amplitudes_are_the_dense_gaussian() -> None:
    model = _sinusoid_model()
    sd = 10.0 * np.max(np.abs(model.y))
    on = np.concatenate([np.full(c.size, c.name == "x") for c in model.channels])
    t = np.concatenate([c.times for c in model.channels])
    for beta, nu in [(BETA, NU), (-0.4, 0.11), (1.0, 0.41)]:
        A = _joint_design(model, beta)
        Cs = np.stack([np.sin(2 * np.pi * nu * t) * on, np.cos(2 * np.pi * nu * t) * on], axis=1)
        full = np.hstack([A, Cs])
        cov = np.zeros((full.shape[1],) * 2)
        cov[: A.shape[1], : A.shape[1]] = _gmrf_cov()
        cov[A.shape[1]:, A.shape[1]:] = np.diag([sd * sd] * 2)
        ref = _dense_evidence(full, cov, model.noise_variance, model.y)
        got = model.log_evidence(beta=beta, lam=LAM, gamma=GAMMA, kappa=KAPPA, nu=nu)
        assert got == pytest.approx(ref, rel=1e-9)
    # the amplitudes' conditional posterior, the map marginalised
    Cn = np.diag(model.noise_variance) + A @ _gmrf_cov(LAM, GAMMA, KAPPA) @ A.T
    Ci = np.linalg.inv(Cn)
    prec = Cs.T @ Ci @ Cs + np.eye(2) / sd**2
    mean = np.linalg.solve(prec, Cs.T @ Ci @ model.y)
    amps = model.nuisance_posterior(beta=1.0, lam=LAM, gamma=GAMMA, kappa=KAPPA, nu=0.41)
    assert amps.names == ("sin_amplitude", "cos_amplitude")
    np.testing.assert_allclose(amps.mean, mean, rtol=1e-7)
    np.testing.assert_allclose(amps.cov, np.linalg.inv(prec), rtol=1e-6)
    # the evidence peaks at the injected frequency
    grid = np.linspace(0.05, 0.5, 181)
    z = model.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA, nu=grid)
    assert abs(grid[np.argmax(z)] - NU) < 0.01


# ----------------------------------------------------------------------------- through the pipeline
CASES: dict[str, tuple[Any, str, float, str]] = {
    # model builder, parameter, truth, its description in the report
    "scaled_x": (_scaled_x_model, "x_gain", 2.0, "gain g of the scaled-X channel"),
    "ar1": (_ar1_model, "rho", np.nan, "degree correlation ρ"),
    "sinusoid": (_sinusoid_model, "nu", NU, "sinusoid frequency ν (1/time)"),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def toy_run(request: pytest.FixtureRequest) -> tuple[str, bm.SampleResult]:
    build = CASES[request.param][0]
    fixed = {"gamma": GAMMA, "kappa": KAPPA}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(build(), nwalkers=16, nsteps=300, seed=3, progress=False, fixed=fixed)
    return request.param, res


def test_a_new_part_flows_through_sampling_summary_corner_run_file_and_report(
        toy_run: tuple[str, bm.SampleResult], tmp_path: Path) -> None:
    case, res = toy_run
    _, name, truth, description = CASES[case]
    assert name in res.free
    draws = res.draws(flat=True)[name]
    assert np.all(np.isfinite(draws))
    if np.isfinite(truth):  # the data carry it: the 1–99% interval covers the truth
        lo, hi = np.percentile(draws, [1, 99])
        assert lo < truth < hi
    table = bm.summary(res)
    assert name in table.index and table.loc[name, "tau_emcee"] > 0
    fig = bm.corner_plot(res)
    label = next(p.label for p in res.model.parameters if p.name == name)
    assert any(label in (ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes)
    truths = {name: truth} if np.isfinite(truth) else None
    path = bm.write_report(res, tmp_path, truth=truths)
    assert description in path.read_text(encoding="utf-8")
    back, idata = bm.load(tmp_path / "posterior.nc")
    assert name in idata.posterior
    assert back.model.config() == res.model.config()
    assert [c.kind for c in back.model.channels] == [c.kind for c in res.model.channels]
    # the walkers' final positions, by name
    last = res.space.arguments(res.space.unpack(res.chain[-1]))
    z = res.model.log_evidence(**last)
    assert np.all(np.isfinite(z))
    np.testing.assert_allclose(back.model.log_evidence(**last), z, rtol=1e-12)
    np.testing.assert_array_equal(bm.summary(back).values, table.values)
    assert description in bm.render_report(tmp_path).read_text(encoding="utf-8")
    module = {"scaled_x": "scaled_x", "ar1": "ar1_prior", "sinusoid": "sinusoid"}[case]
    assert cli.main(["report", str(tmp_path), "--import", f"tests.toys.{module}"]) == 0
    assert cli.main(["report", str(tmp_path), "--import", "tests.toys.nowhere"]) == 2


def test_registration_refuses_a_taken_kind_and_accepts_a_redefinition() -> None:
    with pytest.raises(ValueError, match="'gmrf' is registered already by "
                                         "bayesmap.model.priors.GMRFPrior"):
        bm.register_prior(type("Impostor", (bm.MapPrior,), {"kind": "gmrf"}))
    with pytest.raises(TypeError, match="expected a LinearComponent subclass with a kind"):
        bm.register_component(AR1Prior)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'photometry' is registered already"):
        bm.register_kind(bm.ChannelKind("photometry", ((0, bm.Term("x")),)))
    # a class defined again under its own module and name (a cell run twice) replaces itself
    namespace = {"__module__": Sinusoid.__module__, "__qualname__": Sinusoid.__qualname__,
                 "kind": Sinusoid.kind}
    again = type("Sinusoid", (Sinusoid,), namespace)
    try:
        assert bm.register_component(again) is again
        assert bm.model.components.COMPONENTS["sinusoid"] is again
    finally:
        bm.register_component(Sinusoid)
    with pytest.raises(ValueError, match="of a registered kind .* got 'nowhere' \\(import the "
                                         "module that registers it first\\)"):
        bm.SurfaceModel(2, channels=[bm.Channel.create("c", TIMES, np.zeros(TIMES.size), 1.0,
                                                       [1.0, 0.0, 0.0], kind="nowhere")])


@bm.register_component
class _Broken(Sinusoid):
    """A sinusoid whose columns come out wrong in the way ``how`` says."""

    kind = "broken_sinusoid"

    def __init__(self, how: str = "", channels: tuple[str, ...] = ("x",), scale: float = 10.0
                 ) -> None:
        super().__init__(channels, scale)
        self.how = how

    def columns(self, times: Any, channels: Any, args: Any) -> Any:
        good = super().columns(times, channels, args)
        return {"2d": good[..., 0], "rows": good[:, :-3], "list": good.tolist(),
                "nan": good * np.nan, "complex": good * (1 + 1j),
                "extra": np.concatenate([good, good], axis=-1),
                "first": good[:1]}.get(self.how, good)

    def sd(self, y: Any) -> Any:
        return {"short": np.ones(1), "negative": -np.ones(2)}.get(self.how, super().sd(y))

    def config(self) -> dict[str, Any]:
        return {**super().config(), "how": self.how}


@pytest.mark.parametrize("how, message", [
    ("2d", r"got shape \(3, 270\)"), ("rows", r"got shape \(3, 267, 2\)"), ("list", "got list"),
    ("nan", "got non-finite values"), ("complex", "got complex128"),
    ("extra", r"got shape \(3, 270, 4\)"), ("first", r"got shape \(1, 270, 2\)"),
])
def test_a_component_with_wrong_columns_is_refused_by_name(how: str, message: str) -> None:
    """Three sets at once: one set's columns for all three (``first``) is refused too."""
    model = _sinusoid_model()
    broken = bm.SurfaceModel(L, astrometry=model.astrometry, photometry=model.photometry,
                             components=[_Broken(how)])
    with pytest.raises(ValueError, match=r"expected _Broken \(kind 'broken_sinusoid'\) to return "
                                         r"real, "
                                         r"finite columns of shape .*; " + message):
        broken.log_evidence(beta=BETA, lam=LAM, gamma=GAMMA, kappa=KAPPA, nu=[0.1, NU, 0.4])


@pytest.mark.parametrize("how", ["short", "negative"])
def test_a_component_with_wrong_widths_is_refused_when_the_model_is_built(how: str) -> None:
    model = _sinusoid_model()
    with pytest.raises(ValueError, match=r"expected _Broken.sd \(kind 'broken_sinusoid'\) to "
                                         r"return 2 positive, finite"):
        bm.SurfaceModel(L, astrometry=model.astrometry, components=[_Broken(how)])


def test_a_part_that_cannot_be_rebuilt_from_its_config_is_refused_before_the_fit() -> None:
    class NoKind(Sinusoid):
        def config(self) -> dict[str, Any]:
            return {"channels": list(self.channels)}

    @bm.register_component
    class Unbuildable(Sinusoid):
        kind = "unbuildable"

        def config(self) -> dict[str, Any]:
            return {**super().config(), "colour": "red"}

    @bm.register_component
    class Forgetful(Sinusoid):  # the scale is not in its config: a reload would lose it
        kind = "forgetful"

        def config(self) -> dict[str, Any]:
            return {"kind": self.kind, "channels": list(self.channels)}

    @bm.register_component
    class NotJSON(Sinusoid):
        kind = "not_json"

        def config(self) -> dict[str, Any]:
            return {**super().config(), "scale": np.float32(self.scale)}

    model = _sinusoid_model()
    with pytest.raises(ValueError, match=r"expected Forgetful.config\(\) to hold everything "
                                         r"that sets the component: .* attributes \['scale'\]"):
        bm.SurfaceModel(L, astrometry=model.astrometry, components=[Forgetful(scale=3.0)])
    with pytest.raises(ValueError, match=r"expected NotJSON.config\(\) to be JSON-ready"):
        bm.SurfaceModel(L, astrometry=model.astrometry, components=[NotJSON()])
    with pytest.raises(ValueError, match=r"expected NoKind.config\(\) to return \{'kind': "
                                         r"'sinusoid', ...\}"):
        bm.SurfaceModel(L, astrometry=model.astrometry, components=[NoKind()])
    with pytest.raises(ValueError, match=r"expected Unbuildable\(\*\*config\) to rebuild"):
        bm.SurfaceModel(L, astrometry=model.astrometry, components=[Unbuildable()])


def test_channels_and_kinds_are_checked_where_they_meet_the_model() -> None:
    import tests.toys.scaled_x  # noqa: F401  (registers the kind)

    y = np.zeros(TIMES.size)
    stray = bm.Channel.create("gx", TIMES, y, 1.0, [1.0, 0.0, 1.0], kind="scaled_x")
    with pytest.raises(ValueError, match="expected channel 'gx' of kind 'scaled_x' to weigh only "
                                         "X; got non-zero weights on F"):
        bm.SurfaceModel(L, channels=[stray])
    twice = [bm.Channel.create("c", TIMES, y, 1.0, [0.0, 0.0, 1.0], kind="photometry")] * 2
    with pytest.raises(ValueError, match=r"expected distinct channel names .* \['c'\] more than"):
        bm.SurfaceModel(L, channels=twice)
    with pytest.raises(ValueError, match="expected the scale 'nope' of kind 'k1' among its "
                                         "declared parameters"):
        bm.register_kind(bm.ChannelKind("k1", ((0, bm.Term("x", "nope")),)))
    with pytest.raises(ValueError, match=r"expected new parameter names in kind 'k2'; \['beta'\]"):
        bm.register_kind(bm.ChannelKind("k2", ((0, bm.Term("x", "beta")),),
                                        parameters=(bm.PARAMETERS["beta"],)))


def test_named_arguments_say_which_names_are_wrong() -> None:
    model = _ar1_model()
    with pytest.raises(ValueError, match=r"expected values for \['kappa', 'lam', 'rho'\]"):
        model.log_evidence(beta=BETA)
    with pytest.raises(ValueError, match=r"broadcast to one shape; got beta \(3,\), lam \(2,\)"):
        model.log_evidence(beta=np.zeros(3), lam=np.ones(2), gamma=1.0, kappa=2.0, rho=0.1)
    with pytest.raises(ValueError, match="expected numeric beta; got dtype bool"):
        model.log_evidence(beta=True, lam=LAM, gamma=GAMMA, kappa=KAPPA, rho=0.1)


def test_a_prior_with_wrong_blocks_is_refused_by_name_when_the_model_is_built() -> None:
    @bm.register_prior
    class Negative(bm.GMRFPrior):
        kind = "negative"

        def degree_variance(self, L: int, args: Any) -> Any:
            return -super().degree_variance(L, args)

    @bm.register_prior
    class Short(bm.GMRFPrior):
        kind = "short"

        def degree_variance(self, L: int, args: Any) -> Any:
            return super().degree_variance(L, args)[:, :-1]

    @bm.register_prior
    class Ragged(AR1Prior):
        kind = "ragged"

        def order_roots(self, L: int, args: Any) -> Any:
            return super().order_roots(L, args)[..., :-1]

    class Unregistered(bm.GMRFPrior):  # kind "gmrf": a run file would rebuild a GMRFPrior
        pass

    ast = _ar1_model().astrometry
    with pytest.raises(ValueError, match=r"expected Unregistered registered under a kind of its "
                                         r"own \(a run file would rebuild a GMRFPrior"):
        bm.SurfaceModel(L, astrometry=ast, prior=Unregistered())
    with pytest.raises(ValueError, match=r"expected Negative.degree_variance finite and positive"):
        bm.SurfaceModel(L, astrometry=ast, prior=Negative())
    with pytest.raises(ValueError, match=r"expected Short.degree_variance of shape \(3, 4\) for 3 "
                                         r"argument sets at L = 3; got shape \(3, 3\)"):
        bm.SurfaceModel(L, astrometry=ast, prior=Short())
    with pytest.raises(ValueError, match=r"expected Ragged.order_roots of shape \(3, 4, 4, 4\)"):
        bm.SurfaceModel(L, astrometry=ast, prior=Ragged())
