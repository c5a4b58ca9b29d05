r"""Astrometric and photometric kernels of each complex harmonic (paper Sec. 2.3, App. B).

A kernel is the observable of one un-rotated harmonic seen from +x (β = 0, t = t0):

.. math::

    k^F_{lm} = \frac1\pi\int_{\mu>0} \mu\,Y_l^m\,d\Omega,\qquad
    k^X_{lm} = \frac1\pi\int_{\mu>0} \mu\,y\,Y_l^m\,d\Omega,\qquad
    k^Y_{lm} = \frac1\pi\int_{\mu>0} \mu\,z\,Y_l^m\,d\Omega,

with :math:`\mu = \sin\theta\cos\phi`, :math:`y = \sin\theta\sin\phi`, :math:`z=\cos\theta`.
Each factorises into a φ-integral over :math:`[-\pi/2, \pi/2]` and a u-integral
(:math:`u=\cos\theta`) of the normalised Legendre function :math:`\bar P_l^m`:

.. math::

    k^F = I^F_u\,I_\phi(m)/\pi,\quad k^X = I^X_u\,J_\phi(m)/\pi,\quad k^Y = I^Y_u\,I_\phi(m)/\pi,

    I_\phi(m) = \int\cos\phi\,e^{im\phi}d\phi =
      \begin{cases}\pi/2 & |m|=1\\ -2\cos(m\pi/2)/(m^2-1) & m \text{ even}\\ 0 & \text{else}\end{cases}

    J_\phi(m) = \int\sin\phi\cos\phi\,e^{im\phi}d\phi =
      \begin{cases}\operatorname{sign}(m)\,i\pi/4 & |m|=2\\ -2i\sin(m\pi/2)/(m^2-4) & m \text{ odd}\\ 0 & \text{else}\end{cases}

    I^F_u = \int_{-1}^1\!\sqrt{1-u^2}\,\bar P_l^m du,\quad
    I^X_u = \int_{-1}^1\!(1-u^2)\,\bar P_l^m du,\quad
    I^Y_u = \int_{-1}^1\! u\sqrt{1-u^2}\,\bar P_l^m du.

The paper prints :math:`J_\phi(\pm2) = i\pi/4` for both signs; the integrand is odd in m,
so :math:`J_\phi(-2) = -i\pi/4` (a brute-force test checks this).

Beyond parity, the surviving u-integrals vanish by orthogonality: with
:math:`\bar P_l^m \propto (1-u^2)^{m/2} d^m P_l/du^m` and *m* times integrating by parts,
:math:`I^X_u(l, \pm2)`, :math:`I^Y_u(l, \pm1)` and :math:`I^F_u(l, \pm1)` reduce to
:math:`\int P_l\,q(u)\,du` with *q* of degree 2 (X, Y) or 1 (F), zero for l > 2
(astrometry) and l > 1 (photometry).  With the φ-integrals this gives the paper's
rules: astrometry sees only odd l and l = 2, photometry only even l and l = 1.

The u-integrands are :math:`(1-u^2)^{p/2}` times a polynomial.  For integer powers we
use Gauss–Legendre, for half-integer powers Gauss–Chebyshev of the second kind; both
are exact for the degree involved (a "proven quadrature"), and a test checks them
against sympy's exact integrals.  Selection rules are applied exactly: a kernel that
parity or the φ-integral makes zero is stored as 0.0.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from bayesmap import _validate
from bayesmap._types import ComplexArray, FloatArray
from bayesmap.harmonics import degrees_orders, legendre, n_packed, packed_index

CHANNELS = ("x", "y", "flux")

__all__ = ["CHANNELS", "kernel", "phi_integral_cos", "phi_integral_sincos", "u_integrals"]


def phi_integral_cos(m: NDArray[np.int64]) -> FloatArray:
    """Closed form of ∫_{-π/2}^{π/2} cos φ e^{imφ} dφ (real)."""
    m = np.asarray(m)
    out = np.zeros(m.shape)
    out[np.abs(m) == 1] = np.pi / 2
    even = m % 2 == 0
    me = m[even].astype(float)
    out[even] = -2.0 * np.cos(me * np.pi / 2) / (me * me - 1.0)
    return out


def phi_integral_sincos(m: NDArray[np.int64]) -> ComplexArray:
    """Closed form of ∫_{-π/2}^{π/2} sin φ cos φ e^{imφ} dφ (purely imaginary)."""
    m = np.asarray(m)
    out = np.zeros(m.shape, dtype=np.complex128)
    two = np.abs(m) == 2
    out[two] = 1j * np.sign(m[two]) * np.pi / 4
    odd = m % 2 != 0
    mo = m[odd].astype(float)
    out[odd] = -2j * np.sin(mo * np.pi / 2) / (mo * mo - 4.0)
    return out


def _rule(n: int, half_integer: bool) -> tuple[FloatArray, FloatArray]:
    """Nodes u and weights w with Σ w g(u) = ∫ g du, exact for the integrand class.

    ``half_integer`` False: g polynomial of degree < 2n (Gauss–Legendre).
    ``half_integer`` True: g = sqrt(1-u²)·poly of degree < 2n (Gauss–Chebyshev U); the
    rule is written for g itself, i.e. weights π/(n+1)·sin θ_i.
    """
    if not half_integer:
        return np.polynomial.legendre.leggauss(n)
    theta = np.arange(1, n + 1) * np.pi / (n + 1)
    return np.cos(theta), np.pi / (n + 1) * np.sin(theta)


@lru_cache(maxsize=16)
def u_integrals(L: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The three u-integrals ``(I^F_u, I^X_u, I^Y_u)`` for all (l, m>=0) packed as in :func:`legendre`."""
    L = _validate.degree(L)
    n = L // 2 + 4
    out = []
    # weight power p/2 for (flux, x, y): sqrt(1-u^2), (1-u^2), u sqrt(1-u^2)
    for weight_even_power, weight in ((False, lambda u: np.sqrt(1 - u * u)),
                                      (True, lambda u: 1 - u * u),
                                      (False, lambda u: u * np.sqrt(1 - u * u))):
        vals = np.zeros(n_packed(L))
        for parity in (0, 1):
            # P̄_lm carries (1-u^2)^{m/2}; the total power is an integer iff (m + weight) is even.
            half = (parity == 0) != weight_even_power  # m even & half-power weight -> half-integer
            u, w = _rule(n + L // 2 + 2, half)
            P = legendre(L, u)
            I = (w * weight(u)) @ P
            packed_m = np.concatenate([np.arange(l + 1) for l in range(L + 1)])
            sel = packed_m % 2 == parity
            vals[sel] = I[sel]
        out.append(vals)
    return out[0], out[1], out[2]


@lru_cache(maxsize=16)
def _kernels(L: int) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    l, m = degrees_orders(L)
    packed = packed_index(l, np.abs(m))
    IF, IX, IY = u_integrals(L)
    # P̄_l^{-m} = (-1)^m P̄_l^m (Condon–Shortley), so Y_l^{-m} = (-1)^m conj(Y_l^m).
    sign = np.where(m < 0, (-1.0) ** np.abs(m), 1.0)
    even_lm = (l - m) % 2 == 0
    # Degree rules (orthogonality, see the module notes): astrometry is blind to even l > 2
    # and to l = 0, photometry to odd l > 1.
    astro = (l % 2 == 1) | (l == 2)
    phot = (l % 2 == 0) | (l == 1)
    kF = np.where(even_lm & phot, sign * IF[packed], 0.0) * phi_integral_cos(m) / np.pi
    kX = np.where(even_lm & astro, sign * IX[packed], 0.0) * phi_integral_sincos(m) / np.pi
    kY = np.where(~even_lm & astro, sign * IY[packed], 0.0) * phi_integral_cos(m) / np.pi
    res = tuple(np.asarray(k, dtype=np.complex128) for k in (kX, kY, kF))
    for k in res:
        k.setflags(write=False)
    return res  # type: ignore[return-value]


def kernel(L: int, channel: str) -> ComplexArray:
    """Kernel vector :math:`k^h_{lm}` over the complex flat index for ``channel``.

    Parameters
    ----------
    L : int
        Maximum degree.
    channel : {"x", "y", "flux"}
        Sky X moment, sky Y moment or flux.

    Returns
    -------
    ndarray, shape ((L+1)**2,), complex (read-only, cached).
    """
    L = _validate.degree(L)
    if channel not in CHANNELS:
        raise ValueError(f"expected channel in {CHANNELS}; got {channel!r}")
    return _kernels(L)[CHANNELS.index(channel)]
