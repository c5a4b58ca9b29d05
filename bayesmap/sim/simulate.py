r"""Simulated surfaces: circular spots and random GMRF maps.

A spot is a spherical cap of angular radius :math:`\alpha = \arcsin(r)`, where *r* is
the radius as a fraction of :math:`R_\star` (the radius of the spot's disc seen face-on).
Its zonal Legendre expansion is exact,

.. math::

    \int_{\rm cap} Y_l^0\,d\Omega = 2\pi\sqrt{\tfrac{2l+1}{4\pi}}\;
    \frac{P_{l-1}(\cos\alpha) - P_{l+1}(\cos\alpha)}{2l+1}\quad(l\ge1),\qquad
    2\pi\sqrt{\tfrac{1}{4\pi}}\,(1-\cos\alpha)\quad(l=0),

and the addition theorem moves it to the spot's centre **n₀**:
:math:`a_{lm} = c_l\sqrt{4\pi/(2l+1)}\,R_{lm}(\mathbf n_0)`.

**Taper.** Truncating a sharp cap at degree L rings (Gibbs).  ``smoothing = s`` (radians)
multiplies degree l by :math:`\exp(-l(l+1)s^2/2)`, the heat kernel on the sphere, i.e.
a Gaussian blur of angular width ≈ s.  The l = 0 term is untouched, so the spot's
integrated deficit, contrast × area, is preserved exactly; the blur spreads that
deficit over a wider, shallower patch and widens the edge by ≈ s.  For a spot that L
resolves, the central contrast drops.  For a spot near the resolution limit the plain
truncation rings (its minimum sits on a ring around the centre, e.g. L = 20, r = 0.3),
and a small taper can *raise* the central deficit by removing that ringing.  With
``s = 0`` (the default) the expansion is the plain truncation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.data.channels import (
    AlongScanData,
    AstrometricData,
    PhotometricData,
    RadialVelocityData,
)
from bayesmap.forward.design import design_matrix
from bayesmap.model.priors import DEFAULT_MEAN_VARIANCE, prior_variance
from bayesmap.sphere.harmonics import basis, degree_of, legendre
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.sphere.kernels import nonnegative_profile
from bayesmap.util import seeds as _random
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = [
    "PHOTOCENTRE_MODES",
    "cap_profile",
    "gaia_scan_law",
    "gmrf",
    "observe",
    "observe_along_scan",
    "spot",
    "spots",
]


def cap_profile(L: int, radius: float) -> FloatArray:
    """Zonal coefficients ∫_cap Y_l^0 dΩ, l = 0..L, of a spherical cap.

    The cap has sin(angular radius) = ``radius``.
    """
    L = _validate.degree(L)
    r = float(radius)
    if not np.isfinite(r) or not 0.0 < r < 1.0:
        raise ValueError(f"expected spot radius as a fraction of R_star in (0, 1); got {radius}")
    x = np.sqrt(1.0 - r * r)  # cos(alpha)
    l = np.arange(L + 2)
    Pbar = legendre(L + 1, x)[l * (l + 1) // 2]  # P̄_l0 = N_l P_l
    N = np.sqrt((2 * l + 1) / (4 * np.pi))
    P = Pbar / N
    out = np.empty(L + 1)
    out[0] = 2 * np.pi * N[0] * (1.0 - x)
    ll = np.arange(1, L + 1)
    out[1:] = 2 * np.pi * N[ll] * (P[ll - 1] - P[ll + 1]) / (2 * ll + 1)
    return out


def spots(L: int, radius: ArrayLike, lat: ArrayLike, lon: ArrayLike, *, contrast: ArrayLike = 0.7,
          smoothing: float = 0.0, background: float = 1.0) -> FloatArray:
    """Real coefficients of a star of intensity ``background`` with dark circular spots.

    Intensity is ``background - Σ_j contrast_j · cap_j``; overlapping spots add their deficits.

    Parameters
    ----------
    L : int
        Maximum degree.
    radius, lat, lon, contrast : array_like, broadcast to shape (K,)
        Spot radii as fractions of R_star in (0, 1); centres in radians; fractional
        intensity deficits (0.7 = 70% darker than the photosphere; negative = faculae).
    smoothing : float, optional
        Gaussian taper width in radians (see the module notes); 0 for none.
    background : float, optional
        Unspotted intensity; 1 gives F = 1 for the unspotted star.

    Returns
    -------
    ndarray, shape ((L+1)**2,)
    """
    L = _validate.degree(L)
    r, la, lo, c = np.broadcast_arrays(*(np.atleast_1d(_validate.real_array(v, name)) for v, name in
                                         ((radius, "radius"), (lat, "lat"), (lon, "lon"),
                                          (contrast, "contrast"))))
    if r.ndim != 1:
        raise ValueError(f"expected 1-D spot parameters; got shape {r.shape}")
    s = float(smoothing)
    if not np.isfinite(s) or s < 0:
        raise ValueError(f"expected smoothing >= 0 (radians); got {smoothing}")
    bg = _validate.finite_scalar(background, "background")
    l = np.arange(L + 1)
    taper = np.exp(-l * (l + 1) * s * s / 2)
    out = np.zeros((L + 1) ** 2)
    out[0] = bg * np.sqrt(4 * np.pi)
    for rj, laj, loj, cj in zip(r, la, lo, c):
        prof = cap_profile(L, rj) * taper * np.sqrt(4 * np.pi / (2 * l + 1))
        out -= cj * np.repeat(prof, 2 * l + 1) * basis(L, laj, loj)
    return out


def spot(L: int, radius: float, lat: float, lon: float, *, contrast: float = 0.7,
         smoothing: float = 0.0, background: float = 1.0) -> FloatArray:
    """Real coefficients of a star with one circular spot; see :func:`spots`.

    ``radius`` is a fraction of R_star in (0, 1) (angular radius arcsin(radius));
    ``lat``/``lon`` in radians.  Raises ``ValueError`` for a radius outside (0, 1).
    """
    return spots(
        L, [radius], [lat], [lon], contrast=[contrast], smoothing=smoothing, background=background
    )


def gmrf(L: int, lam: float, gamma: float, kappa: float, rng: np.random.Generator | int,
         *, mean_variance: float = DEFAULT_MEAN_VARIANCE, size: int | None = None) -> FloatArray:
    """Random surface(s) drawn from the GMRF prior N(0, prior_variance(L, lam, gamma, kappa)).

    ``rng`` is a ``numpy.random.Generator`` or an int seed; ``size`` draws several maps.
    """
    gen = _random.generator(rng)
    sd = np.sqrt(prior_variance(L, lam, gamma, kappa, mean_variance=mean_variance))
    shape = (sd.size,) if size is None else (int(size), sd.size)
    return gen.standard_normal(shape) * sd


#: The observable of :func:`observe` and :func:`observe_along_scan`: the true photocentre or its
#: linearisation.
PHOTOCENTRE_MODES = ("exact", "linear")


def _photocentre_mode(photocentre: str) -> str:
    if photocentre not in PHOTOCENTRE_MODES:
        raise ValueError(f"expected photocentre in {PHOTOCENTRE_MODES}; got {photocentre!r}")
    return photocentre


def _positive_flux(flux: FloatArray) -> FloatArray:
    bad = np.flatnonzero(~(flux > 0))
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            "expected a flux F(t) > 0 at every epoch for the exact photocentre (X, Y)/F; got "
            f"F = {float(flux[k])!r} at epoch {k} (a map without its l = 0 term? use "
            "photocentre='linear' for the first moments)"
        )
    return flux


def _check_profile(limb_darkening: ArrayLike) -> None:
    u = _limb_darkening(limb_darkening)
    if u.size and not nonnegative_profile(u):
        raise ValueError(
            "expected limb darkening with a non-negative profile l(mu) on [0, 1] "
            f"(a star is nowhere darker than black); got u = {u.tolist()}"
        )


def observe(
    coeffs: ArrayLike, beta: float, times: ArrayLike, *, period: float = 1.0, t0: float = 0.0,
    snr: float = 50.0, rng: np.random.Generator | int = 0, noise: bool = True,
    photocentre: str = "exact", limb_darkening: ArrayLike = (),
) -> tuple[AstrometricData, PhotometricData, dict[str, float]]:
    r"""Noisy astrometry and photometry of a surface at SNR = ‖μ‖₂/σ per channel (paper Sec. 3.3).

    This is bayesmap's one simulator of data, with its one SNR definition: μ is the
    noiseless signal of the surface without its l = 0 term, per channel X, Y and flux
    separately, as in the paper, and σ = ‖μ‖₂/SNR is the per-epoch noise of that channel.
    Noise is drawn for X, then Y, then flux, from ``rng`` (a Generator or an int seed),
    so one call serves every data mode with the same realisation.  With ``noise=False``
    the data are the noiseless signal, and σ is still set from ``snr`` (the likelihood
    needs a noise level).  Returns the data and ``{"sigma_x", "sigma_y", "sigma_flux"}``.
    ``limb_darkening`` (u_1, ..., u_K) applies the polynomial law to every channel.

    **Photocentre.**  A star is seen at its photocentre, the flux-weighted mean position
    (``shared/CONVENTIONS.md``, "Observables"):

    .. math:: x_k = X(t_k)/F(t_k),\qquad y_k = Y(t_k)/F(t_k).

    ``photocentre="exact"`` (the default) returns that; ``"linear"`` returns the first
    moments (X, Y) themselves, the linearised observable that :class:`bayesmap.SurfaceModel`
    fits (``F ≈ 1``), bit for bit as before this option existed.  The relative difference
    is ≈ 1 − F, the spot's flux deficit: ~0.2% for a 5% R★ spot of contrast 0.7, ~6% for
    30% R★.  :func:`bayesmap.model.photocentre.relinearize` corrects the model for it.

    **σ in both modes** is set from the linear moments, as defined above, so the two modes
    share σ and the noise draws and differ only by the signal (a clean measure of the
    linearisation bias).  Defining it on the exact signal minus its mean instead would
    change σ for "linear" too (the Y moment has a non-zero rotation mean, which the l = 0
    rule keeps) and couple the noise to the nonlinearity under study; the exact signal's
    own ‖x − x̄‖₂/σ differs from ``snr`` by O(1 − F).

    Raises
    ------
    ValueError
        ``snr <= 0``, a surface that does not modulate every channel, an unknown
        ``photocentre``, or (for "exact") a flux F(t_k) ≤ 0 at some epoch, where the
        photocentre is undefined (e.g. a map with its l = 0 term removed).
    """
    gen = _random.generator(rng)
    c = _validate.real_array(coeffs, "coeffs", ndim=1)
    _check_profile(limb_darkening)
    L = degree_of(c.size)
    snr = _validate.positive_scalar(snr, "snr")
    t = _validate.times(times)
    A = design_matrix(L, beta, t, period, t0, "astrometry", limb_darkening=limb_darkening)
    F = design_matrix(L, beta, t, period, t0, "photometry", limb_darkening=limb_darkening)
    xy, flux = A @ c, F @ c
    mod = c.copy()
    mod[0] = 0.0
    n = t.size
    mxy = A @ mod
    sx, sy, sf = (float(np.linalg.norm(mu)) / snr for mu in (mxy[:n], mxy[n:], F @ mod))
    if min(sx, sy, sf) <= 0:
        raise ValueError(
            "expected a surface that modulates every channel; got a signal of zero amplitude "
            "(a uniform map, or a symmetric one seen pole-on)"
        )
    if _photocentre_mode(photocentre) == "exact":
        xy = xy / np.tile(_positive_flux(flux), 2)
    e = gen.standard_normal((3, n)) * (1.0 if noise else 0.0)
    ast = AstrometricData(t, xy[:n] + sx * e[0], xy[n:] + sy * e[1], sx, sigma_y=sy)
    ph = PhotometricData(t, flux + sf * e[2], sf)
    return ast, ph, {"sigma_x": sx, "sigma_y": sy, "sigma_flux": sf}


def gaia_scan_law(span_days: float = 1826.0, *, n_pairs: int = 35, ecliptic_latitude: float = 0.5,
                  ecliptic_longitude: float = 1.0, rng: np.random.Generator | int = 0
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A small, Gaia-like scan pattern: (times in days, scan angles ψ, along-scan parallax factors).

    **A toy, not Gaia's scanning law.**  It keeps the features that matter for a fit:
    transits come in pairs 106.5 minutes apart (the two fields of view), pair epochs are
    random over ``span_days`` about J2017.5 (t = 0), and the scan angle turns slowly
    (a 63-day precession term plus scatter) and changes by a few degrees within a pair.
    The parallax factor is the parallactic displacement of a star at the given ecliptic
    coordinates (radians) projected on the scan direction, with the ecliptic taken as the
    equator (obliquity ignored) and a circular Earth orbit.  Times in days from J2017.5.
    """
    gen = _random.generator(rng)
    span = _validate.positive_scalar(span_days, "span_days")
    n = _validate.degree(n_pairs, "n_pairs")
    if n < 1:
        raise ValueError(f"expected n_pairs >= 1; got {n}")
    t0 = np.sort(gen.uniform(-span / 2, span / 2, n))
    times = np.stack([t0, t0 + 106.5 / 1440.0], axis=1).ravel()
    psi0 = 2 * np.pi * times / 63.0 + 0.3 * np.repeat(gen.standard_normal(n), 2)
    psi = np.angle(np.exp(1j * (psi0 + np.repeat(gen.uniform(-0.05, 0.05, n), 2))))  # in (-π, π]
    lam_sun = 2 * np.pi * (times / 365.25) + 1.75  # the Sun's longitude, roughly right near 2017.5
    d_east = np.sin(lam_sun - ecliptic_longitude)  # parallactic displacement per unit parallax
    d_north = np.sin(ecliptic_latitude) * np.cos(lam_sun - ecliptic_longitude)
    fpar = d_east * np.sin(psi) + d_north * np.cos(psi)
    return times, psi, fpar


def observe_along_scan(
    coeffs: ArrayLike, beta: float, times: ArrayLike, scan_angle: ArrayLike, *,
    position_angle: float = 0.0, angular_radius: float = 1.0, sigma: float,
    parallax_factor: ArrayLike | None = None, period: float = 1.0, t0: float = 0.0,
    astrometric: dict[str, float] | None = None, rng: np.random.Generator | int = 0,
    photocentre: str = "exact", limb_darkening: ArrayLike = (),
    orbits: Sequence[Mapping[str, Any]] = (),
) -> AlongScanData:
    """Simulated along-scan abscissae: the spot's photocentre signal, the star's motion and noise.

    ``w = θ★ [X sin(Ω − ψ) + Y cos(Ω − ψ)] / F + nuisances + N(0, σ²)`` in the unit of
    ``angular_radius`` (mas), with ``astrometric`` giving any of ``ra_offset``,
    ``dec_offset``, ``parallax`` (needs ``parallax_factor``), ``pmra``, ``pmdec``
    (``shared/CONVENTIONS.md``).  The sibling of :func:`observe` for Gaia-like data;
    ``photocentre="linear"`` drops the ``/ F`` (the linearised observable, as before), and
    "exact" raises ``ValueError`` where F ≤ 0.  Only the spot signal is divided by F: the
    star's motion moves the whole disc.  Each of ``orbits`` (planets, in the keys of
    :func:`bayesmap.model.orbits.orbit_offsets`, Thiele–Innes constants in the unit of
    ``angular_radius``) adds Δα* sin ψ + Δδ cos ψ.
    """
    from bayesmap.model.orbits import orbit_offsets

    gen = _random.generator(rng)
    c = _validate.real_array(coeffs, "coeffs", ndim=1)
    _check_profile(limb_darkening)
    t = _validate.times(times)
    theta = _validate.positive_scalar(angular_radius, "angular_radius")
    s = _validate.positive_scalar(sigma, "sigma")
    L = degree_of(c.size)
    w = theta * design_matrix(L, beta, t, period, t0, "along_scan", position_angle=position_angle,
                              limb_darkening=limb_darkening,
                              scan_angle=scan_angle) @ c
    if _photocentre_mode(photocentre) == "exact":
        F = design_matrix(L, beta, t, period, t0, "photometry", limb_darkening=limb_darkening)
        w = w / _positive_flux(F @ c)
    clean = AlongScanData(t, np.zeros(t.size), s, scan_angle, parallax_factor=parallax_factor)
    names, N = clean.nuisance_design()
    extra = set(astrometric or {}) - set(names)
    if extra:
        raise ValueError(f"expected astrometric parameters among {names}; got {sorted(extra)}")
    b = np.array([float((astrometric or {}).get(k, 0.0)) for k in names])
    psi = np.asarray(scan_angle, dtype=float)
    if isinstance(orbits, Mapping) or not isinstance(orbits, Sequence):
        raise TypeError("expected orbits as a list of dicts (one per planet); got "
                        f"{type(orbits).__name__}")
    for orbit in orbits:
        da, dd = orbit_offsets(t, orbit)
        w = w + da * np.sin(psi) + dd * np.cos(psi)
    return AlongScanData(t, w + N @ b + s * gen.standard_normal(t.size), s, scan_angle,
                         parallax_factor=parallax_factor)


def observe_rv(
    coeffs: ArrayLike, beta: float, times: ArrayLike, *, equatorial_velocity: float, sigma: float,
    convective_blueshift: float = 0.0, period: float = 1.0, t0: float = 0.0,
    offset: float = 0.0, rng: np.random.Generator | int = 0, photocentre: str = "exact",
    limb_darkening: ArrayLike = (), orbits: Sequence[Mapping[str, Any]] = (),
    noise: bool = True,
) -> RadialVelocityData:
    """Simulated RVs (m/s, positive receding): the spotted disc's velocity, orbits and noise.

    ``rv = (1000 v_eq cos β X − δV_c F_μ)/F + offset + Σ orbits + N(0, σ²)``
    (``shared/CONVENTIONS.md``, "Radial velocities"); ``photocentre="linear"`` drops the
    ``/ F``.  Each of ``orbits`` has the keys of :func:`bayesmap.model.orbits.orbit_rv`
    (``semi_amplitude`` K in m/s and ``periastron`` ω).  The sibling of :func:`observe`.
    """
    from bayesmap.model.orbits import orbit_rv

    gen = _random.generator(rng)
    c = _validate.real_array(coeffs, "coeffs", ndim=1)
    _check_profile(limb_darkening)
    t = _validate.times(times)
    s = _validate.positive_scalar(sigma, "sigma")
    L = degree_of(c.size)
    rv = design_matrix(L, beta, t, period, t0, "rv", equatorial_velocity=equatorial_velocity,
                       convective_blueshift=convective_blueshift,
                       limb_darkening=limb_darkening) @ c
    if _photocentre_mode(photocentre) == "exact":
        F = design_matrix(L, beta, t, period, t0, "photometry", limb_darkening=limb_darkening)
        rv = rv / _positive_flux(F @ c)
    if isinstance(orbits, Mapping) or not isinstance(orbits, Sequence):
        raise TypeError("expected orbits as a list of dicts (one per planet); got "
                        f"{type(orbits).__name__}")
    for orbit in orbits:
        rv = rv + orbit_rv(t, {k: v for k, v in orbit.items() if k != "thiele_innes"})
    rv = rv + _validate.finite_scalar(offset, "offset")
    if noise:
        rv = rv + s * gen.standard_normal(t.size)
    return RadialVelocityData(t, rv, s)
