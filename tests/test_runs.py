"""Runs that lose nothing: resume by default, refusals that name the field, kills, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import emcee
import h5py
import numpy as np
import pytest
from _sim import CLI_L, cli_fit_args

import bayesmap as bm
from bayesmap.cli import commands as cli
from bayesmap.inference import sampling

L = CLI_L
ENV = {**os.environ, "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"}


def _fit_args(d: Path, out: Path, *extra: str, nsteps: int = 60) -> list[str]:
    """A small fit; 60 steps take a few seconds (long enough to be killed part-way in a
    subprocess)."""
    return cli_fit_args(d, out, "--seed", "3", *extra, nsteps=nsteps)


@pytest.fixture(scope="module")
def reference(sim: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted 60-step fit: the oracle for every interrupted one."""
    out = tmp_path_factory.mktemp("ref")
    assert cli.main(_fit_args(sim, out)) == 0
    return out


def _chain(path: Path) -> tuple[np.ndarray, np.ndarray, int]:
    be = sampling.RunBackend(str(path), read_only=True)
    return be.get_chain(), be.accepted, be.iteration


def _posterior_acceptance(out: Path) -> np.ndarray:
    res, _ = bm.load(out / "posterior.nc")
    return np.asarray(res.acceptance)


# ------------------------------------------------------------------ resume and restart
def test_rerun_resumes_by_default_and_says_so(sim: Path, reference: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(_fit_args(sim, tmp_path, nsteps=25)) == 0  # a run stopped at step 25
    capsys.readouterr()
    assert cli.main(_fit_args(sim, tmp_path)) == 0  # the same command, no flag
    err = capsys.readouterr().err
    assert "resuming the chain" in err
    chain, acc, it = _chain(tmp_path / "chain.h5")
    ref_chain, ref_acc, _ = _chain(reference / "chain.h5")
    assert it == 60
    np.testing.assert_array_equal(chain, ref_chain)  # bit-identical to the uninterrupted run
    np.testing.assert_array_equal(acc, ref_acc)


def test_restart_keeps_the_old_chain_as_a_backup(sim: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(_fit_args(sim, tmp_path, nsteps=20)) == 0
    old = (tmp_path / "chain.h5").read_bytes()
    assert cli.main(_fit_args(sim, tmp_path, "--restart", nsteps=30)) == 0
    assert "starting afresh" in capsys.readouterr().err
    assert (tmp_path / "chain.h5.bak").read_bytes() == old
    assert _chain(tmp_path / "chain.h5")[2] == 30


def test_a_chain_written_by_plain_emcee_is_refused(sim: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    be = emcee.backends.HDFBackend(str(tmp_path / "chain.h5"))
    sampler = emcee.EnsembleSampler(8, 2, lambda x: -0.5 * float(x @ x), backend=be)
    sampler.run_mcmc(np.random.default_rng(0).normal(size=(8, 2)), 5, progress=False)
    before = (tmp_path / "chain.h5").read_bytes()
    assert cli.main(_fit_args(sim, tmp_path)) == 2
    err = capsys.readouterr().err
    assert ("without bayesmap's configuration" in err and "--restart" in err
            and "Traceback" not in err)
    assert (tmp_path / "chain.h5").read_bytes() == before  # nothing overwritten


def test_a_file_that_is_not_hdf5_is_refused(sim: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "chain.h5").write_text("my notes")
    assert cli.main(_fit_args(sim, tmp_path)) == 2
    assert "not an emcee HDF5 file" in capsys.readouterr().err
    assert (tmp_path / "chain.h5").read_text() == "my notes"


@pytest.mark.parametrize(("option", "field"), [
    (["--prior", "kappa=uniform:0,8"], "parameters.priors.kappa.lo: stored -1.0; this run 0.0"),
    (["--fixed", "gamma=free"], "parameters.free"),
    (["--seed", "4"], "seed: stored 3; this run 4"),
    (["--t0", "0.5"], "model.t0: stored 0.0; this run 0.5"),
])
def test_a_mismatched_configuration_names_the_field(sim: Path, tmp_path: Path, option: list[str],
                                                    field: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(_fit_args(sim, tmp_path, nsteps=10)) == 0
    capsys.readouterr()
    assert cli.main(_fit_args(sim, tmp_path, *option)) == 2
    err = capsys.readouterr().err
    assert field in err, err
    stored = json.loads(h5py.File(tmp_path / "chain.h5", "r")["mcmc"].attrs["bayesmap_config"])
    assert stored["seed"] == 3  # stored as JSON, compared key by key


# ------------------------------------------------------------------ kills
_KILLER = textwrap.dedent("""
    import os, signal, sys
    import h5py
    from bayesmap import cli
    kill_at = int(sys.argv[1])
    original = h5py.AttributeManager.__setitem__
    def setitem(self, name, value):
        # die just before the write that commits step kill_at: every other write of the step is done
        if name == "iteration" and int(value) == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return original(self, name, value)
    h5py.AttributeManager.__setitem__ = setitem
    sys.exit(cli.main(sys.argv[2:]))
""")


@pytest.mark.parametrize("kill_at", [1, 2, 37])
def test_counters_stay_consistent_after_a_kill_between_writes(sim: Path, reference: Path,
                                                              tmp_path: Path, kill_at: int) -> None:
    """SIGKILL after a step's data but before its counter; resuming must not count the step
    twice."""
    proc = subprocess.run([sys.executable, "-c", _KILLER, str(kill_at), *_fit_args(sim, tmp_path)],
                          check=False, env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert sampling.RunBackend(str(tmp_path / "chain.h5"), read_only=True).iteration == kill_at - 1
    assert cli.main(_fit_args(sim, tmp_path)) == 0
    chain, acc, it = _chain(tmp_path / "chain.h5")
    ref_chain, ref_acc, _ = _chain(reference / "chain.h5")
    np.testing.assert_array_equal(chain, ref_chain)
    np.testing.assert_array_equal(acc, ref_acc)
    np.testing.assert_array_equal(_posterior_acceptance(tmp_path), _posterior_acceptance(reference))
    assert np.all(acc <= it)


@pytest.mark.slow
def test_real_kills_at_random_moments_lose_nothing(sim: Path, tmp_path: Path) -> None:
    """SIGKILL a running fit at several random moments, resume each time: same result as no kill."""
    rng = np.random.default_rng(0)
    nsteps = 3000
    ref = tmp_path / "ref"
    assert cli.main(_fit_args(sim, ref, nsteps=nsteps)) == 0
    out = tmp_path / "killed"
    args = _fit_args(sim, out, nsteps=nsteps)
    done = []
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, "-m", "bayesmap", *args], env=ENV,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(float(rng.uniform(3.0, 7.0)))
        assert proc.poll() is None, (
            "the fit ended before it was killed: the test would prove nothing")
        proc.kill()
        proc.wait()
        done.append(int(sampling.RunBackend(str(out / "chain.h5"), read_only=True).iteration))
    # progress was kept across kills, and at least one kill landed mid-chain (a late one may hit
    # the report)
    assert done == sorted(done) and 0 < done[0] < nsteps, done
    assert cli.main(args) == 0
    chain, acc, _ = _chain(out / "chain.h5")
    ref_chain, ref_acc, _ = _chain(ref / "chain.h5")
    np.testing.assert_array_equal(chain, ref_chain)
    np.testing.assert_array_equal(acc, ref_acc)


# ------------------------------------------------------------------ Ctrl-C
def _one_line(err: str) -> None:
    """The interrupt is one line; besides it only bayesmap's own notes and tqdm's bar, and no
    traceback."""
    # not tqdm's progress bar
    lines = [ln for ln in err.splitlines() if ln.strip() and "it/s]" not in ln]
    assert "Traceback" not in err and all(ln.startswith("bayesmap: ") for ln in lines), err
    assert len([ln for ln in lines if "interrupted" in ln]) == 1, err


def test_ctrl_c_while_sampling_prints_one_line_and_keeps_the_old_files(
        sim: Path, reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("posterior.nc", "report.html", "chain.h5"):
        (tmp_path / name).write_bytes((reference / name).read_bytes())
    before = {n: (tmp_path / n).read_bytes() for n in ("posterior.nc", "report.html")}

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "sample", interrupted)
    capsys.readouterr()
    assert cli.main(_fit_args(sim, tmp_path, nsteps=80)) == 130
    _one_line(capsys.readouterr().err)
    assert {n: (tmp_path / n).read_bytes() for n in before} == before


def test_ctrl_c_while_writing_the_report_keeps_the_old_files(
        sim: Path, reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("posterior.nc", "report.html", "chain.h5", "corner.png"):
        (tmp_path / name).write_bytes((reference / name).read_bytes())
    before = {n: (tmp_path / n).read_bytes() for n in ("posterior.nc", "report.html", "corner.png")}

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(bm.output.report, "plot_corner", interrupted)
    assert cli.main(_fit_args(sim, tmp_path, nsteps=70)) == 130
    _one_line(capsys.readouterr().err)
    assert {n: (tmp_path / n).read_bytes() for n in before} == before
    assert not list(tmp_path.glob(".*part"))  # no temporary file left behind


#: ``python -m bayesmap`` with SIGINT unblocked and handled, as from a shell.  A blocked SIGINT
#: or SIG_IGN survives exec, and an earlier test in the same pytest-xdist worker (a dask
#: cluster, a process pool) can leave either behind: the run then never sees the Ctrl-C (two
#: CI runs timed out so).
_INTERRUPTIBLE = ("import runpy, signal; "
                  "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
                  "signal.signal(signal.SIGINT, signal.default_int_handler); "
                  "runpy.run_module('bayesmap', run_name='__main__', alter_sys=True)")


def test_ctrl_c_in_a_real_process(sim: Path, tmp_path: Path) -> None:
    """SIGINT to a running `bayesmap fit`: exit 130, one line on stderr, the chain resumable."""
    args = _fit_args(sim, tmp_path, nsteps=100000)
    proc = subprocess.Popen([sys.executable, "-c", _INTERRUPTIBLE, *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chain = tmp_path / "chain.h5"
    deadline = time.monotonic() + 120
    # the file is not opened while the run writes it: a reader's HDF5 lock can stall the
    # writer (a CI run under load timed out after the SIGINT); its size says it has steps
    while time.monotonic() < deadline and not (chain.exists() and chain.stat().st_size > 20_000):
        time.sleep(0.5)
    time.sleep(2.0)  # some hundred steps more
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Exception" not in err
    assert len([ln for ln in err.splitlines() if "interrupted" in ln]) == 1
    assert sampling.RunBackend(str(chain), read_only=True).iteration > 5


# ------------------------------------------------------------------ walkers
def _model(sim: Path) -> bm.SurfaceModel:
    return bm.SurfaceModel(L, photometry=bm.read_photometry(sim / "photometry.csv"))


def test_nwalkers_is_checked_against_the_moves(sim: Path) -> None:
    model = _model(sim)
    one_free = {"beta": 0.9, "lam": 100.0}  # only kappa is sampled
    with pytest.raises(ValueError, match=r"nwalkers >= 4 for 1 free parameter.*DEMove"):
        bm.sample(model, nwalkers=3, nsteps=5, fixed=one_free, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        # the minimum works
        res = bm.sample(model, nwalkers=4, nsteps=5, fixed=one_free, progress=False)
        assert res.chain.shape == (5, 4, 1)
        stretch = emcee.moves.StretchMove()
        assert sampling.min_walkers(stretch, 1) == 2
        res = bm.sample(model, nwalkers=2, nsteps=5, fixed=one_free, moves=stretch, progress=False)
        assert res.chain.shape == (5, 2, 1)


# ------------------------------------------------------------------ posterior and complex input
def test_posterior_never_returns_nan_silently(sim: Path) -> None:
    model = _model(sim)
    with pytest.raises(ValueError, match="overflowed"):
        model.posterior(0.5, 1e-320, 1.0, 3.0)  # prior variances of 1e320: inf in float64
    post = model.posterior(0.5, 1e-3, 1.0, 3.0)
    assert np.all(np.isfinite(post.mean)) and np.all(np.isfinite(post.cov))


def test_complex_parameters_are_refused_not_truncated(sim: Path) -> None:
    model = _model(sim)
    with pytest.raises(ValueError, match="expected real beta"):
        model.log_evidence(0.5 + 0.1j, 10.0, 1.0, 3.0)
    with pytest.raises(ValueError, match="expected real kappa"):
        model.log_evidence(0.5, 10.0, 1.0, np.array([3.0 + 0j]))


def test_a_reader_holding_the_chain_file_does_not_break_the_writer(tmp_path: Path) -> None:
    """HDF5 locks an open file: a user reading chain.h5 mid-step must delay the fit, not kill it."""
    path = tmp_path / "chain.h5"
    be = sampling.RunBackend(str(path))
    be.reset(4, 2)
    code = (f"import h5py, time; f = h5py.File({str(path)!r}, 'r'); "
            "print('open', flush=True); time.sleep(1.0)")
    reader = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert reader.stdout is not None and reader.stdout.readline().strip() == "open"
    start = time.monotonic()
    be.write_config({"seed": 1})  # opens for writing while the reader holds the file
    assert time.monotonic() - start > 0.2 and be.read_config() == {"seed": 1}
    reader.wait(timeout=30)
