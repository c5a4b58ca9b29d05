"""Today's (2026-12-14, commit 920e03f) evidence path, copied verbatim as the throughput baseline.

``bench_throughput.py`` times a joint fit with :class:`BaselineModel` against the package's
:class:`bayesmap.SurfaceModel` in the same run.  The copy is frozen here on purpose, so the
comparison survives future changes to ``bayesmap/_evidence.py``, ``_linalg.py`` and
``forward.rotated_kernels``; only β-independent tables (kernels, limb-darkening weights)
and the model's set-up are shared.  Do not "fix" or speed up this file.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayesmap.forward.design import _CHANNEL_PHASE, _channel_ids, _trig_tables
from bayesmap.model.surface import SurfaceModel
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.sphere.kernels import limb_darkening_weights
from bayesmap.util import validate as _validate

CANCELLATION_SAFE = 1e8


def pivoted_row_factor(F):
    batch, (h, n) = F.shape[:-2], F.shape[-2:]
    X = np.array(F, copy=True).reshape(-1, h, n)
    P = np.zeros((X.shape[0], h, h), dtype=X.dtype)
    rows = np.arange(X.shape[0])
    for i in range(h):
        norms = np.sum(X.real**2 + X.imag**2, axis=-1) if np.iscomplexobj(X) else np.sum(X * X, axis=-1)
        piv = np.argmax(norms, axis=-1)
        nrm = np.sqrt(norms[rows, piv])
        q = X[rows, piv] / np.where(nrm > 0, nrm, 1.0)[:, None]
        c = (X @ np.conj(q)[:, :, None])[..., 0]
        P[:, :, i] = c
        X -= c[:, :, None] * q[:, None, :]
    return P.reshape(batch + (h, h))


def rotated_kernels(L, beta, channels, *, limb_darkening=()):
    L = _validate.degree(L)
    b = _validate.latitude_of_sub_observer(beta)
    u = _limb_darkening(limb_darkening)
    k = np.arange(-L, L + 1)
    kb = b[..., None] * k
    cos, sin = np.cos(kb), np.sin(kb)
    ids = _channel_ids(channels)
    phase = np.array([_CHANNEL_PHASE[("x", "y", "flux")[i]] for i in ids])[:, None]
    if not u.size:
        T = _trig_tables(L)[ids]
        return phase * (np.einsum("hpk,...k->...hp", T[:, 0], cos) + np.einsum("hpk,...k->...hp", T[:, 1], sin))
    w = limb_darkening_weights(u)
    T = np.stack([_trig_tables(L, p)[ids] for p in range(1, w.shape[-1] + 1)])
    Tw = np.einsum("...P,Phcpk->...hcpk", w, T)
    return phase * (np.einsum("...hpk,...k->...hp", Tw[..., 0, :, :], cos)
                    + np.einsum("...hpk,...k->...hp", Tw[..., 1, :, :], sin))


def prior_factor(c, var, pad, wf, layout, r, L):
    i0, ic, is_ = layout
    c = np.concatenate([c, np.zeros(c.shape[:-1] + (1,))], axis=-1)[..., pad]
    F = np.moveaxis(c, 2, 1) * np.sqrt(wf[None, :, None, None] * var[:, None, None, :])
    P = pivoted_row_factor(F)
    us0 = P[:, 0].real
    us = P[:, 1:]
    K_, nh, k = us0.shape
    R = np.zeros((K_, r, k + 2 * k * L))
    R[:, i0, :k] = us0
    ucs = np.moveaxis(us, 1, 2).reshape(K_, nh, L * k)
    rows_c = np.repeat(ic, k, axis=1)
    rows_s = np.repeat(is_, k, axis=1)
    colA = k + np.arange(L * k)
    colB = colA + L * k
    R[:, rows_c, colA] = ucs.real
    R[:, rows_s, colA] = ucs.imag
    R[:, rows_c, colB] = -ucs.imag
    R[:, rows_s, colB] = ucs.real
    return R


def frame(Z, omega, theta, L, astro, block):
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


def fast_terms(R, G, h, base, total, logdet_D):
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


def qr_terms(R, Lg, v, chi2_0, logdet_D):
    P = Lg.T @ R
    K_, q, r = P.shape
    X = np.zeros((K_, q + r, r + 1))
    X[:, :q, :r] = P
    X[:, :q, r] = v
    X[:, q + np.arange(r), np.arange(r)] = 1.0
    d = np.abs(np.diagonal(np.linalg.qr(X, mode="r"), axis1=-2, axis2=-1))
    return chi2_0 + d[:, r] ** 2, logdet_D + 2.0 * np.sum(np.log(d[:, :r]), axis=-1)


class BaselineModel(SurfaceModel):
    """SurfaceModel whose evidence runs today's per-evaluation code (above); same set-up, same data."""

    def _prior_factor(self, beta: Any, var: Any, u: Any) -> Any:
        c = rotated_kernels(self.L, beta, self.used_channels, limb_darkening=u)
        return prior_factor(c, var, self._pad, self._wf, (self._i0, self._ic, self._is), self._r_map, self.L)

    def _frame(self, Z: Any, omega: Any, theta: Any, *, columns: bool) -> Any:
        astro = [i for i, ch in enumerate(self.used_channels) if ch in ("x", "y")]
        return frame(Z, omega if self.sky else None, theta, self.L, astro,
                     self.nuisances.sd if columns else np.ones(self.nuisances.size))

    def _terms(self, beta, lam, gamma, kappa, omega, theta, period, u):
        var = self._degree_variance(lam, gamma, kappa)
        R = self._frame(self._prior_factor(beta, var, u), omega, theta, columns=True)
        quad = np.full(R.shape[0], np.nan)
        logdet = np.full(R.shape[0], np.nan)
        here = period == self.period
        pr = self._proj
        if here.any() and pr.vv < CANCELLATION_SAFE:
            q, ld, ok = fast_terms(R[here], pr.G, pr.h, pr.chi2_0, pr.vv, self._logdet_D)
            quad[here], logdet[here] = q, ld
            here[here] = ~ok
        if here.any():
            quad[here], logdet[here] = qr_terms(R[here], pr.Lg, pr.v, pr.chi2_0, self._logdet_D)
        away = period != self.period
        if away.any():
            pg = self._gram_at()
            rest = away.copy()
            if pg.yDy < CANCELLATION_SAFE:
                G, h = pg.gram(2 * np.pi / period[away])
                q, ld, ok = fast_terms(R[away], G, h, 0.0, pg.yDy, self._logdet_D)
                quad[away], logdet[away] = q, ld
                rest[away] = ~ok
            for i in np.flatnonzero(rest):
                p_i = self._project(float(period[i]))
                quad[i], logdet[i] = (v[0] for v in qr_terms(R[i:i + 1], p_i.Lg, p_i.v, p_i.chi2_0,
                                                             self._logdet_D))
        return quad, logdet
