r"""The paper's grid-MAP estimator and the evidence on a grid of β (paper Sec. 3.2).

The estimator is the minimiser over a β grid of
:math:`\min_{\mathbf a}[\|\mathbf y - A\mathbf a\|^2_{D^{-1}} + \mathbf a^T\Sigma^{-1}\mathbf a]
= \mathbf y^T C^{-1}\mathbf y` (:meth:`bayesmap.SurfaceModel.misfit`), i.e. the evidence
without its log-determinant (Occam) term, at fixed hyperparameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.model.surface import SurfaceModel
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["GridMAP", "evidence_curve", "grid_map"]


@dataclass(frozen=True)
class GridMAP:
    """The paper's estimator on a β grid, with the evidence for comparison.

    ``objective`` is the minimised penalised misfit y^T C^{-1} y per β (paper eq. for
    ŝ_β); ``beta_hat`` its arg-min and ``coeffs`` the MAP surface there.
    """

    betas: FloatArray
    objective: FloatArray
    log_evidence: FloatArray
    beta_hat: float
    coeffs: FloatArray


def evidence_curve(model: SurfaceModel, betas: ArrayLike, *args: Any, **kwargs: Any) -> FloatArray:
    """Log evidence over a grid of β, the other model arguments fixed (positional or by name)."""
    b = _validate.real_array(betas, "betas", ndim=1)
    return np.asarray(model.log_evidence(b, *args, **kwargs))


def grid_map(model: SurfaceModel, betas: ArrayLike, lam: float | None = None,
             gamma: float | None = None, kappa: float | None = None,
             **arguments: float) -> GridMAP:
    """The paper's grid-MAP estimator (β̂, ŝ_β̂) at fixed hyperparameters (Sec. 3.2).

    ``lam``, ``gamma``, ``kappa`` are the GMRF prior's; a model with another prior or more
    parameters takes its fixed arguments by name in ``arguments``.
    """
    named = {k: v for k, v in (("lam", lam), ("gamma", gamma), ("kappa", kappa)) if v is not None}
    named.update(arguments)
    b = _validate.latitude_of_sub_observer(_validate.real_array(betas, "betas", ndim=1))
    if b.size == 0:
        raise ValueError("expected at least one beta in the grid; got none")
    obj = np.asarray(model.misfit(beta=b, **named))
    i = int(np.argmin(obj))
    return GridMAP(b, obj, np.asarray(model.log_evidence(beta=b, **named)), float(b[i]),
                   model.posterior(beta=float(b[i]), **named).mean)
