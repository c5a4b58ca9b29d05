r"""emcee over the model's named parameters, the map marginalised analytically (paper Sec. 3.2).

The parameters, their default priors and bounds are declared once, in
:mod:`bayesmap.model.parameters`; the model says which it uses
(:attr:`bayesmap.SurfaceModel.parameters`).  The defaults for the base model:

* ``beta`` — isotropic orientation, :math:`p(\beta)\propto\cos\beta` on [0, π/2]
  (i.e. :math:`p(i)\propto\sin i`).
* ``log10_lam`` — uniform on [−4, 12]; the model takes λ = 10**log10_lam.
* ``gamma`` — uniform on [0.5, 20], **fixed at 1 by default**: the prior depends on
  (λ, γ) only through :math:`\gamma^\kappa/\lambda`, so γ is not identifiable (see
  :mod:`bayesmap.model.priors`).  ``fixed={"gamma": None}`` samples it anyway.
* ``kappa`` — uniform on [−1, 8]: a spot's spectrum is flat (κ ≈ 0) below degree ~1/radius, and a
  lower bound of 1 biased β on spotted stars (docs, "Honest intervals").

``priors={"kappa": bm.Uniform(0, 8), "beta": bm.Normal(0.9, 0.1)}`` replaces a prior
(a parameter given a prior is sampled); ``fixed={"lam": 1e3}`` fixes one (by name or
model argument; merged into the defaults, ``None`` frees); ``bounds=`` truncates one.

**Tempering.**  The parameters are sampled from
:math:`p(\theta\mid y)\propto p(\theta)\,p(y\mid\theta)^{1/T}`, the map marginalised in
:math:`p(y\mid\theta)` as before, and the map given θ is the exact conditional Gaussian.
T = 1 is the exact posterior: right when the star is a draw from the GMRF prior, and what
simulation-based calibration checks.  Real spots are not: their harmonics are phase-coherent
(a compact dark patch), which no Gaussian prior describes, and at the same data the exact
posterior of β is then offset by one to several of its own widths (docs, "Honest
uncertainties": the same coefficients with random signs are calibrated, spots are not; no
choice of prior spectrum, L, noise model or sampler removes it).  The default T = 4
(:data:`DEFAULT_TEMPERING`) makes a near-Gaussian β posterior twice as wide; it was chosen
on one gallery of spotted stars and checked on an independent one, where the 90% intervals
of β then cover at the nominal rate.  It is a generalised-Bayes posterior (a fractional
likelihood), and says so in the run file and the report; ``tempering=1`` gives the exact one.
Cost: none per evaluation; the wider posterior has somewhat longer autocorrelation times
(measured on the pilot gallery: median of the largest τ 10.9 steps at T = 1, 14.0 at T = 4).

The default proposal mixes emcee's differential-evolution moves (see :func:`sample`).
The log-probability is vectorised: one evidence call evaluates every walker.  Walkers
start at the highest-probability points of a prior draw, which keeps separate β modes
alive.  Seeds spawn independent streams (:mod:`bayesmap.util.seeds`) for the starting
points, emcee's random state and the coefficient draws.

**Resuming.**  With ``backend="run.h5"`` every step is written to an HDF5 file
(:class:`bayesmap.inference.backend.RunBackend`) that stays consistent after a kill at any
moment.  Calling :func:`sample` again with the same file continues to ``nsteps``
exactly as an uninterrupted run would, provided its configuration (model, data,
parameters, priors, seed, moves) matches the stored one key by key; a mismatch names
the field, and a file written by plain emcee is refused.  ``restart=True`` keeps the old
file as ``run.h5.bak`` and starts afresh.
"""

from __future__ import annotations

import hashlib
import logging
import os
import signal
import threading
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import emcee
import numpy as np

from bayesmap.inference.backend import RunBackend, config_mismatch, existing_group
from bayesmap.inference.legacy import upgrade_config
from bayesmap.inference.results import SampleResult
from bayesmap.model.parameters import ParameterSpace, Prior
from bayesmap.model.surface import SurfaceModel
from bayesmap.util import seeds as _random
from bayesmap.util import validate as _validate
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.types import FloatArray, PathLike

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_TEMPERING", "BackendMismatchError", "ResumeWarning", "ShortChainWarning",
           "min_walkers", "sample"]

#: tempering T of :func:`sample` unless given: calibrated on spot galleries (module notes)
DEFAULT_TEMPERING = 4.0
#: the largest T accepted (T = 100 widens a Gaussian posterior tenfold)
MAX_TEMPERING = 100.0


class ShortChainWarning(UserWarning):
    """The chain is shorter than 50 integrated autocorrelation times."""


class ResumeWarning(UserWarning):
    """A chain file already holds steps of this run: :func:`sample` continues it."""


class BackendMismatchError(ValueError):
    """A chain file that this run cannot continue: foreign, or written with another
    configuration."""


@dataclass(frozen=True)
class _Target:
    """The vectorised log posterior over the free parameters."""

    model: SurfaceModel
    space: ParameterSpace
    tempering: float = 1.0

    def __call__(self, theta: FloatArray) -> FloatArray:
        named = self.space.unpack(theta)
        lp = self.space.log_prior(named)
        ok = np.isfinite(lp)
        out = np.full(lp.shape, -np.inf)
        if ok.any():
            args = self.space.arguments({k: v[ok] for k, v in named.items()})
            ev = np.asarray(self.model.log_evidence(**args), dtype=float)
            out[ok] = lp[ok] + np.where(np.isnan(ev), -np.inf, ev) / self.tempering
        return out


def _default_moves() -> list[tuple[Any, float]]:
    return [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]


def _move_list(moves: Any) -> list[Any]:
    if moves is None:
        return []
    items = moves if isinstance(moves, (list, tuple)) else [moves]
    return [m[0] if isinstance(m, tuple) else m for m in items]


def min_walkers(moves: Any, n_free: int) -> int:
    """Fewest walkers that emcee's moves can use with ``n_free`` parameters.

    Every red-blue move needs ≥ 2 × n_free walkers (emcee refuses fewer) and one walker
    per split; differential evolution draws a pair from the other half, so each half
    needs two (≥ 4 walkers); the snooker move splits in four.
    """
    need = 2 * n_free
    for m in _move_list(moves):
        nsplits = int(getattr(m, "nsplits", 2))
        if isinstance(m, emcee.moves.DEMove):
            need = max(need, 2 * nsplits)
        elif isinstance(m, emcee.moves.RedBlueMove):
            need = max(need, nsplits)
    return need


def _describe_moves(moves: Any) -> str:
    items = moves if isinstance(moves, (list, tuple)) else [moves]
    parts = []
    for m in items:
        mv, w = (m if isinstance(m, tuple) else (m, 1.0))
        parts.append(f"{type(mv).__name__}:{float(w):g}")
    return ",".join(parts)


def _data_digest(model: SurfaceModel) -> str:
    digest = hashlib.sha256()
    for c in model.channels:
        for arr in (c.times, c.values, c.sigma, c.projection):
            digest.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return digest.hexdigest()[:16]


def run_config(model: SurfaceModel, space: ParameterSpace, seed: int, nwalkers: int, moves: str,
               tempering: float = 1.0) -> dict[str, Any]:
    """Everything a resumed run must share with the stored one (JSON-ready)."""
    cls = type(model)
    out = {"model_class": f"{cls.__module__}:{cls.__qualname__}", "model": model.config(),
           "data_sha256": _data_digest(model), "parameters": space.to_dict(), "seed": seed,
           "nwalkers": nwalkers, "moves": moves}
    if tempering != 1.0:  # chain files of untempered runs keep their old configuration
        out["tempering"] = tempering
    return out


_START_WINDOW = 25.0  # nats below the best prior draw that a starting point may lie


_MODE_WINDOW = 10.0  # nats below the best periodogram mode that a mode may start walkers
_MODE_JITTER = {"orbital_period": 0.02, "eccentricity": 0.03, "mean_anomaly": 0.05}


def _orbit_candidates(target: _Target, cand: FloatArray, lp: FloatArray, nwalkers: int,
                      rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """Prior draws cannot find a planet: its period's posterior is a peak of width ~P²/span
    in a log-uniform prior over decades.  For each orbit with a free period, in index
    order, the evidence periodogram at the best candidate so far
    (:func:`bayesmap.model.orbits.orbit_modes`) gives its leading modes; the best
    candidates, with that planet's (P, e, M₀) moved to each mode (a small jitter: 2% of a
    peak's width in frequency, 0.03 in e, 0.05 rad in M₀), join the pool, and the 25-nat
    window then keeps the modes that compete.  Modes more than 10 nats below the best are
    not used: walkers started there hold a chain's intervals without carrying posterior
    mass (measured: 5% of the draws of a two-planet run stayed 15 nats down at 33 d)."""
    from bayesmap.model.orbits import KeplerOrbit, orbit_modes

    space = target.space
    for orbit in (c for c in target.model.components if isinstance(c, KeplerOrbit)):
        s = orbit.suffix
        if f"orbital_period{s}" not in space.free:
            continue
        best = cand[int(np.argmax(lp))]
        fixed = {k: float(np.ravel(v)[0])
                 for k, v in space.arguments(space.unpack(best[None])).items()}
        lo, hi = space.priors[f"orbital_period{s}"].sample_quantiles((1e-4, 1 - 1e-4))
        pr = space.priors[f"orbital_period{s}"]
        lo, hi = max(float(lo), pr.lo if pr.finite else 0.0), min(float(hi), pr.hi)
        if not 0 < lo < hi:
            continue
        for name in (f"eccentricity{s}", f"mean_anomaly{s}"):
            if name in space.free:
                fixed.pop(name)
        found = orbit_modes(target.model, fixed, index=orbit.index, period_range=(lo, hi))
        span = float(np.ptp(np.concatenate([c.times for c in target.model.channels])))
        top = cand[np.argsort(-lp)[:max(nwalkers, 8)]]
        new = []
        for mode in found.modes:
            if mode["log_evidence"] < found.modes[0]["log_evidence"] - _MODE_WINDOW:
                continue  # a posterior mass below e^-10 of the best mode's
            c = top.copy()
            for key, value in (("orbital_period", mode["period"]),
                               ("eccentricity", mode["eccentricity"]),
                               ("mean_anomaly", mode["mean_anomaly"])):
                if key + s not in space.free:
                    continue
                j = space.free.index(key + s)
                scale = _MODE_JITTER[key] * (value**2 / span if key == "orbital_period" else 1.0)
                c[:, j] = value + scale * rng.standard_normal(c.shape[0])
            if f"eccentricity{s}" in space.free:  # reflected at e = 0
                k = space.free.index(f"eccentricity{s}")
                c[:, k] = np.abs(c[:, k])
            new.append(c)
        if new:
            extra = np.concatenate(new)
            cand = np.concatenate([cand, extra])
            lp = np.concatenate([lp, target(extra)])
    return cand, lp


def _initial_state(target: _Target, nwalkers: int, rng: np.random.Generator) -> FloatArray:
    """Walkers start at the best points of a prior draw, within 25 nats of the best one.

    Points of comparable probability in separate modes all stay (e.g. the ±β of
    photometry).  A hopeless local mode does not: differential evolution moves a walker
    by differences between other walkers, so one started alone in a mode 50 nats down
    (measured: β ≈ 0 for along-scan data whose truth is β = −0.7) never leaves it and
    drags the intervals.  If fewer candidates qualify, they are reused with a jitter.
    """
    n = max(40 * nwalkers, 1000)
    cand = target.space.draw(rng, n)
    # bounded memory
    lp = np.concatenate([target(chunk) for chunk in np.array_split(cand, -(-n // 256))])
    cand, lp = _orbit_candidates(target, cand, lp, nwalkers, rng)
    order = np.argsort(-lp)
    if not np.isfinite(lp[order[0]]):
        raise ValueError("could not find starting points with finite probability; "
                         "check the data and priors")
    good = order[lp[order] >= lp[order[0]] - _START_WINDOW]
    pick = good[np.arange(nwalkers) % good.size]
    best = cand[pick]
    # a small jitter keeps walkers distinct; reused candidates get a larger one
    scale = np.where((np.arange(nwalkers) < good.size)[:, None], 1e-5, 1e-3)
    jitter = rng.normal(0.0, 1.0, best.shape) * scale * target.space.widths()
    space = target.space
    lo = np.array([space.priors[n].lo for n in space.free])
    hi = np.array([space.priors[n].hi for n in space.free])
    # a periodic parameter (M₀, Ω) wraps: clipped at its bound, walkers near it would all sit
    # on it, one value in that column, and emcee refuses such an ensemble
    start = np.clip(best + jitter, lo, hi)
    for j, name in enumerate(space.free):
        if space[name].periodic:
            a, b = space[name].domain
            start[:, j] = a + np.mod(best[:, j] + jitter[:, j] - a, b - a)
    # a jitter across a joint constraint (the limb-darkening triangle) would leave a walker at -inf,
    # where emcee's acceptance ratio is -inf - -inf: such walkers keep their candidate unjittered
    bad = ~np.isfinite(target(start))
    start[bad] = best[bad]
    return start


def _open_backend(path: PathLike, config: dict[str, Any], nwalkers: int, n_free: int,
                  restart: bool) -> RunBackend:
    p = os.fspath(path)
    if restart and os.path.exists(p):
        os.replace(p, p + ".bak")
        log.info("restart: kept the previous chain as %s.bak", p)
    if os.path.exists(p) and not existing_group(p):
        raise BackendMismatchError(f"{p}: expected an HDF5 chain file written by bayesmap; "
                                   "it is not an emcee HDF5 file (restart=True, or --restart, "
                                   "replaces it and keeps a .bak copy)")
    be = RunBackend(p)
    if be.initialized and be.iteration > 0:
        if not be.is_bayesmap():
            raise BackendMismatchError(f"{p}: expected a chain file written by bayesmap; "
                                       "it holds an emcee chain without bayesmap's configuration "
                                       "(written by plain emcee or an older bayesmap); "
                                       "restart=True, or --restart, starts afresh")
        # a run of an earlier layout compares in today's terms
        stored = upgrade_config(be.read_config() or {})
        # runs at T = 1 store no tempering: compare as 1, not as absent
        untempered = {"tempering": 1.0}
        diff = config_mismatch({**untempered, **stored}, {**untempered, **config})
        if diff:
            raise BackendMismatchError(f"{p}: cannot resume: the stored run differs in "
                                       + "; ".join(diff)
                                       + " (restart=True, or --restart, starts afresh and keeps "
                                         "a .bak copy)")
        if be.shape != (nwalkers, n_free):
            raise BackendMismatchError(f"{p}: expected {nwalkers} walkers x {n_free} parameters; "
                                       f"it holds {be.shape}")
    else:
        be.reset(nwalkers, n_free)
        be.write_config(config)
    return be


@contextmanager
def _deferred_interrupt() -> Iterator[list[bool]]:
    """Hold a Ctrl-C until the current step is saved (a second Ctrl-C interrupts at once).

    A KeyboardInterrupt raised inside the log-probability would make emcee print a
    traceback mid-step; deferring it to the step boundary gives a clean stop.  Outside
    the main thread signals cannot be handled, and nothing is deferred.
    """
    flag = [False]
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.getsignal(signal.SIGINT)
    # e.g. a background job: the caller asked for SIGINT to be ignored
    if previous is signal.SIG_IGN:
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        if flag[0]:
            raise KeyboardInterrupt
        flag[0] = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _periodic_columns(space: ParameterSpace) -> list[tuple[int, float, float]]:
    """(column of the free vector, lower end, upper end) of each free angle."""
    return [(space.free.index(p.name), float(p.domain[0]), float(p.domain[1]))
            for p in space.parameters if p.periodic and p.name in space.free]


def _wrap(coords: FloatArray, periodic: Sequence[tuple[int, float, float]]) -> None:
    """Angles of the walkers back into their domain, in place."""
    for j, lo, hi in periodic:
        coords[:, j] = lo + np.mod(coords[:, j] - lo, hi - lo)


def _run(sampler: emcee.EnsembleSampler, start: Any, steps: int, progress: bool,
         periodic: Sequence[tuple[int, float, float]] = ()) -> None:
    """``steps`` steps from ``start``, the walkers' angles wrapped after every step.

    The log probability is periodic in an angle, but emcee's moves are not: unwrapped, the
    walkers' spread in Ω grows geometrically (measured: |Ω| ~ 1e135 after 2,000 steps, then
    overflow), until the stored value no longer holds an angle.  Wrapping is a bijection of
    the circle that leaves the target unchanged, and the ensemble moves, symmetric on the
    line, stay symmetric on the circle, so the chain's stationary distribution is the same;
    the stored step is the one before its wrap (within a step's move of the domain).
    """
    first = start if isinstance(start, emcee.State) else emcee.State(np.array(start, dtype=float))
    _wrap(first.coords, periodic)
    with _deferred_interrupt() as interrupted:
        for state in sampler.sample(first, iterations=steps, progress=progress, store=True):
            _wrap(state.coords, periodic)  # the generator steps on from this very state
            if interrupted[0]:
                raise KeyboardInterrupt


def integrated_times(chain: FloatArray, space: ParameterSpace) -> FloatArray:
    """emcee's integrated autocorrelation time of each free parameter (steps); an angle's is the
    larger of those of its cosine and sine, so that crossing the seam is not a jump."""
    columns, owner = [], []
    periodic = {j: (lo, hi) for j, lo, hi in _periodic_columns(space)}
    for j in range(chain.shape[-1]):
        if j in periodic:
            lo, hi = periodic[j]
            phase = 2 * np.pi * (chain[..., j] - lo) / (hi - lo)
            columns += [np.cos(phase), np.sin(phase)]
            owner += [j, j]
        else:
            columns.append(chain[..., j])
            owner.append(j)
    with np.errstate(invalid="ignore", divide="ignore"):  # a walker-constant chain has no τ
        tau = np.asarray(emcee.autocorr.integrated_time(np.stack(columns, axis=-1), tol=0,
                                                        quiet=True))
    tau = np.where(np.isfinite(tau), tau, np.inf)
    return np.array([max(t for t, o in zip(tau, owner) if o == j)
                     for j in range(chain.shape[-1])])


def sample(model: SurfaceModel, nwalkers: int = 32, nsteps: int = 2000, seed: int = 0,
           progress: bool = True, *, priors: Mapping[str, Prior] | None = None,
           fixed: Mapping[str, float | None] | None = None,
           bounds: Mapping[str, tuple[float, float]] | None = None, backend: PathLike | None = None,
           restart: bool = False, burn: int | None = None, moves: Any = None,
           tempering: float = DEFAULT_TEMPERING) -> SampleResult:
    """Sample the model's parameters with emcee, the map marginalised analytically.

    Parameters
    ----------
    model : SurfaceModel
    nwalkers : int
        At least :func:`min_walkers` for the moves (8 for the default moves with ≤ 4
        free parameters).
    nsteps : int
        Total number of steps (with a backend: the total the file should hold).
    seed : int
        Seeds independent streams for the starting points and emcee's random state.
    progress : bool
        emcee's progress bar.
    priors : dict, optional
        ``{name: Prior}``, e.g. ``{"kappa": bm.Uniform(0, 8)}``; such a parameter is sampled.
    fixed : dict, optional
        ``{name: value}`` merged into the default ``{"gamma": 1.0}``; ``None`` frees a
        parameter.  ``lam`` may be given instead of ``log10_lam``.
    bounds : dict, optional
        ``{name: (lo, hi)}`` truncating a prior.
    backend : path, optional
        HDF5 chain file; an existing one with the same configuration is resumed.
    restart : bool
        Start afresh even if ``backend`` holds a chain (kept as ``<backend>.bak``).
    burn : int, optional
        Steps discarded in summaries (default ``nsteps // 4``).
    moves : emcee moves, optional
        Default: differential evolution (80%) and its snooker variant (20%), which on
        this posterior gives autocorrelation times about 2.5x shorter than emcee's
        stretch move (measured: τ ≈ 12-15 vs 30-40 steps for the L = 10 joint fit).
    tempering : float
        T >= 1: the marginal likelihood enters the posterior of the parameters as
        p(y | β, λ, κ, ...)^(1/T) (module notes); the map given the parameters stays
        exact.  T = 1 is the exact posterior, right when the star is a GMRF draw
        (simulation-based calibration uses it).  The default :data:`DEFAULT_TEMPERING`
        is calibrated on galleries of spotted stars.

    Returns
    -------
    SampleResult

    Raises
    ------
    ValueError
        Bad counts or priors; :class:`BackendMismatchError` for a chain file that this
        run cannot continue.

    Warns
    -----
    ShortChainWarning
        When the kept chain is shorter than 50 autocorrelation times.
    """
    if not isinstance(model, SurfaceModel):
        raise TypeError(f"expected a SurfaceModel; got {type(model).__name__}")
    space = ParameterSpace.create(model.parameters, priors=priors, fixed=fixed, bounds=bounds)
    if "period" in space.free:
        lo, hi = space.priors["period"].sample_quantiles((1e-3, 1 - 1e-3))
        if not lo <= model.period <= hi:
            warnings.warn(f"the model's period {model.period:g} lies outside the central 99.8% "
                          f"[{lo:.6g}, {hi:.6g}] of the period prior {space.priors['period']}: "
                          "build the model at the prior's centre (CLI --period), the reference "
                          "of the fast frequency sums", UserWarning, stacklevel=2)
    nwalkers = _validate.degree(nwalkers, "nwalkers")
    nsteps = _validate.degree(nsteps, "nsteps")
    seed = _validate.degree(seed, "seed")
    moves = _default_moves() if moves is None else moves
    need = min_walkers(moves, space.n_free)
    if nwalkers < need:
        raise ValueError(f"expected nwalkers >= {need} for {space.n_free} free parameter(s) "
                         f"{space.free} with the moves {_describe_moves(moves)}; got {nwalkers}")
    if nsteps < 1:
        raise ValueError(f"expected nsteps >= 1; got {nsteps}")
    burn = nsteps // 4 if burn is None else _validate.degree(burn, "burn")
    if burn >= nsteps:
        raise ValueError(f"expected burn < nsteps={nsteps}; got {burn}")
    tempering = _validate.finite_scalar(tempering, "tempering")
    if not 1.0 <= tempering <= MAX_TEMPERING:
        raise ValueError(f"expected tempering T in [1, {MAX_TEMPERING:g}] "
                         f"(1: the exact posterior); got {tempering}")
    target = _Target(model, space, tempering)
    moves_text = _describe_moves(moves)
    be = None
    done = 0
    if backend is not None:
        be = _open_backend(backend, run_config(model, space, seed, nwalkers, moves_text, tempering),
                           nwalkers, space.n_free, restart)
        done = be.iteration
        if done:
            warnings.warn(f"resuming the chain in {os.fspath(backend)} at step {done} of {nsteps} "
                          "(restart=True, or --restart, starts afresh and keeps it as a .bak)",
                          ResumeWarning, stacklevel=2)
    sampler = emcee.EnsembleSampler(nwalkers, space.n_free, target, vectorize=True, backend=be,
                                    moves=moves)
    try:
        with small_matrix_blas():
            if done == 0:
                sampler.random_state = _random.legacy_state(seed, "emcee")
                p0 = _initial_state(target, nwalkers,
                                    np.random.default_rng(_random.stream(seed, "start")))
                _run(sampler, p0, nsteps, progress, _periodic_columns(space))
            elif done < nsteps:
                _run(sampler, sampler.get_last_sample(), nsteps - done, progress,
                     _periodic_columns(space))
    except KeyboardInterrupt as exc:
        if backend is not None and be is not None:
            exc.add_note(f"bayesmap: the {be.iteration} steps so far are in "
                         f"{os.fspath(backend)}; call sample() again with the same backend and "
                         "settings to resume")
        raise
    chain = np.array(sampler.get_chain()[:nsteps])
    # the stored steps precede their wrap: within a move or two of the domain
    _wrap(chain.reshape(-1, chain.shape[-1]), _periodic_columns(space))
    log_prob = sampler.get_log_prob()[:nsteps]
    tau_arr = integrated_times(np.asarray(chain[burn:]), space)
    tau = {name: float(t) for name, t in zip(space.free, tau_arr)}
    kept = nsteps - burn
    if kept < 50 * max(tau_arr):
        warnings.warn(
            f"the chain after burn-in ({kept} steps) is shorter than 50 autocorrelation times "
            f"(max tau = {max(tau_arr):.1f}); run longer before trusting the intervals",
            ShortChainWarning, stacklevel=2)
    acc = np.asarray(sampler.backend.accepted, dtype=float) / max(sampler.backend.iteration, 1)
    return SampleResult(model, space, np.asarray(chain), np.asarray(log_prob), acc, tau, seed,
                        nsteps, burn, moves=moves_text, tempering=tempering)
