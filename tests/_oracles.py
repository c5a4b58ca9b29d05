"""Independent oracles shared by the tests: written from CONVENTIONS.md, not from bayesmap."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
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


def hemisphere_rule(L: int) -> tuple[np.ndarray, np.ndarray]:
    """Sky directions v (npts, 3) on the visible hemisphere and weights with sum = 2 pi."""
    nu, npsi = L + 6, 2 * L + 8
    u, w = np.polynomial.legendre.leggauss(nu)
    u, w = 0.5 * (u + 1.0), 0.5 * w
    psi = np.arange(npsi) * (2.0 * np.pi / npsi)
    U, PSI = np.meshgrid(u, psi, indexing="ij")
    s = np.sqrt(1.0 - U**2)
    v = np.stack([U, s * np.cos(PSI), s * np.sin(PSI)], axis=-1).reshape(-1, 3)
    wt = (w[:, None] * np.full(npsi, 2.0 * np.pi / npsi)).ravel()
    return v, wt


def limb_profile(mu: np.ndarray, u: tuple[float, ...]) -> np.ndarray:
    """l(mu) = [1 - sum_k u_k (1 - mu)^k] / N(u), N(u) = 1 - sum_k 2 u_k / ((k+1)(k+2))
    (CONVENTIONS.md)."""
    num = 1.0 - sum(uk * (1.0 - mu) ** k for k, uk in enumerate(u, start=1))
    norm = 1.0 - sum(2.0 * uk / ((k + 1) * (k + 2)) for k, uk in enumerate(u, start=1))
    return num / norm


def oracle_design(L: int, beta: float, times: np.ndarray, period: float, t0: float,
                  limb_darkening: tuple[float, ...] = ()) -> dict[str, np.ndarray]:
    """Brute-force design matrices {"x", "y", "flux"}, each (N, (L+1)^2), by quadrature.

    The integrand carries the limb-darkening profile l(mu); the rule is exact for it (after
    the psi-integral the integrand is a polynomial in mu of degree <= L + K + 2).
    """
    v, wt = hemisphere_rule(L + len(limb_darkening))
    mu = v[:, 0]
    wt = wt * limb_profile(mu, tuple(limb_darkening))
    out: dict[str, list[np.ndarray]] = {"x": [], "y": [], "flux": []}
    for t in times:
        phase = 2.0 * np.pi * (t - t0) / period
        R = Rotation.from_rotvec([0.0, beta, 0.0]) * Rotation.from_rotvec([0.0, 0.0, phase])
        n = R.apply(v, inverse=True)  # body direction seen at sky direction v
        colat = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
        lon = np.arctan2(n[:, 1], n[:, 0])
        Yb = real_basis(L, colat, lon)  # (npts, n)
        out["flux"].append((wt * mu) @ Yb / np.pi)
        out["x"].append((wt * mu * v[:, 1]) @ Yb / np.pi)
        out["y"].append((wt * mu * v[:, 2]) @ Yb / np.pi)
    return {k: np.array(val) for k, val in out.items()}


def oracle_rv(L: int, beta: float, times: np.ndarray, period: float, t0: float,
              equatorial_velocity: float, convective_blueshift: float = 0.0,
              limb_darkening: tuple[float, ...] = ()) -> dict[str, np.ndarray]:
    """Brute-force RV rows by quadrature of I l(mu) mu v_los over the visible hemisphere.

    v_los = -(w x r)_x v_eq with the spin axis w = R_y(beta) z in the sky frame (observer on +x,
    positive receding, m/s from v_eq in km/s), and the convective term -dV_c mu.  Returns
    {"linear": rows of (1/pi) int I l mu (v_los - dV_c mu) dS, "flux": the flux rows}, each
    (N, (L+1)^2); the exact RV of a map a is (linear @ a) / (flux @ a).
    """
    v, wt = hemisphere_rule(L + len(limb_darkening) + 2)
    mu = v[:, 0]
    wt = wt * limb_profile(mu, tuple(limb_darkening))
    axis = np.array([np.sin(beta), 0.0, np.cos(beta)])
    v_los = -np.cross(axis, v)[:, 0] * 1000.0 * equatorial_velocity
    los = v_los - convective_blueshift * mu
    lin, flux = [], []
    for t in times:
        phase = 2.0 * np.pi * (t - t0) / period
        R = Rotation.from_rotvec([0.0, beta, 0.0]) * Rotation.from_rotvec([0.0, 0.0, phase])
        n = R.apply(v, inverse=True)
        Yb = real_basis(L, np.arccos(np.clip(n[:, 2], -1.0, 1.0)), np.arctan2(n[:, 1], n[:, 0]))
        lin.append((wt * mu * los) @ Yb / np.pi)
        flux.append((wt * mu) @ Yb / np.pi)
    return {"linear": np.array(lin), "flux": np.array(flux)}


def complex_whitened_columns(W, p0, pf, T):
    """Pᵀ of :class:`bayesmap.model.evidence.WhitenedColumns` from the *complex* frequency factors.

    The independent path of the tests (it used to live in WhitenedColumns itself): the factors
    of :func:`~bayesmap.model.evidence.frequency_factors` on the kernels with their phase,
    turned (u = T u_f), and per frequency Re(Λ_f u) and −Im(Λ_f u) written in the rows the
    real path uses (f = 0, then per f ≥ 1 the A then the B columns, then the nuisances).
    """
    if T is not None:
        p0, pf = T @ p0, np.einsum("Kab,Kfbj->Kfaj", T, pf)
    Z0 = np.swapaxes(p0, 1, 2) @ W.A0T
    Z = np.swapaxes(pf, 2, 3) @ W.LamT
    K_, k, _ = Z0.shape
    L = Z.shape[1]
    rows = [Z0[:, : min(k, L + 1)]]
    for f in range(L):
        kj = min(k, L - f)
        rows += [Z[:, f, :kj].real, -Z[:, f, :kj].imag]
    rows.append(np.broadcast_to(W.PnT, (K_,) + W.PnT.shape))
    return np.concatenate(rows, axis=1)
