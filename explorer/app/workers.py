"""Functions run in a job's worker process (:mod:`.jobs`): plain data in, plain data out."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .jobs import Reporter

if TYPE_CHECKING:
    from ..optimize import OptimizeResult

__all__ = ["optimise", "roa", "optimiser", "PROGRESS_PERIOD_S", "TYPICAL_ITERATIONS", "optimise_verdict", "roa_ground"]

PROGRESS_PERIOD_S = 0.25  # the optimiser's progress reaches the page at most this often (IPOPT iterates faster)
TYPICAL_ITERATIONS = 150.0  # the scale of the optimise bar within one attempt (see optimise)


def optimiser() -> Callable[..., OptimizeResult]:
    """The gait optimiser, :func:`explorer.optimize.optimize_gait` (imported in the worker: CasADi's import)."""
    from ..optimize import optimize_gait

    return optimize_gait


def optimise(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """``optimize_gait(speed=..., step_length=..., objective=...)`` as plain data (the gait as its JSON).

    Progress: the attempt (out of the most that will be made, from which initial guess) and IPOPT's
    iteration and objective, every :data:`PROGRESS_PERIOD_S`; the fraction is that of the attempts done
    plus, within the attempt, ``1 - exp(-iteration / TYPICAL_ITERATIONS)`` of one attempt (the bar
    moves through a solve, though IPOPT does not say how many iterations it will need)."""
    optimize_gait = optimiser()
    what = f"{args['objective']} at {args['speed']} m/s"
    report(0.0, f"building the collocation problem: {what}")
    last = {"t": -math.inf, "attempt": 0}

    def progress(attempt: int, attempts: int, guess: str, iteration: int, objective: float) -> None:
        now = time.monotonic()
        if attempt == last["attempt"] and now - last["t"] < PROGRESS_PERIOD_S:
            return
        last.update(t=now, attempt=attempt)
        within = 1.0 - math.exp(-max(iteration, 0) / TYPICAL_ITERATIONS)
        report((attempt - 1 + within) / attempts,
               f"{what}: attempt {attempt} of at most {attempts} (initial guess: {guess}), "
               f"IPOPT iteration {iteration}, objective {objective:.6g}")

    res = optimize_gait(speed=args["speed"], step_length=args.get("step_length"), objective=args["objective"],
                        progress=progress)
    return {"success": res.success, "status": res.status, "message": res.message, "iterations": res.iterations,
            "solve_time_s": res.solve_time_s, "gait": res.gait.to_json() if res.success and res.gait else None}


def optimise_verdict(result: Any) -> str:
    """Why an optimisation's result is not a gait (``""`` when it is one): a failed solve is never stored."""
    if not isinstance(result, dict):
        return "the optimiser returned nothing"
    if not result.get("success") or result.get("gait") is None:
        return f"{result.get('status') or 'no solution'}: {result.get('message') or 'IPOPT did not converge'}"
    return ""


def roa_ground(terrain_sigma_cm: float, sloped: bool = False) -> str:
    """What ground a RoA is for, said with its figure. The RoA is the set of disturbed starts that return to the
    gait's limit cycle, and a limit cycle repeats on the ground it was found for: level (or, for the passive gait,
    the slope). Rough ground has none (every step's ground differs), so the Model tab's terrain is not used, and
    with ``terrain_sigma_cm > 0`` (the walk on show is on rough ground) the figure says so."""
    ground = "the gait's slope" if sloped else "level ground"
    if not (math.isfinite(terrain_sigma_cm) and terrain_sigma_cm > 0):
        return f"on {ground}"
    return (f"on {ground}, not on the rough ground of the Model tab (terrain sigma {terrain_sigma_cm:g} cm): the RoA "
            "is the set of starts that return to the limit cycle, and rough ground has no cycle to return to "
            "(every step's ground differs); the walk on show is the test of the rough ground")


def roa(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """The reduced RoA (:func:`explorer.analysis.roa.region_of_attraction`, docs/methods.md#region-of-attraction)
    of the gait (given as its JSON, with the session's model parameters as both plant and controller) at one phase,
    on the gait's own ground whatever ``terrain_sigma_cm`` (the page's rough ground, named in the message: see
    :func:`roa_ground`).

    Flat ground: the fast path (the hybrid zero dynamics' closed-form step-to-step map, exact for these
    on-manifold starts); on a slope (the passive teaching gait): brute force with the compiled walker.
    ``offsets`` values of ``dq2_off`` in [-0.01, 0.01] rad; boundaries to 1e-4 rad/s.

    Progress: the set-up's stages at 0, then the search's own reports (its round, the boundaries
    bracketed and found, the starts evaluated and the most still to go; at most every
    :data:`explorer.analysis.roa.PROGRESS_PERIOD_S`), the fraction that of the search's starts; a fast
    search the gait's model does not allow starts again from 0 by brute force."""
    from dataclasses import replace

    from ..analysis.roa import TOLERANCE, region_of_attraction, roa_context
    from ..analysis.zero_dynamics import ZeroDynamicsError
    from ..gait import gait_from_json

    gait = gait_from_json(args["gait"], source="gait")
    params = args.get("params") or {}
    if params:
        gait = replace(gait, parameters={**gait.parameters, **{k: float(v) for k, v in params.items()}})
    method = "fast" if gait.parameters.get("gamma", 0.0) == 0.0 else "brute"
    why = "" if method == "fast" else " (a sloped ground: brute force)"
    phase, intervals = 100.0 * float(args["phase"]), max(1, int(args.get("offsets", 5)) - 1)
    t0 = time.perf_counter()
    report(0.0, f"the closed-loop limit cycle of {gait.name} (the compiled walker loads, or compiles on a first run)")
    ctx = roa_context(gait)
    try:
        res = region_of_attraction(gait, phase, intervals=intervals, method=method, context=ctx, progress=report)
    except ZeroDynamicsError as exc:  # e.g. model parameters changed from those the gait was fitted for
        method, why = "brute", f" (the fast path does not apply: {exc})"
        report(0.0, f"the fast path does not apply ({exc}); brute force with the compiled walker instead")
        res = region_of_attraction(gait, phase, intervals=intervals, method=method, context=ctx, progress=report)
    out = res.to_json()
    out["dq2_off"] = out.pop("dq2_offsets")
    out["phase"] = float(args["phase"])
    out["area"] = float(out["area"])
    out["seconds"] = time.perf_counter() - t0  # the limit cycle included
    out["model"] = gait.model  # the figure is shown with this model's walks only
    for key in ("tightest_lower", "tightest_upper"):
        out[key] = float("nan") if out[key] is None else out[key]
    note = "; the upper search stopped at 5 rad/s on some offsets (the bound is at least that)" if out["capped"] else ""
    ground = roa_ground(float(args.get("terrain_sigma_cm", 0.0)), sloped=gait.parameters.get("gamma", 0.0) != 0.0)
    out["message"] = (f"phase {res.phase:g} % {ground}: {method} method{why}, {res.evaluations} starts, "
                      f"{out['seconds']:.1f} s, boundaries to {TOLERANCE:g} rad/s{note}")
    return out
