r"""The evidence's per-evaluation numerics, kept apart so that :mod:`bayesmap.model.surface`
reads as the model.

With the data Gram :math:`G = \mathcal L\mathcal L^T`, :math:`\mathbf h = \mathcal L\mathbf v`
(:mod:`bayesmap.model.gram`) and the prior factor :math:`M = RR^T` of the frequency-domain prior
covariance, :math:`S = I + R^T G R` and

.. math::

    \mathbf y^TC^{-1}\mathbf y = \chi^2_0 + |\mathbf v|^2 - \mathbf w^TS^{-1}\mathbf w,\quad
    \mathbf w = R^T\mathbf h,\qquad \log|C| = \log|D| + \log|S| .

At the model's period (:func:`fixed_period_terms`) the whitened columns P = LgᵀR are formed
straight from the per-frequency factors (:class:`WhitenedColumns`, never R itself) and
:func:`cholesky_terms` factors S, each parameter set certified well conditioned (Jacobi-scaled)
by a bound from the frequency-block structure (:meth:`WhitenedColumns.certified`) or else by a
shifted factorisation; :func:`qr_whitened` (no cancellation at all, slower) takes the sets it
refuses.
With a free period the Gram differs per evaluation: R is formed (:func:`prior_factor`) and
:func:`fast_terms` uses a Cholesky of *S*; it loses ε|v|², harmless unless the data are nearly
noiseless, and only :math:`\chi^2_0 + |\mathbf v|^2 = \mathbf y^TD^{-1}\mathbf y` is known
without factoring G, which is all it needs; :func:`qr_terms` is its exact fallback.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.model.gram import WhitenedData
from bayesmap.model.linalg import pivoted_row_factor
from bayesmap.util.types import ComplexArray, FloatArray

# |v|² (or yᵀD⁻¹y) and diag(S) below this keep the cancellation of the fast path under ~1e-8
CANCELLATION_SAFE = 1e8

__all__ = [
    "CANCELLATION_SAFE",
    "WhitenedColumns",
    "channel_turn",
    "cholesky_terms",
    "fast_terms",
    "fixed_period_terms",
    "frame",
    "frequency_factors",
    "prior_factor",
    "qr_terms",
    "qr_whitened",
]

# the Jacobi-scaled S of the Cholesky form must have λmin above 1/this (cholesky_terms)
SCALED_CONDITION_MAX = 1e3
_EPS = float(np.finfo(float).eps)


def frequency_factors(c: NDArray[Any], var: FloatArray | None, pad: NDArray[Any], wf: FloatArray,
                      roots: FloatArray | None = None) -> tuple[FloatArray, NDArray[Any]]:
    """Per-frequency factors (P_0 (K, nh, k) real, P_f (K, L, nh, k) complex) with Z_f = P_f P_f^H.

    ``c`` are the rotated kernels (K, nh, npos); real ``c`` (the kernels without their phase,
    :func:`bayesmap.forward.design.rotated_kernel_parts`) gives real factors.  Per frequency f,
    Z_f = F_f F_f^H with F_f = c_f diag(sqrt(w_f σ²_l)) for a per-degree prior ``var`` (K, L+1),
    or F_f = sqrt(w_f) c_f R_f for a prior dense across degrees, ``roots`` R_f (K, L+1, L+1, L+1)
    (:meth:`bayesmap.model.priors.MapPrior.order_roots`).  Factoring F_f, never Z_f, keeps
    structural zeros at zero instead of at ε‖M‖ (exact rank-deficient β at tiny λ).
    """
    K_, nh, npos = c.shape
    flat = np.concatenate([c.reshape(K_, nh * npos), np.zeros((K_, 1), dtype=c.dtype)], axis=1)
    F = flat[:, _gather(nh, npos, pad)]  # (K, f, nh, l), C-ordered: l < f reads the appended zero
    if roots is None:
        assert var is not None
        F *= np.sqrt(var)[:, None, None, :] * np.sqrt(wf)[None, :, None, None]
    else:
        F = np.matmul(F, roots) * np.sqrt(wf)[None, :, None, None]
    P = pivoted_row_factor(F, overwrite=True)  # (K, L+1, nh, nh): Z_f = P_f P_f^H
    return P[:, 0].real, P[:, 1:]  # F_0 is real, so is its factor


_GATHER: dict[tuple[int, int, bytes], NDArray[np.intp]] = {}


def _gather(nh: int, npos: int, pad: NDArray[Any]) -> NDArray[np.intp]:
    """Indices (f, h, l) into [c (h, npos) flattened, 0] for :func:`frequency_factors` (cached)."""
    key = (nh, npos, np.asarray(pad).tobytes())
    if key not in _GATHER:
        h = np.arange(nh)[None, :, None]
        _GATHER[key] = np.where(pad[:, None, :] < npos, h * npos + pad[:, None, :],
                                nh * npos).astype(np.intp)
    return _GATHER[key]


def prior_factor(p0: FloatArray, pf: ComplexArray, layout: tuple[NDArray[Any], ...], r: int, L: int
                 ) -> FloatArray:
    """R with M = B Σ B^T = R R^T, shape (K, r, r'), from :func:`frequency_factors`.

    Column blocks: f = 0, then for f >= 1 φ(pf s) = [Re; Im] and φ(i pf s) = [-Im; Re] on the
    (cos, sin) rows of each channel, f-major.
    """
    i0, ic, is_ = layout
    K_, nh, k = p0.shape
    R = np.zeros((K_, r, k + 2 * k * L))
    R[:, i0, :k] = p0
    ucs = np.moveaxis(pf, 1, 2).reshape(K_, nh, L * k)  # (K, nh, L*k), f-major over columns
    rows_c = np.repeat(ic, k, axis=1)  # (nh, L*k)
    rows_s = np.repeat(is_, k, axis=1)
    colA = k + np.arange(L * k)
    colB = colA + L * k
    R[:, rows_c, colA] = ucs.real
    R[:, rows_s, colA] = ucs.imag
    R[:, rows_c, colB] = -ucs.imag
    R[:, rows_s, colB] = ucs.real
    return R


def frame(Z: FloatArray, omega: FloatArray | None, scales: Sequence[tuple[int, FloatArray]], L: int,
          block: FloatArray, turn: tuple[int, int] = (0, 1)) -> FloatArray:
    r"""The term blocks of Z (K, r_map, c) turned by Ω and scaled, plus the nuisance block.

    X'' = X cos Ω − Y sin Ω, Y'' = X sin Ω + Y cos Ω on the row blocks ``turn`` = (x, y)
    (``omega`` None: no turn), then each block i of ``scales`` times its scale (K,) (θ★ on the
    astrometric terms): only these rows change, so the Gram stays fixed.  The nuisance block
    is diag(``block``): the prior sds (prior factor) or ones (sensitivity).
    """
    nf = 2 * L + 1
    out = Z.copy()
    if omega is not None:
        c, s = np.cos(omega)[:, None, None], np.sin(omega)[:, None, None]
        ix, iy = turn
        X, Y = Z[:, ix * nf:(ix + 1) * nf], Z[:, iy * nf:(iy + 1) * nf]
        out[:, ix * nf:(ix + 1) * nf] = c * X - s * Y
        out[:, iy * nf:(iy + 1) * nf] = s * X + c * Y
    for i, scale in scales:
        out[:, i * nf:(i + 1) * nf] *= scale[:, None, None]
    k = block.size
    if not k:
        return out
    aug = np.zeros((Z.shape[0], Z.shape[1] + k, Z.shape[2] + k))
    aug[:, : Z.shape[1], : Z.shape[2]] = out
    d = np.arange(k)
    aug[:, Z.shape[1] + d, Z.shape[2] + d] = block
    return aug


def fast_terms(R: FloatArray, G: FloatArray, h: FloatArray, base: float, total: float | FloatArray,
               logdet_D: float | FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    r"""(quad, logdet, ok) by a Cholesky of S = I + RᵀGR, for the sets whose S is certified.

    ``G`` is (r, r) or (K, r, r), ``h`` (r,) or (K, r); quad = base + max(total − |x|², 0)
    with (base, total) = (χ²₀, |v|²) at a fixed period and (0, yᵀD⁻¹y) at a free one (``total``
    may be (K,), one per set, when the data are shifted by a prior mean; ``logdet_D`` (K,)
    under a noise model).  The certificate is that of :func:`cholesky_terms`: a Cholesky of
    :math:`S - \mu\Delta^2` (Δ² = diag S, μ = 1/``SCALED_CONDITION_MAX``) succeeds only if the
    Jacobi-scaled :math:`	ilde S = \Delta^{-1}S\Delta^{-1}` has λmin > μ, and then Cholesky's
    errors are governed by :math:`\|	ilde S^{-1}\| < 1/\mu`, not by the spread of diag(S):
    broad nuisance priors (diag S ~ 1e10 for Gaia's offsets) stay on this path, while a
    prior far above the noise with nearly collinear columns (measured: diag(S) ~ 3e11 at
    λ = 1e-6, where the unscaled S loses 3e-9 of the log evidence and ~1e16 rounds it
    indefinite) fails the certificate.  Those sets get ok = False (callers take the exact
    QR).  Callers keep ``total`` below ``CANCELLATION_SAFE`` for the |x|² cancellation.
    """
    S = np.swapaxes(R, 1, 2) @ (G @ R)
    d = np.arange(S.shape[1])
    S[:, d, d] += 1.0
    D2 = S[:, d, d].copy()
    ok: NDArray[np.bool_] = np.asarray(np.isfinite(D2).all(axis=-1))
    shifted = S.copy()
    shifted[:, d, d] -= D2 / SCALED_CONDITION_MAX
    try:
        np.linalg.cholesky(shifted[ok])
    except np.linalg.LinAlgError:  # find the sets that fail, one by one
        for i in np.flatnonzero(ok):
            try:
                np.linalg.cholesky(shifted[i])
            except np.linalg.LinAlgError:
                ok[i] = False
    quad = np.full(R.shape[0], np.nan)
    logdet = np.full(R.shape[0], np.nan)
    if ok.any():
        try:
            C = np.linalg.cholesky(S[ok])
        except np.linalg.LinAlgError:
            return quad, logdet, np.zeros_like(ok)
        hR = (h @ R[ok]) if h.ndim == 1 else np.einsum("kr,krc->kc", h[ok], R[ok])
        x = np.linalg.solve(C, hR[..., None])[..., 0]
        tot = np.asarray(total)[ok] if np.ndim(total) else total
        quad[ok] = base + np.maximum(tot - np.sum(x * x, axis=-1), 0.0)
        ld = np.asarray(logdet_D)[ok] if np.ndim(logdet_D) else logdet_D
        logdet[ok] = ld + 2.0 * np.sum(np.log(np.diagonal(C, axis1=-2, axis2=-1)), axis=-1)
    return quad, logdet, ok


def qr_terms(R: FloatArray, Lg: FloatArray, v: FloatArray, chi2_0: float, logdet_D: float
             ) -> tuple[FloatArray, FloatArray]:
    """:func:`qr_whitened` of P = Lgᵀ R."""
    return qr_whitened(Lg.T @ R, v, chi2_0, logdet_D)


def qr_whitened(P: FloatArray, v: FloatArray, chi2_0: float | FloatArray, logdet_D: float
                ) -> tuple[FloatArray, FloatArray]:
    """(quad, logdet) without cancellation, for near-noiseless data or ill-conditioned S.

    One QR of [[P, v], [I, 0]] (P = Lgᵀ R, (K, q, r'); v (q,) or (K, q) and χ²₀ a float or
    (K,), one per set).  Its R factor is [[Rr, ·], [0, ρ]] with
    Rrᵀ Rr = I + PᵀP (log|S| = 2 Σ log|diag Rr|) and ρ² = min_z |v − P z|² + |z|²
    = vᵀ(I + PPᵀ)⁻¹v: no cancellation at all.
    """
    K_, q, r = P.shape
    X = np.zeros((K_, q + r, r + 1))
    X[:, :q, :r] = P
    X[:, :q, r] = v
    X[:, q + np.arange(r), np.arange(r)] = 1.0
    d = np.abs(np.diagonal(np.linalg.qr(X, mode="r"), axis1=-2, axis2=-1))
    return chi2_0 + d[:, r] ** 2, logdet_D + 2.0 * np.sum(np.log(d[:, :r]), axis=-1)


def channel_turn(omega: FloatArray | None, scales: Sequence[tuple[int, FloatArray]], nh: int,
                 turn: tuple[int, int] = (0, 1)) -> FloatArray | None:
    """:func:`frame`'s action on the term index, (K, nh, nh): x, y turned by Ω, then the scales.

    None when it is the identity (no Ω, and every scale 1 or none at all).
    """
    if omega is None and all(bool(np.all(s == 1.0)) for _, s in scales):
        return None
    K_ = omega.size if omega is not None else scales[0][1].size
    T = np.zeros((K_, nh, nh))
    d = np.arange(nh)
    T[:, d, d] = 1.0
    if omega is not None:
        c, s = np.cos(omega), np.sin(omega)
        ix, iy = turn
        T[:, ix, ix], T[:, ix, iy], T[:, iy, ix], T[:, iy, iy] = c, -s, s, c
    for i, scale in scales:
        T[:, i] *= scale[:, None]
    return T


class WhitenedColumns:
    """Pᵀ for P = Lgᵀ R, straight from the frequency factors, without forming the block-sparse R.

    Column j of R is non-zero only on the (cos f, sin f) rows of frequency f.  With
    Λ_f = C_f − iS_f, [C_f | S_f] = Lgᵀ[:, cos f | sin f] (q, nh each), and the turned factor
    pf = T P_f (``T`` from :func:`channel_turn`), the two column blocks of frequency f are
    Re(Λ_f pf) = C_f Re pf + S_f Im pf and −Im(Λ_f pf) = −C_f Im pf + S_f Re pf: one complex product
    per frequency for all K parameter sets.  The nuisance block is Lgᵀ[:, nuisances] · sd.
    Cost O(K q nh k L), not the O(K q r r') of Lgᵀ R.  Returns Pᵀ, (K, r', q), its rows (P's
    columns) ordered f = 0, then per f ≥ 1 the A then B columns, then the nuisances: a
    permutation of R's columns, which leaves |S| and the quadratic form unchanged, without the
    factor's structural zeros (``rows``: the columns kept).  :meth:`certified` bounds λmin of
    the Jacobi-scaled S from the same factors.
    """

    def __init__(self, Lg: FloatArray, layout: tuple[NDArray[Any], ...], r_map: int, sd: FloatArray,
                 phase: NDArray[Any] | None = None) -> None:
        i0, ic, is_ = layout
        self.A0T = np.ascontiguousarray(Lg[i0])  # (nh, q)
        # Λ_fᵀ = (C_f − iS_f)ᵀ, (L, nh, q)
        self.LamT = np.ascontiguousarray((Lg[ic] - 1j * Lg[is_]).transpose(1, 0, 2))
        # real factors (:meth:`columns`): P_f = D pf with D = diag(phase), the channels' kernel
        # phases
        self.phase = (np.ones(i0.size, dtype=complex) if phase is None
                      else np.asarray(phase, dtype=complex).ravel())
        LamD = self.LamT * self.phase[None, :, None]  # DΛᵀ
        # (L, nh, 2q)
        self._LamRI = np.ascontiguousarray(np.concatenate([LamD.real, -LamD.imag], axis=-1))
        self.PnT = Lg[r_map:] * sd[:, None]  # (k_n, q)
        # F_f has L + 1 - f non-zero columns (degrees l >= f), so factor columns j >= L + 1 - f are
        # zero up to rounding (ε‖F‖: a contribution ε²‖F‖²‖G‖ to S); they are left out
        k, L = i0.size, ic.shape[1]
        f = np.concatenate([np.zeros(k, dtype=int), np.repeat(np.arange(1, L + 1), 2 * k)])
        j = np.concatenate([np.arange(k), np.tile(np.arange(k), 2 * L)])
        keep = np.concatenate([j < L + 1 - f, np.ones(self.PnT.shape[0], dtype=bool)])
        self.rows = None if keep.all() else np.flatnonzero(keep)
        self._bound_tables(Lg, layout, r_map, sd)

    def _bound_tables(self, Lg: FloatArray, layout: tuple[NDArray[Any], ...], r_map: int,
                      sd: FloatArray) -> None:
        """Set-up of :meth:`certified`: g, the row scales per (f, channel) and where each (f, j)
        sits in Pᵀ."""
        i0, ic, is_ = layout
        k, L = i0.size, ic.shape[1]
        dg2 = np.einsum("iq,iq->i", Lg, Lg)  # diag(G), G = Lg Lgᵀ
        self.g = 0.0
        if Lg.shape[1] == Lg.shape[0] and np.all(dg2 > 0):
            Gs = Lg / np.sqrt(dg2)[:, None]
            lam = np.linalg.eigvalsh(Gs @ Gs.T)
            # eigvalsh is backward stable: |error| <= c n ε ‖Gs Gsᵀ‖ (<= n: unit diagonal); a wide
            # margin
            self.g = max(0.0, float(lam[0]) - 1e3 * Lg.shape[0] ** 2 * np.finfo(float).eps)
        dg = np.sqrt(dg2)
        # (L+1, nh): d_f per channel
        self._d = np.concatenate([dg[i0][None], np.minimum(dg[ic], dg[is_]).T])
        self._dn2 = dg2[r_map:] * sd * sd  # nuisance rows: R = diag(sd) there
        n = k + 2 * k * L + sd.size if self.rows is None else self.rows.size  # Pᵀ's rows
        # rows of A_j and B_j in Pᵀ
        ia, ib = np.zeros((L + 1, k), dtype=int), np.zeros((L + 1, k), dtype=int)
        k0 = min(k, L + 1)
        ia[0, :k0] = ib[0, :k0] = np.arange(k0)  # f = 0: A columns only
        o = k0
        for fr in range(1, L + 1):  # :meth:`columns`: the pairs (A_j, B_j)
            kj = min(k, L + 1 - fr)
            ia[fr, :kj] = o + 2 * np.arange(kj)
            ib[fr, :kj] = o + 2 * np.arange(kj) + 1
            o += 2 * kj
        assert o + sd.size == n
        self._n = n
        kept = np.arange(k)[None] < np.minimum(k, L + 1 - np.arange(L + 1))[:, None]  # (L+1, k)
        # (2, k, L+1): rows of A_j, B_j (n: left out)
        self._iab = np.where(kept.T[None], np.stack([ia.T, ib.T]), n)
        self._nuis = np.arange(o, n)
        self._gd = (np.sqrt(self.g) * self._d.T)[:, None, :, None]  # (nh, 1, L+1, 1)

    def columns(self, p0: FloatArray, pf: FloatArray, T: FloatArray | None) -> FloatArray:
        """Pᵀ from the real factors of :func:`frequency_factors` on the kernels without their phase.

        The complex factor is D pf (D = diag(``phase``)), so A_j, B_j are the rows of
        pᵀ[Re | −Im]((TD)ᵀΛᵀ): without a turn one real product with the fixed table (half
        the flops of the complex one); with a turn the table per set.  f = 0 is real:
        Re(D) u_0.  Rows ordered f = 0, then per f ≥ 1 the pairs (A_j, B_j), then the
        nuisances: the products are written in place.
        """
        K_, _, k = p0.shape
        L, q = pf.shape[1], self.A0T.shape[1]
        p0 = self.phase.real[:, None] * p0
        if T is None:
            Lam = self._LamRI
        else:
            p0 = T @ p0
            Lc = np.einsum("Kab,faq->Kfbq", T, self.LamT) * self.phase[:, None]
            Lam = np.concatenate([Lc.real, -Lc.imag], axis=-1)
        # one small product per (set, f), so that a set gives the same bits alone or in a batch
        uT = np.swapaxes(pf, 2, 3)  # (K, L, k, nh)
        # f = 0 keeps k0; f = 1..full keep all k
        k0, full = min(k, L + 1), max(0, min(L, L + 1 - k))
        PT = np.empty((K_, self._n, q))
        np.matmul(np.swapaxes(p0, 1, 2)[:, :k0], self.A0T, out=PT[:, :k0])
        o = k0 + 2 * full * k
        np.matmul(uT[:, :full], Lam[..., :full, :, :], out=PT[:, k0:o].reshape(K_, full, k, 2 * q))
        for f in range(full, L):  # the last frequencies: columns j < L + 1 - (f + 1) only
            kj = min(k, L - f)
            np.matmul(uT[:, f, :kj], Lam[..., f, :, :],
                      out=PT[:, o:o + 2 * kj].reshape(K_, kj, 2 * q))
            o += 2 * kj
        PT[:, o:] = self.PnT
        return PT

    def certified(self, p0: FloatArray, pf: FloatArray, T: FloatArray | None,
                  D2: FloatArray) -> NDArray[np.bool_]:
        r"""Sets whose Jacobi-scaled S̃ = Δ⁻¹(I + PᵀP)Δ⁻¹ provably has
        λmin(S̃) > μ = 1/``SCALED_CONDITION_MAX``.

        ``p0``, ``pf``, ``T`` as for :meth:`columns`, ``D2`` = Δ² = diag(S), (K, r').  The
        certificate needs only the small per-frequency factors, O(K L k³) per batch instead
        of a second factorisation; its proof, with the rounding margins τ_j of the LDLᴴ
        tests, is in ``docs/numerics.md`` ("The Cholesky certificate").  Sets it refuses
        get the shifted factorisation of :func:`cholesky_terms`.
        """
        K_, nh, k = p0.shape
        if self.g <= 0.0:
            return np.zeros(K_, dtype=bool)
        mu, c = 1.0 / SCALED_CONDITION_MAX, 8 * k * k * _EPS
        # every array below is (..., f, set); row n: 0
        D2T = np.concatenate([D2.T, np.zeros((1, K_))])
        Dj2 = np.max(D2T[self._iab], axis=0)  # (k, L+1, K); a column left out reads the 0
        cplx = T is not None
        U = np.empty((nh, k, pf.shape[1] + 1, K_), dtype=complex if cplx else float)
        p0 = self.phase.real[:, None] * p0
        if T is not None:
            p0, pf = T @ p0, np.einsum("Kab,Kfbj->Kfaj", T * self.phase, pf)
        U[:, :, 0], U[:, :, 1:] = p0.transpose(1, 2, 0), pf.transpose(2, 3, 1, 0)
        dU = self._gd * U  # √g d ⊙ pf (without a turn |D| = 1 drops out of (Du)ᴴd²(Du): all real)
        H = np.einsum("aifK,ajfK->ijfK", np.conj(dU) if cplx else dU, dU)  # g Pᴴd²u, (k, k, L+1, K)
        cj = np.conj if cplx else (lambda x: x)
        # H_f − diag(τ_j), τ_j = c (1 + μD_j² + H_jj) (docstring)
        piv = [(1.0 - c) * (H[j, j].real + 1.0) - (1.0 + c) * mu * Dj2[j] for j in range(k)]
        A = [[H[a, b] for b in range(a)] for a in range(k)]
        for j in range(k - 1):  # LDLᴴ without pivoting, unrolled: every pivot must be positive
            inv = 1.0 / np.where(piv[j] > 0, piv[j], 1.0)
            for a in range(j + 1, k):
                la = A[a][j] * inv
                piv[a] = piv[a] - (la * cj(A[a][j])).real
                for b in range(j + 1, a):
                    A[a][b] = A[a][b] - la * cj(A[b][j])
        ok = piv[0] > 0
        for j in range(1, k):
            ok &= piv[j] > 0
        out = ok.all(axis=0)
        if self._nuis.size:
            Dn2 = D2[:, self._nuis]
            out &= np.all(1.0 - mu * Dn2 + self.g * self._dn2
                          > 8 * _EPS * (1.0 + mu * Dn2 + self.g * self._dn2), axis=1)
        return np.asarray(out, dtype=bool)


def cholesky_terms(PT: FloatArray, v: FloatArray, chi2_0: float, logdet_D: float,
                   certify: Callable[[FloatArray], NDArray[np.bool_]] | None = None
                   ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    r"""(quad, logdet, ok) by a Cholesky of S = I + PᵀP, certified by its Jacobi-scaled form.

    ``PT`` is Pᵀ, (K, r', q) (:class:`WhitenedColumns`).  With Δ² = diag(S) = 1 + |p_i|² and
    P̃ = PΔ⁻¹, :math:`\tilde S = \Delta^{-1}S\Delta^{-1} = \Delta^{-2} + \tilde P^T\tilde P`
    has a unit diagonal.  Cholesky's backward error E obeys :math:`|E_{ij}|\lesssim c\,\varepsilon
    \sqrt{S_{ii}S_{jj}}` whatever the scaling, so the errors of log|S| and of the solve are
    governed by :math:`\|\tilde S^{-1}\|`, not by the spread of diag(S) (a prior far above
    the noise), and S itself is factored (S̃ is never formed).  A certificate bounds it:
    λmin(S̃) > μ = 1/``SCALED_CONDITION_MAX``; log|S| is then good to ~r ε/μ (~1e-11) however
    large diag(S) (measured near the posterior of a joint fit: λmin(S̃) ≈ 0.33).
    ``certify(Δ²)`` (:meth:`WhitenedColumns.certified`) proves it cheaply for most sets; for
    the rest the certificate is a second Cholesky, of
    :math:`S - \mu\Delta^2 = \Delta(\tilde S - \mu I)\Delta`, which succeeds only if
    :math:`\lambda_{\min}(\tilde S) > \mu` (up to its own backward error, ~r²ε ≪ μ; a third of
    the cost of LAPACK's condition estimate dpocon at this size).  The
    rest (rank-deficient data, nearly collinear columns) get ok = False and go to
    :func:`qr_whitened`.  The quadratic form is the residual
    :math:`\rho^2 = |\mathbf v - P\mathbf z|^2 + |\mathbf z|^2`, z = S⁻¹Pᵀv: stationary in z, so
    the solve's error enters squared, and without the |v|² − |x|² cancellation of
    :func:`fast_terms` (callers still require |v|² < ``CANCELLATION_SAFE``).
    """
    from scipy.linalg.lapack import dposv, dpotrf

    K_, r, _ = PT.shape
    S = PT @ np.swapaxes(PT, 1, 2)  # PᵀP
    d = np.arange(r)
    Sd = np.einsum("kii->ki", S)  # a view of the diagonals
    Sd += 1.0  # S = I + PᵀP
    D2 = Sd.copy()  # Δ²
    # Pᵀv (one product per set: the same bits alone or in a batch); overwritten by S⁻¹Pᵀv
    z = PT @ v
    proven = [False] * K_ if certify is None else certify(D2).tolist()
    bad = []
    for i in range(K_):  # symmetric: the F-ordered view is S; factored and solved in place
        if not proven[i]:
            shifted = S[i].copy()
            shifted[d, d] -= D2[i] / SCALED_CONDITION_MAX
            if dpotrf(shifted.T, lower=1, clean=0, overwrite_a=1)[1]:
                bad.append(i)  # λmin(S̃) <= μ: not certified
                continue
        if dposv(S[i].T, z[i], lower=1, overwrite_a=1, overwrite_b=1)[2]:
            bad.append(i)
    ok = np.ones(K_, dtype=bool)
    ok[bad] = False
    diag = Sd  # now the factor's diagonal
    if bad:
        z[bad], diag[bad] = 0.0, 1.0
    res = v - (z[:, None, :] @ PT)[:, 0]
    quad = np.where(ok, chi2_0 + np.sum(res * res, axis=-1) + np.sum(z * z, axis=-1), np.nan)
    logdet = np.where(ok, logdet_D + 2.0 * np.sum(np.log(diag), axis=-1), np.nan)
    return quad, logdet, ok


def fixed_period_terms(PT: FloatArray, pr: WhitenedData, logdet_D: float,
                       certify: Callable[[FloatArray], NDArray[np.bool_]] | None = None
                       ) -> tuple[FloatArray, FloatArray]:
    """(quad, logdet) at the model's period from Pᵀ (:class:`WhitenedColumns`).

    :func:`cholesky_terms` (``certify`` passed on) where |v|² < ``CANCELLATION_SAFE`` and the
    scaled S is well conditioned; the exact :func:`qr_whitened` for the rest.
    """
    quad, logdet = np.full(PT.shape[0], np.nan), np.full(PT.shape[0], np.nan)
    rest = np.ones(PT.shape[0], dtype=bool)
    if pr.vv < CANCELLATION_SAFE:
        quad, logdet, ok = cholesky_terms(PT, pr.v, pr.chi2_0, logdet_D, certify)
        rest = ~ok
    if rest.any():
        quad[rest], logdet[rest] = qr_whitened(np.swapaxes(PT[rest], 1, 2), pr.v, pr.chi2_0,
                                               logdet_D)
    return quad, logdet
