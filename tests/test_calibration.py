"""Honest uncertainties on real-like stars: the spot position with the map's error,
tempering, galleries."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.campaign.calibration import (
    coverage_table,
    grid_beta_interval,
    map_checks,
    pixel_coverage,
)
from bayesmap.campaign.gallery import gallery_configs, gallery_tasks
from bayesmap.campaign.runner import read_records, run_campaign
from bayesmap.inference import sampling
from bayesmap.sphere.harmonics import lat_lon_grid
from bayesmap.sphere.spots import darkest_point, spot_position
from tests._sim import spot_data


def _fit(L: int = 4, nsteps: int = 300, tempering: float = 1.0, seed: int = 3, **kw):
    _, ast, ph = spot_data(L, 0.6, n=50, seed=seed, snr=40.0, photocentre="linear")
    model = bm.SurfaceModel(L, 1.0, astrometry=ast, photometry=ph)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=16, nsteps=nsteps, seed=seed, progress=False,
                         tempering=tempering, **kw)


# ------------------------------------------------------------------ spot position of a draw
@pytest.mark.parametrize(("lat", "lon", "dlat", "dlon"), [
    (30.0, 40.0, 2.0, 3.0),
    (-50.0, 170.0, -1.5, 4.0),
    (87.0, 10.0, 1.0, 60.0),
])
def test_one_newton_step_finds_the_draws_spot_to_first_order(lat, lon, dlat, dlon) -> None:
    """A draw whose spot sits a few degrees off the mean's is found there (the pole included)."""
    L = 15
    mean = bm.spot(L, 0.2, np.radians(lat), np.radians(lon))
    draw = bm.spot(L, 0.2, np.radians(lat + dlat), np.radians(lon + dlon))
    la, lo = spot_position(mean, draw)
    want_la, want_lo = darkest_point(draw)
    # great-circle distance to the draw's own darkest point: a fraction of the 2-4 degree shift
    n = lambda a, b: np.array([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), np.sin(a)])
    miss = np.degrees(np.arccos(np.clip(n(la[0], lo[0]) @ n(want_la[0], want_lo[0]), -1, 1)))
    shift = np.degrees(np.arccos(np.clip(
        n(*np.radians([lat, lon])) @ n(want_la[0], want_lo[0]), -1, 1)))
    assert shift > 0.9
    assert miss < 0.25 * shift


def test_the_draw_equal_to_its_mean_stays_at_the_mean_spot_refined() -> None:
    """With no conditional error the step only refines the grid's minimum (0.2 deg cells) to the
    centre."""
    mean = bm.spot(10, 0.15, 0.4, -1.0)
    la, lo = spot_position(mean, mean)
    la0, lo0 = darkest_point(mean)
    assert abs(la[0] - 0.4) < 3e-4 and abs(lo[0] + 1.0) < 3e-4
    assert abs(la[0] - la0[0]) < 5e-3 and abs(lo[0] - lo0[0]) < 5e-3


def test_spot_position_refuses_means_and_draws_of_different_shapes() -> None:
    with pytest.raises(ValueError, match="one shape"):
        spot_position(np.zeros((2, 16)), np.zeros((3, 16)))


# ------------------------------------------------------------------ tempering
def test_tempering_widens_the_parameters_posterior_and_is_stored(tmp_path: Path) -> None:
    """T = 4 puts the evidence to the power 1/4: a near-Gaussian β posterior gets about 2x wider."""
    exact, tempered = _fit(tempering=1.0), _fit(tempering=4.0)
    sd1, sd4 = (np.std(r.draws(flat=True)["beta"]) for r in (exact, tempered))
    assert 1.5 < sd4 / sd1 < 2.7
    bm.save(tempered, tmp_path / "posterior.nc")
    back, _ = bm.load(tmp_path / "posterior.nc")
    assert back.tempering == 4.0
    assert grid_beta_interval(back)[2] - grid_beta_interval(back)[1] > 1.5 * (
        np.percentile(exact.draws(flat=True)["beta"], 95)
        - np.percentile(exact.draws(flat=True)["beta"], 5))


@pytest.mark.parametrize("bad", [0.5, 0.0, -1.0, np.nan, np.inf, 1e3])
def test_tempering_outside_one_to_a_hundred_is_refused(bad) -> None:
    _, ast, ph = spot_data(3, 0.6, n=30)
    with pytest.raises(ValueError, match="tempering"):
        bm.sample(bm.SurfaceModel(3, 1.0, astrometry=ast, photometry=ph), nwalkers=8, nsteps=5,
                  progress=False, tempering=bad)


def test_a_chain_file_is_not_resumed_at_another_tempering(tmp_path: Path) -> None:
    _, ast, ph = spot_data(3, 0.6, n=30)
    model = bm.SurfaceModel(3, 1.0, astrometry=ast, photometry=ph)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        bm.sample(model, nwalkers=8, nsteps=10, progress=False, backend=tmp_path / "c.h5",
                  tempering=2.0)
        with pytest.raises(bm.BackendMismatchError, match="tempering"):
            bm.sample(model, nwalkers=8, nsteps=20, progress=False, backend=tmp_path / "c.h5",
                      tempering=3.0)
        # an untempered chain (which stores no T) is compared as T = 1, both ways
        bm.sample(model, nwalkers=8, nsteps=10, progress=False, backend=tmp_path / "u.h5",
                  tempering=1.0)
        with pytest.raises(bm.BackendMismatchError,
                           match="tempering: stored 1.0; this run 2.0"):
            bm.sample(model, nwalkers=8, nsteps=20, progress=False, backend=tmp_path / "u.h5",
                      tempering=2.0)
        with pytest.raises(bm.BackendMismatchError,
                           match="tempering: stored 2.0; this run 1.0"):
            bm.sample(model, nwalkers=8, nsteps=20, progress=False, backend=tmp_path / "c.h5",
                      tempering=1.0)
        with pytest.warns(sampling.ResumeWarning, match="resuming"):
            bm.sample(model, nwalkers=8, nsteps=20, progress=False, backend=tmp_path / "u.h5",
                      tempering=1.0)


# ------------------------------------------------------------------ checks and galleries
def test_pixel_coverage_counts_area_within_z_sigma() -> None:
    lat, lon = lat_lon_grid(30, 60)
    truth = bm.spot(4, 0.3, 0.2, 0.1)
    t = bm.harmonics.basis(4, lat[:, None], lon[None, :]) @ truth
    ones = np.ones_like(t)
    assert pixel_coverage(lat, lon, t, ones, truth) == 1.0
    # 2 sigma off everywhere: outside 1.645
    assert pixel_coverage(lat, lon, t + 2.0, ones, truth) == 0.0
    assert pixel_coverage(lat, lon, t + 2.0, ones, truth, level=0.99) == 1.0  # inside 2.576
    north = np.where(lat[:, None] > 0, t, t + 5.0) * ones
    # area-weighted halves
    assert pixel_coverage(lat, lon, north, ones, truth) == pytest.approx(0.5, abs=1e-12)


def test_gallery_configs_are_reproducible_and_in_their_ranges() -> None:
    a, b = gallery_configs(40, 7), gallery_configs(40, 7)
    assert a == b and a != gallery_configs(40, 8)
    radii = [s["radius"] for c in a for s in c["spots"]]
    assert min(radii) >= 0.05 and max(radii) <= 0.30
    assert all(30.0 <= c["snr"] <= 300.0 and 0.0 <= c["beta"] < np.pi / 2 for c in a)
    # the scored spot comes into view
    assert all(c["spots"][0]["lat_deg"] > np.degrees(c["beta"]) - 90.0 for c in a)
    assert all(c["spots"][1]["radius"] < c["spots"][0]["radius"] for c in a if len(c["spots"]) == 2)
    assert 10 < sum(len(c["spots"]) == 2 for c in a) < 30


def test_a_spots_task_simulates_above_L_and_scores_its_fit(tmp_path: Path) -> None:
    """A gallery campaign end to end: truths above L, records with their checks, the coverage
    table."""
    cfgs = gallery_configs(2, 1)
    tasks = gallery_tasks(cfgs, L=4, L_sim=12, n_epochs=40, modes=("joint", "photometry"),
                          sampler={"nwalkers": 16, "nsteps": 200, "burn": 50})
    assert (tasks[0].simulation["L_sim"] == 12
            and gallery_tasks(cfgs, L=4, band_limited=True)[0].simulation["L_sim"] == 4)
    run_campaign(tasks, tmp_path / "c", executor="process", n_workers=1, seed=2, progress=False,
                 kind="gallery")
    recs = read_records(tmp_path / "c", [t.to_dict() for t in tasks])
    assert [r["status"] for r in recs] == ["done"] * 4, [r.get("error") for r in recs]
    for r in recs:
        c = r["checks"]
        assert r["truth"]["spot_lat_deg"] == pytest.approx(
            cfgs[int(r["id"][1:4])]["spots"][0]["lat_deg"])
        assert 0.0 <= c["pixel_coverage"] <= 1.0 and c["map_std"] > 0
        lo, hi = c["spot_lat"][1], c["spot_lat"][2]
        assert lo <= c["spot_lat"][0] <= hi
        # the draws' spread contains the conditional means' spread (it adds the map's own error)
        assert hi - lo >= 0.5 * (c["spot_lat_centre"][2] - c["spot_lat_centre"][1])
    table = coverage_table(recs)
    assert set(table) == {"joint", "photometry"} and table["joint"]["n"] == 2
    truth = json.loads(
        (tmp_path / "c" / "tasks" / tasks[0].id / "record.json").read_text())["truth"]
    assert "coeffs" not in truth


def test_map_checks_and_the_spot_draws_use_the_maps_conditional_error() -> None:
    res = _fit(L=5, nsteps=200)
    truth = {"coeffs": bm.spot(5, 0.25, 0.6, 0.4).tolist(), "spot_lat_deg": np.degrees(0.6),
             "spot_lon_deg": np.degrees(0.4)}
    c = map_checks(res, truth, n_samples=60)
    mp = bm.map_posterior(res, n_samples=60, seed=0)
    assert np.std(mp.spot_lat) > np.std(mp.centre_lat)  # the conditional error adds spread
    assert set(c) >= {"spot_lat", "spot_lat_centre", "pixel_coverage", "pixel_coverage_visible",
                      "map_abs_error"}


def test_the_grid_posterior_agrees_with_emcee() -> None:
    res = _fit(L=4, nsteps=600)
    med, lo, hi = grid_beta_interval(res)
    b = res.draws(flat=True)["beta"]
    assert abs(med - np.median(b)) < 0.25 * (hi - lo)
    assert abs((hi - lo) - (np.percentile(b, 95) - np.percentile(b, 5))) < 0.3 * (hi - lo)


# ------------------------------------------------------------------ the regression guard
GUARD_STARS = 16
GUARD_SEED = 5  # neither the pilot gallery (11) that chose T nor the README's (2027)


def _guard(tmp_path: Path, name: str, sampler: dict) -> dict:
    tasks = gallery_tasks(gallery_configs(GUARD_STARS, GUARD_SEED), L=10, L_sim=30,
                          sampler={"nwalkers": 32, "nsteps": 800, "burn": 200, **sampler},
                          prefix=f"{name}-")
    run_campaign(tasks, tmp_path / name, executor="process", n_workers=2, seed=GUARD_SEED,
                 progress=False, kind="gallery")
    recs = read_records(tmp_path / name, [t.to_dict() for t in tasks])
    assert all(r["status"] == "done" for r in recs), [r.get("error") for r in recs]
    return coverage_table(recs)["joint"]


@pytest.mark.slow
def test_beta_intervals_cover_real_like_spots_at_the_defaults(tmp_path: Path) -> None:
    """16 spotted stars (not band-limited, SNR 30-300, radii 5-30%), joint data, the defaults:
    β coverage >= 0.8.

    The same gallery at the former defaults (κ ~ U(1, 8), no tempering) covers far less, so
    the guard can fail.
    """
    now = _guard(tmp_path, "defaults", {})
    assert now["beta_coverage"] >= 0.8, now
    assert now["spot_lat_covered"] >= 0.75, now
    before = _guard(tmp_path, "before", {
        "tempering": 1.0,
        "priors": {"kappa": {"kind": "uniform", "lo": 1.0, "hi": 8.0}},
    })
    assert before["beta_coverage"] < now["beta_coverage"] - 0.15, (before, now)


# ------------------------------------------------------------------ found by the user trial
def test_pool_workers_end_when_the_campaign_process_is_killed(tmp_path: Path) -> None:
    """A SIGKILLed campaign must not leave its process-pool workers running (they did, blocked on
    the pipe)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    code = ("import concurrent.futures as cf, os, sys, time\n"
            "from bayesmap.campaign.runner import _exit_with_parent\n"
            "pool = cf.ProcessPoolExecutor(1, initializer=_exit_with_parent, "
            "initargs=(os.getpid(), 0.1))\n"
            "print(pool.submit(os.getpid).result(), flush=True)\n"
            "pool.submit(time.sleep, 60)\n"
            "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    worker = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    for _ in range(100):
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    pytest.fail("the pool worker outlived its killed parent")


@pytest.mark.parametrize(("call", "match"), [
    (lambda: gallery_configs(0, 1), "n \\(stars\\) as an integer >= 1"),
    (lambda: gallery_configs(3, 1, snr=(0.0, 10.0)), "snr range"),
    (lambda: gallery_configs(3, 1, radius=(0.3, 0.1)), "radius range"),
    (lambda: gallery_tasks(gallery_configs(1, 1), modes=("joint", "x")), "distinct data modes"),
    (lambda: gallery_tasks(gallery_configs(1, 1), L=10, L_sim=5), "L_sim >= L"),
    (lambda: gallery_tasks([{"snr": 3.0}]), "missing \\['beta', 'spots'\\]"),
    (lambda: pixel_coverage(*lat_lon_grid(4, 8), np.zeros((4, 8)), np.ones(3), np.zeros(4)),
     "shape"),
    (lambda: pixel_coverage(*lat_lon_grid(4, 8), np.zeros((4, 8)), np.ones((4, 8)), np.zeros(4),
                            level=90),
     "fraction in \\(0, 1\\)"),
    (lambda: coverage_table(["a"]), "campaign records"),
])
def test_calibration_inputs_are_checked(call, match) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_map_checks_takes_a_truth_at_another_degree_and_names_missing_keys() -> None:
    res = _fit(L=4, nsteps=100)
    high = bm.spot(6, 0.25, 0.6, 0.4)  # bayesmap simulate's truth.json is at the simulation's L
    c = map_checks(res, {"coeffs": high.tolist(), "spot_lat_deg": 34.4, "spot_lon_deg": 22.9},
                   n_samples=20)
    assert 0.0 <= c["pixel_coverage"] <= 1.0
    with pytest.raises(ValueError, match="missing \\['coeffs'"):
        map_checks(res, {"spot_lat_deg": 1.0, "spot_lon_deg": 2.0})
    with pytest.raises(ValueError, match="fraction"):
        bm.map_posterior(res, n_samples=20).interval(90)
