"""The robustness figures of one n-DOF gait (``three-link``, ``five-link``), side by side with its coupling figures,
and the rank correlation across gaits (docs/models-robustness.md).

Per gait (:func:`gait_measures`): the closed-loop cycle's figures (speed, step length and period, SCOT, ``j_coup``
signed and ``j_coup_abs``, :mod:`explorer.model_cycle`), the Floquet multipliers and the stable / unstable verdict
(:func:`floquet_row`), the zero-dynamics multiplier, the reduced RoA by the fast path at the phases 0, 20, ..., 100
% (the tightest bound and the area of each, their mean area and the smallest margin ``|tightest|``), and the mean
steps before failure on seeded terrains (:mod:`explorer.analysis.model_terrain`), and the within-step correlation
of the coupling with the RoA margin (:func:`within_step`, the paper's Fig. 2 measure).

Across gaits (:func:`spearman_interval`): Spearman's rho of a coupling figure against a robustness figure with a
seeded percentile bootstrap interval (``scipy.stats.bootstrap``, pairs resampled; or whole groups of pairs, a
cluster bootstrap, for gaits that share a grid point).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from ..model_cycle import closed_loop_cycle, coupling_rate
from ..model_walk import GaitLike, ModelWalkError
from .constants import PHASES
from .model_region import model_region_of_attraction, nominal
from .model_terrain import terrain_trials
from .model_zero_dynamics import ModelZeroDynamicsError, model_zero_dynamics

__all__ = ["floquet_row", "gait_measures", "within_step", "WITHIN_INSTANTS", "spearman_interval", "COUPLING_FIGURES",
           "ROBUSTNESS_FIGURES",
           "MEASURE_SIGMA_CM", "MEASURE_TRIALS", "MEASURE_STEPS"]

COUPLING_FIGURES = ("j_coup", "j_coup_abs", "c_mean_abs")
ROBUSTNESS_FIGURES = ("area_mean", "margin_min", "terrain_mean_steps", "spectral_radius")
MEASURE_SIGMA_CM = 0.5  # the terrain figure's noise level (cm)
MEASURE_TRIALS = 20
MEASURE_STEPS = 300
WITHIN_INSTANTS = 20  # phases of the within-step correlation


def floquet_row(gait: GaitLike) -> dict[str, Any]:
    """The gait's closed-loop Floquet multipliers (central-difference Jacobian of the Poincare map at the Newton
    fixed point), the verdict, the zero-dynamics multiplier in closed form and the cycle's distance to the gait's
    post-impact state; a gait without a cycle gets the verdict ``no limit cycle`` and the reason."""
    row: dict[str, Any] = {"gait": gait.name, "model": gait.model}
    try:
        c = closed_loop_cycle(gait)
    except ModelWalkError as exc:
        return {**row, "stable": False, "verdict": "no limit cycle", "reason": str(exc), "spectral_radius": math.nan,
                "multipliers_abs": [], "zero_dynamics_multiplier": math.nan, "offset": math.nan}
    mult = c.cycle.multipliers
    try:
        lam = model_zero_dynamics(gait).lam
    except ModelZeroDynamicsError:
        lam = math.nan
    return {**row, "stable": c.cycle.stable, "verdict": "stable" if c.cycle.stable else "unstable",
            "spectral_radius": c.cycle.spectral_radius, "multipliers_abs": [float(abs(z)) for z in mult],
            "multipliers": [{"re": float(z.real), "im": float(z.imag)} for z in mult],
            "zero_dynamics_multiplier": float(lam), "offset": c.offset, "figures": c.figures}


def within_step(gait: GaitLike, zd: Any, instants: int = WITHIN_INSTANTS) -> dict[str, float]:
    """The paper's Fig. 2 measure for one gait: Pearson's rho (and p) of the coupling ``c = s sum_p w_p B3`` and the
    margin ``|tightest RoA bound|`` at ``instants`` evenly spaced phases of the cycle's step (both ends included;
    the state on the zero dynamics at each), ``rho_within_signed`` with the signed bound."""
    c, r = [], []
    for ph in np.linspace(0.0, 100.0, instants):
        th, dth = nominal(zd, float(ph))
        x = zd.state(th, dth)
        n = x.shape[0] // 2
        c.append(coupling_rate(gait.model, x[:n], x[n:], zd.p))
        r.append(model_region_of_attraction(gait, float(ph), zd=zd).tightest_bound)
    ca, ra = np.asarray(c), np.asarray(r)
    ok = np.isfinite(ra)
    if ok.sum() < 3:
        return {"rho_within": math.nan, "p_within": math.nan, "rho_within_signed": math.nan}
    a, b = stats.pearsonr(ca[ok], np.abs(ra[ok])), stats.pearsonr(ca[ok], ra[ok])
    return {"rho_within": float(a[0]), "p_within": float(a[1]), "rho_within_signed": float(b[0])}


def gait_measures(gait: GaitLike, *, sigma_cm: float = MEASURE_SIGMA_CM, trials: int = MEASURE_TRIALS,
                  steps: int = MEASURE_STEPS, seed: int = 0) -> dict[str, Any]:
    """Coupling and robustness figures of one gait (module docstring); ``ok`` False with the reason when the gait
    has no stable closed-loop cycle or its zero dynamics do not apply."""
    fl = floquet_row(gait)
    row: dict[str, Any] = {"gait": gait.name, "model": gait.model, "speed_file": float(gait.figures.get("speed", 0.0)),
                           "scot_file": float(gait.figures.get("scot", math.nan)),
                           "spectral_radius": fl["spectral_radius"], "verdict": fl["verdict"]}
    if not fl["stable"]:
        return {**row, "ok": False, "reason": fl.get("reason", "the closed-loop cycle is unstable")}
    fig = fl["figures"]
    row.update({k: float(fig[k]) for k in ("speed", "step_length", "step_period", "scot", "j_coup", "j_coup_abs")})
    row["c_mean_abs"] = row["j_coup_abs"] / row["step_period"]
    row["zero_dynamics_multiplier"] = fl["zero_dynamics_multiplier"]
    try:
        zd = model_zero_dynamics(gait)
    except ModelZeroDynamicsError as exc:
        return {**row, "ok": False, "reason": f"zero dynamics: {exc}"}
    row.update(within_step(gait, zd))
    areas, margins = [], []
    for ph in PHASES:
        r = model_region_of_attraction(gait, float(ph), zd=zd)
        row[f"tightest_{ph}"] = r.tightest_bound
        row[f"area_{ph}"] = r.area
        areas.append(r.area)
        margins.append(abs(r.tightest_bound))
    row["area_mean"] = float(np.mean(areas))
    row["margin_min"] = float(np.nanmin(margins)) if np.any(np.isfinite(margins)) else math.nan
    done, why = terrain_trials(gait, sigma_cm, trials=trials, steps=steps, seed=seed, level=0)
    row["terrain_mean_steps"] = float(np.mean(done))
    row["terrain_completed"] = int(sum(d >= steps for d in done))
    return {**row, "ok": True}


def spearman_interval(x: Sequence[float] | NDArray[Any], y: Sequence[float] | NDArray[Any], *, seed: int = 0,
                      resamples: int = 2000, level: float = 0.95, groups: Sequence[Any] | NDArray[Any] | None = None
                      ) -> dict[str, float]:
    """Spearman's rho of ``(x, y)`` (finite pairs), its two-sided p-value and a percentile bootstrap interval;
    with ``groups`` (a label per pair) the resamples draw whole groups with replacement (a cluster bootstrap, for
    pairs that are not independent within a group), and ``groups`` in the result is their number."""
    xa, ya = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[ok], ya[ok]
    labels = None if groups is None else np.unique(np.asarray([str(g) for g in groups])[ok], return_inverse=True)[1]
    if xa.shape[0] < 4:
        return {"rho": math.nan, "p": math.nan, "lo": math.nan, "hi": math.nan, "n": int(xa.shape[0])}
    res = stats.spearmanr(xa, ya)

    def rho(a: Any, b: Any, axis: int = -1) -> Any:  # Spearman's rho along the resamples' axis: Pearson of ranks
        ra, rb = stats.rankdata(a, axis=axis), stats.rankdata(b, axis=axis)
        ra = ra - ra.mean(axis=axis, keepdims=True)
        rb = rb - rb.mean(axis=axis, keepdims=True)
        return (ra * rb).sum(axis=axis) / np.sqrt((ra**2).sum(axis=axis) * (rb**2).sum(axis=axis))

    rng = np.random.default_rng(seed)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore")  # a resample of tied values has no rho (NaN): left out of the percentiles
        if labels is None:
            bs = stats.bootstrap((xa, ya), rho, paired=True, vectorized=True, n_resamples=resamples,
                                 confidence_level=level, method="percentile", random_state=rng)
            dist = np.asarray(bs.bootstrap_distribution, dtype=np.float64)
        else:
            members = [np.flatnonzero(labels == k) for k in range(int(labels.max()) + 1)]
            draws = rng.integers(0, len(members), size=(resamples, len(members)))
            dist = np.array([rho(xa[i], ya[i]) for i in (np.concatenate([members[k] for k in d]) for d in draws)])
    tail = 50.0 * (1.0 - level)
    lo, hi = np.nanpercentile(dist, [tail, 100.0 - tail]) if np.any(np.isfinite(dist)) else (math.nan, math.nan)
    out = {"rho": float(res[0]), "p": float(res[1]), "lo": float(lo), "hi": float(hi), "n": int(xa.shape[0])}
    return out if labels is None else {**out, "groups": int(labels.max()) + 1}
