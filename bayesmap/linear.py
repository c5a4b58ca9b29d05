r"""The linear-Gaussian core: the map marginalised analytically (paper Sec. 3.2).

Model: :math:`\mathbf y = A(\beta)\mathbf a + \mathbf n`, :math:`\mathbf n\sim N(0, D)`,
:math:`\mathbf a\sim N(0, \Sigma)` with Σ from :func:`bayesmap.prior.prior_variance`.
The evidence is :math:`\log N(\mathbf y; 0, C)`, :math:`C = D + A\Sigma A^T`.

Structure.  Every channel row is :math:`(p_k\otimes w_k)^T B(\beta)` (projection of (X, Y, F)
times the real sinusoids), so :math:`A = \tilde W B`: :math:`\tilde W` (N × r) holds all the
time dependence, *B* all the β dependence.  Once: :math:`G = \tilde W^T D^{-1}\tilde W =
\mathcal L\mathcal L^T` (eigendecomposition, rank q), :math:`\mathbf v = \mathcal L^{+}\tilde
W^T D^{-1}\mathbf y` and the residual χ²₀.  Per evaluation the frequency-domain prior
covariance :math:`M = B\Sigma B^T` (block-diagonal by order) is factored through its square
root, :math:`M = RR^T`, by a pivoted Gram–Schmidt of :math:`B_f\Sigma_f^{1/2}`; with
:math:`S = I + R^T G R`, :math:`\log N(\mathbf y;0,C) = -\tfrac12[\chi^2_0 + |\mathbf v|^2 -
\mathbf w^T S^{-1}\mathbf w + \log|D| + \log|S| + N\log 2\pi]`, :math:`\mathbf w = R^T\mathcal L\mathbf v`,
by Woodbury and the determinant lemma: O(L³) per call, independent of N, with no N × N
matrix and no explicit inverse.  *R* is rank-revealing, so the exact rank deficiencies
at β = 0 and π/2 stay exactly zero (forming I + LᵀML directly loses ~1e-4 of the log
evidence at λ = 1e-6 pole-on).  The position angle Ω and the angular radius θ★ only
turn and scale the astrometric rows of *R*, and the linear nuisances
(:mod:`bayesmap.nuisances`) add fixed columns to W̃ and a fixed block to *R*: all stay
N-independent.  The conditional posterior uses the whitened form
(:func:`bayesmap._linalg.gaussian_posterior`), exact draws by Matheron's rule.  The
paper's grid-MAP estimator (:mod:`bayesmap.gridmap`) minimises :meth:`SurfaceModel.misfit`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap import _validate
from bayesmap._linalg import Posterior, gaussian_posterior, nuisance_gaussian, pivoted_row_factor
from bayesmap._types import FloatArray
from bayesmap.data import AliasingWarning, AlongScanData, AstrometricData, Channel, PhotometricData
from bayesmap.distributions import Cosine
from bayesmap.forward import cos_row, projected_design, rotated_kernels, sensitivity, sin_row, sinusoids
from bayesmap.harmonics import n_packed, packed_index
from bayesmap.kernels import CHANNELS
from bayesmap.nuisances import DEFAULT_SCALE as DEFAULT_NUISANCE_SCALE
from bayesmap.nuisances import NuisancePosterior, Nuisances
from bayesmap.nuisances import build as build_nuisances
from bayesmap.nuisances import from_record as nuisances_from_record
from bayesmap.parameters import PARAMETERS, Parameter
from bayesmap.prior import DEFAULT_MEAN_VARIANCE, batched_degree_variance

# |v|² below this keeps the cancellation of the fast evidence path under ~1e-8 (absolute)
_CANCELLATION_SAFE = 1e8

__all__ = ["Posterior", "SurfaceModel"]


class SurfaceModel:
    """Marginal likelihood and conditional posterior of a surface map, for any channels.

    Parameters
    ----------
    L : int
        Maximum degree.
    period : float
        Rotation period (> 0), in the units of the data times.
    t0 : float
        Reference epoch: sub-observer longitude 0 at ``t0``.
    astrometry : AstrometricData, optional
    photometry : PhotometricData, optional
    along_scan : AlongScanData, optional
        Gaia-like along-scan abscissae (sky frame), in mas with ``angular_radius``; the
        five standard nuisances are marginalised by default.
    channels : sequence of Channel, optional
        Further channels.
    mean_variance : float, optional
        Prior variance of the l = 0 coefficient (see :mod:`bayesmap.prior`).
    sky_orientation : bool, optional
        Sample the position angle Ω and β over [−π/2, π/2].  Default: exactly when a
        channel is on sky axes (``frame="sky"``, e.g. ``along_scan``).  Photometry alone
        cannot see Ω nor the sign of β: (β, Ω) and (−β, Ω + π) with the map mirrored
        give the same light curve; astrometry sees the sense in which the photocentre
        turns and tells them apart.  Astrometry alone has its own exact symmetry:
        (β, Ω + π) with the map's l ≥ 1 part negated (a dark spot for a bright one)
        gives the same abscissae, so the map's sign needs photometry.
    angular_radius : float, optional
        θ★ in mas: astrometric inputs are then in mas.  Fixed unless given a prior.
    nuisances, nuisance_columns, nuisance_scale
        Linear nuisances marginalised with the map (:mod:`bayesmap.nuisances`): ``None``
        (the five standard ones for along-scan data), True (also x/y offsets for 2-D
        astrometry), False, or a :class:`~bayesmap.nuisances.Nuisances`; extra columns by
        name; the prior width factor.

    Raises
    ------
    ValueError
        No data, bad L or period.  A channel with fewer than 2L+1 epochs warns
        (:class:`~bayesmap.data.AliasingWarning`): the evidence stays exact, but
        degree L cannot be resolved without aliasing.
    """

    def __init__(self, L: int, period: float = 1.0, t0: float = 0.0,
                 astrometry: AstrometricData | None = None, photometry: PhotometricData | None = None,
                 *, along_scan: AlongScanData | None = None, channels: Sequence[Channel] = (),
                 mean_variance: float = DEFAULT_MEAN_VARIANCE, sky_orientation: bool | None = None,
                 angular_radius: float | None = None, nuisances: bool | Nuisances | None = None,
                 nuisance_columns: Mapping[str, ArrayLike] | None = None,
                 nuisance_scale: float = DEFAULT_NUISANCE_SCALE) -> None:
        self.L = _validate.degree(L)
        self.period = _validate.positive_scalar(period, "period")
        self.t0 = _validate.finite_scalar(t0, "t0")
        self.mean_variance = _validate.positive_scalar(mean_variance, "mean_variance")
        if astrometry is not None and not isinstance(astrometry, AstrometricData):
            raise TypeError(f"expected astrometry to be AstrometricData; got {type(astrometry).__name__}")
        if photometry is not None and not isinstance(photometry, PhotometricData):
            raise TypeError(f"expected photometry to be PhotometricData; got {type(photometry).__name__}")
        self.astrometry = astrometry
        self.photometry = photometry
        chans: list[Channel] = []
        if astrometry is not None:
            chans.extend(astrometry.channels())
        if photometry is not None:
            chans.extend(photometry.channels())
        if along_scan is not None:
            if not isinstance(along_scan, AlongScanData):
                raise TypeError(f"expected along_scan to be AlongScanData; got {type(along_scan).__name__}")
            chans.extend(along_scan.channels())
        for c in channels:
            if not isinstance(c, Channel):
                raise TypeError(f"expected Channel objects in channels; got {type(c).__name__}")
            chans.append(c)
        if not chans:
            raise ValueError("expected at least one of astrometry, photometry or channels; got none")
        self.channels: tuple[Channel, ...] = tuple(chans)
        frames = {c.frame for c in self.channels if np.any(c.projection[:, :2] != 0)}
        if frames == {"spin", "sky"}:
            raise ValueError("expected astrometry in one frame: got channels with the spin axis along +Y "
                             "(frame 'spin', e.g. AstrometricData) and channels on sky axes (frame 'sky', e.g. "
                             "along-scan data) together")
        self.sky = ("sky" in frames) if sky_orientation is None else bool(sky_orientation)
        if not self.sky and "sky" in frames:
            raise ValueError("expected sky_orientation=True (or None) for channels on sky axes (frame 'sky')")
        if self.sky:  # either pole may face us, and the spin axis points anywhere on the sky
            self.parameters = (replace(PARAMETERS["beta"], prior=Cosine(-np.pi / 2, np.pi / 2)),
                               PARAMETERS["position_angle"], *type(self).parameters[1:])
        if angular_radius is not None:  # astrometry in mas: θ★ scales its rows (fixed unless given a prior)
            theta = _validate.positive_scalar(angular_radius, "angular_radius")
            self.parameters = (*self.parameters, replace(PARAMETERS["angular_radius"], fixed=theta))
        self.angular_radius = None if angular_radius is None else float(angular_radius)
        self.y = np.concatenate([c.values for c in self.channels])
        if isinstance(nuisances, Nuisances):
            self.nuisances = nuisances
        else:
            self.nuisances = build_nuisances(
                self.channels, self.y, astrometry=astrometry, along_scan=along_scan,
                offsets=(along_scan is not None) if nuisances is None else bool(nuisances),
                extra=nuisance_columns, scale=nuisance_scale)
        if self.L == 0 and frames:  # some channel is astrometric
            warnings.warn("degree L=0: astrometry sees no degree-0 harmonic and carries no information; use L >= 1",
                          AliasingWarning, stacklevel=2)
        for c in self.channels:
            if c.size < 2 * self.L + 1:
                warnings.warn(
                    f"channel {c.name!r} has {c.size} epochs, fewer than 2L+1 = {2 * self.L + 1}: "
                    f"degree L={self.L} is aliased", AliasingWarning, stacklevel=2)
        self._precompute()

    # ------------------------------------------------------------------ set-up
    def _precompute(self) -> None:
        L = self.L
        nf = 2 * L + 1
        proj = np.concatenate([c.projection for c in self.channels])
        used = [i for i in range(3) if np.any(proj[:, i] != 0) or (self.sky and i < 2)]
        self.used_channels = tuple(CHANNELS[i] for i in used)
        sigma = np.concatenate([c.sigma for c in self.channels])
        t = np.concatenate([c.times for c in self.channels])
        W = sinusoids(t, L, self.period, self.t0)
        Wt = (proj[:, used, None] * W[:, None, :]).reshape(t.size, len(used) * nf)  # (N, r)
        self._r_map = Wt.shape[1]
        Wt = np.concatenate([Wt, self.nuisances.columns], axis=1)  # nuisances join the projection
        inv_sd = 1.0 / sigma
        Ws = Wt * inv_sd[:, None]
        ys = self.y * inv_sd
        G = Ws.T @ Ws
        h = Ws.T @ ys
        # Eigendecompose the Jacobi-scaled Gram so that a rank cut is relative per direction:
        # channels whose noise differs by 1e6 (µas vs R*, or near-noiseless) must not lose the
        # less precise channel's directions to a cut relative to the most precise one.
        dg = 1.0 / np.sqrt(np.where(np.diag(G) > 0, np.diag(G), 1.0))
        evals, Q = np.linalg.eigh(dg[:, None] * G * dg[None, :])
        keep = evals > evals.max() * 1e-13 * G.shape[0]
        Qk, ek = Q[:, keep], evals[keep]
        self._Lg = (Qk * np.sqrt(ek)) / dg[:, None]  # G = Lg Lg^T   (r, q)
        self._v = (Qk.T @ (dg * h)) / np.sqrt(ek)  # Lg v = h
        z = dg * (Qk @ (self._v / np.sqrt(ek)))  # G^+ h
        self._chi2_0 = float(np.sum((ys - Ws @ z) ** 2))
        self._G, self._h, self._r = G, h, G.shape[0]
        self._vv = float(self._v @ self._v)
        self._logdet_D = float(2.0 * np.sum(np.log(sigma)))
        self.n_data = int(t.size)
        self.noise_variance = sigma**2
        # r-index layout of M for the frequency blocks
        nh = len(used)
        f = np.arange(1, L + 1)
        self._ic = np.arange(nh)[:, None] * nf + cos_row(f)  # (nh, L): cos rows of each channel
        self._is = np.arange(nh)[:, None] * nf + sin_row(f)
        self._i0 = np.arange(nh) * nf
        ll, ff = np.meshgrid(np.arange(L + 1), np.arange(L + 1), indexing="ij")
        # (f, l) -> packed (l, f) index of the rotated kernels; l < f points at an appended zero
        self._pad = np.where(ll >= ff, packed_index(ll, np.minimum(ff, ll)), n_packed(L)).T
        self._wf = np.where(np.arange(L + 1) == 0, 1.0, 2.0)

    @property
    def n_coeffs(self) -> int:
        return (self.L + 1) ** 2

    #: The sampled parameters this model uses, in order (:mod:`bayesmap.parameters`); arguments by name.
    parameters: tuple[Parameter, ...] = tuple(PARAMETERS[n] for n in ("beta", "log10_lam", "gamma", "kappa"))

    def config(self) -> dict[str, Any]:
        """JSON-ready set-up (everything but the data) that :meth:`from_config` rebuilds the model from."""
        return {"L": self.L, "period": self.period, "t0": self.t0, "mean_variance": self.mean_variance,
                "sky_orientation": self.sky, "angular_radius": self.angular_radius,
                "nuisance_names": list(self.nuisances.names), "nuisance_sd": [float(v) for v in self.nuisances.sd]}

    @classmethod
    def from_config(cls, config: Mapping[str, Any], channels: Sequence[Channel],
                    nuisance_columns: FloatArray | None = None) -> SurfaceModel:
        """The model of :meth:`config` on ``channels`` (no aliasing warning: it was given at fit time)."""
        cols = np.zeros((sum(c.size for c in channels), 0)) if nuisance_columns is None else nuisance_columns
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AliasingWarning)
            theta = config.get("angular_radius")
            return cls(int(config["L"]), float(config["period"]), float(config["t0"]), channels=channels,
                       mean_variance=float(config.get("mean_variance", DEFAULT_MEAN_VARIANCE)),
                       sky_orientation=bool(config.get("sky_orientation", False)),
                       angular_radius=None if theta is None else float(theta),
                       nuisances=nuisances_from_record(config, cols))

    def __repr__(self) -> str:
        names = ", ".join(f"{c.name}:{c.size}" for c in self.channels)
        return f"SurfaceModel(L={self.L}, period={self.period}, channels=[{names}])"

    # ------------------------------------------------------------------ pieces
    def _degree_variance(self, lam: FloatArray, gamma: FloatArray, kappa: FloatArray) -> FloatArray:
        return batched_degree_variance(self.L, lam, gamma, kappa, self.mean_variance)

    def _prior_factor(self, beta: FloatArray, var: FloatArray) -> FloatArray:
        """R with M = B Σ B^T = R R^T, shape (K, r, r), its exact zero directions kept exactly zero.

        Per frequency f, Z_f = F_f F_f^H with F_f = c_f diag(sqrt(w_f σ²_l)); factoring F_f, never
        Z_f, keeps structural zeros at zero instead of at ε‖M‖ (exact rank-deficient β at tiny λ).
        """
        c = rotated_kernels(self.L, beta, self.used_channels)  # (K, nh, npos)
        c = np.concatenate([c, np.zeros(c.shape[:-1] + (1,))], axis=-1)[..., self._pad]  # (K, nh, f, l)
        F = np.moveaxis(c, 2, 1) * np.sqrt(self._wf[None, :, None, None] * var[:, None, None, :])
        P = pivoted_row_factor(F)  # (K, L+1, nh, nh): Z_f = P_f P_f^H
        us0 = P[:, 0].real  # F_0 is real, so is its factor
        us = P[:, 1:]
        K_, nh, k = us0.shape
        r = self._r_map
        R = np.zeros((K_, r, k + 2 * k * self.L))
        R[:, self._i0, :k] = us0
        # f >= 1: columns phi(u s) = [Re; Im] and phi(i u s) = [-Im; Re] on the (cos, sin) rows
        ucs = np.moveaxis(us, 1, 2).reshape(K_, nh, self.L * k)  # (K, nh, L*k), f-major over columns
        rows_c = np.repeat(self._ic, k, axis=1)  # (nh, L*k)
        rows_s = np.repeat(self._is, k, axis=1)
        colA = k + np.arange(self.L * k)
        colB = colA + self.L * k
        R[:, rows_c, colA] = ucs.real
        R[:, rows_s, colA] = ucs.imag
        R[:, rows_c, colB] = -ucs.imag
        R[:, rows_s, colB] = ucs.real
        return R

    def _frame(self, Z: FloatArray, omega: FloatArray, theta: FloatArray, *, columns: bool) -> FloatArray:
        r"""The astrometric row blocks of Z (K, r_map, c) turned by Ω and scaled by θ★, plus the nuisance block.

        X'' = X cos Ω − Y sin Ω, Y'' = X sin Ω + Y cos Ω, times θ★: only these rows change, so the
        Gram stays fixed.  The nuisance block is diag(s) (``columns=True``) or the identity.
        """
        nf = 2 * self.L + 1
        out = Z.copy()
        if self.sky:
            c, s = np.cos(omega)[:, None, None], np.sin(omega)[:, None, None]
            X, Y = Z[:, :nf], Z[:, nf:2 * nf]
            out[:, :nf] = c * X - s * Y
            out[:, nf:2 * nf] = s * X + c * Y
        astro = [i for i, ch in enumerate(self.used_channels) if ch in ("x", "y")]
        for i in astro:
            out[:, i * nf:(i + 1) * nf] *= theta[:, None, None]
        k = self.nuisances.size
        if not k:
            return out
        aug = np.zeros((Z.shape[0], Z.shape[1] + k, Z.shape[2] + k))
        aug[:, : Z.shape[1], : Z.shape[2]] = out
        d = np.arange(k)
        aug[:, Z.shape[1] + d, Z.shape[2] + d] = self.nuisances.sd if columns else 1.0
        return aug

    def _terms(self, beta: FloatArray, lam: FloatArray, gamma: FloatArray, kappa: FloatArray,
               omega: FloatArray | None = None, theta: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """(y^T C^-1 y, log|C|) for a batch of valid parameters.

        With M = R R^T and P = L^T R (q × r'), S = I + P^T P = I + R^T G R:

            y^T C^-1 y = χ²₀ + v^T (I + P P^T)^-1 v = χ²₀ + |v|² - w^T S^-1 w,  w = R^T h,
            log|C| = log|D| + log|S|.

        The second form cancels at ε|v|², harmless unless the data are nearly noiseless
        (|v|² > 1e8); then a QR of the square root is used instead (slower, exact).

        Both terms are sums of non-negative pieces: no cancellation however large the
        signal-to-noise ratio (the form y^T D^-1 y - w^T S^-1 w loses ε·y^T D^-1 y).
        """
        var = self._degree_variance(lam, gamma, kappa)
        R = self._frame(self._prior_factor(beta, var), np.zeros_like(beta) if omega is None else omega,
                        np.ones_like(beta) if theta is None else theta, columns=True)
        quad = np.empty(R.shape[0])
        logdet = np.empty(R.shape[0])
        exact = np.ones(R.shape[0], dtype=bool)
        if self._vv < _CANCELLATION_SAFE:
            # |v|² - w^T S^-1 w loses only ε|v|² here: the fast Cholesky of S = I + R^T G R, for the
            # parameter sets whose S has a modest spread.  A prior far above the noise makes S
            # ill-conditioned: measured, diag(S) ~ 3e11 at λ = 1e-6 loses 3e-9 of the log evidence
            # (and ~1e16 rounds it indefinite), while the QR path is exact there (4e-13).
            S = np.swapaxes(R, 1, 2) @ (self._G @ R)
            d = np.arange(S.shape[1])
            fast = np.max(S[:, d, d], axis=-1) < _CANCELLATION_SAFE
            if fast.any():
                Sf = S[fast]
                Sf[:, d, d] += 1.0
                try:
                    C = np.linalg.cholesky(Sf)
                except np.linalg.LinAlgError:
                    fast[:] = False
                else:
                    x = np.linalg.solve(C, (self._h @ R[fast])[..., None])[..., 0]
                    quad[fast] = self._chi2_0 + np.maximum(self._vv - np.sum(x * x, axis=-1), 0.0)
                    logdet[fast] = self._logdet_D + 2.0 * np.sum(np.log(np.diagonal(C, axis1=-2, axis2=-1)),
                                                                 axis=-1)
            exact = ~fast
        if exact.any():
            quad[exact], logdet[exact] = self._terms_qr(R[exact])
        return quad, logdet

    def _terms_qr(self, R: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`_terms` without cancellation, for near-noiseless data or ill-conditioned S.

        One QR of [[P, v], [I, 0]] (P = L^T R).  Its R factor is [[Rr, ·], [0, ρ]] with
        Rr^T Rr = I + P^T P (log|S| = 2 Σ log|diag Rr|) and ρ² = min_z |v - P z|² + |z|²
        = v^T (I + P P^T)^-1 v: no cancellation at all.
        """
        P = self._Lg.T @ R  # (K, q, r')
        K_, q, r = P.shape
        X = np.zeros((K_, q + r, r + 1))
        X[:, :q, :r] = P
        X[:, :q, r] = self._v
        X[:, q + np.arange(r), np.arange(r)] = 1.0
        d = np.abs(np.diagonal(np.linalg.qr(X, mode="r"), axis1=-2, axis2=-1))
        return self._chi2_0 + d[:, r] ** 2, self._logdet_D + 2.0 * np.sum(np.log(d[:, :r]), axis=-1)

    def _broadcast(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
                   position_angle: ArrayLike, angular_radius: ArrayLike | None
                   ) -> tuple[tuple[int, ...], list[FloatArray], NDArray[np.bool_]]:
        theta = (1.0 if self.angular_radius is None else self.angular_radius) if angular_radius is None \
            else angular_radius
        names = ("beta", "lam", "gamma", "kappa", "position_angle", "angular_radius")
        raw = [np.asarray(v) for v in (beta, lam, gamma, kappa, position_angle, theta)]
        for name, v in zip(names, raw):
            if np.iscomplexobj(v):
                raise ValueError(f"expected real {name}; got complex values (dtype {v.dtype})")
            if v.dtype.kind not in "biuf":
                raise ValueError(f"expected numeric {name}; got dtype {v.dtype}")
        if not self.sky and np.any(raw[4] != 0):
            raise ValueError("expected position_angle = 0 for a model whose astrometry has the spin axis along +Y "
                             "(frame 'spin'); the position angle needs sky-frame data or sky_orientation=True")
        if self.angular_radius is None and np.any(raw[5] != 1.0):
            raise ValueError("expected no angular_radius for a model in stellar radii; build the model with "
                             "angular_radius=... to fit astrometry in angular units")
        arrs = [a.ravel() for a in np.broadcast_arrays(*(v.astype(float) for v in raw))]
        b, la, g, k, om, th = arrs
        ok = (np.isfinite(b) & np.isfinite(la) & np.isfinite(g) & np.isfinite(k) & np.isfinite(om)
              & np.isfinite(th) & (np.abs(b) <= np.pi / 2) & (la > 0) & (g > 0) & (th > 0))
        return np.broadcast_shapes(*(v.shape for v in raw)), arrs, ok

    # ------------------------------------------------------------------ public
    def log_evidence(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
                     position_angle: ArrayLike = 0.0, angular_radius: ArrayLike | None = None
                     ) -> FloatArray | float:
        r"""Log marginal likelihood :math:`\log N(\mathbf y; 0, D + A\Sigma A^T + N S N^T)`.

        All arguments broadcast; returns a float for scalar input.  Parameters outside
        the support (|β| > π/2, λ ≤ 0, γ ≤ 0, θ★ ≤ 0, non-finite) give −inf, never NaN,
        as a log density should.  ``position_angle`` (Ω, radians) matters for sky-frame
        models, ``angular_radius`` (θ★, mas; default the model's) for angular units.
        """
        shape, (b, la, g, k, om, th), ok = self._broadcast(beta, lam, gamma, kappa, position_angle,
                                                           angular_radius)
        out = np.full(b.shape, -np.inf)
        if ok.any():
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                quad, logdet = self._terms(b[ok], la[ok], g[ok], k[ok], om[ok], th[ok])
                val = -0.5 * (quad + logdet + self.n_data * np.log(2.0 * np.pi))
            out[ok] = np.where(np.isnan(val), -np.inf, val)  # overflowing prior variances
        out = out.reshape(shape)
        return float(out) if out.ndim == 0 else out

    def misfit(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
               position_angle: ArrayLike = 0.0, angular_radius: ArrayLike | None = None) -> FloatArray | float:
        """The paper's minimised objective y^T C^{-1} y (data misfit plus GMRF penalty at the MAP)."""
        shape, (b, la, g, k, om, th), ok = self._broadcast(beta, lam, gamma, kappa, position_angle,
                                                           angular_radius)
        out = np.full(b.shape, np.inf)
        if ok.any():
            out[ok] = self._terms(b[ok], la[ok], g[ok], k[ok], om[ok], th[ok])[0]
        out = out.reshape(shape)
        return float(out) if out.ndim == 0 else out

    def sensitivity(self, beta: float, position_angle: float = 0.0, angular_radius: float | None = None
                    ) -> FloatArray:
        """B(β) for the channels in use, turned by Ω and scaled by θ★, with the nuisances' identity block."""
        B = sensitivity(self.L, beta, self.used_channels)
        theta = (self.angular_radius or 1.0) if angular_radius is None else float(angular_radius)
        return self._frame(B.reshape(1, -1, B.shape[-1]), np.atleast_1d(float(position_angle)),
                           np.atleast_1d(theta), columns=False)[0]

    def _joint_check(self, beta: float, position_angle: float, angular_radius: float | None
                     ) -> tuple[float, float, float | None]:
        b = _validate.latitude_of_sub_observer(beta)
        if b.ndim != 0:
            raise ValueError(f"expected a scalar beta; got shape {b.shape}")
        om = _validate.finite_scalar(position_angle, "position_angle")
        th = None if angular_radius is None else _validate.positive_scalar(angular_radius, "angular_radius")
        self._broadcast(b, 1.0, 1.0, 1.0, om, th)  # refuses Ω or θ★ the model does not have
        return float(b), om, th

    def _map_variance(self, lam: float, gamma: float, kappa: float) -> FloatArray:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            var = np.repeat(self._degree_variance(np.asarray(_validate.positive_scalar(lam, "lam")),
                                                  np.asarray(_validate.positive_scalar(gamma, "gamma")),
                                                  np.asarray(_validate.finite_scalar(kappa, "kappa"))),
                            2 * np.arange(self.L + 1) + 1)
        if not np.all(np.isfinite(var)):
            raise ValueError(f"expected finite prior variances (1/lam)(gamma/l)^kappa; got an overflow at lam={lam}, "
                             f"gamma={gamma}, kappa={kappa}: the conditional posterior overflowed")
        return var

    def _joint_posterior(self, beta: float, lam: float, gamma: float, kappa: float, position_angle: float,
                         angular_radius: float | None) -> Posterior:
        b, om, th = self._joint_check(beta, position_angle, angular_radius)
        var = np.concatenate([self._map_variance(lam, gamma, kappa), self.nuisances.sd ** 2])
        V = self._Lg.T @ self.sensitivity(float(b), om, th)  # (q, n + k)
        return gaussian_posterior(V, var, self._v, f"beta={float(b)}, lam={lam}, gamma={gamma}, kappa={kappa}")

    def joint_posterior(self, beta: float, lam: float, gamma: float, kappa: float, position_angle: float = 0.0,
                        angular_radius: float | None = None) -> Posterior:
        """Conditional Gaussian of the map coefficients and the nuisances together, (n + k,)."""
        return self._joint_posterior(beta, lam, gamma, kappa, position_angle, angular_radius)

    def posterior(self, beta: float, lam: float, gamma: float, kappa: float, position_angle: float = 0.0,
                  angular_radius: float | None = None) -> Posterior:
        """Conditional Gaussian posterior of the map coefficients at fixed parameters (nuisances marginalised)."""
        j = self._joint_posterior(beta, lam, gamma, kappa, position_angle, angular_radius)
        n = self.n_coeffs
        return replace(j, mean=j.mean[:n], cov=j.cov[:n, :n], _size=n)

    def nuisance_posterior(self, beta: float, lam: float, gamma: float, kappa: float,
                           position_angle: float = 0.0, angular_radius: float | None = None) -> NuisancePosterior:
        """Conditional Gaussian of the linear nuisances at fixed parameters (the map marginalised).

        ``.names`` as in :mod:`bayesmap.nuisances`; ``.mean``, ``.cov`` in the data's units
        (mas, mas/yr for Gaia data).  Raises ``ValueError`` if the model has none.
        """
        self._joint_check(beta, position_angle, angular_radius)
        if not self.nuisances.size:
            raise ValueError("expected a model with linear nuisances (along_scan data, nuisances=True or "
                             "nuisance_columns=...); this one has none")
        return nuisance_gaussian(self._Lg.T @ self.sensitivity(beta, position_angle, angular_radius),
                                 self._map_variance(lam, gamma, kappa), self.nuisances, self._v)

    # ---------------------------------------------------------------- checking
    def projections(self, position_angle: float = 0.0) -> list[FloatArray]:
        """Each channel's weights of the model's (X, Y, F), (N, 3): sky-frame weights turned back by Ω."""
        co, si = (np.cos(position_angle), np.sin(position_angle)) if self.sky else (1.0, 0.0)
        turn = np.array([[co, -si, 0.0], [si, co, 0.0], [0.0, 0.0, 1.0]])
        return [np.asarray(c.projection) @ turn for c in self.channels]

    def design(self, beta: float, position_angle: float = 0.0, angular_radius: float | None = None) -> FloatArray:
        """Dense stacked design matrix A(β, Ω, θ★) of the map, (N_total, n); nuisance columns are separate."""
        theta = (self.angular_radius or 1.0) if angular_radius is None else float(angular_radius)
        blocks = []
        for c, p in zip(self.channels, self.projections(position_angle)):
            p = p.copy()
            p[:, :2] *= theta
            blocks.append(projected_design(self.L, beta, c.times, p, self.period, self.t0))
        return np.concatenate(blocks)
