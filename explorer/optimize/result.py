"""The outcome of one gait optimisation (:func:`explorer.optimize.optimize_gait`): a gait and its
figures, or a failed or refused solve with the reason and the attempts made, never a gait.

The same record is what a grid study stores per point (:class:`explorer.study.store.GridRecord`
holds one), so a point ruled out without a solve is one too (:meth:`OptimizeResult.not_solved`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..gait import Gait

__all__ = ["OptimizeResult"]


@dataclass(frozen=True)
class OptimizeResult:
    """The outcome of :func:`optimize_gait`. ``gait`` is ``None`` unless ``success`` (and, read back
    from a result store, always: the store gives the gait text on request). Figures that do not exist
    are NaN; ``iterations`` and ``guess`` are ``None`` where no solve was made."""

    success: bool
    status: str
    message: str
    gait: Gait | None
    iterations: int | None
    solve_time_s: float
    max_defect: float
    violations: dict[str, float]
    active: list[str]
    speed: float
    step_length: float
    step_period: float
    scot: float
    j_coup: float
    guess: str | None
    objective: str = "scot"
    preset: str = "spec"
    attempts: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def failed(cls, status: str, message: str, iterations: int, solve_time_s: float, speed: float,
               step_length: float | None, objective: str, preset: str, attempts: list[dict[str, Any]], *,
               active: list[str] | None = None) -> OptimizeResult:
        """A failed or refused solve: no gait, no figures."""
        nan = float("nan")
        return cls(False, status, message, None, iterations, solve_time_s, nan, {}, list(active or []), speed,
                   nan if step_length is None else step_length, nan, nan, nan, "", objective, preset, attempts)

    @classmethod
    def not_solved(cls, status: str, message: str, speed: float, step_length: float, objective: str, preset: str, *,
                   step_period: float = math.nan, solve_time_s: float = math.nan) -> OptimizeResult:
        """A point with no solve (ruled out before solving, or a solver that raised): no gait, no figures."""
        nan = math.nan
        return cls(False, status, message, None, None, solve_time_s, nan, {}, [], speed, step_length, step_period,
                   nan, nan, None, objective, preset, [])

    def to_json(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"status": self.status, "success": self.success, "message": self.message, "objective": self.objective,
                "preset": self.preset, "speed": num(self.speed), "step_length": num(self.step_length),
                "step_period": num(self.step_period), "scot": num(self.scot), "j_coup": num(self.j_coup),
                "iterations": self.iterations, "solve_time_s": num(self.solve_time_s),
                "max_defect": num(self.max_defect),
                "violations": {k: num(v) for k, v in self.violations.items()}, "active": list(self.active),
                "guess": self.guess, "attempts": list(self.attempts)}
