"""Toy channel kind: a copy of the X moment scaled by its own sampled gain g (one module +
registration).

Rows are g·X(t): the kind declares the term (kernel x, scaled by ``x_gain``, not turned by Ω)
and the parameter; nothing else in bayesmap changes.
"""

from __future__ import annotations

import numpy as np

from bayesmap.model.kinds import ChannelKind, Term, register_kind
from bayesmap.model.parameters import LogUniform, Parameter

X_GAIN = Parameter("x_gain", LogUniform(0.1, 10.0), (0.0, np.inf), r"$g_x$",
                   "gain g of the scaled-X channel", open_bounds=(True, False))

SCALED_X = register_kind(ChannelKind("scaled_x", ((0, Term("x", "x_gain")),), parameters=(X_GAIN,)))
