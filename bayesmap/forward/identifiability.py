r"""What the data can and cannot see: rank, nullity, row- and null-space projections.

For N ≥ 2L+1 distinct epochs within a rotation (or any generic non-uniform set), the
sinusoid matrix *W* has full column rank, so :math:`\operatorname{rank}A(\beta) =
\operatorname{rank}B(\beta)`.  *B* is block-diagonal in the frequency :math:`|m|`, so the
rank is a sum over orders *m* of the rank of a small matrix whose rows are the channels
(X, Y, F) and whose columns are the degrees :math:`l \ge |m|` that the channel sees:

* astrometry sees :math:`S_A = \{1, 2\} \cup \{\text{odd } l\}`; photometry
  :math:`S_F = \{0, 1, 2\} \cup \{\text{even } l\}` (the kernel selection rules);
* a one-channel row has rank 1 if any of its columns is non-zero;
* at an interior β the X and Y rows of one order are independent when at least two
  degrees contribute, and proportional (rank 1) when only one does;
* the X row of order m = 0 vanishes at every β: it is the rotation-averaged X
  photocentre, and a rotation-averaged (axisymmetric) star has its photocentre on the
  projected spin axis, X = 0.  (In the model: :math:`k^X` is imaginary and
  :math:`d^l` real, so :math:`c^X_{l0}` is imaginary, but it must also be real.)

Counting orders gives :func:`rank_by_counting` and its closed forms
:func:`rank_formula`.  ``L`` even and odd differ because the top degree ``l = L`` is
observable by astrometry only for odd ``L`` and by photometry only for even ``L``.  The
paper's Table 1 matches odd ``L`` at β = 0 and pole-on, and the photometric interior
rank for odd ``L``; its interior astrometric rank 4L-2 misses the m = 0 X row (4L-3
for odd L, 4L-7 for even L).  :func:`rank` computes the rank numerically from the model;
the tests check the two against each other.

Limb darkening changes the sets: its μ² term (weight u₁ + 2u₂) lets photometry see every
odd degree and astrometry every even one (:mod:`bayesmap.sphere.kernels`), so with a generic law
both channels see every degree and the odd/even split, with the table built on it, stops
holding (:func:`rank_formula`).  ``limb_darkening=`` carries the law through
:func:`rank`, :func:`nullity` and :func:`rank_by_counting`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.forward.design import design_matrix
from bayesmap.sphere.harmonics import degree_of
from bayesmap.sphere.kernels import (
    degrees_seen,
    limb_darkening_weights,
    phi_integral_cos,
    phi_integral_sincos,
)
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

KINDS = ("astrometry", "photometry", "joint")

__all__ = [
    "Decomposition",
    "decompose",
    "default_times",
    "nullity",
    "rank",
    "rank_by_counting",
    "rank_formula",
]


def default_times(L: int) -> FloatArray:
    """4L+4 uniform epochs over one rotation of unit period (enough for any rank question)."""
    n = 4 * _validate.degree(L) + 4
    return np.arange(n) / n


def _matrix(
    L: int, beta: float, times: ArrayLike | None, kind: str, limb_darkening: ArrayLike = ()
) -> FloatArray:
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}; got {kind!r}")
    t = default_times(L) if times is None else _validate.times(times)
    if t.size < 2 * L + 1:
        raise ValueError(
            f"expected at least 2L+1 = {2 * L + 1} epochs to resolve degree L={L}; got {t.size}"
        )
    if kind == "joint":
        astrometry = design_matrix(L, beta, t, kind="astrometry", limb_darkening=limb_darkening)
        photometry = design_matrix(L, beta, t, kind="photometry", limb_darkening=limb_darkening)
        return np.vstack([astrometry, photometry])
    return design_matrix(L, beta, t, kind=kind, limb_darkening=limb_darkening)


def _numerical_rank(A: FloatArray, rtol: float) -> int:
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0


def rank(L: int, beta: float, *, kind: str = "astrometry", times: ArrayLike | None = None,
         rtol: float = 1e-9, limb_darkening: ArrayLike = ()) -> int:
    """Numerical rank of A(β) from its singular values (relative threshold ``rtol``).

    ``kind`` is "astrometry" (X and Y), "photometry" or "joint".  ``times`` defaults to
    :func:`default_times`; fewer than 2L+1 epochs raise ``ValueError``.  ``limb_darkening``
    as in :func:`bayesmap.design_matrix`.
    """
    L = _validate.degree(L)
    return _numerical_rank(_matrix(L, beta, times, kind, limb_darkening), rtol)


def nullity(L: int, beta: float, *, kind: str = "astrometry", times: ArrayLike | None = None,
            rtol: float = 1e-9, limb_darkening: ArrayLike = ()) -> int:
    """Dimension of the null space, ``(L+1)**2 - rank``."""
    return (_validate.degree(L) + 1) ** 2 - rank(L, beta, kind=kind, times=times, rtol=rtol,
                                                 limb_darkening=limb_darkening)


def _powers(limb_darkening: ArrayLike) -> tuple[int, ...]:
    """The powers p of μ whose weight a_p(u) is non-zero (:mod:`bayesmap.sphere.kernels`)."""
    u = _limb_darkening(limb_darkening)
    if u.ndim != 1:
        raise ValueError(
            f"expected limb_darkening as one sequence (u_1, ..., u_K); got shape {u.shape}"
        )
    if not u.size:
        return (1,)
    w = limb_darkening_weights(u)
    return tuple(p + 1 for p in range(w.size) if w[p] != 0)


def _pattern(
    L: int, m: int, channel: str, regime: str, powers: tuple[int, ...] = (1,)
) -> list[int]:
    """Degrees l (>= |m|) where channel ``channel`` is non-zero at order ``m`` (selection rules).

    Interior β: d^l(−β) fills every order of a degree some power p sees, except X at m = 0
    (see notes).  β = 0: the bare kernels, non-zero where the u-parity, the closed-form
    φ-integral of that power and the degree rule all allow it.
    """
    am = abs(m)
    out = []
    for l in range(am, L + 1):
        for p in powers:
            if not degrees_seen(l, p, channel):
                continue
            if regime != "equator":
                if not (channel == "x" and m == 0):
                    out.append(l)
                    break
                continue
            parity = (l - am) % 2 == (1 if channel == "y" else 0)
            phi = phi_integral_sincos(am, p) if channel == "x" else phi_integral_cos(am, p)
            if parity and abs(phi) > 0:
                out.append(l)
                break
    return out


def rank_by_counting(
    L: int, regime: str, kind: str = "astrometry", limb_darkening: ArrayLike = ()
) -> int:
    """The rank derived by counting, independently of the numerical model.

    For each order m, the generic rank of the (channels × degrees) block is its
    structural rank (a maximum matching of the zero pattern given by the selection
    rules), except where physics forces proportional rows: pole-on, X and Y trace a
    circle (rank 1 per order ±1) and the flux is constant (rank 1 at m = 0).

    ``regime``: "equator" (β = 0), "interior" (0 < abs(β) < π/2) or "pole" (abs(β) = π/2).
    ``limb_darkening``: the law (u_1, ..., u_K); the degrees each channel sees follow from
    the powers of μ it carries.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import structural_rank

    L = _validate.degree(L)
    if regime not in ("equator", "interior", "pole"):
        raise ValueError(f"expected regime 'equator', 'interior' or 'pole'; got {regime!r}")
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}; got {kind!r}")
    channels = {
        "astrometry": ("x", "y"),
        "photometry": ("flux",),
        "joint": ("x", "y", "flux"),
    }[kind]
    powers = _powers(limb_darkening)
    if regime == "pole":
        astro = 2 if L >= 1 else 0
        return {"astrometry": astro, "photometry": 1, "joint": astro + 1}[kind]
    if regime == "equator" and powers != (1,):
        return _equator_rank_limb_darkened(L, channels, limb_darkening)
    total = 0
    for m in range(-L, L + 1):
        pattern = np.zeros((len(channels), L + 1))
        for i, ch in enumerate(channels):
            pattern[i, _pattern(L, m, ch, regime, powers)] = 1.0
        if pattern.any():
            total += int(structural_rank(csr_matrix(pattern)))
    return total


def _equator_rank_limb_darkened(
    L: int, channels: tuple[str, ...], limb_darkening: ArrayLike
) -> int:
    """β = 0 with limb darkening: rows that share u-integrals are proportional.

    A zero pattern misses that.  At β = 0 the entry of channel h, power p, degree l and order
    m is a_p φ_{h,p}(m) U_{ab}(l, m), with the u-integral class (a, b) = (p, 0) for flux,
    (p + 1, 0) for X and (p, 1) for Y: X of power p and flux of power p + 1 share a class.
    (Linear law, odd |m| ≥ 3: X and F are proportional.)  Each class's values are replaced
    by random numbers, which gives the generic rank of that structure (rank of a random
    instance; exact with probability one).
    """
    a = limb_darkening_weights(_limb_darkening(limb_darkening))
    rng = np.random.default_rng(0)
    U: dict[tuple[int, int, int, int], float] = {}
    total = 0
    for m in range(-L, L + 1):
        am = abs(m)
        block = np.zeros((len(channels), L + 1))
        for i, ch in enumerate(channels):
            for p in range(1, a.size + 1):
                phi = phi_integral_sincos(am, p).imag if ch == "x" else phi_integral_cos(am, p)
                cls = {"flux": (p, 0), "x": (p + 1, 0), "y": (p, 1)}[ch]
                for l in range(am, L + 1):
                    parity = (l - am) % 2 == (1 if ch == "y" else 0)
                    if a[p - 1] == 0 or phi == 0 or not parity or not degrees_seen(l, p, ch):
                        continue
                    key = (*cls, l, am)
                    if key not in U:
                        U[key] = rng.standard_normal()
                    block[i, l] += a[p - 1] * float(phi) * U[key]
        if block.any():
            sv = np.linalg.svd(block, compute_uv=False)
            total += int(np.sum(sv > 1e-10 * sv[0]))
    return total


def rank_formula(
    L: int, regime: str, kind: str = "astrometry", limb_darkening: ArrayLike = ()
) -> int:
    """Closed forms of :func:`rank_by_counting`, valid for L >= 5.

    With limb darkening whose μ² weight u₁ + 2u₂ is non-zero, every channel sees every
    degree (l ≥ 1 for astrometry), β = 0 is no longer special, and for L >= 2

    ======================  ==================================================
    regime / kind           any L
    ======================  ==================================================
    equator or interior     astrometry 4L − 1, photometry 2L + 1, joint 6L − 4
    pole                    2 / 1 / 3
    ======================  ==================================================

    (per order m ≠ 0 the X and Y rows are independent except at :math:`|m| = L`, where one degree
    contributes; m = 0 has only its Y row).  One exception: a linear law at β = 0, where
    X (weight μ·y) and the μ² part of the flux share their u-integrals, and the joint rank is
    6L − 4 − 2⌊(L − 5)/2⌋ for L >= 5 (found by the numerical rank, explained by
    :func:`rank_by_counting`).  Other laws (u₁ + 2u₂ = 0) have no closed form
    here: use :func:`rank_by_counting`.

    ========================  ===============  ===============
    regime / kind             L odd            L even
    ========================  ===============  ===============
    equator, astrometry       2L + 5           2L + 3
    equator, photometry       L + 2            L + 3
    equator, joint            3L + 7           3L + 6
    interior, astrometry      4L - 3           4L - 7
    interior, photometry      2L - 1           2L + 1
    interior, joint           6L - 4           6L - 6
    pole, astro/photo/joint   2 / 1 / 3        2 / 1 / 3
    ========================  ===============  ===============
    """
    L = _validate.degree(L)
    if regime not in ("equator", "interior", "pole"):
        raise ValueError(f"expected regime 'equator', 'interior' or 'pole'; got {regime!r}")
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}; got {kind!r}")
    powers = _powers(limb_darkening)
    if powers != (1,):
        if 2 not in powers:
            raise ValueError("expected limb darkening with u1 + 2 u2 != 0 for the closed form; got "
                             f"{list(np.atleast_1d(limb_darkening))}: use rank_by_counting")
        if L < 2:
            raise ValueError(
                f"expected L >= 2 for the closed-form ranks (use rank_by_counting); got {L}"
            )
        if regime == "pole":
            return {"astrometry": 2, "photometry": 1, "joint": 3}[kind]
        if regime == "equator" and kind == "joint" and 3 not in powers:  # a linear law (no μ³ term)
            return 6 * L - 4 - 2 * max(0, (L - 5) // 2)
        return {"astrometry": 4 * L - 1, "photometry": 2 * L + 1, "joint": 6 * L - 4}[kind]
    if L < 5:
        raise ValueError(
            f"expected L >= 5 for the closed-form ranks (use rank_by_counting); got {L}"
        )
    odd = L % 2 == 1
    table = {
        ("equator", "astrometry"): 2 * L + 5 if odd else 2 * L + 3,
        ("equator", "photometry"): L + 2 if odd else L + 3,
        ("interior", "astrometry"): 4 * L - 3 if odd else 4 * L - 7,
        ("interior", "photometry"): 2 * L - 1 if odd else 2 * L + 1,
        ("pole", "astrometry"): 2,
        ("pole", "photometry"): 1,
    }
    if regime not in ("equator", "interior", "pole"):
        raise ValueError(f"expected regime 'equator', 'interior' or 'pole'; got {regime!r}")
    if kind == "joint":
        return table[(regime, "astrometry")] + table[(regime, "photometry")]
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}; got {kind!r}")
    return table[(regime, kind)]


@dataclass(frozen=True)
class Decomposition:
    """A surface split into the part the data see (row space) and the part they cannot (null)."""

    row: FloatArray
    null: FloatArray
    row_fraction: float
    null_fraction: float
    rank: int


def decompose(coeffs: ArrayLike, beta: float, *, kind: str = "astrometry",
              times: ArrayLike | None = None, rtol: float = 1e-9) -> Decomposition:
    """Project real coefficients onto Row(A(β)) and its complement N(A(β)).

    Energy fractions are ``|row|²/|s|²`` and ``|null|²/|s|²`` (Parseval: the same as on
    the sphere).  Zero the mean (``coeffs[0] = 0``) to reproduce the paper's figure.
    """
    s = _validate.real_array(coeffs, "coeffs", ndim=1)
    L = degree_of(s.size)
    A = _matrix(L, beta, times, kind)
    _, sv, Vt = np.linalg.svd(A, full_matrices=False)
    r = int(np.sum(sv > rtol * sv[0])) if sv[0] > 0 else 0
    V = Vt[:r].T
    row = V @ (V.T @ s)
    null = s - row
    e = float(s @ s)
    if e == 0:
        raise ValueError("expected a non-zero surface to decompose; got all-zero coefficients")
    return Decomposition(row, null, float(row @ row) / e, float(null @ null) / e, r)
