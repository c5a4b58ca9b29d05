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
γ by default and reports λ at that γ.  See the docs (inference and priors).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from bayesmap.model.parameters import PARAMETERS, Parameter
from bayesmap.sphere.harmonics import degrees_orders
from bayesmap.util import validate as _validate
from bayesmap.util.registry import register
from bayesmap.util.types import FloatArray

DEFAULT_MEAN_VARIANCE = 4.0 * np.pi

__all__ = ["DEFAULT_MEAN_VARIANCE", "PRIORS", "GMRFPrior", "MapPrior", "degree_variance",
           "prior_from_config", "prior_variance", "register_prior"]


def degree_variance(L: int, lam: float, gamma: float, kappa: float,
                    *, mean_variance: float = DEFAULT_MEAN_VARIANCE) -> FloatArray:
    """Prior variance per degree, shape (L+1,); entry 0 is ``mean_variance``."""
    L = _validate.degree(L)
    lam = _validate.positive_scalar(lam, "lam")
    gamma = _validate.positive_scalar(gamma, "gamma")
    kappa = _validate.finite_scalar(kappa, "kappa")
    mean_variance = _validate.positive_scalar(mean_variance, "mean_variance")
    return batched_degree_variance(L, np.asarray(lam), np.asarray(gamma), np.asarray(kappa),
                                   mean_variance)


def batched_degree_variance(L: int, lam: FloatArray, gamma: FloatArray, kappa: FloatArray,
                            mean_variance: float) -> FloatArray:
    """:func:`degree_variance` for arrays of already-validated parameters, shape
    ``lam.shape + (L+1,)``."""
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


# ------------------------------------------------------------------------------ prior objects
class MapPrior:
    r"""A Gaussian prior on the map coefficients, as the evidence engine uses it.

    The prior must be invariant in form under rotation about the spin axis: coefficients
    of different orders m are independent, and the orders +m and −m share one covariance
    block :math:`\Sigma_{|m|}` across the degrees :math:`l \ge |m|`.  That is what makes the
    frequency-domain prior block-diagonal by order (:mod:`bayesmap.model.surface`).  A
    subclass declares

    * ``parameters`` — its hyperparameters (:class:`~bayesmap.model.parameters.Parameter`,
      sampled by name; the model argument is ``Parameter.argument``);
    * either :meth:`degree_variance` (``diagonal = True``: one variance per degree, the
      fast path) or :meth:`order_roots` (lower-triangular square roots of the blocks
      :math:`\Sigma_f`, dense across degrees);
    * optionally :meth:`mean`, a prior mean of the coefficients (zero by default);
    * :meth:`support`, the arguments it accepts (beyond the parameters' domains);
    * ``kind`` and :meth:`config`, to be rebuilt from a run file (:func:`register_prior`).

    Arguments arrive as ``{argument name: (K,) array}``, one entry per parameter set.
    """

    kind: ClassVar[str] = ""
    parameters: tuple[Parameter, ...] = ()
    diagonal: ClassVar[bool] = True

    @property
    def arguments(self) -> tuple[str, ...]:
        """The names of the model arguments the prior reads (its hyperparameters)."""
        return tuple(p.argument for p in self.parameters)

    def degree_variance(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray:
        """Variance per degree, (K, L+1), for a diagonal prior."""
        raise NotImplementedError(f"prior {self.kind!r} has no per-degree variance; "
                                  "it gives order_roots")

    def order_roots(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray:
        r"""Lower-triangular roots of the order blocks, (K, L+1, L+1, L+1) indexed [set, f, l, l'].

        Block f is :math:`\Sigma_f = R_f R_f^T` on the degrees l, l' ≥ f; its entries with
        l < f or l' < f are zero.  The default is the diagonal prior's ``sqrt`` of
        :meth:`degree_variance`.
        """
        var = self.degree_variance(L, args)
        f, l = np.meshgrid(np.arange(L + 1), np.arange(L + 1), indexing="ij")
        out = np.zeros(var.shape[:1] + (L + 1, L + 1, L + 1))
        d = np.arange(L + 1)
        out[:, :, d, d] = np.where(l >= f, 1.0, 0.0)[None] * np.sqrt(var)[:, None, :]
        return out

    def mean(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray | None:
        """Prior mean of the coefficients, (K, (L+1)**2), or None for zero."""
        return None

    def support(self, args: Mapping[str, FloatArray]) -> NDArray[np.bool_]:
        """Which sets of arguments the prior accepts (finite values are checked elsewhere)."""
        return np.ones(np.shape(next(iter(args.values()), np.zeros(0))), dtype=bool)

    def coefficient_root(self, L: int, args: Mapping[str, float]
                         ) -> tuple[FloatArray | None, FloatArray]:
        """(root S with Σ = S Sᵀ, or None for a diagonal prior; the variances diag Σ) of one set."""
        one = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in args.items()}
        l, m = degrees_orders(L)
        if self.diagonal:
            return None, self.degree_variance(L, one)[0][l]
        roots = self.order_roots(L, one)[0]
        n = l.size
        S = np.zeros((n, n))
        for i in range(n):  # S[(l, m), (l', m)] = R_|m|[l, l']
            same = m == m[i]
            S[i, same] = roots[abs(m[i]), l[i], l[same]]
        return S, np.einsum("ij,ij->i", S, S)

    def draw(self, L: int, args: Mapping[str, float], rng: np.random.Generator) -> FloatArray:
        """One map (n,) drawn from this prior at ``args``: the mean plus S z, z standard normal.

        A diagonal prior draws ``rng.standard_normal(n)`` times the standard deviations, the
        stream of :func:`bayesmap.sim.simulate.gmrf`.
        """
        root, var = self.coefficient_root(L, args)
        z = rng.standard_normal(var.size)
        out = z * np.sqrt(var) if root is None else root @ z
        mean = self.mean(L, {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in args.items()})
        return out if mean is None else out + mean[0]

    def config(self) -> dict[str, Any]:
        """The prior's record for a run file (:func:`bayesmap.model.priors.prior_from_config`)."""
        return {"kind": self.kind}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items() if k != "kind")
        return f"{type(self).__name__}({args})"


class GMRFPrior(MapPrior):
    r"""The paper's isotropic prior per degree, :math:`(1/\lambda)(\gamma/l)^\kappa`, and
    ``mean_variance`` at l = 0.

    Sampled as ``log10_lam`` (argument ``lam``), ``gamma`` (fixed at 1 by default: see the
    module notes on the degeneracy) and ``kappa``.
    """

    kind = "gmrf"
    parameters = tuple(PARAMETERS[n] for n in ("log10_lam", "gamma", "kappa"))

    def __init__(self, mean_variance: float = DEFAULT_MEAN_VARIANCE) -> None:
        self.mean_variance = _validate.positive_scalar(mean_variance, "mean_variance")

    def degree_variance(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray:
        """Prior variance of each degree l = 0..L, (K, L + 1), at the walkers' ``args``."""
        return batched_degree_variance(L, args["lam"], args["gamma"], args["kappa"],
                                       self.mean_variance)

    def support(self, args: Mapping[str, FloatArray]) -> NDArray[np.bool_]:
        """Which walkers' ``args`` lie where the prior is proper, (K,) booleans."""
        return np.asarray((args["lam"] > 0) & (args["gamma"] > 0))

    def config(self) -> dict[str, Any]:
        """The prior's record for a run file (:func:`bayesmap.model.priors.prior_from_config`)."""
        return {"kind": self.kind, "mean_variance": self.mean_variance}


PRIORS: dict[str, type[MapPrior]] = {}
"""Prior families by ``kind``, for run files (:func:`prior_from_config`)."""


def register_prior(cls: type[MapPrior]) -> type[MapPrior]:
    """Register a :class:`MapPrior` subclass under its ``kind`` (usable as a class decorator)."""
    return register(PRIORS, cls, MapPrior, "prior")


register_prior(GMRFPrior)


def prior_from_config(config: Mapping[str, Any] | None,
                      mean_variance: float = DEFAULT_MEAN_VARIANCE) -> MapPrior:
    """The prior of a model's :meth:`~bayesmap.SurfaceModel.config` (None: the GMRF of older run
    files)."""
    if not config:
        return GMRFPrior(mean_variance)
    kind = str(config.get("kind", ""))
    if kind not in PRIORS:
        raise ValueError(f"expected a registered prior kind {sorted(PRIORS)}; got {kind!r} "
                         "(import the module that registers it before loading the run)")
    return PRIORS[kind](**{k: v for k, v in config.items() if k != "kind"})
