"""The three-gait comparison of an n-DOF model at one speed (docs/models-robustness.md): the SCOT-optimal, the
coupling-maximising and the coupling-minimising gait side by side, with the two-link's definitions
(docs/methods.md#comparison-of-gaits).

    python -m explorer.analysis.model_compare --model three-link --speed 0.75 --out DIR [--seed 0] [--via SPEEDS]
        [--descent-min V] [--retry-failed]

solves the three gaits at ``--speed`` into ``DIR/gaits/`` unless they are there (the grid study's recipe,
:func:`explorer.study.model_grid.solve_grid`; with ``--via``, a comma list of other speeds, the SCOT gait by
continuation over those speeds and ``--speed``, whose SCOT gaits are kept in ``DIR/gaits/`` too, the coupling gaits
at ``--speed`` only; ``--descent-min``: the coupling gaits' swing foot descends at least ``V`` m/s at touch-down,
the driver's ``limits={"descent_min": V}``, :data:`explorer.optimize.ndof_driver.DESCENT_MIN_MAX`; a failed solve is
recorded in ``DIR/continuation.json`` and not tried again unless ``--retry-failed``), then writes
``DIR/compare.json`` and ``DIR/compare.md`` (with the failed solves listed):
per gait the step length and period, SCOT (optimiser and closed loop), ``j_coup`` and ``j_coup_abs``, the Floquet
verdict and largest multiplier, the reduced RoA (fast path) at 0, 20, ..., 100 %: tightest bound and area, in %
of the SCOT gait's; and the terrain study (mean steps before failure at each noise level, seeded).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..files import atomic_write_text
from ..model_gait import MODEL_GAIT_MODELS, ModelGait, load_model_gait
from .constants import PHASES
from .model_robustness import gait_measures
from .model_terrain import MODEL_SIGMAS_CM, model_terrain_study

__all__ = ["compare_model_gaits", "compare_table", "main"]


def _pct(v: float, ref: float) -> float | None:
    return 100.0 * (v - ref) / abs(ref) if math.isfinite(v) and math.isfinite(ref) and ref != 0 else None


def compare_model_gaits(gaits: Sequence[ModelGait], *, sigmas_cm: Sequence[float] = MODEL_SIGMAS_CM,
                        trials: int = 20, steps: int = 300, seed: int = 0) -> dict[str, Any]:
    """The comparison (module docstring); the first gait whose name starts with ``scot`` is the reference."""
    rows = [gait_measures(g, seed=seed) for g in gaits]
    ref = next((r for r in rows if r["gait"].startswith("scot") and r.get("ok")), None)
    for r in rows:
        if r.get("ok") and ref is not None:
            r["vs_scot_pct"] = {f"{k}_{ph}": _pct(abs(r[f"{k}_{ph}"]), abs(ref[f"{k}_{ph}"]))
                                for ph in PHASES for k in ("tightest", "area")}  # the margin |tightest|
    walking = [g for g, r in zip(gaits, rows) if r.get("ok")]
    terrain = model_terrain_study(walking, sigmas_cm=sigmas_cm, trials=trials, steps=steps, seed=seed)
    return {"gaits": rows, "terrain": terrain, "phases": list(PHASES)}


def _f(v: Any, fmt: str) -> str:
    return format(v, fmt) if isinstance(v, float) and math.isfinite(v) else "-"


def compare_table(res: dict[str, Any]) -> str:
    """The comparison as Markdown tables."""
    ok = [r for r in res["gaits"] if r.get("ok")]
    out = ["| gait | speed | D (m) | T (s) | SCOT (file / closed loop) | j_coup | j_coup_abs | Floquet max | verdict |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in res["gaits"]:
        if not r.get("ok"):
            out.append(f"| {r['gait']} | {r['speed_file']:.2f} | - | - | {_f(r['scot_file'], '.4f')} | - | - | "
                       f"- | {r['verdict']}: {r.get('reason', '')} |")
            continue
        out.append(f"| {r['gait']} | {r['speed']:.3f} | {r['step_length']:.4f} | {r['step_period']:.4f} | "
                   f"{r['scot_file']:.4f} / {r['scot']:.4f} | {r['j_coup']:.4f} | {r['j_coup_abs']:.4f} | "
                   f"{r['spectral_radius']:.3f} | {r['verdict']} |")
    out += ["", "Tightest RoA bound (rad/s; in brackets: the change of its magnitude, the margin, from the SCOT "
            "gait's) and "
            "area (rad rad/s):", "",
            "| gait | " + " | ".join(f"{ph} %" for ph in res["phases"]) + " | mean area |",
            "|---|" + "---|" * (len(res["phases"]) + 1)]
    for r in ok:
        cells = []
        for ph in res["phases"]:
            pct = r.get("vs_scot_pct", {}).get(f"tightest_{ph}")
            cells.append(f"{r[f'tightest_{ph}']:+.3f}" + (f" ({pct:+.0f} %)" if pct is not None and
                                                          not r["gait"].startswith("scot") else "") +
                         f", {r[f'area_{ph}']:.4f}")
        out.append(f"| {r['gait']} | " + " | ".join(cells) + f" | {r['area_mean']:.4f} |")
    ter = res["terrain"]
    out += ["", f"Mean steps before failure ({ter['trials']} terrains of {ter['steps']} steps a level, seed "
            f"{ter['seed']}; completed trials in brackets):", "",
            "| gait | " + " | ".join(f"{s:g} cm" for s in ter["sigmas_cm"]) + " |",
            "|---|" + "---|" * len(ter["sigmas_cm"])]
    for name in dict.fromkeys(r["gait"] for r in ter["rows"]):
        rs = [r for r in ter["rows"] if r["gait"] == name]
        out.append(f"| {name} | " + " | ".join(f"{r['mean_steps']:.1f} ({r['completed']})" for r in rs) + " |")
    if res.get("failed"):
        out += ["", "Failed solves (no gait; recorded in continuation.json):", ""]
        out += [f"- {f['gait']}" + (f" ({f['start']})" if f.get("start") else "") + f": {f['message']}"
                for f in res["failed"]]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    from ..study.model_grid import GridPoint, solve_grid

    ap = argparse.ArgumentParser(prog="python -m explorer.analysis.model_compare", description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, choices=MODEL_GAIT_MODELS)
    ap.add_argument("--speed", type=float, required=True, help="m/s: the mid-point of the model's feasible range")
    ap.add_argument("--out", required=True, help="folder of the gaits and the results (created)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--via", default="", help="m/s, a comma list: the SCOT continuation's other speeds (default none)")
    ap.add_argument("--descent-min", type=float, default=None, help="m/s: the coupling gaits' least descent speed of "
                    "the swing foot at touch-down (default: the descending row's margin, 0.001)")
    ap.add_argument("--retry-failed", action="store_true", help="solve again what continuation.json records as "
                    "failed (default: skipped)")
    a = ap.parse_args(argv)
    try:
        via = [float(s) for s in a.via.split(",") if s.strip()]
    except ValueError:
        via = [math.nan]
    if not all(math.isfinite(v) and 0.05 <= v <= 3.0 for v in [a.speed, *via]):
        print("error: --speed and --via must be numbers of m/s in [0.05, 3]", file=sys.stderr)
        return 2
    from ..optimize.ndof_driver import DESCENT_MIN_MAX
    from ..optimize.presets import MARGINS

    if a.descent_min is not None and not MARGINS["descent"] <= a.descent_min <= DESCENT_MIN_MAX:
        print(f"error: --descent-min must be a speed in [{MARGINS['descent']:g}, {DESCENT_MIN_MAX:g}] m/s",
              file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    target = GridPoint(a.speed)
    extra = {} if a.descent_min is None else {"descent_min": a.descent_min}
    failed = solve_grid(a.model, [*(GridPoint(v) for v in via if v != a.speed), target], out, coupling_at={target},
                        coupling_limits=extra, retry_failed=a.retry_failed)
    gaits = [load_model_gait(p) for obj in ("scot", "max-coupling", "min-coupling")
             if (p := out / "gaits" / f"{GridPoint(a.speed).name(obj)}.json").exists()]
    res = compare_model_gaits(gaits, seed=a.seed)
    res.update({"model": a.model, "speed": a.speed, "seed": a.seed, "failed": failed})
    atomic_write_text(out / "compare.json", json.dumps(res, indent=1) + "\n")
    table = compare_table(res)
    atomic_write_text(out / "compare.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
