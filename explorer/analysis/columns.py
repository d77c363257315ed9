"""The boundary columns of a reduced region of attraction: per offset of the phase coordinate, the lower (<= 0) and
upper (>= 0) boundaries of the rate offset (NaN: an empty column). Their tightest boundaries and the area between
them, for the two-link's regions (:mod:`.roa`, :mod:`.correlation`) and the n-DOF models' (:mod:`.model_region`)
alike."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["tightest", "tightest_bound", "BoundaryColumns"]

Array = NDArray[np.float64]


def tightest(arr: Array) -> float:
    """The finite boundary nearest zero (NaN when every column is empty)."""
    fin = arr[np.isfinite(arr)]
    return float(fin[np.argmin(np.abs(fin))]) if len(fin) else float("nan")


def tightest_bound(lower: Array, upper: Array) -> float:
    """The tighter of :func:`tightest` of the lower and the upper boundaries, signed (negative: deceleration binds)."""
    lo, hi = tightest(lower), tightest(upper)
    if not math.isfinite(lo):
        return hi
    if not math.isfinite(hi):
        return lo
    return lo if abs(lo) <= abs(hi) else hi


class BoundaryColumns:
    """The figures of a result with ``lower`` and ``upper`` boundaries per offset (:attr:`offsets`, the result's
    field that :attr:`OFFSETS` names: the two-link's ``dq2_offsets``, the n-DOF models' ``dtheta_offsets``)."""

    OFFSETS: ClassVar[str]
    lower: Array
    upper: Array

    @property
    def offsets(self) -> Array:
        return np.asarray(getattr(self, self.OFFSETS), dtype=np.float64)

    @property
    def tightest_lower(self) -> float:
        return tightest(self.lower)

    @property
    def tightest_upper(self) -> float:
        return tightest(self.upper)

    @property
    def tightest_bound(self) -> float:
        """The tighter of the two, signed (negative: deceleration binds)."""
        return tightest_bound(self.lower, self.upper)

    @property
    def area(self) -> float:
        """The area between the boundaries over the offsets (empty columns: width 0)."""
        width = np.nan_to_num(self.upper - self.lower, nan=0.0)
        return float(np.trapezoid(width, self.offsets)) if len(width) > 1 else 0.0
