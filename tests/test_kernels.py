"""Tests for bayesmap.sphere.kernels: X, Y and flux kernels of each complex harmonic.

Oracle: exact sympy integrals.  With u = cos(theta), mu = sin(theta) cos(phi) and
dOmega = du dphi on the visible hemisphere phi in [-pi/2, pi/2],

    k^F_lm = (1/pi) int sqrt(1-u^2) Pbar_l^m(u) du * int cos(phi) e^{i m phi} dphi
    k^X_lm = (1/pi) int (1-u^2)      Pbar_l^m(u) du * int sin(phi) cos(phi) e^{i m phi} dphi
    k^Y_lm = (1/pi) int u sqrt(1-u^2) Pbar_l^m(u) du * int cos(phi) e^{i m phi} dphi

where Y_l^m = Pbar_l^m(cos theta) e^{i m phi} in scipy's ``sph_harm_y`` normalisation and
Condon-Shortley phase, built here from sympy's ``assoc_legendre`` (and checked against
scipy).  The u-integrands are polynomials in u and s = sqrt(1-u^2); each monomial
u^a s^b integrates exactly to a Beta function (checked against ``sympy.integrate``).
"""

from __future__ import annotations

from functools import cache

import mpmath
import numpy as np
import pytest
import sympy as sp
from scipy.special import sph_harm_y

import bayesmap as bm
from bayesmap.sphere import kernels as kmod

u, s, phi = sp.symbols("u s phi", real=True)
ONE_MINUS_U2 = 1 - u**2
L_SYMPY = 5
CHANNELS = ("x", "y", "flux")


def lm_list(L: int) -> list[tuple[int, int]]:
    return [(l, m) for l in range(L + 1) for m in range(-l, l + 1)]


def pbar(l: int, m: int) -> sp.Expr:
    """Pbar_l^m(u) with Y_l^m = Pbar_l^m(cos theta) e^{i m phi}, as scipy.special.sph_harm_y."""
    am = abs(m)
    norm = sp.sqrt(sp.Integer(2 * l + 1) / (4 * sp.pi)
                   * sp.factorial(l - am) / sp.factorial(l + am))
    P = norm * sp.assoc_legendre(l, am, u)  # sympy's assoc_legendre carries (-1)^m
    return (-1) ** am * P if m < 0 else P  # Y_l^{-m} = (-1)^m conj(Y_l^m)


def in_s(expr: sp.Expr) -> sp.Poly:
    """Rewrite powers of (1-u^2) as powers of s and return a polynomial in (u, s)."""
    e = sp.sympify(expr).replace(lambda x: x.is_Pow and x.base == ONE_MINUS_U2,
                                 lambda x: s ** (2 * x.exp))
    return sp.Poly(sp.expand(e), u, s)


@cache
def monomial(a: int, b: int) -> sp.Expr:
    """int_{-1}^{1} u^a (1-u^2)^{b/2} du = B((a+1)/2, b/2+1) for even a, else 0."""
    if a % 2:
        return sp.Integer(0)
    x, y = sp.Rational(a + 1, 2), sp.Rational(b, 2) + 1
    return sp.gamma(x) * sp.gamma(y) / sp.gamma(x + y)


def u_integral(expr: sp.Expr) -> sp.Expr:
    return sum((c * monomial(a, b) for (a, b), c in in_s(expr).terms()), sp.Integer(0))


@cache
def phi_integral(m: int, which: str) -> sp.Expr:
    w = sp.cos(phi) if which == "cos" else sp.sin(phi) * sp.cos(phi)
    return sp.integrate(w * sp.exp(sp.I * m * phi), (phi, -sp.pi / 2, sp.pi / 2))


@cache
def sympy_kernels(L: int) -> dict[str, np.ndarray]:
    out: dict[str, list[complex]] = {c: [] for c in CHANNELS}
    for l, m in lm_list(L):
        P = pbar(l, m)
        kF = u_integral(s * P) * phi_integral(m, "cos") / sp.pi
        kX = u_integral(s**2 * P) * phi_integral(m, "sincos") / sp.pi
        kY = u_integral(u * s * P) * phi_integral(m, "cos") / sp.pi
        for ch, val in (("flux", kF), ("x", kX), ("y", kY)):
            out[ch].append(complex(sp.N(val, 30)))
    return {c: np.array(v) for c, v in out.items()}


def predicted_nonzero(L: int, ch: str) -> np.ndarray:
    """Selection rules: parity in u, zeros of the phi-integrals, and the degree rules.

    The u-weights are polynomials of degree <= 2 times Pbar_l^0-like factors, so by
    orthogonality astrometry only sees l <= 2 or odd l, and flux only l <= 1 or even l.
    """
    lm = np.array(lm_list(L))
    l, m = lm[:, 0], lm[:, 1]
    am = np.abs(m)
    if ch == "flux":
        return ((l - m) % 2 == 0) & ((am == 1) | (am % 2 == 0)) & ((l % 2 == 0) | (l <= 1))
    if ch == "x":
        return ((l - m) % 2 == 0) & ((am == 2) | (am % 2 == 1)) & ((l % 2 == 1) | (l <= 2))
    return ((l - m) % 2 == 1) & ((am == 1) | (am % 2 == 0)) & ((l % 2 == 1) | (l <= 2))


# ------------------------------------------------------------------ oracle checks
def test_oracle_legendre_matches_scipy_sph_harm_y():
    theta, lon = np.array([0.3, 1.1, 2.6]), np.array([0.2, -1.7, 2.9])
    for l, m in lm_list(4):
        f = sp.lambdify(u, pbar(l, m), "numpy")
        got = f(np.cos(theta)) * np.exp(1j * m * lon)
        np.testing.assert_allclose(got, sph_harm_y(l, m, theta, lon), rtol=0, atol=1e-14)


@pytest.mark.parametrize("a,b", [(0, 1), (1, 1), (2, 2), (0, 4)])
def test_oracle_monomial_integrals_match_sympy_integrate(a, b):
    exact = sp.integrate(u**a * (1 - u**2) ** sp.Rational(b, 2), (u, -1, 1))
    assert sp.simplify(exact - monomial(a, b)) == 0


def test_oracle_monomial_integrals_match_mpmath_quadrature():
    """All monomials the l <= 5 kernels need, against 30-digit numerical quadrature."""
    with mpmath.workdps(30):
        for a in range(9):
            for b in range(9):
                ref = mpmath.quad(lambda x, a=a, b=b: x**a * (1 - x**2) ** (mpmath.mpf(b) / 2),
                                  [-1, 0, 1])
                assert (abs(ref - mpmath.mpf(sp.N(monomial(a, b), 30)))
                        <= mpmath.mpf(10) ** -25), (a, b)


@pytest.mark.parametrize("m", range(-6, 7))
def test_phi_integral_closed_forms(m):
    ref_c = complex(sp.N(phi_integral(m, "cos"), 30))
    ref_sc = complex(sp.N(phi_integral(m, "sincos"), 30))
    assert abs(kmod.phi_integral_cos(np.array([m]))[0] - ref_c) <= 1e-15
    assert abs(kmod.phi_integral_sincos(np.array([m]))[0] - ref_sc) <= 1e-15


# ---------------------------------------------------------------- kernels vs sympy
@pytest.mark.parametrize("ch", CHANNELS)
def test_kernel_matches_sympy_exact_integrals(ch):
    ref = sympy_kernels(L_SYMPY)[ch]
    got = bm.kernels.kernel(L_SYMPY, ch)
    assert got.shape == ((L_SYMPY + 1) ** 2,)
    assert np.max(np.abs(got - ref)) <= 1e-13
    assert np.max(np.abs(ref)) > 0.05  # the comparison is not between two zero vectors


@pytest.mark.parametrize("ch", CHANNELS)
def test_kernel_prefix_is_independent_of_L(ch):
    """Degrees l <= 5 of a longer kernel vector equal the sympy values too."""
    n = (L_SYMPY + 1) ** 2
    got = bm.kernels.kernel(17, ch)
    assert got.shape == (18**2,)
    assert np.max(np.abs(got[:n] - sympy_kernels(L_SYMPY)[ch])) <= 1e-13


def test_channel_phases():
    """k^X is purely imaginary, k^Y and k^F are real (d^l is real, so this fixes c^h too)."""
    ref = sympy_kernels(L_SYMPY)
    assert np.all(ref["x"].real == 0) and np.all(bm.kernels.kernel(12, "x").real == 0)
    assert np.all(ref["y"].imag == 0) and np.all(bm.kernels.kernel(12, "y").imag == 0)
    assert np.all(ref["flux"].imag == 0) and np.all(bm.kernels.kernel(12, "flux").imag == 0)


# ------------------------------------------------------------------ selection rules
@pytest.mark.parametrize("ch", CHANNELS)
def test_kernel_zero_pattern(ch):
    """Non-zero exactly where the selection rules allow, and exactly 0.0 elsewhere."""
    L = 12
    k = bm.kernels.kernel(L, ch)
    nz = predicted_nonzero(L, ch)
    assert np.all(k[~nz] == 0.0)
    assert np.all(np.abs(k[nz]) > 1e-5)
    ref = sympy_kernels(L_SYMPY)[ch]
    n = ref.size
    assert np.array_equal(ref != 0, nz[:n])  # the sympy oracle obeys the same rules, exactly


@pytest.mark.parametrize("ch", CHANNELS)
def test_parity_and_phi_integral_zeros_are_exact(ch):
    """The zeros that (l - m) parity and the phi-integral force are stored as exactly 0.0."""
    L = 12
    lm = np.array(lm_list(L))
    l, m = lm[:, 0], lm[:, 1]
    am = np.abs(m)
    k = bm.kernels.kernel(L, ch)
    if ch == "x":
        zero = ((l - m) % 2 == 1) | ((am % 2 == 0) & (am != 2))  # includes every m = 0
        assert np.all(k[m == 0] == 0.0)
    else:
        parity = (l - m) % 2 == 1 if ch == "flux" else (l - m) % 2 == 0
        zero = parity | ((am % 2 == 1) & (am != 1))
    assert zero.any()
    assert np.all(k[zero] == 0.0)


@pytest.mark.parametrize("ch", CHANNELS)
def test_degree_selection_rule_zeros_are_exact(ch):
    """Orthogonality zeros (astrometry at even l > 2, flux at odd l > 1) are exact 0.0.

    (Found while writing this suite: these came out as ~1e-17 quadrature residue; fixed
    in commit 7e2f53e by applying the degree rules explicitly.)
    """
    L = 12
    lm = np.array(lm_list(L))
    l = lm[:, 0]
    blind = (l % 2 == 1) & (l > 1) if ch == "flux" else (l % 2 == 0) & (l > 2)
    assert np.all(bm.kernels.kernel(L, ch)[blind] == 0.0)


def test_equator_on_rules():
    """beta = 0: X sees odd m (l odd) and |m| = 2 at l = 2; Y sees even m (l odd) and |m| = 1 at
    l = 2."""
    L = 9
    lm = np.array(lm_list(L))
    l, m = lm[:, 0], lm[:, 1]
    am = np.abs(m)
    kx, ky = bm.kernels.kernel(L, "x"), bm.kernels.kernel(L, "y")
    sees_x = ((l % 2 == 1) & (am % 2 == 1)) | ((l == 2) & (am == 2))
    sees_y = ((l % 2 == 1) & (am % 2 == 0)) | ((l == 2) & (am == 1))
    assert np.all(np.abs(kx[sees_x]) > 1e-5) and np.all(kx[~sees_x] == 0.0)
    assert np.all(np.abs(ky[sees_y]) > 1e-5) and np.all(ky[~sees_y] == 0.0)


# ------------------------------------------------------------------- special values
def test_kx_l2_m_minus2_has_opposite_sign():
    """k^X(2, -2) = -k^X(2, +2) (the paper's Appendix prints +i pi/4 for both phi-integrals)."""
    k = bm.kernels.kernel(2, "x")
    kp, km = k[4 + 2 + 2], k[4 + 2 - 2]
    # (1/pi) * (2 sqrt30 / (15 sqrt pi)) * (i pi / 4)
    exact = 1j * np.sqrt(30) / (30 * np.sqrt(np.pi))
    assert abs(kp - exact) <= 1e-15
    assert abs(km + exact) <= 1e-15
    assert abs(km - kp) > 0.1  # the paper's version (equal values) is excluded
    assert complex(sp.N(phi_integral(-2, "sincos"))) == pytest.approx(-1j * np.pi / 4, abs=1e-15)


def test_uniform_flux_normalisation():
    assert bm.kernels.kernel(0, "flux")[0] == pytest.approx(1 / np.sqrt(4 * np.pi), rel=1e-15)
    assert bm.kernels.kernel(0, "x")[0] == 0.0
    assert bm.kernels.kernel(0, "y")[0] == 0.0


def test_dipole_kernels_closed_form():
    """Y_1^0 = sqrt(3/4pi) z: k^F_10 = 0 (z has no mean over the x-hemisphere),
    k^Y_10 = sqrt(3/4pi)/4."""
    kY, kF = bm.kernels.kernel(1, "y"), bm.kernels.kernel(1, "flux")
    assert kY[2] == pytest.approx(np.sqrt(3 / (4 * np.pi)) / 4, rel=1e-14)
    assert kF[2] == 0.0


def test_kernel_is_read_only():
    k = bm.kernels.kernel(3, "x")
    with pytest.raises(ValueError):
        k[0] = 1.0


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("ch", ["X", "photometry", "z", ""])
def test_unknown_channel_raises(ch):
    with pytest.raises(ValueError, match="channel"):
        bm.kernels.kernel(3, ch)


@pytest.mark.parametrize("L", [-1, 1.5])
def test_bad_degree_raises(L):
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.kernels.kernel(L, "x")
