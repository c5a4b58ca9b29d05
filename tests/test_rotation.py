"""Tests for bayesmap.sphere.rotation: small Wigner-d matrices and their beta-derivative.

Oracles:
* sympy's ``Rotation.d(l, m, mp, beta).doit()`` (the convention named in CONVENTIONS.md);
* an mpmath Jacobi-polynomial formula at 40 digits, whose sign convention is pinned
  against sympy for l <= 4 before it is trusted at l = 100;
* group properties (orthogonality, d(a) d(b) = d(a + b), d(-b) = d(b)^T);
* finite differences and mpmath's numerical derivative for the derivative.
"""

from __future__ import annotations

from functools import cache

import mpmath
import numpy as np
import pytest
import sympy
from sympy.physics.quantum.spin import Rotation

import bayesmap as bm

# sympy's Rotation.d(...).doit() calls simplify() on every element (~35 ms each), so the
# sweep is kept small: every element of every l <= 3 at one angle; otherwise (l = 4 there,
# and all l <= 4 at two more angles) the elements with m >= |m'| (the other elements follow
# from d_{m m'} = (-1)^(m-m') d_{m' m} = d_{-m', -m}, and are covered by the mpmath oracle,
# pinned to sympy below).
# Note: sympy evaluates d(beta) through the same Delta = d(pi/2) factorisation bayesmap
# uses, so the mpmath Jacobi formula is the algorithmically independent oracle.
SYMPY_CASES = [(0.7, 3), (-2.2, -1), (2.9, -1)]  # (beta, full matrices up to this l)
LMAX_SYMPY = 4


@cache
def sympy_d(l: int, beta: float, half: bool) -> np.ndarray:
    """sympy's d^l(beta); with ``half`` only entries m >= |m'| are filled, the rest NaN."""
    b = sympy.Float(beta, 30)  # the exact binary value of beta, carried at 30 digits
    out = np.full((2 * l + 1, 2 * l + 1), np.nan)
    for m in range(-l, l + 1):
        for mp in range(-l, l + 1):
            if half and m < abs(mp):
                continue
            out[m + l, mp + l] = complex(sympy.N(Rotation.d(l, m, mp, b).doit(), 30)).real
    return out


def max_err(got: np.ndarray, ref: np.ndarray) -> float:
    ok = ~np.isnan(ref)
    assert ok.any()
    return float(np.max(np.abs(got[ok] - ref[ok])))


def jacobi_d(j: int, m: int, mp: int, beta) -> mpmath.mpf:
    """d^j_{m mp}(beta) from the Jacobi-polynomial formula, at the current mpmath precision.

    With k = min(j+mp, j-mp, j+m, j-m), a = |m - mp| up to the case split below,
    b = 2j - 2k - a:

        d = (-1)^lam sqrt(C(2j-k, k+a) / C(k+b, b)) sin(beta/2)^a cos(beta/2)^b P_k^(a,b)(cos beta).

    The row index is m and the column index mp (the order is pinned against sympy).
    """
    beta = mpmath.mpf(beta)
    k = min(j + mp, j - mp, j + m, j - m)
    if k == j + mp:
        a, lam = m - mp, m - mp
    elif k in (j - mp, j + m):
        a, lam = mp - m, 0
    else:
        a, lam = m - mp, m - mp
    b = 2 * j - 2 * k - a
    pref = (-1) ** lam * mpmath.sqrt(mpmath.binomial(2 * j - k, k + a) / mpmath.binomial(k + b, b))
    return (pref * mpmath.sin(beta / 2) ** a * mpmath.cos(beta / 2) ** b
            * mpmath.jacobi(k, a, b, mpmath.cos(beta)))


def jacobi_matrix(l: int, beta: float) -> np.ndarray:
    with mpmath.workdps(40):
        return np.array([[float(jacobi_d(l, m, mp, beta)) for mp in range(-l, l + 1)]
                         for m in range(-l, l + 1)])


# ---------------------------------------------------------------------------- sympy
@pytest.mark.parametrize("beta,full_up_to", SYMPY_CASES)
def test_wigner_d_matches_sympy(beta, full_up_to):
    for l in range(LMAX_SYMPY + 1):
        d = bm.wigner_d(l, beta)
        assert d.shape == (2 * l + 1, 2 * l + 1)
        assert max_err(d, sympy_d(l, beta, l > full_up_to)) <= 1e-13, l


@pytest.mark.parametrize("beta,full_up_to", SYMPY_CASES)
def test_mpmath_jacobi_formula_matches_sympy(beta, full_up_to):
    """Pins the row/column and sign convention of the high-precision oracle used at l = 100."""
    for l in range(LMAX_SYMPY + 1):
        assert max_err(jacobi_matrix(l, beta), sympy_d(l, beta, l > full_up_to)) <= 1e-14, l


def test_sympy_convention_is_not_the_transpose():
    """Control: d^l(beta) is not symmetric, so the pinning above really fixes the index order."""
    for l in range(1, 4):
        d = sympy_d(l, 0.7, False)
        assert np.max(np.abs(d - d.T)) > 0.1
        ref = sympy_d(l, -2.2, True)
        assert max_err(jacobi_matrix(l, -2.2).T, ref) > 0.1


@pytest.mark.parametrize("beta", [0.7, -2.2, 2.9, 0.05, 1.5, -3.1])
def test_wigner_d_small_l_full_matrices_against_mpmath(beta):
    for l in range(9):
        assert np.max(np.abs(bm.wigner_d(l, beta) - jacobi_matrix(l, beta))) <= 1e-13, l


# -------------------------------------------------------------------------- l = 100
L_BIG = 100
SPECIAL = [0, 1, -1, 50, -50, 100, -100]


@pytest.mark.parametrize("beta", [0.3, 1.2, -0.8, 2.9])
def test_l100_elements_against_mpmath(beta):
    d = bm.wigner_d(L_BIG, beta)
    pairs = [(m, mp) for m in SPECIAL for mp in SPECIAL] + [(37, -73), (-99, 2), (64, 65), (3, -98)]
    worst = 0.0
    with mpmath.workdps(40):
        for m, mp in pairs:
            ref = jacobi_d(L_BIG, m, mp, beta)
            worst = max(worst, abs(float(ref - mpmath.mpf(d[m + L_BIG, mp + L_BIG]))))
    assert worst <= 1e-12


@pytest.mark.parametrize("beta", [0.3, 1.2, -0.8, 2.9, np.pi / 2])
def test_l100_orthogonality(beta):
    d = bm.wigner_d(L_BIG, beta)
    eye = np.eye(2 * L_BIG + 1)
    assert np.max(np.abs(d @ d.T - eye)) <= 1e-12
    assert np.max(np.abs(d.T @ d - eye)) <= 1e-12


@pytest.mark.parametrize("a,b", [(0.3, 0.9), (-1.1, 0.4), (2.0, 1.7), (0.05, -0.05)])
def test_l100_group_property(a, b):
    lhs = bm.wigner_d(L_BIG, a) @ bm.wigner_d(L_BIG, b)
    assert np.max(np.abs(lhs - bm.wigner_d(L_BIG, a + b))) <= 1e-12


def test_group_property_small_l_all_degrees():
    for l in range(12):
        lhs = bm.wigner_d(l, 0.8) @ bm.wigner_d(l, -2.1)
        assert np.max(np.abs(lhs - bm.wigner_d(l, -1.3))) <= 1e-13


# ------------------------------------------------------------------- special angles
@pytest.mark.parametrize("l", [0, 1, 4, 17, 100])
def test_beta_zero_is_identity(l):
    np.testing.assert_allclose(bm.wigner_d(l, 0.0), np.eye(2 * l + 1), rtol=0, atol=1e-13)


@pytest.mark.parametrize("l", [1, 3, 8, 50])
@pytest.mark.parametrize("beta", [0.4, 1.3, 2.7])
def test_negative_beta_is_transpose(l, beta):
    np.testing.assert_allclose(bm.wigner_d(l, -beta), bm.wigner_d(l, beta).T, rtol=0, atol=1e-13)


def test_beta_pi_reverses_orders():
    """d^l_{m m'}(pi) = (-1)^(l - m') delta_{m, -m'} (sympy/Wigner convention)."""
    for l in range(7):
        ms = np.arange(-l, l + 1)
        expected = np.zeros((2 * l + 1, 2 * l + 1))
        expected[(-ms) + l, ms + l] = (-1.0) ** (l - ms)
        np.testing.assert_allclose(bm.wigner_d(l, np.pi), expected, rtol=0, atol=1e-13)


def test_l1_closed_form():
    """d^1 in the basis m = -1, 0, 1, written out by hand."""
    b = 0.83
    c, s = np.cos(b), np.sin(b)
    expected = np.array([
        [(1 + c) / 2, s / np.sqrt(2), (1 - c) / 2],
        [-s / np.sqrt(2), c, s / np.sqrt(2)],
        [(1 - c) / 2, -s / np.sqrt(2), (1 + c) / 2],
    ])
    np.testing.assert_allclose(bm.wigner_d(1, b), expected, rtol=0, atol=1e-15)


def test_array_beta_broadcasts():
    betas = np.array([[0.1, -0.5, 1.0], [2.0, 0.0, -3.0]])
    d = bm.wigner_d(3, betas)
    dd = bm.wigner_d_derivative(3, betas)
    assert d.shape == (2, 3, 7, 7)
    assert dd.shape == (2, 3, 7, 7)
    for idx in np.ndindex(betas.shape):
        np.testing.assert_allclose(d[idx], bm.wigner_d(3, betas[idx]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(dd[idx], bm.wigner_d_derivative(3, betas[idx]), rtol=0,
                                   atol=1e-15)


# ----------------------------------------------------------------------- derivative
@pytest.mark.parametrize("l", [1, 3, 10, 40])
@pytest.mark.parametrize("beta", [0.4, -1.3, 2.0, 0.0])
def test_derivative_matches_finite_differences(l, beta):
    h = 1e-4  # five-point stencil: truncation ~ h^4 l^5 / 30, rounding ~ 1e-16 / h
    fd = (-bm.wigner_d(l, beta + 2 * h) + 8 * bm.wigner_d(l, beta + h)
          - 8 * bm.wigner_d(l, beta - h) + bm.wigner_d(l, beta - 2 * h)) / (12 * h)
    got = bm.wigner_d_derivative(l, beta)
    assert got.shape == fd.shape
    assert np.max(np.abs(got - fd)) <= 1e-9 * max(1.0, np.max(np.abs(fd)))


def test_derivative_l100_against_mpmath():
    beta = 0.9
    dd = bm.wigner_d_derivative(L_BIG, beta)
    with mpmath.workdps(40):
        for m, mp in [(0, 0), (1, -1), (50, 100), (-100, 50), (100, 100), (-50, -1)]:
            ref = mpmath.diff(lambda b, m=m, mp=mp: jacobi_d(L_BIG, m, mp, b), mpmath.mpf(beta))
            assert abs(float(ref) - dd[m + L_BIG, mp + L_BIG]) <= 1e-10


def test_derivative_l1_closed_form():
    b = -0.37
    c, s = np.cos(b), np.sin(b)
    expected = np.array([
        [-s / 2, c / np.sqrt(2), s / 2],
        [-c / np.sqrt(2), -s, c / np.sqrt(2)],
        [s / 2, -c / np.sqrt(2), -s / 2],
    ])
    np.testing.assert_allclose(bm.wigner_d_derivative(1, b), expected, rtol=0, atol=1e-15)


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad", [-1, 2.5, "3", None, True])
def test_bad_degree_raises(bad):
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.wigner_d(bad, 0.3)
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.wigner_d_derivative(bad, 0.3)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_beta_raises(bad):
    with pytest.raises(ValueError, match="finite"):
        bm.wigner_d(2, bad)
    with pytest.raises(ValueError, match="finite"):
        bm.wigner_d_derivative(2, np.array([0.1, bad]))
