r"""The forward operator :math:`A(\beta) = W\,B(\beta)` (paper Sec. 2.4, App. A).

Geometry (binding, ``shared/CONVENTIONS.md``): a body direction **n** is seen at
:math:`R(t)\mathbf n` with :math:`R(t) = R_y(\beta) R_z(\omega(t-t_0))`; the observer is
on +x, sky X is 3-D *y* and sky Y is 3-D *z*.  Writing the rotated map in the sky frame
and using :math:`D^l_{mm'}(0, \beta, \omega\tau) = d^l_{mm'}(\beta)e^{-im'\omega\tau}`,
every observable :math:`h \in \{X, Y, F\}` is

.. math::

    h(t) = \sum_{l,m} e^{-im\omega(t-t_0)}\,c^h_{lm}(\beta)\,s_{lm},\qquad
    \mathbf c^h_l(\beta) = d^l(-\beta)\,\mathbf k^h_l ,

so harmonic order *m* oscillates as :math:`e^{-im\omega(t-t_0)}`.  The paper writes
:math:`e^{+im\omega t}`, the same model with time reversed; its :math:`d^l(-\beta)`
mixing is unchanged.  This module follows the conventions.

Because :math:`d^l(-\beta) = \mathrm{diag}(i^m)\,\Delta^T\mathrm{diag}(e^{ik\beta})\,\Delta\,
\mathrm{diag}(i^{-m'})`, each rotated kernel is a trigonometric polynomial in β,
:math:`c^h_{lm}(\beta) = \sum_{k=-l}^{l} T^h_{lm,k} e^{ik\beta}`, with a β-independent
table *T* (cached).  Many β cost one matrix product.

Real form.  On real coefficients *a* and with the real sinusoids
``W = [1, cos ωτ, sin ωτ, cos 2ωτ, sin 2ωτ, ...]`` the same model is ``A = W @ B``
with, for order ``f > 0`` and :math:`g = \sqrt2(-1)^f c_{l,f}`,

``B[cos f, (l, f)] = Re g``, ``B[sin f, (l, f)] = Im g``,
``B[cos f, (l, -f)] = Im g``, ``B[sin f, (l, -f)] = -Re g`` and ``B[1, (l, 0)] = c_{l,0}``.

Coefficient (l, m) touches only frequency |m|, so *B* is block-sparse by frequency.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap.sphere.harmonics import degree_of, degrees_orders, index, n_packed, packed_index
from bayesmap.sphere.kernels import CHANNELS, KERNELS, limb_darkening_weights, power_kernel
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.sphere.rotation import delta
from bayesmap.util import validate as _validate
from bayesmap.util.types import ComplexArray, FloatArray

KINDS = {
    "astrometry": ("x", "y"),
    "photometry": ("flux",),
    "x": ("x",),
    "y": ("y",),
    "flux": ("flux",),
    "flux_mu": ("flux_mu",),
}

__all__ = [
    "KINDS",
    "complex_sensitivity",
    "complex_sinusoids",
    "cos_row",
    "design_matrix",
    "design_matrix_gradient",
    "factorized",
    "observables",
    "projected_design",
    "rotated_kernels",
    "rv_weights",
    "sensitivity",
    "sin_row",
    "sinusoids",
]


def cos_row(f: ArrayLike) -> NDArray[np.int64]:
    """Row of ``cos f φ`` in :func:`sinusoids` and in *B* (f >= 1); row 0 is the constant."""
    return 2 * np.asarray(f, dtype=np.int64) - 1


def sin_row(f: ArrayLike) -> NDArray[np.int64]:
    """Row of ``sin f φ`` in :func:`sinusoids` and in *B* (f >= 1)."""
    return 2 * np.asarray(f, dtype=np.int64)


def _phase(times: ArrayLike, period: float, t0: float) -> FloatArray:
    t = _validate.times(times)
    P = _validate.positive_scalar(period, "period")
    t0 = _validate.finite_scalar(t0, "t0")
    return 2.0 * np.pi * (t - t0) / P


def sinusoids(times: ArrayLike, L: int, period: float = 1.0, t0: float = 0.0) -> FloatArray:
    """Real sinusoid matrix *W*, shape (N, 2L+1): ``[1, cos φ, sin φ, ..., cos Lφ, sin Lφ]``.

    Here ``φ = 2π (t - t0) / period``.  Times may be arbitrary and non-uniform.
    """
    L = _validate.degree(L)
    ph = _phase(times, period, t0)
    f = np.arange(1, L + 1)
    W = np.empty((ph.size, 2 * L + 1))
    W[:, 0] = 1.0
    W[:, cos_row(f)] = np.cos(ph[:, None] * f)
    W[:, sin_row(f)] = np.sin(ph[:, None] * f)
    return W


def complex_sinusoids(
    times: ArrayLike, L: int, period: float = 1.0, t0: float = 0.0
) -> ComplexArray:
    """The paper's complex *W*, shape (N, 2L+1), columns ``exp(-i m ω (t - t0))`` for m = -L..L.

    The sign of the exponent follows the conventions (the paper's is +).
    """
    L = _validate.degree(L)
    ph = _phase(times, period, t0)
    return np.exp(-1j * ph[:, None] * np.arange(-L, L + 1))


# c^X is purely imaginary and c^Y, c^F are real (d is real, k^X imaginary, k^Y and k^F real).
_CHANNEL_PHASE = {"x": 1j, "y": 1.0, "flux": 1.0, "flux_mu": 1.0}


@lru_cache(maxsize=32)
def _trig_tables(L: int, power: int = 1) -> FloatArray:
    """Real tables T[h, 0|1, p, k] of the rotated kernels as trigonometric polynomials in β.

    c^h_p(β)/phase_h = Σ_k T[h,0,p,k] cos kβ + T[h,1,p,k] sin kβ, where h is the channel, p
    the packed (l, m>=0) index and k = -L..L; the kernel is that of weight μ^power
    (:func:`bayesmap.sphere.kernels.power_kernel`).
    """
    T = np.zeros((len(KERNELS), 2, n_packed(L), 2 * L + 1))
    for h, ch in enumerate(KERNELS):
        k_all = power_kernel(L, ch, power) / _CHANNEL_PHASE[ch]
        for l in range(L + 1):
            D = delta(l)
            ms = np.arange(-l, l + 1)
            k_l = k_all[l * l : (l + 1) ** 2]
            u = D @ ((1j) ** (-ms % 4) * k_l)  # u_k = Σ_m' Δ_km' i^{-m'} k_m'
            block = (((1j) ** (ms % 4))[:, None] * D.T * u[None, :])[l:]  # T_mk = i^m Δ_km u_k
            p0 = int(packed_index(l, 0))
            T[h, 0, p0 : p0 + l + 1, L - l : L + l + 1] = block.real
            T[h, 1, p0 : p0 + l + 1, L - l : L + l + 1] = -block.imag
    T.setflags(write=False)
    return T


@lru_cache(maxsize=64)
def _stacked_table(L: int, ids: tuple[int, ...]) -> FloatArray:
    """:func:`_trig_tables` of the channels ``ids`` as one (2(2L+1), h * npos) matrix.

    Cos rows first, then sin rows.
    """
    T = _trig_tables(L)[list(ids)]  # (h, 2, npos, k)
    shape = (2 * (2 * L + 1), len(ids) * n_packed(L))
    out = np.ascontiguousarray(T.transpose(1, 3, 0, 2).reshape(shape))
    out.setflags(write=False)
    return out


def _channel_ids(channels: tuple[str, ...] | list[str]) -> list[int]:
    out = []
    for c in channels:
        if c not in KERNELS:
            raise ValueError(f"expected channels from {KERNELS}; got {c!r}")
        out.append(KERNELS.index(c))
    return out


def rotated_kernels(
    L: int, beta: ArrayLike, channels: tuple[str, ...] = CHANNELS, *, derivative: bool = False,
    limb_darkening: ArrayLike = (),
) -> ComplexArray:
    """:math:`c^h_{lm}(\beta) = [d^l(-\beta)k^h_l]_m` for m >= 0, packed (l, m) index.

    Returns shape ``beta.shape + (len(channels), (L+1)(L+2)/2)``; with ``derivative``
    the exact β-derivative instead.  ``limb_darkening`` is (u_1, ..., u_K), or an array
    ``beta.shape + (K,)`` of one law per β: the kernels are then Σ_p a_p(u) k^(p)/N(u)
    (:mod:`bayesmap.sphere.kernels`), the rotated pieces of each power mixed per β.
    """
    real, phase = rotated_kernel_parts(
        L, beta, channels, derivative=derivative, limb_darkening=limb_darkening
    )
    return cast(ComplexArray, phase * real)  # real if no x


def rotated_kernel_parts(
    L: int, beta: ArrayLike, channels: tuple[str, ...] = CHANNELS, *, derivative: bool = False,
    limb_darkening: ArrayLike = (),
) -> tuple[FloatArray, NDArray[Any]]:
    """:func:`rotated_kernels` as (real table, per-channel phase (h, 1)).

    c = phase · real (x: i, else 1).
    """
    L, b = _validate.degree(L), _validate.latitude_of_sub_observer(beta)
    ids = tuple(_channel_ids(channels))
    u = _limb_darkening(limb_darkening)
    return kernel_parts(L, b, ids, u, derivative)


def kernel_parts(
    L: int, b: FloatArray, ids: tuple[int, ...], u: FloatArray, derivative: bool = False
) -> tuple[FloatArray, NDArray[Any]]:
    """:func:`rotated_kernel_parts` of validated input.

    β in [−π/2, π/2], channel indices, u as an array.
    """
    phase = np.array([_CHANNEL_PHASE[KERNELS[i]] for i in ids])[:, None]
    k = np.arange(-L, L + 1)
    kb = b[..., None] * k
    cos, sin = np.cos(kb), np.sin(kb)
    if derivative:
        cos, sin = -k * sin, k * cos
    if not u.size:
        # one contraction with the stacked table: [cos kβ, sin kβ] (..., 2k) · (2k, h * npos)
        cs = np.concatenate([cos, sin], axis=-1)
        # one small product per β (not one matmul over all): every β sums in the same order,
        # alone or batched
        out = np.matmul(cs[..., None, :], _stacked_table(L, ids))[..., 0, :]
        return out.reshape(out.shape[:-1] + (len(ids), n_packed(L))), phase
    if u.shape[:-1] not in ((), b.shape):
        raise ValueError(
            f"expected limb_darkening of shape (K,) or {b.shape + (u.shape[-1],)} "
            f"for beta of shape {b.shape}; got {u.shape}"
        )
    w = limb_darkening_weights(u)  # (..., P)
    powers = range(1, w.shape[-1] + 1)
    T = np.stack([_trig_tables(L, p)[list(ids)] for p in powers])  # (P, h, 2, np, k)
    Tw = np.einsum("...P,Phcpk->...hcpk", w, T)
    return (np.einsum("...hpk,...k->...hp", Tw[..., 0, :, :], cos)
            + np.einsum("...hpk,...k->...hp", Tw[..., 1, :, :], sin)), phase


def _real_layout(L: int) -> tuple[NDArray[np.int64], ...]:
    l, m = degrees_orders(L)
    zero = np.flatnonzero(m == 0)
    pos = np.flatnonzero(m > 0)
    neg = index(l[pos], -m[pos])
    return zero, packed_index(l[zero], 0), pos, neg, packed_index(l[pos], m[pos]), m[pos]


def _real_from_rotated(L: int, c: ComplexArray) -> FloatArray:
    """Real B (..., 2L+1, n) from packed rotated kernels c (..., npos)."""
    zero, pz, pos, neg, pp, f = _real_layout(L)
    B = np.zeros(c.shape[:-1] + (2 * L + 1, (L + 1) ** 2))
    B[..., 0, zero] = c[..., pz].real
    g = np.sqrt(2.0) * (-1.0) ** f * c[..., pp]
    B[..., cos_row(f), pos] = g.real
    B[..., sin_row(f), pos] = g.imag
    B[..., cos_row(f), neg] = g.imag
    B[..., sin_row(f), neg] = -g.real
    return B


def sensitivity(
    L: int, beta: ArrayLike, channels: tuple[str, ...] = CHANNELS, *, derivative: bool = False,
    limb_darkening: ArrayLike = (),
) -> FloatArray:
    """Real sensitivity matrices *B(β)*, shape ``beta.shape + (n_channels, 2L+1, (L+1)**2)``.

    Rows follow :func:`sinusoids`; columns are real coefficients.  With ``derivative``
    returns :math:`\\partial B/\\partial\\beta` (exact); ``limb_darkening`` as in
    :func:`rotated_kernels`.
    """
    c = rotated_kernels(L, beta, channels, derivative=derivative, limb_darkening=limb_darkening)
    return _real_from_rotated(_validate.degree(L), c)


def complex_sensitivity(
    L: int, beta: ArrayLike, channel: str, limb_darkening: ArrayLike = ()
) -> ComplexArray:
    """The paper's *B^h_β* on complex coefficients, shape ``beta.shape + (2L+1, (L+1)**2)``.

    Rows m = -L..L multiply ``exp(-i m ω τ)`` from :func:`complex_sinusoids`; entry
    ``[m, (l, m)] = [d^l(-β) k^h_l]_m`` and zero elsewhere.
    """
    L = _validate.degree(L)
    c = rotated_kernels(L, beta, (channel,), limb_darkening=limb_darkening)[..., 0, :]
    l, m = degrees_orders(L)
    p = packed_index(l, np.abs(m))
    vals = np.where(m >= 0, c[..., p], (-1.0) ** np.abs(m) * np.conj(c[..., p]))
    B = np.zeros(c.shape[:-1] + (2 * L + 1, (L + 1) ** 2), dtype=np.complex128)
    B[..., m + L, np.arange(m.size)] = vals
    return B


def factorized(
    L: int, beta: ArrayLike, times: ArrayLike, period: float = 1.0, t0: float = 0.0,
    kind: str = "astrometry", limb_darkening: ArrayLike = (),
) -> tuple[FloatArray, FloatArray]:
    """The factorised form ``(W, B)`` with ``design_matrix == concatenate([W @ B[c] for c])``.

    ``W`` has shape (N, 2L+1); ``B`` has shape ``beta.shape + (n_channels, 2L+1, n)``.
    """
    channels = _kind(kind)
    W = sinusoids(times, L, period, t0)
    return W, sensitivity(L, beta, channels, limb_darkening=limb_darkening)


def _kind(kind: str) -> tuple[str, ...]:
    if kind in ("celestial", "along_scan", "rv"):
        raise ValueError(
            f"expected kind in {sorted(KINDS)} here; kind={kind!r} needs design_matrix"
        )
    if kind not in KINDS:
        raise ValueError(f"expected kind in {sorted(KINDS)}; got {kind!r}")
    return KINDS[kind]


@lru_cache(maxsize=16)
def _sparse_rows(L: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The (at most two) rows of B that column (l, m) touches.

    These are cos |m| and sin |m| (m = 0: row 0).
    """
    _, m = degrees_orders(L)
    am = np.abs(m)
    r1 = np.where(am == 0, 0, cos_row(am))
    r2 = np.where(am == 0, 0, sin_row(am))
    return r1, r2


def _times_b(W: FloatArray, B: FloatArray) -> FloatArray:
    """W @ B (..., N, n) using B's two non-zeros per column.

    Two multiply-adds per entry, not 2L+1.
    """
    L = (W.shape[1] - 1) // 2
    r1, r2 = _sparse_rows(L)
    cols = np.arange(r1.size)
    b1 = B[..., r1, cols]
    b2 = np.where(r1 == r2, 0.0, B[..., r2, cols])
    return W[:, r1] * b1[..., None, :] + W[:, r2] * b2[..., None, :]


def _stack(W: FloatArray, B: FloatArray) -> FloatArray:
    A = _times_b(W, B)  # (..., channels, N, n)
    return A.reshape(A.shape[:-3] + (A.shape[-3] * A.shape[-2], A.shape[-1]))


def _sky_angle(value: ArrayLike, name: str, *, lo: float, hi: float, what: str) -> FloatArray:
    a = _validate.real_array(value, name)
    bad = (a < lo) | (a >= hi)
    if np.any(bad):
        worst = float(a.ravel()[np.flatnonzero(bad.ravel())[0]])
        raise ValueError(f"expected {name} in {what} (radians); got {worst}")
    return a


def _position_angle(kind: str, position_angle: float, scan_angle: ArrayLike | None
                    ) -> float | None:
    """Ω for the sky-frame kinds ('celestial', 'along_scan'); None, after refusing Ω and ψ,
    for the spin-frame ones."""
    if kind not in ("celestial", "along_scan"):
        if position_angle != 0.0 or scan_angle is not None:
            raise ValueError(
                "expected position_angle and scan_angle only with kind='celestial' or "
                f"'along_scan'; kind={kind!r} is in the frame of the projected spin axis"
            )
        return None
    return float(_sky_angle(position_angle, "position_angle", lo=0.0, hi=2 * np.pi,
                            what="[0, 2π)"))


def _scan_angles(kind: str, scan_angle: ArrayLike | None, n: int) -> FloatArray | None:
    """ψ per epoch for kind 'along_scan', validated against the ``n`` times; None for
    'celestial', which takes none."""
    if kind == "celestial":
        if scan_angle is not None:
            raise ValueError(
                "expected no scan_angle for kind='celestial' (it is for 'along_scan'); got one"
            )
        return None
    if scan_angle is None:
        raise ValueError(f"expected scan_angle of shape ({n},) for kind='along_scan'; got none")
    psi = _sky_angle(scan_angle, "scan_angle", lo=-2 * np.pi, hi=2 * np.pi, what="[-2π, 2π)")
    if psi.shape != (n,):
        raise ValueError(
            f"expected scan_angle of shape ({n},) matching times (N={n}); got {psi.shape}"
        )
    return psi


def _rv_velocities(kind: str, equatorial_velocity: float | None, convective_blueshift: float
                   ) -> tuple[float, float] | None:
    """(v_eq in km/s, δV_c in m/s) for kind 'rv', validated; None, after refusing them, for the
    other kinds."""
    if kind != "rv":
        if equatorial_velocity is not None or convective_blueshift != 0.0:
            raise ValueError("expected equatorial_velocity and convective_blueshift only with "
                             f"kind='rv'; got them with kind={kind!r}")
        return None
    if equatorial_velocity is None:
        raise ValueError("expected equatorial_velocity (v_eq = 2πR★/P, km/s) for kind='rv'; "
                         "got none")
    v = _validate.finite_scalar(equatorial_velocity, "equatorial_velocity")
    dv = _validate.finite_scalar(convective_blueshift, "convective_blueshift")
    if v < 0 or dv < 0:
        raise ValueError("expected equatorial_velocity >= 0 (km/s) and convective_blueshift >= 0 "
                         f"(m/s, the quiet photosphere's blueshift); got {v!r} and {dv!r}")
    return v, dv


def rv_weights(beta: ArrayLike, equatorial_velocity: ArrayLike, convective_blueshift: ArrayLike
               ) -> tuple[FloatArray, FloatArray]:
    """The weights (w_X, w_F_μ) of the RV's linear form w_X·X − ... : ``1000 v_eq cos β`` (m/s per
    stellar radius of X) and ``−δV_c`` (``shared/CONVENTIONS.md``, "Radial velocities")."""
    b = np.asarray(beta, dtype=float)
    return 1000.0 * np.asarray(equatorial_velocity, dtype=float) * np.cos(b), \
        -np.asarray(convective_blueshift, dtype=float) + 0.0 * b


def design_matrix(
    L: int, beta: ArrayLike, times: ArrayLike, period: float = 1.0, t0: float = 0.0,
    kind: str = "astrometry", *, position_angle: float = 0.0, scan_angle: ArrayLike | None = None,
    limb_darkening: ArrayLike = (), equatorial_velocity: float | None = None,
    convective_blueshift: float = 0.0,
) -> FloatArray:
    r"""Design matrix on real coefficients: ``design_matrix(...) @ coeffs`` gives the observables.

    Parameters
    ----------
    L : int
        Maximum degree (``L >= 0``).
    beta : float or array_like
        Latitude of the sub-observer point in radians, in [-π/2, π/2].  An array of
        shape (K,) gives K matrices at once.
    times : array_like, shape (N,)
        Observation times (any units, any spacing).
    period, t0 : float
        Rotation period (> 0) and reference epoch, in the units of ``times``.
    kind : str
        One of ``"astrometry"``, ``"photometry"``, ``"x"``, ``"y"``, ``"flux"``,
        ``"flux_mu"``, ``"celestial"``, ``"along_scan"`` and ``"rv"``.
        ``"astrometry"``: shape (2N, n), rows 0..N-1 are X(t_k), rows N..2N-1 are Y(t_k),
        first moments in stellar radii.  ``"photometry"``: shape (N, n), flux with a
        uniform unit map giving F = 1.  ``"celestial"``: shape (2N, n), rows Δα*(t_k)
        then Δδ(t_k), in stellar radii, for the projected spin axis at position angle
        Ω (``shared/CONVENTIONS.md``):

        .. math:: \Deltalpha^* = -X\cos\Omega + Y\sin\Omega,\qquad
                  \Delta\delta = X\sin\Omega + Y\cos\Omega.

        ``"along_scan"``: shape (N, n), row k the Gaia along-scan abscissa
        :math:`w_k = X\sin(\Omega-\psi_k) + Y\cos(\Omega-\psi_k)` at scan angle ψ_k.
        ``"flux_mu"``: shape (N, n), :math:`F_\mu = (1/\pi)\int I\ell\mu^2 dS`.
        ``"rv"``: shape (N, n), the radial velocity's linear form in m/s, positive receding,
        :math:`1000\,v_{eq}\cos\beta\,X - \delta V_c F_\mu` (the exact RV divides it by F).
    position_angle : float
        Ω in [0, 2π), from celestial north through east (``celestial``, ``along_scan``).
    scan_angle : array_like (N,)
        ψ_k in [-2π, 2π), from north through east (``along_scan`` only).
    limb_darkening : sequence of float
        (u_1, ..., u_K) of the polynomial law ℓ(μ) = [1 − Σ u_k (1 − μ)^k]/N(u) for every
        kind (``shared/CONVENTIONS.md``); ``()`` is none.  A uniform map keeps F = 1.
    equatorial_velocity : float
        v_eq = 2πR★/P in km/s (``rv`` only, required there).
    convective_blueshift : float
        δV_c ≥ 0, the quiet photosphere's convective blueshift in m/s (``rv`` only).

    Returns
    -------
    ndarray, shape ``beta.shape + (rows, (L+1)**2)``

    Raises
    ------
    ValueError
        Negative or non-integer ``L``, non-finite or empty times, ``period <= 0``,
        β, Ω or ψ out of range, a scan angle per epoch missing or of the wrong shape,
        an unknown ``kind``, or limb darkening that is not finite or has N(u) <= 0;
        ``rv`` without ``equatorial_velocity``, or velocities given for another kind.
    """
    om = _position_angle(kind, position_angle, scan_angle)
    rv = _rv_velocities(kind, equatorial_velocity, convective_blueshift)
    if rv is not None:
        W, B = factorized(L, beta, times, period, t0, "x", limb_darkening)
        Bmu = sensitivity(L, beta, ("flux_mu",), limb_darkening=limb_darkening)
        wx, wf = rv_weights(beta, *rv)
        return _stack(W, wx[..., None, None, None] * B + wf[..., None, None, None] * Bmu)
    if om is None:
        W, B = factorized(L, beta, times, period, t0, kind, limb_darkening)
        return _stack(W, B)
    A = design_matrix(L, beta, times, period, t0, "astrometry", limb_darkening=limb_darkening)
    n = A.shape[-2] // 2
    AX, AY = A[..., :n, :], A[..., n:, :]
    psi = _scan_angles(kind, scan_angle, n)
    if psi is None:
        d_ra = -np.cos(om) * AX + np.sin(om) * AY  # Δα*
        d_dec = np.sin(om) * AX + np.cos(om) * AY  # Δδ
        return np.concatenate([d_ra, d_dec], axis=-2)
    return np.sin(om - psi)[:, None] * AX + np.cos(om - psi)[:, None] * AY


@lru_cache(maxsize=16)
def _order_sums(L: int) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64], FloatArray]:
    """Index tables of :func:`observables` over the packed (l, m >= 0) index.

    Returns (one-hot (npos, L+1) of each packed (l, m >= 0) to its order, flat index of
    (l, m), of (l, -m), signs).
    """
    l, m = degrees_orders(L)
    keep = m >= 0
    lp, mp = l[keep], m[keep]
    order = packed_index(lp, mp)
    onehot = np.zeros((n_packed(L), L + 1))
    onehot[order, mp] = 1.0
    pos = np.zeros(n_packed(L), dtype=np.int64)
    neg = np.zeros(n_packed(L), dtype=np.int64)
    pos[order] = index(lp, mp)
    neg[order] = index(lp, -mp)
    sign = np.zeros(n_packed(L))
    sign[order] = np.where(mp == 0, 1.0, np.sqrt(2.0) * (-1.0) ** mp)
    onehot.setflags(write=False)
    return onehot, pos, neg, sign


def observables(
    coeffs: ArrayLike, beta: ArrayLike, times: ArrayLike, period: float = 1.0, t0: float = 0.0, *,
    kind: str = "astrometry", position_angle: float = 0.0, scan_angle: ArrayLike | None = None,
    limb_darkening: ArrayLike = (), equatorial_velocity: float | None = None,
    convective_blueshift: float = 0.0,
) -> FloatArray:
    r"""The observables ``design_matrix(L, beta, times, ...) @ coeffs``, without forming the matrix.

    Per channel the map's frequency amplitudes
    :math:`z_f = \sum_{l\ge f} g_{lf}\,(s_{l,f} - i s_{l,-f})`,
    :math:`g_{lf} = \sqrt2(-1)^f c_{lf}(\beta)` (:math:`g_{l0} = c_{l0}`), are ``B(β)·s`` in complex
    form (:func:`rotated_kernels`, O(L³) per β), and then

    .. math:: h(t) = \mathrm{Re}\sum_{f=0}^{L} \bar z_f\, e^{if\omega(t-t_0)},

    O(N·L) with the powers of :math:`e^{i\omega(t-t_0)}`, instead of the O(N·L²) of
    building *A*.  Sky kinds combine the X and Y series as :func:`design_matrix` does.

    Parameters
    ----------
    coeffs : array_like, shape ((L+1)**2,)
        Real coefficients; they fix L.
    beta, times, period, t0, kind, position_angle, scan_angle, limb_darkening
        As in :func:`design_matrix` (β may be an array of shape (K,)).
    equatorial_velocity, convective_blueshift
        As in :func:`design_matrix` (kind ``"rv"``).

    Returns
    -------
    ndarray, shape ``beta.shape + (rows,)``
        The rows of :func:`design_matrix` for the same arguments.

    Raises
    ------
    ValueError
        ``coeffs`` not a real vector of length (L+1)**2, and everything
        :func:`design_matrix` refuses, with the same messages.
    """
    s = _validate.real_array(coeffs, "coeffs")
    if s.ndim != 1:
        raise ValueError(f"expected coeffs of shape ((L+1)**2,); got shape {s.shape}")
    L = degree_of(s.size)
    om = _position_angle(kind, position_angle, scan_angle)
    rv = _rv_velocities(kind, equatorial_velocity, convective_blueshift)
    channels = ("x", "y") if om is not None else ("x", "flux_mu") if rv is not None \
        else _kind(kind)
    ph = _phase(times, period, t0)
    n = ph.size
    psi = None if om is None else _scan_angles(kind, scan_angle, n)
    c = rotated_kernels(L, beta, channels, limb_darkening=limb_darkening)  # (..., nh, npos)
    onehot, pos, neg, sign = _order_sums(L)
    # s_{l,f} - i s_{l,-f} per packed (l, f)
    sigma = s[pos] - 1j * np.where(pos == neg, 0.0, s[neg])
    z = (c * (sign * sigma)) @ onehot  # (..., nh, L+1): z_f per channel
    E = np.empty((n, L + 1), dtype=np.complex128)  # e^{i f φ}, f = 0..L
    E[:, 0] = 1.0
    if L:
        E[:, 1] = np.exp(1j * ph)
        np.cumprod(np.broadcast_to(E[:, 1:2], (n, L)), axis=1, out=E[:, 1:])
    h = (np.conj(z) @ E.T).real  # (..., nh, N)
    if rv is not None:
        wx, wf = rv_weights(beta, *rv)
        return np.asarray(wx[..., None] * h[..., 0, :] + wf[..., None] * h[..., 1, :])
    if om is None:
        return h.reshape(h.shape[:-2] + (h.shape[-2] * n,))
    X, Y = h[..., 0, :], h[..., 1, :]
    if psi is None:
        d_ra = -np.cos(om) * X + np.sin(om) * Y  # Δα*
        d_dec = np.sin(om) * X + np.cos(om) * Y  # Δδ
        return np.concatenate([d_ra, d_dec], axis=-1)
    return np.sin(om - psi) * X + np.cos(om - psi) * Y


def design_matrix_gradient(
    L: int, beta: ArrayLike, times: ArrayLike, period: float = 1.0, t0: float = 0.0,
    kind: str = "astrometry", limb_darkening: ArrayLike = (),
) -> FloatArray:
    """Exact :math:`\\partial A/\\partial\\beta`, same shape as :func:`design_matrix`."""
    channels = _kind(kind)
    W = sinusoids(times, L, period, t0)
    return _stack(W, sensitivity(L, beta, channels, derivative=True, limb_darkening=limb_darkening))


def projected_design(
    L: int, beta: ArrayLike, times: ArrayLike, projection: ArrayLike, period: float = 1.0,
    t0: float = 0.0, limb_darkening: ArrayLike = (),
) -> FloatArray:
    """Design matrix of a channel that observes a linear projection of (X, Y, F) per epoch.

    ``projection`` has shape (N, 3): row k holds the weights of (X, Y, F) at epoch k
    (e.g. along-scan astrometry at scan angle ψ is ``(sin ψ, cos ψ, 0)``).
    Returns shape ``beta.shape + (N, (L+1)**2)``.
    """
    W = sinusoids(times, L, period, t0)
    p = _validate.real_array(projection, "projection", ndim=2)
    if p.shape != (W.shape[0], 3):
        raise ValueError(
            f"expected projection of shape ({W.shape[0]}, 3) matching times; got {p.shape}"
        )
    A = _times_b(W, sensitivity(L, beta, CHANNELS, limb_darkening=limb_darkening))  # (..., 3, N, n)
    return np.einsum("tc,...ctn->...tn", p, A)
