"""Walking the n-DOF gaits (``three-link``, ``five-link``) on uneven terrain: steps before failure against the foothold
noise level, with the two-link's definitions (docs/methods.md#uneven-terrain).

Before each step the next foothold's height over the stance foot is a draw from ``N(0, sigma)``; terrain ``i`` of
level ``j`` is :func:`explorer.simulate.terrain_heights` with the seed
:func:`explorer.analysis.terrain.terrain_seeds` ``(seed, j, trials)[i]``, the same for every gait and every model
(and the two-link's). Every trial starts on the gait's closed-loop limit cycle (its post-impact fixed point) and
ends after ``steps`` steps or at the first failure (its reason is counted); a trial that completes the budget counts
``steps``, so such means are lower bounds (``completed``). The walks (and the limit cycle they start from) integrate
at the relative tolerance ``rtol`` (absolute ``rtol * 1e-2``, as the two-link study's).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model_cycle import closed_loop_cycle
from ..model_walk import GaitLike, ModelWalkError, ModelWalkOptions, ModelWalkProblem, walk
from ..simulate import terrain_heights
from .terrain import DEFAULT_RTOL, terrain_seeds

__all__ = ["MODEL_SIGMAS_CM", "terrain_trials", "model_terrain_study", "tolerance_options"]

MODEL_SIGMAS_CM = (0.25, 0.5, 0.75, 1.0)  # the three-link walks on rougher ground than the two-link (0.06-0.20 cm)


def tolerance_options(rtol: float = DEFAULT_RTOL) -> ModelWalkOptions:
    """The walk options of a study at relative tolerance ``rtol`` (absolute ``rtol * 1e-2``); ``rtol`` outside
    [1e-14, 1e-4] is refused (:class:`ValueError`), as the two-link study refuses it."""
    if not (math.isfinite(rtol) and 1e-14 <= rtol <= 1e-4):
        raise ValueError(f"rtol must be between 1e-14 and 1e-4, got {rtol}")
    return ModelWalkOptions(rtol=float(rtol), atol=float(rtol) * 1e-2)


def terrain_trials(gait: GaitLike, sigma_cm: float, *, trials: int, steps: int, seed: int, level: int,
                   x0: Any = None, problem: ModelWalkProblem | None = None,
                   options: ModelWalkOptions | None = None) -> tuple[list[int], list[str]]:
    """Steps completed and the failure reason ('' when the budget was walked) of each trial of one noise level,
    walked under ``options`` (default :func:`tolerance_options`; ``problem``, when given, is built with them)."""
    o = tolerance_options() if options is None else options
    pr = ModelWalkProblem.build(gait, o) if problem is None else problem
    x = closed_loop_cycle(gait, options=o).cycle.x_star if x0 is None else x0
    done, why = [], []
    for s in terrain_seeds(seed, level, trials):
        w = walk(gait, steps, problem=pr, x0=x, terrain=terrain_heights(steps, sigma_cm / 100.0, s))
        done.append(int(w.steps_completed))
        why.append(w.reason)
    return done, why


def model_terrain_study(gaits: Sequence[GaitLike], *, sigmas_cm: Sequence[float] = MODEL_SIGMAS_CM, trials: int = 20,
                        steps: int = 500, seed: int = 0, rtol: float = DEFAULT_RTOL) -> dict[str, Any]:
    """Per gait and noise level: mean and standard deviation of the steps before failure, falls, completed trials
    and the failure reasons; the result is a JSON-ready dict (``rows``, the settings with ``rtol`` and the seconds).
    A gait without a closed-loop limit cycle is not studied: it is listed in ``skipped`` with the reason."""
    options = tolerance_options(rtol)
    t0 = time.perf_counter()
    rows = []
    skipped = []  # gaits without a closed-loop limit cycle to start from: named with the reason, not studied
    for g in gaits:
        pr = ModelWalkProblem.build(g, options)
        try:
            x0 = closed_loop_cycle(g, options=options).cycle.x_star
        except ModelWalkError as exc:
            skipped.append({"gait": g.name, "model": g.model, "reason": str(exc)})
            continue
        for j, sigma in enumerate(sigmas_cm):
            done, why = terrain_trials(g, float(sigma), trials=trials, steps=steps, seed=seed, level=j, x0=x0,
                                       problem=pr, options=options)
            arr = np.asarray(done, dtype=np.float64)
            rows.append({"gait": g.name, "model": g.model, "sigma_cm": float(sigma), "mean_steps": float(arr.mean()),
                         "std_steps": float(arr.std()), "falls": int(sum(d < steps for d in done)),
                         "completed": int(sum(d >= steps for d in done)), "trials": int(trials),
                         "steps_completed": done, "reasons": dict(Counter(r for r in why if r))})
    return {"rows": rows, "skipped": skipped, "seed": int(seed), "steps": int(steps), "trials": int(trials),
            "sigmas_cm": [float(s) for s in sigmas_cm], "rtol": options.rtol, "seconds": time.perf_counter() - t0}
