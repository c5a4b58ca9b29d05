r"""Named parameters: each sampled quantity declared once, with its prior and bounds.

Every sampled quantity has one name (``shared/CONVENTIONS.md``, "Named parameters"),
used by the model, the sampler, InferenceData, summaries, plots, the report and the CLI.
A :class:`Parameter` declares that name with

* ``domain`` — the hard physical bounds (β in [−π/2, π/2], γ > 0, ...); every prior is
  truncated to it, so a user's ``Normal`` on β cannot leave the sphere;
* ``prior`` — the default prior, a :class:`Prior` object;
* ``argument`` and ``to_argument`` — the model argument it feeds (``log10_lam`` is
  sampled, the model takes ``lam = 10**log10_lam``);
* ``derived`` — quantities reported alongside it (``inc_deg`` from β, ``lam``);
* labels for plots and reports.

A model declares the parameters it uses (:attr:`bayesmap.SurfaceModel.parameters`); a
:class:`ParameterSpace` combines them with the user's priors and fixed values, and
:meth:`ParameterSpace.unpack` is the one place where emcee's free vector becomes names.
Adding a parameter is one :class:`Parameter` plus the model code that uses it.

Priors are normalised on their support; a prior truncated by the domain or by bounds is
renormalised only up to a constant, which MCMC does not need.  Draws from a truncated
prior are exact (inverse CDF).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bayesmap.model.distributions import Cosine, LogUniform, Normal, Prior, Uniform, prior_from_dict
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = [
    "PARAMETERS",
    "Cosine",
    "Derived",
    "LogUniform",
    "Normal",
    "Parameter",
    "ParameterSpace",
    "Prior",
    "Uniform",
    "prior_from_dict",
]


# ------------------------------------------------------------------------------ declarations
@dataclass(frozen=True)
class Derived:
    """A quantity computed from one parameter and reported with it (e.g. ``inc_deg``)."""

    name: str
    func: Callable[[FloatArray], FloatArray]
    text: str


def _identity(x: FloatArray) -> FloatArray:
    """The identity: a parameter sampled as its own model argument."""
    return x


def _pow10(x: FloatArray) -> FloatArray:
    return np.power(10.0, x)


@dataclass(frozen=True)
class Parameter:
    """One sampled quantity.

    Attributes
    ----------
    name : str
        The name everywhere (API, InferenceData, reports).
    prior : Prior
        Default prior (truncated to ``domain``).
    domain : (float, float)
        Hard bounds of the physically meaningful values.
    label : str
        Matplotlib (TeX) label.
    text : str
        Plain-text label with unit, for tables.
    argument : str, optional
        The model argument fed by this parameter (default: ``name``).
    to_argument, from_argument : callable
        Map between the sampled value and the model argument (``10**x`` and ``log10``).
    derived : tuple of Derived
        Quantities reported with this parameter.
    fixed : float or None
        Default fixed value (the parameter is not sampled unless freed).
    open_bounds : (bool, bool)
        Whether each end of ``domain`` is excluded.
    periodic : bool
        An angle: sampled values are wrapped into ``domain`` (which must be finite), so
        walkers cross the seam instead of meeting a wall.
    requires_prior : bool
        Freeing it needs a prior from the user (the period: a periodogram's Gaussian, or a
        log-uniform range); the declared ``prior`` is not used as a default.
    """

    name: str
    prior: Prior
    domain: tuple[float, float]
    label: str
    text: str
    argument: str = ""
    to_argument: Callable[[FloatArray], FloatArray] = _identity
    from_argument: Callable[[FloatArray], FloatArray] = _identity
    derived: tuple[Derived, ...] = ()
    fixed: float | None = None
    open_bounds: tuple[bool, bool] = field(default=(False, False))
    periodic: bool = False
    requires_prior: bool = False

    def __post_init__(self) -> None:
        if not self.argument:
            object.__setattr__(self, "argument", self.name)

    def in_domain(self, x: FloatArray) -> FloatArray:
        """Whether each value lies in the parameter's domain (open or closed bounds)."""
        lo, hi = self.domain
        ok_lo = x > lo if self.open_bounds[0] else x >= lo
        ok_hi = x < hi if self.open_bounds[1] else x <= hi
        return np.asarray(ok_lo & ok_hi & np.isfinite(x))


def _inc_deg(beta: FloatArray) -> FloatArray:
    return 90.0 - np.degrees(beta)


PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("beta", Cosine(0.0, np.pi / 2), (-np.pi / 2, np.pi / 2), r"$\beta$ [rad]", "β [rad]",
              derived=(Derived("inc_deg", _inc_deg, "inclination i = 90° − β [deg]"),)),
    Parameter("log10_lam", Uniform(-4.0, 12.0), (-np.inf, np.inf), r"$\log_{10}\lambda$", "log₁₀ λ",
              argument="lam", to_argument=_pow10, from_argument=np.log10,
              derived=(Derived("lam", _pow10, "λ"),)),
    Parameter("gamma", Uniform(0.5, 20.0), (0.0, np.inf), r"$\gamma$", "γ", fixed=1.0,
              open_bounds=(True, False)),
    Parameter("kappa", Uniform(-1.0, 8.0), (-np.inf, np.inf), r"$\kappa$", "κ"),
    Parameter("angular_radius", LogUniform(1e-4, 1e2), (0.0, np.inf), r"$\theta_\star$ [mas]",
              "angular radius θ★ [mas]", open_bounds=(True, False)),
    Parameter("position_angle", Uniform(0.0, 2 * np.pi), (0.0, 2 * np.pi), r"$\Omega$ [rad]",
              "position angle Ω of the spin axis [rad]", open_bounds=(False, True), periodic=True,
              derived=(Derived("position_angle_deg", np.degrees, "position angle Ω [deg]"),)),
    # the model sets the period's fixed value; freeing it needs the user's prior (requires_prior)
    Parameter("period", LogUniform(1e-3, 1e4), (0.0, np.inf), r"$P$",
              "rotation period P (units of time)", open_bounds=(True, False), requires_prior=True),
    # limb darkening: the box of the quadratic law's physical triangle (Kipping 2013), which the
    # model imposes on (u1, u2) jointly: u1 >= 0, u1 + u2 <= 1, u1 + 2 u2 >= 0
    Parameter("u1", Uniform(0.0, 2.0), (0.0, 2.0), r"$u_1$", "limb darkening u₁"),
    Parameter("u2", Uniform(-1.0, 1.0), (-1.0, 1.0), r"$u_2$", "limb darkening u₂"),
)}
"""The standard declarations, by name (``shared/CONVENTIONS.md``)."""


# what a model needs for a standard parameter it does not have (for error messages)
_NEEDS = {"u1": "a limb-darkening law: SurfaceModel(limb_darkening=...), CLI --limb-darkening",
          "u2": "a quadratic limb-darkening law: SurfaceModel(limb_darkening=...), "
                "CLI --limb-darkening",
          "position_angle": "sky-frame data (along-scan, Gaia) or sky_orientation=True",
          "angular_radius": "astrometry in angles: SurfaceModel(angular_radius=...), "
                            "CLI --angular-radius"}


# ------------------------------------------------------------------------------ the space
def _as_prior(name: str, p: Any) -> Prior:
    if isinstance(p, Prior):
        return p
    raise TypeError(f"expected the prior of {name!r} to be a bayesmap prior "
                    f"(Uniform, LogUniform, Normal, Cosine); got {type(p).__name__}")


@dataclass(frozen=True)
class ParameterSpace:
    """The model's parameters with their priors, which are free and which fixed.

    Build it with :meth:`create`.  ``unpack`` maps a (K, n_free) array of free values to
    ``{name: (K,) array}`` for every parameter, fixed ones broadcast; ``arguments`` turns
    that into the model's keyword arguments.
    """

    parameters: tuple[Parameter, ...]
    free: tuple[str, ...]
    fixed: Mapping[str, float]
    priors: Mapping[str, Prior]

    @classmethod
    def create(cls, parameters: Sequence[Parameter], *, priors: Mapping[str, Any] | None = None,
               fixed: Mapping[str, float | None] | None = None,
               bounds: Mapping[str, tuple[float, float]] | None = None,
               allow_empty: bool = False) -> ParameterSpace:
        """Combine declarations with user choices.

        ``fixed`` is merged into the declarations' defaults (``None`` frees one); a
        parameter may be fixed by its model argument too (``{"lam": 1e3}``).  A parameter
        given a prior is sampled.  ``bounds`` truncates a prior.  Raises ``ValueError``
        for an unknown name, a value outside the domain, or a parameter both fixed and
        given a prior, and for a space with nothing free unless ``allow_empty`` (an evidence
        at fixed values, :func:`bayesmap.inference.nested.nested_evidence`).
        """
        params = tuple(parameters)
        by_name = {p.name: p for p in params}
        by_arg = {p.argument: p for p in params}
        known = sorted(by_name)

        def lookup(name: str, what: str) -> Parameter:
            if name in by_name:
                return by_name[name]
            if name in by_arg:
                return by_arg[name]
            hint = _NEEDS.get(name, "")
            if name.startswith(("noise_scale_", "excess_noise_")):
                option = "--noise-scale" if name.startswith("noise") else "--excess-noise"
                hint = (f"a noise model: SurfaceModel({name.rsplit('_', 2)[0]}=...), "
                        f"CLI {option}")
            raise ValueError(f"expected {what} among the model's parameters {known}; got {name!r}"
                             + (f" ({name} needs {hint})" if hint else ""))

        fx: dict[str, float] = {p.name: p.fixed for p in params if p.fixed is not None}
        user_priors: dict[str, Prior] = {}
        for key, value in (priors or {}).items():
            p = lookup(key, "priors")
            if key != p.name:
                raise ValueError(f"expected a prior on {p.name!r}, the sampled parameter "
                                 f"({p.argument} is derived from it); got one on {key!r}: "
                                 "e.g. LogUniform(a, b) on lam is "
                                 "Uniform(log10 a, log10 b) on log10_lam")
            user_priors[p.name] = _as_prior(key, value)
        for name in user_priors:
            fx.pop(name, None)
        seen: dict[str, str] = {}
        for key, value in (fixed or {}).items():
            p = lookup(key, "fixed parameters")
            if p.name in seen:
                raise ValueError(f"expected {p.name!r} fixed once; "
                                 f"got both {seen[p.name]!r} and {key!r}")
            seen[p.name] = key
            if value is None:
                fx.pop(p.name, None)
                continue
            if p.name in user_priors:
                raise ValueError(f"expected {p.name!r} either fixed or given a prior; got both")
            v = _validate.finite_scalar(value, f"fixed {key}")
            if key != p.name:  # given as the model argument
                with np.errstate(invalid="ignore", divide="ignore"):
                    converted = float(p.from_argument(np.asarray(v)))
                if not np.isfinite(converted):
                    raise ValueError(f"expected fixed {key} inside its domain (e.g. lam > 0); "
                                     f"got {v}")
                v = converted
            if not bool(p.in_domain(np.asarray(v))):
                lo, hi = p.domain
                span = (f"{'(' if p.open_bounds[0] else '['}{lo:g}, "
                        f"{hi:g}{')' if p.open_bounds[1] else ']'}")
                raise ValueError(f"expected fixed {p.name} in {span} ({p.text}); got {v}")
            fx[p.name] = v
        pri: dict[str, Prior] = {}
        for p in params:
            if p.name in fx:
                continue
            if p.requires_prior and p.name not in user_priors:
                raise ValueError(f"expected a prior for the free parameter {p.name!r} "
                                 f"({p.text}), e.g. priors={{{p.name!r}: bm.Normal(mu, sd)}} "
                                 "or bm.LogUniform(lo, hi); got none")
            prior = user_priors.get(p.name, p.prior)
            # an angle's prior wraps instead
            try:
                pri[p.name] = prior if p.periodic else prior.truncate(*p.domain)
            except ValueError as exc:
                raise ValueError(f"expected the prior of {p.name!r} ({p.text}) to overlap its "
                                 f"domain {p.domain}; got {prior} ({exc})") from exc
        for key, bd in (bounds or {}).items():
            p = lookup(key, "bounds")
            if p.name not in pri:
                continue  # a fixed parameter's bounds do not matter
            try:
                pair = tuple(bd)
            except TypeError:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper); "
                                 f"got {bd!r}") from None
            if len(pair) != 2:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper); got {bd!r}")
            lo, hi = (_validate.finite_scalar(v, f"bound of {key}") for v in pair)
            # bounds of the model argument (lam): map them to the sampled parameter
            if key != p.name:
                with np.errstate(invalid="ignore", divide="ignore"):
                    lo, hi = (float(p.from_argument(np.asarray(v))) for v in (lo, hi))
                if not (np.isfinite(lo) and np.isfinite(hi)):
                    raise ValueError(f"expected bounds of {key} inside its domain (e.g. lam > 0); "
                                     f"got {bd!r}")
            if not lo < hi:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper) with "
                                 f"lower < upper; got {bd!r}")
            if lo < p.domain[0] or hi > p.domain[1] or (p.open_bounds[0] and lo <= p.domain[0]):
                raise ValueError(f"expected bounds of {p.name} inside its domain {p.domain}; "
                                 f"got ({lo}, {hi})")
            pri[p.name] = pri[p.name].truncate(lo, hi)
        free = tuple(p.name for p in params if p.name in pri)
        if not free and not allow_empty:
            raise ValueError("expected at least one free parameter; every parameter was fixed")
        return cls(params, free, dict(fx), pri)

    # ---------------------------------------------------------------- lookups
    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter's name, in order."""
        return tuple(p.name for p in self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def n_free(self) -> int:
        """Number of free (sampled) parameters."""
        return len(self.free)

    # ---------------------------------------------------------------- the one mapping
    def unpack(self, theta: Any) -> dict[str, FloatArray]:
        """emcee's free vector(s), shape (K, n_free) or (n_free,), to ``{name: (K,)}`` for every
        parameter."""
        th = np.atleast_2d(np.asarray(theta, dtype=float))
        if th.shape[-1] != self.n_free:
            raise ValueError(f"expected {self.n_free} free values {self.free}; "
                             f"got shape {th.shape}")
        out: dict[str, FloatArray] = {}
        for p in self.parameters:
            if p.name in self.fixed:
                out[p.name] = np.full(th.shape[0], self.fixed[p.name])
            elif p.periodic:
                lo, hi = p.domain
                out[p.name] = lo + np.mod(th[:, self.free.index(p.name)] - lo, hi - lo)
            else:
                out[p.name] = th[:, self.free.index(p.name)]
        return out

    def pack(self, named: Mapping[str, Any]) -> FloatArray:
        """``{name: array}`` of the free parameters to a (..., n_free) array."""
        return np.stack([np.asarray(named[n], dtype=float) for n in self.free], axis=-1)

    def arguments(self, named: Mapping[str, Any]) -> dict[str, Any]:
        """Model keyword arguments (``lam`` from ``log10_lam``) from parameter values by name."""
        return {p.argument: p.to_argument(np.asarray(named[p.name], dtype=float))
                for p in self.parameters}

    def derived(self, named: Mapping[str, Any]) -> dict[str, FloatArray]:
        """Every parameter and its derived quantities, by name."""
        out: dict[str, FloatArray] = {}
        for p in self.parameters:
            v = np.asarray(named[p.name], dtype=float)
            out[p.name] = v
            for d in p.derived:
                out[d.name] = d.func(v)
        return out

    def log_prior(self, named: Mapping[str, Any]) -> FloatArray:
        """Sum of the free parameters' log priors (−inf outside a support or domain)."""
        lp: FloatArray | None = None
        for name in self.free:
            v = np.asarray(named[name], dtype=float)
            p = self[name]
            if p.periodic:  # the density of the wrapped prior: sum over the images of v
                span = p.domain[1] - p.domain[0]
                images = np.stack([self.priors[name].log_prob(v + k * span) for k in range(-3, 4)])
                with np.errstate(divide="ignore"):
                    dens = np.log(np.sum(np.exp(images), axis=0))
                term = np.where(p.in_domain(v), dens, -np.inf)
            else:
                term = np.where(p.in_domain(v), self.priors[name].log_prob(v), -np.inf)
            lp = term if lp is None else lp + term
        assert lp is not None  # at least one free parameter, by construction
        return lp

    def draw(self, rng: np.random.Generator, size: int) -> FloatArray:
        """(size, n_free) prior draws of the free parameters; priors must have finite support or
        be Normal."""
        cols = []
        for n in self.free:
            x, p = self.priors[n].sample(rng, size), self[n]
            cols.append(p.domain[0] + np.mod(x - p.domain[0], p.domain[1] - p.domain[0])
                        if p.periodic else x)
        return np.stack(cols, axis=1)

    def widths(self) -> FloatArray:
        """A scale per free parameter: the prior's range, or 2 sd for an unbounded Normal."""
        out = []
        for n in self.free:
            pr = self.priors[n]
            out.append(pr.hi - pr.lo if pr.finite else 2.0 * getattr(pr, "sd", 1.0))
        return np.asarray(out)

    # ---------------------------------------------------------------- labels
    def text(self, name: str) -> str:
        """Table label of a parameter or a derived quantity."""
        for p in self.parameters:
            if p.name == name:
                return p.text
            for d in p.derived:
                if d.name == name:
                    return d.text
        return name

    def source(self, name: str) -> str:
        """The sampled parameter a name (parameter or derived quantity) comes from."""
        for p in self.parameters:
            if name == p.name or any(d.name == name for d in p.derived):
                return p.name
        raise KeyError(name)

    # ---------------------------------------------------------------- storage
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record of the choices (names, free, fixed, priors)."""
        return {"names": list(self.names), "free": list(self.free), "fixed": dict(self.fixed),
                "priors": {k: v.to_dict() for k, v in self.priors.items()}}

    @classmethod
    def from_dict(cls, parameters: Sequence[Parameter], d: Mapping[str, Any]) -> ParameterSpace:
        """Rebuild from :meth:`to_dict` and the model's declarations."""
        params = tuple(parameters)
        names = [p.name for p in params]
        if list(d.get("names", names)) != names:
            raise ValueError(f"expected stored parameters {list(d.get('names', []))} "
                             f"to match the model's {names}")
        priors = {k: prior_from_dict(v) for k, v in dict(d["priors"]).items()}
        fixed = {str(k): float(v) for k, v in dict(d["fixed"]).items()}
        free = tuple(str(n) for n in d["free"])
        if set(free) != set(priors) or set(free) | set(fixed) != set(names):
            raise ValueError(f"expected every parameter {names} either free with a prior or "
                             f"fixed; got free {list(free)}, priors {sorted(priors)}, "
                             f"fixed {sorted(fixed)}")
        return cls(params, free, fixed, priors)
