"""One HTML page for a campaign folder: the table, SBC rank plots, or recovery plots.

:func:`render_campaign_report` reads ``campaign.json`` and the task records (never a
half-finished task's files), and writes ``report.html`` plus its figures as PNGs next
to it (``sbc_ranks.png`` for a calibration study, ``recovery.png`` when the tasks
know their truth), each through a temporary file and a rename.  The HTML embeds the
figures as base64 data URIs (template ``templates/campaign.html``).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import re
import string
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bayesmap._version import __version__
from bayesmap.campaign.runner import (
    campaign_status,
    load_campaign,
    read_records,
    table_rows,
    unloadable_note,
)
from bayesmap.campaign.sbc import (
    MIN_SIMULATIONS,
    plot_sbc,
    sbc_power,
    summary_lines,
    uniformity,
)
from bayesmap.output.html import figure_png, html_table
from bayesmap.util.files import atomic_write
from bayesmap.util.types import PathLike

__all__ = ["plot_recovery", "render_campaign_report", "sbc_results"]

_MAX_ROWS = 2000
_DPI = 110


def _records_table(fields: Sequence[str], rows: Sequence[Mapping[str, Any]], *,
                   left: Sequence[str] = ()) -> str:
    """:func:`~bayesmap.output.html.html_table` of rows keyed by field, escaped; a status is
    coloured."""
    status = fields.index("status") if "status" in fields else None

    def status_class(i: int, cell: str) -> str | None:
        return (None if i != status else "good" if cell == "done"
                else "bad" if cell == "failed" else "l")

    return html_table([html.escape(f) for f in fields],
                      [[html.escape(str(r.get(f, ""))) for f in fields] for r in rows],
                      left=[i for i, f in enumerate(fields) if f in left], cell_class=status_class)


#: the column groups of the campaign table: key, label, shown by default
_GROUPS = (("task", "task and status", True),
           ("honest", "what the data constrain: prior-dominated, χ²/dof", True),
           ("incl", "inclination and orientation", True),
           ("other", "other parameters", True), ("nuis", "nuisances", True),
           ("planets", "planets: period, e, a₀, inclination, mass", True),
           ("checks", "map checks", True), ("hyper", "hyperparameters", False),
           ("quality", "chain quality: short chain, τ, ESS", False),
           ("nuisdetail", "nuisance mean, sd, 90% interval", False),
           ("run", "sampler and timing", False))
_TASK_FIELDS = ("id", "status", "error")
_RUN_FIELDS = ("index", "seed", "wall_s", "nwalkers", "nsteps", "burn", "acceptance")
_INCLINATION = ("beta", "position_angle")
_HYPER = ("log10_lam", "gamma", "kappa")
_LABELS = {"beta": "β", "log10_lam": "log₁₀ λ", "gamma": "γ", "kappa": "κ", "position_angle": "Ω",
           "angular_radius": "θ★", "period": "P", "ra_offset": "Δα*", "dec_offset": "Δδ",
           "parallax": "ϖ", "pmra": "μα*", "pmdec": "μδ", "x_offset": "ΔX", "y_offset": "ΔY",
           "short_chain": "short<br>chain", "prior_dominated": "prior-<br>dominated",
           "chi2_dof": "χ²/dof"}
_GAIA = ("ra_offset", "dec_offset", "parallax", "pmra", "pmdec")
_LEFT = ("id", "status", "error", "prior_dominated", "chi2_dof")
_HONEST_FIELDS = ("prior_dominated", "chi2_dof")


def _short(text: str) -> str:
    """A table value as shown: a decimal number to 4 significant digits (the CSV keeps them
    all)."""
    if any(c in text for c in ".e") and text not in ("nan", "inf", "-inf"):
        try:
            return f"{float(text):.4g}"
        except ValueError:
            return text
    return text


def _honest(field: str, row: Mapping[str, Any]) -> str:
    """The prior-dominated parameters by their symbols (β Ω log₁₀ λ), or the χ²/dof as is."""
    text = str(row.get(field, ""))
    if field == "prior_dominated":
        return " ".join(_LABELS.get(n, n) for n in text.split()) or "none"
    return text


def _plus_minus(mean: str, sd: str) -> str:
    """``mean ± sd`` with sd to 2 significant digits and the mean to the same decimal place."""
    try:
        m, e = float(mean), float(sd)
    except ValueError:
        return _short(mean)
    if not (np.isfinite(m) and np.isfinite(e)) or e <= 0:
        return f"{m:.4g} ± {e:.2g}"
    d = int(np.clip(1 - np.floor(np.log10(e)), 0, 12))
    return f"{m:.{d}f} ± {e:.{d}f}"


def _columns(fields: Sequence[str], records: Sequence[Mapping[str, Any]]
             ) -> list[tuple[str, str, str, Any]]:
    """(group, header HTML, title, value of a row) of each column of the campaign table: the
    fields of :func:`table_rows`, and before a nuisance's own columns one of "mean ± sd"."""
    params = list(dict.fromkeys(p for r in records for p in r.get("free", ())))
    nuis = list(dict.fromkeys(n for r in records for n in dict(r.get("nuisances") or {})))
    names = sorted(params + nuis, key=len, reverse=True)  # longest first: kappa before k...
    out: list[tuple[str, str, str, Any]] = []
    for f in fields:
        group, head = "checks", _LABELS.get(f, html.escape(f))
        if f in _HONEST_FIELDS:
            out.append(("honest", head, f, lambda r, f=f: _honest(f, r)))
            continue
        planet = re.match(r"planet(\d+)_(.+)_(median|q5|q95)$", f)
        if planet:  # planet1_mass_mjup_median -> "mass_mjup (1)" over "median"
            k, quantity, stat = planet.groups()
            head = (f"{html.escape(quantity)} ({k})<br>"
                    f'<span class="stat">{html.escape(stat)}</span>')
            out.append(("planets", head, f, lambda r, f=f: _short(str(r.get(f, "")))))
            continue
        if f in _TASK_FIELDS or f in _RUN_FIELDS or f == "short_chain":
            group = "task" if f in _TASK_FIELDS else "run" if f in _RUN_FIELDS else "quality"
        else:
            name = next((n for n in names if f.startswith(f"{n}_")), None)
            if name is not None:
                stat = f[len(name) + 1:]
                group = ("nuisdetail" if name in nuis
                         else "quality" if stat in ("tau", "ess", "contraction")
                         else "incl" if name in _INCLINATION else "hyper" if name in _HYPER
                         else "other")
                head = (f"{html.escape(_LABELS.get(name, name))}<br>"
                        f'<span class="stat">{html.escape(stat)}</span>')
                if name in nuis and stat == "mean":
                    def both(r: Mapping[str, Any], n: str = name) -> str:
                        return _plus_minus(str(r.get(f"{n}_mean", "")), str(r.get(f"{n}_sd", "")))
                    label = (f"{html.escape(_LABELS.get(name, name))}<br>"
                             '<span class="stat">mean ± sd</span>')
                    out.append(("nuis", label, f"{name}_mean ± sd", both))
        out.append((group, head, f, lambda r, f=f: _short(str(r.get(f, "")))))
    return out


def _grouped_table(fields: Sequence[str], rows: Sequence[Mapping[str, Any]],
                   records: Sequence[Mapping[str, Any]], *, show: Sequence[str] = ()
                   ) -> tuple[str, str]:
    """(HTML, CSS) of the campaign table with a column chooser: a checkbox per group of columns
    (pure CSS: a group is hidden while its box is unticked), the key groups (and ``show``)
    ticked."""
    cols = _columns(fields, records)
    nuis = list(dict.fromkeys(n for r in records for n in dict(r.get("nuisances") or {})))
    boxes, css = [], []
    for key, label, shown in _GROUPS:
        count = sum(c[0] == key for c in cols)
        if not count:
            continue
        if key == "nuis":
            kind = "Gaia nuisances" if any(n in _GAIA for n in nuis) else "nuisances"
            label = f"{kind} ({', '.join(_LABELS.get(n, n) for n in nuis)})"
        shown = shown or key in show
        boxes.append(f'<input type="checkbox" id="col-{key}"{" checked" if shown else ""}>'
                     f'<label for="col-{key}">{html.escape(label)} '
                     f'<span class="stat">({count})</span></label>')
        css.append(f"#col-{key}:not(:checked)~.scroll .c-{key}{{display:none}}")

    def cell(tag: str, col: tuple[str, str, str, Any], text: str, extra: str = "") -> str:
        group, _, f, _ = col
        cls = [f"c-{group}", "l" if f in _LEFT else "", "err" if f == "error" else ""]
        if tag == "td" and f == "status":
            cls.append("good" if text == "done" else "bad" if text == "failed" else "")
        return f'<{tag} class="{" ".join(c for c in cls if c)}"{extra}>{text}</{tag}>'

    head = "".join(cell("th", c, c[1], f' title="{html.escape(c[2])}"') for c in cols)
    body = "".join("<tr>" + "".join(cell("td", c, html.escape(c[3](r))) for c in cols) + "</tr>"
                   for r in rows)
    chooser = ('<div class="chooser"><span class="small">Columns:</span>' + "".join(boxes)
               + f'<div class="scroll"><table class="campaign"><tr>{head}</tr>{body}</table>'
               "</div></div>")
    return chooser, "\n".join(css)


def sbc_results(records: Sequence[Mapping[str, Any]]) -> tuple[dict[str, list[int]], int]:
    """(ranks by parameter over the finished simulations, number of rank values =
    rank_draws + 1)."""
    done = [r for r in records if r.get("status") == "done" and "ranks" in r]
    if not done:
        return {}, 0
    n_values = int(done[0]["rank_draws"]) + 1
    names = list(done[0]["ranks"])
    return {n: [int(r["ranks"][n]) for r in done if n in r["ranks"]] for n in names}, n_values


def plot_recovery(records: Sequence[Mapping[str, Any]]) -> Any | None:
    """Posterior median and 90% interval against the truth: a panel per parameter with a truth
    and per data mode."""
    import matplotlib.pyplot as plt

    done = [r for r in records if r.get("status") == "done" and r.get("truth")]
    names = [n for n in (done[0]["free"] if done else []) if all(n in r["truth"] for r in done)]
    if not names:
        return None
    # a gallery's records name their mode
    modes = list(dict.fromkeys(str(r.get("mode", "")) for r in done))
    fig, axes = plt.subplots(len(modes), len(names), figsize=(4.3 * len(names), 4.2 * len(modes)),
                             squeeze=False, layout="constrained")
    for row, mode in zip(axes, modes):
        sub = [r for r in done if str(r.get("mode", "")) == mode]
        for ax, n in zip(row, names):
            t = np.array([r["truth"][n] for r in sub])
            med, lo, hi = (np.array([r["stats"][n][k] for r in sub])
                           for k in ("median", "q5", "q95"))
            cover = (lo <= t) & (t <= hi)
            ax.errorbar(t[cover], med[cover], yerr=[med[cover] - lo[cover], hi[cover] - med[cover]],
                        fmt="o", ms=3, color="C0", alpha=0.6, lw=0.8, label="90% interval covers")
            ax.errorbar(t[~cover], med[~cover],
                        yerr=[med[~cover] - lo[~cover], hi[~cover] - med[~cover]],
                        fmt="o", ms=3, color="C3", alpha=0.8, lw=0.8, label="misses")
            span = [min(t.min(), lo.min()), max(t.max(), hi.max())]
            ax.plot(span, span, color="0.5", lw=1)
            ax.set_xlabel(f"true {n}")
            ax.set_ylabel(f"posterior median {n}")
            what = f"{mode}: " if mode else ""
            ax.set_title(f"{what}{n}: 90% coverage {cover.mean():.2f} ({cover.sum()}/{cover.size})",
                         fontsize=10)
            ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
    return fig


def _sbc_section(records: Sequence[Mapping[str, Any]], folder: Path,
                 spec: Mapping[str, Any]) -> str:
    ranks, n_values = sbc_results(records)
    if not ranks:
        return "<h2>Simulation-based calibration</h2><p>No finished simulations yet.</p>"
    n = min(len(r) for r in ranks.values())
    if n < 2:
        return ("<h2>Simulation-based calibration</h2><p class=\"key\">"
                f"{html.escape(summary_lines(ranks, n_values)[0])}</p>")
    tests = [uniformity(name, r, n_values) for name, r in ranks.items()]
    powers = {(u.n, u.bins): sbc_power(u.n, n_values, bins=u.bins) for u in tests if u.bins >= 2}
    meta = spec.get("meta", {})
    title = (f"SBC, {meta.get('mode', '')} data, L = {meta.get('L', '')}: {tests[0].n} "
             f"simulations, ranks among {n_values - 1} thinned draws")
    png = figure_png(plot_sbc(ranks, n_values, title), dpi=_DPI)
    atomic_write(folder / "sbc_ranks.png", png)
    rows = []
    for u in tests:
        pw = powers.get((u.n, u.bins))
        rows.append({"parameter": u.name, "simulations": u.n, "bins": u.bins,
                     "χ²": f"{u.chi2:.1f}", "dof": u.bins - 1, "p": f"{u.p_value:.3f}",
                     "ECDF in 95% band": "yes" if u.ecdf_inside else "no",
                     "max excursion": f"{u.max_excursion:.3f}",
                     "detectable (80%): too narrow by": "" if pw is None or not np.isfinite(
                         pw.narrow) else f"≥ {pw.narrow:.2g}× (90% covers ≤ {pw.coverage90:.0%})",
                     "shift by": "" if pw is None or not np.isfinite(pw.bias)
                     else f"≥ {pw.bias:.2g} sd",
                     "verdict": ("not enough simulations to judge"
                                 if u.n < MIN_SIMULATIONS or u.bins < 2
                                 else "no miscalibration detected" if u.passed
                                 else "NO: miscalibrated")})
    statements = "".join(f"<li>{html.escape(line)}</li>"
                         for line in summary_lines(ranks, n_values, powers))
    table = _records_table(list(rows[0]), rows, left=("parameter", "verdict"))
    return ("<h2>Simulation-based calibration (Talts et al. 2018)</h2>"
            f'<ul class="key">{statements}</ul>' + table
            + '<p class="small">Each simulation draws the parameters from the prior, the map from '
            "the GMRF prior, and data with a fixed noise σ; the rank of each truth among thinned "
            "posterior draws is uniform if the posterior is right. χ² on the rank histogram "
            "(pass: p &gt; 0.01) and the simultaneous 95% band of the ECDF of the fractional ranks "
            "(Säilynoja et al. 2022, as drawn by arviz.plot_ecdf). A pass only rules out "
            "miscalibration the tests can see at this number of simulations: the detectable "
            "columns give, from rank sets simulated from a known wrong posterior "
            "(bayesmap.campaign.sbc.sbc_power), the smallest interval narrowing and shift that "
            "the two tests together catch 80% of the time. Below "
            f"{MIN_SIMULATIONS} simulations no verdict is given.</p>"
            f'<img alt="SBC rank histograms and ECDF differences" src="data:image/png;base64,'
            f'{base64.b64encode(png).decode()}">')


def render_campaign_report(out_dir: PathLike) -> Path:
    """Write ``report.html`` (and its PNGs) for the campaign in ``out_dir``; returns its path."""
    folder = Path(out_dir)
    spec = load_campaign(folder)
    records = read_records(folder, spec["tasks"])
    st = campaign_status(folder)
    kind = str(spec.get("kind", "fit"))
    sections = []
    if kind == "sbc":
        sections.append(_sbc_section(records, folder, spec))
    fig = plot_recovery(records) if kind != "sbc" else None
    if fig is not None:
        png = figure_png(fig, dpi=_DPI)
        atomic_write(folder / "recovery.png", png)
        sections.append("<h2>Recovery</h2><p class=\"small\">Posterior median and central 90% "
                        "interval of each task against its true value (grey: equality).</p>"
                        '<img alt="recovery" src="data:image/png;base64,'
                        f'{base64.b64encode(png).decode()}">')
    if st["unloadable"]:
        rows = [{"task": t, "problem": e} for t, e in st["unloadable"]]
        sections.append("<h2>Tasks whose output did not load (not counted as done; the next run "
                        "of the campaign redoes them)</h2>"
                        + _records_table(["task", "problem"], rows, left=("task", "problem")))
    if st["failures"]:
        rows = [{"task": t, "error": e} for t, e in st["failures"]]
        sections.append("<h2>Failed tasks</h2>"
                        + _records_table(["task", "error"], rows, left=("task", "error")))
    fields, rows = table_rows(records)
    # an SBC study ranks every parameter: its hyperparameters are key columns too
    table, table_style = _grouped_table(fields, rows[:_MAX_ROWS], records,
                                        show=("hyper",) if kind == "sbc" else ())
    note = f" The first {_MAX_ROWS} of {len(rows)} rows are shown." if len(rows) > _MAX_ROWS else ""
    wall = (f"; {st['mean_wall_s']:.1f} s per fit on average" if st["mean_wall_s"] is not None
            else "")
    bad = unloadable_note(st["unloadable"])
    key = (f"{st['n_tasks']} tasks: {st['done']} done, {st['failed']} failed, "
           f"{st['pending']} pending (seed {st['seed']}){wall}" + (f". {bad}" if bad else ""))
    command = spec.get("meta", {}).get("command", "")
    footer = (f"bayesmap {__version__}; rendered "
              f"{_dt.datetime.now(_dt.UTC).isoformat(timespec='seconds')}"
              + (f"; command <code>{html.escape(str(command))}</code>" if command else ""))
    tmpl = string.Template(resources.files("bayesmap.campaign").joinpath("templates/campaign.html")
                           .read_text("utf-8"))
    page = tmpl.substitute(title=html.escape(f"{kind} — {folder.name}"), key=html.escape(key),
                           sections="\n".join(sections),
                           table=table, table_style=table_style,
                           table_note=note, footer=footer)
    path = folder / "report.html"
    atomic_write(path, page)
    return path
