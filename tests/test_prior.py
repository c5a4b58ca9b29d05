"""Tests for bayesmap.model.priors: the per-degree GMRF variances (1/lam) (gamma/l)^kappa."""

from __future__ import annotations

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.model import priors as prior_mod


def expected_variances(L: int, lam: float, gamma: float, kappa: float,
                       mean_variance: float) -> np.ndarray:
    out = []
    for l in range(L + 1):
        v = mean_variance if l == 0 else (gamma / l) ** kappa / lam
        out.extend([v] * (2 * l + 1))
    return np.array(out)


@pytest.mark.parametrize("L,lam,gamma,kappa", [(0, 1.0, 1.0, 2.0), (1, 3.0, 0.5, 1.5),
                                               (7, 0.2, 4.0, 3.0), (20, 1e3, 2.0, 0.0),
                                               (12, 5.0, 1.7, -1.0)])
def test_prior_variance_values(L, lam, gamma, kappa):
    got = bm.prior_variance(L, lam, gamma, kappa)
    assert got.shape == ((L + 1) ** 2,)
    np.testing.assert_allclose(got, expected_variances(L, lam, gamma, kappa, 4 * np.pi),
                               rtol=1e-14, atol=0)


def test_prior_variance_explicit_numbers():
    v = bm.prior_variance(2, 2.0, 3.0, 2.0)
    # l = 0: 4 pi; l = 1: (3/1)^2 / 2 = 4.5 (x3); l = 2: (3/2)^2 / 2 = 1.125 (x5)
    np.testing.assert_allclose(v, [4 * np.pi] + [4.5] * 3 + [1.125] * 5, rtol=1e-15)


def test_mean_variance_default_and_override():
    assert bm.prior_variance(3, 1.0, 1.0, 2.0)[0] == pytest.approx(4 * np.pi, rel=1e-15)
    assert prior_mod.DEFAULT_MEAN_VARIANCE == pytest.approx(4 * np.pi, rel=1e-15)
    v = bm.prior_variance(3, 1.0, 1.0, 2.0, mean_variance=123.0)
    assert v[0] == 123.0
    # mean_variance does not touch l >= 1
    np.testing.assert_array_equal(v[1:], bm.prior_variance(3, 1.0, 1.0, 2.0)[1:])


def test_variance_decreases_with_degree_for_positive_kappa():
    d = prior_mod.degree_variance(30, 1.0, 2.0, 2.5)
    assert np.all(np.diff(d[1:]) < 0)
    # log-log slope is -kappa
    l = np.arange(1, 31)
    slope = np.polyfit(np.log(l), np.log(d[1:]), 1)[0]
    assert slope == pytest.approx(-2.5, abs=1e-12)


def test_lam_gamma_degeneracy_leaves_variances_unchanged():
    L, lam, gamma, kappa = 15, 2.5, 1.3, 2.7
    ref = bm.prior_variance(L, lam, gamma, kappa)
    for c in (0.1, 0.5, 3.0, 40.0):
        got = bm.prior_variance(L, lam * c**kappa, c * gamma, kappa)
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)
    # control: changing gamma alone does change them
    assert not np.allclose(bm.prior_variance(L, lam, 2 * gamma, kappa)[1:], ref[1:])


def test_degree_variance_matches_prior_variance():
    d = prior_mod.degree_variance(6, 2.0, 1.5, 2.2)
    p = bm.prior_variance(6, 2.0, 1.5, 2.2)
    np.testing.assert_array_equal(np.repeat(d, 2 * np.arange(7) + 1), p)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf, "a", None])
def test_bad_lambda_raises(bad):
    with pytest.raises(ValueError, match="lam"):
        bm.prior_variance(4, bad, 1.0, 2.0)


@pytest.mark.parametrize("bad", [0.0, -2.0, np.nan, np.inf])
def test_bad_gamma_raises(bad):
    with pytest.raises(ValueError, match="gamma"):
        bm.prior_variance(4, 1.0, bad, 2.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, "x"])
def test_non_finite_kappa_raises(bad):
    with pytest.raises(ValueError, match="kappa"):
        bm.prior_variance(4, 1.0, 1.0, bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_bad_mean_variance_raises(bad):
    with pytest.raises(ValueError, match="mean_variance"):
        bm.prior_variance(4, 1.0, 1.0, 2.0, mean_variance=bad)


@pytest.mark.parametrize("L", [-1, 1.5])
def test_bad_degree_raises(L):
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.prior_variance(L, 1.0, 1.0, 2.0)
