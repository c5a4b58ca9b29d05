r"""The planets of a run: Campbell elements and masses from each draw's conditional orbit.

The sampler draws (P, e, M₀) with the map, the nuisances and the Thiele–Innes constants
marginalised.  For each kept draw, one exact draw of the linear parts from their conditional
Gaussian (:meth:`bayesmap.SurfaceModel.nuisance_posterior`) gives (ϖ, A, B, F, G) together,
so the parallax and the orbit keep their correlation; :func:`bayesmap.campbell` turns the
constants into (a₀, i_orb, Ω_orb, ω) and :func:`bayesmap.planet_mass` solves the full mass
function with a stellar mass drawn from its prior (``stellar_mass``, M☉; it does not enter
the likelihood, so it is drawn independently).

The prior these imply.  The Thiele–Innes constants have independent N(0, s²) priors,
which imply p(a₀, cos i) ∝ a₀³(1 − cos²i) exp[−a₀²(1 + cos²i)/2s²]
(:func:`bayesmap.model.orbits.implied_log_prior`): not an isotropic orientation.  With a
parallax, each draw also gets ``weight_isotropic``
(:func:`bayesmap.model.orbits.isotropic_weights`): the importance weight that turns these
draws into those of an isotropic orientation with a log-uniform mass on
``mass_range`` (default 0.1 Earth masses to 0.08 M☉).

On RV (``KeplerOrbit(radial_velocity=True)``) the draw also gives (K cos ω, K sin ω), hence
K (``semi_amplitude``, m/s), the RV's ω (``periastron_rv_deg``) and the minimum mass
m sin i from the spectroscopic mass function (:func:`bayesmap.model.orbits.rv_mass_function`),
solved with sin i = 1 (``msini``: the true mass is at least this).  With astrometry as well,
the orbit's inclination turns K into the true mass without the parallax (``mass_rv_mjup``),
and the two channels are compared, not tied: ``periastron_difference_deg`` (the RV's ω less
the astrometric one, modulo 180°, since astrometry cannot tell ω from ω + π) and, with a
parallax, ``semi_amplitude_astrometric`` = 2π a₀ sin i/(P √(1 − e²)) and
``semi_amplitude_ratio`` = K over it.  The tie is a nonlinear constraint between the six
marginalised constants (K scales with a₀/ϖ, and ϖ is itself a marginalised nuisance), so
imposing it would end the exact marginalisation: the fit keeps both sets free, and these
consistency draws say whether one orbit explains both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from bayesmap.inference.results import SampleResult
from bayesmap.model.distributions import Normal, Prior
from bayesmap.model.orbits import (
    KeplerOrbit,
    campbell,
    isotropic_weights,
    planet_mass,
    rv_mass_function,
    rv_semi_amplitude,
    solve_mass_function,
)
from bayesmap.util import seeds as _random
from bayesmap.util.blas import small_matrix_blas
from bayesmap.util.types import FloatArray

__all__ = ["EARTH_MASS", "JUPITER_MASS", "orbits_of", "planet_posterior", "planet_table"]

#: The masses of Jupiter and the Earth in solar masses (IAU 2015 nominal values).
JUPITER_MASS = 1.0 / 1047.57
EARTH_MASS = 1.0 / 332946.0


def orbits_of(result: SampleResult) -> tuple[KeplerOrbit, ...]:
    return tuple(c for c in result.model.components if isinstance(c, KeplerOrbit))


def planet_posterior(result: SampleResult, *, stellar_mass: Prior | None = None,
                     max_draws: int = 400, seed: int | None = None,
                     mass_range: tuple[float, float] = (0.1 * EARTH_MASS, 0.08)
                     ) -> dict[int, dict[str, FloatArray]]:
    """Per planet index, draws of P, e, a₀ (mas), i_orb, Ω_orb, ω (degrees) and, with a
    parallax among the nuisances, the mass (M☉, and ``mass_mjup``, ``mass_mearth``); on RV,
    K (m/s), the RV's ω, m sin i and, with astrometry, the consistency quantities of the
    module's docstring.

    ``stellar_mass`` is the prior of M★ (default: the first orbit's ``stellar_mass``, a
    Normal truncated at 0); at most ``max_draws`` kept draws (a seeded subset) are used.
    """
    orbits = orbits_of(result)
    if not orbits:
        return {}
    prior = (Normal(*orbits[0].stellar_mass) if stellar_mass is None
             else stellar_mass).truncate(0.0, np.inf)
    rng = np.random.default_rng(_random.stream(result.seed if seed is None else seed, "planets"))
    flat = result.draws(thin=None, flat=True, derived=False)
    total = next(iter(flat.values())).size
    pick = np.sort(rng.choice(total, min(max_draws, total), replace=False))
    args = result.space.arguments({k: v[pick] for k, v in flat.items()})
    model = result.model
    names = (*model.nuisances.names, *model.engine.component_names)
    linear = []
    with small_matrix_blas():
        for i in range(pick.size):
            post = model.nuisance_posterior(**{k: float(np.ravel(v)[i]) for k, v in args.items()})
            linear.append(rng.multivariate_normal(post.mean, post.cov, method="eigh"))
    z = np.array(linear)
    masses = np.asarray(prior.sample_quantiles(rng.uniform(size=pick.size)), dtype=float)
    out: dict[int, dict[str, FloatArray]] = {}
    for orbit in orbits:
        out[orbit.index] = _orbit_draws(orbit, z, names, flat, pick, masses, mass_range)
    return out


def _orbit_draws(orbit: KeplerOrbit, z: FloatArray, names: tuple[str, ...],
                 flat: Mapping[str, FloatArray], pick: Any, masses: FloatArray,
                 mass_range: tuple[float, float]) -> dict[str, FloatArray]:
    """One planet's derived quantities from the draws ``z`` of the linear parts."""
    s = orbit.suffix
    d: dict[str, FloatArray] = {"orbital_period": flat[f"orbital_period{s}"][pick],
                                "eccentricity": flat[f"eccentricity{s}"][pick],
                                "stellar_mass": masses}
    P, e = d["orbital_period"], d["eccentricity"]
    plx = z[:, names.index("parallax")] if "parallax" in names else None
    if orbit.astrometry:
        A, B, F, G = (z[:, names.index(f"thiele_innes_{c}{s}")] for c in "ABFG")
        a0, inc, node, peri = campbell(A, B, F, G)
        d.update(a0_mas=a0, inclination_deg=np.degrees(inc), node_deg=np.degrees(node),
                 periastron_deg=np.degrees(peri))
        if plx is not None:
            m = planet_mass(a0, plx, P, masses)
            d.update(mass=m, mass_mjup=m / JUPITER_MASS, mass_mearth=m / EARTH_MASS,
                     weight_isotropic=isotropic_weights(a0, np.cos(inc), m, plx, P, masses,
                                                        orbit.thiele_innes_sd, mass_range))
    if orbit.radial_velocity:
        kc, ks = (z[:, names.index(f"rv_k_{c}{s}")] for c in ("cos", "sin"))
        K = np.hypot(kc, ks)
        f = rv_mass_function(K, P, e)
        msini = solve_mass_function(f, masses)
        d.update(semi_amplitude=K, periastron_rv_deg=np.degrees(np.mod(np.arctan2(ks, kc),
                                                                      2 * np.pi)),
                 msini=msini, msini_mjup=msini / JUPITER_MASS, msini_mearth=msini / EARTH_MASS)
        if orbit.astrometry:
            # K and i_orb together: the true mass without the parallax
            with np.errstate(divide="ignore", invalid="ignore"):
                m_rv = solve_mass_function(f / np.abs(np.sin(inc)) ** 3, masses)
            # astrometry fixes ω only modulo π: the RV's ω less it, wrapped to [-90°, 90°)
            dw = np.mod(np.degrees(np.arctan2(ks, kc) - peri) + 90.0, 180.0) - 90.0
            d.update(mass_rv_mjup=m_rv / JUPITER_MASS, periastron_difference_deg=dw)
            if plx is not None:
                K_ast = rv_semi_amplitude(a0, inc, plx, P, e)
                d.update(semi_amplitude_astrometric=K_ast,
                         semi_amplitude_ratio=K / K_ast)
    return d


def planet_table(draws: Mapping[int, Mapping[str, FloatArray]]) -> list[dict[str, Any]]:
    """Median and central 90% interval of each quantity of each planet."""
    rows = []
    for index, d in draws.items():
        for name, v in d.items():
            if name == "weight_isotropic":
                continue
            finite = np.asarray(v, dtype=float)[np.isfinite(v)]
            if finite.size:
                lo, med, hi = np.percentile(finite, [5, 50, 95])
                rows.append({"planet": index, "quantity": name, "median": float(med),
                             "q5": float(lo), "q95": float(hi)})
    return rows
