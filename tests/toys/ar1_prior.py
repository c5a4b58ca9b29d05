r"""Toy map prior: the GMRF variances with an AR(1) correlation ρ between neighbouring degrees
at each order.

:math:`\Sigma_{|m|}[l, l'] = \sqrt{v_l v_{l'}}\,\rho^{|l - l'|}` on l, l' ≥ |m|, v_l the GMRF
variances, and a prior mean: a unit-intensity photosphere, :math:`\mu_{00} = \sqrt{4\pi}\,\bar I`.
Dense across degrees and with a mean, so it takes the engine's general path.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.model.parameters import PARAMETERS, Parameter, Uniform
from bayesmap.model.priors import (
    DEFAULT_MEAN_VARIANCE,
    MapPrior,
    batched_degree_variance,
    register_prior,
)
from bayesmap.util.types import FloatArray

RHO = Parameter("rho", Uniform(-0.9, 0.9), (-1.0, 1.0), r"$\rho$", "degree correlation ρ",
                open_bounds=(True, True))


@register_prior
class AR1Prior(MapPrior):
    kind = "ar1"
    parameters = (PARAMETERS["log10_lam"], PARAMETERS["gamma"], PARAMETERS["kappa"], RHO)
    diagonal = False

    def __init__(self, mean_variance: float = DEFAULT_MEAN_VARIANCE,
                 mean_intensity: float = 1.0) -> None:
        self.mean_variance = float(mean_variance)
        self.mean_intensity = float(mean_intensity)

    def order_roots(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray:
        v = batched_degree_variance(L, args["lam"], args["gamma"], args["kappa"],
                                    self.mean_variance)
        l = np.arange(L + 1)
        rho = args["rho"][:, None, None]
        corr = rho ** np.abs(l[:, None] - l[None, :])  # (K, L+1, L+1)
        cov = np.sqrt(v)[:, :, None] * corr * np.sqrt(v)[:, None, :]
        out = np.zeros(v.shape[:1] + (L + 1,) * 3)
        for f in range(L + 1):
            out[:, f, f:, f:] = np.linalg.cholesky(cov[:, f:, f:])
        return out

    def mean(self, L: int, args: Mapping[str, FloatArray]) -> FloatArray | None:
        out = np.zeros((np.size(args["lam"]), (L + 1) ** 2))
        out[:, 0] = np.sqrt(4 * np.pi) * self.mean_intensity
        return out

    def support(self, args: Mapping[str, FloatArray]) -> NDArray[np.bool_]:
        return np.asarray((args["lam"] > 0) & (args["gamma"] > 0) & (np.abs(args["rho"]) < 1))

    def config(self) -> dict[str, Any]:
        return {"kind": self.kind, "mean_variance": self.mean_variance,
                "mean_intensity": self.mean_intensity}
