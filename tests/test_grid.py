"""Grid studies: the grid, the result store, resume after kill -9, failures, CSV, the Dask path."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from explorer.gait import Gait
from explorer.study import GridTask

# --- a cheap deterministic fake solver (top level: picklable for the pool and Dask) ------------------


def _default_params() -> dict[str, float]:
    from explorer.model import load_model

    m = load_model("two-link")
    return {k: float(v) for k, v in zip(m.parameter_names, m.parameters())}


@dataclass(frozen=True)
class FakeResult:
    success: bool
    status: str
    message: str
    gait: Gait | None
    iterations: int
    solve_time_s: float
    max_defect: float
    speed: float
    step_length: float
    step_period: float
    scot: float
    j_coup: float
    guess: str
    violations: dict[str, float] = field(default_factory=dict)
    active: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"success": self.success, "status": self.status, "message": self.message,
                "iterations": self.iterations, "speed": self.speed, "step_length": self.step_length,
                "step_period": self.step_period, "scot": self.scot, "j_coup": self.j_coup, "guess": self.guess}


def fake_fails(iv: int, iD: int) -> bool:
    """The points where the fake solver fails on a first attempt."""
    return (iv + 2 * iD) % 11 == 0


def fake_solve(task: GridTask) -> FakeResult:
    v, D = task.speed, task.step_length
    T = D / v
    scot = 0.1 + (v - 0.75) ** 2 + (D - 0.6) ** 2 + (0.001 if task.objective != "scot" else 0.0)
    j_coup = math.sin(7 * v) * math.cos(5 * D)
    guess = "warm" if task.warm_start is not None else "heuristic"
    if fake_fails(task.iv, task.iD) and task.attempt == 1:
        return FakeResult(False, "Infeasible_Problem_Detected", "fake: infeasible", None, 17, 0.001, 0.1,
                          v, D, T, float("nan"), float("nan"), guess)
    t = np.linspace(0.0, T, 5)
    traj = {"t": t, "q1": 0.2 - 0.4 * t / T, "q2": -0.3 + 0.6 * t / T, "dq1": -0.4 / T + 0 * t,
            "dq2": 0.6 / T + 0 * t, "u": np.sin(t)}
    gait = Gait(f"fake-{task.iv}-{task.iD}", "two-link", _default_params(), {"name": task.objective},
                {"preset": task.preset}, {"success": True, "status": "Solve_Succeeded"}, traj,
                (0.2, 0.1, -0.1, -0.2), -0.3, 0.3, 0.0,
                {"step_length": D, "step_period": T, "speed": v, "scot": scot, "j_coup": j_coup})
    return FakeResult(True, "Solve_Succeeded", "fake: solved", gait, 10 + task.iD % 7, 0.001, 1e-9,
                      v, D, T, scot, j_coup, guess)


def slow_fake_solve(task: GridTask) -> FakeResult:
    time.sleep(0.003)
    return fake_solve(task)
