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
      \begin{cases}\pi/2 & |m|=1\\ -2\cos(m\pi/2)/(m^2-1) & m \text{ even}\\
        0 & \text{else}\end{cases}

    J_\phi(m) = \int\sin\phi\cos\phi\,e^{im\phi}d\phi =
      \begin{cases}\operatorname{sign}(m)\,i\pi/4 & |m|=2\\
        -2i\sin(m\pi/2)/(m^2-4) & m \text{ odd}\\ 0 & \text{else}\end{cases}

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
Limb darkening (``shared/CONVENTIONS.md``).  The profile
:math:`\ell(\mu) = [1 - \sum_k u_k (1-\mu)^k]/N(u)` multiplies the weight μ of every
observable, so :math:`\mu\,N\ell = \sum_p a_p(u)\,\mu^p` with :math:`a_1 = 1 - \sum_k u_k`
and :math:`a_{j+1} = -\sum_{k\ge j} \binom kj (-1)^j u_k` (j ≥ 1); quadratic law:
:math:`a = (1-u_1-u_2,\; u_1+2u_2,\; -u_2)`.  The kernel of weight :math:`\mu^p` factorises
as above with :math:`\cos^p\phi` in the φ-integral and :math:`(1-u^2)^{p/2}` in the
u-integral (``power_kernel``), and the limb-darkened kernel is
:math:`\sum_p a_p(u) k^{(p)}/N(u)`, linear in *u* up to the scalar *N(u)*.

Selection rules for weight μ^p, by the same orthogonality argument written about the
line of sight: :math:`\mu^p H(\mu) = \sum_l c_l P_l(\mu)` with
:math:`c_l \propto \int_0^1 \mu^p P_l\,d\mu`, which vanishes when l > p and l − p is even
(the integrand is then even and orthogonal to every polynomial of degree < l); the
astrometric weight :math:`\mu^p\sin\theta'\cos\phi'` projects on :math:`P_l^1`, giving
:math:`\int_0^1 \mu^p(1-\mu^2)P_l'\,d\mu`, zero when l > p + 1 and l + p is odd.  So

* photometry with μ^p sees l ≤ p and every l with l − p odd;
* astrometry with μ^p sees l ≤ p + 1 and every l with l + p even (l ≥ 1).

p = 1 is the paper's odd/even picture.  The μ² term, with weight :math:`a_2 = u_1 + 2u_2`,
gives photometry every odd degree and astrometry every even degree: with any limb
darkening that has :math:`u_1 + 2u_2 \ne 0` both observables see every degree, and the
paper's odd/even split, and the rank table built on it, no longer hold
(:mod:`bayesmap.forward.identifiability`).  The μ³ term adds nothing new beyond l ≤ 4.

"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap.sphere.harmonics import degrees_orders, legendre, n_packed, packed_index
from bayesmap.util import validate as _validate
from bayesmap.util.types import ComplexArray, FloatArray

CHANNELS = ("x", "y", "flux")
#: every kernel: the three moments and ``flux_mu``, the flux with one more factor of μ
#: (F_μ of the convective blueshift, ``shared/CONVENTIONS.md``, "Radial velocities")
KERNELS = (*CHANNELS, "flux_mu")
LAWS = {"linear": 1, "quadratic": 2}  # the laws by name and their number of coefficients

__all__ = [
    "CHANNELS",
    "KERNELS",
    "LAWS",
    "degrees_seen",
    "kernel",
    "limb_darkening",
    "limb_darkening_weights",
    "nonnegative_profile",
    "normalisation",
    "phi_integral_cos",
    "phi_integral_sincos",
    "physical_limb_darkening",
    "power_kernel",
    "u_integrals",
]


def _half_circle(n: NDArray[np.int64]) -> FloatArray:
    """∫_{-π/2}^{π/2} e^{inφ} dφ for integer n, exactly: π at 0, 0 for even n,
    2(-1)^((n-1)/2)/n for odd n."""
    n = np.asarray(n, dtype=np.int64)
    out = np.zeros(n.shape)
    out[n == 0] = np.pi
    odd = n % 2 != 0
    no = n[odd]
    out[odd] = 2.0 * np.where(((no - 1) // 2) % 2 == 0, 1.0, -1.0) / no
    return out


def phi_integral_cos(m: ArrayLike, p: int = 1) -> FloatArray:
    """∫_{-π/2}^{π/2} cos^p φ e^{imφ} dφ (real), from cos^p φ = 2^{-p} Σ_q C(p,q) e^{i(p-2q)φ}."""
    m = np.abs(np.asarray(m, dtype=np.int64))  # even in m; |m| makes I_p(m) = I_p(-m) bit for bit
    total = sum(comb(p, q) * _half_circle(m + p - 2 * q) for q in range(p + 1))
    return np.asarray(total / 2.0**p, dtype=float)


def phi_integral_sincos(m: ArrayLike, p: int = 1) -> ComplexArray:
    """∫_{-π/2}^{π/2} sin φ cos^p φ e^{imφ} dφ (purely imaginary), = [I_p(m+1) − I_p(m−1)]/(2i)."""
    m = np.asarray(m, dtype=np.int64)
    return np.asarray(-0.5j * (phi_integral_cos(m + 1, p) - phi_integral_cos(m - 1, p)),
                      dtype=np.complex128)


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


def _power(p: int) -> int:
    if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1:
        raise ValueError(f"expected a power p >= 1 of mu (an integer); got {p!r}")
    return int(p)


@lru_cache(maxsize=64)
def u_integrals(L: int, p: int = 1) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The u-integrals ``(I^F_u, I^X_u, I^Y_u)`` of weight μ^p for all (l, m>=0), packed as in
    :func:`legendre`.

    Weights (1-u²)^{p/2}, (1-u²)^{(p+1)/2} and u(1-u²)^{p/2}; with P̄_lm ∝ (1-u²)^{m/2}·poly
    the integrand is a polynomial or sqrt(1-u²) times one, and the rule is exact for it.
    """
    L, p = _validate.degree(L), _power(p)
    packed_m = np.concatenate([np.arange(l + 1) for l in range(L + 1)])
    out = []
    for a, b in ((p, 0), (p + 1, 0), (p, 1)):  # (1-u^2)^{a/2} u^b for flux, x, y
        vals = np.zeros(n_packed(L))
        for parity in (0, 1):
            u, w = _rule(L + p + 4, (a + parity) % 2 == 1)  # degree <= a + b + L < 2n
            g = (1.0 - u * u) ** (a / 2.0) * u**b
            sel = packed_m % 2 == parity
            vals[sel] = ((w * g) @ legendre(L, u))[sel]
        out.append(vals)
    return out[0], out[1], out[2]


def degrees_seen(l: ArrayLike, p: int, channel: str) -> NDArray[np.bool_]:
    """Whether a weight μ^p lets ``channel`` see degree(s) ``l`` (module notes); the others
    vanish by orthogonality."""
    l = np.asarray(l)
    if channel == "flux":
        return np.asarray((l <= p) | ((l - p) % 2 == 1))
    return np.asarray((l >= 1) & ((l <= p + 1) | ((l + p) % 2 == 0)))


@lru_cache(maxsize=64)
def _power_kernels(L: int, p: int) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    l, m = degrees_orders(L)
    packed = packed_index(l, np.abs(m))
    IF, IX, IY = u_integrals(L, p)
    # P̄_l^{-m} = (-1)^m P̄_l^m (Condon–Shortley), so Y_l^{-m} = (-1)^m conj(Y_l^m).
    sign = np.where(m < 0, (-1.0) ** np.abs(m), 1.0)
    even_lm = (l - m) % 2 == 0  # u-parity: flux and x need l - m even, y odd
    kF = (np.where(even_lm & degrees_seen(l, p, "flux"), sign * IF[packed], 0.0)
          * phi_integral_cos(m, p) / np.pi)
    kX = (np.where(even_lm & degrees_seen(l, p, "x"), sign * IX[packed], 0.0)
          * phi_integral_sincos(m, p) / np.pi)
    kY = (np.where(~even_lm & degrees_seen(l, p, "y"), sign * IY[packed], 0.0)
          * phi_integral_cos(m, p) / np.pi)
    res = tuple(np.asarray(k, dtype=np.complex128) for k in (kX, kY, kF))
    for k in res:
        k.setflags(write=False)
    return res  # type: ignore[return-value]


def _channel(channel: str) -> tuple[int, int]:
    """(index among the moments' kernels, extra power of μ) of ``channel``: ``flux_mu`` is the
    flux kernel of one more power."""
    if channel not in KERNELS:
        raise ValueError(f"expected channel in {KERNELS}; got {channel!r}")
    return (2, 1) if channel == "flux_mu" else (CHANNELS.index(channel), 0)


def power_kernel(L: int, channel: str, p: int = 1) -> ComplexArray:
    """Kernel of weight μ^p (in place of μ) over the complex flat index; p = 1 is :func:`kernel`.

    ``channel="flux_mu"`` is the flux kernel of weight μ^(p+1).
    """
    h, extra = _channel(channel)
    return _power_kernels(_validate.degree(L), _power(p) + extra)[h]


def limb_darkening(u: ArrayLike) -> FloatArray:
    """Validated limb-darkening coefficients (u_1, ..., u_K) of the polynomial law, shape (..., K).

    ``()`` (or an empty array) is no limb darkening.  Raises ``ValueError`` for non-finite
    or non-numeric values, or for N(u) <= 0 (a profile whose disc-integrated flux is not positive).
    """
    arr = _validate.real_array(u, "limb_darkening") if np.size(u) else np.zeros(0)
    if arr.ndim == 0:
        arr = arr[None]
    if arr.size and np.any(normalisation(arr) <= 0):
        raise ValueError("expected limb darkening with N(u) = 1 - sum 2 u_k/((k+1)(k+2)) > 0; "
                         f"got u = {arr.tolist()}")
    return arr


_checked_law = limb_darkening  # for functions whose argument of that name hides it


def normalisation(u: ArrayLike) -> FloatArray:
    """N(u) = 1 − Σ_k 2u_k/((k+1)(k+2)) over the last axis: ∫ ℓ μ dΩ/π = 1 for a uniform map."""
    a = np.asarray(u, dtype=float)
    k = np.arange(1, a.shape[-1] + 1) if a.ndim else np.ones(1)
    return np.asarray(1.0 - np.sum(2.0 * a / ((k + 1) * (k + 2)), axis=-1))


def limb_darkening_weights(u: ArrayLike) -> FloatArray:
    """a_p(u)/N(u) for p = 1..K+1 (last axis): μ ℓ(μ) = Σ_p a_p μ^p / N(u) (module notes)."""
    a = np.asarray(u, dtype=float)
    K = a.shape[-1]
    out = np.zeros(a.shape[:-1] + (K + 1,))
    out[..., 0] = 1.0 - np.sum(a, axis=-1)
    for j in range(1, K + 1):
        out[..., j] = -sum(comb(k, j) * (-1.0) ** j * a[..., k - 1] for k in range(j, K + 1))
    return out / normalisation(a)[..., None]


def kernel(L: int, channel: str, limb_darkening: ArrayLike = ()) -> ComplexArray:
    """Kernel vector :math:`k^h_{lm}` over the complex flat index for ``channel``.

    Parameters
    ----------
    L : int
        Maximum degree.
    channel : {"x", "y", "flux", "flux_mu"}
        Sky X moment, sky Y moment, flux, or F_μ = (1/π)∫ I ℓ(μ) μ² dS (the flux with one
        more factor of μ, for the convective blueshift).
    limb_darkening : sequence of float
        Coefficients (u_1, ..., u_K) of the polynomial law (``shared/CONVENTIONS.md``);
        ``()`` is none (ℓ = 1).

    Returns
    -------
    ndarray, shape ((L+1)**2,), complex (read-only and cached without limb darkening).
    """
    L = _validate.degree(L)
    _channel(channel)
    u = _checked_law(limb_darkening)
    if u.ndim != 1:
        raise ValueError("expected limb_darkening as one sequence (u_1, ..., u_K); "
                         f"got shape {u.shape}")
    if not u.size:
        return power_kernel(L, channel, 1)
    w = limb_darkening_weights(u)
    total = sum(w[p - 1] * power_kernel(L, channel, p) for p in range(1, u.size + 2))
    return np.asarray(total)


def nonnegative_profile(u: ArrayLike) -> bool:
    """Whether ℓ(μ) ≥ 0 on [0, 1] (checked at 2001 points: the profile is a polynomial of
    degree K)."""
    a = np.asarray(u, dtype=float).ravel()
    mu = np.linspace(0.0, 1.0, 2001)
    return bool(np.all(1.0 - sum(a[k] * (1.0 - mu) ** (k + 1) for k in range(a.size)) >= -1e-12))


def physical_limb_darkening(u: ArrayLike) -> NDArray[np.bool_]:
    """Whether each law (..., K) is physical: ℓ ≥ 0 and decreasing toward the limb.

    Linear: 0 ≤ u₁ ≤ 1.  Quadratic: the triangle u₁ ≥ 0, u₁ + u₂ ≤ 1, u₁ + 2u₂ ≥ 0
    (Kipping 2013; uniform on it is his uniform prior in (q₁, q₂)).  Longer laws: no
    constraint is imposed.
    """
    a = np.asarray(u, dtype=float)
    if a.shape[-1] == 1:
        return np.asarray((a[..., 0] >= 0) & (a[..., 0] <= 1))
    if a.shape[-1] == 2:
        return np.asarray((a[..., 0] >= 0) & (a[..., 0] + a[..., 1] <= 1)
                          & (a[..., 0] + 2 * a[..., 1] >= 0))
    return np.ones(a.shape[:-1], dtype=bool)
