"""Tests for bayesmap.forward.identifiability: ranks, null spaces and the paper's Table 1.

Oracles:
* ``bm.rank`` (SVD of the model) against ``bm.rank_by_counting`` (selection rules and a
  structural-rank matching, no numerics of the model);
* an independent brute-force quadrature of the rotated visible hemisphere (scipy only),
  whose SVD rank must give the same numbers at small L;
* linear-algebra identities of the row/null decomposition.

Near the pole the high-m sensitivities decay like powers of cos(beta), so at beta >= 1.2 the
numerical rank at rtol = 1e-9 falls below the structural one for large L; the sweeps keep
beta <= 1.0 for L >= 12, and one test documents the drop.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.special import sph_harm_y

import bayesmap as bm

KINDS = ("astrometry", "photometry", "joint")
LS = tuple(range(1, 15))


# --------------------------------------------------------------- independent oracle
def oracle_rows(L: int, beta: float, times: np.ndarray) -> dict[str, np.ndarray]:
    """Brute-force X, Y, F design matrices (scipy quadrature, no bayesmap code)."""
    nu, npsi = L + 6, 2 * L + 8
    u, w = np.polynomial.legendre.leggauss(nu)
    u, w = 0.5 * (u + 1), 0.5 * w
    psi = np.arange(npsi) * 2 * np.pi / npsi
    U, PSI = np.meshgrid(u, psi, indexing="ij")
    s = np.sqrt(1 - U**2)
    v = np.stack([U, s * np.cos(PSI), s * np.sin(PSI)], -1).reshape(-1, 3)
    wt = (w[:, None] * np.full(npsi, 2 * np.pi / npsi)).ravel() * v[:, 0] / np.pi
    rows: dict[str, list[np.ndarray]] = {"x": [], "y": [], "flux": []}
    for t in times:
        R = Rotation.from_rotvec([0, beta, 0]) * Rotation.from_rotvec([0, 0, 2 * np.pi * t])
        n = R.apply(v, inverse=True)
        th, ph = np.arccos(np.clip(n[:, 2], -1, 1)), np.arctan2(n[:, 1], n[:, 0])
        cols = []
        for l in range(L + 1):
            for m in range(-l, l + 1):
                Y = sph_harm_y(l, abs(m), th, ph)
                cols.append(Y.real if m == 0
                            else np.sqrt(2) * (-1.0) ** m * (Y.real if m > 0 else Y.imag))
        B = np.stack(cols, -1)
        rows["x"].append((wt * v[:, 1]) @ B)
        rows["y"].append((wt * v[:, 2]) @ B)
        rows["flux"].append(wt @ B)
    return {k: np.array(r) for k, r in rows.items()}


def svd_rank(A: np.ndarray, rtol: float = 1e-9) -> int:
    sv = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(sv > rtol * sv[0]))


def stacked(rows: dict[str, np.ndarray], kind: str) -> np.ndarray:
    parts = {"astrometry": ("x", "y"), "photometry": ("flux",), "joint": ("x", "y", "flux")}[kind]
    return np.vstack([rows[p] for p in parts])


def true_rank(L: int, regime: str, kind: str) -> int:
    """The ranks the model really has (derived by hand from the selection rules, L >= 5)."""
    odd = L % 2 == 1
    astro = {"equator": 2 * L + 5 if odd else 2 * L + 3,
             "interior": 4 * L - 3 if odd else 4 * L - 7,
             "pole": 2}[regime]
    photo = {"equator": L + 2 if odd else L + 3,
             "interior": 2 * L - 1 if odd else 2 * L + 1,
             "pole": 1}[regime]
    return {"astrometry": astro, "photometry": photo, "joint": astro + photo}[kind]


def paper_table1(L: int, regime: str, kind: str) -> int:
    """Table 1 of the paper, as printed."""
    return {("interior", "astrometry"): 4 * L - 2, ("interior", "photometry"): 2 * L - 1,
            ("interior", "joint"): 6 * L - 3, ("equator", "astrometry"): 2 * L + 5,
            ("equator", "photometry"): L + 2, ("equator", "joint"): 3 * L + 7}[(regime, kind)]


# ----------------------------------------------------------- numerical vs counting
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("beta,regime", [(0.0, "equator"), (0.5, "interior"), (1.0, "interior"),
                                         (np.pi / 2, "pole"), (-0.5, "interior")])
def test_numerical_rank_equals_counting(kind, beta, regime):
    for L in LS:
        assert bm.rank(L, beta, kind=kind) == bm.rank_by_counting(L, regime, kind), L


@pytest.mark.parametrize("kind", KINDS)
def test_numerical_rank_with_random_nonuniform_times(kind, rng):
    """W has full column rank for generic epochs, so the rank does not depend on the sampling."""
    for L in (3, 6, 9):
        t = np.sort(rng.uniform(0, 3.7, 4 * L + 4))
        assert bm.rank(L, 0.7, kind=kind, times=t) == bm.rank_by_counting(L, "interior", kind)


def test_numerical_rank_drops_near_the_pole_at_high_L():
    """Documented limitation: at L = 20, beta = 1.2 the rtol = 1e-9 rank is below the structural
    one.

    The smallest non-zero singular values scale like cos(beta)^l ~ 1e-9 (cos 1.2 ~ 0.36), not
    zero: a tighter threshold recovers the structural rank, so this is conditioning, not physics.
    """
    for kind in KINDS:
        structural = bm.rank_by_counting(20, "interior", kind)
        assert bm.rank(20, 1.2, kind=kind) < structural
        assert bm.rank(20, 1.2, kind=kind, rtol=1e-13) == structural
    assert bm.rank(20, 1.0, kind="astrometry") == bm.rank_by_counting(20, "interior", "astrometry")


@pytest.mark.parametrize("L", [5, 6, 7, 8])
@pytest.mark.parametrize("beta,regime", [(0.0, "equator"), (0.6, "interior"), (np.pi / 2, "pole")])
def test_brute_force_oracle_rank(L, beta, regime):
    times = np.arange(4 * L + 4) / (4 * L + 4)
    rows = oracle_rows(L, beta, times)
    for kind in KINDS:
        r = svd_rank(stacked(rows, kind))
        assert r == true_rank(L, regime, kind), kind
        assert r == bm.rank(L, beta, kind=kind)


# ------------------------------------------------------------------ closed forms
def test_rank_formula_equals_counting():
    for L in range(5, 21):
        for regime in ("equator", "interior", "pole"):
            for kind in KINDS:
                assert (bm.rank_formula(L, regime, kind)
                        == bm.rank_by_counting(L, regime, kind)), (L, regime)
                assert bm.rank_formula(L, regime, kind) == true_rank(L, regime, kind), (L, regime)


@pytest.mark.parametrize("L", [5, 6, 7, 10, 11, 13])
def test_nullity_is_n_minus_rank(L):
    for beta in (0.0, 0.7):
        for kind in KINDS:
            r = bm.rank(L, beta, kind=kind)
            assert bm.nullity(L, beta, kind=kind) == (L + 1) ** 2 - r


def test_paper_table1_is_not_what_the_model_gives():
    """Table 1's interior astrometry 4L-2 is wrong for every L; the other rows only for even L."""
    for L in range(5, 15):
        odd = L % 2 == 1
        for regime, kind in (("interior", "astrometry"), ("interior", "photometry"),
                             ("interior", "joint"), ("equator", "astrometry"),
                             ("equator", "photometry"), ("equator", "joint")):
            beta = 0.0 if regime == "equator" else 0.6
            got = bm.rank(L, beta, kind=kind)
            assert got == true_rank(L, regime, kind)
            matches_paper = got == paper_table1(L, regime, kind)
            if (regime, kind) in (("interior", "astrometry"), ("interior", "joint")):
                assert not matches_paper, (L, regime, kind)
            else:
                assert matches_paper == odd, (L, regime, kind)
    # interior astrometry is 4L-3 (odd) / 4L-7 (even), one or five short of the paper's 4L-2
    assert bm.rank(7, 0.6) == 25 and bm.rank(8, 0.6) == 25


# ------------------------------------------------------------ X row at order m = 0
@pytest.mark.parametrize("beta", [0.0, 0.3, -0.8, 1.0, np.pi / 2])
def test_time_averaged_x_photocentre_vanishes(beta, rng):
    L = 9
    N = 2 * L + 3
    period, t0 = 1.7, 0.25
    t = t0 + period * (np.arange(N) + 0.37) / N  # uniform over one rotation, arbitrary offset
    A = bm.design_matrix(L, beta, t, period, t0)
    for _ in range(3):
        a = rng.normal(size=(L + 1) ** 2)
        X = np.split(A @ a, 2)[0]
        assert abs(X.mean()) <= 1e-14 * np.max(np.abs(X))
        assert np.max(np.abs(X)) > 1e-3
    # Y generally has a non-zero mean: the m = 0 rows of Y are not zero off the pole
    if abs(beta) < np.pi / 2:
        means = [np.split(A @ rng.normal(size=(L + 1) ** 2), 2)[1].mean() for _ in range(3)]
        assert max(abs(m) for m in means) > 1e-3


def test_x_order_zero_row_is_exactly_zero_in_sensitivity():
    for beta in (0.0, 0.4, -1.1, np.pi / 2):
        B = bm.forward.sensitivity(12, beta, ("x",))
        assert np.all(B[0, 0] == 0.0)


# ------------------------------------------------------------------ decomposition
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("beta", [0.0, 0.6])
def test_decompose_identities(kind, beta, rng):
    L = 7
    s = rng.normal(size=(L + 1) ** 2)
    d = bm.decompose(s, beta, kind=kind)
    np.testing.assert_allclose(d.row + d.null, s, rtol=0, atol=1e-13)
    times = np.arange(4 * L + 4) / (4 * L + 4)
    A = bm.design_matrix(L, beta, times, kind="astrometry") if kind == "astrometry" else (
        bm.design_matrix(L, beta, times, kind="photometry") if kind == "photometry" else
        np.vstack([bm.design_matrix(L, beta, times),
                   bm.design_matrix(L, beta, times, kind="photometry")]))
    assert np.max(np.abs(A @ d.null)) <= 1e-12 * np.max(np.abs(A @ s))
    assert abs(d.row @ d.null) <= 1e-12 * (s @ s)
    assert d.row_fraction + d.null_fraction == pytest.approx(1.0, abs=1e-13)
    assert d.row_fraction == pytest.approx((d.row @ d.row) / (s @ s), rel=1e-12)
    assert 0.0 < d.row_fraction < 1.0
    assert d.rank == bm.rank(L, beta, kind=kind)
    # the row part alone reproduces the data
    np.testing.assert_allclose(A @ d.row, A @ s, rtol=0, atol=1e-12 * np.max(np.abs(A @ s)))


def test_decompose_of_invisible_and_visible_surfaces(rng):
    L = 6
    # an l = 4 map is invisible to astrometry: all of it is in the null space
    s = np.zeros((L + 1) ** 2)
    s[16:25] = rng.normal(size=9)
    d = bm.decompose(s, 0.6, kind="astrometry")
    assert d.null_fraction == pytest.approx(1.0, abs=1e-12)
    # a map built from rows of A is entirely in the row space
    A = bm.design_matrix(L, 0.6, np.arange(28) / 28)
    d2 = bm.decompose(A.T @ rng.normal(size=A.shape[0]), 0.6, kind="astrometry")
    assert d2.row_fraction == pytest.approx(1.0, abs=1e-12)


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("L", [3, 6])
def test_too_few_epochs_raise(L):
    t = np.arange(2 * L) / (2 * L)
    with pytest.raises(ValueError, match="2L\\+1"):
        bm.rank(L, 0.5, times=t)
    with pytest.raises(ValueError, match="2L\\+1"):
        bm.nullity(L, 0.5, times=t)
    with pytest.raises(ValueError, match="2L\\+1"):
        bm.decompose(np.ones((L + 1) ** 2), 0.5, times=t)
    bm.rank(L, 0.5, times=np.arange(2 * L + 1) / (2 * L + 1))  # 2L+1 is enough


def test_bad_kind_and_regime_raise():
    with pytest.raises(ValueError, match="kind"):
        bm.rank(4, 0.5, kind="flux")
    with pytest.raises(ValueError, match="regime"):
        bm.rank_by_counting(4, "polar")
    with pytest.raises(ValueError, match="kind"):
        bm.rank_by_counting(4, "interior", "x")
    with pytest.raises(ValueError, match="L >= 5"):
        bm.rank_formula(4, "interior")
    with pytest.raises(ValueError, match="regime"):
        bm.rank_formula(6, "edge")


def test_decompose_bad_input_raises():
    with pytest.raises(ValueError, match="non-zero"):
        bm.decompose(np.zeros(16), 0.5)
    with pytest.raises(ValueError, match=r"\(L\+1\)\*\*2"):
        bm.decompose(np.ones(10), 0.5)
