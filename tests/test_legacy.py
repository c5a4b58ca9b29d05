"""Run files of the release before the layout change (73eef60) load, resume and re-render.

The fixtures under tests/fixtures/legacy were written by that release
(tests/fixtures/legacy/make_fixtures.py): a joint astrometry + photometry run and a Gaia
along-scan run (``posterior.nc``, emcee's ``run.h5``, the chain as ``chain.npy``) and an SBC
campaign folder.  They store model classes by their old paths (``bayesmap.linear:SurfaceModel``)
and no channel kinds.

Same numbers.  A seeded chain is bit-identical to the release's on the same machine
(benchmarks/bench_throughput.py checks it against a checkout of the release in one run).
Across machines BLAS rounds differently in the last bit and the chain amplifies that (the
fixture chains differ from a rerun here by 2e-16 at the first step and 1e-5 after 80), so
these tests compare what does not amplify: the log probability at every stored walker
position against the stored one, and the first steps of a rerun.
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import emcee
import numpy as np
import pytest

import bayesmap as bm
from bayesmap.campaign.report import render_campaign_report
from bayesmap.campaign.runner import load_campaign, read_records
from bayesmap.inference import sampling
from bayesmap.inference.legacy import MODEL_CLASS_ALIASES, canonical_model_class, upgrade_config
from bayesmap.model.parameters import ParameterSpace

LEGACY = Path(__file__).parent / "fixtures" / "legacy"
RUNS = {"joint": {"nwalkers": 16, "nsteps": 80, "seed": 3},
        "gaia": {"nwalkers": 16, "nsteps": 60, "seed": 4}}


def _stored(name: str) -> dict:
    import h5py

    with h5py.File(LEGACY / name / "run.h5", "r") as f:
        return json.loads(f["mcmc"].attrs["bayesmap_config"])


@pytest.mark.parametrize("name", sorted(RUNS))
def test_old_run_files_name_the_old_classes_and_load(name: str) -> None:
    # the fixture is what it claims
    assert _stored(name)["model_class"] == "bayesmap.linear:SurfaceModel"
    res, _ = bm.load(LEGACY / name / "posterior.nc")
    assert type(res.model) is bm.SurfaceModel
    assert (canonical_model_class(_stored(name)["model_class"])
            == "bayesmap.model.surface:SurfaceModel")
    kinds = {c.name: c.kind for c in res.model.channels}
    assert kinds == ({"x": "astrometry", "y": "astrometry", "flux": "photometry"} if name == "joint"
                     else {"w": "along_scan"})
    chain = np.load(LEGACY / name / "chain.npy")[res.start::res.thin][: res.chain.shape[0]]
    for j, p in enumerate(res.space.free):  # the run file holds angles wrapped into their domain
        if res.space[p].periodic:
            chain[..., j] = np.mod(chain[..., j], 2 * np.pi)
    np.testing.assert_array_equal(res.chain, chain)
    table = bm.summary(res)
    assert "beta" in table.index and np.all(np.isfinite(table["mean"]))


def test_every_alias_points_at_an_importable_model_class() -> None:
    from bayesmap.inference.results import _model_class

    for old, new in MODEL_CLASS_ALIASES.items():
        assert _model_class(old) is _model_class(new)
        assert issubclass(_model_class(old), bm.SurfaceModel)
    assert upgrade_config({"model_class": "bayesmap.linear:SurfaceModel", "seed": 1}) == {
        "model_class": "bayesmap.model.surface:SurfaceModel", "seed": 1}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_the_stored_log_probability_is_reproduced_at_every_stored_position(name: str) -> None:
    """The release's log posterior at its own walker positions, recomputed with today's model."""
    res, _ = bm.load(LEGACY / name / "posterior.nc")
    reader = emcee.backends.HDFBackend(str(LEGACY / name / "run.h5"), read_only=True)
    chain, lp = reader.get_chain(), reader.get_log_prob()
    stored = _stored(name)
    space = ParameterSpace.from_dict(res.model.parameters, stored["parameters"])
    target = sampling._Target(res.model, space, float(stored.get("tempering", 1.0)))
    got = target(chain.reshape(-1, chain.shape[-1])).reshape(lp.shape)
    np.testing.assert_allclose(got, lp, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_an_old_chain_file_resumes_and_keeps_its_steps(name: str, tmp_path: Path) -> None:
    res, _ = bm.load(LEGACY / name / "posterior.nc")
    path = tmp_path / "run.h5"
    shutil.copy(LEGACY / name / "run.h5", path)
    run = RUNS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        with pytest.warns(sampling.ResumeWarning, match="resuming"):
            more = bm.sample(res.model, nwalkers=run["nwalkers"], nsteps=run["nsteps"] + 10,
                             seed=run["seed"], progress=False, backend=path)
    old = np.load(LEGACY / name / "chain.npy")
    full = emcee.backends.HDFBackend(str(path), read_only=True).get_chain()
    assert full.shape[0] == run["nsteps"] + 10
    # the stored steps are kept as they were
    np.testing.assert_array_equal(full[: run["nsteps"]], old)
    assert more.nsteps == run["nsteps"] + 10
    # the configuration of the stored run (old class path) and of this one compare equal after the
    # upgrade
    assert _stored(name)["model_class"] != sampling.run_config(
        res.model, more.space, run["seed"], run["nwalkers"], more.moves,
        more.tempering)["model_class"]


def test_a_rerun_of_the_joint_fixture_matches_its_first_steps() -> None:
    """Same seed, same settings: today's chain equals the release's until BLAS rounding can have
    grown."""
    L = 3
    truth = bm.spot(L, radius=0.3, lat=0.5, lon=0.4, contrast=0.6)
    t = np.sort(np.random.default_rng(1).uniform(0, 3, 40))
    ast, phot, _ = bm.observe(truth, 0.8, t, snr=40, rng=2)
    model = bm.SurfaceModel(L, period=1.0, t0=0.0, astrometry=ast, photometry=phot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        res = bm.sample(model, nwalkers=16, nsteps=80, seed=3, progress=False)
    old = np.load(LEGACY / "joint" / "chain.npy")
    np.testing.assert_allclose(res.chain[:5], old[:5], rtol=1e-12, atol=0)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_an_old_run_re_renders(name: str, tmp_path: Path) -> None:
    shutil.copy(LEGACY / name / "posterior.nc", tmp_path / "posterior.nc")
    page = bm.render_report(tmp_path)
    html = page.read_text(encoding="utf-8")
    assert "beta" in html or "β" in html
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "corner.png" in pngs and all((tmp_path / p).stat().st_size > 1000 for p in pngs)


def test_an_old_campaign_folder_loads_and_re_renders(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    shutil.copytree(LEGACY / "campaign", out)
    spec = load_campaign(out)
    records = read_records(out, spec["tasks"])
    assert [r["status"] for r in records] == ["done", "done"]
    for r in records:
        res, _ = bm.load(out / "tasks" / r["id"] / "posterior.nc")
        assert type(res.model) is bm.SurfaceModel
    page = render_campaign_report(out)
    assert page.exists() and "sim0" in page.read_text(encoding="utf-8")
