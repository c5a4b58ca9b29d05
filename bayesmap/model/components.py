r"""Linear nuisances marginalised with the map: offsets, parallax, proper motion, user columns.

The data are :math:`\mathbf y = A\mathbf a + N\mathbf b + \mathbf n` with the map
:math:`\mathbf a\sim N(0,\Sigma)` and nuisances :math:`\mathbf b\sim N(0,\mathrm{diag}\,s^2)`.
Both are Gaussian and linear, so they are marginalised together: *N*'s columns join the
sinusoid columns of the one-time projection (``linear``), and the prior factor gains the
fixed block :math:`\mathrm{diag}\,s`.  The evidence stays exact and N-independent.

Columns (``shared/CONVENTIONS.md``, "Standard astrometric nuisances"):

* along-scan data (:class:`~bayesmap.AlongScanData`): ``ra_offset`` sin ψ,
  ``dec_offset`` cos ψ, ``parallax`` f_ϖ (when parallax factors are given), ``pmra``
  τ sin ψ and ``pmdec`` τ cos ψ, τ in Julian years from the reference epoch;
* 2-D astrometry: ``x_offset`` and ``y_offset``, one per channel;
* any user column by name (one value per stacked data row).

**Priors are broad and scale-free**: the prior sd of coefficient j is
``scale × max|y| / max|N_j|`` over the rows where N_j is non-zero, with ``scale = 1e3``:
a thousand times the largest excursion the data could need.  Within that the evidence
depends on the width only through a constant (the data pin the nuisances), so β, Ω
and the hyperparameters do not feel it; with the map switched off the conditional
posterior is the weighted least-squares solution and its formal covariance (tested).

**Degeneracies.**  A Y offset is degenerate with the m = 0 part of the Y row (the
rotation-averaged photocentre lies on the projected spin axis, at an offset set by the
map), so with offsets free that direction is carried by the nuisance prior and the map
prior together; the X row has no m = 0 part.  For along-scan data the offsets mix both.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bayesmap.data.channels import AlongScanData, AstrometricData, Channel
from bayesmap.util import validate as _validate
from bayesmap.util.registry import register
from bayesmap.util.types import FloatArray

DEFAULT_SCALE = 1e3

__all__ = ["COMPONENTS", "DEFAULT_SCALE", "LinearComponent", "NuisancePosterior", "Nuisances",
           "build", "register_component"]


@dataclass(frozen=True)
class Nuisances:
    """Names, columns (N_total, k) in the model's stacked data order, and prior sds (k,)."""

    names: tuple[str, ...]
    columns: FloatArray
    sd: FloatArray

    @property
    def size(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class NuisancePosterior:
    """Conditional Gaussian of the linear nuisances at fixed parameters
    (``model.nuisance_posterior``)."""

    names: tuple[str, ...]
    mean: FloatArray
    cov: FloatArray

    @property
    def std(self) -> FloatArray:
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))


class LinearComponent:
    r"""Columns marginalised with the map that depend on sampled parameters (a Keplerian orbit,
    a sinusoid).

    The data gain :math:`C(\theta)\mathbf b`, :math:`\mathbf b\sim N(0, \mathrm{diag}\,s^2)`.  A
    subclass declares ``parameters`` (sampled by name, passed as ``Parameter.argument``),
    ``names`` (one per column, as in the nuisance posterior), :meth:`columns` and
    :meth:`sd`, and a ``kind`` with :meth:`config` for run files (:func:`register_component`).
    The fixed nuisances above are the parameter-free case; they join the time basis once,
    while these columns augment the Gram per parameter set (:mod:`bayesmap.model.engine`).

    The contract, checked where the model meets the component (a break names the component):

    * :meth:`columns` returns real, finite values of shape (K, N, len(names)), one block per
      argument set (a component without parameters may return (1, N, len(names)));
      ``channels`` names each stacked row's channel (``"x"``, ``"y"``, ``"flux"``, ``"w"``
      for the standard containers, else the :class:`~bayesmap.Channel`'s own name);
    * :meth:`sd` returns len(names) positive, finite widths;
    * :meth:`config` returns ``{"kind": kind, **keywords}``, JSON-ready, such that
      ``type(self)(**keywords)`` rebuilds the component with the same config: a run file
      stores it, and :func:`component_from_config` calls the registered class with it
      (checked when a model is built, not after a long fit);
    * :meth:`support` returns a (K,) boolean array (default: every set).
    """

    kind: str = ""
    parameters: tuple[Any, ...] = ()
    names: tuple[str, ...] = ()
    #: Non-empty: the component acts on rows of these channel frames (e.g. ``("sky",)`` for an
    #: orbit on the celestial sphere); it is then given each row's weights of (X, Y, F)
    #: (``projection``, (N, 3)), frame (``frames``, (N,)) and kind (``kinds``, (N,)) as
    #: keywords of :meth:`columns`,
    #: and a model without an astrometric channel in those frames refuses it.
    frames: tuple[str, ...] = ()

    @property
    def arguments(self) -> tuple[str, ...]:
        """The names of the model arguments the component's columns read."""
        return tuple(p.argument for p in self.parameters)

    def columns(self, times: FloatArray, channels: Sequence[str],
                args: Mapping[str, FloatArray]) -> FloatArray:
        """The columns on the model's stacked rows, (K, N, len(names)).

        ``times`` (N,) are the stacked data times and ``channels`` (N,) each row's channel
        name; ``args`` hold (K,) arrays of the arguments.
        """
        raise NotImplementedError

    def sd(self, y: FloatArray) -> FloatArray:
        """Prior standard deviations of the column amplitudes, (len(names),), from the stacked
        data ``y``."""
        raise NotImplementedError

    def support(self, args: Mapping[str, FloatArray]) -> Any:
        """Which argument sets the component accepts, (K,) bool (finite values are checked
        elsewhere)."""
        return np.ones(np.shape(next(iter(args.values()), np.zeros(0))), dtype=bool)

    def config(self) -> dict[str, Any]:
        """``{"kind": kind, **keywords}`` with ``type(self)(**keywords)`` the same component."""
        return {"kind": self.kind}


def checked_columns(component: LinearComponent, value: Any, K: int, N: int) -> FloatArray:
    """``component.columns(...)``'s output, refused unless real, finite and (K, N, m).

    A leading 1 is accepted only from a component without parameters (its columns cannot
    depend on the set); from one with parameters it would mean one set's columns for all.
    """
    m = len(component.names)
    firsts = (K,) if component.parameters and K > 1 else tuple(dict.fromkeys((K, 1)))
    expected = "real, finite columns of shape " + " or ".join(f"({k}, {N}, {m})" for k in firsts)
    name = f"{type(component).__name__} (kind {component.kind!r})"
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
        what = type(value).__name__ if not isinstance(value, np.ndarray) else value.dtype
        raise ValueError(f"expected {name} to return {expected}; got {what}")
    if value.ndim != 3 or value.shape[0] not in firsts or value.shape[1:] != (N, m):
        raise ValueError(f"expected {name} to return {expected}; got shape {value.shape}")
    if not np.all(np.isfinite(value)):
        raise ValueError(f"expected {name} to return {expected}; got non-finite values")
    return value.astype(float, copy=False)


def checked_sd(component: LinearComponent, y: FloatArray) -> FloatArray:
    """``component.sd(y)``, refused unless len(names) positive finite widths."""
    m = len(component.names)
    sd = np.asarray(component.sd(y))
    name = f"{type(component).__name__}.sd (kind {component.kind!r})"
    if sd.dtype.kind not in "biuf" or sd.shape != (m,) or not np.all(np.isfinite(sd)) \
            or not np.all(sd > 0):
        raise ValueError(f"expected {name} to return {m} positive, finite widths (one per "
                         f"name in {component.names}); got {sd.tolist()!r}")
    return sd.astype(float)


COMPONENTS: dict[str, type[LinearComponent]] = {}
"""Parameter-dependent component families by ``kind``, for run files."""


def register_component(cls: type[LinearComponent]) -> type[LinearComponent]:
    """Register a :class:`LinearComponent` subclass under its ``kind`` (usable as a class
    decorator)."""
    return register(COMPONENTS, cls, LinearComponent, "component")


def component_from_config(config: Mapping[str, Any]) -> LinearComponent:
    kind = str(config.get("kind", ""))
    if kind not in COMPONENTS:
        raise ValueError(f"expected a registered component kind {sorted(COMPONENTS)}; "
                         f"got {kind!r} (import the module that registers it before loading "
                         "the run)")
    return COMPONENTS[kind](**{k: v for k, v in config.items() if k != "kind"})


def _offsets(channels: Sequence[Channel], rows: Sequence[slice], total: int,
             keep: Callable[[Channel], bool], name: Callable[[Channel], str]
             ) -> tuple[list[str], list[FloatArray]]:
    """A constant offset, named ``name(channel)``, on the rows of each channel ``keep`` takes."""
    names, cols = [], []
    for c, sl in zip(channels, rows):
        if keep(c):
            col = np.zeros(total)
            col[sl] = 1.0
            names.append(name(c))
            cols.append(col)
    return names, cols


def build(channels: Sequence[Channel], y: FloatArray, *, astrometry: AstrometricData | None,
          along_scan: AlongScanData | None, offsets: bool,
          extra: Mapping[str, ArrayLike] | None = None,
          scale: float = DEFAULT_SCALE, rv_offsets: bool = True) -> Nuisances:
    """The nuisance columns of a model's channels (stacked in ``channels`` order) and their priors.

    ``offsets`` adds the standard nuisances of the astrometry; ``rv_offsets`` one offset per
    RV channel (``rv_offset``, or ``rv_offset_<instrument>`` for several instruments, m/s);
    ``extra`` adds columns by name.
    Raises ``ValueError`` for columns of the wrong length, non-finite or all-zero columns,
    or a repeated name.
    """
    scale = _validate.positive_scalar(scale, "nuisance_scale")
    sizes = [c.size for c in channels]
    ends = np.cumsum(sizes)
    rows = [slice(int(e - s), int(e)) for s, e in zip(sizes, ends)]
    total = int(ends[-1])
    names: list[str] = []
    cols: list[FloatArray] = []
    if offsets and astrometry is not None:
        n, c = _offsets(channels, rows, total, lambda ch: ch.name in ("x", "y"),
                        lambda ch: f"{ch.name}_offset")
        names += n
        cols += c
    if offsets and along_scan is not None:
        k = next(i for i, ch in enumerate(channels) if ch.frame == "sky" and ch.name == "w")
        anames, design = along_scan.nuisance_design()
        for name, col in zip(anames, design.T):
            full = np.zeros(total)
            full[rows[k]] = col
            names.append(name)
            cols.append(full)
    if rv_offsets:  # channel "rv" gets "rv_offset", "rv_HARPS" "rv_offset_HARPS"
        n, c = _offsets(channels, rows, total, lambda ch: ch.kind == "rv",
                        lambda ch: "rv_offset" + ch.name[2:])
        names += n
        cols += c
    for name, col in (extra or {}).items():
        arr = _validate.real_array(col, f"nuisance column {name!r}", ndim=1)
        if arr.shape != (total,):
            raise ValueError(f"expected nuisance column {name!r} of shape ({total},), "
                             f"one value per stacked data row; got {arr.shape}")
        names.append(str(name))
        cols.append(arr)
    if len(set(names)) != len(names):
        raise ValueError(f"expected distinct nuisance names; got {names}")
    if not names:
        return Nuisances((), np.zeros((total, 0)), np.zeros(0))
    N = np.stack(cols, axis=1)
    sd = np.empty(N.shape[1])
    for j, name in enumerate(names):
        on = N[:, j] != 0
        if not on.any():
            raise ValueError(f"expected nuisance column {name!r} to be non-zero somewhere; "
                             "it is all zero")
        peak = float(np.max(np.abs(y[on]))) or 1.0
        sd[j] = scale * peak / float(np.max(np.abs(N[on, j])))
    return Nuisances(tuple(names), N, sd)


def from_record(record: Mapping[str, Any], columns: FloatArray) -> Nuisances:
    """Rebuild from a run file: names and sds from the record, columns from constant_data."""
    names = tuple(str(n) for n in record.get("nuisance_names", ()))
    sd = np.asarray(record.get("nuisance_sd", []), dtype=float)
    cols = (np.asarray(columns, dtype=float).reshape(-1, len(names)) if names
            else np.zeros((columns.shape[0], 0)))
    if sd.shape != (len(names),) or cols.shape[1] != len(names):
        raise ValueError(f"expected {len(names)} nuisance columns and prior sds; "
                         f"got {cols.shape[1]} and {sd.shape}")
    return Nuisances(names, cols, sd)
