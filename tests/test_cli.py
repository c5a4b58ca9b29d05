"""The command line, end to end on small data: simulate -> fit -> report, and clean errors."""

from __future__ import annotations

import contextlib
import io as stdio
import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import arviz as az
import emcee
import numpy as np
import pytest
from _sim import CLI_L, CLI_SIM, cli_fit_args

import bayesmap as bm
from bayesmap.cli import commands as cli
from bayesmap.data import files as io

L = CLI_L
SIM = CLI_SIM


def _fit_args(d: Path, out: Path, *extra: str, nsteps: int = 80) -> list[str]:
    return cli_fit_args(d, out, "--truth", str(d / "truth.json"), *extra, nsteps=nsteps)


@pytest.fixture(scope="module")
def fitted(sim: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, str]:
    out = tmp_path_factory.mktemp("fit")
    o, e = stdio.StringIO(), stdio.StringIO()  # module-scoped fixtures cannot use capsys
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        code = cli.main(_fit_args(sim, out))
    assert code == 0, e.getvalue()
    return out, o.getvalue(), e.getvalue()


# ------------------------------------------------------------------ simulate
def test_simulate_writes_data_and_truth(sim: Path) -> None:
    truth = json.loads((sim / "truth.json").read_text())
    assert truth["beta"] == pytest.approx(np.radians(52.0))
    assert truth["spot_lat_deg"] == 35.0 and truth["L"] == L
    c = np.asarray(truth["coeffs"])
    np.testing.assert_allclose(c, bm.spot(L, 0.3, np.radians(35.0), 0.0, contrast=0.7))
    ast = io.read_astrometry(sim / "astrometry.csv")
    ph = io.read_photometry(sim / "photometry.csv")
    assert len(ast) == len(ph) == 30
    assert np.all(np.diff(ast.times) >= 0) and ast.times.max() < 3.0  # three rotations
    # the paper's SNR: |noiseless modulation|_2 / sigma, per channel (the l = 0 term removed)
    mod = c.copy()
    mod[0] = 0.0
    fx = bm.design_matrix(L, truth["beta"], ast.times, kind="x") @ mod
    ff = bm.design_matrix(L, truth["beta"], ph.times, kind="flux") @ mod
    assert np.linalg.norm(fx) / ast.sigma[0] == pytest.approx(40.0)
    assert np.linalg.norm(ff) / ph.sigma[0] == pytest.approx(40.0)
    # the noise is of that size: residuals about the truth have the stated spread
    res = (ph.flux - bm.design_matrix(L, truth["beta"], ph.times, kind="flux") @ c) / ph.sigma
    assert 0.5 < np.std(res) < 1.6


def test_simulate_rejects_bad_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["simulate", "--out", str(tmp_path), "--beta-deg", "120"]) == 2
    err = capsys.readouterr().err
    assert "beta-deg" in err and "Traceback" not in err
    assert cli.main(["simulate", "--out", str(tmp_path), "--radius", "1.5"]) == 2
    assert "radius" in capsys.readouterr().err
    assert cli.main(["simulate", "--out", str(tmp_path), "--snr", "-3"]) == 2  # argparse type check
    assert "snr" in capsys.readouterr().err


# ------------------------------------------------------------------ fit and report
def test_fit_writes_outputs(fitted: tuple[Path, str, str]) -> None:
    out, stdout, stderr = fitted
    for name in ("chain.h5", "posterior.nc", "report.html", "maps.png", "corner.png",
                 "data_fit.png", "evidence.png"):
        assert (out / name).is_file(), name
    assert "inclination i = " in stdout and "truth 38.0°" in stdout
    assert f"report: {out / 'report.html'}" in stdout
    assert "ShortChainWarning" in stderr and "Traceback" not in stderr


def test_fit_posterior_reopens_with_arviz(fitted: tuple[Path, str, str], sim: Path) -> None:
    out = fitted[0]
    idata = az.from_netcdf(out / "posterior.nc")
    beta = idata.posterior["beta"].values
    assert beta.shape[0] == 8 and np.all((beta >= 0) & (beta <= np.pi / 2))
    np.testing.assert_array_equal(idata.observed_data["x"].values,
                                  io.read_astrometry(sim / "astrometry.csv").x)
    assert "bayesmap fit" in idata.posterior.attrs["bayesmap_command"]
    assert emcee.backends.HDFBackend(str(out / "chain.h5"), read_only=True).iteration == 80


def test_fit_resumes_from_the_chain(fitted: tuple[Path, str, str], sim: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fit"
    out.mkdir()
    # an "interrupted" run at step 80
    (out / "chain.h5").write_bytes((fitted[0] / "chain.h5").read_bytes())
    assert cli.main(_fit_args(sim, out, "--resume", nsteps=100)) == 0
    assert "resuming" in capsys.readouterr().err
    be = emcee.backends.HDFBackend(str(out / "chain.h5"), read_only=True)
    assert be.iteration == 100
    # the first 80 steps are the interrupted run's, untouched
    old = emcee.backends.HDFBackend(str(fitted[0] / "chain.h5"), read_only=True).get_chain()
    np.testing.assert_array_equal(be.get_chain()[:80], old)


def test_fit_resume_with_other_settings_is_refused(fitted: tuple[Path, str, str], sim: Path,
                                                   tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "chain.h5").write_bytes((fitted[0] / "chain.h5").read_bytes())
    args = _fit_args(sim, tmp_path, "--resume", nsteps=100)
    args[args.index("--nwalkers") + 1] = "10"
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "walkers" in err and "Traceback" not in err


def test_report_rerenders(fitted: tuple[Path, str, str], tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "posterior.nc").write_bytes((fitted[0] / "posterior.nc").read_bytes())
    assert cli.main(["report", str(tmp_path)]) == 0
    assert (tmp_path / "report.html").is_file()
    assert str(tmp_path / "report.html") in capsys.readouterr().out
    html = (tmp_path / "report.html").read_text()
    assert "truth" in html and "bayesmap fit" in html


def test_report_without_posterior(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "posterior.nc" in err and "Traceback" not in err


# ------------------------------------------------------------------ errors
def test_malformed_file_exits_2_naming_file_line_column(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("# astrometry\ntime,x,y,sigma\n0,0.1,0.2,0.01\n1,oops,0.2,0.01\n")
    assert cli.main(["fit", str(bad), "--L", "2", "--period", "1",
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "line 4" in err and "column 'x'" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_malformed_photometry(tmp_path: Path, sim: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "phot.csv"
    bad.write_text("time,flux,sigma\n0,1.0,0\n")
    args = ["fit", str(sim / "astrometry.csv"), "--photometry", str(bad), "--L", "2",
            "--period", "1", "--out", str(tmp_path / "o")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "phot.csv, line 2, column 'sigma'" in err and "Traceback" not in err


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["fit", str(tmp_path / "nope.csv"), "--L", "2", "--period", "1",
                     "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "nope.csv" in err and "Traceback" not in err


def test_bad_truth_json(tmp_path: Path, sim: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t = tmp_path / "truth.json"
    t.write_text('{"beta": 0.9,\n oops}')
    args = _fit_args(sim, tmp_path / "o")
    args[args.index("--truth") + 1] = str(t)
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "truth.json, line 2" in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [["fit", "a.csv", "--L", "3", "--out", "o"],  # --period missing
                                  ["fit", "a.csv", "--L", "3", "--period", "-1", "--out", "o"],
                                  ["fit", "a.csv", "--L", "x", "--period", "1", "--out", "o"],
                                  ["nonsense"], []])
def test_usage_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "usage:" in err and "Traceback" not in err


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    assert "demo" in capsys.readouterr().out


def test_subprocess_module_entry_point(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x,y,sigma\n0,0.1,0.2,0.01\n1,0.1,,0.01\n")
    proc = subprocess.run([sys.executable, "-m", "bayesmap.cli", "fit", str(bad), "--L", "2",
                           "--period", "1", "--out", str(tmp_path / "o")],
                          check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert f"{bad}, line 3, column 'y'" in proc.stderr
    assert "Traceback" not in proc.stderr
    ok = subprocess.run([sys.executable, "-m", "bayesmap.cli", "--version"], check=False,
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and bm.__version__ in ok.stdout


# ------------------------------------------------------------------ demo
def test_demo_fast(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["demo", "--fast", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "inclination i = " in out and "truth 38.0°" in out
    for name in ("astrometry.csv", "photometry.csv", "truth.json", "posterior.nc", "report.html"):
        assert (tmp_path / name).is_file()
    idata = az.from_netcdf(tmp_path / "posterior.nc")
    inc = np.median(idata.posterior["inc_deg"].values)
    assert abs(inc - 38.0) < 8.0  # a short chain, but the inclination is well constrained


def test_fit_converts_angular_units(sim: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    ast = io.read_astrometry(sim / "astrometry.csv")
    # R* = 250 µas
    uas = io.write_astrometry(tmp_path / "astrometry_uas.csv", ast, angular_radius=250.0)
    out = tmp_path / "fit"
    args = ["fit", str(uas), "--L", "2", "--period", "1", "--out", str(out), "--nwalkers", "6",
            "--nsteps", "20", "--angular-radius", "250"]
    assert cli.main(args) == 0
    idata = az.from_netcdf(out / "posterior.nc")
    np.testing.assert_allclose(idata.observed_data["x"].values, ast.x, rtol=1e-12)
    np.testing.assert_allclose(idata.constant_data["y_sigma"].values, ast.sigma_y, rtol=1e-12)
    assert "flux" not in idata.observed_data  # astrometry only
    capsys.readouterr()


def test_photometry_only_fit_and_bad_truth_file(tmp_path):
    sim = tmp_path / "sim"
    assert cli.main(["simulate", "--out", str(sim), "--L", "3", "--n-epochs", "30",
                     "--seed", "1"]) == 0
    out = tmp_path / "fitp"
    assert cli.main(["fit", "--photometry", str(sim / "photometry.csv"), "--L", "3",
                     "--period", "1", "--out", str(out), "--nwalkers", "8", "--nsteps", "40"]) == 0
    assert (out / "report.html").exists()
    bad = tmp_path / "truth.json"
    bad.write_text('{"beta": "0.9"}')
    assert cli.main(["fit", str(sim / "astrometry.csv"), "--L", "3", "--period", "1",
                     "--out", str(tmp_path / "f"), "--nwalkers", "8", "--nsteps", "20",
                     "--truth", str(bad)]) == 2
    assert cli.main(["fit", "--L", "3", "--period", "1", "--out", str(tmp_path / "g")]) == 2


# ------------------------------------------------------------------ parity with bm.sample
def test_fit_options_reach_the_sampler_and_the_run_file(sim: Path, tmp_path: Path) -> None:
    args = _fit_args(sim, tmp_path, "--fixed", "kappa=3", "--prior", "beta=normal:0.9,0.2",
                     "--fixed", "gamma=free", "--burn", "10", "--thin", "5",
                     "--mean-variance", "2.5", "--seed", "7", nsteps=40)
    assert cli.main(args) == 0
    res, idata = bm.load(tmp_path / "posterior.nc")
    assert res.free == ("beta", "log10_lam", "gamma") and res.fixed == {"kappa": 3.0, "period": 1.0}
    assert res.space.priors["beta"] == bm.Normal(0.9, 0.2, -np.pi / 2, np.pi / 2)
    assert res.burn == 10 and res.thin == 5 and res.seed == 7 and res.model.mean_variance == 2.5
    assert idata.posterior.sizes["draw"] == 6  # steps 10, 15, ..., 35
    np.testing.assert_array_equal(idata.posterior["kappa"].values, 3.0)


@pytest.mark.parametrize(("option", "message"), [
    (["--fixed", "kappa"], "NAME=VALUE"),
    (["--fixed", "kappa=abc"], "a number or 'free'"),
    (["--prior", "kappa=cauchy:0,1"], "KIND one of uniform, loguniform, normal, cosine"),
    (["--prior", "kappa=uniform:0"], "2 numbers"),
    (["--prior", "kappa=uniform:3,1"], "lo < hi"),
    (["--fixed", "alpha=1"], "among the model's parameters"),
    (["--nwalkers", "3", "--fixed", "beta=0.5", "--fixed", "lam=100"], "nwalkers >= 4"),
    (["--burn", "80"], "burn < nsteps"),
])
def test_bad_fit_options_exit_2_with_one_line(sim: Path, tmp_path: Path, option: list[str],
                                              message: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(_fit_args(sim, tmp_path, *option)) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


@pytest.mark.parametrize(("content", "message"), [
    (b"time,x,y,sigma\n0.0,0.1,0.2,0.01\n0.5,0.1\xe9,0.2,0.01\n", "line 3"),
    (b"\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03", "gzip"),
    (b"time,x,y,sigma\n\x00\x01\x02\x03\n", "binary"),
])
def test_undecodable_input_names_the_file_and_line(tmp_path: Path, content: bytes, message: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "astrometry.csv"
    bad.write_bytes(content)
    assert cli.main(["fit", str(bad), "--L", "2", "--period", "1",
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and message in err and "Traceback" not in err, err
