"""One gait's coupling and robustness figures: what the correlation studies compare (docs/methods.md, "Correlation").

Coupling figures, from the closed-loop limit-cycle step (``c(t) = s w B3``, signed):

- ``j_coup``: ``integral_0^T c dt`` (the published ``J_coup``, closed loop, not the optimiser's value);
- ``c_mean``: its time mean ``j_coup / T``; ``c_min``: its minimum over the step.

Robustness figures:

- ``rho``: Pearson's coefficient of ``c(t_k)`` and ``|r(t_k)|`` at ``K = instants`` phases
  (:func:`explorer.analysis.correlation.gait_correlation`, ``|r|`` the magnitude of the tightest RoA bound),
  with its p-value and the signed variant; recomputed at ``K = coarse_instants`` and at every RoA half-width
  of ``ranges`` to show how it depends on those choices;
- ``area_P`` and ``tightest_P``: the RoA area and the signed tightest bound at the phases ``P`` of
  :data:`explorer.analysis.constants.PHASES` (0, 20, ..., 100 %); ``area_mean`` their mean and ``margin_min``
  the smallest ``|tightest_P|``;
- ``terrain_mean_steps``: the mean number of steps before failure over ``terrains`` seeded terrains of
  ``steps`` steps at the noise ``sigma_cm`` (:func:`explorer.analysis.terrain.terrain_seeds`, level 0 of the
  study seed: the same terrains for every gait), ``terrain_falls`` how many of them ended in a fall.

:func:`gait_figures_job` takes and returns plain JSON values, so a process pool or a Dask worker runs it.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..gait import Gait, parse_gait_text
from .constants import PHASES

__all__ = ["FigureSettings", "gait_figures", "gait_figures_job", "COUPLING_FIGURES", "ROBUSTNESS_FIGURES",
           "range_label"]

COUPLING_FIGURES = ("j_coup", "c_mean", "c_min")
ROBUSTNESS_FIGURES = ("terrain_mean_steps", "area_mean", "margin_min", *(f"area_{p}" for p in PHASES),
                      *(f"margin_{p}" for p in PHASES))


def range_label(r: float) -> str:
    """``0.005`` -> ``r0.005``: the suffix of the rho columns at another RoA half-width."""
    return f"r{r:g}"


@dataclass(frozen=True)
class FigureSettings:
    """What every gait of a correlation study is measured with (see the module docstring)."""

    instants: int = 100
    intervals: int = 100
    range_: float = 0.01
    coarse_instants: int = 20
    ranges: tuple[float, ...] = (0.005, 0.02)
    terrains: int = 50
    steps: int = 2000
    sigma_cm: float = 0.12
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("instants", "coarse_instants"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 3:
                raise ValueError(f"{name} must be a whole number >= 3 for a correlation, got {v!r}")
        for name in ("intervals", "terrains", "steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "terrains" else 1):
                raise ValueError(f"{name} must be a whole number >= 1, got {v!r}")
        for r in (self.range_, *self.ranges):
            if not (math.isfinite(r) and 0 < r <= 0.2):
                raise ValueError(f"an RoA half-width must be in (0, 0.2] rad, got {r!r}")
        if not (math.isfinite(self.sigma_cm) and self.sigma_cm >= 0):
            raise ValueError(f"the terrain noise must be >= 0 cm, got {self.sigma_cm!r}")

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["range"] = d.pop("range_")
        d["ranges"] = list(self.ranges)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> FigureSettings:
        d = dict(d)
        d["range_"] = d.pop("range")
        d["ranges"] = tuple(d["ranges"])
        return cls(**d)


def gait_figures(gait: Gait, settings: FigureSettings = FigureSettings(), *, method: str = "batch") -> dict[str, Any]:
    """Every figure of the module docstring for ``gait``, as a flat dict (JSON numbers, ``None`` for NaN).

    ``method="batch"``: each rho's RoAs in one batch and the coupling profile computed once
    (:func:`explorer.analysis.correlation.gait_correlation`); ``"per-phase"``: one RoA call per instant and
    the profile per rho, as before the batch (the reference of ``benchmarks/correlation.py``; the same
    figures)."""
    from ..simulate import WalkOptions, walk_many
    from .correlation import coupling_profile, gait_correlation
    from .roa import region_of_attraction, roa_context
    from .terrain import terrain_seeds

    t0 = time.perf_counter()
    ctx = roa_context(gait)
    t, c = coupling_profile(ctx)
    period = float(t[-1])
    j = float(np.trapezoid(c, t))
    out: dict[str, Any] = {"gait": gait.name, "speed": float(gait.figures["speed"]),
                           "step_length": float(gait.figures["step_length"]), "step_period": period,
                           "scot": float(gait.figures["scot"]), "j_coup": j, "c_mean": j / period,
                           "c_min": float(np.min(c)), "multiplier": ctx.lam}
    shared = (t, c) if method == "batch" else None
    main = gait_correlation(gait, instants=settings.instants, intervals=settings.intervals, range_=settings.range_,
                            context=ctx, profile=shared, method=method)
    out.update(rho=main.rho, p=main.p_value, rho_signed=main.rho_signed, p_signed=main.p_signed,
               left_out=main.left_out)
    coarse = gait_correlation(gait, instants=settings.coarse_instants, intervals=settings.intervals,
                              range_=settings.range_, context=ctx, profile=shared, method=method)
    k = f"k{settings.coarse_instants}"
    out.update({f"rho_{k}": coarse.rho, f"p_{k}": coarse.p_value, f"rho_signed_{k}": coarse.rho_signed,
                f"p_signed_{k}": coarse.p_signed})
    for r in settings.ranges:
        other = gait_correlation(gait, instants=settings.instants, intervals=settings.intervals, range_=r,
                                 context=ctx, profile=shared, method=method)
        lab = range_label(r)
        out.update({f"rho_{lab}": other.rho, f"p_{lab}": other.p_value, f"rho_signed_{lab}": other.rho_signed,
                    f"p_signed_{lab}": other.p_signed})
    areas, margins = [], []
    for p in PHASES:
        res = region_of_attraction(gait, float(p), range_=settings.range_, intervals=settings.intervals, context=ctx)
        out[f"area_{p}"] = res.area
        out[f"tightest_{p}"] = res.tightest_bound
        out[f"margin_{p}"] = abs(res.tightest_bound)
        areas.append(res.area)
        margins.append(abs(res.tightest_bound))
    out["area_mean"] = float(np.mean(areas))
    fin = [m for m in margins if math.isfinite(m)]
    out["margin_min"] = float(min(fin)) if len(fin) == len(margins) else 0.0  # an empty RoA has no margin
    if settings.terrains > 0:
        w = walk_many(gait, settings.steps, x0s=np.array(ctx.cycle.fixed_point)[None, :],
                      terrain_sigma=settings.sigma_cm / 100.0, seeds=terrain_seeds(settings.seed, 0, settings.terrains),
                      options=WalkOptions(rtol=1e-8, atol=1e-10))
        out["terrain_mean_steps"] = float(np.mean(w.steps_completed))
        out["terrain_falls"] = int(np.sum(w.fell))
    else:
        out["terrain_mean_steps"], out["terrain_falls"] = float("nan"), 0
    out["seconds"] = time.perf_counter() - t0
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def gait_figures_job(gait_text: str, settings: dict[str, Any], threads: int | None = None) -> dict[str, Any]:
    """:func:`gait_figures` from a gait file's text (a worker's entry point); ``threads`` caps numba's
    threads in this worker (one per worker process when several share the machine)."""
    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    gait = parse_gait_text(gait_text, source="correlation job")
    try:
        return gait_figures(gait, FigureSettings.from_json(settings))
    except Exception as exc:  # noqa: BLE001 (a gait without a closed-loop cycle is reported, the study goes on)
        return {"gait": gait.name, "error": f"{type(exc).__name__}: {exc}"}
