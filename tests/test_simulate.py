"""Tests for bayesmap.sim.simulate: circular spots and random GMRF surfaces.

Oracles: quadrature of the cap indicator function (``bm.expand`` of an indicator built
here from the dot product with the spot centre), numpy's exact Legendre antiderivatives
for a polar cap, the cap area 2 pi (1 - cos alpha), rotation invariance of the per-degree
power, and moments / KS tests of the random draws.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import legendre as npleg
from scipy import stats

import bayesmap as bm


def unit(lat: float, lon: float) -> np.ndarray:
    return np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def cap_indicator(radius: float, lat0: float, lon0: float):
    """Vectorised indicator of the cap of angular radius arcsin(radius) around (lat0, lon0)."""
    n0 = unit(lat0, lon0)
    cos_alpha = np.sqrt(1 - radius**2)

    def f(lat, lon):
        dots = (np.cos(lat) * np.cos(lon) * n0[0] + np.cos(lat) * np.sin(lon) * n0[1]
                + np.sin(lat) * n0[2])
        return (dots > cos_alpha).astype(float)

    return f


def degree_power(a: np.ndarray) -> np.ndarray:
    L = round(np.sqrt(a.size)) - 1
    return np.array([np.sum(a[l * l : (l + 1) ** 2] ** 2) for l in range(L + 1)])


# ------------------------------------------------------------------------- spots
@pytest.mark.parametrize("radius,lat,lon", [(0.4, 0.5, -1.0), (0.25, -1.1, 2.7)])
def test_spot_matches_quadrature_of_the_cap_indicator(radius, lat, lon):
    L, contrast, background = 20, 0.7, 1.3
    got = bm.spot(L, radius, lat, lon, contrast=contrast, background=background)
    ind = cap_indicator(radius, lat, lon)
    ref = bm.expand(lambda la, lo: background - contrast * ind(la, lo), L, oversample=8)
    # The indicator is not band-limited: its edge is a step, so a tensor grid with spacing
    # h ~ pi / (8 * 21) mis-assigns a band of width ~h along the rim, an O(h) error in each
    # coefficient (observed ~5e-4 here, halving as oversample doubles).  The tolerance allows
    # that quadrature error and nothing more; a wrong centre, sign or normalisation is O(0.1).
    assert np.max(np.abs(got - ref)) <= 1.5e-3
    assert np.max(np.abs(got[1:])) > 0.05


@pytest.mark.parametrize("radius", [0.1, 0.45, 0.9])
def test_polar_spot_against_exact_legendre_integrals(radius):
    """A spot on the north pole is zonal; a_l0 = -c 2 pi N_l int_{cos a}^1 P_l(x) dx exactly."""
    L, c = 15, 0.8
    got = bm.spot(L, radius, np.pi / 2, 0.0, contrast=c, background=1.0)
    cos_a = np.sqrt(1 - radius**2)
    expected = np.zeros((L + 1) ** 2)
    for l in range(L + 1):
        P = npleg.Legendre.basis(l).integ()
        integral = P(1.0) - P(cos_a)
        expected[l * l + l] = -c * 2 * np.pi * np.sqrt((2 * l + 1) / (4 * np.pi)) * integral
    expected[0] += np.sqrt(4 * np.pi)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


def test_spot_power_spectrum_is_rotation_invariant():
    """Moving the centre rotates the map, so the power per degree does not change."""
    L, r = 18, 0.35
    ref = degree_power(bm.spot(L, r, np.pi / 2, 0.0))
    for lat, lon in ((0.3, 1.0), (-0.9, -2.2), (0.0, 3.1)):
        np.testing.assert_allclose(degree_power(bm.spot(L, r, lat, lon)), ref,
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("radius,lat,lon", [(0.3, 0.5, -1.0), (0.5, -0.9, 2.5), (0.2, 0.0, 0.0),
                                            (0.4, 1.2, 3.0), (0.35, -1.3, -2.0)])
def test_spot_minimum_is_at_its_centre(radius, lat, lon):
    # A lightly smoothed spot: the hard truncation of a small cap at L = 30 rings, and the
    # ring can be darker than the centre (Gibbs), which is what the taper is for.
    c = bm.spot(30, radius, lat, lon, contrast=0.6, smoothing=0.1)
    glat, glon = bm.lat_lon_grid(90, 180)
    G = bm.evaluate_grid(c, glat, glon)
    i, j = np.unravel_index(np.argmin(G), G.shape)
    dist = np.arccos(np.clip(unit(lat, lon) @ unit(glat[i], glon[j]), -1, 1))
    assert dist <= 0.06  # about two grid cells (2 degrees each)
    assert G.min() < 1.0 - 0.3  # and the spot is really dark there


def test_unsmoothed_large_spot_minimum_is_at_its_centre():
    c = bm.spot(20, 0.5, -0.9, 2.5, contrast=0.6)
    glat, glon = bm.lat_lon_grid(90, 180)
    G = bm.evaluate_grid(c, glat, glon)
    i, j = np.unravel_index(np.argmin(G), G.shape)
    assert np.arccos(np.clip(unit(-0.9, 2.5) @ unit(glat[i], glon[j]), -1, 1)) <= 0.06


@pytest.mark.parametrize("radius,contrast,background",
                         [(0.1, 0.7, 1.0), (0.6, 0.3, 2.0), (0.95, -0.4, 0.8)])
def test_l0_coefficient_is_the_integrated_deficit(radius, contrast, background):
    alpha = np.arcsin(radius)
    area = 2 * np.pi * (1 - np.cos(alpha))
    expected = np.sqrt(4 * np.pi) * background - contrast * area / np.sqrt(4 * np.pi)
    for smoothing in (0.0, 0.2):
        c = bm.spot(12, radius, 0.3, -0.4, contrast=contrast, background=background,
                    smoothing=smoothing)
        assert c[0] == pytest.approx(expected, rel=1e-14, abs=1e-14)


def test_smoothing_keeps_l0_and_tapers_each_degree():
    L, r, la, lo, bg = 25, 0.3, 0.4, 1.0, 1.0
    sharp = bm.spot(L, r, la, lo, contrast=0.6)
    deficit = sharp.copy()
    deficit[0] -= np.sqrt(4 * np.pi) * bg
    for s in (0.05, 0.1, 0.3):
        smooth = bm.spot(L, r, la, lo, contrast=0.6, smoothing=s)
        assert smooth[0] == pytest.approx(sharp[0], rel=1e-15)
        l = np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1)
        expected = deficit * np.exp(-l * (l + 1) * s**2 / 2)
        expected[0] += np.sqrt(4 * np.pi) * bg
        np.testing.assert_allclose(smooth, expected, rtol=0, atol=1e-14)


def test_smoothing_lowers_the_central_contrast():
    """Once the taper has removed the truncation ringing (s L >~ 3), more blur = shallower spot."""
    L, r, la, lo, contrast = 60, 0.3, 0.4, 1.0, 0.6
    central = [1.0 - bm.evaluate(bm.spot(L, r, la, lo, contrast=contrast, smoothing=s), la, lo)
               for s in (0.1, 0.15, 0.2, 0.3)]
    assert all(0 < c < contrast for c in central)
    assert np.all(np.diff(central) < 0)
    assert central[-1] < 0.5 * contrast


def test_spots_of_two_is_sum_of_deficits():
    L, bg = 14, 1.2
    e0 = np.zeros((L + 1) ** 2)
    e0[0] = np.sqrt(4 * np.pi) * bg
    one = bm.spot(L, 0.3, 0.2, 1.0, contrast=0.5, background=bg, smoothing=0.05)
    two = bm.spot(L, 0.5, -0.7, -2.0, contrast=0.8, background=bg, smoothing=0.05)
    both = bm.spots(L, [0.3, 0.5], [0.2, -0.7], [1.0, -2.0], contrast=[0.5, 0.8], background=bg,
                    smoothing=0.05)
    np.testing.assert_allclose(both, e0 - (e0 - one) - (e0 - two), rtol=0, atol=1e-14)
    # contrast broadcasts
    same = bm.spots(L, [0.3, 0.5], [0.2, -0.7], [1.0, -2.0], contrast=0.5, background=bg)
    np.testing.assert_allclose(same, bm.spot(L, 0.3, 0.2, 1.0, contrast=0.5, background=bg)
                               + bm.spot(L, 0.5, -0.7, -2.0, contrast=0.5, background=bg) - e0,
                               rtol=0, atol=1e-14)


def test_unspotted_photosphere_gives_unit_flux():
    """A zero-contrast spot leaves the uniform star: F = background in the forward model."""
    c = bm.spot(6, 0.4, 0.1, 0.2, contrast=0.0, background=1.0)
    F = bm.design_matrix(6, 0.4, np.linspace(0, 1, 9), kind="photometry") @ c
    np.testing.assert_allclose(F, 1.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize("radius", [0.0, 1.0, -0.1, 1.5, np.nan])
def test_bad_radius_raises(radius):
    with pytest.raises(ValueError, match="radius"):
        bm.spot(10, radius, 0.1, 0.2)
    with pytest.raises(ValueError, match="radius"):
        bm.spots(10, [0.3, radius], [0.1, 0.1], [0.2, 0.3])


@pytest.mark.parametrize("kw", [{"smoothing": -0.1}, {"smoothing": np.nan}, {"background": np.inf}])
def test_bad_smoothing_or_background_raises(kw):
    with pytest.raises(ValueError):
        bm.spot(10, 0.3, 0.1, 0.2, **kw)


# -------------------------------------------------------------------------- gmrf
def test_gmrf_reproducible_with_same_seed():
    a = bm.gmrf(8, 2.0, 3.0, 2.5, 42)
    b = bm.gmrf(8, 2.0, 3.0, 2.5, 42)
    np.testing.assert_array_equal(a, b)
    g1 = bm.gmrf(8, 2.0, 3.0, 2.5, np.random.default_rng(5), size=3)
    g2 = bm.gmrf(8, 2.0, 3.0, 2.5, np.random.default_rng(5), size=3)
    np.testing.assert_array_equal(g1, g2)
    assert a.shape == (81,)
    assert g1.shape == (3, 81)


def test_gmrf_different_seeds_differ():
    a = bm.gmrf(8, 2.0, 3.0, 2.5, 1)
    b = bm.gmrf(8, 2.0, 3.0, 2.5, 2)
    assert np.all(a != b)
    gen = np.random.default_rng(9)
    c, d = bm.gmrf(8, 2.0, 3.0, 2.5, gen), bm.gmrf(8, 2.0, 3.0, 2.5, gen)
    assert np.all(c != d)  # a shared generator advances


def test_gmrf_variance_per_degree_matches_prior(rng):
    L, lam, gamma, kappa, n = 10, 2.0, 3.0, 2.5, 4000
    draws = bm.gmrf(L, lam, gamma, kappa, rng, size=n)
    var = bm.prior_variance(L, lam, gamma, kappa)
    for l in range(L + 1):
        block = draws[:, l * l : (l + 1) ** 2]
        sigma2 = var[l * l]
        k = block.size
        # sum of squares / sigma^2 is chi^2 with k dof; its relative sd is sqrt(2/k)
        ratio = np.mean(block**2) / sigma2
        assert abs(ratio - 1) <= 5 * np.sqrt(2 / k), l
        assert abs(block.mean()) <= 5 * np.sqrt(sigma2 / k), l
    # standardised draws are standard normal (KS test, seeded so deterministic)
    z = (draws / np.sqrt(var)).ravel()
    assert stats.kstest(z, "norm").pvalue > 1e-3
    # the coefficients are independent: off-diagonal sample correlations are small
    corr = np.corrcoef(draws[:, :20].T)
    assert np.max(np.abs(corr - np.eye(20))) <= 5 / np.sqrt(n)


def test_gmrf_mean_variance_option(rng):
    draws = bm.gmrf(3, 1.0, 1.0, 2.0, rng, mean_variance=9.0, size=5000)
    assert np.std(draws[:, 0]) == pytest.approx(3.0, rel=0.05)


def test_gmrf_bad_prior_parameters_raise():
    with pytest.raises(ValueError, match="lam"):
        bm.gmrf(4, 0.0, 1.0, 2.0, 0)
    with pytest.raises(ValueError, match="gamma"):
        bm.gmrf(4, 1.0, -1.0, 2.0, 0)


def test_gaia_scan_law_pairs_and_parallax_factors():
    t, psi, f = bm.gaia_scan_law(1826.0, n_pairs=30, ecliptic_latitude=0.4, rng=3)
    assert t.shape == psi.shape == f.shape == (60,)
    gaps = np.diff(t)[::2] * 1440.0
    np.testing.assert_allclose(gaps, 106.5, atol=1e-6)  # the two fields of view
    assert np.all(np.abs(psi) <= np.pi) and np.all(np.abs(f) <= 1.0)
    assert np.all(np.abs(np.diff(psi)[::2]) < 0.2)  # the scan angle barely turns within a pair
    with pytest.raises(ValueError, match="n_pairs >= 1"):
        bm.gaia_scan_law(n_pairs=0)


def test_observe_along_scan_adds_the_motion_to_the_spot_signal():
    t, psi, f = bm.gaia_scan_law(n_pairs=20, rng=4)
    c = bm.spot(4, 0.3, 0.5, 0.0)
    motion = {"ra_offset": 1.0, "parallax": 20.0, "pmdec": -30.0}
    d = bm.observe_along_scan(c, 0.4, t, psi, position_angle=1.2, angular_radius=0.3, sigma=1e-9,
                              parallax_factor=f, period=2.0, astrometric=motion, rng=5)
    names, N = d.nuisance_design()
    spot_w = 0.3 * bm.design_matrix(4, 0.4, t, period=2.0, kind="along_scan", position_angle=1.2,
                                    scan_angle=psi) @ c
    # the exact photocentre (default)
    spot_w /= bm.design_matrix(4, 0.4, t, period=2.0, kind="photometry") @ c
    b = np.array([motion.get(k, 0.0) for k in names])
    np.testing.assert_allclose(d.w, spot_w + N @ b, atol=1e-7)
    with pytest.raises(ValueError, match="astrometric parameters among"):
        # no factors given
        bm.observe_along_scan(c, 0.4, t, psi, sigma=1e-3, astrometric={"parallax": 1.0})
