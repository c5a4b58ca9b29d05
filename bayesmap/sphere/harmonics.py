r"""Real spherical harmonics: indexing, evaluation, expansion and basis changes.

Conventions (binding, see ``shared/CONVENTIONS.md``):

* Complex harmonics :math:`Y_l^m` are orthonormal with the Condon–Shortley phase,
  as ``scipy.special.sph_harm_y(l, m, colatitude, longitude)``.
* Public coefficients are real, in the orthonormal real basis

  .. math::

     R_{l,0} = Y_l^0,\quad
     R_{l,m} = \sqrt2\,(-1)^m\,\mathrm{Re}\,Y_l^m,\quad
     R_{l,-m} = \sqrt2\,(-1)^m\,\mathrm{Im}\,Y_l^m \quad (m>0).

* The flat index is :math:`n = l^2 + l + m`; degree ``L`` has ``(L+1)**2`` coefficients.
* Latitude runs from -π/2 (south) to +π/2 (north, the spin axis); longitude is
  measured from body +x toward body +y.  Angles are radians.

The associated Legendre functions are computed with the standard fully normalised
three-term recursion in degree, which is stable to well beyond ``L = 100``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap.util import validate as _validate
from bayesmap.util.types import ComplexArray, FloatArray

__all__ = [
    "band_limit",
    "basis",
    "complex_to_real",
    "degree_of",
    "degrees_orders",
    "evaluate",
    "evaluate_grid",
    "expand",
    "index",
    "lat_lon_grid",
    "legendre",
    "n_coeffs",
    "n_packed",
    "packed_index",
    "real_to_complex",
]


def n_coeffs(L: int) -> int:
    """Number of real coefficients up to degree ``L``: ``(L+1)**2``."""
    L = _validate.degree(L)
    return (L + 1) ** 2


def index(l: ArrayLike, m: ArrayLike) -> NDArray[np.int64]:
    """Flat index ``n = l**2 + l + m`` of degree ``l`` and order ``m``."""
    la = np.asarray(l, dtype=np.int64)
    ma = np.asarray(m, dtype=np.int64)
    if np.any(la < 0) or np.any(np.abs(ma) > la):
        raise ValueError(f"expected 0 <= |m| <= l; got l={la.tolist()}, m={ma.tolist()}")
    return la * la + la + ma


def packed_index(l: ArrayLike, m: ArrayLike) -> NDArray[np.int64]:
    """Packed index ``l(l+1)/2 + m`` of (l, m >= 0), the layout of :func:`legendre` and the
    kernels."""
    return (np.asarray(l, dtype=np.int64) * (np.asarray(l, dtype=np.int64) + 1) // 2
            + np.asarray(m, dtype=np.int64))


def n_packed(L: int) -> int:
    """Number of (l, m >= 0) pairs up to degree ``L``: ``(L+1)(L+2)/2``."""
    return (L + 1) * (L + 2) // 2


def degrees_orders(L: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Arrays ``(l, m)`` of length ``(L+1)**2`` in flat-index order."""
    L = _validate.degree(L)
    l = np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1)
    m = np.concatenate([np.arange(-k, k + 1) for k in range(L + 1)])
    return l.astype(np.int64), m.astype(np.int64)


def legendre(L: int, cos_theta: ArrayLike) -> FloatArray:
    r"""Fully normalised associated Legendre functions with the Condon–Shortley phase.

    Returns :math:`\bar P_l^m(\cos\theta)` such that
    :math:`Y_l^m(\theta, \phi) = \bar P_l^m(\cos\theta)\, e^{im\phi}`, for
    ``0 <= m <= l <= L``, packed along the last axis at ``l*(l+1)//2 + m``.

    Parameters
    ----------
    L : int
        Maximum degree.
    cos_theta : array_like, shape (...)
        Cosine of the colatitude, in [-1, 1].

    Returns
    -------
    ndarray, shape (..., (L+1)*(L+2)//2)
    """
    L = _validate.degree(L)
    x = np.asarray(cos_theta, dtype=np.float64)
    s = np.sqrt(np.clip(1.0 - x * x, 0.0, None))
    out = np.zeros(x.shape + (n_packed(L),))

    def at(l: int, m: int) -> int:
        return l * (l + 1) // 2 + m

    pmm = np.full(x.shape, 1.0 / np.sqrt(4.0 * np.pi))
    for m in range(L + 1):
        if m > 0:
            pmm = -np.sqrt((2.0 * m + 1.0) / (2.0 * m)) * s * pmm
        out[..., at(m, m)] = pmm
        if m + 1 <= L:
            out[..., at(m + 1, m)] = np.sqrt(2.0 * m + 3.0) * x * pmm
        for l in range(m + 2, L + 1):
            a = np.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
            b = np.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
            out[..., at(l, m)] = a * (x * out[..., at(l - 1, m)] - b * out[..., at(l - 2, m)])
    return out


def _trig(L: int, lon: FloatArray) -> FloatArray:
    """Columns ``[cos(m lon) for m=0..L]`` then ``[sin(m lon) for m=1..L]`` stacked as
    (..., 2L+1)."""
    m = np.arange(L + 1)
    ang = lon[..., None] * m
    return np.concatenate([np.cos(ang), np.sin(ang[..., 1:])], axis=-1)


def _assemble(L: int, plm: FloatArray, trig: FloatArray) -> FloatArray:
    """Real basis from packed Legendre values and trig columns (broadcast on leading axes)."""
    l_all, m_all = degrees_orders(L)
    am = np.abs(m_all)
    pcol = l_all * (l_all + 1) // 2 + am
    # (-1)^m removes the Condon–Shortley phase again, as the real basis asks.
    scale = np.where(m_all == 0, 1.0, np.sqrt(2.0) * (-1.0) ** am)
    tcol = np.where(m_all >= 0, am, L + am)  # cos m at column m; sin |m| at column L+|m|
    return plm[..., pcol] * scale * trig[..., tcol]


def basis(L: int, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Real orthonormal basis functions ``R_lm(lat, lon)``.

    Parameters
    ----------
    L : int
        Maximum degree.
    lat, lon : array_like
        Latitude and longitude in radians; broadcast against each other.

    Returns
    -------
    ndarray, shape (broadcast(lat, lon).shape + ((L+1)**2,))
    """
    L = _validate.degree(L)
    la = _validate.real_array(lat, "lat")
    lo = _validate.real_array(lon, "lon")
    la, lo = np.broadcast_arrays(la, lo)
    if np.any(np.abs(la) > np.pi / 2 + 1e-12):
        raise ValueError("expected latitudes in [-pi/2, pi/2]; "
                         f"got max |lat| = {np.max(np.abs(la))}")
    return _assemble(L, legendre(L, np.sin(la)), _trig(L, lo))


def degree_of(n: int) -> int:
    """The degree L of a coefficient vector of length ``n = (L+1)**2``; raises otherwise."""
    L = round(float(np.sqrt(n))) - 1
    if L < 0 or (L + 1) ** 2 != n:
        raise ValueError(f"expected a coefficient count (L+1)**2; got {n}")
    return L


def band_limit(coeffs: ArrayLike, L: int) -> FloatArray:
    """Real coefficients truncated (or zero-padded) to degree ``L``: the map band-limited at L."""
    c = np.asarray(coeffs, dtype=float).reshape(-1)
    degree_of(c.size)
    n = (L + 1) ** 2
    out = np.zeros(n)
    out[:min(n, c.size)] = c[:n]
    return out


def _coeff_array(coeffs: ArrayLike) -> tuple[FloatArray, int]:
    c = _validate.real_array(coeffs, "coeffs")
    if c.ndim not in (1, 2):
        raise ValueError(f"expected coeffs of shape (n,) or (k, n); got shape {c.shape}")
    return c, degree_of(c.shape[-1])


def evaluate(coeffs: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Intensity of a real-coefficient map at ``(lat, lon)``, with broadcasting.

    Parameters
    ----------
    coeffs : array_like, shape (n,) or (k, n)
        Real coefficients, ``n = (L+1)**2``.
    lat, lon : array_like
        Radians; broadcast against each other.

    Returns
    -------
    ndarray, shape ``broadcast(lat, lon).shape`` (or ``(k,) +`` that shape).
    """
    c, L = _coeff_array(coeffs)
    Y = basis(L, lat, lon)
    out = Y @ c.T
    return np.moveaxis(out, -1, 0) if c.ndim == 2 else out


def lat_lon_grid(nlat: int = 90, nlon: int = 180) -> tuple[FloatArray, FloatArray]:
    """Cell-centred latitude and longitude vectors (radians) for plotting grids."""
    nlat = _validate.degree(nlat, "nlat")
    nlon = _validate.degree(nlon, "nlon")
    if nlat < 1 or nlon < 1:
        raise ValueError(f"expected nlat, nlon >= 1; got {nlat}, {nlon}")
    lat = (np.arange(nlat) + 0.5) / nlat * np.pi - np.pi / 2
    lon = (np.arange(nlon) + 0.5) / nlon * 2 * np.pi - np.pi
    return lat, lon


def evaluate_grid(coeffs: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Evaluate on the outer product grid ``lat`` x ``lon``; cost O(nlat L^2 + nlat nlon L).

    Returns an array of shape ``(nlat, nlon)`` (or ``(k, nlat, nlon)`` for stacked coeffs).
    """
    c, L = _coeff_array(coeffs)
    la = _validate.real_array(lat, "lat", ndim=1)
    lo = _validate.real_array(lon, "lon", ndim=1)
    if np.any(np.abs(la) > np.pi / 2 + 1e-12):
        raise ValueError("expected latitudes in [-pi/2, pi/2]; "
                         f"got max |lat| = {np.max(np.abs(la))}")
    plm = legendre(L, np.sin(la))  # (nlat, P)
    l_all, m_all = degrees_orders(L)
    am = np.abs(m_all)
    scale = np.where(m_all == 0, 1.0, np.sqrt(2.0) * (-1.0) ** am)
    pcol = l_all * (l_all + 1) // 2 + am
    tcol = np.where(m_all >= 0, am, L + am)
    cc = np.atleast_2d(c)
    # Per trig column, sum over degrees: (k, nlat, 2L+1)
    weighted = plm[None, :, pcol] * (scale * cc)[:, None, :]
    onehot = np.zeros((tcol.size, 2 * L + 1))
    onehot[np.arange(tcol.size), tcol] = 1.0
    out = (weighted @ onehot) @ _trig(L, lo).T  # (k, nlat, nlon)
    return out if c.ndim == 2 else out[0]


def expand(func: Callable[[FloatArray, FloatArray], ArrayLike], L: int, *,
           oversample: int = 2) -> FloatArray:
    r"""Real coefficients of ``func(lat, lon)`` up to degree ``L``.

    Gauss–Legendre quadrature in :math:`\sin(\mathrm{lat})` times a uniform grid in
    longitude.  With ``oversample >= 1`` the rule integrates every product of two
    degree-``L`` harmonics exactly, so a band-limited ``func`` is recovered to
    rounding error; larger ``oversample`` reduces aliasing for functions that are not
    band-limited.

    Parameters
    ----------
    func : callable
        Vectorised ``func(lat, lon)`` in radians returning intensities of the same shape.
    L : int
        Maximum degree.
    oversample : int, optional
        Grid refinement factor (``nlat = oversample*(L+1)``, ``nlon = 2*nlat``).

    Returns
    -------
    ndarray, shape ((L+1)**2,)
    """
    L = _validate.degree(L)
    oversample = _validate.degree(oversample, "oversample")
    if oversample < 1:
        raise ValueError(f"expected oversample >= 1; got {oversample}")
    nlat = oversample * (L + 1)
    nlon = 2 * nlat
    x, w = np.polynomial.legendre.leggauss(nlat)
    lat = np.arcsin(x)
    lon = np.arange(nlon, dtype=np.float64) * (2 * np.pi / nlon)
    LAT, LON = np.meshgrid(lat, lon, indexing="ij")
    vals = _validate.real_array(func(LAT, LON), "func(lat, lon)")
    if vals.shape != LAT.shape:
        raise ValueError(f"expected func to return shape {LAT.shape}; got {vals.shape}")
    Y = _assemble(L, legendre(L, x)[:, None, :], _trig(L, lon)[None, :, :])  # (nlat, nlon, n)
    weights = w[:, None] * (2 * np.pi / nlon)
    return np.einsum("ij,ijn->n", vals * weights, Y)


def real_to_complex(coeffs: ArrayLike) -> ComplexArray:
    r"""Complex coefficients :math:`s_l^m` with :math:`I = \sum s_l^m Y_l^m`, from real ones.

    For ``m > 0``: :math:`s_l^m = (-1)^m (a_{l,m} - i a_{l,-m})/\sqrt2` and
    :math:`s_l^{-m} = (a_{l,m} + i a_{l,-m})/\sqrt2`; :math:`s_l^0 = a_{l,0}`.
    Works on the last axis.
    """
    a = np.asarray(coeffs, dtype=np.float64)
    L = degree_of(a.shape[-1])
    l, m = degrees_orders(L)
    s = np.zeros(a.shape, dtype=np.complex128)
    zero = m == 0
    s[..., zero] = a[..., zero]
    pos = np.flatnonzero(m > 0)
    neg = index(l[pos], -m[pos])
    sign = (-1.0) ** m[pos]
    s[..., pos] = sign * (a[..., pos] - 1j * a[..., neg]) / np.sqrt(2.0)
    s[..., neg] = (a[..., pos] + 1j * a[..., neg]) / np.sqrt(2.0)
    return s


def complex_to_real(coeffs: ArrayLike) -> FloatArray:
    """Inverse of :func:`real_to_complex`, for conjugate-symmetric complex coefficients."""
    s = np.asarray(coeffs, dtype=np.complex128)
    L = degree_of(s.shape[-1])
    l, m = degrees_orders(L)
    a = np.zeros(s.shape, dtype=np.float64)
    zero = m == 0
    a[..., zero] = s[..., zero].real
    pos = np.flatnonzero(m > 0)
    neg = index(l[pos], -m[pos])
    # a_{l,m} = Re(s_{l,-m}) * sqrt2, a_{l,-m} = Im(s_{l,-m}) * sqrt2
    a[..., pos] = np.sqrt(2.0) * s[..., neg].real
    a[..., neg] = np.sqrt(2.0) * s[..., neg].imag
    return a
