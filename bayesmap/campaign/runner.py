r"""Campaigns: many independent fits on Dask (or a process pool), resumable, failures recorded.

::

    from bayesmap.campaign.runner import run_campaign
    from bayesmap.campaign.task import sbc_tasks

    if __name__ == "__main__":  # in a script: dask and process workers re-import it
        run_campaign(sbc_tasks(200, 6, "joint"), "sbc-joint", n_workers=2, seed=1)

**Layout of a campaign folder.**

* ``campaign.json`` — the seed and every task's spec, in order (written once; a rerun
  must pass the same seed and the same tasks, or be refused with what differs).
* ``tasks/<id>/posterior.nc`` — the run file (:mod:`bayesmap.inference.results`, atomic) and
  ``tasks/<id>/record.json`` — status, error, timing, summary (:mod:`bayesmap.campaign.task`).
* ``campaign.csv`` — one row per task (:data:`TABLE_FIELDS`, then per parameter its
  median, 5% and 95% quantiles, τ, ESS, posterior contraction, and for simulations the truth
  and rank, after the prior-dominated parameters and each channel's χ²/dof; then per
  marginalised nuisance, e.g. Gaia's offsets, parallax and proper motion, its posterior mean,
  sd, 5% and 95% quantiles).  It is
  rebuilt from the records and replaced atomically every few seconds while the campaign
  runs and at its end; the records are the truth (``campaign status`` reads them).

**Engine.**  Dask distributed runs the tasks: by default a
``Client(LocalCluster(n_workers, threads_per_worker=1))`` if dask is installed
(``pip install bayesmap[dask]``), or ``executor="tcp://host:8786"`` for an existing
scheduler (its workers must see ``out_dir``: a shared file system).  Without dask, or
with ``executor="process"``, a :class:`concurrent.futures.ProcessPoolExecutor` runs the
same task function; any ``concurrent.futures.Executor`` (or a dask ``Client``) may be
passed.  Both go through :func:`concurrent.futures.as_completed`.

**Resuming.**  A task whose record says ``done`` is skipped (if its record and run file
load: a truncated, empty or garbage ``posterior.nc`` or ``record.json`` makes it pending
again, see :func:`read_records`); a ``failed`` one is retried
only with ``retry_failed=True`` — except one that failed while the campaign was being
interrupted (Ctrl-C tears its worker down under it): that record is dropped, so it runs
again.  Each task writes its own files before the campaign hears of it, so a campaign
killed at any moment (even SIGKILL) loses only the tasks that were running.  Seeds:
:func:`bayesmap.campaign.task.task_seed`, so results do not depend on the number of workers.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import importlib.util
import io
import json
import os
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bayesmap.campaign.task import (
    RECORD_FILE,
    Task,
    execute,
    load_record,
    read_record,
    write_json,
)
from bayesmap.util.files import atomic_write
from bayesmap.util.types import PathLike

__all__ = [
    "CAMPAIGN_FILE",
    "TABLE_FIELDS",
    "TABLE_FILE",
    "CampaignResult",
    "campaign_status",
    "load_campaign",
    "read_records",
    "run_campaign",
    "unloadable_note",
    "write_table",
]

CAMPAIGN_FILE = "campaign.json"
TABLE_FILE = "campaign.csv"
TABLE_FIELDS = ("id", "index", "status", "error", "seed", "wall_s", "nwalkers", "nsteps", "burn",
                "acceptance", "short_chain")
_STAT_FIELDS = ("median", "q5", "q95", "tau", "ess", "contraction")
#: per marginalised nuisance (Gaia's ra_offset, dec_offset, parallax, pmra, pmdec)
_NUISANCE_FIELDS = ("mean", "sd", "q5", "q95")


@dataclass(frozen=True)
class CampaignResult:
    """What :func:`run_campaign` did: counts, the table's path and the wall time."""

    out_dir: Path
    n_tasks: int
    done: int
    failed: int
    skipped: int
    ran: int
    seconds: float
    #: tasks run again because their output did not load (:func:`read_records`)
    rerun_unloadable: int = 0

    @property
    def table(self) -> Path:
        return self.out_dir / TABLE_FILE


# ------------------------------------------------------------------------------ the folder
def _campaign_spec(tasks: Sequence[Task], seed: int, kind: str,
                   meta: Mapping[str, Any] | None) -> dict[str, Any]:
    return {"format": "bayesmap-campaign", "version": 1, "kind": kind, "seed": int(seed),
            "meta": dict(meta or {}), "tasks": [t.to_dict() for t in tasks]}


def load_campaign(out_dir: PathLike) -> dict[str, Any]:
    """The ``campaign.json`` of a campaign folder; ``ValueError`` naming the folder if there is
    none."""
    p = Path(out_dir) / CAMPAIGN_FILE
    try:
        with open(p, encoding="utf-8") as fh:
            spec = json.load(fh)
    except FileNotFoundError:
        raise ValueError(f"{out_dir}: expected a campaign folder holding {CAMPAIGN_FILE}; "
                         "there is none") from None
    except ValueError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(spec, dict) or spec.get("format") != "bayesmap-campaign":
        raise ValueError(f"{p}: expected a bayesmap campaign file")
    return spec


def _check_same(old: Mapping[str, Any], new: Mapping[str, Any], where: Path) -> None:
    hint = "; use another folder, or the same tasks and seed"
    if old["seed"] != new["seed"]:
        raise ValueError(f"{where}: the campaign there was started with seed {old['seed']}; "
                         f"got {new['seed']}{hint}")
    if old.get("kind") != new.get("kind"):
        raise ValueError(f"{where}: the campaign there is a {old.get('kind')!r} campaign; "
                         f"got {new.get('kind')!r}{hint}")
    ot, nt = old["tasks"], new["tasks"]
    if len(ot) != len(nt):
        raise ValueError(f"{where}: the campaign there has {len(ot)} tasks; got {len(nt)}{hint}")
    for k, (a, b) in enumerate(zip(ot, nt)):
        if a != b:
            keys = sorted(key for key in set(a) | set(b) if a.get(key) != b.get(key))
            raise ValueError(f"{where}: task {k} ({a.get('id')!r}) differs from the stored one "
                             f"in {keys}{hint}")


def read_records(out_dir: PathLike,
                 tasks: Sequence[Mapping[str, Any] | Task]) -> list[dict[str, Any]]:
    """One record per task (a :class:`Task` or its dict), in task order; a task without one is
    ``pending``.

    So is a task whose output does not load (:func:`bayesmap.campaign.task.load_record`: a
    record that does not parse, or a ``done`` one whose ``posterior.nc`` is truncated, empty
    or not HDF5): its record is ``pending`` with ``unloadable`` saying why, and it is run
    again.
    """
    base = Path(out_dir) / "tasks"
    out = []
    for k, t in enumerate(tasks):
        tid = str(t.id if isinstance(t, Task) else t["id"])
        rec, problem = load_record(base / tid)
        if problem is not None:
            out.append({"id": tid, "index": k, "status": "pending", "unloadable": problem,
                        "error": f"output did not load ({problem}): will be rerun"})
        elif rec is None:
            out.append({"id": tid, "index": k, "status": "pending", "error": ""})
        else:
            out.append(rec)
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


#: columns of a gallery task's map checks (:func:`bayesmap.campaign.calibration.map_checks`) in
#: the table
_CHECK_FIELDS = ("mode", "spot_lat_truth", "spot_lat_median", "spot_lat_q5", "spot_lat_q95",
                 "spot_lat_covered", "spot_lon_covered", "pixel_coverage")


def _check_fields(r: Mapping[str, Any]) -> dict[str, Any]:
    c = r.get("checks")
    if not isinstance(c, Mapping):
        return {}
    lat = list(c.get("spot_lat", (None, None, None)))
    return {"mode": r.get("mode"), "spot_lat_truth": dict(r.get("truth", {})).get("spot_lat_deg"),
            "spot_lat_median": lat[0], "spot_lat_q5": lat[1], "spot_lat_q95": lat[2],
            "spot_lat_covered": c.get("spot_lat_covered"),
            "spot_lon_covered": c.get("spot_lon_covered"),
            "pixel_coverage": c.get("pixel_coverage")}


def table_rows(records: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[dict[str, str]]]:
    """(fields, rows) of the campaign table: :data:`TABLE_FIELDS`, then per parameter its
    statistics."""
    params: list[str] = []
    for r in records:
        params.extend(p for p in r.get("free", ()) if p not in params)
    fields = list(TABLE_FIELDS)
    if any("misfit" in r for r in records):
        fields += ["prior_dominated", "chi2_dof"]
    for p in params:
        fields += [f"{p}_{s}" for s in _STAT_FIELDS]
        if any(p in r.get("truth", {}) for r in records):
            fields.append(f"{p}_truth")
        if any(p in r.get("ranks", {}) for r in records):
            fields.append(f"{p}_rank")
    nuisances: list[str] = []
    for r in records:
        nuisances.extend(n for n in dict(r.get("nuisances") or {}) if n not in nuisances)
    for n in nuisances:
        fields += [f"{n}_{s}" for s in _NUISANCE_FIELDS]
    planets: list[str] = []
    for r in records:
        planets.extend(q for q in dict(r.get("planets") or {}) if q not in planets)
    for q in planets:
        fields += [f"{q}_{s}" for s in ("median", "q5", "q95")]
    if any(isinstance(r.get("checks"), Mapping) for r in records):
        fields += list(_CHECK_FIELDS)
    rows = []
    for r in records:
        row = {f: _fmt(r.get(f)) for f in TABLE_FIELDS}
        row["error"] = " ".join(str(r.get("error", "")).split())
        for p, st in dict(r.get("stats", {})).items():
            row.update({f"{p}_{s}": _fmt(st.get(s)) for s in _STAT_FIELDS})
        row.update({f"{p}_truth": _fmt(v) for p, v in dict(r.get("truth", {})).items()
                    if f"{p}_truth" in fields})
        row.update({f"{p}_rank": _fmt(v) for p, v in dict(r.get("ranks", {})).items()})
        for n, st in dict(r.get("nuisances") or {}).items():
            row.update({f"{n}_{s}": _fmt(st.get(s)) for s in _NUISANCE_FIELDS})
        for q, st in dict(r.get("planets") or {}).items():
            row.update({f"{q}_{s}": _fmt(st.get(s)) for s in ("median", "q5", "q95")})
        row.update({f: _fmt(v) for f, v in _check_fields(r).items()})
        if "misfit" in r:
            row.update(_honesty_fields(r))
        rows.append({f: row.get(f, "") for f in fields})
    return fields, rows


def _honesty_fields(r: Mapping[str, Any]) -> dict[str, str]:
    """The parameters the data did not constrain (posterior contraction below
    :data:`~bayesmap.output.diagnostics.CONTRACTION_MIN`) and each channel's χ²/dof."""
    from bayesmap.output.diagnostics import CONTRACTION_MIN

    vague = [p for p, st in dict(r.get("stats", {})).items()
             if not float(st.get("contraction", "nan")) >= CONTRACTION_MIN]
    return {"prior_dominated": " ".join(vague),
            "chi2_dof": " ".join(f"{c} {float(v):.3g}" for c, v in dict(r["misfit"]).items())}


def write_table(out_dir: PathLike, records: Sequence[Mapping[str, Any]]) -> Path:
    """Rewrite ``campaign.csv`` atomically from the records."""
    fields, rows = table_rows(records)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    path = Path(out_dir) / TABLE_FILE
    atomic_write(path, buf.getvalue())
    return path


def campaign_status(out_dir: PathLike) -> dict[str, Any]:
    """Counts by status and the failed tasks' messages, from the records on disk."""
    spec = load_campaign(out_dir)
    recs = read_records(out_dir, spec["tasks"])
    counts = {s: sum(r["status"] == s for r in recs) for s in ("done", "failed", "pending")}
    walls = [float(r["wall_s"]) for r in recs if r["status"] == "done" and "wall_s" in r]
    return {"kind": spec.get("kind"), "seed": spec["seed"], "n_tasks": len(recs), **counts,
            "failures": [(r["id"], r.get("error", "")) for r in recs if r["status"] == "failed"],
            "unloadable": [(r["id"], r["unloadable"]) for r in recs if r.get("unloadable")],
            "mean_wall_s": sum(walls) / len(walls) if walls else None}


def unloadable_note(items: Sequence[tuple[str, str]]) -> str:
    """One line for the tasks whose output did not load, e.g. ``1 task's output did not load
    (posterior.nc: truncated ...): will be rerun``; empty if there are none."""
    if not items:
        return ""
    what = "1 task's output" if len(items) == 1 else f"{len(items)} tasks' output"
    why = items[0][1] if len(items) == 1 else f"e.g. {items[0][0]}: {items[0][1]}"
    return f"{what} did not load ({why}): will be rerun"


# ------------------------------------------------------------------------------ executors
def _exit_with_parent(parent: int, interval: float = 1.0) -> None:
    """Pool-worker initializer: end the worker when the campaign process is gone (killed, even by
    SIGKILL).

    A pool worker otherwise outlives a killed parent, finishes its task and then blocks
    forever on the dead pipe.  The worker's own writes are atomic (:mod:`bayesmap.util.files`), so
    leaving mid-task loses only that task, which the next run redoes.
    """
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="bayesmap-parent-watch", daemon=True).start()


def dask_available() -> bool:
    return importlib.util.find_spec("distributed") is not None


@contextmanager
def _executor(executor: Any, n_workers: int) -> Iterator[cf.Executor]:
    """A concurrent.futures Executor for ``executor`` (see :func:`run_campaign`), shut down after
    use if made here."""
    if isinstance(executor, cf.Executor):
        yield executor
        return
    if executor is not None and hasattr(executor, "get_executor"):  # a dask Client
        yield executor.get_executor(pure=False)
        return
    if executor == "process" or (executor is None and not dask_available()):
        with cf.ProcessPoolExecutor(max_workers=n_workers, initializer=_exit_with_parent,
                                    initargs=(os.getpid(),)) as pool:
            yield pool
        return
    if executor is not None and not isinstance(executor, str):
        raise TypeError("expected executor None, 'dask', 'process', a scheduler address, a dask "
                        f"Client or a concurrent.futures.Executor; got {type(executor).__name__}")
    if not dask_available():
        raise ImportError("expected dask.distributed for executor='dask' or a scheduler address: "
                          "pip install 'bayesmap[dask]' (or use executor='process')")
    import logging

    from distributed import Client, LocalCluster

    if executor in (None, "dask"):
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        with cluster, Client(cluster) as client:
            yield client.get_executor(pure=False)
    else:
        with Client(executor) as client:
            yield client.get_executor(pure=False)


# ------------------------------------------------------------------------------ the campaign
def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="fit", dynamic_ncols=True)


_WINDOW = 1000  # tasks in flight at once: a 10^6-task campaign never holds 10^6 futures
# seconds between rewrites of the table while running (the records are the truth)
_TABLE_EVERY = 5.0


def _drain(ex: cf.Executor, todo: Sequence[int], task_dicts: Sequence[Mapping[str, Any]],
           seed: int, out: Path, records: list[dict[str, Any]], bar: Any, *, window: int,
           collected: set[int]) -> None:
    """Run the tasks ``todo`` with at most ``window`` in flight, updating records, table and
    progress bar.

    ``collected`` gets the index of every task whose outcome reached this process.
    """
    queue = iter(todo)
    inflight: dict[cf.Future[Any], int] = {}
    folder = os.fspath(out.resolve())

    def submit_next() -> None:
        k = next(queue, None)
        if k is not None:
            inflight[ex.submit(execute, task_dicts[k], k, seed, folder)] = k

    for _ in range(window):
        submit_next()
    last_table = time.monotonic()
    failed = sum(r["status"] == "failed" for r in records)
    try:
        while inflight:
            finished, _ = cf.wait(list(inflight), return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                k = inflight.pop(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # noqa: BLE001 - the worker died or could not run the task
                    tid = str(task_dicts[k]["id"])
                    rec = {"id": tid, "index": k, "seed": seed, "status": "failed",
                           "error": f"{type(exc).__name__}: {exc}"}
                    (out / "tasks" / tid).mkdir(parents=True, exist_ok=True)
                    write_json(out / "tasks" / tid / RECORD_FILE, rec)
                failed += int(rec["status"] == "failed") - int(records[k]["status"] == "failed")
                records[k] = rec
                collected.add(k)
                submit_next()
                bar.update(1)
                bar.set_postfix(failed=failed, refresh=False)
            if time.monotonic() - last_table > _TABLE_EVERY:
                write_table(out, records)
                last_table = time.monotonic()
    except BaseException:
        # Ctrl-C: do not start what is queued; what runs finishes or is lost whole
        for fut in inflight:
            fut.cancel()
        raise


def _forget_interrupted(out: Path, task_dicts: Sequence[Mapping[str, Any]],
                        uncollected: Sequence[int]) -> None:
    """After Ctrl-C: a task that ran then but whose outcome never arrived and that recorded a
    failure failed *because* its worker was torn down (a closed connection or file pool, a
    signal), not of itself.  Its record is removed so that the next run does it again (it is
    pending)."""
    for k in uncollected:
        path = out / "tasks" / str(task_dicts[k]["id"]) / RECORD_FILE
        rec = read_record(path.parent)
        if rec is not None and rec.get("status") == "failed":
            path.unlink(missing_ok=True)


def run_campaign(tasks: Sequence[Task], out_dir: PathLike, *, executor: Any = None,
                 n_workers: int | None = None, seed: int = 0, retry_failed: bool = False,
                 progress: bool = True, kind: str = "fit",
                 meta: Mapping[str, Any] | None = None) -> CampaignResult:
    """Run every task not yet done; write each run file, record and the campaign table.

    Parameters
    ----------
    tasks : sequence of Task
        Ids must be unique; their order fixes their seeds.
    out_dir : path
        The campaign folder (created; a rerun continues it).
    executor : None, "dask", "process", str, dask Client or concurrent.futures.Executor
        ``None``: a dask LocalCluster if dask is installed, else a process pool;
        ``"dask"`` / ``"process"``: that one; any other string: a dask scheduler address.
    n_workers : int, optional
        Workers of a cluster or pool made here (default: the CPU count).
    seed : int
        The campaign seed; task k gets ``SeedSequence(seed).spawn(n)[k]``.
    retry_failed : bool
        Run tasks recorded as failed again.
    progress : bool
        A tqdm progress bar.
    kind : str
        ``"fit"``, ``"sbc"`` or ``"gallery"`` (what the report shows); ``meta`` is stored with it.

    Returns
    -------
    CampaignResult
    """
    tasks = list(tasks)
    if not tasks:
        raise ValueError("expected at least one task; got none")
    ids = [t.id for t in tasks]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ValueError(f"expected unique task ids; repeated: {dup[:5]}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"expected a non-negative integer seed; got {seed!r}")
    workers = int(n_workers or os.cpu_count() or 1)
    out = Path(out_dir)
    (out / "tasks").mkdir(parents=True, exist_ok=True)
    spec = _campaign_spec(tasks, seed, kind, meta)
    if (out / CAMPAIGN_FILE).exists():
        _check_same(load_campaign(out), spec, out)
    else:
        write_json(out / CAMPAIGN_FILE, spec)
    records = read_records(out, spec["tasks"])
    unloadable = sum(bool(r.get("unloadable")) for r in records)
    todo = [k for k, r in enumerate(records)
            if r["status"] == "pending" or (retry_failed and r["status"] == "failed")]
    skipped = len(tasks) - len(todo)
    clock = time.perf_counter()
    write_table(out, records)
    if todo:
        collected: set[int] = set()
        try:
            with (_executor(executor, workers) as ex,
                  _progress_bar(len(todo), progress, kind) as bar):
                _drain(ex, todo, spec["tasks"], seed, out, records, bar,
                       window=max(_WINDOW, 4 * workers), collected=collected)
        except BaseException:
            _forget_interrupted(out, spec["tasks"], [k for k in todo if k not in collected])
            raise
    write_table(out, records)
    done = sum(r["status"] == "done" for r in records)
    failed = sum(r["status"] == "failed" for r in records)
    return CampaignResult(out, len(tasks), done, failed, skipped, len(todo),
                          time.perf_counter() - clock, unloadable)
