r"""The evidence engine: the cached state of a model's data and the evaluation of a parameter batch.

The model (:mod:`bayesmap.model.surface`) assembles the parts; this module owns the
numbers that are computed once from the data and used at every evaluation:

* the *terms* (:class:`~bayesmap.model.kinds.Term`): one block of columns of the time basis
  W̃ and one block of rows of the rotated kernels B each, with the weight of each data row
  on each term (``weights``, (N, n_terms));
* the data whitened on the basis [W̃, fixed nuisances] at the model's period
  (:class:`~bayesmap.model.gram.WhitenedData`), the r-index layout of the frequency
  blocks, and the whitened columns of :class:`~bayesmap.model.evidence.WhitenedColumns`;
* the free-period Gram (:class:`~bayesmap.model.gram.PeriodGram`), built when first asked.

A :class:`Batch` is one named parameter batch, validated and flattened to K sets: the
sampler's parameters reach the engine only through it, by name.

Paths of :meth:`EvidenceEngine.terms`.  At the model's period, for a prior without a mean
and no parameter-dependent component, the whitened columns are formed straight from the
per-frequency factors and factored by a certified Cholesky (the fast path of the
standard model).  Otherwise the prior factor R is formed and the Gram is augmented per
set: by G(ω) at another period, by the columns C(θ) of parameter-dependent components
(:math:`G_{aug} = [[G, g], [g^T, h]]`, :math:`g = \tilde W^T D^{-1} C`, O(N r m) per set),
and the data are shifted by a prior mean, :math:`\mathbf y - A\boldsymbol\mu`.  The
Cholesky of :func:`~bayesmap.model.evidence.fast_terms` takes these, with an exact QR from
the rows as the fallback.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.forward.design import cos_row, kernel_parts, sensitivity, sin_row, sinusoids
from bayesmap.model import evidence as ev
from bayesmap.model.components import LinearComponent, Nuisances, checked_columns, checked_sd
from bayesmap.model.gram import PeriodGram, WhitenedData, whiten
from bayesmap.model.kinds import Term
from bayesmap.model.noise import NoiseLayout, NoiseModel
from bayesmap.model.priors import MapPrior
from bayesmap.sphere.harmonics import n_packed, packed_index
from bayesmap.sphere.kernels import KERNELS
from bayesmap.util.types import FloatArray

__all__ = ["Batch", "EvidenceEngine"]


@dataclass(frozen=True)
class Batch:
    """One validated parameter batch of K sets, by role.

    ``prior`` and ``extra`` hold the arguments of the map prior and of the components by
    name, ``scales`` the scale parameters of the terms by name, ``law`` the limb-darkening
    coefficients (K, n_limb).  ``omega`` is None for a model without sky orientation.
    """

    beta: FloatArray
    prior: dict[str, FloatArray]
    omega: FloatArray | None
    scales: dict[str, FloatArray]
    period: FloatArray
    law: FloatArray
    extra: dict[str, FloatArray] = field(default_factory=dict)
    noise: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return int(self.beta.size)

    def take(self, which: NDArray[Any] | slice) -> Batch:
        """The sets ``which`` (a mask or indices)."""
        def pick(d: Mapping[str, FloatArray]) -> dict[str, FloatArray]:
            return {k: v[which] for k, v in d.items()}
        return Batch(self.beta[which], pick(self.prior),
                     None if self.omega is None else self.omega[which],
                     pick(self.scales), self.period[which], self.law[which], pick(self.extra),
                     pick(self.noise))

    def one(self, i: int = 0) -> dict[str, float]:
        """Set ``i`` as plain floats by role name (for messages)."""
        out = {"beta": float(self.beta[i]), **{k: float(v[i]) for k, v in self.prior.items()}}
        if self.omega is not None:
            out["position_angle"] = float(self.omega[i])
        out.update({k: float(v[i]) for k, v in self.scales.items()})
        out["period"] = float(self.period[i])
        out.update({f"u{k + 1}": float(u) for k, u in enumerate(self.law[i])})
        out.update({k: float(v[i]) for k, v in self.extra.items()})
        out.update({k: float(v[i]) for k, v in self.noise.items()})
        return out


class EvidenceEngine:
    """The data-dependent state of a model and the evidence of a :class:`Batch`.

    Parameters
    ----------
    L, period, t0 : the model's degree, period and reference epoch
    terms : sequence of Term
        In the order of the rows of B and the column blocks of W̃.
    times, weights, sigma, y : the stacked rows: (N,), (N, n_terms), (N,), (N,)
    row_channels : (N,) names of each row's channel (for the components)
    nuisances : Nuisances
        The fixed linear components, joined to W̃ once.
    components : sequence of LinearComponent
        Parameter-dependent columns, marginalised per set.
    prior : MapPrior
    sky : bool
        Whether Ω turns the astrometric terms.
    noise : NoiseModel, optional
        Sampled noise scales and excess noises (:mod:`bayesmap.model.noise`).
    row_kinds : (N,) each row's channel kind (for the noise model)
    row_projection, row_frames : (N, 3) each row's weights of (X, Y, F) and (N,) its frame
        (for components that act on some frames)
    """

    def __init__(self, L: int, period: float, t0: float, terms: Sequence[Term], times: FloatArray,
                 weights: FloatArray, sigma: FloatArray, y: FloatArray, row_channels: NDArray[Any],
                 nuisances: Nuisances, components: Sequence[LinearComponent], prior: MapPrior,
                 sky: bool, noise: NoiseModel | None = None,
                 row_kinds: Sequence[str] | None = None,
                 row_projection: FloatArray | None = None,
                 row_frames: Sequence[str] | None = None) -> None:
        self.L, self.period, self.t0 = L, period, t0
        self.terms = tuple(terms)
        # the kernel of each term
        self.kernels = tuple(KERNELS[t.kernel_index] for t in self.terms)
        self.ids = tuple(t.kernel_index for t in self.terms)  # indices into KERNELS
        self.times, self.weights, self.sigma, self.y = times, weights, sigma, y
        self.row_channels = tuple(str(r) for r in row_channels)  # what components are given
        self.nuisances, self.components, self.prior = nuisances, tuple(components), prior
        self.sky = sky
        self.turn = self._turned_pair() if sky else None
        self.scaled = tuple((i, t.scale) for i, t in enumerate(self.terms) if t.scale)
        # (× cos β?, unit) of each scaled term: Term.projected, Term.unit
        self._gains = tuple((self.terms[i].projected, self.terms[i].unit) for i, _ in self.scaled)
        self.component_sd = [checked_sd(c, y) for c in self.components]
        nf = 2 * L + 1
        self.r_map = len(self.terms) * nf
        self.data = self.whiten(period)
        self.r = self.data.G.shape[0]
        self.logdet_D = float(2.0 * np.sum(np.log(sigma)))
        self.n_data = int(times.size)
        # built when a period other than the model's is asked for
        self._period_gram: PeriodGram | None = None
        # the last other period's whitened data
        self._other: tuple[float, WhitenedData] | None = None
        # Lg⁺ of the model period's whitened data (for components, built when first asked)
        self._lg_pinv: FloatArray | None = None
        # the rows at the model's period divided by σ (_whitened_rows), built when first asked
        self._rows: tuple[FloatArray, FloatArray] | None = None
        # r-index layout of M for the frequency blocks
        nh = len(self.terms)
        f = np.arange(1, L + 1)
        i0 = np.arange(nh) * nf
        ic = np.arange(nh)[:, None] * nf + cos_row(f)  # (nh, L): cos rows of each term
        is_ = np.arange(nh)[:, None] * nf + sin_row(f)
        self.layout = (i0, ic, is_)
        ll, ff = np.meshgrid(np.arange(L + 1), np.arange(L + 1), indexing="ij")
        # (f, l) -> packed (l, f) index of the rotated kernels; l < f points at an appended zero
        self.pad = np.where(ll >= ff, packed_index(ll, np.minimum(ff, ll)), n_packed(L)).T
        self.wf = np.where(np.arange(L + 1) == 0, 1.0, 2.0)
        # the terms' kernel phases
        phase = kernel_parts(L, np.zeros(()), self.ids, np.zeros(0))[1][:, 0]
        self.columns = ev.WhitenedColumns(self.data.Lg, self.layout, self.r_map, nuisances.sd,
                                          phase)
        # what components acting on some frames are given (LinearComponent.frames)
        self.row_projection = np.zeros((self.n_data, 3)) if row_projection is None \
            else row_projection
        self.row_frames = tuple(row_frames) if row_frames is not None else ("",) * self.n_data
        self.noise = NoiseModel() if noise is None else noise
        self.row_kinds = tuple(str(k) for k in (row_kinds if row_kinds is not None
                                                else ("",) * self.n_data))
        self.noise_layout = NoiseLayout(self.noise, self.row_kinds, sigma, *self._whitened_rows(
            period)) if self.noise.active else None

    def _turned_pair(self) -> tuple[int, int]:
        turned = [(t.kernel, i) for i, t in enumerate(self.terms) if t.turned]
        kernels = sorted(k for k, _ in turned)
        if kernels != ["x", "y"]:
            raise ValueError("expected one x and one y term turned by the position angle; "
                             f"got {kernels}")
        d = dict(turned)
        return d["x"], d["y"]

    # ---------------------------------------------------------------- the basis
    def basis(self, period: float) -> FloatArray:
        """The time basis W̃ at ``period``, (N, r_map): each row's term weights times its
        sinusoids."""
        W = sinusoids(self.times, self.L, period, self.t0)
        Wt = self.weights[:, :, None] * W[:, None, :]
        return Wt.reshape(self.times.size, self.r_map)

    def whiten(self, period: float, extra: FloatArray | None = None,
               shift: FloatArray | None = None, sigma: FloatArray | None = None) -> WhitenedData:
        """The data (less ``shift``) whitened on [W̃(period), nuisances, ``extra`` columns], by
        ``sigma`` (default the formal σ)."""
        cols = [self.basis(period), self.nuisances.columns]
        if extra is not None:
            cols.append(extra)
        y = self.y if shift is None else self.y - shift
        return whiten(np.concatenate(cols, axis=1), y, self.sigma if sigma is None else sigma)

    def _whitened_rows(self, period: float) -> tuple[FloatArray, FloatArray]:
        """The rows [W̃(period), nuisances] and the data, divided by the formal σ (kept for the
        model's period, which components and the noise model ask for at every evaluation)."""
        if period == self.period and self._rows is not None:
            return self._rows
        iv = 1.0 / self.sigma
        Ww = np.concatenate([self.basis(period), self.nuisances.columns], axis=1) * iv[:, None]
        rows = (Ww, self.y * iv)
        if period == self.period:
            self._rows = rows
        return rows

    def noise_sigma(self, batch: Batch) -> FloatArray | None:
        """Each set's noise standard deviations (K, N), or None without a noise model: the
        formal σ over the square root of the layout's factor on D⁻¹ of each row."""
        layout = self.noise_layout
        if layout is None:
            return None
        return self.sigma / np.sqrt(layout.row_factors(layout.factors(batch.noise, batch.size)))

    def _noise_data(self, batch: Batch) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                                  FloatArray]:
        """(G, h, yᵀD⁻¹y, log|D|, row factors) per set under the noise model
        (:class:`~bayesmap.model.noise.NoiseLayout`); rows at another period per set."""
        layout = self.noise_layout
        assert layout is not None
        f = layout.factors(batch.noise, batch.size)
        G, h, yy, logdet = layout.terms(f)
        rows = layout.row_factors(f)
        for j in np.flatnonzero(batch.period != self.period):
            Ww, yw = self._whitened_rows(float(batch.period[j]))
            Wf = Ww * rows[j, :, None]
            G[j], h[j] = Wf.T @ Ww, Wf.T @ yw
        return G, h, yy, logdet, rows

    def whitened_at(self, period: float) -> WhitenedData:
        """:meth:`whiten` at ``period``, cached for the model's period and the last other one."""
        if period == self.period:
            return self.data
        if self._other is None or self._other[0] != period:
            self._other = (period, self.whiten(period))
        return self._other[1]

    def period_gram(self) -> PeriodGram:
        if self._period_gram is None:
            self._period_gram = PeriodGram(self.L, self.times, self.sigma, self.y, self.weights,
                                           self.nuisances.columns, self.t0, 2 * np.pi / self.period)
        return self._period_gram

    # ---------------------------------------------------------------- pieces
    def scale_list(self, batch: Batch) -> list[tuple[int, FloatArray]]:
        """Each scaled term's factor per set: its scale parameter, times cos β where the term
        is projected, times its unit."""
        out = []
        for (i, name), (projected, unit) in zip(self.scaled, self._gains):
            s = batch.scales[name]
            if projected:
                s = s * np.cos(batch.beta)
            out.append((i, s * unit if unit != 1.0 else s))
        return out

    def frame(self, Z: FloatArray, batch: Batch, *, columns: bool) -> FloatArray:
        """Z turned by Ω and scaled, with the nuisance block
        (:func:`bayesmap.model.evidence.frame`)."""
        block = self.nuisances.sd if columns else np.ones(self.nuisances.size)
        return ev.frame(Z, batch.omega, self.scale_list(batch), self.L, block, self.turn or (0, 1))

    def factors(self, batch: Batch) -> tuple[FloatArray, NDArray[Any], NDArray[Any]]:
        """The real frequency factors (P_0, P_f) of the batch and the terms' kernel phases."""
        # the rotated kernels are phase · c
        c, phase = kernel_parts(self.L, batch.beta, self.ids, batch.law)
        if self.prior.diagonal:
            var = self.prior.degree_variance(self.L, batch.prior)
            p0, pf = ev.frequency_factors(c, var, self.pad, self.wf)
        else:
            roots = self.prior.order_roots(self.L, batch.prior)
            p0, pf = ev.frequency_factors(c, None, self.pad, self.wf, roots=roots)
        return p0, pf, phase

    def sensitivity(self, batch: Batch) -> FloatArray:
        """B(β, u) of the terms for set 0, turned and scaled, with the nuisances' identity block."""
        B = sensitivity(self.L, float(batch.beta[0]), self.kernels, limb_darkening=batch.law[0])
        return self.frame(B.reshape(1, -1, B.shape[-1]), batch.take(slice(0, 1)), columns=False)[0]

    def component_columns(self, batch: Batch) -> FloatArray | None:
        """The parameter-dependent columns, (K, N, m), or None without components."""
        if not self.components:
            return None
        K, N = batch.size, self.times.size
        blocks = []
        for c in self.components:
            args = {a: batch.extra[a] for a in c.arguments}
            rows = {"projection": self.row_projection, "frames": self.row_frames,
                    "kinds": self.row_kinds} if c.frames else {}
            blocks.append(checked_columns(c, c.columns(self.times, self.row_channels, args,
                                                       **rows), K, N))
        return np.concatenate([np.broadcast_to(b, (batch.size,) + b.shape[-2:]) for b in blocks],
                              axis=-1)

    @property
    def component_names(self) -> tuple[str, ...]:
        return tuple(n for c in self.components for n in c.names)

    # ---------------------------------------------------------------- the evidence
    def terms_of(self, batch: Batch) -> tuple[FloatArray, FloatArray]:
        """(yᵀC⁻¹y, log|C|) for a batch of valid parameters."""
        p0, pf, phase = self.factors(batch)
        mean = self.prior.mean(self.L, batch.prior)
        quad, logdet = np.full(batch.size, np.nan), np.full(batch.size, np.nan)
        simple = mean is None and not self.components and not self.noise.active
        here = (batch.period == self.period) if simple else np.zeros(batch.size, dtype=bool)
        if here.any():  # P = Lgᵀ R from the factors, never R itself
            sub = batch if here.all() else batch.take(here)
            T = ev.channel_turn(sub.omega, self.scale_list(sub), p0.shape[1], self.turn or (0, 1))
            a0, a1 = (p0, pf) if here.all() else (p0[here], pf[here])
            quad[here], logdet[here] = ev.fixed_period_terms(
                self.columns.columns(a0, a1, T), self.data, self.logdet_D,
                lambda D2: self.columns.certified(a0, a1, T, D2))
        rest = ~here
        if rest.any():
            idx = np.flatnonzero(rest)
            q, d = self._general_terms(batch.take(rest), phase.real * p0[rest],
                                       phase[None] * pf[rest],
                                       None if mean is None else mean[rest])
            quad[idx], logdet[idx] = q, d
        return quad, logdet

    def _general_terms(self, batch: Batch, p0: FloatArray, pf: NDArray[Any], mean: FloatArray | None
                       ) -> tuple[FloatArray, FloatArray]:
        """The Gram augmented per set: another period, parameter-dependent columns, a prior mean."""
        R = self.frame(ev.prior_factor(p0, pf, self.layout, self.r_map, self.L), batch,
                       columns=True)
        away = batch.period != self.period
        logdet_D: float | FloatArray = self.logdet_D
        rows: FloatArray | None = None  # the noise model's factors on D⁻¹ per row
        yDy: float | FloatArray
        if self.noise.active:
            G, h, yDy, logdet_D, rows = self._noise_data(batch)
        elif away.any():
            pg = self.period_gram()
            G = np.broadcast_to(self.data.G, (batch.size,) + self.data.G.shape).copy()
            h = np.broadcast_to(self.data.h, (batch.size,) + self.data.h.shape).copy()
            G[away], h[away] = pg.gram(2 * np.pi / batch.period[away])
            yDy = pg.yDy
        else:
            G, h, yDy = self.data.G, self.data.h, self.data.chi2_0 + self.data.vv
        C = self.component_columns(batch)
        total: float | FloatArray = yDy
        if C is not None:  # [[G, g], [gᵀ, h_C]] with g = W̃ᵀD⁻¹C, per set
            G, h, R = self._augment(batch, G, h, R, C, rows)
        # y − Aμ: h − G b, yᵀD⁻¹y − 2 bᵀh + bᵀGb with b the basis coefficients of Aμ
        if mean is not None:
            b = np.zeros((batch.size, h.shape[-1]))
            kernels = sensitivity(self.L, batch.beta, self.kernels, limb_darkening=batch.law)
            B = self.frame(kernels.reshape(batch.size, self.r_map, -1), batch, columns=False)
            b[:, : self.r_map] = np.einsum("krn,kn->kr", B[:, : self.r_map, : mean.shape[1]], mean)
            Gb = (G @ b[..., None])[..., 0]
            hb = np.broadcast_to(h, b.shape)
            total = yDy - 2.0 * np.sum(b * hb, axis=-1) + np.sum(b * Gb, axis=-1)
            h = hb - Gb
        quad, logdet = np.full(batch.size, np.nan), np.full(batch.size, np.nan)
        rest = np.ones(batch.size, dtype=bool)
        if np.max(total) < ev.CANCELLATION_SAFE:
            quad, logdet, ok = ev.fast_terms(R, G, h, 0.0, total, logdet_D)
            rest = ~ok
        sd = None if rows is None else self.sigma / np.sqrt(rows)
        # components at the model's period (σ as given, no prior mean): the exact residual
        # form, N-independent once the columns are projected
        residual = rest & (batch.period == self.period) if C is not None and rows is None \
            and mean is None else np.zeros(batch.size, dtype=bool)
        if C is not None and residual.any():
            Lg, v, chi2 = self._component_whitened(C[residual])
            quad[residual], logdet[residual] = ev.qr_whitened(
                np.swapaxes(Lg, 1, 2) @ R[residual], v, chi2, self.logdet_D)
            rest &= ~residual
        for j in np.flatnonzero(rest):  # exact, from the rows of that set (rare: costs O(N r²))
            one = batch.take(np.array([j]))
            extra = None if C is None else C[j]
            shift = None if mean is None else self.design(one) @ mean[j]
            w = self.whiten(float(batch.period[j]), extra, shift, None if sd is None else sd[j])
            q, d = ev.qr_terms(R[j:j + 1], w.Lg, w.v, w.chi2_0,
                               float(np.atleast_1d(logdet_D)[j if np.ndim(logdet_D) else 0]))
            quad[j], logdet[j] = q[0], d[0]
        return quad, logdet

    def _component_whitened(self, C: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        r"""The data whitened on [W̃, nuisances, C] per set, from the model period's whitened data
        and the columns C (K, N, m): (Lg (K, r + m, q + m), v (K, q + m), χ²₀ (K,)).

        With the fixed basis X₀ = Q₀T₀ (G = LgLgᵀ, Lg = T₀ᵀ, v = Q₀ᵀy, residual r₀), the
        columns' share in span X₀ is B = Q₀ᵀC = Lg⁺X₀ᵀC, the rest C⊥ = C − Q₀B has
        S = C⊥ᵀC⊥ = CᵀC − BᵀB = VΛVᵀ, and the data's share along it is
        c = Λ^{-1/2}VᵀC⊥ᵀr₀ with C⊥ᵀr₀ = Cᵀy − Bᵀv (r₀ ⊥ Q₀).  Then
        Lg_aug = [[Lg, 0], [Bᵀ, VΛ^{1/2}]], v_aug = [v, c] and χ²₀ − |c|²: the data enter as
        residuals, so nothing cancels at the scale of yᵀD⁻¹y (the route of :func:`fast_terms`
        cancels there, and gives up above ``CANCELLATION_SAFE``).  Directions of C inside
        span X₀ (λ below 1e-12 of CᵀC's diagonal) add nothing and are left out.
        """
        data = self.data
        Ww, yw = self._whitened_rows(self.period)
        Cw = C / self.sigma[None, :, None]
        g = np.matmul(Ww.T, Cw)  # X₀ᵀC, (K, r, m)
        pinv = self._lg_pinv
        if pinv is None:
            pinv = self._lg_pinv = np.asarray(np.linalg.pinv(data.Lg), dtype=float)
        B = np.matmul(pinv, g)  # (K, q, m)
        Bt = np.swapaxes(B, 1, 2)
        CtC = np.swapaxes(Cw, 1, 2) @ Cw
        S = CtC - Bt @ B
        rc = np.swapaxes(Cw, 1, 2) @ yw - Bt @ data.v  # C⊥ᵀr₀, (K, m)
        lam, V = np.linalg.eigh(S)
        scale = np.max(np.einsum("kii->ki", CtC), axis=-1, keepdims=True)
        keep = lam > 1e-12 * scale
        root = np.where(keep, np.sqrt(np.where(keep, lam, 1.0)), 0.0)
        c = np.where(keep, (np.swapaxes(V, 1, 2) @ rc[..., None])[..., 0] / np.where(
            keep, root, 1.0), 0.0)
        K_, r, m = g.shape
        q = data.Lg.shape[1]
        Lg = np.zeros((K_, r + m, q + m))
        Lg[:, :r, :q] = data.Lg
        Lg[:, r:, :q] = Bt
        Lg[:, r:, q:] = V * root[:, None, :]
        v = np.concatenate([np.broadcast_to(data.v, (K_, q)), c], axis=1)
        return Lg, v, np.maximum(data.chi2_0 - np.sum(c * c, axis=1), 0.0)

    def _augment(self, batch: Batch, G: FloatArray, h: FloatArray, R: FloatArray, C: FloatArray,
                 rows: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``rows``: the noise model's factors on D⁻¹ per set and row (K, N), or None."""
        K_, r, m = batch.size, G.shape[-1], C.shape[-1]
        iv = 1.0 / self.sigma
        Cw = C * iv[None, :, None]
        yw = self.y * iv
        Cf = Cw if rows is None else Cw * rows[:, :, None]  # D⁻¹ C in whitened units
        Ga = np.zeros((K_, r + m, r + m))
        ha = np.zeros((K_, r + m))
        Ga[:, :r, :r] = G
        ha[:, :r] = h
        for P in np.unique(batch.period):
            at = batch.period == P
            Ww = self._whitened_rows(float(P))[0]
            g = np.matmul(Ww.T, Cf[at])  # (K_at, r, m), batched BLAS
            Ga[at, :r, r:] = g
            Ga[at, r:, :r] = np.swapaxes(g, 1, 2)
        CfT = np.swapaxes(Cf, 1, 2)
        Ga[:, r:, r:] = CfT @ Cw
        ha[:, r:] = CfT @ yw
        sd = np.concatenate(self.component_sd)
        Ra = np.zeros((K_, r + m, R.shape[2] + m))
        Ra[:, :r, : R.shape[2]] = R
        Ra[:, r + np.arange(m), R.shape[2] + np.arange(m)] = sd
        return Ga, ha, Ra

    # ---------------------------------------------------------------- one set, dense
    def design(self, batch: Batch) -> FloatArray:
        """The dense map design A (N, n) of set 0: W̃(P) times the turned, scaled kernels."""
        B = self.sensitivity(batch)[: self.r_map, : (self.L + 1) ** 2]
        return self.basis(float(batch.period[0])) @ B

    def whitened_system(self, batch: Batch) -> tuple[FloatArray, FloatArray, FloatArray,
                                                      FloatArray | None, FloatArray]:
        """(V, v, prior variances, map root or None, prior mean) of the joint Gaussian of set 0.

        The unknowns are [map (n), fixed nuisances (k), component amplitudes (m)]; the map's
        prior is N(μ, S Sᵀ) (S None: diagonal).  ``v = V z + e`` in whitened units.
        """
        n = (self.L + 1) ** 2
        args = {k: float(v[0]) for k, v in batch.prior.items()}
        root, map_var = self.prior.coefficient_root(self.L, args)
        mean = self.prior.mean(self.L, {k: v[:1] for k, v in batch.prior.items()})
        mu = np.zeros(n) if mean is None else mean[0]
        C = self.component_columns(batch.take(slice(0, 1)))
        extra = None if C is None else C[0]
        P = float(batch.period[0])
        sd = self.noise_sigma(batch.take(slice(0, 1)))
        if extra is None and mean is None and sd is None:
            w = self.whitened_at(P)
        else:
            w = self.whiten(P, extra, None if mean is None else self.design(batch) @ mu,
                            None if sd is None else sd[0])
        B = self.sensitivity(batch)
        if extra is not None:
            m = extra.shape[1]
            Baug = np.zeros((B.shape[0] + m, B.shape[1] + m))
            Baug[: B.shape[0], : B.shape[1]] = B
            Baug[B.shape[0]:, B.shape[1]:] = np.eye(m)
            B = Baug
        V = w.Lg.T @ B
        var = np.concatenate([map_var, self.nuisances.sd ** 2,
                              *(s ** 2 for s in self.component_sd)])
        return V, w.v, var, root, mu
