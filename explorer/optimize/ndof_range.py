"""The feasible speed range of an n-DOF model (``three-link``, ``five-link``) under a constraint preset: a sweep of
speeds, each solved for the SCOT gait with ``D`` and ``T`` free, and for each the outcome and why
(``python -m explorer.optimize.ndof_range --model M [--speeds 0.3,0.4,...] [--hzd]``).

A solved speed reports its step length, period, SCOT and active constraints (what bounds the range from the
inside); a failed one its IPOPT status and the constraint with the largest recomputed violation of each attempt
(what cannot be met). The range found for the ``spec`` presets is :data:`.ndof_models.SPEC_SPEED_RANGES`
(docs/methods.md#gait-optimisation-of-the-n-dof-models gives the whole sweep).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .ndof_models import NDOF_MODELS, SPEC_SPEED_RANGES

__all__ = ["SPEC_SPEED_RANGES", "SweepPoint", "speed_sweep", "sweep_table", "main"]


@dataclass(frozen=True)
class SweepPoint:
    """One speed of a sweep: the gait's figures if solved, else each attempt's status and worst constraint."""

    speed: float
    success: bool
    figures: dict[str, float]
    active: list[str]
    failures: list[tuple[str, str, float]]  # (status, worst constraint, its recomputed violation) per attempt
    cpu_s: float

    def reason(self) -> str:
        if self.success:
            return "active: " + ", ".join(self.active)
        return "; ".join(f"{status}, worst {name} ({v:.2g})" for status, name, v in self.failures)


def speed_sweep(model: str, speeds: list[float], *, preset: str = "spec", hzd: int = 0,
                max_attempts: int = 2) -> list[SweepPoint]:
    """The SCOT gait of ``model`` at each speed (``hzd``: the Bezier degree in the NLP, 0 for the free solve)."""
    from .ndof_driver import optimize_model_gait

    out = []
    for v in speeds:
        t = time.process_time()
        r = optimize_model_gait(model, v, "scot", preset=preset, hzd=hzd, max_attempts=max_attempts, swept=False)
        figures = dict(r.gait.figures) if r.gait is not None else {}
        active = list(r.gait.solver["active"]) if r.gait is not None else []
        failures = [] if r.success else [(str(a["status"]), str(a["worst_constraint"]), float(a["worst_violation"]))
                                         for a in r.attempts]
        out.append(SweepPoint(v, r.success, figures, active, failures, time.process_time() - t))
    return out


def sweep_table(points: list[SweepPoint]) -> str:
    """A Markdown table of a sweep."""
    lines = ["| speed (m/s) | gait | D (m) | T (s) | SCOT | why |", "|---|---|---|---|---|---|"]
    for pt in points:
        f: dict[str, Any] = pt.figures
        cells = ([f"{f['step_length']:.3f}", f"{f['step_period']:.3f}", f"{f['scot']:.4f}"] if pt.success
                 else ["", "", ""])
        lines.append(f"| {pt.speed:.2f} | {'yes' if pt.success else 'no'} | " + " | ".join(cells)
                     + f" | {pt.reason()} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m explorer.optimize.ndof_range", description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=NDOF_MODELS, required=True)
    ap.add_argument("--speeds", default=",".join(f"{v:.1f}" for v in np.arange(0.3, 1.45, 0.1)),
                    help="comma-separated speeds in m/s (default 0.3 to 1.4 by 0.1)")
    ap.add_argument("--preset", default="spec")
    ap.add_argument("--hzd", action="store_true", help="HZD-consistent solves (default: the free solve)")
    args = ap.parse_args(argv)
    from .ndof_nlp import NDOF_HZD_DEGREE

    try:
        speeds = [float(s) for s in args.speeds.split(",")]
    except ValueError:
        ap.error(f"--speeds {args.speeds!r}: give comma-separated numbers, e.g. 0.3,0.5,0.7")
    pts = speed_sweep(args.model, speeds, preset=args.preset, hzd=NDOF_HZD_DEGREE if args.hzd else 0)
    print(sweep_table(pts))
    ok = [p.speed for p in pts if p.success]
    if ok:
        lo, hi = min(ok), max(ok)
        print(f"\n{args.model}, preset {args.preset}: gaits from {lo:.2f} to {hi:.2f} m/s, mid-point "
              f"{(lo + hi) / 2:.2f} m/s")
    else:
        print(f"\n{args.model}, preset {args.preset}: no gait at any of the speeds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
