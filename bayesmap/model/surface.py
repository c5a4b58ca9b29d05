r"""The linear-Gaussian core: the map marginalised analytically (paper Sec. 3.2).

Model: :math:`\mathbf y = A(\beta)\mathbf a + \mathbf n`, :math:`\mathbf n\sim N(0, D)`,
:math:`\mathbf a\sim N(0, \Sigma)` with Σ from the map prior (:mod:`bayesmap.model.priors`).
The evidence is :math:`\log N(\mathbf y; 0, C)`, :math:`C = D + A\Sigma A^T`.

Structure.  Every channel row is :math:`(p_k\otimes w_k)^T B(\beta)` (projection of (X, Y, F)
times the real sinusoids), so :math:`A = \tilde W B`: :math:`\tilde W` (N × r) holds all the
time dependence, *B* all the β dependence.  Once: :math:`G = \tilde W^T D^{-1}\tilde W =
\mathcal L\mathcal L^T` (eigendecomposition, rank q), :math:`\mathbf v = \mathcal L^{+}\tilde
W^T D^{-1}\mathbf y` and the residual χ²₀.  Per evaluation the frequency-domain prior
covariance :math:`M = B\Sigma B^T` (block-diagonal by order) is factored through its square
root, :math:`M = RR^T`, by a pivoted Gram–Schmidt of :math:`B_f\Sigma_f^{1/2}`; with
:math:`S = I + R^T G R`, :math:`\log N(\mathbf y;0,C) = -\tfrac12[\chi^2_0 + |\mathbf v|^2 -
\mathbf w^T S^{-1}\mathbf w + \log|D| + \log|S| + N\log 2\pi]`,
:math:`\mathbf w = R^T\mathcal L\mathbf v`, by Woodbury and the determinant lemma: O(L³) per
call, independent of N, with no N × N matrix and no explicit inverse.  *R* is rank-revealing,
so the exact rank deficiencies at β = 0 and π/2 stay exactly zero (forming I + LᵀML directly
loses ~1e-4 of the log evidence at λ = 1e-6 pole-on).  The position angle Ω and the angular
radius θ★ only turn and scale the astrometric rows of *R*, and the linear nuisances
(:mod:`bayesmap.model.components`) add fixed columns to W̃ and a fixed block to *R*: all stay
N-independent.  Limb darkening enters the rotated kernels linearly,
B(β, u) = [B₁(β) + Σ_p a_p(u) B_p(β)]/N(u), from precomputed tables per power of μ
(:mod:`bayesmap.sphere.kernels`); the physical triangle of the quadratic law (Kipping 2013) is
the support of (u1, u2).  A free period changes the Gram itself; it depends on ω only through
sums of e^{ijωt_k} with fixed weights, evaluated in O(L) per weight near the model's period
and O(N·L) elsewhere (:mod:`bayesmap.model.gram`).  The conditional posterior uses the
whitened form (:func:`bayesmap.model.linalg.gaussian_posterior`), exact draws by Matheron's
rule.  The paper's grid-MAP estimator (:mod:`bayesmap.inference.gridmap`) minimises
:meth:`SurfaceModel.misfit`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bayesmap.data.channels import (
    AliasingWarning,
    AlongScanData,
    AstrometricData,
    Channel,
    PhotometricData,
    RadialVelocityData,
)
from bayesmap.model.components import (
    COMPONENTS,
    LinearComponent,
    NuisancePosterior,
    Nuisances,
    component_from_config,
)
from bayesmap.model.components import DEFAULT_SCALE as DEFAULT_NUISANCE_SCALE
from bayesmap.model.components import build as build_nuisances
from bayesmap.model.components import from_record as nuisances_from_record
from bayesmap.model.distributions import Cosine, Uniform
from bayesmap.model.engine import Batch, EvidenceEngine
from bayesmap.model.kinds import KINDS, ChannelKind, Term
from bayesmap.model.linalg import Posterior, gaussian_posterior, nuisance_gaussian
from bayesmap.model.noise import NoiseModel
from bayesmap.model.parameters import PARAMETERS, Parameter
from bayesmap.model.priors import (
    DEFAULT_MEAN_VARIANCE,
    PRIORS,
    GMRFPrior,
    MapPrior,
    prior_from_config,
)
from bayesmap.model.radial import (
    CONVECTIVE_BLUESHIFT,
    equatorial_velocity_of,
    velocity_config,
    velocity_from_config,
    velocity_parameter,
)
from bayesmap.sphere.kernels import KERNELS, LAWS, physical_limb_darkening
from bayesmap.sphere.kernels import limb_darkening as _limb_darkening
from bayesmap.util import validate as _validate
from bayesmap.util.registry import checked_config
from bayesmap.util.types import FloatArray

__all__ = ["Fitted", "Posterior", "SurfaceModel"]

# the arguments every model accepts, whether or not it samples them (defaults below)
_COMMON = ("position_angle", "angular_radius", "period", "u1", "u2")


@dataclass(frozen=True)
class _Arguments:
    """The model's arguments as :meth:`SurfaceModel.batch` reads them.

    ``allowed``: every accepted name; ``required``: those without a default; ``defaults``:
    the fixed values (and Ω = 0, θ★ = 1 where not sampled); ``model_args``/``order``: the
    arguments the engine sees, in the order of the parameters; ``bounded``: (argument,
    comparison, bound) for each finite side of the domains checked on the argument itself
    (and θ★ > 0); ``prior``: the map prior's arguments; ``positional``: the positional order.
    """

    allowed: frozenset[str]
    required: frozenset[str]
    defaults: dict[str, float]
    model_args: frozenset[str]
    order: tuple[str, ...]
    bounded: tuple[tuple[str, np.ufunc, float], ...]
    prior: tuple[str, ...]
    positional: tuple[str, ...]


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
        Further channels, each of a registered kind (:mod:`bayesmap.model.kinds`).
    mean_variance : float, optional
        Prior variance of the l = 0 coefficient of the default prior (see
        :mod:`bayesmap.model.priors`).
    prior : MapPrior, optional
        The map prior (default: :class:`~bayesmap.model.priors.GMRFPrior` with ``mean_variance``).
    components : sequence of LinearComponent, optional
        Columns that depend on sampled parameters, marginalised with the map.
    sky_orientation : bool, optional
        Sample the position angle Ω and β over [−π/2, π/2].  Default: exactly when an
        astrometric channel is on sky axes (``frame="sky"``, e.g. ``along_scan``).
        Photometry alone cannot see Ω nor the sign of β: (β, Ω) and (−β, Ω + π) with the
        map mirrored give the same light curve; astrometry sees the sense in which the
        photocentre turns and tells them apart.  Astrometry alone has its own exact
        symmetry: (β, Ω + π) with the map's l ≥ 1 part negated (a dark spot for a bright
        one) gives the same abscissae, so the map's sign needs photometry.
    angular_radius : float, optional
        θ★ in mas: astrometric inputs are then in mas.  Fixed unless given a prior.
    limb_darkening : sequence of float or {"linear", "quadratic"}
        The polynomial law of ``shared/CONVENTIONS.md`` for every channel: (u1,) or
        (u1, u2) fixed there unless freed (``fixed={"u1": None}`` or a prior), or a law by
        name, sampled with the physical priors (uniform on [0, 1], or on the triangle).
        Default: none.  The period is the parameter ``period``, fixed at ``period`` unless
        given a prior (``priors={"period": bm.Normal(P, sd)}``).
    nuisances, nuisance_columns, nuisance_scale
        Fixed linear nuisances marginalised with the map (:mod:`bayesmap.model.components`):
        ``None`` (the five standard ones for along-scan data), True (also x/y offsets for
        2-D astrometry), False, or a :class:`~bayesmap.model.components.Nuisances`; extra
        columns by name; the prior width factor.
    radial_velocity : RadialVelocityData, optional
        RVs in m/s (:mod:`bayesmap.model.radial`), one channel and one marginalised
        ``rv_offset`` per instrument.
    equatorial_velocity : float or Prior
        v_eq = 2πR★/P in km/s, fixed, or sampled under the prior given (required with RVs).
    convective_blueshift : float or Prior
        δV_c in m/s (default 0: no convective term), fixed or sampled under the prior given.
    noise_scale, excess_noise : bool or sequence of str
        A noise model for real data (:mod:`bayesmap.model.noise`): for the channel kinds
        named (True: every kind), σ² → s²σ² + ε² with a sampled scale s
        (``noise_scale_<kind>``) and/or excess noise ε (``excess_noise_<kind>``, in the
        data's unit).  Default: σ exact.

    Raises
    ------
    ValueError
        No data, bad L or period, a channel of an unknown kind.  A channel with fewer
        than 2L+1 epochs warns (:class:`~bayesmap.data.channels.AliasingWarning`): the
        evidence stays exact, but degree L cannot be resolved without aliasing.
    """

    #: The parameters of the default model, in order (:mod:`bayesmap.model.parameters`);
    #: an instance's own ``parameters`` add what its parts declare.
    parameters: tuple[Parameter, ...] = tuple(PARAMETERS[n]
                                              for n in ("beta", "log10_lam", "gamma", "kappa"))

    def __init__(self, L: int, period: float = 1.0, t0: float = 0.0,
                 astrometry: AstrometricData | None = None,
                 photometry: PhotometricData | None = None,
                 *, along_scan: AlongScanData | None = None, channels: Sequence[Channel] = (),
                 mean_variance: float = DEFAULT_MEAN_VARIANCE, prior: MapPrior | None = None,
                 components: Sequence[LinearComponent] = (), sky_orientation: bool | None = None,
                 angular_radius: float | None = None, nuisances: bool | Nuisances | None = None,
                 nuisance_columns: Mapping[str, ArrayLike] | None = None,
                 nuisance_scale: float = DEFAULT_NUISANCE_SCALE,
                 limb_darkening: Sequence[float] | str = (),
                 noise_scale: bool | Sequence[str] = False,
                 excess_noise: bool | Sequence[str] = False,
                 radial_velocity: RadialVelocityData | None = None,
                 equatorial_velocity: float | Any = None,
                 convective_blueshift: float | Any = 0.0) -> None:
        self.L = _validate.degree(L)
        self.period = _validate.positive_scalar(period, "period")
        self.t0 = _validate.finite_scalar(t0, "t0")
        self.prior = GMRFPrior(mean_variance) if prior is None else _checked_prior(prior)
        if prior is not None:
            _check_prior_blocks(self.prior, self.L)
        self.components = tuple(_checked_component(c) for c in components)
        self.astrometry = _checked(astrometry, AstrometricData, "astrometry")
        self.photometry = _checked(photometry, PhotometricData, "photometry")
        along_scan = _checked(along_scan, AlongScanData, "along_scan")
        radial_velocity = _checked(radial_velocity, RadialVelocityData, "radial_velocity")
        self.velocities = {"convective_blueshift": velocity_parameter(CONVECTIVE_BLUESHIFT,
                                                                      convective_blueshift)}
        rv_channels: tuple[Channel, ...] = ()
        if radial_velocity is not None:
            blueshift = self.velocities["convective_blueshift"].fixed != 0.0
            rv_channels = radial_velocity.channels(blueshift=blueshift)
        self.channels = _gather_channels(astrometry, photometry, along_scan,
                                         (*rv_channels, *channels))
        self.kinds = tuple(_kind_of(c) for c in self.channels)
        if any(k.name == "rv" for k in self.kinds):
            self.velocities["equatorial_velocity"] = equatorial_velocity_of(
                equatorial_velocity, self.channels, self.kinds,
                orbit=any(getattr(c, "radial_velocity", False) for c in self.components))
        self.sky = _sky_orientation(self.channels, self.kinds, sky_orientation)
        _check_component_frames(self.components, self.channels, self.kinds)
        self.angular_radius = None if angular_radius is None else \
            _validate.positive_scalar(angular_radius, "angular_radius")
        if along_scan is not None and along_scan.unit == "mas" and self.angular_radius is None:
            raise ValueError("expected angular_radius (θ★ in mas) for along-scan data in mas "
                             "(read from a Gaia or along-scan file); got none: without it the "
                             "star would be 1 mas across. SurfaceModel(..., along_scan=data, "
                             "angular_radius=θ★), or a prior on angular_radius")
        self._set_limb_darkening(limb_darkening)
        self.noise = NoiseModel.create([k.name for k in self.kinds], noise_scale, excess_noise)
        self.parameters = self._declare_parameters()
        self.y = np.concatenate([c.values for c in self.channels])
        if isinstance(nuisances, Nuisances):
            self.nuisances = nuisances
        else:
            self.nuisances = build_nuisances(
                self.channels, self.y, astrometry=astrometry, along_scan=along_scan,
                offsets=(along_scan is not None) if nuisances is None else bool(nuisances),
                extra=nuisance_columns, scale=nuisance_scale, rv_offsets=nuisances is not False)
        #: What the set-up warned about (aliasing, a period the epochs cannot sample), kept for
        #: reports, since a model rebuilt from a run file does not warn again.
        self.notes: list[str] = []
        self._warn_aliasing()
        self.engine = self._build_engine()
        self._declarations = self._declare_arguments()
        self._defaults_of_size: tuple[int, dict[str, FloatArray]] | None = None

    # ------------------------------------------------------------------ set-up
    def _set_limb_darkening(self, law: Sequence[float] | str) -> None:
        if isinstance(law, str):
            if law not in LAWS:
                raise ValueError("expected limb_darkening as (u1,), (u1, u2) or one of "
                                 f"{sorted(LAWS)}; got {law!r}")
            K, values = LAWS[law], None
        else:
            u = _limb_darkening(law)
            if u.ndim != 1 or u.size > 2:
                raise ValueError("expected limb_darkening as (u1,) or (u1, u2); "
                                 f"got {np.asarray(law).tolist()}")
            K, values = u.size, u
            if K and not bool(physical_limb_darkening(u)):
                raise ValueError("expected physical limb darkening (linear: 0 <= u1 <= 1; "
                                 "quadratic: u1 >= 0, u1 + u2 <= 1, u1 + 2 u2 >= 0); "
                                 f"got {u.tolist()}")
        self.n_limb = K
        self.limb_darkening = None if values is None else tuple(float(v) for v in values)

    def _declare_parameters(self) -> tuple[Parameter, ...]:
        """Every part's parameters, in the order of the standard model
        (β, Ω, prior, θ★, scales, P, u, components)."""
        beta = PARAMETERS["beta"]
        out: list[Parameter] = []
        if self.sky:  # either pole may face us, and the spin axis points anywhere on the sky
            out += [replace(beta, prior=Cosine(-np.pi / 2, np.pi / 2)),
                    PARAMETERS["position_angle"]]
        else:
            out.append(beta)
        out += self.prior.parameters
        # astrometry in mas: θ★ scales its rows (fixed unless given a prior)
        if self.angular_radius is not None:
            out.append(replace(PARAMETERS["angular_radius"], fixed=self.angular_radius))
        for kind in dict.fromkeys(self.kinds):
            out += [self.velocities.get(p.name, p) for p in kind.parameters]
        out.append(replace(PARAMETERS["period"], fixed=self.period))
        for k in range(self.n_limb):
            p = PARAMETERS[f"u{k + 1}"]
            if self.n_limb == 1:
                p = replace(p, prior=Uniform(0.0, 1.0), domain=(0.0, 1.0))
            out.append(replace(p, fixed=None if self.limb_darkening is None
                               else self.limb_darkening[k]))
        for c in self.components:
            out += c.parameters
        out += self._noise_parameters()
        base = {p.name for p in SurfaceModel.parameters}
        # a subclass's own declarations
        own = [p for p in type(self).parameters if p.name not in base]
        # the subclass evaluates them, not the engine
        self._own = frozenset(p.argument for p in own)
        out += own
        names = [p.name for p in out]
        if len(set(names)) != len(names):
            raise ValueError("expected distinct parameter names from the model's parts; "
                             f"got {names}")
        return tuple(out)

    def _noise_parameters(self) -> tuple[Parameter, ...]:
        """The noise model's parameters, with each kind's median σ and unit for the excess's
        prior and label."""
        typical, units = {}, {}
        for k in self.noise.kinds:
            chans = [c for c, kind in zip(self.channels, self.kinds) if kind.name == k]
            typical[k] = float(np.median(np.concatenate([c.sigma for c in chans])))
            kind = next(kind for kind in self.kinds if kind.name == k)
            units[k] = self.unit_of(kind)
        return self.noise.parameters(typical, units)

    def unit_of(self, kind: ChannelKind) -> str:
        """The unit of a channel kind's values: mas (with an angular radius) or R★ for the
        astrometric kinds, the kind's own otherwise (flux, m/s)."""
        if kind.astrometric:
            return "mas" if self.angular_radius is not None else "R★"
        return kind.unit

    def _declare_arguments(self) -> _Arguments:
        """What :meth:`batch` accepts, requires and fills in, worked out once from the
        parameters."""
        by_arg = {p.argument: p for p in self.parameters if p.argument not in self._own}
        defaults: dict[str, float] = {}
        required: set[str] = set()
        for arg, p in by_arg.items():
            if arg in ("u1", "u2"):
                if self.limb_darkening is None:
                    required.add(arg)
                else:
                    defaults[arg] = self.limb_darkening[int(arg[1]) - 1]
            elif p.fixed is not None:
                defaults[arg] = float(p.to_argument(np.asarray(p.fixed)))
            elif arg != "position_angle":
                required.add(arg)
        defaults.setdefault("position_angle", 0.0)
        defaults.setdefault("angular_radius", 1.0)
        order = (*by_arg, *(k for k in ("position_angle", "angular_radius") if k not in by_arg))
        sides: list[tuple[str, float, bool, bool]] = [  # (argument, bound, open, lower)
            (p.argument, float(bound), is_open, lower)
            for p in by_arg.values() if p.argument == p.name and not p.periodic
            for bound, is_open, lower in zip(p.domain, p.open_bounds, (True, False))
            if np.isfinite(bound)]
        if "angular_radius" not in by_arg:  # θ★ > 0 even where it is not a parameter
            sides.append(("angular_radius", 0.0, True, True))
        ops = {(True, True): np.greater, (False, True): np.greater_equal,
               (True, False): np.less, (False, False): np.less_equal}
        bounded = tuple((arg, ops[is_open, lower], bound) for arg, bound, is_open, lower in sides)
        # a subclass's own: accepted, not read
        allowed = frozenset(by_arg) | frozenset(_COMMON) | self._own
        return _Arguments(allowed, frozenset(required), defaults,
                          frozenset(order), order, bounded, tuple(self.prior.arguments),
                          self._positional_order(by_arg))

    def _note(self, text: str, stacklevel: int) -> None:
        self.notes.append(text)
        warnings.warn(text, AliasingWarning, stacklevel=stacklevel + 1)

    def _warn_aliasing(self) -> None:
        self._warn_sampling()
        if self.L == 0 and any(k.astrometric for k in self.kinds):
            self._note("degree L=0: astrometry sees no degree-0 harmonic and carries no "
                       "information; use L >= 1", stacklevel=3)
        for c in self.channels:
            if c.size < 2 * self.L + 1:
                self._note(f"channel {c.name!r} has {c.size} epochs, fewer than 2L+1 = "
                           f"{2 * self.L + 1}: degree L={self.L} is aliased", stacklevel=3)

    def _warn_sampling(self) -> None:
        """A period the epochs cannot sample: shorter than twice their smallest spacing, or
        longer than 100 times their span."""
        t = np.unique(np.concatenate([c.times for c in self.channels]))
        if t.size < 2:
            return
        spacing, span = float(np.min(np.diff(t))), float(t[-1] - t[0])
        P = self.period
        if P < 2 * spacing:
            self._note(
                f"period {P:g} is shorter than twice the smallest spacing between epochs "
                f"({2 * spacing:g}, in the units of the times): no two epochs are close enough "
                "in phase to follow the rotation, so the fit will say nothing about the surface "
                "(check the period's unit)", stacklevel=4)
        elif P > 100 * span:
            self._note(
                f"period {P:g} is longer than 100 times the span of the epochs ({span:g}, in the "
                "units of the times): the star turns by less than 4° while it is observed, so "
                "the data cannot tell its longitudes apart and the fit will say nothing about "
                "the surface (check the period's unit)", stacklevel=4)

    def _build_engine(self) -> EvidenceEngine:
        """The terms the channels use (in canonical order), each row's weights on them, and the
        engine."""
        used: set[Term] = set()
        for c, kind in zip(self.channels, self.kinds):
            used.update(t for col, t in kind.terms if np.any(c.projection[:, col] != 0))
        if self.sky:  # Ω turns both moments even where one of them has no weight
            used.update(t for col, t in KINDS["moments"].terms if t.turned)
        terms = sorted(used, key=lambda term: (term.kernel_index, term.scale, term.turned))
        weights = np.zeros((self.y.size, len(terms)))
        o = 0
        for c, kind in zip(self.channels, self.kinds):
            for col, term in kind.terms:
                if term in used:
                    weights[o:o + c.size, terms.index(term)] = c.projection[:, col]
            o += c.size
        self.terms = tuple(terms)
        self.used_channels = tuple(dict.fromkeys(KERNELS[term.kernel_index] for term in terms))
        sigma = np.concatenate([c.sigma for c in self.channels])
        t = np.concatenate([c.times for c in self.channels])
        rows = np.concatenate([np.full(c.size, c.name) for c in self.channels])
        row_kinds = np.concatenate([np.full(c.size, k.name)
                                    for c, k in zip(self.channels, self.kinds)])
        engine = EvidenceEngine(self.L, self.period, self.t0, terms, t, weights, sigma, self.y,
                                rows, self.nuisances, self.components, self.prior, self.sky,
                                noise=self.noise, row_kinds=tuple(row_kinds.tolist()),
                                row_projection=np.concatenate([c.projection
                                                               for c in self.channels]),
                                row_frames=tuple(f for c in self.channels
                                                 for f in [c.frame] * c.size))
        self.n_data = engine.n_data
        self.noise_variance = sigma**2
        return engine

    @property
    def n_coeffs(self) -> int:
        """Number of map coefficients, (L + 1)²."""
        return (self.L + 1) ** 2

    @property
    def mean_variance(self) -> float:
        """The l = 0 prior variance of the default prior
        (:class:`~bayesmap.model.priors.GMRFPrior`)."""
        return float(getattr(self.prior, "mean_variance", DEFAULT_MEAN_VARIANCE))

    def config(self) -> dict[str, Any]:
        """JSON-ready set-up (everything but the data) that :meth:`from_config` rebuilds the
        model from.

        The keys of the standard model are those of earlier releases (a stored run still
        resumes); a non-default prior adds ``prior`` and components add ``components``.
        """
        law: list[float] | str = list(self.limb_darkening or ()) \
            if self.limb_darkening is not None or not self.n_limb \
            else {v: k for k, v in LAWS.items()}[self.n_limb]
        out: dict[str, Any] = {
            "L": self.L, "period": self.period, "t0": self.t0, "mean_variance": self.mean_variance,
            "sky_orientation": self.sky, "angular_radius": self.angular_radius,
            "limb_darkening": law, "nuisance_names": list(self.nuisances.names),
            "nuisance_sd": [float(v) for v in self.nuisances.sd]}
        if not isinstance(self.prior, GMRFPrior) or type(self.prior) is not GMRFPrior:
            out["prior"] = self.prior.config()
        if self.components:
            out["components"] = [c.config() for c in self.components]
        if self.noise.active:
            out["noise"] = self.noise.config()
        if "equatorial_velocity" in self.velocities:
            out["radial_velocity"] = {k: velocity_config(p) for k, p in self.velocities.items()}
        return out

    @classmethod
    def from_config(cls, config: Mapping[str, Any], channels: Sequence[Channel],
                    nuisance_columns: FloatArray | None = None) -> SurfaceModel:
        """The model of :meth:`config` on ``channels`` (no aliasing warning: it was given at fit
        time)."""
        cols = (np.zeros((sum(c.size for c in channels), 0)) if nuisance_columns is None
                else nuisance_columns)
        mean_variance = float(config.get("mean_variance", DEFAULT_MEAN_VARIANCE))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AliasingWarning)
            theta = config.get("angular_radius")
            noise = config.get("noise") or {}
            rv: dict[str, Any] = {k: velocity_from_config(v) for k, v in
                                  (config.get("radial_velocity") or {}).items()}
            return cls(int(config["L"]), float(config["period"]), float(config["t0"]),
                       channels=channels, mean_variance=mean_variance,
                       prior=prior_from_config(config.get("prior"), mean_variance),
                       components=[component_from_config(c) for c in config.get("components", ())],
                       sky_orientation=bool(config.get("sky_orientation", False)),
                       angular_radius=None if theta is None else float(theta),
                       nuisances=nuisances_from_record(config, cols),
                       limb_darkening=config.get("limb_darkening", ()),
                       noise_scale=noise.get("noise_scale", ()),
                       excess_noise=noise.get("excess_noise", ()), **rv)

    def __repr__(self) -> str:
        names = ", ".join(f"{c.name}:{c.size}" for c in self.channels)
        return f"SurfaceModel(L={self.L}, period={self.period}, channels=[{names}])"

    # ------------------------------------------------------------------ the named batch
    @property
    def positional(self) -> tuple[str, ...]:
        """The argument names in positional order: β, the prior's, Ω, θ★, P, u1, u2, then the
        kinds' scales and the components' arguments."""
        return self._declarations.positional

    def _named(self, args: tuple[Any, ...], params: Mapping[str, Any], geometry_only: bool = False
               ) -> dict[str, Any]:
        """Positional arguments (or one mapping) and keywords as ``{argument: value}``; None
        means the default.

        Positional order: :attr:`positional`, or (β, Ω, θ★, P, u1, u2) for the geometry alone.
        """
        if len(args) == 1 and isinstance(args[0], Mapping):
            params = {**args[0], **params}
            args = ()
        names: tuple[str, ...] = ("beta", *_COMMON) if geometry_only else \
            self._declarations.positional
        if len(args) > len(names):
            raise TypeError(f"expected at most {len(names)} positional arguments {names}; "
                            f"got {len(args)}")
        named = dict(zip(names, args))
        for k, v in params.items():
            if k in named:
                raise TypeError(f"got two values for argument {k!r}")
            named[k] = v
        return {k: v for k, v in named.items() if v is not None}

    def batch(self, *args: Any, geometry_only: bool = False, **params: Any
              ) -> tuple[tuple[int, ...], Batch, NDArray[np.bool_]]:
        """The named parameter batch (flattened), its broadcast shape and which sets lie in the
        support.

        Arguments by model argument name (``lam``, not ``log10_lam``), positionally in the
        order of :attr:`positional`, or one mapping.  Unknown names, complex or non-numeric
        values and arguments the model does not have raise ``ValueError``; values outside
        the support are flagged (the evidence is then −inf).  ``geometry_only`` lets the
        prior's, the noise model's and the components' arguments be left out (for the design
        and the sensitivity).
        """
        named = self._named(args, params)
        decl = self._declarations
        unknown = named.keys() - decl.allowed
        if unknown:
            raise ValueError(f"expected arguments among {sorted(decl.allowed)}; "
                             f"got {sorted(unknown)}")
        self._refuse_absent(named)
        missing = decl.required - named.keys()
        if geometry_only:
            missing -= {*self.prior.arguments, *self.noise.arguments,
                        *(a for c in self.components for a in c.arguments)}
        if missing:
            if "u1" in missing or "u2" in missing:
                raise ValueError("expected u1, u2 for a model whose limb darkening is sampled; "
                                 "got none")
            raise ValueError(f"expected values for {sorted(missing)}; got none for them")
        raw = {k: np.asarray(v) for k, v in named.items() if k in decl.model_args}
        for name, v in raw.items():
            if v.dtype.kind == "c":
                raise ValueError(f"expected real {name}; got complex values (dtype {v.dtype})")
            if v.dtype.kind not in "iuf":
                raise ValueError(f"expected numeric {name}; got dtype {v.dtype}")
        try:
            shapes = {v.shape for v in raw.values()}
            shape = next(iter(shapes)) if len(shapes) == 1 else np.broadcast_shapes(*shapes)
        except ValueError:
            listed = ", ".join(f"{k} {v.shape}" for k, v in raw.items() if v.shape)
            raise ValueError(f"expected arguments that broadcast to one shape; got {listed}"
                             ) from None
        size = math.prod(shape)
        # read-only from here on (views of float64 input, copies of the rest); the defaults are
        # finite, positive where they must be, and shared between calls of one size
        given = {k: (v if v.shape == shape
                     else np.broadcast_to(v, shape)).astype(float, copy=False).ravel()
                 for k, v in raw.items()}
        flat = {**self._default_arrays(size), **given}
        ok = np.isfinite(np.concatenate(list(given.values()))).reshape(-1, size).all(axis=0) \
            if given else np.ones(size, dtype=bool)
        for arg, compare, bound in decl.bounded:  # finite already: the finite bounds alone
            if arg in given:  # the defaults lie in their domains
                ok &= compare(given[arg], bound)
        prior_args = {a: flat[a] for a in decl.prior if a in flat}
        if len(prior_args) == len(decl.prior):
            with np.errstate(invalid="ignore"):
                ok &= self.prior.support(prior_args)
        law = np.stack([flat[f"u{k + 1}"] for k in range(self.n_limb)], axis=-1) if self.n_limb \
            else np.zeros((ok.size, 0))
        if self.n_limb:
            ok &= physical_limb_darkening(law)
        extra = {a: flat[a] for c in self.components for a in c.arguments if a in flat}
        for c in self.components:
            if all(a in flat for a in c.arguments):  # absent only for the geometry
                ok &= np.asarray(c.support({a: flat[a] for a in c.arguments}), dtype=bool)
        scales = {name: flat[name] for _, name in self.engine.scaled}
        noise = {a: flat[a] for a in self.noise.arguments if a in flat}
        batch = Batch(flat["beta"], prior_args, flat["position_angle"] if self.sky else None,
                      scales, flat["period"], law, extra, noise)
        return shape, batch, ok

    def _positional_order(self, by_arg: Mapping[str, Parameter]) -> tuple[str, ...]:
        """β, the prior's arguments, Ω, θ★, P, u1, u2 (the GMRF order of earlier releases), then
        the kinds' scales and the components' arguments in declaration order."""
        head = ("beta", *self.prior.arguments, *_COMMON)
        return head + tuple(a for a in by_arg if a not in head)

    def _default_arrays(self, size: int) -> dict[str, FloatArray]:
        """Read-only (size,) arrays of the default arguments, kept for the last size asked."""
        cached = self._defaults_of_size
        if cached is None or cached[0] != size:
            arrays = {}
            for k, v in self._declarations.defaults.items():
                a = np.full(size, v)
                a.flags.writeable = False
                arrays[k] = a
            self._defaults_of_size = cached = (size, arrays)
        return cached[1]

    def _refuse_absent(self, named: Mapping[str, Any]) -> None:
        """The arguments every model accepts, given where the model does not have them."""
        ld = [k for k in ("u1", "u2")[self.n_limb:] if k in named]
        if ld:
            raise ValueError("expected no limb-darkening coefficient beyond the model's law "
                             f"(u1..u{self.n_limb}); build the model with limb_darkening=... "
                             "to fit one")
        if not self.sky and "position_angle" in named and \
                np.any(np.asarray(named["position_angle"]) != 0):
            raise ValueError("expected position_angle = 0 for a model whose astrometry has the "
                             "spin axis along +Y (frame 'spin'); the position angle needs "
                             "sky-frame data or sky_orientation=True")
        if self.angular_radius is None and "angular_radius" in named and \
                np.any(np.asarray(named["angular_radius"]) != 1.0):
            raise ValueError("expected no angular_radius for a model in stellar radii; "
                             "build the model with angular_radius=... to fit astrometry in "
                             "angular units")

    def _one(self, args: tuple[Any, ...], params: Mapping[str, Any],
             geometry_only: bool = False) -> Batch:
        """One validated parameter set as a batch of size 1; refuses what lies outside the
        support."""
        named = self._named(args, params, geometry_only)
        if "beta" in named:
            b = _validate.latitude_of_sub_observer(named["beta"])
            if b.ndim != 0:
                raise ValueError(f"expected a scalar beta; got shape {b.shape}")
        for k in ("lam", "gamma"):
            if k in named and k in self.prior.arguments:
                _validate.positive_scalar(named[k], k)
        for k in ("kappa", "position_angle"):
            if k in named:
                _validate.finite_scalar(named[k], k)
        for k in ("angular_radius", "period"):
            if k in named:
                _validate.positive_scalar(named[k], k)
        shape, batch, ok = self.batch(geometry_only=geometry_only, **named)
        if shape != ():
            raise ValueError(f"expected scalar parameters; got shape {shape}")
        if not ok[0]:
            if self.n_limb and not bool(physical_limb_darkening(batch.law[0])):
                raise ValueError("expected physical limb darkening; "
                                 f"got u = {batch.law[0].tolist()}")
            raise ValueError(f"expected parameters in the model's support; got {batch.one()}")
        return batch

    # ------------------------------------------------------------------ public
    def log_evidence(self, *args: Any, **params: Any) -> FloatArray | float:
        r"""Log marginal likelihood :math:`\log N(\mathbf y; A\mu, D + A\Sigma A^T + N S N^T)`.

        Arguments by name (``beta``, the prior's ``lam``, ``gamma``, ``kappa``, and
        ``position_angle``, ``angular_radius``, ``period``, ``u1``, ``u2`` and any part's
        own), positionally in the order of :attr:`positional`, or one mapping.  All
        broadcast; returns a float for scalar input.  Parameters outside the support
        (|β| > π/2, λ ≤ 0, γ ≤ 0, θ★ ≤ 0, P ≤ 0, unphysical limb darkening, non-finite)
        give −inf, never NaN, as a log density should.  ``position_angle`` (Ω, radians)
        matters for sky-frame models, ``angular_radius`` (θ★, mas; default the model's)
        for angular units, ``period`` (default the model's) and ``u1``, ``u2`` (default
        the model's law) for every model.
        """
        shape, batch, ok = self.batch(*args, **params)
        out = np.full(batch.size, -np.inf)
        if ok.any():
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                quad, logdet = self.engine.terms_of(batch if ok.all() else batch.take(ok))
                val = -0.5 * (quad + logdet + self.n_data * np.log(2.0 * np.pi))
            out[ok] = np.where(np.isnan(val), -np.inf, val)  # overflowing prior variances
        res = out.reshape(shape)
        return float(res) if res.ndim == 0 else res

    def misfit(self, *args: Any, **params: Any) -> FloatArray | float:
        """The paper's minimised objective y^T C^{-1} y (data misfit plus GMRF penalty at the
        MAP)."""
        shape, batch, ok = self.batch(*args, **params)
        out = np.full(batch.size, np.inf)
        if ok.any():
            out[ok] = self.engine.terms_of(batch if ok.all() else batch.take(ok))[0]
        res = out.reshape(shape)
        return float(res) if res.ndim == 0 else res

    def sensitivity(self, *args: Any, **params: Any) -> FloatArray:
        """B(β, u) of the model's terms, turned by Ω and scaled, with the nuisances' identity block.

        Only the geometry matters here: the prior's arguments may be left out.
        """
        return self.engine.sensitivity(self._one(args, params, geometry_only=True))

    def joint_posterior(self, *args: Any, **params: Any) -> Posterior:
        """Conditional Gaussian of the map coefficients, the nuisances and the components'
        amplitudes, (n + k + m,)."""
        return self._joint_posterior(self._one(args, params))

    def _joint_posterior(self, batch: Batch) -> Posterior:
        # overflowing prior variances: refused below
        with np.errstate(over="ignore", invalid="ignore"):
            V, v, var, root, mu = self.engine.whitened_system(batch)
        where = ", ".join(f"{k}={val}" for k, val in batch.one().items()
                          if k in ("beta", *self.prior.arguments))
        if not np.all(np.isfinite(var)):
            raise ValueError(f"expected finite prior variances; got an overflow at {where}: "
                             "the conditional posterior overflowed")
        return gaussian_posterior(V, var, v, where, root=root, shift=mu)

    def posterior(self, *args: Any, **params: Any) -> Posterior:
        """Conditional Gaussian posterior of the map coefficients at fixed parameters
        (nuisances marginalised)."""
        j = self.joint_posterior(*args, **params)
        n = self.n_coeffs
        return replace(j, mean=j.mean[:n], cov=j.cov[:n, :n], _size=n)

    def nuisance_posterior(self, *args: Any, **params: Any) -> NuisancePosterior:
        """Conditional Gaussian of the linear nuisances and components at fixed parameters
        (the map marginalised).

        ``.names`` as in :mod:`bayesmap.model.components` (the fixed nuisances, then each
        component's); ``.mean``, ``.cov`` in the data's units (mas, mas/yr for Gaia data).
        Raises ``ValueError`` if the model has none.
        """
        batch = self._one(args, params)
        if not self.nuisances.size and not self.components:
            raise ValueError("expected a model with linear nuisances (along_scan data, "
                             "nuisances=True or nuisance_columns=...) or components; "
                             "this one has none")
        # v is already less the prior mean's prediction
        V, v, var, root, _ = self.engine.whitened_system(batch)
        n = self.n_coeffs
        if root is not None:
            V = np.concatenate([V[:, :n] @ root, V[:, n:]], axis=1)
            var = np.concatenate([np.ones(n), var[n:]])
        names = (*self.nuisances.names, *self.engine.component_names)
        linear = Nuisances(names, np.zeros((0, len(names))), np.sqrt(var[n:]))
        return nuisance_gaussian(V, var[:n], linear, v)

    def fitted(self, *args: Any, **params: Any) -> Fitted:
        r"""The posterior-mean prediction of every data row at fixed parameters: the map, the
        nuisances and the components together, with each row's leverage and noise sd.

        The leverage of row i is :math:`H_{ii} = x_i^T\,\mathrm{Cov}\,x_i/\sigma_i^2`, the
        diagonal of the hat matrix of the joint conditional posterior (x_i the row of
        [A, nuisance columns, component columns]); summed over a channel's rows it is the
        number of parameters that channel's data effectively fit, so a channel's degrees
        of freedom are N_c − Σ H_ii.  σ_i is the noise model's (the formal σ without one).
        """
        batch = self._one(args, params)
        post = self._joint_posterior(batch)
        cols = [self.engine.design(batch), self.nuisances.columns]
        C = self.engine.component_columns(batch)
        if C is not None:
            cols.append(C[0])
        X = np.concatenate(cols, axis=1)
        noise = self.engine.noise_sigma(batch)
        sd = np.sqrt(self.noise_variance) if noise is None else noise[0]
        leverage = np.einsum("ij,jk,ik->i", X, post.cov, X, optimize=True) / sd**2
        return Fitted(X @ post.mean, np.clip(leverage, 0.0, 1.0), sd)

    def noise_sd(self, *args: Any, **params: Any) -> FloatArray:
        """Each stacked row's noise sd at the named parameters: the noise model's
        √(s²σ² + ε²) (:mod:`bayesmap.model.noise`), the formal σ without one or where its
        parameters are not given."""
        batch = self._one(args, params, geometry_only=True)
        sd = self.engine.noise_sigma(batch)
        return np.sqrt(self.noise_variance) if sd is None else sd[0]

    def channel_weights(self, position_angle: float = 0.0) -> list[FloatArray]:
        """Each channel's weights of the model's (X, Y, F), (N, 3): sky-frame weights turned
        back by Ω."""
        co, si = (np.cos(position_angle), np.sin(position_angle)) if self.sky else (1.0, 0.0)
        turn = np.array([[co, -si, 0.0], [si, co, 0.0], [0.0, 0.0, 1.0]])
        return [np.asarray(c.projection) @ turn for c in self.channels]

    projections = channel_weights  # the name of earlier releases

    def design(self, *args: Any, **params: Any) -> FloatArray:
        """Dense stacked design matrix A of the map, (N_total, n); nuisance and component
        columns are separate.

        Only the geometry matters here: the prior's arguments may be left out.
        """
        return self.engine.design(self._one(args, params, geometry_only=True))

    def predict(self, coefficients: ArrayLike, *args: Any,
                channels: Sequence[Channel] | None = None,
                **params: Any) -> list[FloatArray]:
        """The map's prediction A a on each channel, at the named parameters.

        ``coefficients`` (n,) or (K, n); returns one array per channel, (N_c,) or (K, N_c).
        ``channels`` gives other rows to predict (channels of the model's kinds, e.g. a
        fine time grid), default the model's own.  The linear nuisances and components are
        not included (see :meth:`nuisance_posterior`).
        """
        a = _validate.real_array(coefficients, "coefficients")
        if a.shape[-1] != self.n_coeffs or a.ndim > 2:
            raise ValueError(f"expected coefficients of shape ({self.n_coeffs},) or "
                             f"(K, {self.n_coeffs}); got {a.shape}")
        batch = self._one(args, params, geometry_only=True)
        B = self.engine.sensitivity(batch)[: self.engine.r_map, : self.n_coeffs]
        period = float(batch.period[0])
        out = []
        for c in self.channels if channels is None else channels:
            kind = _kind_of(c)
            weights = np.zeros((c.size, len(self.terms)))
            for col, t in kind.terms:
                if t in self.terms:
                    weights[:, self.terms.index(t)] = c.projection[:, col]
                elif np.any(c.projection[:, col] != 0):
                    raise ValueError("expected channels of the model's terms; "
                                     f"channel {c.name!r} has a {t.kernel!r} term the model "
                                     "does not")
            basis = _basis(c.times, weights, self.L, period, self.t0)
            out.append((basis @ B @ a.T).T)
        return out


@dataclass(frozen=True)
class Fitted:
    """:meth:`SurfaceModel.fitted`: per stacked data row, the posterior-mean prediction, the
    leverage H_ii and the noise sd (the noise model's)."""

    prediction: FloatArray
    leverage: FloatArray
    sigma: FloatArray


# ------------------------------------------------------------------------------ assembly helpers
def _basis(times: FloatArray, weights: FloatArray, L: int, period: float, t0: float) -> FloatArray:
    from bayesmap.forward.design import sinusoids

    W = sinusoids(times, L, period, t0)
    return (weights[:, :, None] * W[:, None, :]).reshape(times.size, -1)


def _checked(value: Any, cls: type, name: str) -> Any:
    if value is not None and not isinstance(value, cls):
        raise TypeError(f"expected {name} to be {cls.__name__}; got {type(value).__name__}")
    return value


def _checked_prior(prior: Any) -> MapPrior:
    if not isinstance(prior, MapPrior):
        raise TypeError("expected prior to be a MapPrior (e.g. GMRFPrior); "
                        f"got {type(prior).__name__}")
    checked_config(prior, PRIORS, "prior")
    return prior


def _check_prior_blocks(prior: MapPrior, L: int) -> None:
    """The prior's blocks at its parameters' 10%, 50% and 90% prior quantiles, refused by name
    unless of the declared shape, finite and (variances) positive where the prior supports."""
    args = {p.argument: p.to_argument(np.asarray(p.prior.sample_quantiles([0.1, 0.5, 0.9])))
            for p in prior.parameters}
    name, n = type(prior).__name__, (L + 1) ** 2
    with np.errstate(all="ignore"):
        ok = np.asarray(prior.support(args), dtype=bool) if args else np.ones(3, dtype=bool)
        shape: tuple[int, ...]
        if prior.diagonal:
            what, shape = "degree_variance", (3, L + 1)
            block = np.asarray(prior.degree_variance(L, args))
        else:
            what, shape = "order_roots", (3, L + 1, L + 1, L + 1)
            block = np.asarray(prior.order_roots(L, args))
        mean = prior.mean(L, args)
    if block.shape != shape:
        raise ValueError(f"expected {name}.{what} of shape {shape} for 3 argument sets at L = {L}; "
                         f"got shape {block.shape}")
    bad = ~np.isfinite(block[ok]) | ((block[ok] <= 0) if prior.diagonal else False)
    if np.any(bad):
        raise ValueError(f"expected {name}.{what} finite{' and positive' * prior.diagonal} "
                         f"at its parameters' prior quantiles {args}; got {block[ok].tolist()}")
    if mean is not None and (np.shape(mean) != (3, n) or not np.all(np.isfinite(mean))):
        raise ValueError(f"expected {name}.mean of shape (3, {n}), finite; got "
                         f"{np.shape(mean)}")


def _checked_component(c: Any) -> LinearComponent:
    if not isinstance(c, LinearComponent):
        raise TypeError(f"expected LinearComponent objects in components; got {type(c).__name__}")
    checked_config(c, COMPONENTS, "component")
    return c


def _check_component_frames(components: Sequence[LinearComponent], channels: Sequence[Channel],
                            kinds: Sequence[ChannelKind]) -> None:
    """A component that acts on some frames (an orbit on the sky) needs astrometry there."""
    for comp in components:
        if getattr(comp, "radial_velocity", False) and not any(k.name == "rv" for k in kinds):
            raise ValueError(f"expected RV channels for {type(comp).__name__} on radial "
                             "velocities (radial_velocity=True); the model has none")
        if comp.frames and getattr(comp, "astrometry", True) and not any(
                k.astrometric and c.frame in comp.frames for c, k in zip(channels, kinds)):
            have = sorted({f"{c.name} ({k.name}, frame {c.frame!r})"
                           for c, k in zip(channels, kinds)})
            raise ValueError(f"expected astrometry in frame {' or '.join(comp.frames)} for "
                             f"{type(comp).__name__} (kind {comp.kind!r}): it moves the "
                             f"photocentre on the sky; the model has {have}"
                             + ("; for an orbit on the RVs alone, give it astrometry=False"
                                if getattr(comp, "radial_velocity", False) else ""))


def _gather_channels(astrometry: AstrometricData | None, photometry: PhotometricData | None,
                     along_scan: AlongScanData | None,
                     channels: Sequence[Channel]) -> tuple[Channel, ...]:
    chans: list[Channel] = []
    for data in (astrometry, photometry, along_scan):
        if data is not None:
            chans.extend(data.channels())
    for c in channels:
        if not isinstance(c, Channel):
            raise TypeError(f"expected Channel objects in channels; got {type(c).__name__}")
        chans.append(c)
    if not chans:
        raise ValueError("expected at least one of astrometry, photometry or channels; got none")
    names = [c.name for c in chans]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"expected distinct channel names (components and plots select channels "
                         f"by name); got {names}, with {twice} more than once")
    return tuple(chans)


def _kind_of(c: Channel) -> ChannelKind:
    if c.kind not in KINDS:
        raise ValueError(f"expected channel {c.name!r} of a registered kind {sorted(KINDS)}; "
                         f"got {c.kind!r} (import the module that registers it first)")
    kind = KINDS[c.kind]
    used = {col for col, _ in kind.terms}
    stray = [col for col in range(3) if col not in used and np.any(c.projection[:, col] != 0)]
    if stray:
        raise ValueError(f"expected channel {c.name!r} of kind {c.kind!r} to weigh only "
                         f"{' and '.join('XYF'[col] for col in sorted(used))}; got non-zero "
                         f"weights on {' and '.join('XYF'[col] for col in stray)}")
    if c.frame not in kind.frames:
        raise ValueError(f"expected channel {c.name!r} of kind {c.kind!r} in frame "
                         f"{' or '.join(kind.frames)}; got {c.frame!r}")
    return kind


def _sky_orientation(channels: Sequence[Channel], kinds: Sequence[ChannelKind],
                     requested: bool | None) -> bool:
    frames = {c.frame for c, k in zip(channels, kinds) if k.astrometric}
    if frames == {"spin", "sky"}:
        raise ValueError("expected astrometry in one frame: got channels with the spin axis "
                         "along +Y (frame 'spin', e.g. AstrometricData) and channels on sky axes "
                         "(frame 'sky', e.g. along-scan data) together")
    sky = ("sky" in frames) if requested is None else bool(requested)
    if not sky and "sky" in frames:
        raise ValueError("expected sky_orientation=True (or None) for channels on sky axes "
                         "(frame 'sky')")
    return sky
