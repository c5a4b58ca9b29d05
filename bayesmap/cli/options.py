"""The command line's option types: each parses one argument and says what it expected."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from bayesmap.model.parameters import Cosine, LogUniform, Normal, Prior, Uniform

__all__ = [
    "coefficients_option",
    "fixed_option",
    "law_option",
    "nonneg_int",
    "number",
    "pair_option",
    "positive_float",
    "positive_int",
    "prior_option",
    "tempering_option",
]


def number(kind: type, lowest: float, what: str) -> Any:
    """An argparse ``type=`` that parses ``kind`` and requires a finite value >= ``lowest``."""

    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}; got {text!r}") from None
        if not np.isfinite(v) or v < lowest:
            raise argparse.ArgumentTypeError(f"expected {what}; got {v}")
        return v

    return parse


PRIOR_KINDS = {
    "uniform": (Uniform, 2),
    "loguniform": (LogUniform, 2),
    "normal": (Normal, 2),
    "cosine": (Cosine, 2),
}


def fixed_option(text: str) -> tuple[str, float | None]:
    """``NAME=VALUE`` (``VALUE`` = ``free`` frees a parameter fixed by default)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(
            f"expected NAME=VALUE (e.g. gamma=1, or gamma=free); got {text!r}"
        )
    if value.strip().lower() == "free":
        return name.strip(), None
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or 'free' after {name}=; got {value!r}"
        ) from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite value for {name}; got {value!r}")
    return name.strip(), v


def law_option(text: str) -> tuple[float, ...] | str:
    """``linear``, ``quadratic`` (sampled) or ``U1[,U2]`` (fixed unless freed)."""
    if text.strip().lower() in ("linear", "quadratic"):
        return text.strip().lower()
    try:
        return coefficients_option(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(
            f"expected 'linear', 'quadratic' (sampled) or {str(exc)[9:]}"
        ) from None


def coefficients_option(text: str) -> tuple[float, ...]:
    """``U1[,U2]``: one or two finite limb-darkening coefficients."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected limb-darkening coefficients U1[,U2] (e.g. 0.4,0.25); got {text!r}"
        ) from None
    if not 1 <= len(vals) <= 2 or not all(np.isfinite(vals)):
        raise argparse.ArgumentTypeError(
            f"expected one or two finite coefficients U1[,U2]; got {text!r}"
        )
    return vals


def prior_option(text: str) -> tuple[str, Prior]:
    """``NAME=KIND:A,B`` with KIND uniform, loguniform, normal (A = mean, B = sd) or cosine."""
    name, sep, spec = text.partition("=")
    kind, sep2, args = spec.partition(":")
    kinds = ", ".join(PRIOR_KINDS)
    if not sep or not sep2 or kind.strip().lower() not in PRIOR_KINDS:
        raise argparse.ArgumentTypeError(
            f"expected NAME=KIND:A,B with KIND one of {kinds} "
            f"(e.g. kappa=uniform:0,8 or beta=normal:0.9,0.1); got {text!r}"
        )
    cls, nargs = PRIOR_KINDS[kind.strip().lower()]
    try:
        vals = [float(v) for v in args.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {nargs} numbers after {kind}: in {text!r}"
        ) from None
    if len(vals) != nargs:
        raise argparse.ArgumentTypeError(
            f"expected {nargs} numbers after {kind}: in {text!r}; got {len(vals)}"
        )
    try:
        return name.strip(), cls(*vals)
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


positive_int = number(int, 1, "a positive integer")
nonneg_int = number(int, 0, "a non-negative integer")
positive_float = number(float, np.nextafter(0.0, 1.0), "a positive number")
nonneg_float = number(float, 0.0, "a non-negative number")
def tempering_option(text: str) -> float:
    """``--tempering T``: a number in [1, MAX_TEMPERING]."""
    from bayesmap.inference.sampling import MAX_TEMPERING

    what = f"a tempering T in [1, {MAX_TEMPERING:g}] (1: the exact posterior)"
    v = number(float, 1.0, what)(text)
    if v > MAX_TEMPERING:
        raise argparse.ArgumentTypeError(f"expected {what}; got {v}")
    return float(v)


def pair_option(text: str) -> tuple[float, float]:
    """``MEAN,SD`` with both positive (e.g. a stellar mass 0.8,0.05)."""
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MEAN,SD as two numbers; got {text!r}") from None
    if len(values) != 2 or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError("expected MEAN,SD, both positive and finite; "
                                         f"got {text!r}")
    return values[0], values[1]
