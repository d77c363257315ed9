"""Functions run in a job's worker process (:mod:`.jobs`): plain data in, plain data out."""

from __future__ import annotations

from typing import Any

from .jobs import Reporter

__all__ = ["optimise", "roa", "optimiser"]


def optimiser() -> Any:
    """The gait optimiser, ``explorer.optimize.optimize_gait``; ``ImportError`` while it is not merged."""
    from ..optimize import optimize_gait

    return optimize_gait


def optimise(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """``optimize_gait(speed=..., step_length=..., objective=...)`` as plain data (the gait as its JSON)."""
    try:
        optimize_gait = optimiser()
    except ImportError:
        raise RuntimeError("the gait optimiser (explorer.optimize) is not merged into this build yet") from None
    report(0.05, f"solving: {args['objective']} at {args['speed']} m/s")
    res = optimize_gait(speed=args["speed"], step_length=args.get("step_length"), objective=args["objective"])
    gait = getattr(res, "gait", None)
    return {"success": bool(getattr(res, "success", False)), "status": str(getattr(res, "status", "")),
            "message": str(getattr(res, "message", "")), "iterations": getattr(res, "iterations", None),
            "solve_time_s": float(getattr(res, "solve_time_s", float("nan"))),
            "gait": gait.to_json() if gait is not None else None}


def roa(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """:func:`explorer.roa.estimate_roa` of the gait (given as its JSON) at one phase."""
    from ..gait import gait_from_json
    from ..roa import estimate_roa

    gait = gait_from_json(args["gait"], source="gait")
    result = estimate_roa(gait, args["phase"], offsets=args.get("offsets", 5), params=args.get("params"),
                          Kp=args.get("Kp", 500.0), Kd=args.get("Kd", 10.0), progress=report)
    return result.to_json()
