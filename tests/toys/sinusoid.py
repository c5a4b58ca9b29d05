"""Toy linear component: a sinusoid of sampled frequency ν on some channels, amplitude and
phase marginalised.

Columns sin 2πνt and cos 2πνt on the rows of the named channels (zero elsewhere), with
broad priors (``scale`` × the largest |y|).  Its columns change with ν, so they augment
the Gram per parameter set.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bayesmap.model.components import LinearComponent, register_component
from bayesmap.model.parameters import Parameter, Uniform
from bayesmap.util.types import FloatArray

NU = Parameter("nu", Uniform(0.05, 0.5), (0.0, np.inf), r"$\nu$", "sinusoid frequency ν (1/time)",
               open_bounds=(True, False))


@register_component
class Sinusoid(LinearComponent):
    kind = "sinusoid"
    parameters = (NU,)

    def __init__(self, channels: Sequence[str] = ("x",), scale: float = 10.0) -> None:
        self.channels = tuple(str(c) for c in channels)
        self.scale = float(scale)
        self.names = ("sin_amplitude", "cos_amplitude")

    def columns(self, times: FloatArray, channels: Sequence[str],
                args: Mapping[str, FloatArray]) -> FloatArray:
        on = np.isin(np.asarray(channels), self.channels)
        phase = 2 * np.pi * args["nu"][:, None] * times[None, :]
        return np.stack([np.sin(phase) * on, np.cos(phase) * on], axis=-1)

    def sd(self, y: FloatArray) -> FloatArray:
        return np.full(2, self.scale * float(np.max(np.abs(y))))

    def config(self) -> dict[str, Any]:
        return {"kind": self.kind, "channels": list(self.channels), "scale": self.scale}
