"""The settings a walk is given, shared by the two-link walker (:class:`explorer.problem.WalkOptions`) and the n-DOF
walker (:class:`explorer.model_walk.ModelWalkOptions`): the plant's and the controller's parameter overrides, the
output gains, the torque limit and the integration tolerances, checked in one place (:meth:`WalkSettings.check`).
Each walker's record keeps its own default tolerances. No numba here: the app reads the default gains without
importing a walker.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Real

__all__ = ["WalkSettings", "step_time_limit"]


@dataclass(frozen=True)
class WalkSettings:
    """How a gait is walked: ``plant`` overrides the simulated model's parameters (model mismatch, e.g.
    ``{"mH": 13.0}``), ``controller`` the controller's model (both default to the gait's parameters), the gains,
    the torque limit (N m on every input, ``None``: none) and the integration tolerances."""

    plant: Mapping[str, float] | None = None
    controller: Mapping[str, float] | None = None
    Kp: float = 500.0
    Kd: float = 10.0
    torque_limit: float | None = None
    rtol: float = 1e-10
    atol: float = 1e-12

    def check(self, error: type[Exception]) -> None:
        """Raise ``error`` naming the first gain, torque limit or tolerance out of its range."""
        for name, v in (("Kp", self.Kp), ("Kd", self.Kd)):
            if not (isinstance(v, Real) and math.isfinite(v) and v >= 0):
                raise error(f"{name} must be a finite number >= 0, got {v!r}")
        lim = self.torque_limit
        if lim is not None and not (math.isfinite(lim) and lim > 0):
            raise error(f"torque_limit must be a positive number of N m (or None for no limit), got {lim!r}")
        for name, v in (("rtol", self.rtol), ("atol", self.atol)):
            if not (math.isfinite(v) and 0 < v < 1):
                raise error(f"{name} must be in (0, 1), got {v!r}")


def step_time_limit(name: str, figures: Mapping[str, float], error: type[Exception]) -> float:
    """The time a walker allows one step of the gait ``name``: three of its step periods (``figures``); a gait
    without a positive ``step_period`` raises ``error``."""
    period = float(figures.get("step_period", float("nan")))
    if not (math.isfinite(period) and period > 0):
        raise error(f"gait {name!r} has no positive step_period figure")
    return 3.0 * period
