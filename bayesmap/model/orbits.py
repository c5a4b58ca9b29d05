r"""Keplerian orbits of the star's photocentre, marginalised with the map: planets in the jitter.

A planet of period P and eccentricity e moves the photocentre on a Keplerian ellipse
(``shared/CONVENTIONS.md``, "Planets").  With the mean anomaly
:math:`M(t) = M_0 + 2\pi(t - t_\mathrm{ref})/P` and the eccentric anomaly E of Kepler's
equation :math:`E - e\sin E = M`, write :math:`X_K = \cos E - e` and
:math:`Y_K = \sqrt{1 - e^2}\sin E`.  The Thiele–Innes constants A, B, F, G (mas, as in Gaia
DR3's non-single-star tables) add

.. math:: \Delta\alpha^*_\mathrm{orb} = B X_K + G Y_K,\qquad
          \Delta\delta_\mathrm{orb} = A X_K + F Y_K

to the celestial offsets, so a sky-frame row with weights (p_x, p_y) on (X'', Y'') =
(−Δα*, Δδ) gains :math:`-p_x\Delta\alpha^* + p_y\Delta\delta`; on an along-scan row,
(p_x, p_y) = (−sin ψ, cos ψ), that is :math:`\Delta\alpha^*\sin\psi + \Delta\delta\cos\psi`.

The orbit is linear in (A, B, F, G) once (P, e, M₀) are fixed, so :class:`KeplerOrbit` is a
:class:`~bayesmap.model.components.LinearComponent`: its four columns depend on the sampled
``orbital_period`` (days), ``eccentricity`` and ``mean_anomaly`` (radians at t_ref), and the
Thiele–Innes constants are marginalised with the map and the nuisances under a Gaussian
prior N(0, s²) each (``thiele_innes_sd``, mas).  The evidence stays exact; the columns cost
O(N) per walker (one Kepler solve per epoch) and augment the Gram by four columns
(:mod:`bayesmap.model.engine`).

Priors (the defaults, each replaceable by the user's):

* ``orbital_period``: log-uniform on [max(2 × the smallest spacing between epochs,
  span/1000), 2 × span], the periods the data sample (:meth:`KeplerOrbit.for_times`);
* ``eccentricity``: uniform on [0, 0.95] (e ≥ 1 is outside the domain);
* ``mean_anomaly``: uniform on the circle.

A Gaussian prior on (A, B, F, G) is not an isotropic orientation with a chosen mass
prior: it implies p(a₀, cos i) ∝ a₀³ (1 − cos²i) exp[−a₀²(1 + cos²i)/2s²]
(:func:`implied_log_prior`, derived there), which favours edge-on orbits.
:func:`campbell` turns each conditional draw into (a₀, i_orb, Ω_orb, ω), :func:`planet_mass`
solves the mass function for the planet's mass, and :func:`isotropic_weights` reweights
the draws to an isotropic orientation with a log-uniform mass.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.model.components import LinearComponent, register_component
from bayesmap.model.distributions import LogUniform, Uniform
from bayesmap.model.parameters import Parameter
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["KeplerOrbit", "OrbitModes", "astrometric_mass_function", "campbell",
           "eccentric_anomaly", "implied_log_prior",
           "isotropic_weights", "orbit_modes", "orbit_offsets", "orbit_periodogram", "orbit_rv",
           "planet_mass", "rv_mass_function", "rv_semi_amplitude", "solve_mass_function",
           "thiele_innes", "true_anomaly_terms"]

#: The astronomical unit (m), the day (s) and the Sun's GM (m³ s⁻², IAU 2015 nominal).
AU = 1.495978707e11
DAY = 86400.0
GM_SUN = 1.3271244e20

#: Newton steps of :func:`eccentric_anomaly` at most (each at least doubles the correct digits
#: near the root from the starting point used; it stops once every step is below 1e-15 rad,
#: after 4-6 steps for e < 0.9; 30 is a bound never reached for e < 0.99)
_NEWTON_STEPS = 30
ECCENTRICITY_MAX = 0.95

_PERIOD = Parameter("orbital_period", LogUniform(1.0, 1e4), (0.0, np.inf), r"$P_\mathrm{orb}$",
                    "orbital period P_orb [d]", open_bounds=(True, False))
_ECC = Parameter("eccentricity", Uniform(0.0, ECCENTRICITY_MAX), (0.0, 1.0), r"$e$",
                 "orbital eccentricity e", open_bounds=(False, True))
_ANOMALY = Parameter("mean_anomaly", Uniform(0.0, 2 * np.pi), (0.0, 2 * np.pi), r"$M_0$",
                     "mean anomaly M₀ at the reference epoch [rad]", open_bounds=(False, True),
                     periodic=True)


def eccentric_anomaly(mean_anomaly: ArrayLike, eccentricity: ArrayLike) -> FloatArray:
    """E solving Kepler's equation E − e sin E = M, elementwise (broadcast), for 0 ≤ e < 1.

    Newton's method from Danby's start E₀ = M + 0.85 e sgn(M) on M reduced to [−π, π],
    until every step is below 1e-15 rad; the result is E for the reduced M plus the removed
    whole turns.  Accurate to ~1e-15 rad for e < 0.99 (tested against a
    bisection to rounding).
    """
    M = np.asarray(mean_anomaly, dtype=float)
    e = np.asarray(eccentricity, dtype=float)
    e = np.where((e >= 0) & (e < 1), e, np.nan)  # not an ellipse: NaN, never a wrong E
    turns = np.round(M / (2 * np.pi))
    m = M - 2 * np.pi * turns  # [−π, π]
    E = m + 0.85 * e * np.sign(np.where(m == 0, 1.0, m))  # Danby (1987)'s starting value
    for _ in range(_NEWTON_STEPS):
        step = (E - e * np.sin(E) - m) / (1.0 - e * np.cos(E))
        E = E - step
        finite = np.abs(step[np.isfinite(step)])
        if not np.max(finite, initial=0.0) > 1e-15:  # quadratic: the next is ~1e-30
            break
    return E + 2 * np.pi * turns


_ORBIT_KEYS = ("orbital_period", "eccentricity", "mean_anomaly", "thiele_innes")


def orbit_offsets(times: ArrayLike, orbit: Mapping[str, Any], reference_epoch: float = 0.0
                  ) -> tuple[FloatArray, FloatArray]:
    """(Δα*, Δδ) of the photocentre at ``times`` (mas, the Thiele–Innes constants' unit) on
    the orbit ``{"orbital_period": d, "eccentricity": e, "mean_anomaly": rad,
    "thiele_innes": (A, B, F, G)}``: what :class:`KeplerOrbit`'s columns times (A, B, F, G)
    give, for simulations."""
    if not isinstance(orbit, Mapping):
        raise TypeError(f"expected an orbit as a dict with the keys {list(_ORBIT_KEYS)}; got "
                        f"{type(orbit).__name__}")
    missing = [k for k in _ORBIT_KEYS if k not in orbit]
    extra = sorted(set(orbit) - set(_ORBIT_KEYS))
    if missing or extra:
        raise ValueError(f"expected an orbit with the keys {list(_ORBIT_KEYS)}; got "
                         f"{sorted(orbit)} (missing {missing}, unknown {extra})")
    try:
        P, e, M0 = (_validate.finite_scalar(orbit[k], k) for k in _ORBIT_KEYS[:3])
        ti = np.asarray(orbit["thiele_innes"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"expected numbers for {list(_ORBIT_KEYS[:3])} and 4 Thiele–Innes "
                         f"constants (A, B, F, G); got {dict(orbit)!r} ({exc})") from None
    if not (np.isfinite(P) and P > 0):
        raise ValueError(f"expected orbital_period > 0 (days); got {P}")
    if not 0.0 <= e < 1.0:
        raise ValueError(f"expected eccentricity in [0, 1); got {e}")
    if ti.shape != (4,) or not np.all(np.isfinite(ti)) or not np.isfinite(M0):
        raise ValueError(f"expected a finite mean_anomaly and 4 finite Thiele–Innes constants "
                         f"(A, B, F, G); got {M0}, {orbit['thiele_innes']!r}")
    t = np.asarray(times, dtype=float)
    E = eccentric_anomaly(M0 + 2 * np.pi * (t - reference_epoch) / P, e)
    XK, YK = np.cos(E) - e, np.sqrt(1.0 - e**2) * np.sin(E)
    A, B, F, G = ti
    return B * XK + G * YK, A * XK + F * YK


_RV_ORBIT_KEYS = ("orbital_period", "eccentricity", "mean_anomaly", "semi_amplitude",
                  "periastron")


def true_anomaly_terms(E: FloatArray, e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(cos ν, sin ν) of the true anomaly from the eccentric anomaly E and the eccentricity e."""
    d = 1.0 - e * np.cos(E)
    return (np.cos(E) - e) / d, np.sqrt(1.0 - e**2) * np.sin(E) / d


def orbit_rv(times: ArrayLike, orbit: Mapping[str, Any], reference_epoch: float = 0.0
             ) -> FloatArray:
    """The star's RV (m/s, positive receding) on the orbit ``{"orbital_period": d,
    "eccentricity": e, "mean_anomaly": rad, "semi_amplitude": K (m/s), "periastron": ω (rad)}``:
    K[cos(ν + ω) + e cos ω] (``shared/CONVENTIONS.md``, "Planets"), for simulations.

    Parameters
    ----------
    times : array_like
        Epochs (days, on the data's time scale).
    orbit : dict
        The keys ``orbital_period`` (days, > 0), ``eccentricity`` (in [0, 1)),
        ``mean_anomaly`` (rad, at ``reference_epoch``), ``semi_amplitude`` (K, m/s, ≥ 0)
        and ``periastron`` (ω, rad: the star's, as in the Thiele–Innes constants).
    reference_epoch : float
        The epoch t_ref of the mean anomaly (days).

    Returns
    -------
    ndarray
        The RV at each epoch (m/s, positive receding).
    """
    if not isinstance(orbit, Mapping):
        raise TypeError(f"expected an RV orbit as a dict with the keys {list(_RV_ORBIT_KEYS)}; "
                        f"got {type(orbit).__name__}")
    missing = [k for k in _RV_ORBIT_KEYS if k not in orbit]
    extra = sorted(set(orbit) - set(_RV_ORBIT_KEYS) - {"thiele_innes"})
    if missing or extra:
        raise ValueError(f"expected an RV orbit with the keys {list(_RV_ORBIT_KEYS)}; got "
                         f"{sorted(orbit)} (missing {missing}, unknown {extra})")
    P, e, M0, K, w = (_validate.finite_scalar(orbit[k], k) for k in _RV_ORBIT_KEYS)
    if not P > 0 or not 0.0 <= e < 1.0 or K < 0:
        raise ValueError("expected orbital_period > 0 (days), eccentricity in [0, 1) and "
                         f"semi_amplitude >= 0 (m/s); got {P}, {e}, {K}")
    t = np.asarray(times, dtype=float)
    E = eccentric_anomaly(M0 + 2 * np.pi * (t - reference_epoch) / P, e)
    cn, sn = true_anomaly_terms(E, np.asarray(e))
    return np.asarray(K * (np.cos(w) * (cn + e) - np.sin(w) * sn))


def thiele_innes(a0: ArrayLike, inclination: ArrayLike, node: ArrayLike, periastron: ArrayLike
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(A, B, F, G) from the Campbell elements (a₀, i_orb, Ω_orb, ω), as in the conventions."""
    a, i, W, w = (np.asarray(v, dtype=float) for v in (a0, inclination, node, periastron))
    ci = np.cos(i)
    A = a * (np.cos(w) * np.cos(W) - np.sin(w) * np.sin(W) * ci)
    B = a * (np.cos(w) * np.sin(W) + np.sin(w) * np.cos(W) * ci)
    F = -a * (np.sin(w) * np.cos(W) + np.cos(w) * np.sin(W) * ci)
    G = -a * (np.sin(w) * np.sin(W) - np.cos(w) * np.cos(W) * ci)
    return A, B, F, G


def campbell(A: ArrayLike, B: ArrayLike, F: ArrayLike, G: ArrayLike
             ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(a₀, i_orb, Ω_orb, ω) from the Thiele–Innes constants: the inverse of :func:`thiele_innes`.

    From the conventions' formulas, A + G = a₀(1 + cos i) cos(ω + Ω),
    B − F = a₀(1 + cos i) sin(ω + Ω), A − G = a₀(1 − cos i) cos(ω − Ω) and
    B + F = −a₀(1 − cos i) sin(ω − Ω); so ω + Ω = atan2(B − F, A + G) and
    ω − Ω = atan2(−B − F, A − G).  The invariants k = (A² + B² + F² + G²)/2 = a₀²(1 + cos²i)/2
    and j = AG − BF = a₀² cos i give a₀² = k + √(k² − j²) and cos i = j / a₀².
    Ω_orb is put in [0, π) with ω shifted by π alongside, the pair astrometry cannot tell
    from (ω + π, Ω + π); i_orb in [0, π].
    """
    A, B, F, G = (np.asarray(v, dtype=float) for v in (A, B, F, G))
    k = 0.5 * (A**2 + B**2 + F**2 + G**2)
    j = A * G - B * F
    a2 = k + np.sqrt(np.clip(k**2 - j**2, 0.0, None))
    a0 = np.sqrt(a2)
    with np.errstate(invalid="ignore", divide="ignore"):
        inc = np.arccos(np.clip(np.where(a2 > 0, j / a2, 1.0), -1.0, 1.0))
    plus = np.arctan2(B - F, A + G)    # ω + Ω
    minus = np.arctan2(-B - F, A - G)  # ω − Ω
    node = 0.5 * (plus - minus)
    peri = 0.5 * (plus + minus)
    # (ω, Ω) and (ω + π, Ω + π) give the same constants: Ω in [0, π)
    shift = np.floor(node / np.pi)
    node = node - np.pi * shift
    peri = np.mod(peri - np.pi * shift, 2 * np.pi)
    return a0, inc, node, peri


def solve_mass_function(f: ArrayLike, stellar_mass: ArrayLike) -> FloatArray:
    """The one positive root m of m³ = f(M★ + m)² (M☉): the companion's mass from a mass
    function f (M☉), by Newton's method from above (m₀ = f^{1/3} M★^{2/3} + f, an upper bound;
    the cubic less the square is increasing in m there), to rounding.

    Parameters
    ----------
    f : array_like
        The mass function (M☉): astrometric, (a₀/ϖ)³/P_yr², or spectroscopic divided by
        sin³ i.
    stellar_mass : array_like
        M★ (M☉); broadcast with ``f``.

    Returns
    -------
    ndarray
        The companion's mass m (M☉); NaN where f or M★ is not positive and finite.
    """
    f, Ms = np.broadcast_arrays(np.asarray(f, dtype=float), np.asarray(stellar_mass, dtype=float))
    ok = np.isfinite(f) & (f >= 0) & (Ms > 0) & np.isfinite(Ms)
    f = np.where(ok, f, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.cbrt(f) * np.cbrt(Ms) ** 2 + f  # ≥ the root: m³ = f (M + m)² ≤ ...
        for _ in range(60):
            g = m**3 - f * (Ms + m) ** 2
            gp = 3 * m**2 - 2 * f * (Ms + m)
            m = m - np.where(gp > 0, g / gp, 0.0)
    return np.where(ok, m, np.nan)


def planet_mass(a0_mas: ArrayLike, parallax_mas: ArrayLike, period_days: ArrayLike,
                stellar_mass: ArrayLike) -> FloatArray:
    """The companion's mass (M☉) from the photocentre orbit of a dark companion.

    (a₀/ϖ)³ / P_yr² = m³/(M★ + m)² (AU, years, M☉), solved as it stands: the left
    side f is the mass function, and m its one positive root (:func:`solve_mass_function`).
    The year is the one in which that holds, 2π/√(GM☉/AU³) (365.2569 d, the Gaussian year):
    f = 4π² a₀³/(GM☉ P²) in SI, with the constants of :func:`rv_mass_function`, so that the
    two channels' masses agree (a Julian year would put them 1.3e-5 apart).
    NaN where ϖ ≤ 0 or M★ ≤ 0.
    """
    a0, plx, P, Ms = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                           for v in (a0_mas, parallax_mas, period_days,
                                                     stellar_mass)))
    ok = (plx > 0) & (Ms > 0) & (P > 0) & (a0 >= 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(ok, astrometric_mass_function(a0, plx, P), np.nan)
    return solve_mass_function(f, Ms)


def astrometric_mass_function(a0_mas: ArrayLike, parallax_mas: ArrayLike, period_days: ArrayLike
                              ) -> FloatArray:
    """f = 4π² (a₀/ϖ AU)³/(GM☉ P²) (M☉): (a₀/ϖ)³/P_yr² with the year in which Kepler's third
    law holds for the constants of :func:`rv_mass_function`."""
    a0, plx, P = (np.asarray(v, dtype=float) for v in (a0_mas, parallax_mas, period_days))
    return np.asarray(4 * np.pi**2 * (a0 / plx * AU) ** 3 / (GM_SUN * (P * DAY) ** 2))


def rv_mass_function(semi_amplitude: ArrayLike, period_days: ArrayLike, eccentricity: ArrayLike
                     ) -> FloatArray:
    """The spectroscopic mass function f = P K³ (1 − e²)^{3/2} / (2π G M☉) (M☉), with K in m/s
    and P in days: f = (m sin i)³/(M★ + m)².

    Parameters
    ----------
    semi_amplitude : array_like
        The semi-amplitude K (m/s).
    period_days : array_like
        The orbital period P (days).
    eccentricity : array_like
        The eccentricity e, in [0, 1).

    Returns
    -------
    ndarray
        The mass function f (M☉); :func:`solve_mass_function` of it is m sin i with
        sin i = 1 (a minimum mass), of f / sin³ i the true mass.
    """
    K, P, e = (np.asarray(v, dtype=float) for v in (semi_amplitude, period_days, eccentricity))
    with np.errstate(invalid="ignore"):
        return P * DAY * K**3 * (1.0 - e**2) ** 1.5 / (2 * np.pi * GM_SUN)


def rv_semi_amplitude(a0_mas: ArrayLike, inclination: ArrayLike, parallax_mas: ArrayLike,
                      period_days: ArrayLike, eccentricity: ArrayLike) -> FloatArray:
    """The star's RV semi-amplitude K (m/s) that a photocentre orbit of a dark companion
    implies: K = 2π a₀ sin i / (P √(1 − e²)), a₀ = a₀_mas/ϖ AU.

    Parameters
    ----------
    a0_mas : array_like
        The photocentre's semi-major axis a₀ (mas).
    inclination : array_like
        The orbital inclination i_orb (rad).
    parallax_mas : array_like
        The parallax ϖ (mas); K is NaN where it is not positive.
    period_days : array_like
        The orbital period P (days).
    eccentricity : array_like
        The eccentricity e, in [0, 1).

    Returns
    -------
    ndarray
        The semi-amplitude K (m/s).
    """
    a0, inc, plx, P, e = (np.asarray(v, dtype=float) for v in
                          (a0_mas, inclination, parallax_mas, period_days, eccentricity))
    with np.errstate(invalid="ignore", divide="ignore"):
        a_m = np.where(plx > 0, a0 / plx, np.nan) * AU
        return 2 * np.pi * a_m * np.sin(inc) / (P * DAY * np.sqrt(1.0 - e**2))


def implied_log_prior(a0: ArrayLike, cos_i: ArrayLike, sd: float) -> FloatArray:
    r"""log p(a₀, cos i) (up to a constant; uniform in ω and Ω) implied by independent
    N(0, sd²) priors on the Thiele–Innes constants.

    With r± = a₀(1 ± cos i) and φ± = ω ± Ω, (A + G, B − F) = r₊(cos φ₊, sin φ₊) and
    (A − G, −B − F) = r₋(cos φ₋, sin φ₋), so dA dB dF dG ∝ r₊ r₋ dr₊ dr₋ dφ₊ dφ₋ and, with
    ∂(r₊, r₋)/∂(a₀, cos i) = 2a₀ and ∂(φ₊, φ₋)/∂(ω, Ω) = 2,
    :math:`dA\,dB\,dF\,dG \propto a_0^3(1 - \cos^2 i)\,da_0\,d\!\cos i\,d\omega\,d\Omega`.
    With A² + B² + F² + G² = a₀²(1 + cos²i):
    :math:`p \propto a_0^3 (1 - \cos^2 i)\exp[-a_0^2(1 + \cos^2 i)/2s^2]`: edge-on orbits are
    favoured, and the orientation is coupled to the size (not isotropic).
    """
    a, c = np.asarray(a0, dtype=float), np.asarray(cos_i, dtype=float)
    with np.errstate(divide="ignore"):
        return 3 * np.log(a) + np.log1p(-c**2) - a**2 * (1 + c**2) / (2 * sd**2)


def isotropic_weights(a0: ArrayLike, cos_i: ArrayLike, mass: ArrayLike, parallax: ArrayLike,
                      period_days: ArrayLike, stellar_mass: ArrayLike, sd: float,
                      mass_range: tuple[float, float]) -> FloatArray:
    r"""Importance weights (normalised to sum 1) that turn draws made under the Thiele–Innes
    Gaussian prior into draws under an isotropic orientation (uniform cos i, ω, Ω) with a
    log-uniform planet mass on ``mass_range`` (M☉).

    The target density in (a₀, cos i) is :math:`(1/m)\,\partial m/\partial a_0` on the range
    (zero outside), with m(a₀) of :func:`planet_mass`:
    :math:`\partial m/\partial a_0 = 3f(M_\star + m)^2 / [a_0(3m^2 - 2f(M_\star + m))]`,
    f = (a₀/ϖ)³/P_yr² (:func:`astrometric_mass_function`); the weight is that over
    :func:`implied_log_prior`'s density.
    """
    a, c, m, plx, P, Ms = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                                (a0, cos_i, mass, parallax, period_days,
                                                 stellar_mass)))
    lo, hi = (float(v) for v in mass_range)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        f = astrometric_mass_function(a, plx, P)
        dm_da = 3 * f * (Ms + m) ** 2 / (a * (3 * m**2 - 2 * f * (Ms + m)))
        log_w = np.log(dm_da / m) - implied_log_prior(a, c, sd)
    inside = (m >= lo) & (m <= hi) & np.isfinite(log_w)
    w = np.zeros(a.shape)
    if inside.any():
        w[inside] = np.exp(log_w[inside] - np.max(log_w[inside]))
        w /= w.sum()
    return w


def _with_suffix(p: Parameter, suffix: str, **changes: Any) -> Parameter:
    """``p`` for planet ``suffix`` (``""``: the first): name, argument and labels marked."""
    if not suffix:
        return replace(p, **changes)
    name, k = p.name + suffix, suffix.lstrip("_")
    label = p.label[:-1] + rf"\,({k})$" if p.label.endswith("$") else f"{p.label} ({k})"
    return replace(p, name=name, argument=name, label=label, text=f"{p.text} (planet {k})",
                   **changes)


@register_component
class KeplerOrbit(LinearComponent):
    """A Keplerian orbit of the star: its photocentre on the model's sky-frame astrometry,
    its reflex velocity on the RVs, or both.

    Parameters
    ----------
    index : int
        1 for the first planet (parameter names ``orbital_period``, ...), k for the k-th
        (``orbital_period_k``, ...).
    period_range : (float, float)
        The default log-uniform prior of ``orbital_period`` (days); :meth:`for_times` sets it
        from the data.
    thiele_innes_sd : float
        Prior sd of each Thiele–Innes constant (mas, the astrometry's unit).
    reference_epoch : float
        t_ref of the mean anomaly, on the data's time scale (Gaia: 0, J2017.5).
    stellar_mass : (float, float)
        Mean and sd (M☉) of the host's mass, a Gaussian truncated at 0, for the planet's
        mass (:func:`bayesmap.output.planets.planet_posterior`); it does not enter the fit.
    astrometry : bool
        Whether the orbit moves the sky-frame astrometry (the four Thiele–Innes columns).
    radial_velocity : bool
        Whether it moves the RV channels: K[cos(ν + ω) + e cos ω] =
        (K cos ω)(cos ν + e) − (K sin ω) sin ν, two more columns ``rv_k_cos``, ``rv_k_sin``
        (m/s) marginalised under N(0, ``semi_amplitude_sd``²) each, which makes K's prior a
        Rayleigh of scale ``semi_amplitude_sd`` and ω's uniform.
    semi_amplitude_sd : float
        That prior's sd (m/s).
    """

    kind = "kepler_orbit"
    frames = ("sky",)

    def __init__(self, index: int = 1, period_range: Sequence[float] = (1.0, 1e4),
                 thiele_innes_sd: float = 10.0, reference_epoch: float = 0.0,
                 stellar_mass: Sequence[float] = (1.0, 0.1), astrometry: bool = True,
                 radial_velocity: bool = False, semi_amplitude_sd: float = 100.0) -> None:
        self.index = int(index)
        if self.index < 1:
            raise ValueError(f"expected a planet index >= 1; got {index}")
        lo, hi = (float(v) for v in period_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"expected a period range 0 < lo < hi (days); got {period_range}")
        self.period_range = (lo, hi)
        self.thiele_innes_sd = float(thiele_innes_sd)
        if not (np.isfinite(self.thiele_innes_sd) and self.thiele_innes_sd > 0):
            raise ValueError(f"expected thiele_innes_sd > 0 (mas); got {thiele_innes_sd}")
        self.reference_epoch = float(reference_epoch)
        ms = tuple(float(v) for v in stellar_mass)
        if len(ms) != 2 or not all(np.isfinite(ms)) or ms[0] <= 0 or ms[1] <= 0:
            raise ValueError("expected stellar_mass as (mean, sd) in M☉, both > 0; "
                             f"got {tuple(stellar_mass)}")
        self.stellar_mass = ms
        suffix = "" if self.index == 1 else f"_{self.index}"
        self.suffix = suffix
        self.parameters = (_with_suffix(_PERIOD, suffix, prior=LogUniform(lo, hi)),
                           _with_suffix(_ECC, suffix), _with_suffix(_ANOMALY, suffix))
        self.astrometry, self.radial_velocity = bool(astrometry), bool(radial_velocity)
        if not (self.astrometry or self.radial_velocity):
            raise ValueError("expected an orbit on astrometry, on RVs or on both; got neither")
        self.semi_amplitude_sd = float(semi_amplitude_sd)
        if not (np.isfinite(self.semi_amplitude_sd) and self.semi_amplitude_sd > 0):
            raise ValueError(f"expected semi_amplitude_sd > 0 (m/s); got {semi_amplitude_sd}")
        self.names = (tuple(f"thiele_innes_{c}{suffix}" for c in "ABFG") if self.astrometry
                      else ()) + ((f"rv_k_cos{suffix}", f"rv_k_sin{suffix}")
                                  if self.radial_velocity else ())

    @classmethod
    def for_times(cls, times: ArrayLike, index: int = 1, **kwargs: Any) -> KeplerOrbit:
        """An orbit whose period prior spans what epochs at ``times`` sample: log-uniform on
        [max(2 × the smallest spacing, span/1000), 2 × span]."""
        t = np.unique(np.asarray(times, dtype=float))
        if t.size < 3:
            raise ValueError(f"expected at least 3 distinct epochs for an orbit; got {t.size}")
        span = float(t[-1] - t[0])
        lo = max(2.0 * float(np.min(np.diff(t))), span / 1000.0)
        return cls(index, (lo, 2.0 * span), **kwargs)

    def columns(self, times: FloatArray, channels: Sequence[str], args: Mapping[str, FloatArray],
                projection: FloatArray | None = None, frames: Sequence[str] | None = None,
                kinds: Sequence[str] | None = None) -> FloatArray:
        """The orbit's columns on every row, (K, N, n_columns), at the walkers' (P, e, M₀)."""
        if projection is None or frames is None or kinds is None:
            raise ValueError("expected the rows' sky-frame weights and kinds: a KeplerOrbit "
                             "needs the model's projection (it is given by SurfaceModel)")
        P = args[f"orbital_period{self.suffix}"][:, None]
        e = args[f"eccentricity{self.suffix}"][:, None]
        M0 = args[f"mean_anomaly{self.suffix}"][:, None]
        M = M0 + 2 * np.pi * (times[None, :] - self.reference_epoch) / P
        E = eccentric_anomaly(M, e)
        cols = []
        if self.astrometry:
            XK = np.cos(E) - e
            YK = np.sqrt(1.0 - e**2) * np.sin(E)
            on = np.asarray(frames) == "sky"
            px = np.where(on, projection[:, 0], 0.0)[None, :]
            py = np.where(on, projection[:, 1], 0.0)[None, :]
            # a row gains −p_x Δα* + p_y Δδ with Δα* = B X_K + G Y_K and Δδ = A X_K + F Y_K
            cols += [py * XK, -px * XK, py * YK, -px * YK]
        if self.radial_velocity:
            rv = (np.asarray(kinds) == "rv")[None, :]
            cn, sn = true_anomaly_terms(E, e)
            # K[cos(ν + ω) + e cos ω] = (K cos ω)(cos ν + e) − (K sin ω) sin ν
            cols += [np.where(rv, cn + e, 0.0), np.where(rv, -sn, 0.0)]
        return np.stack(cols, axis=-1)

    def sd(self, y: FloatArray) -> FloatArray:
        """Prior sd of each column's constant: mas (Thiele–Innes) and m/s (RV)."""
        return np.array([self.thiele_innes_sd] * (4 if self.astrometry else 0)
                        + [self.semi_amplitude_sd] * (2 if self.radial_velocity else 0))

    def support(self, args: Mapping[str, FloatArray]) -> Any:
        """Which walkers' ``args`` are a bound orbit: 0 ≤ e < 1 and P > 0, (K,) booleans."""
        e = args[f"eccentricity{self.suffix}"]
        return (e >= 0) & (e < 1) & (args[f"orbital_period{self.suffix}"] > 0)

    def config(self) -> dict[str, Any]:
        """The orbit's record for a run file (its constructor's arguments)."""
        return {"kind": self.kind, "index": self.index, "period_range": list(self.period_range),
                "thiele_innes_sd": self.thiele_innes_sd, "reference_epoch": self.reference_epoch,
                "stellar_mass": list(self.stellar_mass), "astrometry": self.astrometry,
                "radial_velocity": self.radial_velocity,
                "semi_amplitude_sd": self.semi_amplitude_sd}


def orbit_periodogram(model: Any, periods: ArrayLike, *, fixed: Mapping[str, float],
                      eccentricities: ArrayLike = (0.0, 0.2, 0.4, 0.6, 0.8),
                      mean_anomalies: int = 16, index: int = 1) -> dict[str, FloatArray]:
    r"""The evidence periodogram of planet ``index``: log Z on a grid of periods, the map, the
    nuisances and the Thiele–Innes constants marginalised, at the other parameters ``fixed``.

    For each period, log Z on the grid of ``eccentricities`` × ``mean_anomalies`` values of
    M₀ in [0, 2π) gives ``max`` (maximised over (e, M₀)) and ``marginal``
    (log of the mean of Z over that grid: the marginal under uniform priors on the grid,
    up to the grid's spacing); each grid point is one evidence evaluation, all of one period
    in one batch.  ``fixed`` holds every other argument of the model (β, λ, γ, κ, Ω, …,
    and the other planets' orbits).  Returns ``{"period", "max", "marginal",
    "best_eccentricity", "best_mean_anomaly"}``.
    """
    P = np.asarray(periods, dtype=float).ravel()
    if P.size == 0 or not np.all(np.isfinite(P) & (P > 0)):
        raise ValueError(f"expected positive, finite periods; got {np.asarray(periods)!r}")
    e = np.asarray(eccentricities, dtype=float).ravel()
    if e.size == 0 or not np.all((e >= 0) & (e < 1)):
        raise ValueError(f"expected eccentricities in [0, 1); got {e.tolist()}")
    M0 = np.linspace(0.0, 2 * np.pi, int(mean_anomalies), endpoint=False)
    suffix = "" if index == 1 else f"_{index}"
    ee, mm = (a.ravel() for a in np.meshgrid(e, M0, indexing="ij"))
    out = {k: np.empty(P.size) for k in ("max", "marginal", "best_eccentricity",
                                         "best_mean_anomaly")}
    for k, p in enumerate(P):
        logz = np.asarray(model.log_evidence(**fixed, **{
            f"orbital_period{suffix}": np.full(ee.size, p), f"eccentricity{suffix}": ee,
            f"mean_anomaly{suffix}": mm}))
        j = int(np.argmax(logz))
        top = logz[j]
        out["max"][k] = top
        out["marginal"][k] = top + np.log(np.mean(np.exp(logz - top)))
        out["best_eccentricity"][k], out["best_mean_anomaly"][k] = ee[j], mm[j]
    return {"period": P, **out}


@dataclass(frozen=True)
class OrbitModes:
    """The circular evidence periodogram of one planet and its leading modes.

    ``frequency`` (1/d) and ``log_evidence`` are the periodogram at e = 0;  ``modes`` holds
    one ``{"period", "eccentricity", "mean_anomaly", "log_evidence"}`` per peak, best first,
    each refined on a grid of (P, e, M₀) around its peak.
    """

    index: int
    frequency: FloatArray
    log_evidence: FloatArray
    modes: tuple[dict[str, float], ...]

    @property
    def peak_height(self) -> FloatArray:
        """Each mode's log Z above the periodogram's median (nats)."""
        floor = float(np.median(self.log_evidence))
        return np.array([m["log_evidence"] - floor for m in self.modes])


def _period_grid(times: FloatArray, lo: float, hi: float, oversample: float) -> FloatArray:
    """Frequencies from 1/hi to 1/lo spaced by 1/(oversample × span): a peak of width
    ~1/span is sampled ``oversample`` times."""
    span = float(np.ptp(times))
    step = 1.0 / (oversample * span)
    n = int(np.ceil((1.0 / lo - 1.0 / hi) / step)) + 1
    return np.linspace(1.0 / hi, 1.0 / lo, max(n, 2))


def orbit_log_evidence(model: Any, base: Mapping[str, Any], P: FloatArray, e: FloatArray,
                       M0: FloatArray, *, suffix: str = "", batch: int = 2048) -> FloatArray:
    """log Z at the orbit elements (P, e, M₀) of the planet with ``suffix``, the other
    arguments ``base``, in batches of ``batch`` evaluations; −inf where it is not finite."""
    parts = [np.asarray(model.log_evidence(**base, **{
        f"orbital_period{suffix}": P[k:k + batch], f"eccentricity{suffix}": e[k:k + batch],
        f"mean_anomaly{suffix}": M0[k:k + batch]}), dtype=float) for k in range(0, P.size, batch)]
    out = np.concatenate(parts)
    return np.where(np.isfinite(out), out, -np.inf)


def orbit_modes(model: Any, fixed: Mapping[str, Any], *, index: int = 1,
                period_range: Sequence[float] | None = None, n_modes: int = 4,
                oversample: float = 5.0,
                eccentricities: ArrayLike = (0.0, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9),
                mean_anomalies: int = 24, batch: int = 2048) -> OrbitModes:
    r"""Where planet ``index``'s period may be: the circular evidence periodogram and its peaks.

    At e = 0 the orbit's two column pairs are cos M and sin M, whose span does not depend
    on M₀, and the Thiele–Innes prior is invariant under the rotation that M₀ applies to
    (A, F) and (B, G); so the evidence of a circular orbit depends on the period alone, and
    the periodogram costs one evaluation per frequency, evaluated in batches.  The grid is
    uniform in frequency, spaced by 1/(``oversample`` × the data's span) between the ends of
    ``period_range`` (default: the orbit's prior range).  The ``n_modes`` highest local
    maxima, at least three grid steps apart, are each refined on 7 periods within one step
    × ``eccentricities`` × ``mean_anomalies`` values of M₀; an eccentric orbit's evidence
    peaks at its period in the circular periodogram too, as the fundamental carries most
    of its power for e ≲ 0.8.

    ``fixed`` holds every other argument of the model (β, λ, γ, κ, Ω, the other planets'
    orbits, ...); the planet's own ``eccentricity`` or ``mean_anomaly``, if in ``fixed``,
    are kept at that value instead of being searched.
    """
    orbit = next((c for c in getattr(model, "components", ())
                  if isinstance(c, KeplerOrbit) and c.index == int(index)), None)
    if orbit is None:
        raise ValueError(f"expected a model with planet {index}; it has none")
    s = orbit.suffix
    lo, hi = orbit.period_range if period_range is None else (float(v) for v in period_range)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"expected a period range 0 < lo < hi (days); got {(lo, hi)}")
    if oversample <= 0 or int(n_modes) < 1:
        raise ValueError(f"expected oversample > 0 and n_modes >= 1; got {oversample}, {n_modes}")
    base = {k: v for k, v in fixed.items()
            if k not in (f"orbital_period{s}", f"eccentricity{s}", f"mean_anomaly{s}")}
    e_fixed = fixed.get(f"eccentricity{s}")
    m_fixed = fixed.get(f"mean_anomaly{s}")
    times = np.concatenate([c.times for c in model.channels])
    freq = _period_grid(times, lo, hi, oversample)

    def logz(P: FloatArray, e: FloatArray, M0: FloatArray) -> FloatArray:
        return orbit_log_evidence(model, base, P, e, M0, suffix=s, batch=batch)

    e0 = 0.0 if e_fixed is None else float(np.ravel(e_fixed)[0])
    m0 = 0.0 if m_fixed is None else float(np.ravel(m_fixed)[0])
    curve = logz(1.0 / freq, np.full(freq.size, e0), np.full(freq.size, m0))
    inner = np.r_[False, (curve[1:-1] >= curve[:-2]) & (curve[1:-1] >= curve[2:]), False]
    inner[0] = curve[0] >= curve[1]
    inner[-1] = curve[-1] >= curve[-2]
    peaks: list[int] = []
    for j in np.flatnonzero(inner)[np.argsort(-curve[inner])]:
        if all(abs(int(j) - k) >= 3 for k in peaks):
            peaks.append(int(j))
        if len(peaks) == int(n_modes):
            break
    ee = (np.asarray(eccentricities, dtype=float).ravel() if e_fixed is None else np.array([e0]))
    if ee.size == 0 or not np.all((ee >= 0) & (ee < 1)):
        raise ValueError(f"expected eccentricities in [0, 1); got {ee.tolist()}")
    mm = (np.linspace(0.0, 2 * np.pi, int(mean_anomalies), endpoint=False) if m_fixed is None
          else np.array([m0]))
    step = freq[1] - freq[0]
    modes = []
    for j in peaks:
        f = np.clip(freq[j] + step * np.linspace(-1.0, 1.0, 7), 1.0 / hi, 1.0 / lo)
        F, E, M = (a.ravel() for a in np.meshgrid(f, ee, mm, indexing="ij"))
        z = logz(1.0 / F, E, M)
        k = int(np.argmax(z))
        modes.append({"period": float(1.0 / F[k]), "eccentricity": float(E[k]),
                      "mean_anomaly": float(M[k]), "log_evidence": float(z[k])})
    modes.sort(key=lambda m: -m["log_evidence"])
    return OrbitModes(int(index), freq, curve, tuple(modes))
