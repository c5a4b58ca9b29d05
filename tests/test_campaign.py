"""Campaigns: seeds independent of the worker count, both executors, failures recorded, SIGKILL
and resume."""

from __future__ import annotations

import csv
import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.campaign.runner import campaign_status, run_campaign
from bayesmap.campaign.sbc import fixed_sigma, uniformity
from bayesmap.campaign.task import Task, sbc_tasks, task_seed
from bayesmap.cli.commands import main
from bayesmap.data.files import write_astrometry, write_photometry

TINY = {"nwalkers": 8, "nsteps": 150, "burn": 50}
#: a whole run file (committed fixture)
LEGACY_RUN = (Path(__file__).parent / "fixtures" / "legacy" / "campaign" / "tasks" / "sim0"
              / "posterior.nc")
VOLATILE = {"wall_s"}  # timing differs between runs; everything else must not


def _tiny_sbc(n: int, mode: str = "joint") -> list[Task]:
    return sbc_tasks(n, 2, mode, n_epochs=25, sampler=TINY, rank_draws=9)


def _table(path: Path) -> list[dict[str, str]]:
    with open(path / "campaign.csv", encoding="utf-8") as fh:
        return [{k: v for k, v in row.items() if k not in VOLATILE} for row in csv.DictReader(fh)]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_task_seed_is_the_spawned_child() -> None:
    kids = np.random.SeedSequence(7).spawn(5)
    for k in range(5):
        assert np.array_equal(task_seed(7, k).generate_state(4), kids[k].generate_state(4))
    assert not np.array_equal(task_seed(7, 0).generate_state(4), task_seed(8, 0).generate_state(4))


def test_results_are_identical_at_one_and_two_workers(tmp_path: Path) -> None:
    tasks = _tiny_sbc(3)
    r1 = run_campaign(tasks, tmp_path / "w1", executor="process", n_workers=1, seed=11,
                      progress=False, kind="sbc")
    r2 = run_campaign(tasks, tmp_path / "w2", executor="process", n_workers=2, seed=11,
                      progress=False, kind="sbc")
    assert (r1.done, r2.done, r1.failed) == (3, 3, 0)
    t1, t2 = _table(tmp_path / "w1"), _table(tmp_path / "w2")
    assert t1 == t2
    assert len({row["beta_truth"] for row in t1}) == 3  # each task drew its own truth
    for t in tasks:
        a, _ = bm.load(tmp_path / "w1" / "tasks" / t.id / "posterior.nc")
        b, _ = bm.load(tmp_path / "w2" / "tasks" / t.id / "posterior.nc")
        assert np.array_equal(a.chain, b.chain)
    other = run_campaign(tasks, tmp_path / "s12", executor="process", n_workers=1, seed=12,
                         progress=False, kind="sbc")
    assert other.done == 3 and _table(tmp_path / "s12") != t1


def test_dask_localcluster_gives_the_same_results_as_the_process_pool(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    tasks = _tiny_sbc(2)
    run_campaign(tasks, tmp_path / "p", executor="process", n_workers=1, seed=5, progress=False,
                 kind="sbc")
    r = run_campaign(tasks, tmp_path / "d", executor="dask", n_workers=2, seed=5, progress=False,
                     kind="sbc")
    assert r.done == 2
    assert _table(tmp_path / "d") == _table(tmp_path / "p")


def test_fixed_noise_does_not_depend_on_the_drawn_parameters(tmp_path: Path) -> None:
    tasks = _tiny_sbc(3, "joint")
    run_campaign(tasks, tmp_path, executor="process", n_workers=1, seed=3, progress=False,
                 kind="sbc")
    sig = []
    for t in tasks:
        res, _ = bm.load(tmp_path / "tasks" / t.id / "posterior.nc")
        sig.append(np.concatenate([c.sigma for c in res.model.channels]))
        times = res.model.channels[0].times
    assert all(np.array_equal(s, sig[0]) for s in sig)
    sx, sy, sf = fixed_sigma(2, 25, snr=10.0)
    assert set(np.round(sig[0] / np.repeat([sx, sy, sf], times.size), 12)) == {1.0}


def _star(folder: Path, k: int) -> tuple[Path, Path]:
    rng = np.random.default_rng(k)
    t = np.sort(rng.uniform(0, 3, 25))
    ast, ph, _ = bm.observe(bm.spot(2, 0.3, 0.5, 0.2), 0.6, t, snr=30, rng=rng)
    a, p = folder / f"ast{k}.csv", folder / f"phot{k}.csv"
    write_astrometry(a, ast)
    write_photometry(p, ph)
    return a, p


def _manifest(tmp_path: Path, n: int) -> Path:
    lines = ["id,astrometry,photometry,period,L"]
    for k in range(n):
        a, p = _star(tmp_path, k)
        lines.append(f"star{k},{a.name},{p.name},1.0,2")
    path = tmp_path / "stars.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_a_corrupt_data_file_fails_its_task_only_and_is_retried_on_request(tmp_path: Path,
                                                                           capsys) -> None:
    man = _manifest(tmp_path, 3)
    good = (tmp_path / "phot1.csv").read_text(encoding="utf-8")
    (tmp_path / "phot1.csv").write_text("time,flux,sigma\n0.1,abc,0.01\n", encoding="utf-8")
    out = tmp_path / "camp"
    args = ["campaign", "fit", str(man), "--out", str(out), "--nwalkers", "8", "--nsteps", "120",
            "--executor", "process", "--workers", "2"]
    assert main(args) == 0
    st = campaign_status(out)
    assert (st["done"], st["failed"], st["pending"]) == (2, 1, 0)
    (tid, err), = st["failures"]
    assert tid == "star1" and "phot1.csv" in err and "flux" in err
    rows = {r["id"]: r for r in _table(out)}
    assert rows["star1"]["status"] == "failed" and "phot1.csv" in rows["star1"]["error"]
    assert (rows["star0"]["status"] == "done"
            and float(rows["star0"]["beta_q95"]) > float(rows["star0"]["beta_q5"]))
    done0 = _digest(out / "tasks" / "star0" / "posterior.nc")
    capsys.readouterr()
    assert main(["campaign", "status", str(out)]) == 0
    assert "failed star1" in capsys.readouterr().out
    (tmp_path / "phot1.csv").write_text(good, encoding="utf-8")
    assert main(args) == 0  # without --retry-failed: the failure stands
    assert campaign_status(out)["failed"] == 1
    assert main([*args, "--retry-failed"]) == 0
    assert campaign_status(out)["done"] == 3
    assert _digest(out / "tasks" / "star0" / "posterior.nc") == done0


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "half":
        path.write_bytes(data[:len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "garbage":
        path.write_bytes(np.random.default_rng(0).bytes(len(data)))
    else:  # "metadata": whole length and a valid superblock, the bytes after it overwritten
        path.write_bytes(data[:96] + np.random.default_rng(1).bytes(len(data) // 2)
                         + data[96 + len(data) // 2:])


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # h5netcdf's close
@pytest.mark.parametrize("how", ["half", "empty", "garbage", "metadata"])
def test_check_run_file_finds_a_damaged_posterior_without_loading_it(tmp_path: Path,
                                                                     how: str) -> None:
    from bayesmap.campaign.task import check_run_file

    nc = tmp_path / "posterior.nc"
    nc.write_bytes(LEGACY_RUN.read_bytes())
    assert check_run_file(nc) is None
    _damage(nc, how)
    problem = check_run_file(nc)
    assert problem is not None
    with pytest.raises(Exception):  # noqa: B017 - a damaged file does not load either
        bm.load(nc)
    expect = {"half": "truncated: ", "empty": "empty file (0 bytes)",
              "garbage": "not an HDF5", "metadata": "cannot be opened"}[how]
    assert expect in problem
    if how == "half":
        assert f"{nc.stat().st_size} bytes of the {2 * nc.stat().st_size}" in problem
    assert check_run_file(tmp_path / "none.nc") == "missing"


def test_a_task_whose_output_does_not_load_is_not_done_and_is_rerun(tmp_path: Path,
                                                                    capsys) -> None:
    from bayesmap.campaign.report import render_campaign_report

    tasks = _tiny_sbc(5)
    run_campaign(tasks, tmp_path, executor="process", n_workers=2, seed=2, progress=False,
                 kind="sbc", meta={"mode": "joint", "L": 2})
    before = _table(tmp_path)
    keep = _digest(tmp_path / "tasks" / "sim4" / "posterior.nc")
    task_dir = tmp_path / "tasks"
    _damage(task_dir / "sim0" / "posterior.nc", "half")
    _damage(task_dir / "sim1" / "posterior.nc", "empty")
    _damage(task_dir / "sim2" / "record.json", "half")
    (task_dir / "sim3" / "record.json").write_bytes(b"")
    st = campaign_status(tmp_path)
    assert (st["done"], st["pending"], st["failed"]) == (1, 4, 0)
    why = dict(st["unloadable"])
    assert sorted(why) == ["sim0", "sim1", "sim2", "sim3"]
    assert why["sim0"].startswith("posterior.nc: truncated")
    assert why["sim1"] == "posterior.nc: empty file (0 bytes)"
    assert why["sim2"].startswith("record.json: not valid JSON")
    assert why["sim3"].startswith("record.json: empty file")
    capsys.readouterr()
    assert main(["campaign", "status", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "1 done, 0 failed, 4 pending" in out
    assert "4 tasks' output did not load" in out and "will be rerun" in out
    assert "did not load sim1: posterior.nc: empty file (0 bytes)" in out
    page = render_campaign_report(tmp_path).read_text(encoding="utf-8")
    assert "5 tasks: 1 done, 0 failed, 4 pending" in page
    assert "Tasks whose output did not load" in page
    assert "1 finished simulation: not enough simulations to judge" in page
    assert "output did not load (posterior.nc: truncated" in page  # its row in the table
    res = run_campaign(tasks, tmp_path, executor="process", n_workers=2, seed=2,
                       progress=False, kind="sbc", meta={"mode": "joint", "L": 2})
    assert (res.ran, res.skipped, res.done, res.rerun_unloadable) == (4, 1, 5, 4)
    assert campaign_status(tmp_path)["unloadable"] == []
    assert _table(tmp_path) == before  # the same seeds: the same fits again
    assert _digest(task_dir / "sim4" / "posterior.nc") == keep
    for t in tasks:
        bm.load(task_dir / t.id / "posterior.nc")


@pytest.mark.parametrize("header,row,expect", [
    ("id,astrometry,L", "a,ast0.csv,2", "expected a 'period' column"),
    ("id,astrometry,period,L", "a,ast0.csv,fast,2",
     "column 'period': expected a number; got 'fast'"),
    ("id,astrometry,period,L", "a,nowhere.csv,1,2",
     "column 'astrometry': expected an existing data file"),
    ("id,astrometry,period,L,colour", "a,ast0.csv,1,2,red", "got unknown ['colour']"),
    ("id,period,L", "a,1,2", "expected at least one data column"),
])
def test_bad_manifests_exit_2_naming_what_was_expected(tmp_path: Path, capsys, header: str,
                                                       row: str, expect: str) -> None:
    _star(tmp_path, 0)
    man = tmp_path / "m.csv"
    man.write_text(f"{header}\n{row}\n", encoding="utf-8")
    assert main(["campaign", "fit", str(man), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err


def test_a_fit_failing_under_ctrl_c_is_done_again_but_a_real_failure_is_kept(tmp_path: Path,
                                                                             monkeypatch) -> None:
    """Ctrl-C tears the workers down under their running fits, which then record e.g.
    'ConnectionPool is closed'.  Those records are dropped (the fits are pending again); a
    failure that arrived is kept."""
    import concurrent.futures as cf
    import json

    from bayesmap.campaign import runner as campaign

    tasks = _tiny_sbc(3)

    def interrupted(task_dict, k, seed, folder):
        tid = task_dict["id"]
        rec = {"id": tid, "index": k, "seed": seed, "status": "done" if k == 0 else "failed",
               "error": "" if k == 0 else "ValueError: a bad task"}
        # its worker is torn down by the interrupt: it records a failure, the campaign never hears
        if k == 2:
            time.sleep(0.3)  # tasks 0 and 1 (one thread: already finished) are collected first
            rec["error"] = "RuntimeError: ConnectionPool is closed"
        (Path(folder) / "tasks" / tid).mkdir(parents=True, exist_ok=True)
        if k == 0:  # a done task has its run file (any whole one: it is not read here)
            (Path(folder) / "tasks" / tid / "posterior.nc").write_bytes(LEGACY_RUN.read_bytes())
        (Path(folder) / "tasks" / tid / "record.json").write_text(json.dumps(rec))
        if k == 2:
            raise KeyboardInterrupt
        return rec

    monkeypatch.setattr(campaign, "execute", interrupted)
    with cf.ThreadPoolExecutor(max_workers=1) as pool, pytest.raises(KeyboardInterrupt):
        run_campaign(tasks, tmp_path, executor=pool, seed=1, progress=False, kind="sbc")
    status = {r["id"]: r["status"] for r in campaign.read_records(tmp_path, tasks)}
    assert list(status.values()) == ["done", "failed", "pending"]  # task 1 failed of itself
    monkeypatch.undo()
    res = run_campaign(tasks, tmp_path, executor="process", n_workers=1, seed=1, progress=False,
                       kind="sbc")
    assert (res.ran, res.failed, res.done) == (1, 1, 2)  # task 2 ran; task 1 kept its failure


def test_a_rerun_with_another_seed_or_other_tasks_is_refused(tmp_path: Path) -> None:
    tasks = _tiny_sbc(2)
    run_campaign(tasks, tmp_path, executor="process", n_workers=1, seed=1, progress=False,
                 kind="sbc")
    with pytest.raises(ValueError, match="started with seed 1; got 2"):
        run_campaign(tasks, tmp_path, executor="process", n_workers=1, seed=2, progress=False,
                     kind="sbc")
    with pytest.raises(ValueError, match="has 2 tasks; got 3"):
        run_campaign(_tiny_sbc(3), tmp_path, executor="process", n_workers=1, seed=1,
                     progress=False, kind="sbc")


_KILL_SCRIPT = """
import sys
from bayesmap.campaign.runner import run_campaign
from bayesmap.campaign.task import sbc_tasks
if __name__ == "__main__":
    tasks = sbc_tasks(6, 2, "joint", n_epochs=25,
                      sampler={{"nwalkers": 8, "nsteps": 400, "burn": 100}}, rank_draws=9)
    run_campaign(tasks, sys.argv[1], executor="process", n_workers=1, seed=4, progress=False,
                 kind="sbc")
"""


def test_sigkill_mid_campaign_then_rerun_completes_without_recomputing(tmp_path: Path) -> None:
    out = tmp_path / "camp"
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(_KILL_SCRIPT.format()), encoding="utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, str(script), str(out)], env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    done: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        done = [p for p in (out / "tasks").glob("*/record.json")
                if '"done"' in p.read_text(encoding="utf-8")]
        if len(done) >= 2:
            break
        time.sleep(0.1)
    assert proc.poll() is None, (
        f"the campaign ended before it could be killed: {proc.stderr.read()!r}")
    assert len(done) >= 2
    os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its pool worker, mid-task
    proc.wait(timeout=30)
    finished = {p.parent.name: (_digest(p.parent / "posterior.nc"),
                                (p.parent / "posterior.nc").stat().st_mtime_ns)
                for p in (out / "tasks").glob("*/record.json")
                if '"done"' in p.read_text(encoding="utf-8")}
    assert 2 <= len(finished) < 6
    res = run_campaign(sbc_tasks(6, 2, "joint", n_epochs=25,
                                 sampler={"nwalkers": 8, "nsteps": 400, "burn": 100},
                                 rank_draws=9),
                       out, executor="process", n_workers=1, seed=4, progress=False, kind="sbc")
    assert (res.done, res.failed, res.skipped) == (6, 0, len(finished))
    for tid, (digest, mtime) in finished.items():
        nc = out / "tasks" / tid / "posterior.nc"
        assert (_digest(nc), nc.stat().st_mtime_ns) == (digest, mtime)
    assert not list(out.rglob("*.part"))
    # the killed and resumed campaign equals one run straight through
    run_campaign(sbc_tasks(6, 2, "joint", n_epochs=25,
                           sampler={"nwalkers": 8, "nsteps": 400, "burn": 100},
                           rank_draws=9),
                 tmp_path / "straight", executor="process", n_workers=2, seed=4,
                 progress=False, kind="sbc")
    assert _table(out) == _table(tmp_path / "straight")


def test_uniformity_accepts_uniform_ranks_and_rejects_biased_ones() -> None:
    rng = np.random.default_rng(0)
    ok = uniformity("x", rng.integers(0, 100, 200), 100)
    assert ok.passed and ok.bins == 20 and sum(ok.counts) == 200
    # truth above the posterior
    biased = uniformity("x", np.minimum(rng.integers(0, 100, 200) + 25, 99), 100)
    assert biased.p_value < 1e-6 and not biased.ecdf_inside and biased.max_excursion > 0
    # overdispersed
    narrow = uniformity("x", np.clip(np.round(rng.normal(50, 10, 200)), 0, 99).astype(int), 100)
    assert not narrow.passed


def test_sbc_power_is_what_a_miscalibrated_posterior_shows(monkeypatch) -> None:
    """The figures of sbc_power, checked with the real tests (uniformity) on ranks of truths among
    actual draws of a too-narrow posterior, on other random numbers."""
    import functools

    from bayesmap.campaign import sbc

    monkeypatch.setattr(sbc, "ecdf_band", functools.lru_cache(sbc.ecdf_band))
    n, n_values = 60, 50
    pw = sbc.sbc_power(n, n_values)
    assert pw.bins == 5 and 1.2 < pw.narrow < 2.5 and 0.2 < pw.bias < 1.0
    rng = np.random.default_rng(42)

    def caught(k: float, shift: float = 0.0, reps: int = 150) -> float:
        truth = rng.standard_normal((reps, n, 1))
        draws = shift + rng.standard_normal((reps, n, n_values - 1)) / k
        ranks = np.sum(draws < truth, axis=2)
        return float(np.mean([not sbc.uniformity("x", r, n_values).passed for r in ranks]))

    assert 0.68 < caught(pw.narrow) < 0.92
    assert caught(np.sqrt(pw.narrow)) < 0.6  # half as far (in log k) from calibrated: missed
    assert 0.68 < caught(1.0, pw.bias) < 0.92
    assert caught(1.0) < 0.12  # the false-alarm rate of the two tests together (~5%)
    big = sbc.sbc_power(400, 100)
    assert big.narrow < pw.narrow and big.bias < pw.bias  # more simulations see smaller errors
    assert abs(pw.coverage90 - (2 * float(__import__("scipy").stats.norm.cdf(
        1.6448536 / pw.narrow)) - 1)) < 1e-6


def test_sbc_verdicts_carry_n_and_power_and_refuse_to_judge_few_simulations(tmp_path: Path,
                                                                            capsys) -> None:
    from bayesmap.campaign.sbc import sbc_power, summary_lines, verdict

    rng = np.random.default_rng(0)
    few = uniformity("beta", rng.integers(0, 100, 6), 100)
    assert few.passed  # the tests alone would say calibrated
    text = verdict(few, sbc_power(6, 100))
    assert text.startswith("not enough simulations to judge (N = 6, 2 bins")
    assert "N = 6 simulations, 2 bins: detects (80% power) intervals ≥" in text
    many = uniformity("beta", rng.integers(0, 100, 200), 100)
    text = verdict(many, sbc_power(200, 100))
    assert text.startswith("no miscalibration detected (N = 200 simulations, 20 bins: detects")
    assert "too narrow" in text and "smaller miscalibration can go unseen" in text
    assert summary_lines({"beta": [3]}, 10) == [
        "SBC: 1 finished simulation: not enough simulations to judge (a verdict needs N ≥ 20)"]
    out = tmp_path / "sbc"
    args = ["campaign", "sbc", "--n", "6", "--L", "2", "--n-epochs", "25", "--nwalkers", "8",
            "--nsteps", "150", "--burn", "50", "--rank-draws", "9", "--out", str(out),
            "--executor", "process", "--workers", "2", "--seed", "1"]
    assert main(args) == 0
    said = capsys.readouterr().out
    assert "calibration (rank uniformity):" in said and "calibrated: yes" not in said
    for name in ("beta", "log10_lam", "kappa"):
        assert f"  {name}: not enough simulations to judge (N = 6, 2 bins" in said
    assert main(["campaign", "status", str(out)]) == 0
    assert "beta: not enough simulations to judge (N = 6" in capsys.readouterr().out
    assert main(["campaign", "report", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "not enough simulations to judge" in page and "N = 6 simulations, 2 bins" in page
    assert ">calibrated<" not in page and ">yes</td></tr>" not in page


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["photometry", "astrometry", "joint"])
def test_sbc_ranks_are_uniform_in_each_data_mode(tmp_path: Path, mode: str) -> None:
    tasks = sbc_tasks(60, 3, mode, n_epochs=40,
                      sampler={"nwalkers": 16, "nsteps": 600, "burn": 150}, rank_draws=49)
    res = run_campaign(tasks, tmp_path, n_workers=2, seed=100, progress=False, kind="sbc")
    assert res.done == 60
    rows = _table(tmp_path)
    # nine checks (three parameters in three modes): each band at 1 - 0.05/9 keeps the family's
    # false-alarm rate at 5% (at 95% each, one in three runs would fail on uniform ranks)
    for name in ("beta", "log10_lam", "kappa"):
        u = uniformity(name, [int(r[f"{name}_rank"]) for r in rows], 50, prob=1 - 0.05 / 9)
        assert u.p_value > 0.001 and u.ecdf_inside, (mode, u)


def test_report_shows_the_sbc_tests_and_a_gallery_shows_recovery(tmp_path: Path, capsys) -> None:
    sbc = tmp_path / "sbc"
    run_campaign(_tiny_sbc(4), sbc, executor="process", n_workers=2, seed=9, progress=False,
                 kind="sbc", meta={"mode": "joint", "L": 2})
    assert main(["campaign", "report", str(sbc)]) == 0
    page = (sbc / "report.html").read_text(encoding="utf-8")
    assert "Simulation-based calibration" in page and page.count("data:image/png;base64,") == 1
    assert "χ²" in page and all(f"sim{k}" in page for k in range(4))
    assert (sbc / "sbc_ranks.png").stat().st_size > 10_000
    spec = {"kind": "spot", "mode": "joint", "beta": 0.6, "radius": 0.3, "lat_deg": 30, "snr": 50,
            "n_epochs": 25}
    tasks = [Task(f"g{k}", {"L": 2}, TINY, simulation={**spec, "beta": b})
             for k, b in enumerate((0.3, 0.9))]
    gal = tmp_path / "gallery"
    run_campaign(tasks, gal, executor="process", n_workers=2, seed=1, progress=False,
                 kind="gallery")
    assert main(["campaign", "report", str(gal)]) == 0
    page = (gal / "report.html").read_text(encoding="utf-8")
    assert "Recovery" in page and (gal / "recovery.png").stat().st_size > 10_000
    rows = {r["id"]: r for r in _table(gal)}
    assert [float(rows[f"g{k}"]["beta_truth"]) for k in range(2)] == [0.3, 0.9]
    # a spot has no GMRF truth
    assert "beta_truth" in rows["g0"] and "log10_lam_truth" not in rows["g0"]


def _visible_columns(page: str) -> tuple[int, int]:
    """(columns shown by default, all columns) of a report's campaign table."""
    import re

    head = page[page.index('<table class="campaign">'):]
    head = head[:head.index("</tr>")]
    groups = re.findall(r'<th class="c-(\w+)', head)
    ticked = set(re.findall(r'<input type="checkbox" id="col-(\w+)" checked>', page))
    return sum(g in ticked for g in groups), len(groups)


def test_the_report_table_groups_its_columns_and_shows_gaia_nuisances(tmp_path: Path) -> None:
    from bayesmap.data.files import write_along_scan

    lines = ["id,along_scan,period,L,angular_radius"]
    for k in range(2):
        t, psi, fpar = bm.gaia_scan_law(n_pairs=20, rng=k)
        d = bm.observe_along_scan(bm.spot(2, 0.3, 0.5, 0.2), 0.7, t, psi, sigma=0.02,
                                  angular_radius=0.5, parallax_factor=fpar, period=7.3,
                                  astrometric={"parallax": 2.0, "pmra": -1.0}, rng=k)
        write_along_scan(tmp_path / f"as{k}.csv", d)
        lines.append(f"s{k},as{k}.csv,7.3,2,0.5")
    (tmp_path / "stars.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    out = tmp_path / "gaia"
    assert main(["campaign", "fit", str(tmp_path / "stars.csv"), "--out", str(out), "--nwalkers",
                 "12", "--nsteps", "80", "--executor", "process", "--workers", "2"]) == 0
    rows = _table(out)
    for name in ("ra_offset", "dec_offset", "parallax", "pmra", "pmdec"):
        assert all(r[f"{name}_{s}"] for r in rows for s in ("mean", "sd", "q5", "q95"))
    assert all(abs(float(r["parallax_mean"]) - 2.0) < 0.1 for r in rows)
    assert main(["campaign", "report", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="col-nuis" checked' in page and "Gaia nuisances (Δα*, Δδ, ϖ, μα*, μδ)" in page
    assert "±" in page  # a nuisance's mean ± sd
    assert 'id="col-hyper">' in page and "#col-hyper:not(:checked)~.scroll .c-hyper" in page
    shown, total = _visible_columns(page)
    # every column there, a screenful shown (with prior-dominated and χ²/dof)
    assert total > 45 and shown <= 18, (shown, total)
    # an SBC study: the hyperparameters' truths and ranks are shown too, no nuisances
    sbc = tmp_path / "sbc"
    run_campaign(_tiny_sbc(2), sbc, executor="process", n_workers=2, seed=9, progress=False,
                 kind="sbc", meta={"mode": "joint", "L": 2})
    assert main(["campaign", "report", str(sbc)]) == 0
    page = (sbc / "report.html").read_text(encoding="utf-8")
    assert 'id="col-hyper" checked' in page and "col-nuis" not in page
    shown, total = _visible_columns(page)
    assert total >= 31 and shown <= 20, (shown, total)


def test_task_specs_are_checked() -> None:
    with pytest.raises(ValueError, match="either data files or a simulation spec, not neither"):
        Task("a", {"L": 2})
    with pytest.raises(ValueError, match="usable as a folder name"):
        Task("a/b", {"L": 2}, simulation={"kind": "prior"})
    with pytest.raises(ValueError, match="expected sampler keys among"):
        Task("a", {"L": 2}, {"walkers": 8}, simulation={"kind": "prior"})


def test_without_dask_the_default_is_a_process_pool(tmp_path: Path, monkeypatch) -> None:
    import concurrent.futures as cf

    from bayesmap.campaign import runner as campaign

    made = []

    class Pool(cf.ProcessPoolExecutor):
        def __init__(self, *a, **k):
            made.append(k.get("max_workers"))
            super().__init__(*a, **k)

    monkeypatch.setattr(campaign, "dask_available", lambda: False)
    monkeypatch.setattr(campaign.cf, "ProcessPoolExecutor", Pool)
    res = run_campaign(_tiny_sbc(2), tmp_path, n_workers=2, seed=5, progress=False, kind="sbc")
    assert res.done == 2 and made == [2]
    with pytest.raises(ImportError, match="bayesmap\\[dask\\]"):
        run_campaign(_tiny_sbc(2), tmp_path / "d", executor="dask", seed=5, progress=False,
                     kind="sbc")


def test_cli_sbc_runs_resumes_and_reports(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sbc"
    args = ["campaign", "sbc", "--n", "3", "--L", "2", "--mode", "photometry", "--n-epochs", "25",
            "--nwalkers", "8", "--nsteps", "150", "--burn", "50", "--rank-draws", "9",
            "--out", str(out), "--executor", "process", "--workers", "1", "--seed", "3"]
    assert main(args) == 0
    assert "3 of 3 done, 0 failed (3 run now, 0 skipped)" in capsys.readouterr().out
    assert main(args) == 0
    assert "(0 run now, 3 skipped)" in capsys.readouterr().out
    assert main([*args[:-1], "4"]) == 2  # another seed in the same folder
    assert "started with seed 3; got 4" in capsys.readouterr().err
    assert main(["campaign", "sbc", "--n", "0", "--out", str(out)]) == 2
    assert "expected a positive int; got '0'" in capsys.readouterr().err
    assert main(["campaign", "status", str(tmp_path / "nothing")]) == 2
    assert "expected a campaign folder holding campaign.json" in capsys.readouterr().err


def test_campaign_fit_takes_priors_fixed_values_and_limb_darkening(tmp_path: Path) -> None:
    man = _manifest(tmp_path, 1)
    out = tmp_path / "camp"
    args = ["campaign", "fit", str(man), "--out", str(out), "--nwalkers", "12", "--nsteps", "40",
            "--executor", "process", "--workers", "1", "--prior", "period=normal:1,0.01",
            "--fixed", "kappa=3", "--limb-darkening", "quadratic"]
    assert main(args) == 0
    res, _ = bm.load(out / "tasks" / "star0" / "posterior.nc")
    assert {"period", "u1", "u2"} <= set(res.free) and res.fixed["kappa"] == 3.0
    assert main(["campaign", "fit", str(man), "--out", str(tmp_path / "bad"),
                 "--limb-darkening", "cubic"]) == 2


def test_a_campaign_task_on_real_gaia_data_samples_the_noise_model(tmp_path: Path) -> None:
    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    task = Task("real", {"L": 2, "period": 3.0, "angular_radius": 0.1, "noise_scale": True},
                {**TINY, "nwalkers": 12}, data={"gaia": str(sample)})
    run_campaign([task], tmp_path, executor="process", n_workers=1, seed=3, progress=False)
    res, _ = bm.load(tmp_path / "tasks" / "real" / "posterior.nc")
    assert "noise_scale_along_scan" in res.free
    assert res.model.config()["noise"]["noise_scale"] == ["along_scan"]
    # the table says which parameters the data left at their prior, and the misfit
    (row,) = _table(tmp_path)
    assert "beta" in row["prior_dominated"].split() and "position_angle" in row["prior_dominated"]
    assert row["chi2_dof"].startswith("w ") and 1.6 < float(row["chi2_dof"].split()[1]) < 1.9
    assert float(row["beta_contraction"]) < 0.5 < float(row["noise_scale_along_scan_contraction"])


def test_a_manifest_can_ask_for_the_noise_model(tmp_path: Path) -> None:
    from bayesmap.campaign.manifest import ManifestError, read_manifest

    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    (tmp_path / "stars.csv").write_text(
        "id,gaia,period,L,angular_radius,noise_scale,excess_noise\n"
        f"a,{sample},3.0,2,0.1,true,\n"
        f"b,{sample},3.0,2,0.1,,along_scan\n", encoding="utf-8")
    a, b = read_manifest(tmp_path / "stars.csv")
    assert a.model["noise_scale"] is True and "excess_noise" not in a.model
    assert b.model["excess_noise"] == ["along_scan"] and "noise_scale" not in b.model
    out = tmp_path / "out"
    assert main(["campaign", "fit", str(tmp_path / "stars.csv"), "--out", str(out),
                 "--nwalkers", "12", "--nsteps", "60", "--workers", "1"]) == 0
    res, _ = bm.load(out / "tasks" / "b" / "posterior.nc")
    assert "excess_noise_along_scan" in res.free
    (tmp_path / "bad.csv").write_text(f"id,gaia,period,L,noise_scale\nc,{sample},3.0,2,flux\n",
                                      encoding="utf-8")
    with pytest.raises(ManifestError, match=r"row 1, column 'noise_scale': expected true, false"):
        read_manifest(tmp_path / "bad.csv")


def test_a_manifest_can_fit_planets(tmp_path: Path) -> None:
    from bayesmap.campaign.manifest import ManifestError, read_manifest

    sample = Path(__file__).parent / "data" / "gaiasupdate" / "epoch_astrometry_sample.csv"
    (tmp_path / "stars.csv").write_text(
        f"id,gaia,period,L,angular_radius,planets,stellar_mass,stellar_mass_sd,thiele_innes_sd\n"
        f"a,{sample},3.0,2,0.1,1,0.45,0.03,2\n", encoding="utf-8")
    (task,) = read_manifest(tmp_path / "stars.csv")
    assert task.model["planets"] == 1 and task.model["stellar_mass"] == 0.45
    out = tmp_path / "out"
    assert main(["campaign", "fit", str(tmp_path / "stars.csv"), "--out", str(out),
                 "--nwalkers", "16", "--nsteps", "40", "--workers", "1"]) == 0
    res, _ = bm.load(out / "tasks" / "a" / "posterior.nc")
    assert {"orbital_period", "eccentricity", "mean_anomaly"} <= set(res.free)
    assert res.model.components[0].stellar_mass == (0.45, 0.03)
    assert res.model.components[0].thiele_innes_sd == 2.0
    (row,) = _table(out)
    assert row["orbital_period_median"] and float(row["planet1_mass_mjup_median"]) > 0
    assert row["planet1_a0_mas_q95"]
    assert main(["campaign", "report", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="col-planets" checked' in page and 'class="c-planets' in page
    assert "mass_mjup (1)" in page
    (tmp_path / "bad.csv").write_text(f"gaia,period,L,planets,stellar_mass\n{sample},3.0,2,1,-1\n",
                                      encoding="utf-8")
    with pytest.raises(ManifestError, match=r"row 1, column 'stellar_mass': expected a positive"):
        read_manifest(tmp_path / "bad.csv")
