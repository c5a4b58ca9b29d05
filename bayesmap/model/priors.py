r"""The isotropic Gaussian (GMRF) prior per degree (paper Sec. 3.2).

.. math::

    \mathrm{Var}(a_{lm}) = \Sigma_l = \frac{1}{\lambda}\Big(\frac{\gamma}{l}\Big)^{\kappa},
    \qquad l \ge 1,

the same for every order m of a degree, which is what rotation invariance demands.

**The mean level (l = 0).** The formula diverges at l = 0, and the mean brightness is
not a spatial-scale property anyway.  bayesmap gives :math:`a_{00}` its own variance
``mean_variance``, independent of (λ, γ, κ).  The default, 4π, is a unit standard
deviation on the mean intensity :math:`\bar I = a_{00}/\sqrt{4\pi}`.  Astrometry never
sees l = 0; for photometry in units of the unspotted flux, :math:`\bar I \approx 1`
sits one prior sigma from zero, which is weakly informative.  Set a larger value
for an effectively flat prior.

**A degeneracy of the parameterisation.** Only :math:`\gamma^\kappa/\lambda` and κ enter:
:math:`(\lambda, \gamma) \to (\lambda c^\kappa, c\gamma)` leaves every variance unchanged.
So (λ, γ, κ) are not jointly identifiable from any data; :func:`bayesmap.sample` fixes
γ by default and reports λ at that γ.  See the README.
"""

from __future__ import annotations

import numpy as np

from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

DEFAULT_MEAN_VARIANCE = 4.0 * np.pi

__all__ = ["DEFAULT_MEAN_VARIANCE", "degree_variance", "prior_variance"]


def degree_variance(L: int, lam: float, gamma: float, kappa: float,
                    *, mean_variance: float = DEFAULT_MEAN_VARIANCE) -> FloatArray:
    """Prior variance per degree, shape (L+1,); entry 0 is ``mean_variance``."""
    L = _validate.degree(L)
    lam = _validate.positive_scalar(lam, "lam")
    gamma = _validate.positive_scalar(gamma, "gamma")
    kappa = _validate.finite_scalar(kappa, "kappa")
    mean_variance = _validate.positive_scalar(mean_variance, "mean_variance")
    return batched_degree_variance(L, np.asarray(lam), np.asarray(gamma), np.asarray(kappa), mean_variance)


def batched_degree_variance(L: int, lam: FloatArray, gamma: FloatArray, kappa: FloatArray,
                            mean_variance: float) -> FloatArray:
    """:func:`degree_variance` for arrays of already-validated parameters, shape ``lam.shape + (L+1,)``."""
    l = np.arange(1, L + 1, dtype=float)
    out = np.empty(np.shape(lam) + (L + 1,))
    out[..., 0] = mean_variance
    out[..., 1:] = (gamma[..., None] / l) ** kappa[..., None] / lam[..., None]
    return out


def prior_variance(L: int, lam: float, gamma: float, kappa: float,
                   *, mean_variance: float = DEFAULT_MEAN_VARIANCE) -> FloatArray:
    r"""Prior variance of each real coefficient, shape ((L+1)**2,).

    Parameters
    ----------
    L : int
        Maximum degree.
    lam : float
        Precision scale λ > 0.
    gamma : float
        Angular scale γ > 0 (a degree).
    kappa : float
        Slope κ (the paper takes κ > 1).
    mean_variance : float, optional
        Variance of the l = 0 coefficient (see the module notes).

    Returns
    -------
    ndarray, shape ((L+1)**2,)

    Raises
    ------
    ValueError
        If ``lam``, ``gamma`` or ``mean_variance`` is not a finite positive number, or
        ``kappa`` is not finite.
    """
    v = degree_variance(L, lam, gamma, kappa, mean_variance=mean_variance)
    return np.repeat(v, 2 * np.arange(v.size) + 1)
