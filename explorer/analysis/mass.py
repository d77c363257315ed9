"""Model uncertainty: the plant's hip mass off by -30 % to +30 %, the controller nominal
(docs/methods.md#model-uncertainty).

For each change the plant walks ``settle`` steps from the nominal closed-loop fixed point; if it falls the
result is "falls" (with the reason). Otherwise the plant's own closed-loop limit cycle is found by Newton
(:func:`explorer.simulate.limit_cycle` with the plant override, from the settled state) and its speed
(step length / period) minus the nominal closed-loop speed is the speed error. Where Newton does not
converge (a cycle that is not a period-1 orbit) the mean step velocity of the last 20 settled steps is used
and ``method`` says so. At 0 % the plant is the controller's model and the error is exactly zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..gait import Gait
from ..simulate import WalkerProblem, WalkOptions, limit_cycle, walk

__all__ = ["MassRow", "MassResult", "mass_study", "plot_mass", "DEFAULT_CHANGES"]

DEFAULT_CHANGES = tuple(range(-30, 31, 2))


@dataclass(frozen=True)
class MassRow:
    gait: str
    hip_mass_change: float  # percent
    speed_error: float  # m/s (nan when it falls)
    fell: bool
    reason: str
    method: str  # "limit cycle", "mean of the last 20 steps" or "falls"

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait, "hip_mass_change": self.hip_mass_change,
                "speed_error": self.speed_error if math.isfinite(self.speed_error) else "falls",
                "fell": self.fell, "reason": self.reason, "method": self.method}


@dataclass(frozen=True)
class MassResult:
    rows: list[MassRow]
    nominal_speed: dict[str, float]
    settle: int

    def to_json(self) -> dict[str, Any]:
        return {"results": [r.to_json() for r in self.rows], "nominal_speed": self.nominal_speed,
                "settle_steps": self.settle}


def mass_study(gaits: Sequence[Gait], *, changes: Sequence[float] = DEFAULT_CHANGES, settle: int = 60) -> MassResult:
    """Steady-state speed minus nominal against the plant's hip-mass change (module docstring)."""
    if settle < 20:
        raise ValueError(f"settle must be >= 20 steps, got {settle}")
    rows = []
    nominal: dict[str, float] = {}
    for g in gaits:
        lc0 = limit_cycle(g)
        if not lc0.ok:
            raise ValueError(f"gait {g.name}: {lc0.message}")
        v0 = lc0.step_length / lc0.step_period
        nominal[g.name] = v0
        mH = float(g.parameters["mH"])
        for c in changes:
            if not (math.isfinite(c) and c > -100):
                raise ValueError(f"hip mass change must be a percentage > -100, got {c}")
            plant = None if c == 0 else {"mH": mH * (1 + c / 100.0)}
            problem = WalkerProblem.build(g, WalkOptions(plant=plant))
            w = walk(g, settle, x0=lc0.fixed_point, problem=problem)
            if w.fell:
                rows.append(MassRow(g.name, float(c), float("nan"), True, w.reason, "falls"))
                continue
            if plant is None:
                rows.append(MassRow(g.name, float(c), 0.0, False, "", "limit cycle"))
                continue
            lc = limit_cycle(g, guess=w.steps[-1].x_plus, problem=problem)
            if lc.ok:
                rows.append(MassRow(g.name, float(c), lc.step_length / lc.step_period - v0, False, "", "limit cycle"))
            else:
                v = float(np.mean([s.velocity for s in w.steps[-20:]]))
                rows.append(MassRow(g.name, float(c), v - v0, False, "", "mean of the last 20 steps"))
    return MassResult(rows, nominal, settle)


def plot_mass(result: MassResult, path: str) -> None:
    """Speed error against the hip-mass change; falls marked with an x on the zero line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for name in dict.fromkeys(r.gait for r in result.rows):
        rows = [r for r in result.rows if r.gait == name]
        ok = [r for r in rows if not r.fell]
        line, = ax.plot([r.hip_mass_change for r in ok], [1e3 * r.speed_error for r in ok], "o-", ms=3, label=name)
        bad = [r.hip_mass_change for r in rows if r.fell]
        if bad:
            ax.plot(bad, [0.0] * len(bad), "x", color=line.get_color(), ms=8, label=f"{name}: falls")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("hip mass change of the plant (%)")
    ax.set_ylabel("steady-state speed - nominal (mm/s)")
    ax.set_title("Model uncertainty (controller nominal)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
