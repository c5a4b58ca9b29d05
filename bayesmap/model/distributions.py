"""Prior distributions of the sampled parameters: Uniform, LogUniform, Normal and Cosine.

Each is a small frozen object with a vectorised ``log_prob`` (−inf outside its support,
never NaN), exact draws by the inverse CDF, truncation and a JSON form
(:meth:`Prior.to_dict`, :func:`prior_from_dict`) for the run file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
from scipy import special

from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["Cosine", "LogUniform", "Normal", "Prior", "Uniform", "prior_from_dict"]


# ------------------------------------------------------------------------------ priors
@dataclass(frozen=True)
class Prior:
    """A univariate prior on ``[lo, hi]``; subclasses give the density and its inverse CDF."""

    lo: float
    hi: float
    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        try:
            lo, hi = float(self.lo), float(self.hi)
        except (TypeError, ValueError):
            raise ValueError(f"expected real {type(self).__name__} bounds; "
                             f"got ({self.lo!r}, {self.hi!r})") from None
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ValueError(f"expected {type(self).__name__} bounds lo < hi; "
                             f"got ({self.lo}, {self.hi})")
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
        if inside.all():  # the usual case in a fit: no masking (every density returns a new array)
            with np.errstate(divide="ignore"):
                return np.asarray(self._log_density(x), dtype=float).reshape(x.shape)
        out = np.full(x.shape, -np.inf)
        if np.any(inside):
            with np.errstate(divide="ignore"):
                out[inside] = self._log_density(x[inside])
        return out

    def sample(self, rng: np.random.Generator, size: int) -> FloatArray:
        """``size`` exact draws (inverse CDF)."""
        return self._ppf(rng.uniform(0.0, 1.0, int(size)))

    def sample_quantiles(self, q: Any) -> FloatArray:
        """The quantiles ``q`` (in [0, 1]) of the law on its support."""
        return self._ppf(np.asarray(q, dtype=float))

    def truncate(self, lo: float, hi: float) -> Prior:
        """The same law restricted to ``[max(lo, self.lo), min(hi, self.hi)]``."""
        a, b = max(float(lo), self.lo), min(float(hi), self.hi)
        if not a < b:
            raise ValueError(f"expected bounds ({lo}, {hi}) to overlap the support of {self}")
        return replace(self, lo=a, hi=b)

    @property
    def finite(self) -> bool:
        """Whether the support is bounded on both sides (then prior draws need no sd)."""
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
            raise ValueError("expected LogUniform bounds 0 < lo < hi < inf; "
                             f"got ({self.lo}, {self.hi})")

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
        a, b = (special.ndtr((self.lo - self.mu) / self.sd),
                special.ndtr((self.hi - self.mu) / self.sd))
        x = self.mu + self.sd * special.ndtri(a + u * (b - a))
        return np.clip(x, self.lo, self.hi)

    def truncate(self, lo: float, hi: float) -> Prior:
        """The same law on the overlap; refused if it holds (almost) none of the Gaussian's mass."""
        out = super().truncate(lo, hi)
        za, zb = (out.lo - self.mu) / self.sd, (out.hi - self.mu) / self.sd
        mass = (float(special.ndtr(zb) - special.ndtr(za)) if za < 0
                else float(special.ndtr(-za) - special.ndtr(-zb)))
        if mass < 1e-9:
            raise ValueError(f"expected {self} to have mass in [{out.lo:g}, {out.hi:g}] "
                             f"(the parameter's domain and bounds); it has {mass:.1e} there")
        return out


@dataclass(frozen=True)
class Cosine(Prior):
    """Density ∝ cos x on ``[lo, hi]`` ⊂ [−π/2, π/2]: an isotropic axis in latitude,
    p(i) ∝ sin i."""

    kind: ClassVar[str] = "cosine"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lo < -np.pi / 2 - 1e-12 or self.hi > np.pi / 2 + 1e-12:
            raise ValueError("expected Cosine bounds inside [-pi/2, pi/2]; "
                             f"got ({self.lo}, {self.hi})")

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


