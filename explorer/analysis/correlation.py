"""Coupling-robustness correlation (docs/methods.md#correlation) over the gaits of a grid store.

For each gait, at ``K`` evenly spaced instants of the closed-loop limit-cycle step, phases
``p_k = 100 k / (K - 1)`` percent (``k = 0 .. K-1``, both ends included):

- ``c(t_k) = s w B3`` at the limit-cycle state (signed, as the published definition);
- ``r(t_k)``: the tightest RoA bound at phase ``p_k`` (fast path, :func:`region_of_attraction`), entered
  as its **magnitude** ``|tightest_bound|`` (the margin to the nearest boundary; the sign only says which
  boundary binds).

``rho`` is Pearson's coefficient of ``(c(t_k), |r(t_k)|)`` with its two-sided p-value
(:func:`scipy.stats.pearsonr`); ``rho_signed`` is the same with the signed bound, reported alongside.
Instants whose RoA is empty (no finite bound) are left out and counted. The summary: mean and minimum of
``rho`` over the gaits, and how many are significant at ``p < 0.01``.

The ``K`` RoAs of a gait are computed as one batch (:func:`phase_bounds`): the fast path's column records
of every instant in one vectorised call and one compiled search over all ``K (intervals + 1)`` columns,
instead of :func:`region_of_attraction` per instant (``method="per-phase"`` of :func:`gait_correlation`,
kept as the reference). Each column's search is independent of the others, so the bounds are the same
numbers (the tests compare the two paths bitwise).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import pearsonr

from ..gait import Gait
from ..jsonio import json_number as num  # NaN and infinities as null
from .columns import tightest_bound
from .fast_roa import columns, search_columns
from .roa import _MISMATCH, FIRST_STEP, TOLERANCE, UPPER_CAP, RoAContext, region_of_attraction, roa_context
from .zero_dynamics import ZeroDynamicsError

__all__ = ["GaitCorrelation", "CorrelationResult", "gait_correlation", "correlation_study", "plot_correlation",
           "SIGNIFICANCE", "load_store_gaits", "coupling_profile", "phase_bounds", "METHODS"]

Array = NDArray[np.float64]
SIGNIFICANCE = 0.01
METHODS = ("batch", "per-phase")  # gait_correlation's RoA paths: one batch for all instants, or one call each


@dataclass(frozen=True)
class GaitCorrelation:
    gait: str
    speed: float
    step_length: float
    phases: Array
    coupling: Array
    bound: Array  # signed tightest bound (nan: empty RoA)
    rho: float
    p_value: float
    rho_signed: float
    p_signed: float
    left_out: int

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait, "speed": self.speed, "step_length": self.step_length, "rho": num(self.rho),
                "p_value": num(self.p_value), "rho_signed": num(self.rho_signed), "p_signed": num(self.p_signed),
                "phases": self.phases.tolist(), "coupling": self.coupling.tolist(),
                "tightest_bound": [num(v) for v in self.bound], "left_out": self.left_out}


def _pearson(x: Array, y: Array) -> tuple[float, float]:
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan"), float("nan")
    r = pearsonr(x, y)
    return float(r.statistic), float(r.pvalue)


def coupling_profile(ctx: RoAContext) -> tuple[Array, Array]:
    """``(t, c(t))`` densely along the closed-loop limit-cycle step of ``ctx`` (time since impact)."""
    from ..simulate import walk

    w = walk(ctx.gait, 1, x0=ctx.cycle.fixed_point, dense=True, samples_per_step=2001)
    tr = w.trajectory
    assert tr is not None
    return tr.t.copy(), tr.coupling.copy()


def phase_bounds(ctx: RoAContext, phases: Array, *, range_: float = 0.01, intervals: int = 100) -> Array:
    """The signed tightest RoA bound at each of ``phases`` (percent), as
    ``region_of_attraction(ctx.gait, p, range_=range_, intervals=intervals, context=ctx).tightest_bound``
    (fast path) gives it, in one batch: the starts of every phase built as that function builds them, their
    column records in one call and the grow-then-bisect search of every column in one compiled call."""
    if not (math.isfinite(range_) and range_ > 0):
        raise ValueError(f"range must be a positive number of rad, got {range_!r}")
    if isinstance(intervals, bool) or not isinstance(intervals, int) or intervals < 1:
        raise ValueError(f"intervals must be a whole number >= 1, got {intervals!r}")
    offsets = np.linspace(-range_, range_, intervals + 1)
    m = len(offsets)
    q2c = np.empty(len(phases) * m)
    dq2c = np.empty(len(phases) * m)
    for k, p in enumerate(phases):
        if not 0.0 <= float(p) <= 100.0:
            raise ValueError(f"phase must be a percentage in [0, 100], got {p!r}")
        q2n, dq2n = ctx.nominal(float(p))
        q2c[k * m:(k + 1) * m] = q2n + offsets
        dq2c[k * m:(k + 1) * m] = dq2n
    tab = ctx.fast
    lower, upper, _capped, _evals, mismatch = search_columns(tab, columns(tab, q2c, dq2c), ctx.cycle.fixed_point,
                                                             ctx.lam, -dq2c, FIRST_STEP, TOLERANCE, UPPER_CAP)
    if mismatch:
        raise ZeroDynamicsError(_MISMATCH.format(q2m=tab.zd.q2_minus))
    return np.array([tightest_bound(lower[k * m:(k + 1) * m], upper[k * m:(k + 1) * m])
                     for k in range(len(phases))])


def gait_correlation(gait: Gait, *, instants: int = 20, intervals: int = 20, range_: float = 0.01,
                     context: RoAContext | None = None, profile: tuple[Array, Array] | None = None,
                     method: str = "batch") -> GaitCorrelation:
    """``rho`` for one gait (module docstring); ``intervals`` of the RoA's ``dq2_off`` grid over
    ``[-range_, range_]`` rad per instant. ``context`` reuses the limit cycle and zero dynamics, ``profile``
    the coupling along the cycle (:func:`coupling_profile` of ``context``). ``method``: ``"batch"``
    (:func:`phase_bounds`) or ``"per-phase"`` (:func:`region_of_attraction` at each instant, the
    reference); the results are the same."""
    if instants < 3:
        raise ValueError(f"instants must be >= 3 for a correlation, got {instants}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    ctx = roa_context(gait) if context is None else context
    phases = np.linspace(0.0, 100.0, instants)
    t, c = coupling_profile(ctx) if profile is None else profile
    coupling = np.interp(phases, t / t[-1] * 100.0, c)
    if method == "batch":
        bound = phase_bounds(ctx, phases, range_=range_, intervals=intervals)
    else:
        bound = np.array([region_of_attraction(gait, float(p), range_=range_, intervals=intervals,
                                               context=ctx).tightest_bound for p in phases])
    ok = np.isfinite(bound)
    rho, pv = _pearson(coupling[ok], np.abs(bound[ok]))
    rs, ps = _pearson(coupling[ok], bound[ok])
    return GaitCorrelation(gait.name, float(gait.figures["speed"]), float(gait.figures["step_length"]), phases,
                           coupling, bound, rho, pv, rs, ps, int(np.sum(~ok)))


@dataclass(frozen=True)
class CorrelationResult:
    per_gait: list[GaitCorrelation]
    instants: int
    intervals: int
    seconds: float
    failed: list[dict[str, str]]

    def to_json(self) -> dict[str, Any]:
        rho = np.array([g.rho for g in self.per_gait if math.isfinite(g.rho)])
        sig = sum(1 for g in self.per_gait if math.isfinite(g.p_value) and g.p_value < SIGNIFICANCE)
        return {"gaits": len(self.per_gait), "mean_rho": float(np.mean(rho)) if len(rho) else None,
                "min_rho": float(np.min(rho)) if len(rho) else None, "significant": sig,
                "significance_level": SIGNIFICANCE, "instants": self.instants, "roa_intervals": self.intervals,
                "definition": "rho = pearsonr(c(t_k) signed, |tightest RoA bound at t_k|); rho_signed uses the "
                              "signed bound", "seconds": self.seconds, "failed": self.failed,
                "per_gait": [g.to_json() for g in self.per_gait]}


def correlation_study(gaits: Sequence[Gait], *, instants: int = 20, intervals: int = 20,
                      progress: bool = False) -> CorrelationResult:
    """:func:`gait_correlation` for every gait; gaits without a closed-loop cycle are listed in ``failed``."""
    t0 = time.perf_counter()
    out, failed = [], []
    it: Any = gaits
    if progress:
        from tqdm import tqdm

        it = tqdm(gaits, desc="correlation", unit="gait", file=sys.stderr)
    for g in it:
        try:
            out.append(gait_correlation(g, instants=instants, intervals=intervals))
        except Exception as exc:  # noqa: BLE001 (a gait that does not walk is reported, the study goes on)
            failed.append({"gait": g.name, "error": str(exc)})
    return CorrelationResult(out, instants, intervals, time.perf_counter() - t0, failed)


def load_store_gaits(path: str, objective: str = "scot", limit: int | None = None) -> list[Gait]:
    """The solved gaits of ``objective`` in a grid store (:mod:`explorer.study.store`)."""
    from ..study.store import ResultStore

    gaits = []
    with ResultStore.open(path, create=False) as store:
        for row in store.results(ok=True):
            if row.key.objective != objective:
                continue
            g = store.gait(row.key, row.iv, row.iD)
            if g is not None:
                gaits.append(g)
            if limit is not None and len(gaits) >= limit:
                break
    return gaits


def plot_correlation(result: CorrelationResult, path: str) -> None:
    """Heat map of ``rho`` over (speed, step length)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    gs = [g for g in result.per_gait if math.isfinite(g.rho)]
    if gs:
        sc = ax.scatter([g.speed for g in gs], [g.step_length for g in gs], c=[g.rho for g in gs], cmap="coolwarm",
                        vmin=-1, vmax=1, s=60, marker="s")
        fig.colorbar(sc, ax=ax, label="Pearson rho (c, |r|)")
        for g in gs:
            if g.p_value < SIGNIFICANCE:
                ax.plot(g.speed, g.step_length, "k.", ms=3)
    else:
        ax.text(0.5, 0.5, "no gait with a finite rho", transform=ax.transAxes, ha="center")
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("step length (m)")
    ax.set_title("Coupling-robustness correlation (dot: p < 0.01)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
