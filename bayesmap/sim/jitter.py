r"""Starspot jitter versus habitable-zone reflex motion (paper Sec. 3.1, Fig. "gaia").

Pure functions for the jitter-amplitude planner.  Units: distances in pc, stellar radii in
:math:`R_\odot`, stellar masses in :math:`M_\odot`, planet masses in :math:`M_\oplus`,
semi-major axes in AU, spot radii as the fraction :math:`R_{\rm spot}/R_\star`, amplitudes
in micro-arcseconds (µas).  Array arguments broadcast; 0-d input gives a float64 scalar.
Main-sequence scalings (paper defaults): :math:`L \propto M^{3.5}`, :math:`R \propto M^{0.8}`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.util.types import FloatArray

FloatOrArray = np.float64 | FloatArray

__all__ = [
    "GAIA_G_CONTRAST", "PARSEC_M", "REFLEX_UAS", "SOLAR_RADIUS_AT_1PC_UAS", "SOLAR_RADIUS_M",
    "hz_period_yr", "hz_reflex_amplitude_uas", "hz_semi_major_axis_au", "jitter_grid_uas",
    "main_sequence_mass_msun", "reflex_amplitude_uas", "spot_fraction_for_amplitude",
    "spot_jitter_uas", "threshold_spot_fraction",
]  # fmt: skip

SOLAR_RADIUS_M = 6.957e8  #: nominal solar radius (IAU 2015 B3), m
PARSEC_M = 3.0856775814913673e16  #: parsec, m
#: Reflex of the Sun for 1 Earth mass at 1 AU seen from 1 pc, µas (paper: 3; exactly ≈ 3.003).
REFLEX_UAS = 3.0
#: Angular radius of the Sun at 1 pc, :math:`R_\odot/1\,{\rm pc}` in µas; ≈ 4650.5 (paper: 4650).
SOLAR_RADIUS_AT_1PC_UAS = SOLAR_RADIUS_M / PARSEC_M * (180.0 / np.pi) * 3600.0 * 1e6
GAIA_G_CONTRAST = 0.7  #: spot contrast C in the Gaia G band (Morris et al. 2018)


def _positive(x: Any, name: str) -> FloatArray:
    """``x`` as a float64 array of finite values > 0, or ValueError saying what came."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"expected {name} to be numeric (> 0); got {x!r}") from None
    bad = ~np.isfinite(arr) | ~(arr > 0)
    if np.any(bad):
        raise ValueError(f"expected finite {name} > 0; got {arr[bad].ravel()[0]}")
    return arr


def _positive_scalar(x: Any, name: str) -> float:
    arr = _positive(x, name)
    if arr.ndim != 0:
        raise ValueError(f"expected {name} to be a scalar > 0; got shape {arr.shape}")
    return float(arr)


def _fraction(x: Any, name: str, *, closed_right: bool = False) -> FloatArray:
    """Values in (0, 1), or in (0, 1] with ``closed_right``."""
    arr = _positive(x, name)
    bad = arr > 1 if closed_right else arr >= 1
    if np.any(bad):
        interval = "(0, 1]" if closed_right else "(0, 1)"
        raise ValueError(f"expected {name} in {interval}; got {arr[bad].ravel()[0]}")
    return arr


def reflex_amplitude_uas(
    planet_mass_mearth: ArrayLike, semi_major_axis_au: ArrayLike, star_mass_msun: ArrayLike,
    distance_pc: ArrayLike,
) -> FloatOrArray:
    r"""Astrometric reflex amplitude of a star with one planet (paper Eq. astr_amp).

    .. math:: \alpha = 3\,\frac{M_\odot}{M_\star}\,\frac{M_p}{M_\oplus}\,
              \frac{a}{1\,{\rm AU}}\,\frac{1\,{\rm pc}}{D}\ \mu{\rm as}

    Parameters
    ----------
    planet_mass_mearth, semi_major_axis_au, star_mass_msun, distance_pc : array_like
        :math:`M_p` [M_earth], :math:`a` [AU], :math:`M_\star` [M_sun], :math:`D` [pc]; all > 0.

    Returns
    -------
    float64 or ndarray
        α, the reflex amplitude [µas]; prefactor :data:`REFLEX_UAS`.
    """
    mp = _positive(planet_mass_mearth, "planet_mass_mearth")
    a = _positive(semi_major_axis_au, "semi_major_axis_au")
    ms = _positive(star_mass_msun, "star_mass_msun")
    return REFLEX_UAS * mp * a / (ms * _positive(distance_pc, "distance_pc"))


def main_sequence_mass_msun(
    radius_rsun: ArrayLike, *, radius_exponent: float = 0.8
) -> FloatOrArray:
    r"""Stellar mass [M_sun] from :math:`R_\star/R_\odot = (M_\star/M_\odot)^p`.

    ``radius_exponent`` is p = 0.8; ``radius_rsun`` is :math:`R_\star` [R_sun], > 0.
    """
    r = _positive(radius_rsun, "radius_rsun")
    return r ** (1.0 / _positive_scalar(radius_exponent, "radius_exponent"))


def hz_semi_major_axis_au(
    star_mass_msun: ArrayLike, *, luminosity_exponent: float = 3.5
) -> FloatOrArray:
    r"""Habitable-zone semi-major axis [AU] at Earth-equivalent insolation.

    .. math:: a_{\rm HZ} = \sqrt{L_\star/L_\odot}\ {\rm AU} = (M_\star/M_\odot)^{q/2}\ {\rm AU}

    ``star_mass_msun`` is :math:`M_\star` [M_sun]; ``luminosity_exponent`` q of
    :math:`L \propto M^q`, default 3.5 (so :math:`a_{\rm HZ} \propto M^{1.75}`).
    """
    m = _positive(star_mass_msun, "star_mass_msun")
    return m ** (_positive_scalar(luminosity_exponent, "luminosity_exponent") / 2.0)


def hz_reflex_amplitude_uas(
    radius_rsun: ArrayLike, distance_pc: ArrayLike, *, planet_mass_mearth: ArrayLike = 1.0,
    luminosity_exponent: float = 3.5, radius_exponent: float = 0.8,
) -> FloatOrArray:
    r"""Reflex amplitude of a planet at :math:`a_{\rm HZ}` of a main-sequence star (Eq. alpha_hz).

    .. math:: \alpha_{\rm HZ} = 3\,\frac{M_p}{M_\oplus}\,\frac{1\,{\rm pc}}{D}
              \left(\frac{R_\star}{R_\odot}\right)^{(q/2 - 1)/p}\ \mu{\rm as}

    With q = 3.5, p = 0.8 the exponent is 0.75/0.8 = 0.9375 exactly; the paper rounds
    it to 0.94.  The Sun at 10 pc gives 0.3 µas for an Earth mass.

    Parameters
    ----------
    radius_rsun, distance_pc : array_like
        :math:`R_\star` [R_sun] and :math:`D` [pc], > 0.
    planet_mass_mearth : array_like, default 1
        :math:`M_p` [M_earth].
    luminosity_exponent, radius_exponent : float, default 3.5, 0.8
        q in :math:`L \propto M^q` and p in :math:`R \propto M^p`.

    Returns
    -------
    float64 or ndarray
        α_HZ, the reflex amplitude [µas].
    """
    m = main_sequence_mass_msun(radius_rsun, radius_exponent=radius_exponent)
    a = hz_semi_major_axis_au(m, luminosity_exponent=luminosity_exponent)
    return reflex_amplitude_uas(planet_mass_mearth, a, m, distance_pc)


def spot_jitter_uas(
    spot_fraction: ArrayLike, radius_rsun: ArrayLike, distance_pc: ArrayLike, *,
    contrast: ArrayLike = GAIA_G_CONTRAST,
) -> FloatOrArray:
    r"""Maximum astrometric jitter of one equatorial spot (Morris et al. 2018 model).

    .. math:: \alpha_{\rm spot} \approx \frac{F_{\rm spot}}{F_\star}\frac{R_\star}{D}
              = C\left(\frac{R_{\rm spot}}{R_\star}\right)^2 \frac{R_\star/R_\odot}{D/1\,{\rm pc}}
              \,\frac{R_\odot}{1\,{\rm pc}}

    :math:`R_\odot/1\,{\rm pc}` is :data:`SOLAR_RADIUS_AT_1PC_UAS`, computed from
    :data:`SOLAR_RADIUS_M` and :data:`PARSEC_M`; it evaluates to ≈ 4650.5 µas (paper: 4650).
    The approximation is good to < 6 % for spot fractions up to 0.3.

    Parameters
    ----------
    spot_fraction : array_like
        :math:`R_{\rm spot}/R_\star`, in (0, 1).
    radius_rsun, distance_pc : array_like
        :math:`R_\star` [R_sun] and :math:`D` [pc], > 0.
    contrast : array_like, default 0.7
        Spot contrast C in (0, 1] (0.7: Gaia G band).

    Returns
    -------
    float64 or ndarray
        α_spot, the jitter amplitude [µas].
    """
    f = _fraction(spot_fraction, "spot_fraction")
    r = _positive(radius_rsun, "radius_rsun")
    d = _positive(distance_pc, "distance_pc")
    c = _fraction(contrast, "contrast", closed_right=True)
    return c * f**2 * r / d * SOLAR_RADIUS_AT_1PC_UAS


def spot_fraction_for_amplitude(
    amplitude_uas: ArrayLike, radius_rsun: ArrayLike, distance_pc: ArrayLike, *,
    contrast: ArrayLike = GAIA_G_CONTRAST,
) -> FloatOrArray:
    r"""Spot radius fraction whose jitter equals ``amplitude_uas`` [µas].

    It inverts :func:`spot_jitter_uas`:

    .. math:: \frac{R_{\rm spot}}{R_\star} = \sqrt{\frac{\alpha\,(D/1\,{\rm pc})}
              {C\,(R_\star/R_\odot)\,(R_\odot/1\,{\rm pc})}}

    Other arguments as in :func:`spot_jitter_uas`.  Use it for an instrument-precision
    curve; results ≥ 1 are returned as they are (no spot reaches that amplitude).
    """
    amp = _positive(amplitude_uas, "amplitude_uas")
    r = _positive(radius_rsun, "radius_rsun")
    d = _positive(distance_pc, "distance_pc")
    c = _fraction(contrast, "contrast", closed_right=True)
    return np.sqrt(amp * d / (c * r * SOLAR_RADIUS_AT_1PC_UAS))


def threshold_spot_fraction(
    radius_rsun: ArrayLike, *, planet_mass_mearth: ArrayLike = 1.0,
    contrast: ArrayLike = GAIA_G_CONTRAST,
    luminosity_exponent: float = 3.5, radius_exponent: float = 0.8,
) -> FloatOrArray:
    r"""Spot radius fraction at which single-spot jitter equals :math:`\alpha_{\rm HZ}`.

    Setting :math:`\alpha_{\rm spot} = \alpha_{\rm HZ}`, the distance cancels (k = (q/2-1)/p):

    .. math:: \frac{R_{\rm spot}}{R_\star} = \sqrt{\frac{3\,M_p/M_\oplus}{C\,(R_\odot/1\,{\rm pc})}}
              \left(\frac{R_\star}{R_\odot}\right)^{(k - 1)/2}

    ≈ 0.0304 for a Sun-like star (the paper's "3 % R_star", ≈ 0.1 % of the disc).
    Arguments as in :func:`hz_reflex_amplitude_uas` and :func:`spot_jitter_uas`.
    """
    r = _positive(radius_rsun, "radius_rsun")
    mp = _positive(planet_mass_mearth, "planet_mass_mearth")
    c = _fraction(contrast, "contrast", closed_right=True)
    q = _positive_scalar(luminosity_exponent, "luminosity_exponent")
    k = (q / 2.0 - 1.0) / _positive_scalar(radius_exponent, "radius_exponent")
    return np.sqrt(REFLEX_UAS * mp / (c * SOLAR_RADIUS_AT_1PC_UAS)) * r ** ((k - 1.0) / 2.0)


def jitter_grid_uas(
    spot_fraction: ArrayLike, radius_rsun: ArrayLike, distance_pc: float = 10.0, *,
    contrast: float = GAIA_G_CONTRAST,
) -> FloatArray:
    """Single-spot jitter [µas] on the grid 1-D ``spot_fraction`` × 1-D ``radius_rsun`` [R_sun].

    Returns shape ``(len(spot_fraction), len(radius_rsun))``: rows follow the spot radius
    (y), columns the stellar radius (x), ready for ``pcolormesh(radius, spot, grid)``.
    ``distance_pc`` is a scalar, default 10 pc; otherwise as :func:`spot_jitter_uas`.
    """
    f = _fraction(spot_fraction, "spot_fraction")
    r = _positive(radius_rsun, "radius_rsun")
    for arr, name in ((f, "spot_fraction"), (r, "radius_rsun")):
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"expected {name} to be a non-empty 1-D array; got shape {arr.shape}")
    d = _positive_scalar(distance_pc, "distance_pc")
    return np.asarray(spot_jitter_uas(f[:, None], r[None, :], d, contrast=contrast))


def hz_period_yr(
    radius_rsun: ArrayLike, *, luminosity_exponent: float = 3.5, radius_exponent: float = 0.8,
) -> FloatOrArray:
    r"""Orbital period [yr] of the HZ planet of a main-sequence star.

    By Kepler III, with :math:`M_p \ll M_\star`:

    .. math:: P = \frac{(a_{\rm HZ}/{\rm AU})^{3/2}}{(M_\star/M_\odot)^{1/2}}\ {\rm yr}
              = \left(\frac{R_\star}{R_\odot}\right)^{(3q/4 - 1/2)/p}\ {\rm yr}

    Exponent 2.65625 with the defaults; arguments as in :func:`hz_reflex_amplitude_uas`.
    """
    m = main_sequence_mass_msun(radius_rsun, radius_exponent=radius_exponent)
    a = hz_semi_major_axis_au(m, luminosity_exponent=luminosity_exponent)
    return a**1.5 / np.sqrt(m)
