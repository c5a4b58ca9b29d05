r"""A noise model for real data: a sampled noise scale and an additive excess noise per kind.

Simulated data have exactly the σ they were drawn with; real data rarely do.  Gaia's own
solution carries the misfit of a source as ``agis_source_excess_noise``, added to every
CCD's error in quadrature, and a light curve's pipeline errors are often off by a factor.
For the rows of a channel kind *g* (``along_scan``, ``photometry``, ...) the noise model
replaces each formal variance by

.. math:: \sigma_i^2 \;\to\; s_g^2\,\sigma_i^2 + \epsilon_g^2,

with the **noise scale** :math:`s_g > 0` (parameter ``noise_scale_<kind>``; prior log-uniform
on [0.1, 10]) and the **excess noise** :math:`\epsilon_g \ge 0` (``excess_noise_<kind>``, in
the data's unit; prior half-normal with scale three times the kind's median σ).  Either can be
switched on alone.  Rows of kinds without one keep their σ.

What it costs, exactly.  The evidence needs the data only through the Gram
:math:`G = \tilde W^T D^{-1}\tilde W`, :math:`\mathbf h = \tilde W^T D^{-1}\mathbf y`,
:math:`\mathbf y^T D^{-1}\mathbf y` and :math:`\log|D|` (:mod:`bayesmap.model.gram`).  Group
the rows into *blocks* on which :math:`D^{-1}` is one factor :math:`f_b` times the formal
:math:`\Sigma_i^{-1} = 1/\sigma_i^2`:

* a kind with a scale alone is one block, :math:`f_b = 1/s_g^2`, whatever its σ's;
* a kind with an excess noise is one block per distinct value σ_b of its σ's,
  :math:`f_b = \sigma_b^2/(s_g^2\sigma_b^2 + \epsilon_g^2)`;
* the rows of the other kinds are one fixed block, f = 1.

Then, with the blocks' formal-weight sums :math:`G_b, \mathbf h_b, (y^2)_b` formed once,

.. math:: G(\theta) = \textstyle\sum_b f_b\,G_b,\qquad
          \log|D| = \sum_b \bigl[\textstyle\sum_{i\in b}\log\sigma_i^2 - n_b\log f_b\bigr],

one (K × n_blocks) by (n_blocks × r²) product for K walkers, exact, with no pass over the
rows.  So a noise scale costs O(n_kinds r²) per walker, independent of N, and so does an
excess noise when each kind's σ is uniform (or takes few values); with N distinct σ's an
excess noise costs O(N r²) per walker, the cost of forming the Gram from the rows, now one
matrix product for the batch (its stack holds n_blocks r² floats; above
``STACK_MAX`` floats the product runs per set over the rows, the same count without the
memory).  No cheaper exact form exists in general: G(ε) is a rational function of ε with a
pole at each −σ_i².  At a period other than the model's the Gram is formed from the rows per
set, O(N r²).

A noise scale shared by all rows is equivalent to scaling the map's prior and the nuisances'
prior widths by 1/s, so it keeps the evidence N-independent in the sense of the standard
model; an excess noise does not, unless the σ's are uniform.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from bayesmap.model.distributions import LogUniform, Normal
from bayesmap.model.parameters import Parameter
from bayesmap.util.types import FloatArray

__all__ = ["STACK_MAX", "NoiseLayout", "NoiseModel", "excess_parameter", "scale_parameter"]

#: Largest stack of block Grams (floats) kept; above it the Gram is formed per set from the rows.
STACK_MAX = 20_000_000

_SCALE = Parameter("noise_scale", LogUniform(0.1, 10.0), (0.0, np.inf), r"$s$",
                   "noise scale s (σ → sσ)", open_bounds=(True, False))
_EXCESS = Parameter("excess_noise", Normal(0.0, 1.0), (0.0, np.inf), r"$\epsilon$",
                    "excess noise ε (σ² → σ² + ε²)")


def scale_parameter(kind: str) -> Parameter:
    """``noise_scale_<kind>``, log-uniform on [0.1, 10]."""
    return replace(_SCALE, name=f"noise_scale_{kind}", argument=f"noise_scale_{kind}",
                   label=rf"$s_\mathrm{{{_tex(kind)}}}$",
                   text=f"noise scale s of {kind} (σ → sσ)")


def excess_parameter(kind: str, typical_sigma: float, unit: str) -> Parameter:
    """``excess_noise_<kind>`` in the data's ``unit``: half-normal, scale 3 × ``typical_sigma``."""
    return replace(_EXCESS, name=f"excess_noise_{kind}", argument=f"excess_noise_{kind}",
                   prior=Normal(0.0, 3.0 * typical_sigma),
                   label=rf"$\epsilon_\mathrm{{{_tex(kind)}}}$",
                   text=f"excess noise ε of {kind} [{unit}] (σ² → σ² + ε²)")


def _tex(kind: str) -> str:
    return kind.replace("_", r"\_")


@dataclass(frozen=True)
class NoiseModel:
    """Which kinds have a sampled noise scale and which an excess noise.

    Build it with :meth:`create`; the model declares its :meth:`parameters`.
    """

    scale: tuple[str, ...] = ()
    excess: tuple[str, ...] = ()

    @classmethod
    def create(cls, kinds: Sequence[str], noise_scale: bool | Sequence[str] = False,
               excess_noise: bool | Sequence[str] = False) -> NoiseModel:
        """True: every kind of the model; a sequence: those kinds (refused if absent)."""
        present = tuple(dict.fromkeys(kinds))

        def pick(value: bool | Sequence[str], what: str) -> tuple[str, ...]:
            if isinstance(value, (bool, np.bool_)):
                return present if value else ()
            if isinstance(value, str):
                value = (value,)
            chosen = tuple(dict.fromkeys(str(v) for v in value))
            absent = [k for k in chosen if k not in present]
            if absent:
                raise ValueError(f"expected {what} for channel kinds of the model {list(present)}; "
                                 f"got {absent}")
            return chosen

        return cls(pick(noise_scale, "noise_scale"), pick(excess_noise, "excess_noise"))

    @property
    def active(self) -> bool:
        return bool(self.scale or self.excess)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys((*self.scale, *self.excess)))

    @property
    def arguments(self) -> tuple[str, ...]:
        return (*(f"noise_scale_{k}" for k in self.scale),
                *(f"excess_noise_{k}" for k in self.excess))

    def parameters(self, typical_sigma: Mapping[str, float], units: Mapping[str, str]
                   ) -> tuple[Parameter, ...]:
        return (*(scale_parameter(k) for k in self.scale),
                *(excess_parameter(k, typical_sigma[k], units[k]) for k in self.excess))

    def config(self) -> dict[str, list[str]]:
        return {"noise_scale": list(self.scale), "excess_noise": list(self.excess)}


class NoiseLayout:
    """The rows grouped into blocks of one noise factor, with their Gram pieces at one basis.

    ``Ww`` (N, r) are the basis rows whitened by the formal σ, ``yw`` the whitened data.
    """

    def __init__(self, noise: NoiseModel, row_kinds: Sequence[str], sigma: FloatArray,
                 Ww: FloatArray, yw: FloatArray) -> None:
        self.noise = noise
        kinds = np.asarray(row_kinds)
        self.sigma = sigma
        block = np.full(sigma.size, -1)  # -1: the fixed rows
        rep: list[float] = []  # σ_b of each block (1 for a scale-only block)
        group: list[str] = []
        for k in noise.kinds:
            rows = np.flatnonzero(kinds == k)
            if k in noise.excess:
                values, inverse = np.unique(sigma[rows], return_inverse=True)
                block[rows] = len(rep) + inverse
                rep += values.tolist()
                group += [k] * values.size
            else:
                block[rows] = len(rep)
                rep.append(1.0)
                group.append(k)
        self.block = block
        self.rep = np.asarray(rep)
        self.group = tuple(group)
        self.n_blocks = len(rep)
        self.Ww, self.yw = Ww, yw
        r = Ww.shape[1]
        fixed = block < 0
        self.fixed_G = Ww[fixed].T @ Ww[fixed]
        self.fixed_h = Ww[fixed].T @ yw[fixed]
        self.fixed_yy = float(yw[fixed] @ yw[fixed])
        self.fixed_logsig2 = float(np.sum(np.log(sigma[fixed] ** 2)))
        self.count = np.bincount(block[~fixed], minlength=self.n_blocks).astype(float)
        self.logsig2 = np.bincount(block[~fixed], np.log(sigma[~fixed] ** 2),
                                   minlength=self.n_blocks)
        self.yy = np.bincount(block[~fixed], yw[~fixed] ** 2, minlength=self.n_blocks)
        self.h = np.zeros((self.n_blocks, r))
        np.add.at(self.h, block[~fixed], Ww[~fixed] * yw[~fixed, None])
        self.stacked = self.n_blocks * r * r <= STACK_MAX
        if self.stacked:
            G = np.zeros((self.n_blocks, r, r))
            for b in range(self.n_blocks):
                rows = block == b
                G[b] = Ww[rows].T @ Ww[rows]
            self.G = G.reshape(self.n_blocks, r * r)

    def factors(self, args: Mapping[str, FloatArray], size: int) -> FloatArray:
        """f_b (K, n_blocks): D⁻¹ = f_b/σ_i² on block b."""
        f = np.ones((size, self.n_blocks))
        for b, k in enumerate(self.group):
            s = args.get(f"noise_scale_{k}")
            e = args.get(f"excess_noise_{k}")
            s2 = np.ones(size) if s is None else s**2
            if e is None:
                f[:, b] = 1.0 / s2
            else:
                sb2 = self.rep[b] ** 2
                f[:, b] = sb2 / (s2 * sb2 + e**2)
        return f

    def row_factors(self, f: FloatArray) -> FloatArray:
        """(K, N): each row's factor (1 on the fixed rows)."""
        rows = np.ones((f.shape[0], self.block.size))
        noisy = self.block >= 0
        rows[:, noisy] = f[:, self.block[noisy]]
        return rows

    def terms(self, f: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(G (K, r, r), h (K, r), yᵀD⁻¹y (K,), log|D| (K,)) at factors ``f``."""
        K, r = f.shape[0], self.Ww.shape[1]
        if self.stacked:
            G = (f @ self.G).reshape(K, r, r) + self.fixed_G
        else:
            fr = self.row_factors(f)
            G = np.stack([(self.Ww * fr[k, :, None]).T @ self.Ww for k in range(K)])
        h = f @ self.h + self.fixed_h
        yy = f @ self.yy + self.fixed_yy
        logdet = self.fixed_logsig2 + np.sum(self.logsig2 - self.count * np.log(f), axis=1)
        return G, h, yy, logdet
