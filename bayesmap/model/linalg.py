"""Small dense linear algebra used by the evidence (kept apart so that ``linear`` reads as the
model)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.util import seeds as _random
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["Posterior", "gaussian_posterior", "nuisance_gaussian", "pivoted_row_factor"]


def pivoted_row_factor(F: NDArray[Any], overwrite: bool = False) -> NDArray[Any]:
    """Factor ``P`` with ``F F^H = P P^H`` by Gram–Schmidt over the rows of F, largest first.

    F has shape (..., h, n) with few rows h.  Pivoting on the largest remaining row makes
    the factorisation rank-revealing: a row that is (numerically) a combination of the
    others leaves a residual of size ε‖F‖, whose column in P then contributes only
    (ε‖F‖)² to ``S = I + P^H G P``.  Without pivoting a near-zero first row would pick a
    noise direction and smear a large row over two columns (cancellation at ε‖F‖²).
    ``overwrite``: F (C-ordered float64 or complex128) may be used as the work array.
    """
    batch, (h, n) = F.shape[:-2], F.shape[-2:]
    cplx = np.iscomplexobj(F)
    X = np.array(F, dtype=np.complex128 if cplx else np.float64,
                 copy=None if overwrite else True, order="C").reshape(-1, h, n)
    Xv = X.view(np.float64)  # (B, h, 2n) for complex: |row|² as one real contraction
    P = np.empty((X.shape[0], h, h), dtype=X.dtype)
    rows = np.arange(X.shape[0])
    tmp = np.empty_like(X)
    for i in range(h):
        norms = np.einsum("bhn,bhn->bh", Xv, Xv)
        piv = np.argmax(norms, axis=-1)
        nrm = np.sqrt(norms[rows, piv])
        # (B, n); a zero row stays zero
        q = X[rows, piv] * (1.0 / np.where(nrm > 0, nrm, 1.0))[:, None]
        c = np.einsum("bhn,bn->bh", X, np.conj(q) if cplx else q)  # einsum: no per-matrix BLAS call
        P[:, :, i] = c
        if i + 1 < h:
            X -= np.multiply(c[:, :, None], q[:, None, :], out=tmp)
    return P.reshape(batch + (h, h))


@dataclass(frozen=True)
class Posterior:
    """Conditional Gaussian posterior of the real coefficients at fixed (β, λ, γ, κ).

    Attributes
    ----------
    mean : ndarray (n,)
    cov : ndarray (n, n)
    """

    mean: FloatArray
    cov: FloatArray
    _sd: FloatArray = field(repr=False)  # prior standard deviations Σ^½ (n,)
    _K: FloatArray = field(repr=False)  # Σ^½ V^T (n, q)
    _Q1: FloatArray = field(repr=False)  # top block of Q in [K; I] = Q R (n, q)
    _Rt: FloatArray = field(repr=False)  # R^T, lower triangular (q, q)
    _v: FloatArray = field(repr=False)  # whitened data (q,)
    _size: int = field(default=0, repr=False)  # leading entries that are map coefficients (0: all)
    # S with Σ_map = S Sᵀ (None: diagonal)
    _root: FloatArray | None = field(default=None, repr=False)
    # the prior mean of the map (None: zero)
    _shift: FloatArray | None = field(default=None, repr=False)

    @property
    def std(self) -> FloatArray:
        """The marginal standard deviations, the square root of the covariance's diagonal."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    def draw(self, rng: np.random.Generator | int, size: int = 1) -> FloatArray:
        """Exact draws, shape (size, n), by Matheron's rule (cost O(n q) each)."""
        gen = _random.generator(rng)
        size = _validate.degree(size, "size")
        z0 = gen.standard_normal((size, self._sd.size))  # prior draw, whitened
        e = gen.standard_normal((size, self._v.size))
        x = np.linalg.solve(self._Rt, (self._v[None, :] - z0 @ self._K - e).T)
        out = self._sd * (z0 + (self._Q1 @ x).T)
        out = _from_whitened(out, self._root, self._shift)
        return out[:, : self._size] if self._size else out


def _from_whitened(z: FloatArray, root: FloatArray | None, shift: FloatArray | None) -> FloatArray:
    """Map entries from the whitened unknowns: a = S z + μ on the leading block (rows of ``z``)."""
    if root is None and shift is None:
        return z
    out = np.array(z, dtype=float)
    n = (root if root is not None else shift).shape[0]  # type: ignore[union-attr]
    if root is not None:
        out[..., :n] = out[..., :n] @ root.T
    if shift is not None:
        out[..., :n] += shift
    return out


def gaussian_posterior(V: FloatArray, var: FloatArray, v: FloatArray, where: str,
                       root: FloatArray | None = None,
                       shift: FloatArray | None = None) -> Posterior:
    """Conditional Gaussian of coefficients with prior variances ``var`` given whitened data
    ``v = V a + e``.

    ``V`` is (q, n): the whitened design.  ``where`` names the parameters in errors.  A prior
    dense on the leading block a_map = S z + μ (``root`` S, ``shift`` μ, data already less
    Vμ) is handled in the whitened unknowns z ~ N(0, I) there.
    """
    if root is not None:
        n = root.shape[0]
        V = np.concatenate([V[:, :n] @ root, V[:, n:]], axis=1)
        var = np.concatenate([np.ones(n), var[n:]])
    if root is not None or shift is not None:
        white = gaussian_posterior(V, var, v, where)
        mean = _from_whitened(white.mean, root, shift)
        cov = white.cov
        if root is not None:
            n = root.shape[0]
            T = np.eye(cov.shape[0])
            T[:n, :n] = root
            cov = T @ cov @ T.T
        return replace(white, mean=mean, cov=cov, _root=root, _shift=shift)
    sd = np.sqrt(var)
    # Whitened z = Σ^-½ a solves min |K^T z - v|² + |z|² with K = Σ^½ V^T.  The QR of
    # [K; I] = Q R gives S_q = I + V Σ V^T = R^T R without forming S_q (with tiny noise
    # and a weak prior it is huge, low-rank, and rounds to an indefinite matrix), and
    # the mean K S_q^-1 v = Q1 R^-T v without squaring the condition number.
    K = sd[:, None] * V.T
    Q, R = np.linalg.qr(np.vstack([K, np.eye(K.shape[1])]))
    sign = np.where(np.diag(R) < 0, -1.0, 1.0)
    Q1 = Q[: K.shape[0]] * sign
    Rt = np.ascontiguousarray((R * sign[:, None]).T)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if np.linalg.norm(K) < 1.0:
            # weak data: Q1's absolute error ε would swamp K ~ sd/σ; use S_q^-1 = R^-1 R^-T directly
            mean = sd * (K @ np.linalg.solve(Rt.T, np.linalg.solve(Rt, v)))
        else:
            mean = sd * (Q1 @ np.linalg.solve(Rt, v))
        U = sd[:, None] * Q1
        cov = np.diag(var) - U @ U.T
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
        raise ValueError(
            f"the conditional posterior overflowed at {where} (largest prior variance "
            f"{float(np.max(var)):.3g}); expected prior variances "
            "(1/lam)(gamma/l)^kappa and data scaled so that both stay below ~1e150")
    return Posterior(mean, cov, sd, K, Q1, Rt, v)


def _inverse_root(X: FloatArray) -> FloatArray:
    """Upper-triangular R with I + X Xᵀ = RᵀR for X (q, m): the R of the QR of [Xᵀ; I_q]."""
    q = X.shape[0]
    R = np.asarray(np.linalg.qr(np.vstack([X.T, np.eye(q)]), mode="r"))
    return R * np.where(np.diag(R) < 0, -1.0, 1.0)[:, None]


def nuisance_gaussian(V: FloatArray, map_var: FloatArray, nuisances: Any, v: FloatArray) -> Any:
    """Marginal Gaussian of the nuisances, the map integrated out, without cancellation.

    Whitened data v = V_a Σ_a^½ z_a + V_b s z_b + e (z ~ N(0, I)).  With the map in the
    noise, C_a = I + V_a Σ_a V_aᵀ = R_aᵀR_a (QR, never formed), W = R_a^-T V_b s, and the
    posterior of z_b has precision I + WᵀW = R_bᵀR_b: Cov_b = s R_b^-1 R_b^-T s and mean
    s R_b^-1 R_b^-T Wᵀ R_a^-T v.  Both are sums of positive terms: with broad priors the
    nuisance covariance is the WLS one to rounding (the subtraction Σ − UUᵀ loses it all).
    """
    from bayesmap.model.components import NuisancePosterior

    n = map_var.size
    s = nuisances.sd
    Va = V[:, :n] * np.sqrt(map_var)[None, :]
    Ra = _inverse_root(Va)  # (q, q)
    W = np.linalg.solve(Ra.T, V[:, n:] * s[None, :])
    Rb = _inverse_root(W.T)  # (k, k): I + WᵀW = RbᵀRb
    Rinv = np.linalg.solve(Rb, np.eye(Rb.shape[0]))
    mean = s * (Rinv @ (Rinv.T @ (W.T @ np.linalg.solve(Ra.T, v))))
    cov = (s[:, None] * (Rinv @ Rinv.T)) * s[None, :]
    return NuisancePosterior(tuple(nuisances.names), mean, cov)
