r"""The exact photocentre (X, Y)/F by relinearisation about the mean flux.

A star is seen at its photocentre (``shared/CONVENTIONS.md``, "Observables"),

.. math:: x_k = \frac{X(t_k)}{F(t_k)}
          = \frac{\mathbf a_X(t_k)^T\mathbf a}{\mathbf a_F(t_k)^T\mathbf a},

which is not linear in the map **a**.  :class:`bayesmap.SurfaceModel` fits the first
moments X, i.e. it takes F = 1; the error is ≈ 1 − F, the spot's flux deficit (~6% of the
signal for a 30% R★ spot of contrast 0.7), and it biases β and the map once that is above
the noise (the table of the docs' photocentre-bias study, from ``examples/i_photocentre_bias.py``).

**Relinearisation.**  With a reference flux :math:`\bar F_k` the model

.. math:: x_k = \mathbf a_X(t_k)^T\mathbf a\,/\,\bar F_k

is linear in **a** again: each astrometric channel's projection row (weights of X, Y, F)
is divided by :math:`\bar F_k`, the noise is untouched, and the marginal likelihood
stays exact given :math:`\bar F`.  :func:`relinearize` takes :math:`\bar F` from the
flux of the conditional-posterior mean map at the MAP parameters (:func:`map_parameters`)
and iterates: refit, recompute :math:`\bar F` with the relinearised model, until it
changes by less than ``tol``.  The error left is second order, in
:math:`(F - \bar F)/F` times the signal.

Without photometry :math:`\bar F` comes from the astrometry-only posterior mean, whose
flux the astrometry constrains poorly: it sees no l = 0 term (so :func:`mean_flux` puts a
unit photosphere there, a_00 = √(4π)), and of l ≥ 1 only the part that moves the
photocentre.  The correction is then partial and only as good as that guess; a warning
says so.  (Exact (X, Y)/F is also blind to the map's overall scale, which F = 1 fixes.)

**Radial velocities** are a ratio to F too, :math:`\mathrm{RV} = (1000 v_{eq}\cos\beta X -
\delta V_c F_\mu)/F` (:mod:`bayesmap.model.radial`): their rows are divided by the same F̄.

**Why not multiply by the photometry?**  ``x · f`` with simultaneous photometry f is
≈ X, but (i) it needs photometry at every astrometric epoch (Gaia's CCD transits and a
light curve are not simultaneous), (ii) its noise :math:`\sigma_x^2 f^2 + x^2\sigma_f^2`
is correlated with the flux channel, which the model's diagonal noise cannot hold, and
(iii) along-scan data hold the star's motion too: multiplying w by f puts photometric
noise on the parallax and proper-motion columns (20 mas × 1e-3 = 20 µas, far above a
µas spot signal).  Relinearisation divides only the map's rows.  The numbers are in the
the docs' table.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import optimize

from bayesmap.data.channels import Channel
from bayesmap.forward.design import design_matrix
from bayesmap.model.parameters import ParameterSpace
from bayesmap.model.surface import SurfaceModel
from bayesmap.util import seeds as _random
from bayesmap.util.types import FloatArray

__all__ = ["RelinearizedModel", "astrometric_channels", "divide_by_flux", "map_parameters",
           "mean_flux", "relinearize"]


class RelinearizedModel(SurfaceModel):
    """A :class:`~bayesmap.SurfaceModel` whose astrometric rows are divided by a reference flux F̄.

    Build it with :func:`relinearize`.  The channels carry the divided projections, so the
    model is an ordinary linear-Gaussian one; ``photocentre`` records how it was made
    (``mode``, ``iterations``, ``reference`` parameters, ``flux_change`` and the per-channel
    ``mean_flux`` F̄, ``None`` for channels left alone).  :meth:`config` keeps that record,
    and :meth:`from_config` (a run file) gives the same model back.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.photocentre: dict[str, Any] = {"mode": "linear"}  # set by from_config

    def config(self) -> dict[str, Any]:
        """The model's record for a run file: the linear model's and the mean flux."""
        return {**super().config(), "photocentre": self.photocentre}

    @classmethod
    def from_config(cls, config: Mapping[str, Any], channels: Sequence[Channel],
                    nuisance_columns: FloatArray | None = None) -> SurfaceModel:
        """The model a run file's record describes (:meth:`config`)."""
        model = super().from_config(config, channels, nuisance_columns)
        record = config.get("photocentre")
        if not isinstance(record, Mapping) or record.get("mode") != "exact":
            raise ValueError("expected a 'photocentre' record with mode 'exact' in a "
                             f"relinearised model's config; got {record!r}")
        flux = record.get("mean_flux")
        if not isinstance(flux, list) or len(flux) != len(channels) or any(
                f is not None and len(f) != c.size for f, c in zip(flux, channels)):
            raise ValueError("expected the record's mean_flux to hold one list per channel "
                             "(None for the ones left alone), each of the channel's length")
        assert isinstance(model, RelinearizedModel)
        model.photocentre = dict(record)
        return model

    def linear_channels(self) -> tuple[Channel, ...]:
        """The channels before the division by F̄ (its projections multiplied back)."""
        out = []
        for c, f in zip(self.channels,
                        self.photocentre.get("mean_flux") or [None] * len(self.channels)):
            out.append(c if f is None else _scaled(c, np.asarray(f, dtype=float)))
        return tuple(out)


def astrometric_channels(model: SurfaceModel) -> list[int]:
    """Indices of the channels that observe a ratio to the flux: the photocentre (X, Y)/F and
    the RV (its X and F_μ weights over F), as their kinds declare
    (:attr:`~bayesmap.model.kinds.ChannelKind.ratio`); for a general ``moments`` channel, X/Y
    weights and no F weight.

    Raises ``ValueError`` for a ``moments`` channel that mixes position and flux (its
    division by F̄ would not be defined).
    """
    out = []
    for i, (c, kind) in enumerate(zip(model.channels, model.kinds)):
        if kind.ratio is not None:
            if kind.ratio:
                out.append(i)
            continue
        pos = np.any(c.projection[:, :2] != 0)
        if pos and np.any(c.projection[:, 2] != 0):
            raise ValueError("expected each channel to observe positions or flux, not both; "
                             f"channel {c.name!r} mixes them, and its photocentre division is "
                             "undefined")
        if pos:
            out.append(i)
    return out


def _scaled(c: Channel, factor: FloatArray) -> Channel:
    return Channel.create(c.name, c.times, c.values, c.sigma, c.projection * factor[:, None],
                          frame=c.frame, kind=c.kind)


def _checked_flux(flux: Any, c: Channel) -> FloatArray:
    f = np.asarray(flux, dtype=float)
    if f.shape != (c.size,):
        raise ValueError(f"expected a mean flux of shape ({c.size},) for channel {c.name!r}; "
                         f"got {f.shape}")
    bad = np.flatnonzero(~(np.isfinite(f) & (f > 0)))
    if bad.size:
        k = int(bad[0])
        raise ValueError("expected a finite mean flux F > 0 at every epoch of channel "
                         f"{c.name!r}; got {float(f[k])!r} at epoch {k}: the photocentre "
                         "(X, Y)/F is undefined there")
    return f


def mean_flux(model: SurfaceModel, params: Mapping[str, float], times: Any) -> FloatArray:
    """F̄(t) = A_F(β, t) ā: the flux of the conditional-posterior mean map ā at ``params``.

    ``params`` are model arguments by name (``beta``, ``lam``, ``gamma``, ``kappa`` and, as
    the model has them, ``position_angle``, ``angular_radius``, ``period``, ``u1``, ``u2``),
    as :func:`map_parameters` returns them; F̄ is evaluated at that period and limb darkening.
    ``times`` in the model's time unit; returns shape (N,).

    Without photometry the l = 0 coefficient is unconstrained (astrometry does not see it)
    and its posterior mean is the prior's, 0, which would give F̄ ≈ 0.  It is then set to
    √(4π), a unit-intensity photosphere (F = 1 unspotted), so F̄ = 1 + the flux of the
    l ≥ 1 part of the mean map.  The spot's own l = 0 deficit is missed: the correction is
    then partial (about the part of the deficit that varies with phase).
    """
    post = model.posterior(**{k: float(v) for k, v in params.items()})
    mean = np.array(post.mean)
    if "flux" not in model.used_channels:
        mean[0] = np.sqrt(4 * np.pi)
    P = float(params.get("period", model.period))
    law = [float(params[f"u{k + 1}"]) if f"u{k + 1}" in params
           else float((model.limb_darkening or ())[k])
           for k in range(model.n_limb)]
    A = design_matrix(model.L, float(params["beta"]), times, P, model.t0, "photometry",
                      limb_darkening=law)
    return np.asarray(A @ mean)


def map_parameters(model: SurfaceModel, *, priors: Mapping[str, Any] | None = None,
                   fixed: Mapping[str, float | None] | None = None,
                   rng: np.random.Generator | int = 0,
                   n_draws: int = 1000, n_starts: int = 3) -> dict[str, float]:
    """The maximum of prior × evidence over the free parameters: the fast path of a fit.

    The best of ``n_draws`` prior draws (the run's priors and fixed values, as
    :func:`bayesmap.sample` takes them) seed ``n_starts`` Nelder–Mead searches; the best end
    point is returned as model arguments by name (``lam``, not ``log10_lam``).
    """
    space = ParameterSpace.create(model.parameters, priors=priors, fixed=fixed)
    gen = _random.generator(rng)

    def logp(theta: FloatArray) -> FloatArray:
        named = space.unpack(theta)
        lp = space.log_prior(named)
        ok = np.isfinite(lp)
        out = np.full(lp.shape, -np.inf)
        if ok.any():
            ev = np.asarray(
                model.log_evidence(**space.arguments({k: v[ok] for k, v in named.items()})),
                dtype=float)
            out[ok] = lp[ok] + np.where(np.isnan(ev), -np.inf, ev)
        return out

    cand = space.draw(gen, int(n_draws))
    lp = np.concatenate([logp(chunk)
                         for chunk in np.array_split(cand, max(1, cand.shape[0] // 256))])
    if not np.isfinite(lp).any():
        raise ValueError("could not find parameters with finite probability; "
                         "check the data and priors")
    best_x, best_v = cand[int(np.argmax(lp))], float(np.max(lp))
    for i in np.argsort(-lp)[: int(n_starts)]:
        res = optimize.minimize(lambda x: -float(logp(x)[0]), cand[i], method="Nelder-Mead",
                                options={"xatol": 1e-6, "fatol": 1e-8, "maxiter": 4000})
        if np.isfinite(res.fun) and -res.fun > best_v:
            best_x, best_v = res.x, -float(res.fun)
    args = space.arguments(space.unpack(best_x))
    return {k: float(np.asarray(v).ravel()[0]) for k, v in args.items()}


def divide_by_flux(model: SurfaceModel, flux: Sequence[Any], *,
                   record: Mapping[str, Any] | None = None) -> RelinearizedModel:
    """``model`` with each astrometric channel's projection rows divided by a reference flux F̄.

    ``flux`` holds one entry per channel of ``model`` (in ``model.channels`` order): an
    array of the channel's length, finite and > 0, for each astrometric channel
    (:func:`astrometric_channels`), and ``None`` for the others.  ``record`` adds to the
    result's ``photocentre`` record.  Everything else (σ, nuisances, priors, Ω, θ★) is kept.

    Raises
    ------
    ValueError
        A flux of the wrong length, not finite or ≤ 0; a flux given for a photometric
        channel or missing for an astrometric one.
    """
    base = model.linear_channels() if isinstance(model, RelinearizedModel) else model.channels
    which = set(astrometric_channels(model))
    if len(flux) != len(base):
        raise ValueError(f"expected one flux entry per channel ({len(base)}: "
                         f"{[c.name for c in base]}); got {len(flux)}")
    checked: list[FloatArray | None] = []
    for i, (c, f) in enumerate(zip(base, flux)):
        if (f is None) == (i in which):
            what = "an array of mean fluxes" if i in which else "None (it is not astrometric)"
            raise ValueError(f"expected {what} for channel {i} ({c.name!r}); got "
                             f"{'None' if f is None else 'an array'}")
        checked.append(None if f is None else _checked_flux(f, c))
    chans = [c if f is None else _scaled(c, 1.0 / f) for c, f in zip(base, checked)]
    rec = {"mode": "exact", **(record or {}),
           "mean_flux": [None if f is None else [float(v) for v in f] for f in checked]}
    out = RelinearizedModel.from_config({**model.config(), "photocentre": rec}, chans,
                                        model.nuisances.columns)
    assert isinstance(out, RelinearizedModel)
    return out


def relinearize(model: SurfaceModel, params: Mapping[str, float] | None = None, *,
                iterations: int = 3, tol: float = 1e-5, refit: bool = True,
                priors: Mapping[str, Any] | None = None,
                fixed: Mapping[str, float | None] | None = None, rng: np.random.Generator | int = 0
                ) -> RelinearizedModel:
    r"""The model of the exact photocentre (X, Y)/F, linear about the mean flux F̄.

    Each iteration: parameters θ (``params``, or :func:`map_parameters` of the current
    model), the flux F̄ of the current model's conditional-posterior mean map at θ at every
    astrometric epoch (:func:`mean_flux`), and a new model whose astrometric projection rows
    are those of ``model`` divided by F̄ (2-D astrometry and along-scan channels alike; the
    nuisance columns are left alone: the star's motion moves the whole disc).  It stops
    after ``iterations``, or once F̄ changes by less than ``tol`` (max relative).

    .. math:: \log p(\mathbf y\mid\theta, \bar F)
              = \log N(\mathbf y; 0, D + A_{\bar F}\Sigma A_{\bar F}^T),
              \qquad (A_{\bar F})_k = (A)_k / \bar F_k \ \text{(astrometric rows)}.

    Parameters
    ----------
    model : SurfaceModel
        The linear model (a :class:`RelinearizedModel` is relinearised from its
        :meth:`~RelinearizedModel.linear_channels`).
    params : mapping, optional
        Fixed parameters to relinearise about (model arguments by name); with ``refit``
        (the default) they only start the first iteration, later ones refit.
    iterations : int
        At most this many (≥ 1).  Two or three suffice: the error in F̄ falls by the
        (small) nonlinearity each time.
    tol : float
        Stop when :math:`\max|\Delta\bar F/\bar F|` < tol.
    refit : bool
        Refit the parameters in every iteration (after the first when ``params`` is given).
    priors, fixed, rng
        Passed to :func:`map_parameters`.

    Returns
    -------
    RelinearizedModel
        Its ``photocentre`` record holds the parameters of the last iteration
        (``reference``), the iterations run and the last relative change of F̄.

    Raises
    ------
    ValueError
        No astrometric channel, a channel mixing positions and flux, ``iterations < 1``,
        or a mean flux that is not finite and positive at some epoch.
    """
    n_it = int(iterations)
    if n_it < 1 or n_it != iterations:
        raise ValueError(f"expected iterations >= 1 (an integer); got {iterations!r}")
    which = astrometric_channels(model)
    if not which:
        raise ValueError("expected a model with astrometry (2-D or along-scan) or RVs; "
                         "it has only photometry, which the division by F does not affect")
    if "flux" not in model.used_channels:
        warnings.warn("relinearising without photometry: the mean flux comes from the "
                      "astrometry-only posterior, which constrains the flux poorly; "
                      "the correction is only as good as that guess",
                      UserWarning, stacklevel=2)
    current: SurfaceModel = model  # a relinearised model's mean map is the better first F̄
    theta = None if params is None else dict(params)
    prev: FloatArray | None = None
    change = np.inf
    out: RelinearizedModel | None = None
    for it in range(n_it):
        if theta is None or (refit and it > 0):
            theta = map_parameters(current, priors=priors, fixed=fixed, rng=rng)
        flux: list[FloatArray | None] = [None] * len(model.channels)
        for i in which:
            flux[i] = _checked_flux(mean_flux(current, theta, model.channels[i].times),
                                    model.channels[i])
        stacked = np.concatenate([f for f in flux if f is not None])
        if prev is not None:
            change = float(np.max(np.abs(stacked - prev) / stacked))
        prev = stacked
        out = divide_by_flux(model, flux,
                             record={"iterations": it + 1, "reference": theta,
                                     "flux_change": None if not np.isfinite(change) else change})
        current = out
        if change < tol:
            break
    assert out is not None
    if n_it > 1 and not change < tol:
        warnings.warn(f"relinearisation stopped after {n_it} iterations with F̄ still changing "
                      f"by {change:.1e} (tol {tol:g}): the reference point moves between refits "
                      "(e.g. sampled limb darkening on a prior edge); raise iterations, or fix "
                      "the parameters that move", UserWarning, stacklevel=2)
    return out
