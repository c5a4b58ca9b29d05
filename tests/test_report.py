"""Reports: files written, self-contained HTML, and a faithful re-render from posterior.nc alone."""

from __future__ import annotations

import base64
import json
import re
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import arviz as az
import numpy as np
import pytest

import bayesmap as bm
from bayesmap.inference import sampling
from bayesmap.output import report

L = 3
BETA = np.radians(52.0)
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def truth() -> dict:
    return {"beta": BETA, "coeffs": bm.spot(L, 0.4, np.radians(35.0), 0.0), "spot_lat_deg": 35.0,
            "spot_lon_deg": 0.0}


@pytest.fixture(scope="module")
def result(truth: dict) -> bm.SampleResult:
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 3.0, 30))
    c = truth["coeffs"]
    xy = bm.design_matrix(L, BETA, t, 1.0, 0.0, "astrometry") @ c
    f = bm.design_matrix(L, BETA, t, 1.0, 0.0, "photometry") @ c
    ast = bm.AstrometricData(t, xy[:30] + 2e-3 * rng.standard_normal(30),
                             xy[30:] + 2e-3 * rng.standard_normal(30), 2e-3)
    ph = bm.PhotometricData(t, f + 2e-3 * rng.standard_normal(30), 2e-3)
    model = bm.SurfaceModel(L, 1.0, 0.0, ast, ph)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=8, nsteps=60, seed=0, progress=False)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, result: bm.SampleResult, truth: dict) -> Path:
    out = tmp_path_factory.mktemp("report")
    path = report.write_report(result, out, truth=truth, command="bayesmap fit data.csv --L 3")
    assert path == out / "report.html"
    return out


def _section(text: str, title: str) -> str:
    """The HTML between an <h2> heading and the next one."""
    m = re.search(rf"<h2>{re.escape(title)}</h2>(.*?)<h2>", text, re.DOTALL)
    assert m, title
    return m.group(1)


def test_files_written(written: Path) -> None:
    for name in ("posterior.nc", "report.html", *(f"{f}.png" for f in report.FIGURES)):
        assert (written / name).is_file(), name
    for f in report.FIGURES:
        assert (written / f"{f}.png").read_bytes()[:8] == PNG


def test_html_is_self_contained(written: Path) -> None:
    text = (written / "report.html").read_text()
    assert "<script" not in text.lower()
    assert not re.search(r"""(src|href)=["'](?!data:)""", text)  # nothing loaded from outside
    uris = re.findall(r'<img alt="[^"]*" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(uris) == len(report.FIGURES)
    blobs = [base64.b64decode(u) for u in uris]
    assert all(b[:8] == PNG for b in blobs)
    on_disk = {(written / f"{f}.png").read_bytes() for f in report.FIGURES}
    assert set(blobs) == on_disk


def test_summary_table_matches_the_posterior(written: Path, result: bm.SampleResult) -> None:
    text = (written / "report.html").read_text()
    table = _section(text, "Posterior summary")
    idata = az.from_netcdf(written / "posterior.nc")
    beta = idata.posterior["beta"].values.ravel()
    lo, med, hi = np.percentile(beta, [5, 50, 95])
    # to the decimal place of the sd's second significant digit, the sd to two digits
    sd = float(np.std(beta))
    decimals = int(max(0, 1 - np.floor(np.log10(sd))))
    for v in (med, lo, hi):
        assert f"{v:.{decimals}f}" in table, (v, sd)
    assert f"{sd:.2g}" in table
    # emcee's tau and ESS for beta, from bayesmap.summary
    tau = result.tau["beta"]
    assert f"{tau:.3g}" in table
    assert f"{(result.nsteps - result.burn) * result.nwalkers / tau:.4g}" in table
    for name in ("β [rad]", "inclination", "λ", "κ"):
        assert name in table
    assert "γ</td>" not in table  # gamma is fixed by default, so not summarised
    assert f"{BETA:.4g}" in table  # truth column
    inc = np.percentile(idata.posterior["inc_deg"].values, 50)
    assert f"i = {inc:.1f}°" in text


def test_spot_intervals_and_provenance(written: Path, result: bm.SampleResult) -> None:
    text = (written / "report.html").read_text()
    idata = az.from_netcdf(written / "posterior.nc")
    spot = _section(text, "Spot location")
    # the spot section follows diagnostics.json: a table of the stored draws' spots for a
    # located spot, a plain "no spot location" for a prior-dominated map
    vague = "map" in json.loads((written / "diagnostics.json").read_text())["prior_dominated"]
    lat = idata.posterior["spot_lat_deg"].values.ravel()
    if vague:
        assert "No spot location: the map is prior-dominated" in spot
        assert "latitude [deg]" not in spot and lat.size
    else:
        lo, med, hi = np.percentile(lat, [5, 50, 95])
        assert f"<td>{med:.1f}</td><td>{lo:.1f}</td><td>{hi:.1f}</td>" in spot
    prov = text.split("<h2>Provenance</h2>")[1]
    assert "bayesmap fit data.csv --L 3" in prov
    import emcee
    import scipy

    for v in (np.__version__, scipy.__version__, emcee.__version__, az.__version__, bm.__version__):
        assert v in prov
    assert re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d", prov)


def test_posterior_nc_records_truth_and_reopens(written: Path, truth: dict) -> None:
    idata = az.from_netcdf(written / "posterior.nc")
    assert {"posterior", "sample_stats", "observed_data", "constant_data"} <= set(idata.groups())
    stored = json.loads(idata.posterior.attrs["bayesmap_truth"])
    assert stored["beta"] == pytest.approx(BETA)
    np.testing.assert_allclose(stored["coeffs"], truth["coeffs"])


def test_load_rebuilds_the_model_exactly(written: Path, result: bm.SampleResult) -> None:
    res, idata = bm.load(written / "posterior.nc")
    assert res.model.L == L and res.model.period == 1.0
    assert [c.name for c in res.model.channels] == ["x", "y", "flux"]
    # same data and set-up: the same evidence (the oracle is the original model)
    args = (np.array([0.2, 0.9, 1.3]), 50.0, 1.0, 3.0)
    np.testing.assert_allclose(res.model.log_evidence(*args), result.model.log_evidence(*args),
                               rtol=1e-12)
    np.testing.assert_array_equal(res.draws()["beta"], idata.posterior["beta"].values.T)
    assert res.free == result.free and res.tau == pytest.approx(result.tau)
    assert res.nsteps == result.nsteps and res.burn == result.burn
    assert res.space.priors == result.space.priors


def test_render_report_from_posterior_nc_alone(tmp_path: Path, written: Path) -> None:
    # copy only posterior.nc elsewhere: the re-render must not need anything else
    (tmp_path / "posterior.nc").write_bytes((written / "posterior.nc").read_bytes())
    path = report.render_report(tmp_path)
    new, old = path.read_text(), (written / "report.html").read_text()
    for title in ("Posterior summary", "Spot location", "Set-up"):
        assert _section(new, title) == _section(old, title)
    assert "bayesmap fit data.csv --L 3" in new
    for f in report.FIGURES:
        assert (tmp_path / f"{f}.png").is_file()


def test_write_report_accepts_inference_data(tmp_path: Path, result: bm.SampleResult) -> None:
    idata = result.to_inference_data(coeff_draws=False)
    path = report.write_report(idata, tmp_path)
    text = path.read_text()
    assert "(not recorded)" in text  # no command given
    assert "truth" not in _section(text, "Posterior summary")


def test_render_report_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="posterior.nc"):
        report.render_report(tmp_path)
    (tmp_path / "posterior.nc").write_text("not a netcdf file")
    with pytest.raises(bm.RunFileError, match=r"posterior\.nc: cannot be read"):
        report.render_report(tmp_path)
    assert not (tmp_path / "report.html").exists()


def test_write_report_errors(tmp_path: Path, result: bm.SampleResult) -> None:
    with pytest.raises(TypeError, match="truth"):
        report.write_report(result, tmp_path, truth=[0.9])
    foreign = az.from_dict(posterior={"beta": np.zeros((2, 5))})
    with pytest.raises(ValueError, match="bayesmap_run"):
        report.write_report(foreign, tmp_path)
    assert not (tmp_path / "posterior.nc").exists()  # nothing written for a foreign file


@pytest.mark.parametrize("damage", ["truncate", "garble", "drop_variable"])
def test_a_damaged_run_file_is_refused_with_its_name_and_never_rendered(
        tmp_path: Path, written: Path, damage: str) -> None:
    """A corrupted or partly unreadable posterior.nc names the file and renders nothing."""
    data = (written / "posterior.nc").read_bytes()
    nc = tmp_path / "posterior.nc"
    if damage == "truncate":  # a copy cut short, e.g. a full disk
        nc.write_bytes(data[: len(data) // 2])
    elif damage == "garble":  # bytes overwritten in the middle of the file
        mid = len(data) // 2
        nc.write_bytes(data[:mid] + bytes(4096) + data[mid + 4096:])
    else:  # a well-formed file without the posterior draws of a parameter
        idata = az.from_netcdf(written / "posterior.nc")
        idata.posterior = idata.posterior.drop_vars("kappa")
        idata.to_netcdf(str(nc))
    with pytest.raises(bm.RunFileError, match=re.escape(str(nc))):
        report.render_report(tmp_path)
    assert not (tmp_path / "report.html").exists()
    assert not list(tmp_path.glob("*.png"))


def test_report_html_is_rendered_from_the_template_file() -> None:
    from importlib import resources

    text = resources.files("bayesmap.output").joinpath("templates/report.html").read_text("utf-8")
    assert "$summary_table" in text and "$fig_corner" in text
    src = Path(report.__file__).read_text()
    assert "<!DOCTYPE html>" not in src  # the structure lives in the template, not in Python


def test_evidence_caption_says_when_the_sampler_was_tempered(tmp_path: Path, written: Path,
                                                             result: bm.SampleResult) -> None:
    from dataclasses import replace

    title = "Inclination: evidence and grid-MAP objective"
    assert result.tempering == sampling.DEFAULT_TEMPERING != 1
    tempered = _section((written / "report.html").read_text(), title)
    assert ("The log evidence (blue) is the evidence itself; the sampler used it to the power "
            f"1/T, T = {result.tempering:g}") in tempered
    exact = report.write_report(replace(result, tempering=1.0), tmp_path).read_text()
    assert "power 1/T" not in _section(exact, title)
