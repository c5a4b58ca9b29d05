"""Independent oracles shared by the tests: written from CONVENTIONS.md, not from bayesmap."""

from __future__ import annotations

import numpy as np
from scipy.special import sph_harm_y

SQRT2 = np.sqrt(2.0)


def lm_list(L: int) -> list[tuple[int, int]]:
    """(l, m) in the flat order n = l^2 + l + m, written out independently."""
    return [(l, m) for l in range(L + 1) for m in range(-l, l + 1)]


def real_basis(L: int, colat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Real orthonormal basis of CONVENTIONS.md from scipy's complex Y_l^m; shape (..., n)."""
    colat = np.asarray(colat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    cols = []
    for l, m in lm_list(L):
        if m == 0:
            cols.append(sph_harm_y(l, 0, colat, lon).real)
        elif m > 0:
            cols.append(SQRT2 * (-1.0) ** m * sph_harm_y(l, m, colat, lon).real)
        else:
            cols.append(SQRT2 * (-1.0) ** (-m) * sph_harm_y(l, -m, colat, lon).imag)
    return np.stack(cols, axis=-1)
