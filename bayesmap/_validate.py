"""Input checks shared by the public functions.

Every check raises ``ValueError`` (or ``TypeError`` for the wrong kind of object)
with a message that says what was expected and what came.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from bayesmap._types import FloatArray


def degree(L: Any, name: str = "L") -> int:
    """Return ``L`` as a non-negative int, or raise."""
    ok = isinstance(L, numbers.Integral) or (isinstance(L, numbers.Real) and float(L).is_integer())
    if isinstance(L, bool) or not ok:
        raise ValueError(f"expected {name} to be a non-negative integer; got {L!r}")
    value = int(float(L))
    if value < 0:
        raise ValueError(f"expected {name} to be a non-negative integer; got {value}")
    return value


def real_array(x: Any, name: str, *, ndim: int | None = None, allow_nan: bool = False) -> FloatArray:
    """Convert ``x`` to a float64 array, refusing non-numeric, ragged or non-finite input."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"expected {name} to be numeric array-like; got {type(x).__name__} ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"expected {name} to have {ndim} dimension(s); got shape {arr.shape}")
    if not allow_nan and not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        raise ValueError(
            f"expected finite values in {name}; got {bad.size} non-finite value(s), first at flat index "
            f"{bad[:5].tolist()}"
        )
    return arr


def finite_scalar(x: Any, name: str, *, positive: bool = False) -> float:
    """A finite float (strictly positive with ``positive``), or a ValueError naming ``name``."""
    what = "a finite number > 0" if positive else "a finite number"
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"expected {name} to be {what}; got {x!r}") from None
    if not np.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"expected {name} to be {what}; got {v}")
    return v


def positive_scalar(x: Any, name: str) -> float:
    """A finite, strictly positive float."""
    return finite_scalar(x, name, positive=True)


def latitude_of_sub_observer(beta: Any) -> FloatArray:
    """β as a float array, checked to lie in [-π/2, π/2]."""
    b = real_array(beta, "beta")
    if np.any(np.abs(b) > np.pi / 2 + 1e-12):
        worst = float(b.ravel()[np.argmax(np.abs(b.ravel()))])
        raise ValueError(f"expected beta in [-pi/2, pi/2] (radians); got {worst}")
    return np.clip(b, -np.pi / 2, np.pi / 2)


def times(t: Any, name: str = "times") -> FloatArray:
    arr = real_array(t, name, ndim=1)
    if arr.size == 0:
        raise ValueError(f"expected at least one epoch in {name}; got an empty array")
    return arr
