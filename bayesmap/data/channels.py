"""Data containers: astrometric and photometric time series, and the general channel.

A *channel* is (times, the weights of (X, Y, F) per epoch, values, sigma) and a declared
*kind* (:mod:`bayesmap.model.kinds`) that says what those weights feed; the model never
guesses it from which weights are non-zero.  ``AstrometricData`` is two channels of kind
``astrometry`` (X with weights (1, 0, 0) and Y with (0, 1, 0)); ``PhotometricData`` is
one of kind ``photometry`` (weights (0, 0, 1)).  Along-scan astrometry at scan angle ψ
(:class:`AlongScanData`) is a single channel on sky axes (``frame="sky"``) with weights
(−sin ψ, cos ψ, 0) of the sky-frame moments (X'', Y''), i.e. w = Δα* sin ψ + Δδ cos ψ,
of kind ``along_scan``.  ``weights`` and ``projection`` name the same (N, 3) array
(``projection`` is the name of earlier releases).

Units: X, Y are first moments in stellar radii (CONVENTIONS.md), or in mas for a model
with an angular radius θ★; flux is in units of the flux of a uniform unit-intensity star.
Channels may have different times.

Noise scale.  The prior puts coefficients of order one on these units, so the noise
``sigma`` must lie in [:data:`SIGMA_MIN`, :data:`SIGMA_MAX`] = [1e-12, 1e100] and every
value must have ``|value| / sigma <= ``:data:`MAX_SIGNIFICANCE` (1e100; its square enters
χ²).  Outside, the containers raise a ``ValueError`` naming the column and the row: the
data are then almost surely in the wrong unit (radians or µas instead of stellar radii).

The lower bound is where the evidence stops being computable in float64 with an O(1)
prior, not where the data become implausible: for sigma below ~1e-13 the log evidence
depends on the 1e-16 rounding of the design matrix at the 1e-8 level (the problem's
condition number is (prior sd / sigma)²), and below ~1e-22 the fast evidence path of
:class:`bayesmap.SurfaceModel` fails to Cholesky-factor ``I + RᵀGR``.  Real data
(ppm photometry, µas astrometry of a mas-sized star) sit many decades above it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray

__all__ = [
    "MAX_SIGNIFICANCE",
    "RV_SIGMA_MIN",
    "SIGMA_MAX",
    "SIGMA_MIN",
    "AliasingWarning",
    "AlongScanData",
    "AstrometricData",
    "Channel",
    "PhotometricData",
    "RadialVelocityData",
]

#: Smallest accepted noise standard deviation (see the module docstring).
SIGMA_MIN = 1e-12
#: Largest accepted noise standard deviation; ``1/sigma**2`` stays far from underflow.
SIGMA_MAX = 1e100
#: Largest accepted ``|value| / sigma``; its square, a χ² term, stays far from overflow.
MAX_SIGNIFICANCE = 1e100

#: How to fix a sigma or value out of range; shared with :mod:`bayesmap.data.files`.
RESCALE_HINT = ("rescale the data: the model works in stellar radii (astrometry: give angular "
                "positions and errors, e.g. in µas, with the star's angular radius, "
                "read_astrometry(..., angular_radius=...)) "
                "and in units of the unspotted star's flux (photometry)")


class AliasingWarning(UserWarning):
    """Too few epochs to resolve the requested degree without aliasing."""


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def sigma_problem(sigma: FloatArray) -> tuple[int, str] | None:
    """First row whose noise is not acceptable, and what was expected there; ``None`` if all are.

    ``sigma`` must be finite.  The expectation is ``"sigma > 0"`` or, for a positive sigma
    outside [SIGMA_MIN, SIGMA_MAX], ``"sigma in [1e-12, 1e+100]"``.  Shared by the containers
    (which name the row) and :mod:`bayesmap.data.files` (which names the line).
    """
    bad = np.flatnonzero(sigma <= 0)
    if bad.size:
        return int(bad[0]), "sigma > 0"
    bad = np.flatnonzero((sigma < SIGMA_MIN) | (sigma > SIGMA_MAX))
    if bad.size:
        return int(bad[0]), f"sigma in [{SIGMA_MIN:g}, {SIGMA_MAX:g}]"
    return None


def significance_problem(values: FloatArray, sigma: FloatArray) -> int | None:
    """First row with ``|values| / sigma > MAX_SIGNIFICANCE`` (finite, positive sigma), or
    ``None``."""
    with np.errstate(over="ignore"):
        bad = np.flatnonzero(np.abs(values) > MAX_SIGNIFICANCE * sigma)
    return int(bad[0]) if bad.size else None


def significance_message(what: str, value: float, sig: float, where: str = "") -> str:
    """The error text for a value that :func:`significance_problem` found; ``where`` e.g.
    ``" at row 3"``."""
    with np.errstate(over="ignore"):
        ratio = abs(value) / sig
    return (f"expected |{what}| / sigma <= {MAX_SIGNIFICANCE:g} (its square enters chi^2); got "
            f"|{value!r}| / {sig!r} = {ratio:.3g}{where}; {RESCALE_HINT}")


def _columns(label: str, drop_nan: bool, *, pairs: tuple[tuple[str, str], ...] = (),
             **cols: Any) -> dict[str, FloatArray]:
    """Validate equal-length 1-D numeric columns; refuse (or drop) non-finite rows.

    Columns named ``sigma*`` must lie in [SIGMA_MIN, SIGMA_MAX]; each ``(value, sigma)``
    pair in ``pairs`` must have ``|value| / sigma <= MAX_SIGNIFICANCE``.  Rows in the
    messages are indices into the input, before any NaN row is dropped.
    """
    out: dict[str, FloatArray] = {}
    for name, v in cols.items():
        arr = _validate.real_array(v, f"{label} {name}", allow_nan=True)
        out[name] = arr
    t = out["times"]
    if t.ndim != 1:
        raise ValueError(f"expected {label} times of shape (N,); got {t.shape}")
    if t.size == 0:
        raise ValueError(f"expected at least one epoch in {label}; got an empty times array")
    for name, arr in out.items():
        if name.startswith("sigma") and arr.ndim == 0:
            out[name] = np.full(t.size, float(arr))
        elif arr.shape != t.shape:
            raise ValueError(
                f"expected {label} {name} of shape ({t.size},) matching times (N={t.size}); "
                f"got {arr.shape}"
            )
    bad = np.zeros(t.size, dtype=bool)
    for arr in out.values():
        bad |= ~np.isfinite(arr)
    row = np.arange(t.size)
    if bad.any():
        rows = np.flatnonzero(bad)
        shown = ", ".join(map(str, rows[:10])) + (" ..." if rows.size > 10 else "")
        if not drop_nan:
            raise ValueError(
                f"expected finite values in {label}; got NaN or inf in {rows.size} row(s): "
                f"{shown} (pass drop_nan=True to drop them)"
            )
        warnings.warn(f"dropping {rows.size} non-finite row(s) from {label}: {shown}", UserWarning,
                      stacklevel=3)
        out = {k: v[~bad] for k, v in out.items()}
        row = row[~bad]
        if out["times"].size == 0:
            raise ValueError(f"expected at least one finite epoch in {label}; "
                             "every row had NaN or inf")
    for name, arr in out.items():
        if name.startswith("sigma"):
            problem = sigma_problem(arr)
            if problem is not None:
                i, expected = problem
                got = f"got {float(arr[i])!r} at row {row[i]}"
                if expected == "sigma > 0":
                    raise ValueError(f"expected {label} {name} > 0; {got}")
                raise ValueError(f"expected {label} {name} in [{SIGMA_MIN:g}, {SIGMA_MAX:g}]; "
                                 f"{got}; {RESCALE_HINT}")
    for vname, sname in pairs:
        j = significance_problem(out[vname], out[sname])
        if j is not None:
            raise ValueError(significance_message(f"{label} {vname}", float(out[vname][j]),
                                                  float(out[sname][j]), f" at row {row[j]}"))
    return out


@dataclass(frozen=True)
class Channel:
    r"""One observed linear functional of the star per epoch.

    Attributes
    ----------
    name : str
    times : ndarray (N,)
    values : ndarray (N,)
    sigma : ndarray (N,), > 0
    projection : ndarray (N, 3)
        Weights of (X, Y, F) at each epoch.
    frame : {"spin", "sky"}
        ``"spin"``: X, Y are the moments of the conventions' sky frame, whose +Y is the
        projected spin axis (the default, and what :class:`AstrometricData` holds).
        ``"sky"``: X, Y are those moments turned by the position angle Ω onto fixed sky
        axes, :math:`(X'', Y'') = (X\cos\Omega - Y\sin\Omega,\; X\sin\Omega + Y\cos\Omega)`,
        so that Δα* = −X'' and Δδ = Y''; along-scan data are ``(−sin ψ, cos ψ, 0)``.
        A model with a sky-frame channel samples Ω.
    kind : str
        What the weights mean (:mod:`bayesmap.model.kinds`): ``"astrometry"``,
        ``"along_scan"``, ``"photometry"`` or ``"moments"`` (any combination of X, Y, F; the
        default of :meth:`create`), or a kind registered by an extension.  Declared, never
        read off the weights.
    """

    name: str
    times: FloatArray
    values: FloatArray
    sigma: FloatArray
    projection: FloatArray
    frame: str = "spin"
    kind: str = "moments"

    @classmethod
    def create(cls, name: str, times: ArrayLike, values: ArrayLike, sigma: ArrayLike,
               projection: ArrayLike, *, drop_nan: bool = False, frame: str = "spin",
               kind: str = "moments") -> Channel:
        """Validated channel; ``projection`` is (3,) for a fixed projection or (N, 3).

        Raises
        ------
        ValueError
            Empty, ragged, complex, non-numeric or non-finite input, a projection of the
            wrong shape, sigma outside [SIGMA_MIN, SIGMA_MAX] = [1e-12, 1e100] (sigma <= 0
            included), or ``|values| / sigma > 1e100``.
        """
        p = _validate.real_array(projection, f"{name} projection")
        if p.shape == (3,):
            cols = _columns(name, drop_nan, pairs=(("values", "sigma"),), times=times,
                            values=values, sigma=sigma)
            proj = np.tile(p, (cols["times"].size, 1))
        elif p.ndim == 2 and p.shape[1] == 3:
            cols = _columns(name, drop_nan, pairs=(("values", "sigma"),), times=times,
                            values=values, sigma=sigma, px=p[:, 0], py=p[:, 1], pf=p[:, 2])
            proj = np.stack([cols["px"], cols["py"], cols["pf"]], axis=1)
        else:
            raise ValueError(f"expected {name} projection of shape (3,) or (N, 3); got {p.shape}")
        if frame not in ("spin", "sky"):
            raise ValueError(f"expected channel frame 'spin' or 'sky'; got {frame!r}")
        if not isinstance(kind, str) or not kind:
            raise ValueError(f"expected a channel kind name such as 'moments'; got {kind!r}")
        return cls(name, _frozen(cols["times"]), _frozen(cols["values"]), _frozen(cols["sigma"]),
                   _frozen(proj), frame, kind)

    @property
    def weights(self) -> FloatArray:
        """The weights of (X, Y, F) per epoch, (N, 3): the same array as ``projection``."""
        return self.projection

    @property
    def size(self) -> int:
        """Number of epochs (rows) of the channel."""
        return int(self.times.size)


class AstrometricData:
    """Astrometric first moments X(t), Y(t) in stellar radii.

    Parameters
    ----------
    times, x, y : array_like, shape (N,)
    sigma : float or array_like (N,)
        Noise standard deviation of x (and of y unless ``sigma_y`` is given), in stellar
        radii, within [SIGMA_MIN, SIGMA_MAX] = [1e-12, 1e100].
    sigma_y : float or array_like (N,), optional
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.

    Raises
    ------
    ValueError
        Empty, ragged, complex, non-numeric or non-finite input; sigma <= 0 or outside
        [1e-12, 1e100]; ``|x| / sigma`` or ``|y| / sigma_y`` above 1e100.
    """

    def __init__(self, times: ArrayLike, x: ArrayLike, y: ArrayLike, sigma: ArrayLike,
                 *, sigma_y: ArrayLike | None = None, drop_nan: bool = False) -> None:
        cols = _columns("astrometry", drop_nan, pairs=(("x", "sigma"), ("y", "sigma_y")),
                        times=times, x=x, y=y, sigma=sigma,
                        sigma_y=sigma if sigma_y is None else sigma_y)
        self.times = _frozen(cols["times"])
        self.x = _frozen(cols["x"])
        self.y = _frozen(cols["y"])
        self.sigma = _frozen(cols["sigma"])
        self.sigma_y = _frozen(cols["sigma_y"])

    def __len__(self) -> int:
        return int(self.times.size)

    def channels(self) -> tuple[Channel, Channel]:
        """The two channels ``x`` and ``y`` (kind ``astrometry``), for the model."""
        return (
            Channel("x", self.times, self.x, self.sigma,
                    _frozen(np.tile([1.0, 0.0, 0.0], (len(self), 1))), kind="astrometry"),
            Channel("y", self.times, self.y, self.sigma_y,
                    _frozen(np.tile([0.0, 1.0, 0.0], (len(self), 1))), kind="astrometry"),
        )

    def __repr__(self) -> str:
        return f"AstrometricData(N={len(self)})"


class PhotometricData:
    """Flux F(t) in units of a uniform unit-intensity star (the unspotted star has F = 1).

    Parameters
    ----------
    times, flux : array_like, shape (N,)
    sigma : float or array_like (N,)
        Noise standard deviation, within [SIGMA_MIN, SIGMA_MAX] = [1e-12, 1e100].
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.

    Raises
    ------
    ValueError
        Empty, ragged, complex, non-numeric or non-finite input; sigma <= 0 or outside
        [1e-12, 1e100]; ``|flux| / sigma`` above 1e100.
    """

    def __init__(self, times: ArrayLike, flux: ArrayLike, sigma: ArrayLike, *,
                 drop_nan: bool = False) -> None:
        cols = _columns("photometry", drop_nan, pairs=(("flux", "sigma"),), times=times, flux=flux,
                        sigma=sigma)
        self.times = _frozen(cols["times"])
        self.flux = _frozen(cols["flux"])
        self.sigma = _frozen(cols["sigma"])

    def __len__(self) -> int:
        return int(self.times.size)

    def channels(self) -> tuple[Channel]:
        """The one channel ``flux`` (kind ``photometry``), for the model."""
        return (Channel("flux", self.times, self.flux, self.sigma,
                        _frozen(np.tile([0.0, 0.0, 1.0], (len(self), 1))), kind="photometry"),)

    def __repr__(self) -> str:
        return f"PhotometricData(N={len(self)})"


class AlongScanData:
    r"""Gaia along-scan abscissae w(t) at scan position angles ψ, one value per CCD transit.

    Along-scan astrometry is one channel in the sky frame (:class:`Channel`, ``frame="sky"``):
    with :math:`\Delta\alpha^* = -X''` and :math:`\Delta\delta = Y''`,

    .. math:: w_k = \Delta\alpha^*_k \sin\psi_k + \Delta\delta_k \cos\psi_k
                  = -X''_k \sin\psi_k + Y''_k \cos\psi_k
                  = X_k \sin(\Omega - \psi_k) + Y_k \cos(\Omega - \psi_k),

    so the channel's projection of (X'', Y'', F) is :math:`(-\sin\psi_k, \cos\psi_k, 0)`
    (``shared/CONVENTIONS.md``, "Along-scan abscissa").

    Parameters
    ----------
    times : array_like, shape (N,)
        Observation times in days.
    w : array_like, shape (N,)
        Along-scan abscissae in the data's unit: stellar radii, or an angle (mas for Gaia)
        when the model is given the star's angular radius.  Stored as given.
    sigma : float or array_like (N,)
        Noise standard deviation of ``w``, same unit, within
        [SIGMA_MIN, SIGMA_MAX] = [1e-12, 1e100].
    scan_angle : array_like, shape (N,)
        Scan position angle ψ_k in radians, from celestial north through east, each in
        [-2π, 2π).
    parallax_factor : array_like (N,), optional
        Along-scan parallax factor f_ϖ of each value (Gaia's ``parallax_factor_al``).
        Without it the parallax is not a nuisance (see :meth:`nuisance_design`).
    reference_epoch : float, optional
        Time origin of the proper motions, in days on the scale of ``times``: the
        proper-motion time is :math:`\tau_k = (t_k - t_\mathrm{ref}) / 365.25` Julian years.
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.
    unit : str, optional
        The unit of ``w`` and ``sigma`` when known: ``"mas"`` from the Gaia and along-scan
        readers, which a model then refuses without the star's angular radius; ``""``
        (default) for values in stellar radii or a unit the model is told.

    Attributes
    ----------
    times, w, sigma, scan_angle : ndarray (N,)
    parallax_factor : ndarray (N,) or None
    reference_epoch : float
    unit : str

    Raises
    ------
    ValueError
        Empty, ragged, complex, non-numeric or non-finite input (NaN/inf only without
        ``drop_nan``); a scan angle outside [-2π, 2π) (the row is named); sigma <= 0 or
        outside [1e-12, 1e100]; ``|w| / sigma`` above 1e100; a non-finite or complex
        ``reference_epoch``.
    """

    #: Days in a Julian year, the unit of the proper-motion time τ.
    JULIAN_YEAR_DAYS = 365.25

    def __init__(self, times: ArrayLike, w: ArrayLike, sigma: ArrayLike, scan_angle: ArrayLike,
                 parallax_factor: ArrayLike | None = None, reference_epoch: float = 0.0,
                 *, drop_nan: bool = False, unit: str = "") -> None:
        label = "along-scan data"
        if not isinstance(unit, str):
            raise TypeError(f"expected {label} unit as a string (e.g. 'mas'); "
                            f"got {type(unit).__name__}")
        self.unit = unit
        psi = _validate.real_array(scan_angle, f"{label} scan_angle", allow_nan=True)
        with np.errstate(invalid="ignore"):
            out_of_range = np.isfinite(psi) & ((psi < -2 * np.pi) | (psi >= 2 * np.pi))
        if out_of_range.any():
            i = int(np.flatnonzero(out_of_range.ravel())[0])
            raise ValueError(f"expected {label} scan_angle in [-2π, 2π) (radians); got "
                             f"{float(psi.ravel()[i])!r} at row {i} "
                             "(degrees? convert with np.radians)")
        extra = {} if parallax_factor is None else {"parallax_factor": parallax_factor}
        cols = _columns(label, drop_nan, pairs=(("w", "sigma"),), times=times, w=w, sigma=sigma,
                        scan_angle=psi, **extra)
        self.reference_epoch = _validate.finite_scalar(reference_epoch, f"{label} reference_epoch")
        self.times = _frozen(cols["times"])
        self.w = _frozen(cols["w"])
        self.sigma = _frozen(cols["sigma"])
        self.scan_angle = _frozen(cols["scan_angle"])
        self.parallax_factor: FloatArray | None = (
            None if parallax_factor is None else _frozen(cols["parallax_factor"]))

    def __len__(self) -> int:
        return int(self.times.size)

    def channels(self) -> tuple[Channel]:
        """The one sky-frame channel ``"w"``, with projection (−sin ψ_k, cos ψ_k, 0) of
        (X'', Y'', F)."""
        proj = np.stack([-np.sin(self.scan_angle), np.cos(self.scan_angle), np.zeros(len(self))],
                        axis=1)
        return (Channel("w", self.times, self.w, self.sigma, _frozen(proj), frame="sky",
                        kind="along_scan"),)

    def nuisance_design(self) -> tuple[tuple[str, ...], FloatArray]:
        r"""Design of the standard astrometric nuisances (``shared/CONVENTIONS.md``).

        .. math:: w_k \mathrel{+}= \Delta\alpha^*_0 \sin\psi_k + \Delta\delta_0 \cos\psi_k
                  + \varpi f_{\varpi,k}
                  + (\mu_{\alpha^*} \sin\psi_k + \mu_\delta \cos\psi_k)\,\tau_k,
                  \qquad \tau_k = (t_k - t_\mathrm{ref}) / 365.25.

        Returns
        -------
        names : tuple of str
            ``("ra_offset", "dec_offset", "parallax", "pmra", "pmdec")``; without parallax
            factors ``"parallax"`` is left out (four columns).
        design : ndarray, shape (N, 5) or (N, 4)
            Column j is the change of ``w`` per unit of nuisance ``names[j]``: offsets and
            parallax in the unit of ``w``, proper motions in that unit per Julian year.
        """
        s, c = np.sin(self.scan_angle), np.cos(self.scan_angle)
        tau = (self.times - self.reference_epoch) / self.JULIAN_YEAR_DAYS
        names: tuple[str, ...] = ("ra_offset", "dec_offset")
        cols = [s, c]
        if self.parallax_factor is not None:
            names += ("parallax",)
            cols.append(self.parallax_factor)
        names += ("pmra", "pmdec")
        cols += [tau * s, tau * c]
        return names, _frozen(np.stack(cols, axis=1))

    def __repr__(self) -> str:
        px = "with" if self.parallax_factor is not None else "without"
        return (f"AlongScanData(N={len(self)}, {px} parallax factors, "
                f"reference_epoch={self.reference_epoch:g})")


#: The smallest RV uncertainty (m/s) taken as m/s: no spectrograph measures a star's RV to
#: 1 cm/s, so a smaller σ is read as RVs given in km/s.
RV_SIGMA_MIN = 0.01
#: |RV| above this (m/s, 0.1 c) is not a star's velocity in m/s.
RV_MAX = 3e7


class RadialVelocityData:
    """Radial velocities in m/s, positive receding, of one or several instruments.

    The model's RV is the disc's intensity-weighted line-of-sight velocity
    (``shared/CONVENTIONS.md``, "Radial velocities"): its linear form is
    1000 v_eq cos β · X − δV_c · F_μ, with a constant offset per instrument (``rv_offset``)
    marginalised.

    Parameters
    ----------
    times : array_like, shape (N,)
        Observation times, in the unit of the model's period (days).
    rv : array_like, shape (N,)
        Radial velocities in m/s, positive receding (any systemic velocity is absorbed by the
        offsets).
    sigma : float or array_like (N,)
        Their uncertainties in m/s, at least :data:`RV_SIGMA_MIN` (1 cm/s).
    instrument : str or sequence of str, optional
        The instrument of each row (or one for all): each instrument gets its own channel
        (``rv`` for one, ``rv_<instrument>`` for several) and its own offset.
    drop_nan : bool, optional
        Drop rows holding NaN/inf (with a warning) instead of raising.

    Raises
    ------
    ValueError
        Empty, ragged, complex, non-numeric or non-finite input; sigma <= 0; a median sigma
        below 1 cm/s or :math:`|rv|` above 3e7 m/s (RVs in km/s, or in cm/s: the message says so);
        instrument labels that are not strings, empty, or not one per row.
    """

    def __init__(self, times: ArrayLike, rv: ArrayLike, sigma: ArrayLike, *,
                 instrument: str | ArrayLike | None = None, drop_nan: bool = False) -> None:
        label = "radial velocities"
        n_in = np.size(times)
        labels = _instrument_labels(instrument, n_in)
        keep_index = np.arange(n_in, dtype=float)
        cols = _columns(label, drop_nan, pairs=(("rv", "sigma"),), times=times, rv=rv,
                        sigma=sigma, row=keep_index)
        kept = cols["row"].astype(int)
        sig = cols["sigma"]
        med = float(np.median(sig))
        if med < RV_SIGMA_MIN:
            raise ValueError(
                f"expected {label} in m/s with uncertainties of at least {RV_SIGMA_MIN:g} m/s; "
                f"got a median sigma of {med:.3g}: are they in km/s? Multiply rv and sigma by "
                "1000")
        big = np.flatnonzero(np.abs(cols["rv"]) > RV_MAX)
        if big.size:
            raise ValueError(f"expected {label} in m/s, |rv| below {RV_MAX:g} (0.1 c); got "
                             f"{float(cols['rv'][big[0]])!r} at row {int(kept[big[0]])}: are "
                             "they in cm/s or mm/s?")
        self.times = _frozen(cols["times"])
        self.rv = _frozen(cols["rv"])
        self.sigma = _frozen(sig)
        self.instrument = tuple(labels[k] for k in kept)

    def __len__(self) -> int:
        return int(self.times.size)

    @property
    def instruments(self) -> tuple[str, ...]:
        """The instruments in order of first appearance."""
        return tuple(dict.fromkeys(self.instrument))

    def channel_name(self, instrument: str) -> str:
        """The channel's name for an instrument: ``rv`` alone, ``rv_<instrument>`` for several."""
        return "rv" if len(self.instruments) == 1 else f"rv_{instrument}"

    def channels(self, blueshift: bool = False) -> tuple[Channel, ...]:
        """One channel of kind ``rv`` per instrument, with weights (1, 0, −1 if ``blueshift``
        else 0) on (X, ·, F_μ): the kind scales them by 1000 v_eq cos β and δV_c."""
        out = []
        labels = np.asarray(self.instrument, dtype=object)
        for inst in self.instruments:
            on = labels == inst
            proj = np.tile([1.0, 0.0, -1.0 if blueshift else 0.0], (int(on.sum()), 1))
            out.append(Channel(self.channel_name(inst), _frozen(self.times[on]),
                               _frozen(self.rv[on]), _frozen(self.sigma[on]), _frozen(proj),
                               kind="rv"))
        return tuple(out)

    def __repr__(self) -> str:
        return f"RadialVelocityData(N={len(self)}, instruments={list(self.instruments)})"


def _instrument_labels(instrument: Any, n: int) -> list[str]:
    """One label per row: ``None`` is one instrument, ``"rv"``; a string is that one for all."""
    if instrument is None:
        return ["rv"] * n
    if isinstance(instrument, str):
        items = [instrument] * n
    else:
        items = list(np.asarray(instrument, dtype=object).ravel())
        if len(items) != n:
            raise ValueError(f"expected one instrument label per RV row ({n}); got {len(items)}")
    for i, v in enumerate(items):
        if not isinstance(v, str) or not v.strip() or not v.replace("-", "").replace(
                "_", "").replace(".", "").isalnum():
            raise ValueError("expected instrument labels as non-empty strings of letters, "
                             f"digits, '-', '_' or '.' (they name the channels and offsets); "
                             f"got {v!r} at row {i}")
    return [str(v).strip() for v in items]
