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

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from scipy import special

from bayesmap import _validate
from bayesmap._types import FloatArray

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


# ------------------------------------------------------------------------------ priors
@dataclass(frozen=True)
class Prior:
    """A univariate prior on ``[lo, hi]``; subclasses give the density and its inverse CDF."""

    lo: float
    hi: float
    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        lo, hi = float(self.lo), float(self.hi)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ValueError(f"expected {type(self).__name__} bounds lo < hi; got ({self.lo}, {self.hi})")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    # the density inside (lo, hi), up to a constant
    def _log_density(self, x: FloatArray) -> FloatArray:
        raise NotImplementedError

    def _ppf(self, u: FloatArray) -> FloatArray:
        raise NotImplementedError

    def log_prob(self, x: Any) -> FloatArray:
        """Log density at ``x`` (vectorised); −inf outside ``[lo, hi]``, never NaN."""
        x = np.asarray(x, dtype=float)
        inside = (x >= self.lo) & (x <= self.hi)
        out = np.full(x.shape, -np.inf)
        if np.any(inside):
            with np.errstate(divide="ignore"):
                out[inside] = self._log_density(x[inside])
        return out

    def sample(self, rng: np.random.Generator, size: int) -> FloatArray:
        """``size`` exact draws (inverse CDF)."""
        return self._ppf(rng.uniform(0.0, 1.0, int(size)))

    def truncate(self, lo: float, hi: float) -> Prior:
        """The same law restricted to ``[max(lo, self.lo), min(hi, self.hi)]``."""
        a, b = max(float(lo), self.lo), min(float(hi), self.hi)
        if not a < b:
            raise ValueError(f"expected bounds ({lo}, {hi}) to overlap the support of {self}")
        return replace(self, lo=a, hi=b)

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.lo) and np.isfinite(self.hi))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; :func:`prior_from_dict` inverts it."""
        d: dict[str, Any] = {"kind": self.kind}
        for k, v in self.__dict__.items():
            d[k] = float(v)
        return d


@dataclass(frozen=True)
class Uniform(Prior):
    """Uniform on ``[lo, hi]``."""

    kind: ClassVar[str] = "uniform"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.finite:
            raise ValueError(f"expected finite Uniform bounds; got ({self.lo}, {self.hi})")

    def _log_density(self, x: FloatArray) -> FloatArray:
        return np.full(x.shape, -np.log(self.hi - self.lo))

    def _ppf(self, u: FloatArray) -> FloatArray:
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class LogUniform(Prior):
    """Density ∝ 1/x on ``[lo, hi]``, 0 < lo < hi (uniform in log x)."""

    kind: ClassVar[str] = "loguniform"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.lo > 0 and self.finite):
            raise ValueError(f"expected LogUniform bounds 0 < lo < hi < inf; got ({self.lo}, {self.hi})")

    def _log_density(self, x: FloatArray) -> FloatArray:
        return -np.log(x) - np.log(np.log(self.hi / self.lo))

    def _ppf(self, u: FloatArray) -> FloatArray:
        return self.lo * (self.hi / self.lo) ** u


@dataclass(frozen=True, init=False)
class Normal(Prior):
    """Gaussian ``N(mu, sd²)``, optionally truncated to ``[lo, hi]``: ``Normal(2.37, 0.01)``."""

    mu: float
    sd: float
    kind: ClassVar[str] = "normal"

    def __init__(self, mu: float, sd: float, lo: float = -np.inf, hi: float = np.inf) -> None:
        object.__setattr__(self, "mu", _validate.finite_scalar(mu, "Normal mu"))
        object.__setattr__(self, "sd", _validate.positive_scalar(sd, "Normal sd"))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        self.__post_init__()

    def _log_density(self, x: FloatArray) -> FloatArray:
        z = (x - self.mu) / self.sd
        return -0.5 * z * z - np.log(self.sd * np.sqrt(2.0 * np.pi))

    def _ppf(self, u: FloatArray) -> FloatArray:
        a, b = special.ndtr((self.lo - self.mu) / self.sd), special.ndtr((self.hi - self.mu) / self.sd)
        x = self.mu + self.sd * special.ndtri(a + u * (b - a))
        return np.clip(x, self.lo, self.hi)


@dataclass(frozen=True)
class Cosine(Prior):
    """Density ∝ cos x on ``[lo, hi]`` ⊂ [−π/2, π/2]: an isotropic axis in latitude, p(i) ∝ sin i."""

    kind: ClassVar[str] = "cosine"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lo < -np.pi / 2 - 1e-12 or self.hi > np.pi / 2 + 1e-12:
            raise ValueError(f"expected Cosine bounds inside [-pi/2, pi/2]; got ({self.lo}, {self.hi})")

    def _log_density(self, x: FloatArray) -> FloatArray:
        return np.log(np.clip(np.cos(x), 0.0, None)) - np.log(np.sin(self.hi) - np.sin(self.lo))

    def _ppf(self, u: FloatArray) -> FloatArray:
        s = np.sin(self.lo) + u * (np.sin(self.hi) - np.sin(self.lo))
        return np.arcsin(np.clip(s, -1.0, 1.0))


_PRIOR_KINDS: dict[str, type[Prior]] = {c.kind: c for c in (Uniform, LogUniform, Normal, Cosine)}


def prior_from_dict(d: Mapping[str, Any]) -> Prior:
    """Inverse of :meth:`Prior.to_dict`."""
    args = dict(d)
    kind = args.pop("kind", None)
    if kind not in _PRIOR_KINDS:
        raise ValueError(f"expected a prior kind among {sorted(_PRIOR_KINDS)}; got {kind!r}")
    cls = _PRIOR_KINDS[kind]
    if cls is Normal:
        return Normal(args["mu"], args["sd"], args.get("lo", -np.inf), args.get("hi", np.inf))
    return cls(float(args["lo"]), float(args["hi"]))


# ------------------------------------------------------------------------------ declarations
@dataclass(frozen=True)
class Derived:
    """A quantity computed from one parameter and reported with it (e.g. ``inc_deg``)."""

    name: str
    func: Callable[[FloatArray], FloatArray]
    text: str


def _identity(x: FloatArray) -> FloatArray:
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

    def __post_init__(self) -> None:
        if not self.argument:
            object.__setattr__(self, "argument", self.name)

    def in_domain(self, x: FloatArray) -> FloatArray:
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
    Parameter("kappa", Uniform(1.0, 8.0), (-np.inf, np.inf), r"$\kappa$", "κ"),
)}
"""The standard declarations, by name (``shared/CONVENTIONS.md``)."""


# ------------------------------------------------------------------------------ the space
def _as_prior(name: str, p: Any) -> Prior:
    if isinstance(p, Prior):
        return p
    raise TypeError(f"expected the prior of {name!r} to be a bayesmap prior (Uniform, LogUniform, Normal, "
                    f"Cosine); got {type(p).__name__}")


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
               bounds: Mapping[str, tuple[float, float]] | None = None) -> ParameterSpace:
        """Combine declarations with user choices.

        ``fixed`` is merged into the declarations' defaults (``None`` frees one); a
        parameter may be fixed by its model argument too (``{"lam": 1e3}``).  A parameter
        given a prior is sampled.  ``bounds`` truncates a prior.  Raises ``ValueError``
        for an unknown name, a value outside the domain, or a parameter both fixed and
        given a prior.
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
            raise ValueError(f"expected {what} among the model's parameters {known}; got {name!r}")

        fx: dict[str, float] = {p.name: p.fixed for p in params if p.fixed is not None}
        user_priors = {lookup(k, "priors").name: _as_prior(k, v) for k, v in (priors or {}).items()}
        for name in user_priors:
            fx.pop(name, None)
        for key, value in (fixed or {}).items():
            p = lookup(key, "fixed parameters")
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
                    raise ValueError(f"expected fixed {key} inside its domain (e.g. lam > 0); got {v}")
                v = converted
            if not bool(p.in_domain(np.asarray(v))):
                raise ValueError(f"expected fixed {p.name} in {p.domain}; got {v}")
            fx[p.name] = v
        pri: dict[str, Prior] = {}
        for p in params:
            if p.name in fx:
                continue
            prior = user_priors.get(p.name, p.prior)
            prior = prior.truncate(*p.domain)
            pri[p.name] = prior
        for key, bd in (bounds or {}).items():
            p = lookup(key, "bounds")
            if p.name not in pri:
                continue  # a fixed parameter's bounds do not matter
            try:
                pair = tuple(bd)
            except TypeError:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper); got {bd!r}") from None
            if len(pair) != 2:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper); got {bd!r}")
            lo, hi = (_validate.finite_scalar(v, f"bound of {p.name}") for v in pair)
            if not lo < hi:
                raise ValueError(f"expected bounds of {p.name} as (lower, upper) with lower < upper; got {bd!r}")
            if lo < p.domain[0] or hi > p.domain[1] or (p.open_bounds[0] and lo <= p.domain[0]):
                raise ValueError(f"expected bounds of {p.name} inside its domain {p.domain}; got ({lo}, {hi})")
            pri[p.name] = pri[p.name].truncate(lo, hi)
        free = tuple(p.name for p in params if p.name in pri)
        if not free:
            raise ValueError("expected at least one free parameter; every parameter was fixed")
        return cls(params, free, dict(fx), pri)

    # ---------------------------------------------------------------- lookups
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def n_free(self) -> int:
        return len(self.free)

    # ---------------------------------------------------------------- the one mapping
    def unpack(self, theta: Any) -> dict[str, FloatArray]:
        """emcee's free vector(s), shape (K, n_free) or (n_free,), to ``{name: (K,)}`` for every parameter."""
        th = np.atleast_2d(np.asarray(theta, dtype=float))
        if th.shape[-1] != self.n_free:
            raise ValueError(f"expected {self.n_free} free values {self.free}; got shape {th.shape}")
        out: dict[str, FloatArray] = {}
        for p in self.parameters:
            if p.name in self.fixed:
                out[p.name] = np.full(th.shape[0], self.fixed[p.name])
            else:
                out[p.name] = th[:, self.free.index(p.name)]
        return out

    def pack(self, named: Mapping[str, Any]) -> FloatArray:
        """``{name: array}`` of the free parameters to a (..., n_free) array."""
        return np.stack([np.asarray(named[n], dtype=float) for n in self.free], axis=-1)

    def arguments(self, named: Mapping[str, Any]) -> dict[str, Any]:
        """Model keyword arguments (``lam`` from ``log10_lam``) from parameter values by name."""
        return {p.argument: p.to_argument(np.asarray(named[p.name], dtype=float)) for p in self.parameters}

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
            term = np.where(self[name].in_domain(v), self.priors[name].log_prob(v), -np.inf)
            lp = term if lp is None else lp + term
        assert lp is not None  # at least one free parameter, by construction
        return lp

    def draw(self, rng: np.random.Generator, size: int) -> FloatArray:
        """(size, n_free) prior draws of the free parameters; priors must have finite support or be Normal."""
        return np.stack([self.priors[n].sample(rng, size) for n in self.free], axis=1)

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
            raise ValueError(f"expected stored parameters {list(d.get('names', []))} to match the model's {names}")
        priors = {k: prior_from_dict(v) for k, v in dict(d["priors"]).items()}
        fixed = {str(k): float(v) for k, v in dict(d["fixed"]).items()}
        free = tuple(str(n) for n in d["free"])
        if set(free) != set(priors) or set(free) | set(fixed) != set(names):
            raise ValueError(f"expected every parameter {names} either free with a prior or fixed; got free "
                             f"{list(free)}, priors {sorted(priors)}, fixed {sorted(fixed)}")
        return cls(params, free, fixed, priors)
