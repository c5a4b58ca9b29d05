r"""The evidence's per-evaluation numerics, kept apart so that :mod:`bayesmap.linear` reads as the model.

With the data Gram :math:`G = \mathcal L\mathcal L^T`, :math:`\mathbf h = \mathcal L\mathbf v`
(:mod:`bayesmap._gram`) and the prior factor :math:`M = RR^T` of the frequency-domain prior
covariance, :math:`S = I + R^T G R` and

.. math::

    \mathbf y^TC^{-1}\mathbf y = \chi^2_0 + |\mathbf v|^2 - \mathbf w^TS^{-1}\mathbf w,\quad
    \mathbf w = R^T\mathbf h,\qquad \log|C| = \log|D| + \log|S| .

:func:`fast_terms` uses a Cholesky of *S* (O(r³), N-independent); it loses ε|v|², harmless
unless the data are nearly noiseless.  :func:`qr_terms` has no cancellation at all (slower),
for the rest.  With a free period the Gram differs per evaluation and only
:math:`\chi^2_0 + |\mathbf v|^2 = \mathbf y^TD^{-1}\mathbf y` is known without factoring it,
which is all the fast form needs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap._linalg import pivoted_row_factor
from bayesmap._types import ComplexArray, FloatArray

# |v|² (or yᵀD⁻¹y) and diag(S) below this keep the cancellation of the fast path under ~1e-8
CANCELLATION_SAFE = 1e8

__all__ = ["CANCELLATION_SAFE", "fast_terms", "frame", "prior_factor", "qr_terms"]


def prior_factor(c: ComplexArray, var: FloatArray, pad: NDArray[Any], wf: FloatArray,
                 layout: tuple[NDArray[Any], ...], r: int, L: int) -> FloatArray:
    """R with M = B Σ B^T = R R^T, shape (K, r, r'), its exact zero directions kept exactly zero.

    ``c`` are the rotated kernels (K, nh, npos).  Per frequency f, Z_f = F_f F_f^H with
    F_f = c_f diag(sqrt(w_f σ²_l)); factoring F_f, never Z_f, keeps structural zeros at zero
    instead of at ε‖M‖ (exact rank-deficient β at tiny λ).
    """
    i0, ic, is_ = layout
    c = np.concatenate([c, np.zeros(c.shape[:-1] + (1,))], axis=-1)[..., pad]  # (K, nh, f, l)
    F = np.moveaxis(c, 2, 1) * np.sqrt(wf[None, :, None, None] * var[:, None, None, :])
    P = pivoted_row_factor(F)  # (K, L+1, nh, nh): Z_f = P_f P_f^H
    us0 = P[:, 0].real  # F_0 is real, so is its factor
    us = P[:, 1:]
    K_, nh, k = us0.shape
    R = np.zeros((K_, r, k + 2 * k * L))
    R[:, i0, :k] = us0
    # f >= 1: columns phi(u s) = [Re; Im] and phi(i u s) = [-Im; Re] on the (cos, sin) rows
    ucs = np.moveaxis(us, 1, 2).reshape(K_, nh, L * k)  # (K, nh, L*k), f-major over columns
    rows_c = np.repeat(ic, k, axis=1)  # (nh, L*k)
    rows_s = np.repeat(is_, k, axis=1)
    colA = k + np.arange(L * k)
    colB = colA + L * k
    R[:, rows_c, colA] = ucs.real
    R[:, rows_s, colA] = ucs.imag
    R[:, rows_c, colB] = -ucs.imag
    R[:, rows_s, colB] = ucs.real
    return R


def frame(Z: FloatArray, omega: FloatArray | None, theta: FloatArray, L: int, astro: list[int],
          block: FloatArray) -> FloatArray:
    r"""The astrometric row blocks of Z (K, r_map, c) turned by Ω and scaled by θ★, plus the nuisance block.

    X'' = X cos Ω − Y sin Ω, Y'' = X sin Ω + Y cos Ω (``omega`` None: no turn), times θ★ on the
    row blocks ``astro``: only these rows change, so the Gram stays fixed.  The nuisance block
    is diag(``block``): the prior sds (prior factor) or ones (sensitivity).
    """
    nf = 2 * L + 1
    out = Z.copy()
    if omega is not None:
        c, s = np.cos(omega)[:, None, None], np.sin(omega)[:, None, None]
        X, Y = Z[:, :nf], Z[:, nf:2 * nf]
        out[:, :nf] = c * X - s * Y
        out[:, nf:2 * nf] = s * X + c * Y
    for i in astro:
        out[:, i * nf:(i + 1) * nf] *= theta[:, None, None]
    k = block.size
    if not k:
        return out
    aug = np.zeros((Z.shape[0], Z.shape[1] + k, Z.shape[2] + k))
    aug[:, : Z.shape[1], : Z.shape[2]] = out
    d = np.arange(k)
    aug[:, Z.shape[1] + d, Z.shape[2] + d] = block
    return aug


def fast_terms(R: FloatArray, G: FloatArray, h: FloatArray, base: float, total: float, logdet_D: float
               ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """(quad, logdet, ok) by a Cholesky of S = I + RᵀGR, for the sets whose S has a modest spread.

    ``G`` is (r, r) or (K, r, r), ``h`` (r,) or (K, r); quad = base + max(total − |x|², 0)
    with (base, total) = (χ²₀, |v|²) at a fixed period and (0, yᵀD⁻¹y) at a free one.  A
    prior far above the noise makes S ill-conditioned (measured: diag(S) ~ 3e11 at λ = 1e-6
    loses 3e-9 of the log evidence, ~1e16 rounds it indefinite): those sets get ok = False.
    """
    S = np.swapaxes(R, 1, 2) @ (G @ R)
    d = np.arange(S.shape[1])
    ok = np.max(S[:, d, d], axis=-1) < CANCELLATION_SAFE
    quad = np.full(R.shape[0], np.nan)
    logdet = np.full(R.shape[0], np.nan)
    if ok.any():
        Sf = S[ok]
        Sf[:, d, d] += 1.0
        try:
            C = np.linalg.cholesky(Sf)
        except np.linalg.LinAlgError:
            return quad, logdet, np.zeros_like(ok)
        hR = (h @ R[ok]) if h.ndim == 1 else np.einsum("kr,krc->kc", h[ok], R[ok])
        x = np.linalg.solve(C, hR[..., None])[..., 0]
        quad[ok] = base + np.maximum(total - np.sum(x * x, axis=-1), 0.0)
        logdet[ok] = logdet_D + 2.0 * np.sum(np.log(np.diagonal(C, axis1=-2, axis2=-1)), axis=-1)
    return quad, logdet, ok


def qr_terms(R: FloatArray, Lg: FloatArray, v: FloatArray, chi2_0: float, logdet_D: float
             ) -> tuple[FloatArray, FloatArray]:
    """(quad, logdet) without cancellation, for near-noiseless data or ill-conditioned S.

    One QR of [[P, v], [I, 0]] (P = Lgᵀ R).  Its R factor is [[Rr, ·], [0, ρ]] with
    Rrᵀ Rr = I + PᵀP (log|S| = 2 Σ log|diag Rr|) and ρ² = min_z |v − P z|² + |z|²
    = vᵀ(I + PPᵀ)⁻¹v: no cancellation at all.
    """
    P = Lg.T @ R  # (K, q, r')
    K_, q, r = P.shape
    X = np.zeros((K_, q + r, r + 1))
    X[:, :q, :r] = P
    X[:, :q, r] = v
    X[:, q + np.arange(r), np.arange(r)] = 1.0
    d = np.abs(np.diagonal(np.linalg.qr(X, mode="r"), axis1=-2, axis2=-1))
    return chi2_0 + d[:, r] ** 2, logdet_D + 2.0 * np.sum(np.log(d[:, :r]), axis=-1)
