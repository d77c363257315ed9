"""The walker's status codes and the failure checks at an accepted step (docs/methods.md#simulation-and-failure)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .jit import inline

__all__ = ["OK", "FELL_BACK", "NO_IMPACT", "UNDERFLOW", "HIP_LOW", "Q2_RANGE", "FN_NEGATIVE", "INVALID_IMPACT",
           "NONFINITE", "NODES_FULL", "STATUS", "failure"]

Array = NDArray[np.float64]


OK, FELL_BACK, NO_IMPACT, UNDERFLOW, HIP_LOW, Q2_RANGE, FN_NEGATIVE, INVALID_IMPACT, NONFINITE, NODES_FULL = range(10)
STATUS = {
    OK: "",
    FELL_BACK: "fell backwards: the stance leg's rate dq2 reached 0 before heel strike",
    NO_IMPACT: "no heel strike within 3 nominal step durations",
    UNDERFLOW: "integration failed (step size underflow)",
    HIP_LOW: "fell: the hip dropped below half the leg length",
    Q2_RANGE: "fell: the stance leg passed the horizontal (|q2| > pi/2)",
    FN_NEGATIVE: "the normal force on the stance foot went negative (the foot would leave the ground)",
    INVALID_IMPACT: "invalid impact (the vertical impulse or the trailing foot's post-impact velocity has the "
                    "wrong sign)",
    NONFINITE: "the state became non-finite (NaN or infinity)",
    NODES_FULL: "internal: the dense-output buffer is full",
}


@inline
def failure(x: Array, f: Array, fn: float) -> int:
    """Failure status of a state ``x`` (original or output coordinates: ``x[1] = q2``, ``x[3] = dq2`` in both) with
    derivative ``f`` and normal force ``fn`` (0 when walking on)."""
    for i in range(4):
        if not np.isfinite(x[i]) or not np.isfinite(f[i]):
            return NONFINITE
    if x[3] <= 0.0:
        return FELL_BACK
    if abs(x[1]) > 0.5 * np.pi:
        return Q2_RANGE
    if abs(x[1]) > np.pi / 3.0:  # hip height L cos q2 < L / 2, with |q2| <= pi / 2
        return HIP_LOW
    if fn < 0.0:
        return FN_NEGATIVE
    return OK
