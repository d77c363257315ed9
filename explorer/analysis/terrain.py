"""Walking on uneven terrain (docs/methods.md#uneven-terrain): steps before failure against the foothold noise level.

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
from ..simulate import WalkOptions, limit_cycle, walk_many
from .batches import BatchStore, gait_digest

__all__ = ["TerrainRow", "TerrainResult", "terrain_seeds", "terrain_study", "plot_terrain", "DEFAULT_SIGMAS_CM",
           "DEFAULT_RTOL"]

DEFAULT_SIGMAS_CM = tuple(round(0.06 + 0.02 * k, 2) for k in range(8))  # 0.06 ... 0.20 cm
# Integration tolerance of the study (relative; absolute 1e-2 of it): the benchmark tolerance. Steps
# before failure are identical to those at the simulator's default 1e-10 on every trial compared (the tests,
# and 240 trials of 1500 steps over the three built-in gaits at 0.12 and 0.20 cm), at 1.5-2x less time.
DEFAULT_RTOL = 1e-8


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
    walked_steps: int  # total steps simulated in this run (batches taken from a store not counted)
    rtol: float = DEFAULT_RTOL
    reused_batches: int = 0  # batches taken from the store

    @property
    def seconds_per_step(self) -> float:
        return self.seconds / self.walked_steps if self.walked_steps else float("nan")

    def to_json(self) -> dict[str, Any]:
        return {"results": [r.to_json() for r in self.rows], "seed": self.seed, "steps": self.steps,
                "trials": self.trials, "sigmas_cm": self.sigmas_cm, "seconds": self.seconds,
                "walked_steps": self.walked_steps, "seconds_per_step": self.seconds_per_step, "rtol": self.rtol,
                "reused_batches": self.reused_batches}


def _batch(gait_json: dict[str, Any], steps: int, x0: list[float], sigma_m: float,
           seeds: list[int], rtol: float = DEFAULT_RTOL) -> tuple[list[int], list[bool], list[str]]:
    """One (gait, noise level) batch of trials; a top-level function so that a Dask worker can run it (the
    gait travels as its validated JSON, not pickled)."""
    from ..gait import gait_from_json

    g = gait_from_json(gait_json, source="terrain batch")
    r = walk_many(g, steps, x0s=np.array(x0)[None, :], terrain_sigma=sigma_m, seeds=seeds,
                  options=WalkOptions(rtol=rtol, atol=rtol * 1e-2))
    return [int(v) for v in r.steps_completed], [bool(v) for v in r.fell], [str(v) for v in r.reason]


def _batch_key(digest: str, sigma: float, seed: int, level: int, trials: int, steps: int,
               rtol: float) -> dict[str, Any]:
    return {"study": "terrain", "gait": digest, "sigma_cm": sigma, "seed": int(seed),
            "level": int(level), "trials": int(trials), "steps": int(steps), "rtol": float(rtol)}


def _parse_batch(value: dict[str, Any], trials: int) -> tuple[list[int], list[bool], list[str]] | None:
    """A stored batch, or None when it is not a well-formed result of ``trials`` trials."""
    try:
        done, fell, why = value["steps_completed"], value["fell"], value["reason"]
        ok = (len(done) == len(fell) == len(why) == trials and all(type(v) is int and v >= 0 for v in done)
              and all(type(v) is bool for v in fell) and all(isinstance(v, str) for v in why))
    except (KeyError, TypeError):
        return None
    return (list(done), list(fell), list(why)) if ok else None


def terrain_study(gaits: Sequence[Gait], *, sigmas_cm: Sequence[float] = DEFAULT_SIGMAS_CM, trials: int = 200,
                  steps: int = 5000, seed: int = 0, progress: bool = False,
                  cluster: str | None = None, store: str | None = None,
                  rtol: float = DEFAULT_RTOL) -> TerrainResult:
    """Mean and standard deviation of steps before failure per gait and noise level (module docstring).

    ``cluster``: the address of a Dask distributed scheduler; each (gait, noise level) batch is then one
    task on the cluster, with the same seeded terrains (the results equal the local run's).
    ``store``: a study store file (:class:`explorer.analysis.batches.BatchStore`); each finished batch is
    kept there, and a run with the same settings reuses it (an interrupted study resumes).
    ``rtol``: the integration tolerance (:data:`DEFAULT_RTOL`)."""
    if trials < 1 or steps < 1:
        raise ValueError(f"trials and steps must be >= 1, got {trials} and {steps}")
    if not (math.isfinite(rtol) and 1e-14 <= rtol <= 1e-4):
        raise ValueError(f"rtol must be between 1e-14 and 1e-4, got {rtol}")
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
    gjson = {g.name: g.to_json() for g in gaits}
    keys = {k: _batch_key(gait_digest(gjson[g.name]), sigma, seed, j, trials, steps, rtol)
            for k, (j, sigma, g) in enumerate(jobs)}
    db = BatchStore(store) if store is not None else None
    cached: dict[int, tuple[list[int], list[bool], list[str]]] = {}
    if db is not None:
        for k, key in keys.items():
            value = db.get(key)
            parsed = _parse_batch(value, trials) if value is not None else None
            if parsed is not None:
                cached[k] = parsed
    client = None
    try:
        if cluster is not None:
            from distributed import Client

            client = Client(cluster, timeout=10, set_as_default=False)
            futures = {k: client.submit(_batch, gjson[g.name], steps, [float(v) for v in starts[g.name]],
                                        sigma / 100.0, terrain_seeds(seed, j, trials), rtol, pure=False)
                       for k, (j, sigma, g) in enumerate(jobs) if k not in cached}
        for k, (j, sigma, g) in enumerate(jobs):
            if k in cached:
                done, fell_list, why_list = cached[k]
            else:
                if client is not None:
                    done, fell_list, why_list = futures[k].result()
                else:
                    done, fell_list, why_list = _batch(gjson[g.name], steps, [float(v) for v in starts[g.name]],
                                                       sigma / 100.0, terrain_seeds(seed, j, trials), rtol)
                if db is not None:
                    db.put(keys[k], {"steps_completed": done, "fell": fell_list, "reason": why_list})
                walked += int(np.sum(np.array(done) + np.array(fell_list, dtype=bool)))
            completed = np.array(done)
            fell = np.array(fell_list, dtype=bool)
            n = completed.astype(float)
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
        if db is not None:
            db.close()
    return TerrainResult(rows, int(seed), steps, trials, [float(s) for s in sigmas_cm], time.perf_counter() - t0,
                         walked, float(rtol), len(cached))


def plot_terrain(result: TerrainResult, path: str) -> None:
    """Mean steps before failure (log axis) with bars of one standard deviation either side, one line per gait.

    Steps before failure are spread about as widely as their mean, so mean - std is often at or below zero,
    which a log axis cannot show: such a lower bar is clipped at the bottom of the axis and ends in a
    downward triangle (the figure says so); the upper bar is always mean + std."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    names = list(dict.fromkeys(r.gait for r in result.rows))
    means = np.array([r.mean_steps for r in result.rows], dtype=float)
    positive = means[np.isfinite(means) & (means > 0)]
    bottom = float(positive.min()) / 3 if len(positive) else 0.5
    any_clipped = False
    for k, name in enumerate(names):
        rows = [r for r in result.rows if r.gait == name]
        x = np.array([r.sigma_cm for r in rows]) + (k - (len(names) - 1) / 2) * 0.002
        m = np.maximum(np.array([r.mean_steps for r in rows]), bottom)
        s = np.array([r.std_steps for r in rows])
        clipped = m - s <= bottom
        lower = np.where(clipped, m - bottom, s)
        line = ax.errorbar(x, m, yerr=[lower, s], marker="o", capsize=3, label=name)[0]
        if np.any(clipped):
            any_clipped = True
            ax.plot(x[clipped], np.full(int(np.sum(clipped)), bottom), "v", color=line.get_color(), ms=5,
                    clip_on=False)
    ax.axhline(result.steps, color="k", ls=":", lw=0.8, label=f"budget ({result.steps} steps)")
    ax.set_yscale("log")
    ax.set_ylim(bottom, result.steps * 3)
    ax.set_xlabel("foothold noise sigma (cm)")
    ax.set_ylabel("steps before failure (mean +- std)")
    ax.set_title(f"Uneven terrain: {result.trials} terrains per level, seed {result.seed}", fontsize=9)
    if any_clipped:
        ax.text(0.02, 0.02, f"triangle: mean - std is below the axis ({bottom:.3g} steps),\n"
                "the lower bar is clipped there", transform=ax.transAxes, fontsize=7, va="bottom")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
