"""Walking on uneven terrain (SPEC 6.4): steps before failure against the foothold noise level.

Before each step the next foothold's height changes by a draw from ``N(0, sigma)``. Every trial starts on
the gait's closed-loop limit cycle (post-impact fixed point) and ends at ``steps`` steps or a fall. The
terrains are the same for every gait: terrain ``i`` of level ``j`` is drawn with
``numpy.random.default_rng(seed_ij)``, ``seed_ij = SeedSequence([seed, j, i]).generate_state(1)[0]``, which
depends on the study seed and the indices only (not on the gait, the worker count or the order of runs).
The trials of one gait and level run in one compiled, numba-parallel :func:`explorer.simulate.walk_many`
batch; results do not depend on the number of threads.

A trial that completes every step counts ``steps`` (the mean is then a lower bound: reported in
``completed``).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..gait import Gait
from ..simulate import limit_cycle, walk_many

__all__ = ["TerrainRow", "TerrainResult", "terrain_seeds", "terrain_study", "plot_terrain", "DEFAULT_SIGMAS_CM"]

DEFAULT_SIGMAS_CM = tuple(round(0.06 + 0.02 * k, 2) for k in range(8))  # 0.06 ... 0.20 cm


def terrain_seeds(seed: int, level: int, trials: int) -> list[int]:
    """The per-terrain seeds of level ``level`` (independent of the gait)."""
    return [int(np.random.SeedSequence([int(seed), int(level), i]).generate_state(1)[0]) for i in range(trials)]


@dataclass(frozen=True)
class TerrainRow:
    gait: str
    sigma_cm: float
    mean_steps: float
    std_steps: float
    falls: int
    trials: int
    completed: int  # trials that reached the step budget
    reasons: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait, "sigma_cm": self.sigma_cm, "mean_steps": self.mean_steps,
                "std_steps": self.std_steps, "falls": self.falls, "trials": self.trials,
                "completed": self.completed, "reasons": dict(self.reasons)}


@dataclass(frozen=True)
class TerrainResult:
    rows: list[TerrainRow]
    seed: int
    steps: int
    trials: int
    sigmas_cm: list[float]
    seconds: float
    walked_steps: int  # total steps simulated

    @property
    def seconds_per_step(self) -> float:
        return self.seconds / self.walked_steps if self.walked_steps else float("nan")

    def to_json(self) -> dict[str, Any]:
        return {"results": [r.to_json() for r in self.rows], "seed": self.seed, "steps": self.steps,
                "trials": self.trials, "sigmas_cm": self.sigmas_cm, "seconds": self.seconds,
                "walked_steps": self.walked_steps, "seconds_per_step": self.seconds_per_step}


def _batch(gait_json: dict[str, Any], steps: int, x0: list[float], sigma_m: float,
           seeds: list[int]) -> tuple[list[int], list[bool], list[str]]:
    """One (gait, noise level) batch of trials; a top-level function so that a Dask worker can run it (the
    gait travels as its validated JSON, not pickled)."""
    from ..gait import gait_from_json

    g = gait_from_json(gait_json, source="terrain batch")
    r = walk_many(g, steps, x0s=np.array(x0)[None, :], terrain_sigma=sigma_m, seeds=seeds)
    return [int(v) for v in r.steps_completed], [bool(v) for v in r.fell], [str(v) for v in r.reason]


def terrain_study(gaits: Sequence[Gait], *, sigmas_cm: Sequence[float] = DEFAULT_SIGMAS_CM, trials: int = 200,
                  steps: int = 5000, seed: int = 0, progress: bool = False,
                  cluster: str | None = None) -> TerrainResult:
    """Mean and standard deviation of steps before failure per gait and noise level (module docstring).

    ``cluster``: the address of a Dask distributed scheduler; each (gait, noise level) batch is then one
    task on the cluster, with the same seeded terrains (the results equal the local run's)."""
    if trials < 1 or steps < 1:
        raise ValueError(f"trials and steps must be >= 1, got {trials} and {steps}")
    if any(not (math.isfinite(s) and s >= 0) for s in sigmas_cm):
        raise ValueError("noise levels must be finite numbers of cm >= 0")
    t0 = time.perf_counter()
    starts = {}
    for g in gaits:
        lc = limit_cycle(g)
        if not lc.ok:
            raise ValueError(f"gait {g.name}: {lc.message}")
        starts[g.name] = lc.fixed_point
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(gaits) * len(sigmas_cm), desc="terrain study", unit="batch", file=sys.stderr)
    rows = []
    walked = 0
    jobs = [(j, float(sigma), g) for j, sigma in enumerate(sigmas_cm) for g in gaits]
    client = None
    try:
        if cluster is not None:
            from distributed import Client

            client = Client(cluster, timeout=10, set_as_default=False)
            futures = [client.submit(_batch, g.to_json(), steps, [float(v) for v in starts[g.name]], sigma / 100.0,
                                     terrain_seeds(seed, j, trials), pure=False) for j, sigma, g in jobs]
        for k, (j, sigma, g) in enumerate(jobs):
            if client is not None:
                done, fell_list, why_list = futures[k].result()
            else:
                done, fell_list, why_list = _batch(g.to_json(), steps, [float(v) for v in starts[g.name]],
                                                   sigma / 100.0, terrain_seeds(seed, j, trials))
            completed = np.array(done)
            fell = np.array(fell_list, dtype=bool)
            n = completed.astype(float)
            walked += int(np.sum(completed + fell))
            reasons: dict[str, int] = {}
            for f, why in zip(fell, why_list):
                if f:
                    reasons[why] = reasons.get(why, 0) + 1
            rows.append(TerrainRow(g.name, sigma, float(np.mean(n)), float(np.std(n)), int(np.sum(fell)), trials,
                                   int(np.sum(~fell)), reasons))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    return TerrainResult(rows, int(seed), steps, trials, [float(s) for s in sigmas_cm], time.perf_counter() - t0,
                         walked)


def plot_terrain(result: TerrainResult, path: str) -> None:
    """Mean steps before failure (log axis) with standard-deviation error bars, one line per gait."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    names = list(dict.fromkeys(r.gait for r in result.rows))
    for k, name in enumerate(names):
        rows = [r for r in result.rows if r.gait == name]
        x = np.array([r.sigma_cm for r in rows]) + (k - (len(names) - 1) / 2) * 0.002
        m = np.array([r.mean_steps for r in rows])
        s = np.array([r.std_steps for r in rows])
        lo = np.minimum(s, m - 1e-3 * np.maximum(m, 1))  # keep the lower bar above zero on the log axis
        ax.errorbar(x, np.maximum(m, 1e-1), yerr=[np.maximum(lo, 0), s], marker="o", capsize=3, label=name)
    ax.axhline(result.steps, color="k", ls=":", lw=0.8, label=f"budget ({result.steps} steps)")
    ax.set_yscale("log")
    ax.set_xlabel("foothold noise sigma (cm)")
    ax.set_ylabel("steps before failure (mean +- std)")
    ax.set_title(f"Uneven terrain: {result.trials} terrains per level, seed {result.seed}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
