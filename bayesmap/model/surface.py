r"""The linear-Gaussian core: the map marginalised analytically (paper Sec. 3.2).

Model: :math:`\mathbf y = A(\beta)\mathbf a + \mathbf n`, :math:`\mathbf n\sim N(0, D)`,
:math:`\mathbf a\sim N(0, \Sigma)` with Σ from :func:`bayesmap.model.priors.prior_variance`.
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
(:mod:`bayesmap.model.components`) add fixed columns to W̃ and a fixed block to *R*: all stay
N-independent.  Limb darkening enters the rotated kernels linearly,
B(β, u) = [B₁(β) + Σ_p a_p(u) B_p(β)]/N(u), from precomputed tables per power of μ
(:mod:`bayesmap.sphere.kernels`); the physical triangle of the quadratic law (Kipping 2013) is the
support of (u1, u2).  A free period changes the Gram itself; it depends on ω only through
sums of e^{ijωt_k} with fixed weights, evaluated in O(L) per weight near the model's period
and O(N·L) elsewhere (:mod:`bayesmap.model.gram`).  The conditional posterior uses the whitened form
(:func:`bayesmap.model.linalg.gaussian_posterior`), exact draws by Matheron's rule.  The
paper's grid-MAP estimator (:mod:`bayesmap.inference.gridmap`) minimises :meth:`SurfaceModel.misfit`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap.data.channels import AliasingWarning, AlongScanData, AstrometricData, Channel, PhotometricData
from bayesmap.forward.design import cos_row, kernel_parts, projected_design, sensitivity, sin_row, sinusoids
from bayesmap.model import evidence as _evidence
from bayesmap.model.components import DEFAULT_SCALE as DEFAULT_NUISANCE_SCALE
from bayesmap.model.components import NuisancePosterior, Nuisances
from bayesmap.model.components import build as build_nuisances
from bayesmap.model.components import from_record as nuisances_from_record
from bayesmap.model.distributions import Cosine, Uniform
from bayesmap.model.gram import PeriodGram, Projection, project
from bayesmap.model.linalg import Posterior, gaussian_posterior, nuisance_gaussian
from bayesmap.model.parameters import PARAMETERS, Parameter
from bayesmap.model.priors import DEFAULT_MEAN_VARIANCE, batched_degree_variance
from bayesmap.sphere.harmonics import n_packed, packed_index
from bayesmap.sphere.kernels import CHANNELS, LAWS, physical_limb_darkening
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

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
        Prior variance of the l = 0 coefficient (see :mod:`bayesmap.model.priors`).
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
    limb_darkening : sequence of float or {"linear", "quadratic"}
        The polynomial law of ``shared/CONVENTIONS.md`` for every channel: (u1,) or
        (u1, u2) fixed there unless freed (``fixed={"u1": None}`` or a prior), or a law by
        name, sampled with the physical priors (uniform on [0, 1], or on the triangle).
        Default: none.  The period is the parameter ``period``, fixed at ``period`` unless
        given a prior (``priors={"period": bm.Normal(P, sd)}``).
    nuisances, nuisance_columns, nuisance_scale
        Linear nuisances marginalised with the map (:mod:`bayesmap.model.components`): ``None``
        (the five standard ones for along-scan data), True (also x/y offsets for 2-D
        astrometry), False, or a :class:`~bayesmap.model.components.Nuisances`; extra columns by
        name; the prior width factor.

    Raises
    ------
    ValueError
        No data, bad L or period.  A channel with fewer than 2L+1 epochs warns
        (:class:`~bayesmap.data.channels.AliasingWarning`): the evidence stays exact, but
        degree L cannot be resolved without aliasing.
    """

    def __init__(self, L: int, period: float = 1.0, t0: float = 0.0,
                 astrometry: AstrometricData | None = None, photometry: PhotometricData | None = None,
                 *, along_scan: AlongScanData | None = None, channels: Sequence[Channel] = (),
                 mean_variance: float = DEFAULT_MEAN_VARIANCE, sky_orientation: bool | None = None,
                 angular_radius: float | None = None, nuisances: bool | Nuisances | None = None,
                 nuisance_columns: Mapping[str, ArrayLike] | None = None,
                 nuisance_scale: float = DEFAULT_NUISANCE_SCALE,
                 limb_darkening: Sequence[float] | str = ()) -> None:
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
        self.parameters = (*self.parameters, replace(PARAMETERS["period"], fixed=self.period))
        self._set_limb_darkening(limb_darkening)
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
        self._ids = tuple(used)  # indices into CHANNELS
        sigma = np.concatenate([c.sigma for c in self.channels])
        t = np.concatenate([c.times for c in self.channels])
        self._rows = (t, proj[:, used], sigma)
        self._r_map = len(used) * nf
        self._proj = self._project(self.period)
        self._r = self._proj.G.shape[0]
        self._logdet_D = float(2.0 * np.sum(np.log(sigma)))
        self.n_data = int(t.size)
        self._period_gram: PeriodGram | None = None  # built when a period other than the model's is asked for
        self._proj_cache: tuple[float, Projection] | None = None  # the last other period's projection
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
        self._layout = (self._i0, self._ic, self._is)
        self._astro = [i for i, ch in enumerate(self.used_channels) if ch in ("x", "y")]
        phase = kernel_parts(L, np.zeros(()), self._ids, np.zeros(0))[1][:, 0]  # the channels' kernel phases
        self._columns = _evidence.WhitenedColumns(self._proj.Lg, self._layout, self._r_map, self.nuisances.sd, phase)

    def _set_limb_darkening(self, law: Sequence[float] | str) -> None:
        if isinstance(law, str):
            if law not in LAWS:
                raise ValueError(f"expected limb_darkening as (u1,), (u1, u2) or one of {sorted(LAWS)}; got {law!r}")
            K, values = LAWS[law], None
        else:
            u = _limb_darkening(law)
            if u.ndim != 1 or u.size > 2:
                raise ValueError(f"expected limb_darkening as (u1,) or (u1, u2); got {np.asarray(law).tolist()}")
            K, values = u.size, u
            if K and not bool(physical_limb_darkening(u)):
                raise ValueError(f"expected physical limb darkening (linear: 0 <= u1 <= 1; quadratic: u1 >= 0, "
                                 f"u1 + u2 <= 1, u1 + 2 u2 >= 0); got {u.tolist()}")
        self.n_limb = K
        self.limb_darkening = None if values is None else tuple(float(v) for v in values)
        for k in range(K):
            p = PARAMETERS[f"u{k + 1}"]
            if K == 1:
                p = replace(p, prior=Uniform(0.0, 1.0), domain=(0.0, 1.0))
            self.parameters = (*self.parameters, replace(p, fixed=None if values is None else float(values[k])))

    def _project(self, period: float) -> Projection:
        """The data projected on the time basis at ``period``, the nuisance columns joined."""
        t, proj, sigma = self._rows
        W = sinusoids(t, self.L, period, self.t0)
        Wt = (proj[:, :, None] * W[:, None, :]).reshape(t.size, proj.shape[1] * W.shape[1])
        return project(np.concatenate([Wt, self.nuisances.columns], axis=1), self.y, sigma)

    def _gram_at(self) -> PeriodGram:
        if self._period_gram is None:
            t, proj, sigma = self._rows
            self._period_gram = PeriodGram(self.L, t, sigma, self.y, proj, self.nuisances.columns, self.t0,
                                           2 * np.pi / self.period)
        return self._period_gram

    @property
    def n_coeffs(self) -> int:
        return (self.L + 1) ** 2

    #: The sampled parameters this model uses, in order (:mod:`bayesmap.model.parameters`); arguments by name.
    parameters: tuple[Parameter, ...] = tuple(PARAMETERS[n] for n in ("beta", "log10_lam", "gamma", "kappa"))

    def config(self) -> dict[str, Any]:
        """JSON-ready set-up (everything but the data) that :meth:`from_config` rebuilds the model from."""
        law: list[float] | str = list(self.limb_darkening or ()) if self.limb_darkening is not None or \
            not self.n_limb else {v: k for k, v in LAWS.items()}[self.n_limb]
        return {"L": self.L, "period": self.period, "t0": self.t0, "mean_variance": self.mean_variance,
                "sky_orientation": self.sky, "angular_radius": self.angular_radius, "limb_darkening": law,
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
                       nuisances=nuisances_from_record(config, cols),
                       limb_darkening=config.get("limb_darkening", ()))

    def __repr__(self) -> str:
        names = ", ".join(f"{c.name}:{c.size}" for c in self.channels)
        return f"SurfaceModel(L={self.L}, period={self.period}, channels=[{names}])"

    # ------------------------------------------------------------------ pieces
    def _degree_variance(self, lam: FloatArray, gamma: FloatArray, kappa: FloatArray) -> FloatArray:
        return batched_degree_variance(self.L, lam, gamma, kappa, self.mean_variance)

    def _frame(self, Z: FloatArray, omega: FloatArray, theta: FloatArray, *, columns: bool) -> FloatArray:
        """Z turned by Ω, scaled by θ★, with the nuisance block (:func:`bayesmap.model.evidence.frame`)."""
        return _evidence.frame(Z, omega if self.sky else None, theta, self.L, self._astro,
                     self.nuisances.sd if columns else np.ones(self.nuisances.size))

    def _terms(self, beta: FloatArray, lam: FloatArray, gamma: FloatArray, kappa: FloatArray,
               omega: FloatArray, theta: FloatArray, period: FloatArray, u: FloatArray
               ) -> tuple[FloatArray, FloatArray]:
        """(y^T C^-1 y, log|C|) for a batch of valid parameters (:mod:`bayesmap.model.evidence`).

        At the model's period: the scaled Cholesky form where it is provably accurate, else QR.
        At another period the Gram is G(ω) (:mod:`bayesmap.model.gram`); the fast form then needs
        yᵀD⁻¹y < 1e8, and the exact form projects the data at that period.
        """
        ev, var = _evidence, self._degree_variance(lam, gamma, kappa)
        c, phase = kernel_parts(self.L, beta, self._ids, u)  # the rotated kernels are phase · c
        u0, u1 = ev.frequency_factors(c, var, self._pad, self._wf)  # real: M_f = D P_f P_fᵀ Dᴴ, D = diag(phase)
        quad, logdet = np.full(beta.size, np.nan), np.full(beta.size, np.nan)
        here, away = period == self.period, period != self.period
        if here.any():  # P = Lgᵀ R from the factors, never R itself
            T = ev.channel_turn(omega[here] if self.sky else None, theta[here], u0.shape[1], self._astro)
            a0, a1 = (u0, u1) if here.all() else (u0[here], u1[here])
            quad[here], logdet[here] = ev.fixed_period_terms(self._columns.columns(a0, a1, T), self._proj,
                                                             self._logdet_D,
                                                             lambda D2: self._columns.certified(a0, a1, T, D2))
        if away.any():
            us0, us = phase.real * u0[away], phase[None] * u1[away]  # the complex factors
            R = self._frame(ev.prior_factor(us0, us, self._layout, self._r_map, self.L), omega[away],
                            theta[away], columns=True)
            pg, idx = self._gram_at(), np.flatnonzero(away)
            rest = np.ones(idx.size, dtype=bool)
            if pg.yDy < ev.CANCELLATION_SAFE:
                G, h = pg.gram(2 * np.pi / period[away])
                quad[idx], logdet[idx], ok = ev.fast_terms(R, G, h, 0.0, pg.yDy, self._logdet_D)
                rest = ~ok
            for j in np.flatnonzero(rest):  # exact, from the rows at that period (rare: costs O(N r²))
                p_j = self._project(float(period[idx[j]]))
                quad[idx[j]], logdet[idx[j]] = (v[0] for v in ev.qr_terms(R[j:j + 1], p_j.Lg, p_j.v, p_j.chi2_0,
                                                                           self._logdet_D))
        return quad, logdet

    def _broadcast(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
                   position_angle: ArrayLike, angular_radius: ArrayLike | None, period: ArrayLike | None,
                   u: tuple[ArrayLike | None, ...]) -> tuple[tuple[int, ...], list[FloatArray], NDArray[np.bool_]]:
        theta = (1.0 if self.angular_radius is None else self.angular_radius) if angular_radius is None \
            else angular_radius
        given = [v for v in u[self.n_limb:] if v is not None]
        if given:
            raise ValueError(f"expected no limb-darkening coefficient beyond the model's law (u1..u{self.n_limb}); "
                             "build the model with limb_darkening=... to fit one")
        law = [(self.limb_darkening[k] if self.limb_darkening else np.nan) if u[k] is None else u[k]
               for k in range(self.n_limb)]
        if any(v is None for v in u[: self.n_limb]) and self.limb_darkening is None:
            raise ValueError("expected u1, u2 for a model whose limb darkening is sampled; got none")
        names = ("beta", "lam", "gamma", "kappa", "position_angle", "angular_radius", "period",
                 *(f"u{k + 1}" for k in range(self.n_limb)))
        raw = [np.asarray(v) for v in (beta, lam, gamma, kappa, position_angle, theta,
                                       self.period if period is None else period, *law)]
        for name, v in zip(names, raw):
            if v.dtype.kind == "c":
                raise ValueError(f"expected real {name}; got complex values (dtype {v.dtype})")
            if v.dtype.kind not in "biuf":
                raise ValueError(f"expected numeric {name}; got dtype {v.dtype}")
        if not self.sky and np.any(raw[4] != 0):
            raise ValueError("expected position_angle = 0 for a model whose astrometry has the spin axis along +Y "
                             "(frame 'spin'); the position angle needs sky-frame data or sky_orientation=True")
        if self.angular_radius is None and np.any(raw[5] != 1.0):
            raise ValueError("expected no angular_radius for a model in stellar radii; build the model with "
                             "angular_radius=... to fit astrometry in angular units")
        shape = np.broadcast_shapes(*(v.shape for v in raw))
        # read-only from here on (views of float64 input, copies of the rest)
        arrs = [(v if v.shape == shape else np.broadcast_to(v, shape)).astype(float, copy=False).ravel() for v in raw]
        b, la, g, th, P = arrs[0], arrs[1], arrs[2], arrs[5], arrs[6]
        ok = np.isfinite(np.stack(arrs)).all(axis=0) & (np.abs(b) <= np.pi / 2) & (la > 0) & (g > 0) \
            & (th > 0) & (P > 0)
        if self.n_limb:
            ok &= physical_limb_darkening(np.stack(arrs[7:], axis=-1))
        return shape, arrs, ok

    @staticmethod
    def _law(arrs: list[FloatArray], ok: NDArray[np.bool_]) -> FloatArray:  # (K, n_limb) from the broadcast
        return np.stack([a[ok] for a in arrs[7:]], axis=-1) if len(arrs) > 7 else np.zeros((int(ok.sum()), 0))

    # ------------------------------------------------------------------ public
    def log_evidence(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
                     position_angle: ArrayLike = 0.0, angular_radius: ArrayLike | None = None,
                     period: ArrayLike | None = None, u1: ArrayLike | None = None, u2: ArrayLike | None = None
                     ) -> FloatArray | float:
        r"""Log marginal likelihood :math:`\log N(\mathbf y; 0, D + A\Sigma A^T + N S N^T)`.

        All arguments broadcast; returns a float for scalar input.  Parameters outside
        the support (|β| > π/2, λ ≤ 0, γ ≤ 0, θ★ ≤ 0, P ≤ 0, unphysical limb darkening,
        non-finite) give −inf, never NaN, as a log density should.  ``position_angle``
        (Ω, radians) matters for sky-frame models, ``angular_radius`` (θ★, mas; default the
        model's) for angular units, ``period`` (default the model's) and ``u1``, ``u2``
        (default the model's law) for every model.
        """
        shape, arrs, ok = self._broadcast(beta, lam, gamma, kappa, position_angle, angular_radius, period, (u1, u2))
        out = np.full(arrs[0].shape, -np.inf)
        if ok.any():
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                b_, la_, g_, k_, om_, th_, P_ = (a[ok] for a in arrs[:7])
                quad, logdet = self._terms(b_, la_, g_, k_, om_, th_, P_, self._law(arrs, ok))
                val = -0.5 * (quad + logdet + self.n_data * np.log(2.0 * np.pi))
            out[ok] = np.where(np.isnan(val), -np.inf, val)  # overflowing prior variances
        out = out.reshape(shape)
        return float(out) if out.ndim == 0 else out

    def misfit(self, beta: ArrayLike, lam: ArrayLike, gamma: ArrayLike, kappa: ArrayLike,
               position_angle: ArrayLike = 0.0, angular_radius: ArrayLike | None = None,
               period: ArrayLike | None = None, u1: ArrayLike | None = None, u2: ArrayLike | None = None
               ) -> FloatArray | float:
        """The paper's minimised objective y^T C^{-1} y (data misfit plus GMRF penalty at the MAP)."""
        shape, arrs, ok = self._broadcast(beta, lam, gamma, kappa, position_angle, angular_radius, period, (u1, u2))
        out = np.full(arrs[0].shape, np.inf)
        if ok.any():
            b_, la_, g_, k_, om_, th_, P_ = (a[ok] for a in arrs[:7])
            out[ok] = self._terms(b_, la_, g_, k_, om_, th_, P_, self._law(arrs, ok))[0]
        out = out.reshape(shape)
        return float(out) if out.ndim == 0 else out

    def _scalars(self, beta: float, position_angle: float, angular_radius: float | None, period: float | None,
                 u1: float | None, u2: float | None) -> tuple[float, float, float, float, FloatArray]:
        """Validated scalar (β, Ω, θ★, P, u) of one parameter set; refuses what the model does not have."""
        b = _validate.latitude_of_sub_observer(beta)
        if b.ndim != 0:
            raise ValueError(f"expected a scalar beta; got shape {b.shape}")
        om = _validate.finite_scalar(position_angle, "position_angle")
        th = None if angular_radius is None else _validate.positive_scalar(angular_radius, "angular_radius")
        P = self.period if period is None else _validate.positive_scalar(period, "period")
        _, arrs, ok = self._broadcast(b, 1.0, 1.0, 1.0, om, th, P, (u1, u2))
        if not ok[0]:
            raise ValueError(f"expected physical limb darkening; got u = {[float(a[0]) for a in arrs[7:]]}")
        theta = (self.angular_radius or 1.0) if th is None else th
        return float(b), om, theta, P, self._law(arrs, ok)[0]

    def sensitivity(self, beta: float, position_angle: float = 0.0, angular_radius: float | None = None,
                    period: float | None = None, u1: float | None = None, u2: float | None = None) -> FloatArray:
        """B(β, u) for the channels in use, turned by Ω and scaled by θ★, with the nuisances' identity block."""
        b, om, theta, _, u = self._scalars(beta, position_angle, angular_radius, period, u1, u2)
        B = sensitivity(self.L, b, self.used_channels, limb_darkening=u)
        return self._frame(B.reshape(1, -1, B.shape[-1]), np.atleast_1d(om), np.atleast_1d(theta), columns=False)[0]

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

    def _projection(self, period: float) -> Projection:
        if period == self.period:
            return self._proj
        if self._proj_cache is None or self._proj_cache[0] != period:
            self._proj_cache = (period, self._project(period))
        return self._proj_cache[1]

    def joint_posterior(self, beta: float, lam: float, gamma: float, kappa: float, position_angle: float = 0.0,
                        angular_radius: float | None = None, period: float | None = None, u1: float | None = None,
                        u2: float | None = None) -> Posterior:
        """Conditional Gaussian of the map coefficients and the nuisances together, (n + k,)."""
        B = self.sensitivity(beta, position_angle, angular_radius, period, u1, u2)
        pr = self._projection(self.period if period is None else float(period))
        var = np.concatenate([self._map_variance(lam, gamma, kappa), self.nuisances.sd ** 2])
        return gaussian_posterior(pr.Lg.T @ B, var, pr.v, f"beta={float(beta)}, lam={lam}, gamma={gamma}, "
                                  f"kappa={kappa}")

    def posterior(self, beta: float, lam: float, gamma: float, kappa: float, position_angle: float = 0.0,
                  angular_radius: float | None = None, period: float | None = None, u1: float | None = None,
                  u2: float | None = None) -> Posterior:
        """Conditional Gaussian posterior of the map coefficients at fixed parameters (nuisances marginalised)."""
        j = self.joint_posterior(beta, lam, gamma, kappa, position_angle, angular_radius, period, u1, u2)
        n = self.n_coeffs
        return replace(j, mean=j.mean[:n], cov=j.cov[:n, :n], _size=n)

    def nuisance_posterior(self, beta: float, lam: float, gamma: float, kappa: float,
                           position_angle: float = 0.0, angular_radius: float | None = None,
                           period: float | None = None, u1: float | None = None, u2: float | None = None
                           ) -> NuisancePosterior:
        """Conditional Gaussian of the linear nuisances at fixed parameters (the map marginalised).

        ``.names`` as in :mod:`bayesmap.model.components`; ``.mean``, ``.cov`` in the data's units
        (mas, mas/yr for Gaia data).  Raises ``ValueError`` if the model has none.
        """
        B = self.sensitivity(beta, position_angle, angular_radius, period, u1, u2)
        if not self.nuisances.size:
            raise ValueError("expected a model with linear nuisances (along_scan data, nuisances=True or "
                             "nuisance_columns=...); this one has none")
        pr = self._projection(self.period if period is None else float(period))
        return nuisance_gaussian(pr.Lg.T @ B, self._map_variance(lam, gamma, kappa), self.nuisances, pr.v)

    def projections(self, position_angle: float = 0.0) -> list[FloatArray]:
        """Each channel's weights of the model's (X, Y, F), (N, 3): sky-frame weights turned back by Ω."""
        co, si = (np.cos(position_angle), np.sin(position_angle)) if self.sky else (1.0, 0.0)
        turn = np.array([[co, -si, 0.0], [si, co, 0.0], [0.0, 0.0, 1.0]])
        return [np.asarray(c.projection) @ turn for c in self.channels]

    def design(self, beta: float, position_angle: float = 0.0, angular_radius: float | None = None,
               period: float | None = None, u1: float | None = None, u2: float | None = None) -> FloatArray:
        """Dense stacked design matrix A(β, Ω, θ★, P, u) of the map, (N_total, n); nuisance columns are separate."""
        b, om, theta, P, u = self._scalars(beta, position_angle, angular_radius, period, u1, u2)
        blocks = []
        for c, p in zip(self.channels, self.projections(om)):
            p = p.copy()
            p[:, :2] *= theta
            blocks.append(projected_design(self.L, b, c.times, p, P, self.t0, limb_darkening=u))
        return np.concatenate(blocks)
