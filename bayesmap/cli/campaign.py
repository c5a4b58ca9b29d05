"""``bayesmap campaign ...``: many fits on Dask or a process pool.

Wired into :mod:`bayesmap.cli.commands`.

::

    bayesmap campaign fit MANIFEST --out DIR [--L 10] [--nwalkers 32] [--nsteps 2000] [--burn N]
                          [--seed 0] [--workers N] [--executor dask|process|ADDRESS]
                          [--retry-failed]
    bayesmap campaign sbc --out DIR [--n 200] [--L 6] [--mode joint|photometry|astrometry]
                          [--n-epochs 60] [--snr 10] [--nwalkers 32] [--nsteps 1200] [--burn 300]
                          [--rank-draws 99] [--seed 0] [--workers N] [--executor ...]
                          [--retry-failed]
    bayesmap campaign status DIR
    bayesmap campaign report DIR

Rerunning ``fit`` or ``sbc`` with the same folder and options continues the campaign:
finished tasks are skipped, failed ones retried with ``--retry-failed``.  The manifest
format is in :mod:`bayesmap.campaign.manifest`; bad input exits with status 2 and one line.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from typing import Any

from bayesmap.campaign.manifest import read_manifest
from bayesmap.campaign.runner import (
    CampaignResult,
    campaign_status,
    run_campaign,
    unloadable_note,
)
from bayesmap.campaign.task import MODES, SBC_SAMPLER, sbc_tasks
from bayesmap.cli.options import fixed_option, law_option, prior_option

__all__ = ["add_parser", "run"]


def _positive(kind: type) -> Any:
    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a positive {kind.__name__}; got {text!r}"
            ) from None
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}; got {text!r}")
        return v

    return parse


def _nonneg(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {text!r}")
    return v


def _engine_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="campaign folder (a rerun continues it)")
    p.add_argument("--seed", type=_nonneg, default=0, help="campaign seed (default 0)")
    p.add_argument("--workers", type=_positive(int), default=None,
                   help="worker processes (default: CPU count)")
    p.add_argument("--executor", default=None, metavar="dask|process|ADDRESS",
                   help="dask (LocalCluster, the default when dask is installed), process "
                   "(a process pool) or a dask scheduler address such as tcp://host:8786")
    p.add_argument("--retry-failed", action="store_true", help="run tasks recorded as failed again")


def add_parser(sub: Any) -> None:
    """Add ``campaign`` and its subcommands to the ``bayesmap`` parser's subparsers."""
    c = sub.add_parser("campaign",
                       help="many fits on Dask: fit a manifest, calibrate (SBC), status, report")
    cs = c.add_subparsers(dest="campaign_command", required=True, metavar="SUBCOMMAND")
    f = cs.add_parser("fit",
                      help="fit every star of a manifest (CSV/ECSV: data paths, period, ...)")
    f.add_argument("manifest",
                   help="CSV or ECSV, one row per star (see bayesmap.campaign.manifest)")
    f.add_argument("--L", type=_nonneg, default=None,
                   help="degree for rows without an L column value")
    f.add_argument("--nwalkers", type=_positive(int), default=32, help="emcee walkers (default 32)")
    f.add_argument("--nsteps", type=_positive(int), default=2000,
                   help="steps per walker (default 2000)")
    f.add_argument("--burn", type=_nonneg, default=None, help="burn-in steps (default nsteps/4)")
    f.add_argument("--fixed", type=fixed_option, action="append", default=[], metavar="NAME=VALUE",
                   help="fix a parameter for every star (repeatable), as in bayesmap fit")
    f.add_argument("--prior", type=prior_option, action="append", default=[],
                   metavar="NAME=KIND:A,B",
                   help="prior of a parameter for every star (repeatable), as in bayesmap fit")
    f.add_argument("--limb-darkening", type=law_option, default=None, metavar="LAW",
                   help="limb darkening of every star: linear, quadratic (sampled) "
                   "or U1[,U2] (fixed)")
    _engine_options(f)
    s = cs.add_parser("sbc",
                      help="simulation-based calibration: prior draws, simulated data, fits, ranks")
    s.add_argument("--n", type=_positive(int), default=200, help="simulations (default 200)")
    s.add_argument("--L", type=_nonneg, default=6, help="degree (default 6)")
    s.add_argument("--mode", choices=MODES, default="joint",
                   help="data simulated and fitted (default joint)")
    s.add_argument("--n-epochs", type=_positive(int), default=60,
                   help="epochs over 3 rotations (default 60)")
    s.add_argument("--snr", type=_positive(float), default=10.0,
                   help="fixed noise: the prior-median rms signal over SNR (default 10)")
    s.add_argument("--nwalkers", type=_positive(int), default=SBC_SAMPLER["nwalkers"],
                   help="emcee walkers")
    s.add_argument("--nsteps", type=_positive(int), default=SBC_SAMPLER["nsteps"],
                   help="steps per walker")
    s.add_argument("--burn", type=_nonneg, default=SBC_SAMPLER["burn"], help="burn-in steps")
    s.add_argument("--rank-draws", type=_positive(int), default=99,
                   help="thinned draws per rank (default 99)")
    _engine_options(s)
    st = cs.add_parser("status", help="what is done, failed and pending in a campaign folder")
    st.add_argument("dir", help="campaign folder")
    r = cs.add_parser("report",
                      help="one HTML page for a campaign: table, SBC ranks or recovery plots")
    r.add_argument("dir", help="campaign folder")


def _executor(args: argparse.Namespace) -> Any:
    return args.executor


def _finish(res: CampaignResult) -> int:
    print(f"campaign {res.out_dir}: {res.done} of {res.n_tasks} done, {res.failed} failed "
          f"({res.ran} run now, {res.skipped} skipped) in {res.seconds:.1f} s; table {res.table}")
    if res.rerun_unloadable:
        print(f"{res.rerun_unloadable} of those run now had output that did not load: rerun")
    if res.failed:
        print(f"see `bayesmap campaign status {res.out_dir}` for the failures' messages")
    return 0


def _status(folder: str) -> int:
    st = campaign_status(folder)
    wall = ""
    if st["mean_wall_s"] is not None:
        wall = f"; mean {st['mean_wall_s']:.1f} s per finished fit"
    print(f"{folder}: {st['kind']} campaign, seed {st['seed']}, {st['n_tasks']} tasks: "
          f"{st['done']} done, {st['failed']} failed, {st['pending']} pending{wall}")
    for tid, err in st["failures"]:
        print(f"  failed {tid}: {err}")
    if st["unloadable"]:
        print(f"  {unloadable_note(st['unloadable'])}")
        for tid, why in st["unloadable"]:
            print(f"  did not load {tid}: {why}")
    if st["kind"] == "sbc":
        _sbc_summary(folder)
    return 0


def run(args: argparse.Namespace, command: str) -> int:
    """Run a ``campaign`` subcommand.

    Errors are raised for :func:`bayesmap.cli.commands` to report.
    """
    sub = args.campaign_command
    if sub == "status":
        return _status(args.dir)
    if sub == "report":
        from bayesmap.campaign.report import render_campaign_report

        print(f"report: {render_campaign_report(args.dir)}")
        return 0
    sampler: dict[str, Any] = {"nwalkers": args.nwalkers, "nsteps": args.nsteps, "burn": args.burn}
    if sub == "fit":
        if args.prior:
            sampler["priors"] = {name: pr.to_dict() for name, pr in args.prior}
        if args.fixed:
            sampler["fixed"] = dict(args.fixed)
        tasks = read_manifest(args.manifest, L=args.L, sampler=sampler)
        if args.limb_darkening is not None:
            law = args.limb_darkening
            if not isinstance(law, str):
                law = list(law)
            tasks = [replace(t, model={**t.model, "limb_darkening": law}) for t in tasks]
        meta = {"command": command, "manifest": os.path.abspath(args.manifest)}
        kind = "fit"
    else:
        tasks = sbc_tasks(args.n, args.L, args.mode, n_epochs=args.n_epochs, snr=args.snr,
                          rank_draws=args.rank_draws, sampler=sampler)
        meta = {"command": command, "mode": args.mode, "L": args.L, "rank_draws": args.rank_draws}
        kind = "sbc"
    print(f"{kind} campaign of {len(tasks)} fits in {args.out}", flush=True)
    res = run_campaign(
        tasks, args.out,
        executor=_executor(args), n_workers=args.workers, seed=args.seed,
        retry_failed=args.retry_failed, progress=True, kind=kind, meta=meta,
    )
    _finish(res)
    if kind == "sbc":
        _sbc_summary(args.out)
    return 0


def _sbc_summary(folder: str) -> None:
    """The SBC verdict of each parameter, with its number of simulations and the tests' power."""
    from bayesmap.campaign.report import sbc_results
    from bayesmap.campaign.runner import load_campaign, read_records
    from bayesmap.campaign.sbc import summary_lines

    ranks, n_values = sbc_results(read_records(folder, load_campaign(folder)["tasks"]))
    if ranks:
        print("calibration (rank uniformity):")
        for line in summary_lines(ranks, n_values):
            print(f"  {line}")
