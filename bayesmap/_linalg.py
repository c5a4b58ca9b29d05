"""Small dense linear algebra used by the evidence (kept apart so that ``linear`` reads as the model)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["pivoted_row_factor"]


def pivoted_row_factor(F: NDArray[Any]) -> NDArray[Any]:
    """Factor ``P`` with ``F F^H = P P^H`` by Gram–Schmidt over the rows of F, largest first.

    F has shape (..., h, n) with few rows h.  Pivoting on the largest remaining row makes
    the factorisation rank-revealing: a row that is (numerically) a combination of the
    others leaves a residual of size ε‖F‖, whose column in P then contributes only
    (ε‖F‖)² to ``S = I + P^H G P``.  Without pivoting a near-zero first row would pick a
    noise direction and smear a large row over two columns (cancellation at ε‖F‖²).
    """
    batch, (h, n) = F.shape[:-2], F.shape[-2:]
    X = np.array(F, copy=True).reshape(-1, h, n)
    P = np.zeros((X.shape[0], h, h), dtype=X.dtype)
    rows = np.arange(X.shape[0])
    for i in range(h):
        norms = np.sum(X.real**2 + X.imag**2, axis=-1) if np.iscomplexobj(X) else np.sum(X * X, axis=-1)
        piv = np.argmax(norms, axis=-1)
        nrm = np.sqrt(norms[rows, piv])
        q = X[rows, piv] / np.where(nrm > 0, nrm, 1.0)[:, None]  # (B, n); a zero row stays zero
        c = (X @ np.conj(q)[:, :, None])[..., 0]  # (B, h)
        P[:, :, i] = c
        X -= c[:, :, None] * q[:, None, :]
    return P.reshape(batch + (h, h))
