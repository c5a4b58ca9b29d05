"""Tests for bayesmap.sphere.harmonics against scipy's complex harmonics and the CONVENTIONS basis.

Oracle: ``scipy.special.sph_harm_y(l, m, colatitude, longitude)`` with the real basis

    R_{l,0} = Y_l^0,  R_{l,m} = sqrt2 (-1)^m Re Y_l^m,  R_{l,-m} = sqrt2 (-1)^m Im Y_l^m  (m > 0),

flat index n = l^2 + l + m.  No bayesmap function is used to build the oracle.
"""

from __future__ import annotations

import re

import _oracles
import numpy as np
import pytest
from scipy.special import sph_harm_y

import bayesmap as bm


def scipy_map(coeffs: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """sum_n a_n R_n(lat, lon), accumulated degree by degree to keep memory small."""
    L = round(np.sqrt(coeffs.size)) - 1
    lat, lon = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float))
    colat = np.pi / 2 - lat
    out = np.zeros(lat.shape)
    for i, (l, m) in enumerate(_oracles.lm_list(L)):
        if m == 0:
            out += coeffs[i] * sph_harm_y(l, 0, colat, lon).real
        elif m > 0:
            out += coeffs[i] * _oracles.SQRT2 * (-1.0) ** m * sph_harm_y(l, m, colat, lon).real
        else:
            out += coeffs[i] * _oracles.SQRT2 * (-1.0) ** m * sph_harm_y(l, -m, colat, lon).imag
    return out


def random_points(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, 3 * np.pi, n)  # outside [-pi, pi) too: periodic in longitude
    return (np.concatenate([lat, [np.pi / 2, -np.pi / 2, 0.0]]),
            np.concatenate([lon, [0.3, -1.2, 0.0]]))


# ----------------------------------------------------------------- indexing
@pytest.mark.parametrize("L", [0, 1, 2, 7, 100])
def test_n_coeffs(L):
    assert bm.n_coeffs(L) == (L + 1) ** 2


def test_index_is_l2_plus_l_plus_m_and_a_bijection():
    L = 9
    lm = np.array(_oracles.lm_list(L))
    idx = bm.index(lm[:, 0], lm[:, 1])
    np.testing.assert_array_equal(idx, np.arange((L + 1) ** 2))
    assert int(bm.index(3, -2)) == 10
    assert int(bm.index(0, 0)) == 0
    l, m = bm.degrees_orders(L)
    np.testing.assert_array_equal(l, lm[:, 0])
    np.testing.assert_array_equal(m, lm[:, 1])


@pytest.mark.parametrize("l,m", [(2, 3), (0, 1), (-1, 0), (4, -5)])
def test_index_rejects_bad_orders(l, m):
    with pytest.raises(ValueError, match=re.escape("0 <= |m| <= l")):
        bm.index(l, m)


# ---------------------------------------------------------------- basis / evaluate
@pytest.mark.parametrize("L", [0, 1, 6, 15])
def test_basis_matches_scipy(L, rng):
    lat, lon = random_points(rng, 200)
    got = bm.basis(L, lat, lon)
    assert got.shape == (lat.size, (L + 1) ** 2)
    assert np.max(np.abs(
        got - _oracles.real_basis(L, np.pi / 2 - np.asarray(lat, dtype=float), lon))) <= 1e-12


def test_basis_is_orthonormal_on_the_sphere():
    """Independent quadrature: Gauss-Legendre in sin(lat) times uniform longitude."""
    L = 8
    x, w = np.polynomial.legendre.leggauss(L + 2)
    lon = np.arange(2 * L + 4) * (2 * np.pi / (2 * L + 4))
    LAT, LON = np.meshgrid(np.arcsin(x), lon, indexing="ij")
    Y = bm.basis(L, LAT, LON).reshape(-1, (L + 1) ** 2)
    wt = (w[:, None] * np.full(lon.size, 2 * np.pi / lon.size)).ravel()
    np.testing.assert_allclose(Y.T @ (wt[:, None] * Y), np.eye((L + 1) ** 2), rtol=0, atol=1e-13)


def test_evaluate_matches_scipy(rng):
    L = 10
    a = rng.normal(size=(L + 1) ** 2)
    lat, lon = random_points(rng, 100)
    assert np.max(np.abs(bm.evaluate(a, lat, lon) - scipy_map(a, lat, lon))) <= 1e-12


def test_broadcasting_shapes(rng):
    L = 4
    n = (L + 1) ** 2
    lat = np.linspace(-1.2, 1.2, 3)[:, None]
    lon = np.linspace(0, 5, 4)[None, :]
    B = bm.basis(L, lat, lon)
    assert B.shape == (3, 4, n)
    a = rng.normal(size=n)
    v = bm.evaluate(a, lat, lon)
    assert v.shape == (3, 4)
    np.testing.assert_allclose(v, scipy_map(a, lat, lon), rtol=0, atol=1e-12)
    stack = rng.normal(size=(5, n))
    vs = bm.evaluate(stack, lat, lon)
    assert vs.shape == (5, 3, 4)
    for k in range(5):
        np.testing.assert_allclose(vs[k], scipy_map(stack[k], lat, lon), rtol=0, atol=1e-12)
    assert bm.evaluate(a, 0.3, 1.0).shape == ()
    assert bm.basis(L, 0.3, np.zeros(7)).shape == (7, n)


# --------------------------------------------------------------------- expand
@pytest.mark.parametrize("L", [0, 3, 12])
def test_expand_recovers_band_limited_coefficients(L, rng):
    a = rng.normal(size=(L + 1) ** 2)
    got = bm.expand(lambda lat, lon: scipy_map(a, lat, lon), L)
    assert got.shape == a.shape
    assert np.max(np.abs(got - a)) <= 1e-12


def test_expand_truncates_higher_degrees(rng):
    """A degree-7 map expanded to L = 4 returns its l <= 4 coefficients (orthogonal projection)."""
    a = rng.normal(size=64)
    got = bm.expand(lambda lat, lon: scipy_map(a, lat, lon), 4, oversample=2)
    assert np.max(np.abs(got - a[:25])) <= 1e-12


def test_expand_constant():
    got = bm.expand(lambda lat, lon: np.full(np.shape(lat), 2.5), 3)
    expected = np.zeros(16)
    expected[0] = 2.5 * np.sqrt(4 * np.pi)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


def test_expand_bad_func_output_raises():
    with pytest.raises(ValueError, match="shape"):
        bm.expand(lambda lat, lon: np.zeros(3), 2)
    with pytest.raises(ValueError, match="finite"):
        bm.expand(lambda lat, lon: np.full(np.shape(lat), np.nan), 2)
    with pytest.raises(ValueError, match="oversample"):
        bm.expand(lambda lat, lon: lat, 2, oversample=0)


# --------------------------------------------------------------- evaluate_grid
def test_evaluate_grid_equals_evaluate_on_meshgrid(rng):
    L = 9
    a = rng.normal(size=(L + 1) ** 2)
    lat, lon = bm.lat_lon_grid(17, 31)
    G = bm.evaluate_grid(a, lat, lon)
    LAT, LON = np.meshgrid(lat, lon, indexing="ij")
    assert G.shape == (17, 31)
    np.testing.assert_allclose(G, bm.evaluate(a, LAT, LON), rtol=0, atol=1e-12)
    np.testing.assert_allclose(G, scipy_map(a, LAT, LON), rtol=0, atol=1e-12)
    stack = rng.normal(size=(3, (L + 1) ** 2))
    Gs = bm.evaluate_grid(stack, lat, lon)
    assert Gs.shape == (3, 17, 31)
    for k in range(3):
        np.testing.assert_allclose(Gs[k], bm.evaluate(stack[k], LAT, LON), rtol=0, atol=1e-12)


def test_evaluate_grid_at_L100_is_finite_and_accurate(rng):
    L = 100
    a = rng.normal(size=(L + 1) ** 2)
    lat = np.array([-np.pi / 2, -1.5, -0.3, 0.0, 0.9, 1.55, np.pi / 2])
    lon = np.array([0.0, 1.0, -2.5, 3.1])
    G = bm.evaluate_grid(a, lat, lon)
    assert np.all(np.isfinite(G))
    LAT, LON = np.meshgrid(lat, lon, indexing="ij")
    ref = scipy_map(a, LAT, LON)
    assert np.max(np.abs(G - ref)) <= 1e-9 * np.linalg.norm(a)
    # a denser grid stays finite everywhere, poles included
    lat_d, lon_d = bm.lat_lon_grid(181, 360)
    Gd = bm.evaluate_grid(a, np.concatenate([lat_d, [-np.pi / 2, np.pi / 2]]), lon_d)
    assert np.all(np.isfinite(Gd))
    # the map's energy is ~ |a|^2 / (4 pi) on average
    assert 0.5 < np.mean(Gd**2) * 4 * np.pi / (a @ a) < 2.0


def test_lat_lon_grid_is_cell_centred():
    lat, lon = bm.lat_lon_grid(4, 8)
    np.testing.assert_allclose(lat, np.array([-3, -1, 1, 3]) * np.pi / 8, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.diff(lon), 2 * np.pi / 8, rtol=0, atol=1e-15)
    assert lon[0] == pytest.approx(-np.pi + np.pi / 8)


# -------------------------------------------------------- real <-> complex
def test_real_to_complex_matches_conventions(rng):
    """sum s_lm Y_lm (scipy, complex) equals the real map sum a_lm R_lm."""
    L = 7
    a = rng.normal(size=(L + 1) ** 2)
    s = bm.real_to_complex(a)
    lat, lon = random_points(rng, 60)
    colat = np.pi / 2 - lat
    complex_map = np.zeros(lat.size, dtype=complex)
    for i, (l, m) in enumerate(_oracles.lm_list(L)):
        complex_map += s[i] * sph_harm_y(l, m, colat, lon)
    real_map = scipy_map(a, lat, lon)
    assert np.max(np.abs(complex_map.imag)) <= 1e-12
    assert np.max(np.abs(complex_map.real - real_map)) <= 1e-12


def test_real_to_complex_explicit_values():
    """(l, m) = (1, +-1): s_1^1 = -(a_11 - i a_1-1)/sqrt2, s_1^-1 = (a_11 + i a_1-1)/sqrt2."""
    a = np.array([0.5, 2.0, -1.0, 3.0])  # (0,0), (1,-1), (1,0), (1,1)
    s = bm.real_to_complex(a)
    np.testing.assert_allclose(s, [0.5, (3.0 + 2.0j) / _oracles.SQRT2, -1.0,
                                   -(3.0 - 2.0j) / _oracles.SQRT2], rtol=0, atol=1e-15)


def test_real_complex_round_trips(rng):
    L = 6
    a = rng.normal(size=(4, (L + 1) ** 2))
    s = bm.real_to_complex(a)
    assert s.shape == a.shape
    np.testing.assert_allclose(bm.complex_to_real(s), a, rtol=0, atol=1e-14)
    # conjugate symmetry s_l^{-m} = (-1)^m conj(s_l^m), as for any real map
    for i, (l, m) in enumerate(_oracles.lm_list(L)):
        j = l * l + l - m
        np.testing.assert_allclose(s[:, j], (-1.0) ** m * np.conj(s[:, i]), rtol=0, atol=1e-14)
    # and the other way, from conjugate-symmetric complex coefficients
    s2 = bm.real_to_complex(rng.normal(size=(L + 1) ** 2))
    np.testing.assert_allclose(bm.real_to_complex(bm.complex_to_real(s2)), s2, rtol=0, atol=1e-14)


# ----------------------------------------------------------------------- bad input
@pytest.mark.parametrize("L", [-1, 2.5])
def test_bad_degree_raises(L):
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.n_coeffs(L)
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.basis(L, 0.1, 0.2)
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.expand(lambda lat, lon: lat, L)


@pytest.mark.parametrize("lat", [1.6, -1.6, np.array([0.0, 2.0])])
def test_latitude_outside_range_raises(lat):
    a = np.zeros(9)
    with pytest.raises(ValueError, match="latitudes"):
        bm.basis(2, lat, 0.0)
    with pytest.raises(ValueError, match="latitudes"):
        bm.evaluate(a, lat, 0.0)
    with pytest.raises(ValueError, match="latitudes"):
        bm.evaluate_grid(a, np.atleast_1d(lat), np.array([0.0, 1.0]))


@pytest.mark.parametrize("n", [2, 8, 10])
def test_wrong_coefficient_count_raises(n):
    with pytest.raises(ValueError, match=r"\(L\+1\)\*\*2"):
        bm.evaluate(np.ones(n), 0.1, 0.2)
    with pytest.raises(ValueError, match=r"\(L\+1\)\*\*2"):
        bm.evaluate_grid(np.ones(n), np.array([0.1]), np.array([0.2]))


def test_non_finite_coordinates_raise():
    with pytest.raises(ValueError, match="finite"):
        bm.basis(2, np.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        bm.evaluate(np.ones(4), 0.1, np.inf)


def test_empty_coefficients_raise():
    with pytest.raises(ValueError):
        bm.evaluate(np.ones(0), 0.1, 0.2)
    with pytest.raises(ValueError):
        bm.evaluate_grid(np.ones(0), np.array([0.1]), np.array([0.2]))


def test_empty_coefficients_error_names_the_coefficient_count():
    # (Found as a bug while writing this suite: 0 coefficients were read as L = -1 and the
    # error named that L; fixed in harmonics.degree_of.)
    with pytest.raises(ValueError, match="coefficient count"):
        bm.evaluate(np.ones(0), 0.1, 0.2)


@pytest.mark.parametrize("func", [bm.real_to_complex, bm.complex_to_real])
@pytest.mark.parametrize("n", [0, 5, 10])
def test_real_complex_wrong_count_raises_value_error(func, n):
    # (Found as a bug while writing this suite: a numpy IndexError escaped; now validated.)
    with pytest.raises(ValueError, match="coefficient count"):
        func(np.ones(n))
