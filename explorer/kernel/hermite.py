"""Cubic Hermite interpolation of a state between two recorded nodes."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .jit import jit

__all__ = ["hermite"]

Array = NDArray[np.float64]


@jit
def hermite(x0: Array, f0: Array, x1: Array, f1: Array, h: float, th: float, out: Array) -> None:
    """Cubic Hermite interpolation of a state on ``[t, t + h]`` at the fraction ``th`` (into ``out``), from the
    states ``x0, x1`` and their derivatives ``f0, f1`` at both ends (the recorded nodes)."""
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    for i in range(out.shape[0]):
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i]
