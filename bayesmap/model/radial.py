r"""Radial velocities: the spotted disc's line-of-sight velocity as a channel of its own.

For rigid rotation the intensity-weighted velocity of the visible disc is exactly
(``shared/CONVENTIONS.md``, "Radial velocities")

.. math:: \mathrm{RV}(t) = \frac{1000\,v_{eq}\cos\beta\,X(t) - \delta V_c\,F_\mu(t)}{F(t)}
          \quad[\mathrm{m/s}],

with X the astrometric moment of this package's kernels, F the flux and
:math:`F_\mu = (1/\pi)\int I\ell\mu^2 dS` the flux with one more factor of μ (the limb-darkening
power kernels give it: :data:`bayesmap.sphere.kernels.KERNELS`).  Its numerator is linear in
the map, so an RV channel is one more :class:`~bayesmap.model.kinds.ChannelKind`, ``rv``:
its X weight feeds an x term scaled by ``equatorial_velocity`` × 1000 cos β (a term of its
own, not the astrometry's, which θ★ scales and Ω turns: the line of sight does not turn
with Ω), and its F_μ weight (−1) an F_μ term scaled by ``convective_blueshift``.  The exact
form divides by F, as the photocentre does, and :func:`bayesmap.relinearize` divides the RV
rows by F̄ as it divides the astrometric ones.  A constant ``rv_offset`` per instrument is
marginalised (:mod:`bayesmap.model.components`).

Derivation of the rotational term: the spin is ω R_y(β) ẑ = ω (sin β, 0, cos β) in the sky
frame (observer on +x); a surface point r has line-of-sight velocity
−(ω × r)_x R★ = ω R★ cos β · r_y, positive receding, and r_y is the sky X.  A test checks
the kernels against a brute-force quadrature of I ℓ μ v_los over the hemisphere.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from bayesmap.data.channels import Channel
from bayesmap.model.distributions import Prior, Uniform, prior_from_dict
from bayesmap.model.kinds import ChannelKind, Term, register_kind
from bayesmap.model.parameters import Parameter

__all__ = ["CONVECTIVE_BLUESHIFT", "EQUATORIAL_VELOCITY", "RV_KIND", "equatorial_velocity_of",
           "velocity_config", "velocity_from_config", "velocity_parameter"]

EQUATORIAL_VELOCITY = Parameter(
    "equatorial_velocity", Uniform(0.0, 100.0), (0.0, np.inf), r"$v_\mathrm{eq}$ [km/s]",
    "equatorial velocity v_eq = 2πR★/P (km/s)")
CONVECTIVE_BLUESHIFT = Parameter(
    "convective_blueshift", Uniform(0.0, 1000.0), (0.0, np.inf), r"$\delta V_c$ [m/s]",
    "convective blueshift δV_c (m/s)", fixed=0.0)

#: The RV kind: X (column 0) scaled by 1000 v_eq cos β, F_μ (column 2) by δV_c.
RV_KIND = register_kind(ChannelKind(
    "rv", ((0, Term("x", "equatorial_velocity", projected=True, unit=1000.0)),
           (2, Term("fmu", "convective_blueshift"))),
    frames=("spin",), parameters=(EQUATORIAL_VELOCITY, CONVECTIVE_BLUESHIFT), ratio=True,
    unit="m/s"))


def velocity_parameter(base: Parameter, value: Any) -> Parameter:
    """``base`` fixed at ``value`` (a number, in the parameter's unit) or sampled under
    ``value`` (a :class:`~bayesmap.model.distributions.Prior`).

    Raises ``ValueError`` for a value that is not finite and ≥ 0, and names the parameter.
    """
    if isinstance(value, Prior):
        lo, hi = base.domain
        if value.lo < lo:
            value = value.truncate(lo, min(hi, value.hi))
        return replace(base, prior=value, fixed=None)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"expected {base.name} as a number ({base.text}) or a prior such as "
                         f"bm.Normal(mu, sd); got {value!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"expected {base.name} >= 0 ({base.text}); got {value!r}")
    return replace(base, fixed=v)


def velocity_config(p: Parameter) -> float | dict[str, Any]:
    """A velocity parameter for :meth:`~bayesmap.SurfaceModel.config`: its fixed value or its
    prior's record."""
    return float(p.fixed) if p.fixed is not None else p.prior.to_dict()


def velocity_from_config(value: Any) -> float | Prior:
    return prior_from_dict(value) if isinstance(value, dict) else float(value)


def equatorial_velocity_of(value: Any, channels: Sequence[Channel],
                           kinds: Sequence[ChannelKind], *, orbit: bool) -> Parameter:
    """``equatorial_velocity`` of a model with RV channels: required, > 0 when fixed, and
    checked against the RVs' spread (``orbit``: an orbit moves the RVs).

    Raises ``ValueError`` for no v_eq, v_eq ≤ 0 or RVs that look like km/s.
    """
    if value is None:
        raise ValueError(
            "expected equatorial_velocity for radial velocities: v_eq = 2πR★/P in km/s "
            "(a number), or a prior such as bm.Normal(3.0, 0.3) to sample it; got none "
            "(the RV's rotational term is 1000 v_eq cos β X)")
    v_eq = velocity_parameter(EQUATORIAL_VELOCITY, value)
    if v_eq.fixed is not None and v_eq.fixed <= 0:
        raise ValueError("expected equatorial_velocity > 0 (km/s): at v_eq = 0 the RV has "
                         "no rotational term and the map no RV signal; got 0")
    _check_rv_scale(channels, kinds, v_eq, orbit=orbit)
    return v_eq


def _check_rv_scale(channels: Sequence[Channel], kinds: Sequence[ChannelKind],
                    v_eq: Parameter, *, orbit: bool) -> None:
    """RVs whose spread no spotted star at this v_eq (fixed, or its prior's median) makes: far
    below it is km/s given as m/s (an error); far above it, with no orbit on the RVs, cm/s or
    mm/s, or a companion not modelled (a warning: binaries do that)."""
    v = float(v_eq.fixed) if v_eq.fixed is not None else \
        float(np.ravel(v_eq.prior.sample_quantiles([0.5]))[0])
    which = "" if v_eq.fixed is not None else " (the median of its prior)"
    if not v > 0:
        return
    for c, k in zip(channels, kinds):
        if k.name != "rv" or c.size < 3:
            continue
        spread = float(np.ptp(c.values))
        if spread < 1e-4 * 1000.0 * v:
            raise ValueError(
                f"expected RVs in m/s: channel {c.name!r} spans {spread:.3g} m/s, less than "
                f"1e-4 of the rotation's 1000 v_eq = {1000.0 * v:g} m/s (v_eq = {v:g} km/s"
                f"{which}), which no spotted star does; are the RVs in km/s? Then multiply rv "
                "(and sigma, if it is in km/s too) by 1000")
        if spread > 3 * 2000.0 * v and not orbit:
            warnings.warn(
                f"channel {c.name!r} spans {spread:.3g} m/s, more than 3 times the most a "
                f"spotted star rotating at v_eq = {v:g} km/s{which} can make (2000 v_eq = "
                f"{2000.0 * v:g} m/s): are the RVs in cm/s or mm/s, is v_eq too small, or does a "
                "companion move the star (add bm.KeplerOrbit(radial_velocity=True))?",
                UserWarning, stacklevel=4)
