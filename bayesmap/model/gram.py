r"""The data projected onto the model's time basis: the Gram at a fixed period, and at any ω.

Every data row is :math:`\tilde w_k^T = (p_k \otimes W_k, n_k)`: the projection of (X, Y, F)
times the real sinusoids :math:`W_k = [1, \cos\varphi_k, \sin\varphi_k, \ldots]`,
:math:`\varphi_k = \omega(t_k - t_0)`, then the nuisance columns.  The evidence needs the
data only through :math:`G = \tilde W^T D^{-1}\tilde W`,
:math:`\mathbf h = \tilde W^T D^{-1}\mathbf y` and :math:`\mathbf y^T D^{-1}\mathbf y`
(:mod:`bayesmap.model.surface`).

**Fixed period** (:func:`project`): formed once from the rows and eigendecomposed, with the
residual χ²₀ computed from the rows (no cancellation).

**Free period** (:class:`PeriodGram`).  Products of sinusoids are sinusoids of the sum and
difference frequencies,

.. math::

    \cos f\varphi\cos f'\varphi = \tfrac12[\cos(f-f')\varphi + \cos(f+f')\varphi],\quad
    \sin f\varphi\sin f'\varphi = \tfrac12[\cos(f-f')\varphi - \cos(f+f')\varphi],

    \cos f\varphi\sin f'\varphi = \tfrac12[\sin(f+f')\varphi + \sin(f'-f)\varphi],

so the map block of *G* between channels *a* and *b* depends on ω only through the sums
:math:`Z^{ab}_j(\omega) = \sum_k w^{ab}_k e^{ij\omega\tau_k}`, j = 0..2L, with weights
:math:`w^{ab}_k = p_{ka}p_{kb}/\sigma_k^2` and :math:`\tau_k = t_k - t_0`; the map–nuisance
block and **h** need :math:`Z_j` (j ≤ L) with weights :math:`p_{ka}n_{kc}/\sigma_k^2` and
:math:`p_{ka}y_k/\sigma_k^2`; the nuisance block and :math:`\mathbf y^TD^{-1}\mathbf y` do not
depend on ω.  One evaluation is then O(N·L) (``direct``: the powers of
:math:`e^{i\omega\tau_k}` and one weighted sum per weight vector) instead of the O(N·L²) of
forming *G* from the rows.

**Near a reference frequency it is O(L) per weight**, independent of N.  With
:math:`\tau_k = c + s x_k`, :math:`x_k\in[-1, 1]`, and :math:`\omega = \omega_0 + \delta`,

.. math::

    Z_j(\omega) = e^{ij\delta c}\sum_{n\ge0}\frac{(ij\delta s)^n}{n!}M_{jn},\qquad
    M_{jn} = \sum_k w_k e^{ij\omega_0\tau_k}x_k^n,

with the moments *M* computed once.  For :math:`|\theta| = |j\delta s| \le 4` the terms are
bounded by :math:`|\theta|^n/n!\sum|w|`: their sum of magnitudes is at most
:math:`e^4\sum|w|` (rounding ~1e-14 relative) and truncating after :math:`n = 36` leaves
:math:`4^{37}/37!\,e^4 < 10^{-19}`, below rounding.  A frequency outside that range (the
walkers far from the posterior early in a run) uses ``direct``.  The tests check both
against *G* formed from the rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from numpy.typing import NDArray

from bayesmap.forward.design import cos_row, sin_row
from bayesmap.util.types import FloatArray

__all__ = ["PeriodGram", "WhitenedData", "whiten"]

# |j δ s| up to this uses the moment series with _TERMS terms (module notes)
_THETA_MAX = 4.0
_TERMS = 37


@dataclass(frozen=True)
class WhitenedData:
    """The data projected once: G = Lg Lg^T (rank q), h = Lg v, χ²₀ = yᵀD⁻¹y − |v|² (from the
    rows)."""

    G: FloatArray
    h: FloatArray
    Lg: FloatArray
    v: FloatArray
    chi2_0: float

    @property
    def vv(self) -> float:
        return float(self.v @ self.v)


def whiten(Wt: FloatArray, y: FloatArray, sigma: FloatArray) -> WhitenedData:
    """:class:`WhitenedData` of rows ``Wt`` (N, r), data ``y`` and noise ``sigma``.

    The Jacobi-scaled Gram is eigendecomposed so that a rank cut is relative per direction:
    channels whose noise differs by 1e6 (µas vs R★, or near-noiseless) must not lose the
    less precise channel's directions to a cut relative to the most precise one.
    """
    inv_sd = 1.0 / sigma
    Ws = Wt * inv_sd[:, None]
    ys = y * inv_sd
    G = Ws.T @ Ws
    h = Ws.T @ ys
    dg = 1.0 / np.sqrt(np.where(np.diag(G) > 0, np.diag(G), 1.0))
    evals, Q = np.linalg.eigh(dg[:, None] * G * dg[None, :])
    keep = evals > evals.max() * 1e-13 * G.shape[0]
    Qk, ek = Q[:, keep], evals[keep]
    Lg = (Qk * np.sqrt(ek)) / dg[:, None]
    v = (Qk.T @ (dg * h)) / np.sqrt(ek)
    z = dg * (Qk @ (v / np.sqrt(ek)))  # G^+ h
    return WhitenedData(G, h, Lg, v, float(np.sum((ys - Ws @ z) ** 2)))


def _assembly(L: int) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray, FloatArray]:
    """Index and coefficient tables: block[i, i'] = c1 X[i1] + c2 X[i2],
    X = [C_0..C_2L, S_0..S_2L]."""
    nf = 2 * L + 1
    f = np.zeros(nf, dtype=np.int64)
    is_sin = np.zeros(nf, dtype=bool)
    fr = np.arange(1, L + 1)
    f[cos_row(fr)] = fr
    f[sin_row(fr)] = fr
    is_sin[sin_row(fr)] = True
    fi, fj = f[:, None], f[None, :]
    si, sj = is_sin[:, None], is_sin[None, :]
    diff, summ = np.abs(fi - fj), fi + fj
    S0 = 2 * L + 1  # offset of the S_j in X
    # cc: (C_diff + C_sum)/2; ss: (C_diff - C_sum)/2; cos_i sin_j: (S_sum + sgn(fj - fi) S_diff)/2
    i1 = np.where(si == sj, diff, S0 + summ)
    i2 = np.where(si == sj, summ, S0 + diff)
    c1 = np.where(si == sj, 0.5, 0.5)
    c2 = np.where(~si & ~sj, 0.5,
                  np.where(si & sj, -0.5,
                           np.where(sj, 0.5 * np.sign(fj - fi), 0.5 * np.sign(fi - fj))))
    c1 = np.broadcast_to(c1, (nf, nf)).astype(float)
    return (np.broadcast_to(i1, (nf, nf)), np.broadcast_to(i2, (nf, nf)), c1,
            np.asarray(c2, dtype=float))


class PeriodGram:
    """G(ω) and h(ω) of the rows ``projection ⊗ W(t; ω)`` plus fixed ``columns``, for a batch of ω.

    Parameters
    ----------
    L : int
    times, sigma, values : (N,) arrays, all channels stacked
    projection : (N, nh) weights of the used channels (X, Y, F) per row
    columns : (N, k) nuisance columns
    t0 : float
    omega_ref : float
        The centre of the moment series (2π / the model's period).
    """

    def __init__(self, L: int, times: FloatArray, sigma: FloatArray, values: FloatArray,
                 projection: FloatArray, columns: FloatArray, t0: float,
                 omega_ref: float) -> None:
        self.L, self.nh, self.k = L, projection.shape[1], columns.shape[1]
        self.nf = 2 * L + 1
        self.tau = times - t0
        iv = 1.0 / sigma**2
        pairs = [(a, b) for a in range(self.nh) for b in range(a, self.nh)]
        second = [projection[:, a] * projection[:, b] * iv for a, b in pairs]  # j = 0..2L
        first = [projection[:, a] * columns[:, c] * iv
                 for a in range(self.nh) for c in range(self.k)]
        first += [projection[:, a] * values * iv for a in range(self.nh)]  # j = 0..L
        self.pairs = pairs
        weights = np.array(second + first).reshape(len(second) + len(first), times.size)
        self.n_second = len(second)
        # each weight vector only over the rows where it is non-zero (a channel's own rows),
        # grouped by row set
        self.n_weights = weights.shape[0]
        groups: dict[bytes, list[int]] = {}
        for i, w in enumerate(weights):
            groups.setdefault(np.flatnonzero(w).tobytes(), []).append(i)
        # rows, ids, weights
        self.groups: list[tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]] = []
        for members in groups.values():
            idx = np.array(members)
            rows = np.flatnonzero(weights[idx[0]])
            self.groups.append((rows, idx, weights[np.ix_(idx, rows)]))
        self.G_nn = columns.T @ (columns * iv[:, None])
        self.h_n = columns.T @ (values * iv)
        self.yDy = float(np.sum(values**2 * iv))
        self.i1, self.i2, self.c1, self.c2 = _assembly(L)
        # moments about omega_ref
        self.omega_ref = float(omega_ref)
        lo, hi = float(self.tau.min()), float(self.tau.max())
        self.c, self.s = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-300)
        x = (self.tau - self.c) / self.s
        j = np.arange(2 * L + 1)
        E0 = np.exp(1j * self.omega_ref * self.tau[:, None] * j)  # (N, 2L+1)
        powers = x[:, None] ** np.arange(_TERMS)  # (N, n)
        # (n_w, 2L+1, n)
        self.moments = np.empty((self.n_weights, 2 * L + 1, _TERMS), dtype=np.complex128)
        for rows, ids, Wg in self.groups:
            self.moments[ids] = np.einsum("wk,kj,kn->wjn", Wg, E0[rows], powers[rows])
        self.inv_fact = 1.0 / np.array([float(factorial(n)) for n in range(_TERMS)])

    # ---------------------------------------------------------------- the sums
    def direct(self, omega: FloatArray) -> NDArray[np.complex128]:
        """Z (K, n_w, 2L+1) by the O(N·L) sums: powers of e^{iωτ} per row set, one product per
        set."""
        omega = np.atleast_1d(omega)
        out = np.empty((omega.size, self.n_weights, 2 * self.L + 1), dtype=np.complex128)
        for rows, ids, Wg in self.groups:
            tau = self.tau[rows]
            for i, om in enumerate(omega):
                E = np.empty((tau.size, 2 * self.L + 1), dtype=np.complex128)
                E[:, 0] = 1.0
                if self.L:
                    z = np.exp(1j * om * tau)
                    E[:, 1] = z
                    for j in range(2, 2 * self.L + 1):
                        np.multiply(E[:, j - 1], z, out=E[:, j])
                out[i, ids] = Wg @ E
        return out

    def series(self, omega: FloatArray) -> NDArray[np.complex128]:
        """Z (K, n_w, 2L+1) from the moments; valid for |2L (ω − ω₀) s| <= 4 (module notes)."""
        delta = np.atleast_1d(omega) - self.omega_ref
        j = np.arange(2 * self.L + 1)
        theta = delta[:, None] * j * self.s  # (K, j)
        coef = (1j * theta[..., None]) ** np.arange(_TERMS) * self.inv_fact  # (K, j, n)
        Z = np.einsum("kjn,wjn->kwj", coef, self.moments)
        return Z * np.exp(1j * delta[:, None] * j * self.c)[:, None, :]

    def sums(self, omega: FloatArray) -> NDArray[np.complex128]:
        """Z by the series where it is exact to rounding, by the direct sums elsewhere."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        near = np.abs(omega - self.omega_ref) * 2 * self.L * self.s <= _THETA_MAX
        Z = np.empty((omega.size, self.n_weights, 2 * self.L + 1), dtype=np.complex128)
        if near.any():
            Z[near] = self.series(omega[near])
        if (~near).any():
            Z[~near] = self.direct(omega[~near])
        return Z

    # ---------------------------------------------------------------- assembly
    def gram(self, omega: FloatArray, *, direct: bool = False) -> tuple[FloatArray, FloatArray]:
        """(G (K, r, r), h (K, r)) at each ω; ``direct`` forces the O(N·L) sums."""
        Z = self.direct(omega) if direct else self.sums(omega)
        K, nf, nh, k = Z.shape[0], self.nf, self.nh, self.k
        r_map = nh * nf
        G = np.zeros((K, r_map + k, r_map + k))
        h = np.zeros((K, r_map + k))
        X = np.concatenate([Z.real, Z.imag], axis=-1)  # (K, n_w, 2 nf): C_0..C_2L, S_0..S_2L
        for w_i, (a, b) in enumerate(self.pairs):
            Xw = X[:, w_i]
            block = self.c1 * Xw[:, self.i1] + self.c2 * Xw[:, self.i2]
            G[:, a * nf:(a + 1) * nf, b * nf:(b + 1) * nf] = block
            if a != b:
                G[:, b * nf:(b + 1) * nf, a * nf:(a + 1) * nf] = np.swapaxes(block, 1, 2)
        f = np.arange(1, self.L + 1)
        first = Z[:, self.n_second:, : self.L + 1]  # (K, nh*k + nh, L+1)

        # (K, ..., L+1) -> (K, ..., nf) in W's layout
        def rows(zz: NDArray[np.complex128]) -> FloatArray:
            out = np.empty(zz.shape[:-1] + (nf,))
            out[..., 0] = zz[..., 0].real
            out[..., cos_row(f)] = zz[..., 1:].real
            out[..., sin_row(f)] = zz[..., 1:].imag
            return out

        mn = rows(first[:, : nh * k].reshape(K, nh, k, self.L + 1))  # (K, nh, k, nf)
        for a in range(nh):
            G[:, a * nf:(a + 1) * nf, r_map:] = np.swapaxes(mn[:, a], 1, 2)
            G[:, r_map:, a * nf:(a + 1) * nf] = mn[:, a]
        G[:, r_map:, r_map:] = self.G_nn
        h[:, :r_map] = rows(first[:, nh * k:]).reshape(K, r_map)
        h[:, r_map:] = self.h_n
        return G, h
