r"""Coefficients in the conventions of starry and jaxoplanet.starry, both ways.

bayesmap and starry describe the same physical star in the same sky frame with the
same spin sense (``shared/CONVENTIONS.md``, "Relation to starry and
jaxoplanet.starry"); they differ in the polar axis and normalisation of the basis.
starry's real harmonics take the line of sight at phase 0, body +x, as their polar
axis.  A starry map with coefficients :math:`y_{lm}` has the intensity

.. math::

    I(\mathbf n) = \frac{2}{\sqrt\pi} \sum_{l,m} y_{lm}\, R_{lm}(\mathbf n'),
    \qquad \mathbf n' = (n_y, n_z, n_x),

with **n** in the body frame and :math:`R_{lm}` the real orthonormal basis of
:mod:`bayesmap.sphere.harmonics`.  The map :math:`\mathbf n \mapsto \mathbf n'` is a proper
rotation (a cyclic permutation of the axes, by 120° about (1, 1, 1)), so each degree
transforms by itself, with a real orthogonal block :math:`M^l`,

.. math::

    R_{lm}(\mathbf n') = \sum_{m'} M^l_{mm'} R_{lm'}(\mathbf n),\qquad
    a_l = \frac{2}{\sqrt\pi}\,(M^l)^{\mathsf T} y_l,\qquad
    y_l = \frac{\sqrt\pi}{2}\, M^l a_l ,

for bayesmap's real coefficients *a*.  :math:`M^l` is built from the Wigner-D matrix of
that rotation (:func:`bayesmap.sphere.rotation.wigner_d`) in the complex basis and carried to
the real one; it is exact to rounding and cached per degree.

The other quantities, for the same star:

* inclination: starry's ``inc = π/2 − β`` (obliquity 0 puts the projected spin axis
  along sky +Y);
* rotational phase: starry's ``theta = ω (t − t0)``, with ω = 2π/P;
* flux: starry's flux is π·F, with F bayesmap's photometry (``design_matrix(...,
  kind="photometry") @ from_starry(y)``).  A uniform map with :math:`y_{00} = 1` has
  intensity 1/π and starry flux 1 (bayesmap's F = 1/π).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.sphere.harmonics import degree_of, real_to_complex
from bayesmap.sphere.rotation import wigner_d
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = ["basis_rotation", "from_starry", "to_starry"]

#: Intensity of a starry map per unit y_lm, in units of bayesmap's R_lm: I = (2/√π) Σ y R.
STARRY_SCALE = 2.0 / np.sqrt(np.pi)


@lru_cache(maxsize=64)
def _block(l: int) -> FloatArray:
    """M^l with R_lm(n') = Σ_m' M^l_mm' R_lm'(n), n' = (n_y, n_z, n_x); (2l+1, 2l+1), read-only.

    n' = Q⁻¹ n for the rotation Q = R_z(−π) R_y(−π/2) R_z(−π/2).  With the active
    convention Y_l^m(Q⁻¹ n) = Σ_m' D^l_m'm(Q) Y_l^m'(n) and
    D^l_m'm(α, β, γ) = e^{−im'α} d^l_m'm(β) e^{−imγ}, the complex harmonics transform
    by Dᵀ; the real basis is R = T Y with T unitary, so M = T Dᵀ T^H.
    """
    m = np.arange(-l, l + 1)
    D = (np.exp(1j * np.pi * m)[:, None] * wigner_d(l, -np.pi / 2)
         * np.exp(0.5j * np.pi * m)[None, :])
    # Column j of S holds the complex coefficients of the real basis function R_{l, j-l}: S = Tᵀ.
    eye = np.zeros((2 * l + 1, (l + 1) ** 2))
    eye[:, l * l :] = np.eye(2 * l + 1)
    T = real_to_complex(eye)[:, l * l :]
    M = T @ D.T @ T.conj().T
    out = np.ascontiguousarray(M.real)
    out.setflags(write=False)
    return out


def basis_rotation(l: int) -> FloatArray:
    r"""The real orthogonal block :math:`M^l`, with
    :math:`R_{lm}(\mathbf n') = \sum_{m'} M^l_{mm'} R_{lm'}(\mathbf n)`.

    Parameters
    ----------
    l : int
        Degree, ``l >= 0``.

    Returns
    -------
    ndarray, shape (2l+1, 2l+1)
        Rows ``m`` and columns ``m'`` from ``-l`` to ``l``; read-only (cached).
    """
    return _block(_validate.degree(l, "l"))


def _coefficients(x: ArrayLike, name: str) -> tuple[FloatArray, int]:
    """A real finite array (..., (L+1)**2) and its L, or a ValueError saying what was expected."""
    arr = _validate.real_array(x, name)
    if arr.ndim == 0:
        raise ValueError(f"expected {name} of shape (..., (L+1)**2); got a scalar")
    try:
        L = degree_of(arr.shape[-1])
    except ValueError:
        raise ValueError(
            f"expected {name} with a last axis of length (L+1)**2 (1, 4, 9, 16, ...); "
            f"got shape {arr.shape}"
        ) from None
    return arr, L


def _apply(c: FloatArray, L: int, *, transpose: bool, scale: float) -> FloatArray:
    out = np.empty_like(c)
    for l in range(L + 1):
        M = _block(l)
        sl = slice(l * l, (l + 1) ** 2)
        # row vectors: a_l = s Mᵀ y_l  <=>  a = y @ M ;  y_l = s M a_l  <=>  y = a @ Mᵀ
        out[..., sl] = scale * (c[..., sl] @ (M if transpose else M.T))
    return out


def from_starry(y: ArrayLike) -> FloatArray:
    r"""bayesmap's real coefficients of the map that starry describes by ``y``.

    .. math:: a_l = \frac{2}{\sqrt\pi}\,(M^l)^{\mathsf T} y_l

    Parameters
    ----------
    y : array_like, shape (..., (L+1)**2)
        starry / jaxoplanet.starry coefficients, flat index ``l**2 + l + m`` (as
        ``Ylm.todense()``), not normalised to :math:`y_{00} = 1`; leading axes are a batch.

    Returns
    -------
    ndarray, shape (..., (L+1)**2)
        Real coefficients in bayesmap's basis, the same intensity function of the body
        direction.  For the same star, set starry's ``inc = π/2 − β`` and
        ``theta = 2π (t − t0)/P``; then starry's flux is π times
        ``design_matrix(L, beta, t, P, t0, kind="photometry") @ from_starry(y)``.

    Raises
    ------
    ValueError
        A last axis whose length is not a perfect square, a scalar, complex,
        non-numeric or non-finite input.
    """
    c, L = _coefficients(y, "y")
    return _apply(c, L, transpose=True, scale=STARRY_SCALE)


def to_starry(coeffs: ArrayLike) -> FloatArray:
    r"""starry / jaxoplanet.starry coefficients of a bayesmap map; the inverse of
    :func:`from_starry`.

    .. math:: y_l = \frac{\sqrt\pi}{2}\, M^l a_l

    Parameters
    ----------
    coeffs : array_like, shape (..., (L+1)**2)
        bayesmap's real coefficients; leading axes are a batch.

    Returns
    -------
    ndarray, shape (..., (L+1)**2)
        starry's :math:`y_{lm}` at flat index ``l**2 + l + m``
        (``jaxoplanet.starry.Ylm.from_dense(to_starry(coeffs), normalize=False)``).  They
        are not divided by :math:`y_{00}`.  Mind that ``Ylm.from_dense`` does divide by
        default, which rescales the flux to :math:`y_{00} = 1`; with
        ``normalize=False`` there, ``Surface`` (``normalize=True``, its default) keeps
        :math:`y_{00}` as the amplitude and the flux is unchanged.  A uniform bayesmap map
        ``a_00 = 2√π`` (I = 1) has :math:`y_{00} = π`.

    Raises
    ------
    ValueError
        A last axis whose length is not a perfect square, a scalar, complex,
        non-numeric or non-finite input.
    """
    c, L = _coefficients(coeffs, "coeffs")
    return _apply(c, L, transpose=False, scale=1.0 / STARRY_SCALE)
