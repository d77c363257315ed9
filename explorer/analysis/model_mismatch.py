"""Model uncertainty for the n-DOF gaits (``three-link``, ``five-link``): the plant's torso mass off by a percentage,
the controller keeping the nominal model (docs/methods.md#model-uncertainty, with the torso mass ``mT`` for the
two-link's hip mass: both models have a torso, the five-link no hip point mass).

For each change the plant walks :data:`PROBE_STEPS` steps from the nominal fixed point; if it falls the result is
"falls" with the reason, otherwise its own closed-loop limit cycle (Newton from there) gives the speed, and the
speed error is that minus the nominal cycle's speed (zero at 0 %).

    python -m explorer.analysis.model_mismatch three-link scot-0.70 [-30:30:10]
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from ..model_cycle import closed_loop_cycle
from ..model_walk import GaitLike, ModelWalkError, ModelWalkOptions, walk

__all__ = ["PARAMETER", "PROBE_STEPS", "mismatch_study", "main"]

PARAMETER = "mT"  # the torso mass (kg), in both models
PROBE_STEPS = 20


def mismatch_study(gait: GaitLike, changes_pct: Sequence[float] = (-30, -20, -10, 0, 10, 20, 30), *,
                   parameter: str = PARAMETER) -> dict[str, Any]:
    """Per change of the plant's ``parameter`` (percent of nominal): ``falls`` (and why) or the speed error (m/s)."""
    nominal = closed_loop_cycle(gait)
    v0 = nominal.figures["speed"]
    base = float(gait.parameters[parameter])
    rows = []
    for pct in changes_pct:
        plant = {parameter: base * (1.0 + float(pct) / 100.0)}
        opts = ModelWalkOptions(plant=plant)
        w = walk(gait, PROBE_STEPS, options=opts, x0=nominal.cycle.x_star)
        row: dict[str, Any] = {"change_pct": float(pct), parameter: plant[parameter]}
        if not w.ok:
            rows.append({**row, "falls": True, "reason": w.reason, "steps": w.steps_completed})
            continue
        try:
            c = closed_loop_cycle(gait, options=opts)
        except ModelWalkError as exc:
            rows.append({**row, "falls": True, "reason": f"no limit cycle of the plant: {exc}",
                         "steps": w.steps_completed})
            continue
        rows.append({**row, "falls": False, "speed": c.figures["speed"], "speed_error": c.figures["speed"] - v0,
                     "spectral_radius": c.cycle.spectral_radius})
    return {"gait": gait.name, "model": gait.model, "parameter": parameter, "nominal": base, "speed": v0,
            "rows": rows}


def main(argv: list[str] | None = None) -> int:
    from ..cli_support import UsageError, number_list
    from ..model_gait import load_model_gait

    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (2, 3):
        print("usage: python -m explorer.analysis.model_mismatch MODEL GAIT [START:STOP:STEP]", file=sys.stderr)
        return 2
    try:
        changes = number_list(args[2], "changes") if len(args) == 3 else [-30, -20, -10, 0, 10, 20, 30]
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res = mismatch_study(load_model_gait(args[1], args[0]), changes)
    for r in res["rows"]:
        what = f"falls ({r['reason']})" if r["falls"] else f"speed error {r['speed_error']:+.4f} m/s"
        print(f"{res['model']} {res['gait']} {res['parameter']} {r['change_pct']:+.0f} %: {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
