"""Speed regulation on slightly uneven ground (docs/methods.md#speed-regulation): the distribution of step velocities.

Each gait walks ``steps`` steps from its closed-loop limit cycle on the same seeded terrain
(``numpy.random.default_rng(seed)``, foothold heights ``N(0, sigma)``); every completed step gives a step
velocity (step length / step duration) and a SCOT. Reported per gait: mean and standard deviation of both
(population std, over the completed steps), the per-step records, and whether the walk fell (then the
statistics cover the steps before the fall).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..gait import Gait
from ..jsonio import json_number as num  # NaN and infinities as null
from ..simulate import limit_cycle, walk

__all__ = ["Spread", "SpeedRow", "SpeedResult", "speed_study", "plot_speed"]

Array = NDArray[np.float64]


class Spread(NamedTuple):
    """The mean and the population standard deviation of a per-step figure (NaN for no completed step)."""

    mean: float
    std: float

    @classmethod
    def of(cls, x: Array) -> Spread:
        return cls(float(np.mean(x)), float(np.std(x))) if len(x) else cls(math.nan, math.nan)


@dataclass(frozen=True)
class SpeedRow:
    gait: str
    velocities: Array
    scots: Array
    fell: bool
    reason: str

    @property
    def velocity(self) -> Spread:
        """The step velocities' mean and standard deviation (m/s)."""
        return Spread.of(self.velocities)

    @property
    def scot(self) -> Spread:
        """The steps' SCOT, mean and standard deviation."""
        return Spread.of(self.scots)

    def to_json(self, records: bool = True) -> dict[str, Any]:
        v, c = self.velocity, self.scot
        out: dict[str, Any] = {"gait": self.gait, "mean_velocity": num(v.mean), "std_velocity": num(v.std),
                               "mean_scot": num(c.mean), "std_scot": num(c.std), "steps": len(self.velocities),
                               "fell": self.fell, "reason": self.reason}
        if records:
            out["velocities"] = self.velocities.tolist()
            out["scots"] = self.scots.tolist()
        return out


@dataclass(frozen=True)
class SpeedResult:
    rows: list[SpeedRow]
    sigma_cm: float
    steps: int
    seed: int

    def to_json(self, records: bool = True) -> dict[str, Any]:
        return {"results": [r.to_json(records) for r in self.rows], "sigma_cm": self.sigma_cm, "steps": self.steps,
                "seed": self.seed}


def speed_study(gaits: Sequence[Gait], *, sigma_cm: float = 0.06, steps: int = 250, seed: int = 0) -> SpeedResult:
    """Step velocity and SCOT statistics per gait on one seeded terrain (module docstring)."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if not (math.isfinite(sigma_cm) and sigma_cm >= 0):
        raise ValueError(f"sigma must be a finite number of cm >= 0, got {sigma_cm}")
    rows = []
    for g in gaits:
        lc = limit_cycle(g)
        if not lc.ok:
            raise ValueError(f"gait {g.name}: {lc.message}")
        w = walk(g, steps, x0=lc.fixed_point, terrain_sigma=sigma_cm / 100.0, seed=seed)
        rows.append(SpeedRow(g.name, np.array([s.velocity for s in w.steps]), np.array([s.scot for s in w.steps]),
                             w.fell, w.reason))
    return SpeedResult(rows, float(sigma_cm), steps, int(seed))


def plot_speed(result: SpeedResult, path: str) -> None:
    """Step-velocity probability density per gait (Gaussian kernel density estimate, histogram behind)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import gaussian_kde

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for r in result.rows:
        v = r.velocities
        if len(v) < 3 or np.std(v) == 0:
            continue
        xs = np.linspace(v.min() - 3 * v.std(), v.max() + 3 * v.std(), 300)
        line, = ax.plot(xs, gaussian_kde(v)(xs), label=f"{r.gait}: {r.velocity.mean:.4f} +- {r.velocity.std:.4f} m/s"
                        + (" (fell)" if r.fell else ""))
        ax.hist(v, bins=30, density=True, alpha=0.2, color=line.get_color())
    ax.set_xlabel("step velocity (m/s)")
    ax.set_ylabel("probability density")
    ax.set_title(f"Speed regulation: sigma {result.sigma_cm:g} cm, {result.steps} steps, seed {result.seed}",
                 fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
