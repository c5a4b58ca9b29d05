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

from dataclasses import replace
from typing import Any

import numpy as np

from bayesmap.model.distributions import Prior, Uniform, prior_from_dict
from bayesmap.model.kinds import ChannelKind, Term, register_kind
from bayesmap.model.parameters import Parameter

__all__ = ["CONVECTIVE_BLUESHIFT", "EQUATORIAL_VELOCITY", "RV_KIND", "velocity_config",
           "velocity_from_config", "velocity_parameter"]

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
