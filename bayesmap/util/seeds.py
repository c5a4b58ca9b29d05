"""Randomness: one helper turns a seed or a Generator into a Generator, one spawns streams.

No module touches numpy's global random state.  A run seeded with an integer spawns
independent child streams from one :class:`numpy.random.SeedSequence`, one per
purpose, always in the order of :data:`STREAMS`: the walkers' starting points, emcee's
own random state and the exact coefficient draws never share a stream, and adding a
purpose at the end leaves the earlier streams unchanged.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

STREAMS = ("start", "emcee", "coeffs", "subset", "planets", "nested")

__all__ = ["STREAMS", "generator", "legacy_state", "stream"]


def generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """A ``numpy.random.Generator`` from a Generator (returned as is), a SeedSequence or an int
    seed."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) and int(rng) >= 0:
        return np.random.default_rng(int(rng))
    raise TypeError(f"expected {name} to be a numpy Generator or a non-negative int seed; "
                    f"got {rng!r}")


def stream(seed: int, purpose: str) -> np.random.SeedSequence:
    """The child SeedSequence of ``seed`` for ``purpose`` (one of :data:`STREAMS`)."""
    if purpose not in STREAMS:
        raise ValueError(f"expected a stream among {STREAMS}; got {purpose!r}")
    return np.random.SeedSequence(int(seed)).spawn(len(STREAMS))[STREAMS.index(purpose)]


def legacy_state(seed: int, purpose: str = "emcee") -> Any:
    """The state tuple of a legacy ``RandomState`` on the ``purpose`` stream (emcee still uses
    one)."""
    return np.random.RandomState(np.random.MT19937(stream(seed, purpose))).get_state()
