"""Tests for bayesmap.sim.jitter (paper Sec. 3.1): HZ reflex amplitude vs single-spot jitter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesmap.sim import jitter as jit


def test_solar_angular_radius_constant_from_si_units():
    # R_sun / 1 pc in µas, independently: arcsin not needed at this size;
    # 1 rad = 206264.806... arcsec
    expected = 6.957e8 / 3.0856775814913673e16 * 206264.80624709636e6
    assert jit.SOLAR_RADIUS_AT_1PC_UAS == pytest.approx(expected, rel=1e-14)
    assert jit.SOLAR_RADIUS_AT_1PC_UAS == pytest.approx(4650.5, abs=0.1)


def test_alpha_hz_sun_at_10pc_is_0p3_uas():
    assert jit.hz_reflex_amplitude_uas(1.0, 10.0) == pytest.approx(0.3, rel=1e-12)


def test_alpha_hz_exponent_is_0p9375_by_default():
    r = np.array([0.5, 0.8, 1.3, 1.7])
    got = jit.hz_reflex_amplitude_uas(r, 5.0)
    np.testing.assert_allclose(got, 3.0 / 5.0 * r**0.9375, rtol=1e-13)
    # the paper's rounded 0.94 differs by < 0.2 % over 0.5-1.7 R_sun
    np.testing.assert_allclose(got, 3.0 / 5.0 * r**0.94, rtol=2e-3)


def test_alpha_hz_exponent_follows_keyword_exponents():
    # q = 4, p = 1: a = M^2, M = R  ->  alpha = 3 R / D
    got = jit.hz_reflex_amplitude_uas(2.0, 1.0, luminosity_exponent=4.0, radius_exponent=1.0)
    assert got == pytest.approx(6.0, rel=1e-14)


def test_general_reflex_reduces_to_alpha_hz_for_earth_mass_at_a_hz():
    r = np.array([0.5, 1.0, 1.7])
    d = np.array([1.3, 10.0, 42.0])
    m = r**1.25  # inverse of R = M^0.8
    a = m**1.75  # sqrt(L), L = M^3.5
    np.testing.assert_allclose(jit.main_sequence_mass_msun(r), m, rtol=1e-14)
    np.testing.assert_allclose(jit.hz_semi_major_axis_au(m), a, rtol=1e-14)
    general = jit.reflex_amplitude_uas(1.0, a, m, d)
    np.testing.assert_allclose(general, jit.hz_reflex_amplitude_uas(r, d), rtol=1e-13)


def test_reflex_amplitude_scalings():
    base = jit.reflex_amplitude_uas(1.0, 1.0, 1.0, 1.0)
    assert base == pytest.approx(3.0)
    # Jupiter (317.8 M_earth) at 5.2 AU around the Sun at 10 pc: ~ 496 µas
    assert jit.reflex_amplitude_uas(317.8, 5.2, 1.0, 10.0) == pytest.approx(3 * 317.8 * 5.2 / 10)
    assert jit.reflex_amplitude_uas(1.0, 1.0, 2.0, 1.0) == pytest.approx(base / 2)


def test_spot_jitter_value_for_sun_like_star():
    # 10 % spot on the Sun at 10 pc: 0.7 * 0.01 * 465.05 µas ~ 3.255 µas
    got = jit.spot_jitter_uas(0.1, 1.0, 10.0)
    assert got == pytest.approx(0.7 * 0.01 * jit.SOLAR_RADIUS_AT_1PC_UAS / 10.0, rel=1e-14)
    assert got == pytest.approx(3.255, abs=1e-3)


def test_threshold_is_about_3_percent_for_sun():
    f = jit.threshold_spot_fraction(1.0)
    assert f == pytest.approx(math.sqrt(3.0 / (0.7 * 4650.467)), rel=1e-6)
    assert f == pytest.approx(0.0304, abs=5e-4)
    assert f**2 == pytest.approx(0.001, rel=0.1)  # paper: ~0.1 % of the visible disc


@pytest.mark.parametrize("radius", [0.5, 1.0, 1.7])
@pytest.mark.parametrize("distance", [1.0, 10.0, 123.4])
def test_jitter_at_threshold_equals_alpha_hz_at_any_distance(radius, distance):
    f = jit.threshold_spot_fraction(radius)
    assert jit.spot_jitter_uas(f, radius, distance) == pytest.approx(
        jit.hz_reflex_amplitude_uas(radius, distance), rel=1e-12
    )
    # and the inverse function finds the same fraction at this distance
    alpha = jit.hz_reflex_amplitude_uas(radius, distance)
    assert jit.spot_fraction_for_amplitude(alpha, radius, distance) == pytest.approx(f, rel=1e-12)


def test_threshold_with_other_planet_mass_and_contrast():
    r = 0.8
    f = jit.threshold_spot_fraction(r, planet_mass_mearth=10.0, contrast=0.3)
    got = jit.spot_jitter_uas(f, r, 7.0, contrast=0.3)
    assert got == pytest.approx(jit.hz_reflex_amplitude_uas(r, 7.0, planet_mass_mearth=10.0),
                                rel=1e-12)
    # ten times the planet mass needs sqrt(10) times the spot radius
    assert f / jit.threshold_spot_fraction(r, contrast=0.3) == pytest.approx(math.sqrt(10.0))


def test_spot_fraction_for_amplitude_inverts_spot_jitter():
    f = np.array([0.01, 0.1, 0.29])
    r = np.array([[0.5], [1.7]])
    amp = jit.spot_jitter_uas(f, r, 10.0)
    np.testing.assert_allclose(jit.spot_fraction_for_amplitude(amp, r, 10.0),
                               np.broadcast_to(f, amp.shape))


def test_grid_shape_values_and_monotonicity():
    f = np.linspace(0.01, 0.3, 7)
    r = np.linspace(0.5, 1.7, 5)
    g = jit.jitter_grid_uas(f, r)
    assert g.shape == (7, 5)
    assert g[2, 3] == pytest.approx(jit.spot_jitter_uas(f[2], r[3], 10.0), rel=1e-14)
    assert np.all(np.diff(g, axis=0) > 0)  # bigger spot -> more jitter
    assert np.all(np.diff(g, axis=1) > 0)  # bigger star (same fraction) -> more jitter
    np.testing.assert_allclose(jit.jitter_grid_uas(f, r, 20.0), g / 2, rtol=1e-14)


def test_hz_period():
    assert jit.hz_period_yr(1.0) == pytest.approx(1.0)
    r = np.array([0.5, 1.7])
    np.testing.assert_allclose(jit.hz_period_yr(r), r**2.65625, rtol=1e-13)
    assert np.all(np.diff(jit.hz_period_yr(np.linspace(0.5, 1.7, 9))) > 0)


@pytest.mark.parametrize("bad", [-3.0, 0.0, np.nan, np.inf, -np.inf])
def test_bad_distance_raises(bad):
    with pytest.raises(ValueError, match="distance_pc > 0"):
        jit.spot_jitter_uas(0.1, 1.0, bad)
    with pytest.raises(ValueError, match="distance_pc > 0"):
        jit.hz_reflex_amplitude_uas(1.0, bad)


def test_bad_distance_message_reports_value():
    with pytest.raises(ValueError, match=r"expected finite distance_pc > 0; got -3\.0"):
        jit.hz_reflex_amplitude_uas(1.0, -3.0)


@pytest.mark.parametrize("bad", [0.0, -0.1, np.nan, np.inf])
def test_bad_radius_raises(bad):
    with pytest.raises(ValueError, match="radius_rsun"):
        jit.threshold_spot_fraction([1.0, bad])
    with pytest.raises(ValueError, match="radius_rsun"):
        jit.hz_period_yr(bad)


@pytest.mark.parametrize("bad", [0.0, 1.0, 1.5, -0.2, np.nan])
def test_spot_fraction_outside_open_unit_interval_raises(bad):
    with pytest.raises(ValueError, match="spot_fraction"):
        jit.spot_jitter_uas(bad, 1.0, 10.0)


def test_spot_fraction_above_one_message():
    with pytest.raises(ValueError, match=r"spot_fraction in \(0, 1\); got 1\.5"):
        jit.spot_jitter_uas([0.1, 1.5], 1.0, 10.0)


@pytest.mark.parametrize("bad", [0.0, 1.2, np.nan])
def test_bad_contrast_raises(bad):
    with pytest.raises(ValueError, match="contrast"):
        jit.spot_jitter_uas(0.1, 1.0, 10.0, contrast=bad)
    jit.spot_jitter_uas(0.1, 1.0, 10.0, contrast=1.0)  # a black spot is allowed


@pytest.mark.parametrize(
    "call",
    [
        lambda: jit.reflex_amplitude_uas(-1.0, 1.0, 1.0, 1.0),
        lambda: jit.reflex_amplitude_uas(1.0, 0.0, 1.0, 1.0),
        lambda: jit.reflex_amplitude_uas(1.0, 1.0, np.inf, 1.0),
        lambda: jit.hz_reflex_amplitude_uas(1.0, 1.0, planet_mass_mearth=0.0),
        lambda: jit.hz_reflex_amplitude_uas(1.0, 1.0, radius_exponent=0.0),
        lambda: jit.hz_semi_major_axis_au(1.0, luminosity_exponent=np.nan),
        lambda: jit.spot_fraction_for_amplitude(-7.0, 1.0, 10.0),
        lambda: jit.reflex_amplitude_uas("abc", 1.0, 1.0, 1.0),
    ],
)
def test_other_bad_inputs_raise(call):
    with pytest.raises(ValueError, match="expected"):
        call()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"spot_fraction": [[0.1, 0.2]], "radius_rsun": [1.0]},
        {"spot_fraction": [], "radius_rsun": [1.0]},
        {"spot_fraction": [0.1], "radius_rsun": [1.0], "distance_pc": [10.0, 20.0]},
        {"spot_fraction": [0.1], "radius_rsun": [1.0], "distance_pc": -1.0},
    ],
)
def test_grid_bad_inputs_raise(kwargs):
    with pytest.raises(ValueError, match="expected"):
        jit.jitter_grid_uas(**kwargs)
