r"""Where the spot is: the darkest visible point of a map, and the spot of each exact map draw.

A map's spot is its darkest point among the latitudes ever visible at the inclination
(:func:`darkest_point`).  An exact posterior draw of the map moves that point by one
Newton step (:func:`spot_position`), so the spread of the spot over draws includes the
map's own conditional uncertainty.  Positions are (latitude, longitude) in
radians, in the conventions of :mod:`bayesmap.sphere.harmonics`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.sphere.harmonics import basis, degree_of, lat_lon_grid
from bayesmap.util.types import FloatArray

__all__ = ["darkest_point", "spot_position"]


def darkest_point(coeffs: ArrayLike, betas: ArrayLike | None = None, *, nlat: int = 45,
                  nlon: int = 90) -> tuple[FloatArray, FloatArray]:
    """Darkest point (latitude, longitude in radians) of each map, among the latitudes ever
    visible at its β.

    ``coeffs`` is (n,) or (K, n); ``betas`` broadcasts to (K,) (``None``: the whole sphere).
    This is the one spot finder of the package: summaries, the run file, the plots and
    the report all use it.

    A point at latitude φ comes into view at some phase iff φ > β − π/2.  The cap that
    never faces the observer is constrained by the prior alone; its random dark patches
    are not detections, so they are excluded.  A coarse (nlat × nlon) search is refined twice
    on 7 × 7 grids (± one coarse cell in thirds, then ± a third in ninths), so positions
    resolve to ~0.4° (not 4°).
    """
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=float))
    L = degree_of(coeffs.shape[-1])
    b = (np.full(coeffs.shape[0], -np.pi / 2) if betas is None
         else np.asarray(betas, dtype=float).reshape(-1))
    betas = np.broadcast_to(b, (coeffs.shape[0],))
    lat, lon = lat_lon_grid(nlat, nlon)
    Y = basis(L, lat[:, None], lon[None, :]).reshape(-1, (L + 1) ** 2)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    vals = coeffs @ Y.T
    hidden = LA.ravel()[None, :] <= (betas[:, None] - np.pi / 2)
    idx = np.argmin(np.where(hidden, np.inf, vals), axis=1)
    lat0, lon0 = LA.ravel()[idx], LO.ravel()[idx]
    out_lat, out_lon = lat0.copy(), lon0.copy()
    # ± one cell at a third of a cell, then ± a third at a ninth
    for scale in (1.0 / 3.0, 1.0 / 9.0):
        off = np.linspace(-3.0, 3.0, 7) * scale
        for sl in np.array_split(np.arange(lat0.size), max(1, lat0.size // 200)):
            fla = np.clip(out_lat[sl, None, None] + off[None, :, None] * (np.pi / nlat),
                          -np.pi / 2, np.pi / 2)
            flo = out_lon[sl, None, None] + off[None, None, :] * (2 * np.pi / nlon)
            fla, flo = np.broadcast_arrays(fla, flo)
            v = np.einsum("sijn,sn->sij", basis(L, fla, flo), coeffs[sl])
            v = np.where(fla <= betas[sl, None, None] - np.pi / 2, np.inf, v).reshape(len(sl), -1)
            k = np.argmin(v, axis=1)
            out_lat[sl] = fla.reshape(len(sl), -1)[np.arange(len(sl)), k]
            out_lon[sl] = flo.reshape(len(sl), -1)[np.arange(len(sl)), k]
    out_lon = np.angle(np.exp(1j * out_lon))
    return out_lat, out_lon


def _tangent_points(lat0: FloatArray, lon0: FloatArray, x: FloatArray,
                    y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Latitude and longitude of the points at tangent offsets (x east, y north; radians) of
    (lat0, lon0).

    The exponential map of the sphere: a great-circle step of length √(x² + y²), valid at the
    poles too.
    """
    cl, sl, co, so = np.cos(lat0), np.sin(lat0), np.cos(lon0), np.sin(lon0)
    n0 = np.stack([cl * co, cl * so, sl], axis=-1)
    east = np.stack([-so, co, np.zeros_like(co)], axis=-1)
    north = np.stack([-sl * co, -sl * so, cl], axis=-1)
    rho = np.hypot(x, y)
    sinc = np.where(rho > 0, np.sin(rho) / np.where(rho > 0, rho, 1.0), 1.0)
    n = np.cos(rho)[..., None] * n0 + sinc[..., None] * (x[..., None] * east + y[..., None] * north)
    return np.arcsin(np.clip(n[..., 2], -1.0, 1.0)), np.arctan2(n[..., 1], n[..., 0])


#: finite-difference step (radians) of :func:`spot_position`; maps with L <= 60 vary on scales >= 3°
_FD_STEP = 0.01
#: longest step (radians) :func:`spot_position` moves a draw's spot from its conditional mean's
_MAX_SHIFT = 0.5


def spot_position(means: ArrayLike, draws: ArrayLike, betas: ArrayLike | None = None, *,
                  start: tuple[FloatArray, FloatArray] | None = None
                  ) -> tuple[FloatArray, FloatArray]:
    r"""The spot position of each exact draw (latitude, longitude in radians), near its
    conditional mean's.

    ``means`` and ``draws`` are (K, n): the conditional posterior mean of the map and one exact
    draw from the same conditional Gaussian.  The spot of the mean is its darkest visible point
    x₀ (:func:`darkest_point`).  The draw's map is m + e, e the conditional error; its minimum
    near x₀ solves ∇m + ∇e = 0, which to first order in e is one Newton step,

    .. math::  x = x_0 - H_m^{-1}\,\nabla(m + e)(x_0),

    with H_m the mean map's Hessian at x₀ (tangent-plane coordinates, central differences).
    The spread of x over draws is Cov = H⁻¹ Cov(∇e) H⁻¹: the map's own conditional uncertainty
    on the spot position, which the spread of x₀ over the sampled parameters does not contain.
    The step is local by construction: a dark patch that the prior allows far from the spot
    does not capture it (the minimum of a draw over the whole star would; module notes of
    :mod:`bayesmap.output.summaries`).  Where H_m is not positive definite (x₀ on the edge of the
    visible region, a flat minimum), its eigenvalues are floored at a tenth of the largest, and
    a step is never longer than ``_MAX_SHIFT``.  ``start`` passes x₀ (latitudes, longitudes) when
    the caller has already found it.
    """
    means = np.atleast_2d(np.asarray(means, dtype=float))
    draws = np.atleast_2d(np.asarray(draws, dtype=float))
    if means.shape != draws.shape:
        raise ValueError(f"expected means and draws of one shape; got {means.shape} "
                         f"and {draws.shape}")
    L = degree_of(means.shape[-1])
    lat0, lon0 = (darkest_point(means, betas) if start is None
                  else (np.asarray(a, dtype=float) for a in start))
    h = _FD_STEP
    o = np.array([-h, 0.0, h])
    X, Y = (np.broadcast_to(a, (lat0.size, 3, 3)) for a in np.meshgrid(o, o, indexing="xy"))
    # (K, 3, 3), [y index, x index]
    la, lo = _tangent_points(lat0[:, None, None], lon0[:, None, None], X, Y)
    B = basis(L, la, lo)
    fm = np.einsum("kijn,kn->kij", B, means)
    fd = np.einsum("kijn,kn->kij", B, draws)
    g = np.stack([(fd[:, 1, 2] - fd[:, 1, 0]) / (2 * h), (fd[:, 2, 1] - fd[:, 0, 1]) / (2 * h)],
                 axis=-1)
    hxx = (fm[:, 1, 2] - 2 * fm[:, 1, 1] + fm[:, 1, 0]) / h**2
    hyy = (fm[:, 2, 1] - 2 * fm[:, 1, 1] + fm[:, 0, 1]) / h**2
    hxy = (fm[:, 2, 2] - fm[:, 2, 0] - fm[:, 0, 2] + fm[:, 0, 0]) / (4 * h * h)
    H = np.stack([np.stack([hxx, hxy], -1), np.stack([hxy, hyy], -1)], -2)
    w, V = np.linalg.eigh(H)
    w = np.maximum(w, 0.1 * np.maximum(w[:, -1:], np.finfo(float).tiny))
    step = -np.einsum("kab,kb,kcb,kc->ka", V, 1.0 / w, V, g)
    norm = np.hypot(step[:, 0], step[:, 1])
    step *= np.minimum(1.0, _MAX_SHIFT / np.maximum(norm, np.finfo(float).tiny))[:, None]
    return _tangent_points(lat0, lon0, step[:, 0], step[:, 1])
