"""The grid of docs/methods.md#gait-optimisation: speeds by step lengths, kept where the step period is in range.

A grid point is a pair of integer lattice indices ``(iv, iD)`` with

    v = iv * dv,    D = iD * dD,    T = D / v,

kept when ``v_min <= v <= v_max``, ``D_min <= D <= D_max`` and ``T_min <= T <= T_max`` (all bounds
inclusive). The lattice has its origin at zero, so the same physical point has the same indices
in every sub-range of a grid with the same spacing (a study of 0.5-0.6 m/s and one of 0.5-1.0 m/s
share their results in a store).

Every number is taken as the decimal it is written as (``Fraction(repr(x))``: ``0.005`` is exactly
``1/200``) and every membership test is exact rational arithmetic. Floating point would lose
boundary points: ``0.30 + 3 * 0.01`` over ``0.5 + 32 * 0.005`` is ``0.4999999999999999``, below the
``0.50 s`` bound, and six points of the default grid sit on a period bound in this way.

The default grid (0.50-1.00 m/s by 0.005, 0.30-0.95 m by 0.01, 0.50-1.20 s) has 101 x 66 = 6,666
lattice points of which 4,764 are kept. The lattice is counted before any point is enumerated, and
a grid of more than :data:`MAX_LATTICE_POINTS` lattice points is refused with its count.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields
from fractions import Fraction
from functools import cached_property

__all__ = ["GridError", "GridPoint", "GridSpec", "exact", "decimal_text", "neighbours", "DEFAULT_GRID_SIZE",
           "MAX_LATTICE_POINTS", "SPEED_RANGES"]

DEFAULT_GRID_SIZE = 4764  # docs/methods.md#gait-optimisation; checked by the tests against GridSpec().points()
# speeds x step lengths; 150 times the default lattice (a solve takes about a second: days of work)
MAX_LATTICE_POINTS = 1_000_000
SPEED_RANGES = {
    "paper": (0.50, 1.00),  # the published grid (the default)
    "feasible": (0.25, 0.52),  # where the model has gaits under Table II (docs/feasibility.md)
}
"""Named speed ranges of ``study grid --speed-range`` (m/s, inclusive)."""


class GridError(ValueError):
    """A grid that cannot be built; the message names the option and what is allowed."""


def exact(x: float | int | str | Fraction, what: str = "value") -> Fraction:
    """``x`` as the exact decimal it is written as (``0.005`` -> ``1/200``); rejects NaN and infinities."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, bool):
        raise GridError(f"{what}: expected a number, got {x!r}")
    if isinstance(x, float):
        if not math.isfinite(x):
            raise GridError(f"{what}: expected a finite number, got {x!r}")
        return Fraction(repr(x))
    try:
        return Fraction(x)
    except (ValueError, ZeroDivisionError, TypeError):
        raise GridError(f"{what}: expected a number, got {x!r}") from None


def decimal_text(x: Fraction) -> str:
    """The shortest decimal text of a lattice spacing, as stored in a result key (``1/200`` -> ``0.005``)."""
    text = repr(float(x))
    if Fraction(text) != x:  # not a short decimal (e.g. 1/3): keep the exact ratio
        return f"{x.numerator}/{x.denominator}"
    return text


@dataclass(frozen=True)
class GridPoint:
    """One grid point: lattice indices and the exact speed, step length and period."""

    iv: int
    iD: int
    speed: float
    step_length: float
    step_period: float


@dataclass(frozen=True)
class GridSpec:
    """An evenly spaced speed x step-length grid, kept where ``T_min <= D / v <= T_max``.

    Units: ``v`` in m/s, ``D`` in m, ``T`` in s. Every field is validated at construction.
    """

    v_min: float = 0.50
    v_max: float = 1.00
    dv: float = 0.005
    d_min: float = 0.30
    d_max: float = 0.95
    dD: float = 0.01
    t_min: float = 0.50
    t_max: float = 1.20

    def __post_init__(self) -> None:
        x = self._exact  # validates every field
        if not x["dv"] > 0:
            raise GridError(f"dv = {self.dv} m/s must be > 0")
        if not x["dD"] > 0:
            raise GridError(f"dD = {self.dD} m must be > 0")
        if not 0 < x["v_min"] <= x["v_max"]:
            raise GridError(f"speed range {self.v_min}:{self.v_max} m/s must satisfy 0 < start <= end")
        if not 0 < x["d_min"] <= x["d_max"]:
            raise GridError(f"step-length range {self.d_min}:{self.d_max} m must satisfy 0 < start <= end")
        if not 0 < x["t_min"] <= x["t_max"]:
            raise GridError(f"period range {self.t_min}:{self.t_max} s must satisfy 0 < start <= end")
        if self.iv_range.start >= self.iv_range.stop:
            raise GridError(f"no multiple of dv = {self.dv} in the speed range {self.v_min}:{self.v_max}")
        if self.iD_range.start >= self.iD_range.stop:
            raise GridError(f"no multiple of dD = {self.dD} in the step-length range {self.d_min}:{self.d_max}")
        nv = self.iv_range.stop - self.iv_range.start  # not len(): a huge range overflows it
        nD = self.iD_range.stop - self.iD_range.start
        if nv * nD > MAX_LATTICE_POINTS:
            raise GridError(f"the grid spans {nv:,} speeds x {nD:,} step lengths = {nv * nD:,} lattice points, more "
                            f"than the limit of {MAX_LATTICE_POINTS:,}; use a coarser --dv/--dD or narrower ranges")

    @cached_property
    def _exact(self) -> dict[str, Fraction]:
        """Every field as the exact decimal it is written as (``dv = 0.005`` -> ``1/200``), by name."""
        return {f.name: exact(getattr(self, f.name), f.name) for f in fields(self)}

    @cached_property
    def iv_range(self) -> range:
        """Speed indices ``iv`` with ``v_min <= iv * dv <= v_max``."""
        x = self._exact
        return range(math.ceil(x["v_min"] / x["dv"]), math.floor(x["v_max"] / x["dv"]) + 1)

    @cached_property
    def iD_range(self) -> range:
        """Step-length indices ``iD`` with ``D_min <= iD * dD <= D_max``."""
        x = self._exact
        return range(math.ceil(x["d_min"] / x["dD"]), math.floor(x["d_max"] / x["dD"]) + 1)

    @property
    def dv_text(self) -> str:
        return decimal_text(self._exact["dv"])

    @property
    def dD_text(self) -> str:
        return decimal_text(self._exact["dD"])

    def contains(self, iv: int, iD: int) -> bool:
        """Whether lattice point ``(iv, iD)`` is in the grid (exact arithmetic)."""
        if iv not in self.iv_range or iD not in self.iD_range:
            return False
        x = self._exact
        T = (iD * x["dD"]) / (iv * x["dv"])
        return x["t_min"] <= T <= x["t_max"]

    def point(self, iv: int, iD: int) -> GridPoint:
        if not self.contains(iv, iD):
            raise GridError(f"lattice point ({iv}, {iD}) is not in the grid")
        v, D = iv * self._exact["dv"], iD * self._exact["dD"]
        return GridPoint(iv, iD, float(v), float(D), float(D / v))

    def points(self) -> list[GridPoint]:
        """Every kept point in solve order: speeds ascending, and within a speed the step lengths
        ascending, so that a point's predecessor along ``D`` and its neighbour at the previous
        speed come before it."""
        return list(self._points)

    @cached_property
    def _points(self) -> tuple[GridPoint, ...]:
        return tuple(self.point(iv, iD) for iv in self.iv_range for iD in self.iD_range if self.contains(iv, iD))

    def __len__(self) -> int:
        return len(self._points)

    def __iter__(self) -> Iterator[GridPoint]:
        return iter(self.points())


def neighbours(iv: int, iD: int) -> tuple[tuple[int, int], ...]:
    """Lattice neighbours of ``(iv, iD)`` in warm-start preference order: the previous step length
    at the same speed, the same step length at the previous speed, then the other side and the
    diagonals (the solve order of :meth:`GridSpec.points` makes the first two usually solved)."""
    return ((iv, iD - 1), (iv - 1, iD), (iv - 1, iD - 1), (iv, iD + 1), (iv - 1, iD + 1),
            (iv + 1, iD), (iv + 1, iD - 1), (iv + 1, iD + 1))
