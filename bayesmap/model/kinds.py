"""Channel kinds: what a channel measures, declared, never read off its numbers.

A channel's rows are linear in the rotated kernels of the first moments X, Y and the flux
F (:mod:`bayesmap.sphere.kernels`).  Its *kind* says which of its three weight columns
feed which kernel, which of them the position angle Ω turns (the astrometric moments of
a sky-frame model), and which scale parameter multiplies them (θ★ turns stellar radii
into mas).  The model reads these declarations; it never guesses a channel's meaning
from which weights happen to be non-zero.

Each (kernel, scale, turned) triple is a *term* of the model: one block of columns of
the time basis W̃ and one block of rows of the rotated kernels B.  Two channels share a
term when they share all three, so the standard kinds give the terms x, y, f in that
order, as they always did.  A new kind is one :class:`ChannelKind` and one
:func:`register_kind` call; a new scale parameter is declared with it.

The standard kinds:

* ``astrometry`` — X and Y in the spin frame (+Y along the projected spin axis), scaled
  by ``angular_radius`` (:class:`~bayesmap.AstrometricData`);
* ``along_scan`` — a projection of the sky-frame (X'', Y'') on the scan direction,
  scaled by ``angular_radius`` and turned by Ω (:class:`~bayesmap.AlongScanData`);
* ``photometry`` — the flux F (:class:`~bayesmap.PhotometricData`);
* ``moments`` — any per-row combination of (X, Y, F), X and Y astrometric: the kind of a
  general :meth:`~bayesmap.Channel.create` channel.
"""

from __future__ import annotations

from dataclasses import dataclass

from bayesmap.model.parameters import PARAMETERS, Parameter

__all__ = ["KINDS", "ChannelKind", "Term", "register_kind"]

#: the kernels a term may use, in the order of :data:`bayesmap.sphere.kernels.KERNELS`: the
#: moments X, Y, the flux F and F_μ (the flux with one more factor of μ)
KERNELS = ("x", "y", "f", "fmu")


@dataclass(frozen=True, order=True)
class Term:
    """One block of the model: a kernel, the parameter that scales it (or None) and
    whether Ω turns it.

    ``projected`` multiplies the scale by cos β (an equatorial velocity seen along the line
    of sight: v sin i), and ``unit`` by a constant (1000 for km/s into m/s).  Terms sort by
    kernel, then by scale name: the standard x, y, f come out in that order.
    """

    kernel: str
    scale: str = ""
    turned: bool = False
    projected: bool = False
    unit: float = 1.0

    @property
    def kernel_index(self) -> int:
        """Position of the term's kernel in :data:`bayesmap.model.kinds.KERNELS`."""
        return KERNELS.index(self.kernel)


@dataclass(frozen=True)
class ChannelKind:
    """What a channel's weight columns (for X, Y, F) mean.

    Attributes
    ----------
    name : str
        The kind's name, stored with the channel in run files.
    terms : tuple of (int, Term)
        For each weight column the channel may use (0, 1, 2 for X, Y, F), the term it feeds.
    frames : tuple of str
        The frames a channel of this kind may declare (``"spin"``, ``"sky"``).
    parameters : tuple of Parameter
        Scale parameters this kind introduces (θ★ is the model's own, not declared here).
    ratio : bool or None
        Whether the channel observes its moments divided by the flux F, as the photocentre
        (X, Y)/F and the RV do (:mod:`bayesmap.model.photocentre` divides its rows by F̄);
        None: decided by the weights (positions without flux).
    unit : str
        The unit of the values, for labels (astrometric kinds: mas or R★, from the model).
    """

    name: str
    terms: tuple[tuple[int, Term], ...]
    frames: tuple[str, ...] = ("spin",)
    parameters: tuple[Parameter, ...] = ()
    ratio: bool | None = None
    unit: str = "flux"

    @property
    def astrometric(self) -> bool:
        """Whether the kind has X or Y moments that θ★ scales and Ω may turn (astrometry)."""
        return any(t.scale == "angular_radius" for _, t in self.terms)


_MOMENT_TERMS = ((0, Term("x", "angular_radius", True)), (1, Term("y", "angular_radius", True)))

KINDS: dict[str, ChannelKind] = {}
"""Registered kinds by name."""


def register_kind(kind: ChannelKind) -> ChannelKind:
    """Make ``kind`` available to channels by name; refuses a name taken by another kind."""
    if not isinstance(kind, ChannelKind):
        raise TypeError(f"expected a ChannelKind; got {type(kind).__name__}")
    if kind.name in KINDS and KINDS[kind.name] != kind:
        raise ValueError(f"expected a new channel kind name; {kind.name!r} is registered already")
    for col, term in kind.terms:
        if col not in (0, 1, 2) or term.kernel not in KERNELS:
            raise ValueError(f"expected terms on weight columns 0, 1, 2 of kernels {KERNELS}; "
                             f"got column {col} of kernel {term.kernel!r} in kind {kind.name!r}")
    declared = {p.argument for p in kind.parameters}
    for _, term in kind.terms:
        if term.scale and term.scale != "angular_radius" and term.scale not in declared:
            raise ValueError(f"expected the scale {term.scale!r} of kind {kind.name!r} among its "
                             f"declared parameters {sorted(declared)} (or 'angular_radius')")
    clash = sorted({p.name for p in kind.parameters} & set(PARAMETERS))
    if clash:
        raise ValueError(f"expected new parameter names in kind {kind.name!r}; {clash} belong to "
                         "the standard model")
    KINDS[kind.name] = kind
    return kind


for _kind in (
    ChannelKind("astrometry", _MOMENT_TERMS, ratio=True),
    ChannelKind("along_scan", _MOMENT_TERMS, frames=("sky",), ratio=True),
    ChannelKind("photometry", ((2, Term("f")),), frames=("spin", "sky"), ratio=False),
    ChannelKind("moments", (*_MOMENT_TERMS, (2, Term("f"))), frames=("spin", "sky")),
):
    register_kind(_kind)
