"""Array type aliases shared by every module (one definition each)."""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
PathLike = str | os.PathLike[str]

__all__ = ["ComplexArray", "FloatArray", "PathLike"]
