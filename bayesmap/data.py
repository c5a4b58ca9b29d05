"""Data containers: astrometric and photometric time series, and the general channel.

A *channel* is (times, a linear projection of (X, Y, F) per epoch, values, sigma).
``AstrometricData`` is two channels (X with weights (1, 0, 0) and Y with (0, 1, 0));
``PhotometricData`` is one (weights (0, 0, 1)).  Along-scan astrometry at scan angle ψ
is a single channel with weights (sin ψ, cos ψ, 0); it needs no new model code.

Units: X, Y are first moments in stellar radii (CONVENTIONS.md); flux is in units of
the flux of a uniform unit-intensity star.  Channels may have different times.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap import _validate
from bayesmap._types import FloatArray

__all__ = ["AliasingWarning", "AstrometricData", "Channel", "PhotometricData"]


class AliasingWarning(UserWarning):
    """Too few epochs to resolve the requested degree without aliasing."""


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _columns(label: str, drop_nan: bool, **cols: Any) -> dict[str, FloatArray]:
    """Validate equal-length 1-D numeric columns; refuse (or drop) non-finite rows."""
    out: dict[str, FloatArray] = {}
    for name, v in cols.items():
        arr = _validate.real_array(v, f"{label} {name}", allow_nan=True)
        out[name] = arr
    t = out["times"]
    if t.ndim != 1:
        raise ValueError(f"expected {label} times of shape (N,); got {t.shape}")
    if t.size == 0:
        raise ValueError(f"expected at least one epoch in {label}; got an empty times array")
    for name, arr in out.items():
        if name.startswith("sigma") and arr.ndim == 0:
            out[name] = np.full(t.size, float(arr))
        elif arr.shape != t.shape:
            raise ValueError(
                f"expected {label} {name} of shape ({t.size},) matching times (N={t.size}); got {arr.shape}"
            )
    bad = np.zeros(t.size, dtype=bool)
    for arr in out.values():
        bad |= ~np.isfinite(arr)
    if bad.any():
        rows = np.flatnonzero(bad)
        shown = ", ".join(map(str, rows[:10])) + (" ..." if rows.size > 10 else "")
        if not drop_nan:
            raise ValueError(
                f"expected finite values in {label}; got NaN or inf in {rows.size} row(s): {shown} "
                "(pass drop_nan=True to drop them)"
            )
        warnings.warn(f"dropping {rows.size} non-finite row(s) from {label}: {shown}", UserWarning,
                      stacklevel=3)
        out = {k: v[~bad] for k, v in out.items()}
        if out["times"].size == 0:
            raise ValueError(f"expected at least one finite epoch in {label}; every row had NaN or inf")
    for name, arr in out.items():
        if name.startswith("sigma") and np.any(arr <= 0):
            i = int(np.flatnonzero(arr <= 0)[0])
            raise ValueError(f"expected {label} {name} > 0; got {arr[i]} at row {i}")
    return out


@dataclass(frozen=True)
class Channel:
    """One observed linear functional of the star per epoch.

    Attributes
    ----------
    name : str
    times : ndarray (N,)
    values : ndarray (N,)
    sigma : ndarray (N,), > 0
    projection : ndarray (N, 3)
        Weights of (X, Y, F) at each epoch.
    """

    name: str
    times: FloatArray
    values: FloatArray
    sigma: FloatArray
    projection: FloatArray

    @classmethod
    def create(cls, name: str, times: ArrayLike, values: ArrayLike, sigma: ArrayLike,
               projection: ArrayLike, *, drop_nan: bool = False) -> Channel:
        """Validated channel; ``projection`` is (3,) for a fixed projection or (N, 3)."""
        p = _validate.real_array(projection, f"{name} projection")
        if p.shape == (3,):
            cols = _columns(name, drop_nan, times=times, values=values, sigma=sigma)
            proj = np.tile(p, (cols["times"].size, 1))
        elif p.ndim == 2 and p.shape[1] == 3:
            cols = _columns(name, drop_nan, times=times, values=values, sigma=sigma,
                            px=p[:, 0], py=p[:, 1], pf=p[:, 2])
            proj = np.stack([cols["px"], cols["py"], cols["pf"]], axis=1)
        else:
            raise ValueError(f"expected {name} projection of shape (3,) or (N, 3); got {p.shape}")
        return cls(name, _frozen(cols["times"]), _frozen(cols["values"]), _frozen(cols["sigma"]),
                   _frozen(proj))

    @property
    def size(self) -> int:
        return int(self.times.size)


class AstrometricData:
    """Astrometric first moments X(t), Y(t) in stellar radii.

    Parameters
    ----------
    times, x, y : array_like, shape (N,)
    sigma : float or array_like (N,)
        Noise standard deviation of x (and of y unless ``sigma_y`` is given), > 0.
    sigma_y : float or array_like (N,), optional
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.

    Raises
    ------
    ValueError
        Empty, ragged, non-numeric or non-finite input, or sigma <= 0.
    """

    def __init__(self, times: ArrayLike, x: ArrayLike, y: ArrayLike, sigma: ArrayLike,
                 *, sigma_y: ArrayLike | None = None, drop_nan: bool = False) -> None:
        cols = _columns("astrometry", drop_nan, times=times, x=x, y=y, sigma=sigma,
                        sigma_y=sigma if sigma_y is None else sigma_y)
        self.times = _frozen(cols["times"])
        self.x = _frozen(cols["x"])
        self.y = _frozen(cols["y"])
        self.sigma = _frozen(cols["sigma"])
        self.sigma_y = _frozen(cols["sigma_y"])

    def __len__(self) -> int:
        return int(self.times.size)

    def channels(self) -> tuple[Channel, Channel]:
        return (
            Channel("x", self.times, self.x, self.sigma, _frozen(np.tile([1.0, 0.0, 0.0], (len(self), 1)))),
            Channel("y", self.times, self.y, self.sigma_y, _frozen(np.tile([0.0, 1.0, 0.0], (len(self), 1)))),
        )

    def __repr__(self) -> str:
        return f"AstrometricData(N={len(self)})"


class PhotometricData:
    """Flux F(t) in units of a uniform unit-intensity star (the unspotted star has F = 1).

    Parameters
    ----------
    times, flux : array_like, shape (N,)
    sigma : float or array_like (N,), > 0
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.
    """

    def __init__(self, times: ArrayLike, flux: ArrayLike, sigma: ArrayLike, *, drop_nan: bool = False) -> None:
        cols = _columns("photometry", drop_nan, times=times, flux=flux, sigma=sigma)
        self.times = _frozen(cols["times"])
        self.flux = _frozen(cols["flux"])
        self.sigma = _frozen(cols["sigma"])

    def __len__(self) -> int:
        return int(self.times.size)

    def channels(self) -> tuple[Channel]:
        return (Channel("flux", self.times, self.flux, self.sigma,
                        _frozen(np.tile([0.0, 0.0, 1.0], (len(self), 1)))),)

    def __repr__(self) -> str:
        return f"PhotometricData(N={len(self)})"
