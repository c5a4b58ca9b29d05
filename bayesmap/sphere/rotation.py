r"""Small Wigner-d matrices by the Δ = d(π/2) decomposition.

Convention (binding): :math:`d^l_{mm'}(\beta) = \langle l m|e^{-i\beta J_y}|l m'\rangle`,
the same as ``sympy.physics.quantum.spin.Rotation.d``; rows are ``m`` and columns
``m'``, both ``-l..l``.

Writing a rotation about *y* as a rotation about *z* conjugated by quarter turns,

.. math::

    d^l_{mm'}(\beta) = \sum_{k=-l}^{l} \Delta^l_{km}\,\Delta^l_{km'}\,
                       \cos\!\Big(\tfrac{\pi}{2}(m - m') - k\beta\Big),
    \qquad \Delta^l = d^l(\pi/2),

which is the paper's Appendix A.1 factorisation :math:`d = [D_1 D_2(\beta)]^T` in real
form.  β enters only through :math:`e^{-ik\beta}`, so the derivative is exact and cheap:

.. math::

    \partial_\beta d^l_{mm'} = \sum_k k\,\Delta^l_{km}\Delta^l_{km'}
                               \sin\!\Big(\tfrac{\pi}{2}(m-m') - k\beta\Big).

Δ is built by the recursion of Trapani & Navaza (2006) in degree, then filled by its
symmetries.  It is independent of β and cached.  No factorial sums are used.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["delta", "wigner_d", "wigner_d_derivative"]


@lru_cache(maxsize=8)
def _delta_table(lmax: int) -> tuple[FloatArray, ...]:
    """Δ^l = d^l(π/2) for l = 0..lmax, each (2l+1, 2l+1), indexed [m+l, m'+l]."""
    out: list[FloatArray] = [np.ones((1, 1))]
    # Quarter plane q[m, m'] for 0 <= m, m' <= l, carried from degree to degree.
    q = np.ones((1, 1))
    for l in range(1, lmax + 1):
        new = np.zeros((l + 1, l + 1))
        mp = np.arange(1, l + 1)
        # Top row m = l (T&N eqs. 9 and 10).
        new[l, 0] = -np.sqrt((2 * l - 1) / (2 * l)) * q[l - 1, 0]
        new[l, 1:] = np.sqrt(l * (2 * l - 1) / (2.0 * (l + mp) * (l + mp - 1))) * q[l - 1, mp - 1]
        # Downward in m (T&N eq. 11), all m' at once.
        mm = np.arange(l + 1)
        for m in range(l - 1, -1, -1):
            t1 = 2.0 * mm / np.sqrt((l - m) * (l + m + 1.0)) * new[m + 1]
            t2 = 0.0
            if m + 2 <= l:
                t2 = np.sqrt((l - m - 1.0) * (l + m + 2.0) / ((l - m) * (l + m + 1.0))) * new[m + 2]
            new[m] = t1 - t2
        q = new
        full = np.zeros((2 * l + 1, 2 * l + 1))
        full[l:, l:] = q
        m_idx = np.arange(1, l + 1)
        # Δ_{-m, m'} = (-1)^(l+m') Δ_{m, m'};  Δ_{m, -m'} = (-1)^(l+m) Δ_{m, m'}
        full[l - m_idx, l:] = q[m_idx, :] * (-1.0) ** (l + np.arange(l + 1))[None, :]
        mrow = np.arange(-l, l + 1)
        full[:, l - m_idx] = full[:, l + m_idx] * (-1.0) ** (l + np.abs(mrow))[:, None]
        out.append(full)
    return tuple(out)


def delta(l: int) -> FloatArray:
    """Δ^l = d^l(π/2), shape (2l+1, 2l+1), rows m and columns m' from -l to l (cached)."""
    l = _validate.degree(l, "l")
    lmax = max(8, 1 << (l.bit_length()))
    return _delta_table(lmax)[l]


def _phase_tables(l: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    m = np.arange(-l, l + 1)
    diff = (m[:, None] - m[None, :]) % 4
    P = np.array([1.0, 0.0, -1.0, 0.0])[diff]  # cos(pi/2 (m - m'))
    Q = np.array([0.0, 1.0, 0.0, -1.0])[diff]  # sin(pi/2 (m - m'))
    return m.astype(np.float64), P, Q


def _angle_array(beta: ArrayLike) -> FloatArray:
    return _validate.real_array(beta, "beta")


def wigner_d(l: int, beta: ArrayLike) -> FloatArray:
    """Small Wigner-d matrix :math:`d^l(\\beta)`.

    Parameters
    ----------
    l : int
        Degree, ``l >= 0``.
    beta : float or array_like
        Rotation angle(s) about *y* in radians; any real value.

    Returns
    -------
    ndarray, shape ``beta.shape + (2l+1, 2l+1)``
        Rows ``m`` and columns ``m'`` from ``-l`` to ``l``.

    Raises
    ------
    ValueError
        If ``l`` is not a non-negative integer or ``beta`` is not finite.
    """
    D = delta(l)
    b = _angle_array(beta)
    k, P, Q = _phase_tables(_validate.degree(l, "l"))
    kb = b[..., None] * k
    # sum_k Δ_km Δ_km' [P cos(kβ) + Q sin(kβ)]
    C = np.einsum("km,...k,kn->...mn", D, np.cos(kb), D)
    S = np.einsum("km,...k,kn->...mn", D, np.sin(kb), D)
    return P * C + Q * S


def wigner_d_derivative(l: int, beta: ArrayLike) -> FloatArray:
    """Analytic derivative :math:`\\partial d^l(\\beta)/\\partial\\beta`, same shape as
    :func:`wigner_d`."""
    D = delta(l)
    b = _angle_array(beta)
    k, P, Q = _phase_tables(_validate.degree(l, "l"))
    kb = b[..., None] * k
    C = np.einsum("km,...k,kn->...mn", D, k * np.cos(kb), D)
    S = np.einsum("km,...k,kn->...mn", D, k * np.sin(kb), D)
    return -P * S + Q * C
