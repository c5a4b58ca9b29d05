"""Input checks shared by the public functions.

Every check raises ``ValueError`` (or ``TypeError`` for the wrong kind of object)
with a message that says what was expected and what came.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from bayesmap.util.types import FloatArray


def degree(L: Any, name: str = "L") -> int:
    """Return ``L`` as a non-negative int, or raise (complex, bool, fractional and negative
    refused)."""
    if _is_complex(L):
        raise ValueError(f"expected {name} to be a non-negative integer; got complex {L!r}")
    ok = isinstance(L, numbers.Integral) or (isinstance(L, numbers.Real) and float(L).is_integer())
    if isinstance(L, bool) or not ok:
        raise ValueError(f"expected {name} to be a non-negative integer; got {L!r}")
    value = int(float(L))
    if value < 0:
        raise ValueError(f"expected {name} to be a non-negative integer; got {value}")
    return value


def _is_complex(x: Any) -> bool:
    """True for a complex scalar or array (a complex dtype, or complex objects in an object
    array)."""
    if isinstance(x, complex | np.complexfloating):
        return True
    if getattr(getattr(x, "dtype", None), "kind", None) == "c":
        return True
    if isinstance(x, np.ndarray) and x.dtype == object:
        return any(_is_complex(v) for v in x.flat)
    return False


def _complex_message(name: str, what: str, x: Any) -> str:
    if np.ndim(x) == 0:
        got = f"complex value {complex(x)}"
    elif np.asarray(x).dtype == object:
        got = "an object array holding complex numbers"
    else:
        got = f"complex dtype {np.asarray(x).dtype}"
    return (f"expected {name} to be real ({what}); got {got}. The imaginary part is not dropped "
            "silently: pass the real part (x.real) if that is what you mean")


def real_array(x: Any, name: str, *, ndim: int | None = None,
               allow_nan: bool = False) -> FloatArray:
    """Convert ``x`` to a float64 array, refusing complex, non-numeric, ragged or non-finite input.

    Parameters
    ----------
    x : array_like
        Real numbers (floats, ints, or strings that parse as numbers).
    name : str
        Used in error messages.
    ndim : int, optional
        Required number of dimensions.
    allow_nan : bool, optional
        Let NaN and inf through (the caller handles them).

    Returns
    -------
    ndarray of float64

    Raises
    ------
    ValueError
        Complex input (any complex dtype, even with a zero imaginary part: numpy would
        otherwise drop the imaginary part with only a ``ComplexWarning``), non-numeric or
        ragged input, the wrong number of dimensions, or non-finite values.
    """
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise ValueError(f"expected {name} to be numeric array-like; "
                         f"got {type(x).__name__} ({exc})") from None
    if _is_complex(raw):
        raise ValueError(_complex_message(name, "a float array", raw))
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"expected {name} to be numeric array-like; "
                         f"got {type(x).__name__} ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"expected {name} to have {ndim} dimension(s); got shape {arr.shape}")
    if not allow_nan and not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        raise ValueError(
            f"expected finite values in {name}; got {bad.size} non-finite value(s), first at "
            f"flat index {bad[:5].tolist()}"
        )
    return arr


def finite_scalar(x: Any, name: str, *, positive: bool = False) -> float:
    """A finite real float (strictly positive with ``positive``), or a ValueError naming ``name``.

    Complex input is refused, even with a zero imaginary part (``float()`` of a numpy
    complex scalar would silently drop it).
    """
    what = "a finite number > 0" if positive else "a finite number"
    if _is_complex(x):
        raise ValueError(_complex_message(name, what, x))
    if isinstance(x, (str, bytes)):
        raise ValueError(  # noqa: TRY004 (ValueError, as for any non-number)
            f"expected {name} to be {what}; got {x!r} (text, not a number)")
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
