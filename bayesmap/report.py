"""A run's report: ``posterior.nc``, PNG figures and one self-contained ``report.html``.

:func:`write_report` saves the arviz ``InferenceData`` of a run as ``posterior.nc`` and
renders from it; :func:`render_report` re-renders from ``posterior.nc`` alone, so the
two give the same report.  Everything the report needs is in the file: the data
(``observed_data``/``constant_data``), the model set-up and emcee's τ (group attributes,
see :func:`bayesmap.summaries.to_inference_data`), the chain (``posterior``, after
burn-in and thinning) and, added here as ``bayesmap_*`` attributes of the posterior
group, the truth of a simulation, the command line and the software versions.

The HTML embeds the figures as base64 data URIs and uses no scripts or external files.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io as _io
import json
import os
import platform
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bayesmap._blas import small_matrix_blas
from bayesmap._types import FloatArray
from bayesmap.data import AliasingWarning, Channel
from bayesmap.harmonics import evaluate_grid
from bayesmap.linear import SurfaceModel
from bayesmap.sampling import PARAMS, SampleResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bayesmap.summaries import MapPosterior


__all__ = ["POSTERIOR_FILE", "REPORT_FILE", "load_run", "render_report", "write_report"]

POSTERIOR_FILE = "posterior.nc"
REPORT_FILE = "report.html"
FIGURES = ("maps", "disc", "corner", "data_fit", "evidence")
_DPI = 100


# ------------------------------------------------------------------------------ runtime
def _literal(text: Any) -> Any:
    """Parse a JSON attribute written by ``to_inference_data`` (``Infinity``/``NaN`` allowed)."""
    return json.loads(str(text))


def _attrs(idata: Any) -> dict[str, Any]:
    """Attributes of all groups merged (bayesmap writes the set-up to the data groups)."""
    out: dict[str, Any] = {}
    for group in ("sample_stats", "constant_data", "observed_data", "posterior"):
        if hasattr(idata, group):
            out.update(getattr(idata, group).attrs)
    return out


def _channels(idata: Any) -> list[Channel]:
    if not hasattr(idata, "observed_data") or not hasattr(idata, "constant_data"):
        raise ValueError("expected observed_data and constant_data groups (written by "
                         "bayesmap.to_inference_data); got an InferenceData without them")
    const = idata.constant_data
    chans = []
    for key in idata.observed_data.data_vars:
        try:
            t = const[f"{key}_time"].values
            s = const[f"{key}_sigma"].values
            p = const[f"{key}_projection"].values
        except KeyError as exc:
            raise ValueError(f"expected constant_data to hold the time, sigma and projection of channel "
                             f"{key!r}; missing {exc}") from None
        chans.append(Channel.create(str(key), t, idata.observed_data[key].values, s, p))
    if not chans:
        raise ValueError("expected at least one observed channel in observed_data; got none")
    return chans


def load_run(idata: Any) -> tuple[SampleResult, dict[str, Any]]:
    """Rebuild a :class:`~bayesmap.SampleResult` (model and retained chain) from an InferenceData.

    The chain is the stored one (after burn-in and thinning), so ``burn`` is 0 and
    ``nsteps`` counts stored draws; the original run's numbers are in the returned
    attributes.  Raises ``ValueError`` if the file was not written by bayesmap.
    """
    a = _attrs(idata)
    for key in ("L", "period", "t0", "free"):
        if key not in a:
            raise ValueError(f"expected attribute {key!r} written by bayesmap.to_inference_data; "
                             f"got attributes {sorted(a)}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AliasingWarning)  # already warned at fit time
        model = SurfaceModel(int(a["L"]), float(a["period"]), float(a["t0"]), channels=_channels(idata),
                             mean_variance=float(a.get("mean_variance", 4 * np.pi)))
    post = idata.posterior
    missing = [p for p in PARAMS if p not in post]
    if missing:
        raise ValueError(f"expected posterior variables {PARAMS}; missing {missing}")
    chain = np.stack([np.asarray(post[p].values, dtype=float) for p in PARAMS], axis=-1)  # (chain, draw, 4)
    chain = np.swapaxes(chain, 0, 1)  # (draw, walker, 4)
    if hasattr(idata, "sample_stats") and "lp" in idata.sample_stats:
        lp = np.swapaxes(np.asarray(idata.sample_stats["lp"].values, dtype=float), 0, 1)
        acc = np.asarray(idata.sample_stats["acceptance_rate"].values, dtype=float)[:, 0]
    else:
        lp = np.zeros(chain.shape[:2])
        acc = np.full(chain.shape[1], np.nan)
    free = tuple(str(a["free"]).split(","))
    fixed = {str(k): float(v) for k, v in _literal(a.get("fixed", "{}")).items()}
    bounds = {str(k): (float(v[0]), float(v[1])) for k, v in _literal(a.get("bounds", "{}")).items()}
    tau = {str(k): float(v) for k, v in _literal(a.get("tau", "{}")).items()}
    res = SampleResult(model, chain, lp, acc, free, fixed, bounds, tau, 0, int(a.get("seed", 0)))
    return res, a


# ------------------------------------------------------------------------------ numbers
def _summary_rows(res: SampleResult, idata: Any, a: dict[str, Any], truth: dict[str, Any]) -> list[dict[str, Any]]:
    from bayesmap.summaries import summary

    table = summary(res, idata)
    kept = (int(a.get("nsteps", res.nsteps)) - int(a.get("burn", 0))) * int(a.get("nwalkers", res.nwalkers))
    rows = []
    for name in table.index:
        v = np.asarray(idata.posterior[name].values, dtype=float).ravel()
        lo, med, hi = np.percentile(v, [5, 50, 95])
        key = {"inc_deg": "beta", "lam": "log10_lam"}.get(name, name)
        t = res.tau.get(key, np.nan)
        tv = truth.get(name)
        if tv is None and name == "inc_deg" and truth.get("beta") is not None:
            tv = 90.0 - np.degrees(float(truth["beta"]))
        rows.append({"name": name, "median": med, "lo": lo, "hi": hi, "mean": float(table.loc[name, "mean"]),
                     "sd": float(table.loc[name, "sd"]), "tau": t,
                     "ess": kept / t if np.isfinite(t) and t > 0 else np.nan,
                     "ess_arviz": float(table.loc[name, "ess_bulk"]) if "ess_bulk" in table else np.nan,
                     "truth": tv})
    return rows


def _median_hyper(res: SampleResult) -> tuple[float, float, float]:
    p = res.params(discard=0, flat=True)
    return float(np.median(p["lam"])), float(np.median(p["gamma"])), float(np.median(p["kappa"]))


def _versions() -> dict[str, str]:
    import arviz
    import emcee
    import scipy

    import bayesmap

    return {"bayesmap": bayesmap.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "emcee": emcee.__version__, "arviz": arviz.__version__, "python": platform.python_version()}


# ------------------------------------------------------------------------------ figures
def _png(fig: Figure, path: Path) -> str:
    import matplotlib.pyplot as plt

    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    plt.close(fig)
    data = buf.getvalue()
    path.write_bytes(data)
    return base64.b64encode(data).decode("ascii")


def _disc_figure(mp: MapPosterior, beta: float, truth_coeffs: FloatArray | None) -> Figure:
    import matplotlib.pyplot as plt

    from bayesmap.plots import plot_map

    rows = [("posterior mean", mp.mean)] + ([("truth", truth_coeffs)] if truth_coeffs is not None else [])
    phases = np.radians([0.0, 90.0, 180.0, 270.0])
    fig, axes = plt.subplots(len(rows), 4, figsize=(12.5, 3.3 * len(rows)), squeeze=False, layout="constrained")
    vals = np.concatenate([mp.mean_map.ravel()] + ([] if truth_coeffs is None else [
        evaluate_grid(truth_coeffs, mp.lat, mp.lon).ravel()]))
    vmin, vmax = float(vals.min()), float(vals.max())
    for r, (label, c) in enumerate(rows):
        for k, ph in enumerate(phases):
            plot_map(c, kind="orthographic", beta=beta, phase=ph, ax=axes[r, k], colorbar=False, vmin=vmin,
                     vmax=vmax, nlon=120, title=f"{label}, phase {np.degrees(ph):.0f}°")
            if k:
                axes[r, k].set_ylabel("")
    fig.colorbar(axes[0, 0].get_images()[0], ax=axes[:, -1].tolist(), shrink=0.8, label="intensity")
    fig.suptitle(rf"disc seen by the observer at the posterior-median $\beta$ = {np.degrees(beta):.1f}°"
                 r" (sky $X$ right, $Y$ up; + north pole)", fontsize=11)
    return fig


def _figures(res: SampleResult, mp: MapPosterior, out: Path, truth: dict[str, Any]) -> dict[str, str]:
    from bayesmap.plots import plot_corner, plot_data_fit, plot_evidence, plot_map_posterior

    coeffs = None if truth.get("coeffs") is None else np.asarray(truth["coeffs"], dtype=float)
    if coeffs is not None and coeffs.size != res.model.n_coeffs:
        coeffs = None  # a truth at another degree cannot be drawn on this grid
    beta_med = float(np.median(res.params(discard=0, flat=True)["beta"]))
    lam, gamma, kappa = _median_hyper(res)
    ctruth = {k: float(truth[k]) for k in ("beta", "lam", "gamma", "kappa") if truth.get(k) is not None}
    makers = {
        "maps": lambda: plot_map_posterior(mp, truth=coeffs),
        "disc": lambda: _disc_figure(mp, beta_med, coeffs),
        "corner": lambda: plot_corner(res, truths=ctruth or None),
        "data_fit": lambda: plot_data_fit(res, map_post=mp, n_draws=100, seed=res.seed),
        "evidence": lambda: plot_evidence(res.model, np.linspace(0.0, np.pi / 2, 181), lam, gamma, kappa,
                                          truth=ctruth.get("beta")),
    }
    return {name: _png(make(), out / f"{name}.png") for name, make in makers.items()}


# ------------------------------------------------------------------------------ html
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1240px;
padding:16px 24px;color:#222;line-height:1.45}
h1{font-size:1.6em;margin:.2em 0}h2{font-size:1.2em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:3px 9px;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}
img{max-width:100%;height:auto;display:block;margin:.4em 0;border:1px solid #eee}
.warn{background:#fff4e5;border:1px solid #f0b050;padding:6px 10px;border-radius:4px}
.key{font-size:1.15em;background:#eef5ff;border:1px solid #9bc;padding:8px 12px;border-radius:4px}
code{background:#f5f5f5;padding:0 3px}.small{font-size:.85em;color:#555}
"""


def _fmt(x: Any, nd: int = 4) -> str:
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return html.escape(str(x))
    if not np.isfinite(v):
        return "—"
    return f"{v:.{nd}g}"


def _table(head: list[str], rows: list[list[str]], left: int = 1) -> str:
    th = "".join(f'<th class="l">{h}</th>' if i < left else f"<th>{h}</th>" for i, h in enumerate(head))
    body = "".join("<tr>" + "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _kv_table(rows: list[list[str]]) -> str:
    body = "".join(f'<tr><th class="l">{k}</th><td class="l">{v}</td></tr>' for k, v in rows)
    return f"<table>{body}</table>"


_NAMES = {"beta": "β [rad]", "inc_deg": "inclination i = 90° − β [deg]", "lam": "λ", "gamma": "γ", "kappa": "κ"}


def _html(res: SampleResult, a: dict[str, Any], rows: list[dict[str, Any]], spot: dict[str, Any],
          images: dict[str, str], truth: dict[str, Any], prov: dict[str, Any]) -> str:
    e = html.escape
    inc = next(r for r in rows if r["name"] == "inc_deg")
    key = (f"Inclination <b>i = {inc['median']:.1f}°</b> (90% interval {inc['lo']:.1f}°–{inc['hi']:.1f}°)")
    if inc["truth"] is not None:
        key += f"; truth {float(inc['truth']):.1f}°"
    nsteps, burn, nwalk = int(a.get("nsteps", 0)), int(a.get("burn", 0)), int(a.get("nwalkers", res.nwalkers))
    taus = [t for t in res.tau.values() if np.isfinite(t)]
    warn = ""
    if taus and (nsteps - burn) < 50 * max(taus):
        warn = (f'<p class="warn">The chain after burn-in ({nsteps - burn} steps) is shorter than 50 '
                f"autocorrelation times (max τ = {max(taus):.1f} steps): run longer before trusting the "
                "intervals.</p>")
    has_truth = any(r["truth"] is not None for r in rows)
    head = ["parameter", "median", "5%", "95%", "mean", "sd", "τ (emcee, steps)", "ESS (emcee)",
            "ESS (arviz bulk)"] + (["truth"] if has_truth else [])
    trs = [[e(_NAMES.get(r["name"], r["name"])), _fmt(r["median"]), _fmt(r["lo"]), _fmt(r["hi"]), _fmt(r["mean"]),
            _fmt(r["sd"]), _fmt(r["tau"], 3), _fmt(r["ess"], 4), _fmt(r["ess_arviz"], 4)]
           + ([_fmt(r["truth"])] if has_truth else []) for r in rows]
    st = truth.get("spot_lat_deg"), truth.get("spot_lon_deg")
    show_t = any(v is not None for v in st)
    spot_rows = [[e(lbl), f"{m:.1f}", f"{lo:.1f}", f"{hi:.1f}", f"{pm:.1f}"] + ([_fmt(tv, 3)] if show_t else [])
                 for (lbl, (m, lo, hi)), pm, tv in zip((("latitude [deg]", spot["spot_lat_deg"]),
                                                        ("longitude [deg]", spot["spot_lon_deg"])),
                                                       spot["mean_map"], st)]
    spot_head = ["darkest point", "median", "5%", "95%", "of the mean map"] + (["truth"] if show_t else [])
    chans = ", ".join(f"{c.name} ({c.size} epochs, median σ = {np.median(c.sigma):.3g})" for c in res.model.channels)
    setup = [["degree L", str(res.model.L)], ["period P", _fmt(res.model.period)], ["t0", _fmt(res.model.t0)],
             ["channels", e(chans)], ["free parameters", e(", ".join(res.free))],
             ["fixed", e(str(res.fixed) if res.fixed else "none")],
             ["walkers × steps", f"{nwalk} × {nsteps} (burn-in {burn}, thin {a.get('thin', 1)})"],
             ["mean acceptance", _fmt(np.nanmean(res.acceptance), 3)], ["seed", str(a.get("seed", ""))]]
    prov_rows = [[e(k), e(str(v))] for k, v in prov["info"].items()]
    ver_rows = [[e(k), e(str(prov["run"].get(k, "—"))), e(str(v))] for k, v in prov["render"].items()]

    def fig(name: str, alt: str) -> str:
        return f'<img alt="{e(alt)}" src="data:image/png;base64,{images[name]}">'

    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>bayesmap report</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{_CSS}</style></head>
<body>
<h1>bayesmap report</h1>
<p class="small">Bayesian stellar surface map and inclination from astrometric jitter and light curves.
β is the latitude of the sub-observer point (β = 0 equator-on); the inclination is i = 90° − β.</p>
<p class="key">{key}</p>
{warn}
<h2>Posterior summary</h2>
{_table(head, trs)}
<p class="small">Intervals are central 90% posterior intervals. emcee's walkers are not independent chains,
so R-hat is not shown; τ is emcee's integrated autocorrelation time and ESS (emcee) = kept steps ×
walkers / τ.</p>
<h2>Spot location</h2>
{_table(spot_head, spot_rows)}
<p class="small">Median and 90% interval, over the retained samples of (β, λ, γ, κ), of the darkest point
of each sample's conditional posterior-mean map, searched over the latitudes ever visible at that β
(longitude is circular, unwrapped about its circular mean). The spread is the uncertainty that the
inclination and the hyperparameters put on the spot position; the std map shows the remaining
pixel-level uncertainty. The last column is the darkest point of the mixture posterior-mean map.</p>
<h2>Surface maps</h2>
{fig("maps", "posterior mean and standard deviation maps")}
{fig("disc", "posterior mean map as seen by the observer")}
<h2>Data and posterior predictive</h2>
{fig("data_fit", "data with posterior predictive bands")}
<h2>Inclination: evidence and grid-MAP objective</h2>
<p class="small">At the posterior-median hyperparameters; both curves relative to their maxima.</p>
{fig("evidence", "log evidence versus beta")}
<h2>Corner plot</h2>
{fig("corner", "corner plot of the sampled parameters")}
<h2>Set-up</h2>
{_kv_table(setup)}
<h2>Provenance</h2>
{_kv_table(prov_rows)}
{_table(["package", "version (run)", "version (render)"], ver_rows)}
</body></html>
"""


# ------------------------------------------------------------------------------ public
def _truth_dict(truth: Any) -> dict[str, Any]:
    if truth is None:
        return {}
    if not isinstance(truth, dict):
        raise TypeError(f"expected truth as a dict (beta, coeffs, lam, ...); got {type(truth).__name__}")
    out: dict[str, Any] = {}
    for k, v in truth.items():
        if k == "coeffs":
            if v is not None:
                out[k] = [float(x) for x in np.asarray(v, dtype=float).ravel()]
        elif isinstance(v, (int, float, np.floating, np.integer)):
            out[k] = float(v)
        else:
            out[k] = v
    return out


def _render(idata: Any, out: Path) -> Path:
    with small_matrix_blas():
        return _render_impl(idata, out)


def _render_impl(idata: Any, out: Path) -> Path:
    res, a = load_run(idata)
    truth = json.loads(a["bayesmap_truth"]) if "bayesmap_truth" in a else {}
    mp = res.map_posterior(n_samples=200, seed=res.seed)
    images = _figures(res, mp, out, truth)
    rows = _summary_rows(res, idata, a, truth)
    info = {"command": a.get("bayesmap_command", "(not recorded)"),
            "run date": a.get("bayesmap_created", a.get("created_at", "")),
            "rendered": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "file": os.fspath(out / POSTERIOR_FILE)}
    try:
        run = dict(json.loads(a["bayesmap_versions"]))
    except (KeyError, ValueError, TypeError):
        run = {}
    spot: dict[str, Any] = dict(mp.interval())
    i, j = np.unravel_index(int(np.argmin(mp.mean_map)), mp.mean_map.shape)
    spot["mean_map"] = (float(np.degrees(mp.lat[i])), float(np.degrees(mp.lon[j])))
    text = _html(res, a, rows, spot, images, truth, {"info": info, "run": run, "render": _versions()})
    path = out / REPORT_FILE
    path.write_text(text, encoding="utf-8")
    return path


def write_report(result_or_idata: SampleResult | Any, out_dir: str | os.PathLike[str], *,
                 truth: dict[str, Any] | None = None, command: str | None = None) -> Path:
    """Write ``posterior.nc``, the PNG figures and ``report.html`` into ``out_dir``.

    Parameters
    ----------
    result_or_idata : SampleResult or arviz.InferenceData
        A run, or its ``to_inference_data()``.
    out_dir : path
        Created if missing; existing report files are overwritten.
    truth : dict, optional
        For simulations: any of ``beta``, ``lam``, ``gamma``, ``kappa``, ``coeffs``,
        ``spot_lat_deg``, ``spot_lon_deg``, shown next to the estimates (stored in
        ``posterior.nc``).
    command : str, optional
        The command line, for provenance.

    Returns
    -------
    Path of ``report.html``.

    Raises
    ------
    TypeError
        ``truth`` not a dict.
    ValueError
        An InferenceData not written by bayesmap.
    """
    out = Path(os.fspath(out_dir))
    out.mkdir(parents=True, exist_ok=True)
    if isinstance(result_or_idata, SampleResult):
        with small_matrix_blas():
            idata = result_or_idata.to_inference_data()
    else:
        idata = result_or_idata
    load_run(idata)  # fail early, before writing, on a foreign InferenceData
    attrs = idata.posterior.attrs
    tr = _truth_dict(truth)
    if tr:
        attrs["bayesmap_truth"] = json.dumps(tr)
    if command is not None:
        attrs["bayesmap_command"] = str(command)
    attrs.setdefault("bayesmap_created", _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
    attrs["bayesmap_versions"] = json.dumps(_versions())
    nc = out / POSTERIOR_FILE
    if nc.exists():
        nc.unlink()
    idata.to_netcdf(os.fspath(nc))
    return _render(idata, out)


def render_report(out_dir: str | os.PathLike[str]) -> Path:
    """Re-render ``report.html`` (and the PNGs) from ``out_dir/posterior.nc`` alone.

    Raises ``FileNotFoundError`` if there is no ``posterior.nc``, ``ValueError`` if it
    was not written by bayesmap.
    """
    import arviz as az

    out = Path(os.fspath(out_dir))
    nc = out / POSTERIOR_FILE
    if not nc.is_file():
        raise FileNotFoundError(f"no {POSTERIOR_FILE} in {os.fspath(out)!r}; run `bayesmap fit` first")
    try:
        idata = az.from_netcdf(os.fspath(nc))
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read {os.fspath(nc)!r} as arviz netCDF: {exc}") from None
    return _render(idata, out)
