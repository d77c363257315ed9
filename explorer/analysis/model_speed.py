"""Speed regulation of the n-DOF gaits (``three-link``, ``five-link``) on slightly uneven ground, with the two-link's
definitions (docs/methods.md#speed-regulation): each gait walks ``steps`` steps from its limit cycle on the same
seeded terrain (:func:`explorer.simulate.terrain_heights`, seed ``seed``); every completed step gives a step
velocity (length over duration) and a SCOT (the walker's integrated ``sum |u_i dq_(a_i)|`` over ``M_tot g D``).

    python -m explorer.analysis.model_speed three-link [SIGMA_CM]
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..kernel.model_kernels import GENERATED
from ..kernel.multi_step import REC_ABS_WORK, REC_DURATION, REC_LENGTH
from ..model_cycle import closed_loop_cycle
from ..model_walk import GaitLike, ModelWalkProblem, walk
from ..simulate import terrain_heights

__all__ = ["speed_regulation", "main"]


def speed_regulation(gaits: Sequence[GaitLike], *, sigma_cm: float = 0.25, steps: int = 250,
                     seed: int = 0) -> list[dict[str, Any]]:
    """Per gait: the step velocities' and SCOTs' mean and standard deviation, the steps completed and the reason a
    walk stopped early ('' when it walked them all)."""
    heights = terrain_heights(steps, sigma_cm / 100.0, seed)
    out = []
    for g in gaits:
        pr = ModelWalkProblem.build(g)
        w = walk(g, steps, problem=pr, x0=closed_loop_cycle(g).cycle.x_star, terrain=heights)
        rec = w.records
        v = rec[:, REC_LENGTH] / rec[:, REC_DURATION]
        scot = rec[:, REC_ABS_WORK] / (float(GENERATED[g.model].total_weight(pr.p)) * rec[:, REC_LENGTH])
        out.append({"gait": g.name, "model": g.model, "steps": int(w.steps_completed), "reason": w.reason,
                    "speed_mean": float(np.mean(v)) if len(v) else float("nan"),
                    "speed_std": float(np.std(v)) if len(v) else float("nan"),
                    "scot_mean": float(np.mean(scot)) if len(v) else float("nan"),
                    "scot_std": float(np.std(scot)) if len(v) else float("nan")})
    return out


def main(argv: list[str] | None = None) -> int:
    from ..model_gait import builtin_model_gaits, load_model_gait

    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (1, 2) or args[0] not in GENERATED:
        print(f"usage: python -m explorer.analysis.model_speed {'|'.join(GENERATED)} [SIGMA_CM]", file=sys.stderr)
        return 2
    sigma = float(args[1]) if len(args) == 2 else 0.25
    gaits = [load_model_gait(n, args[0]) for n in builtin_model_gaits(args[0])]
    for r in speed_regulation(gaits, sigma_cm=sigma):
        print(f"{r['model']} {r['gait']}: {r['steps']} steps, speed {r['speed_mean']:.4f} +- {r['speed_std']:.4f} "
              f"m/s, SCOT {r['scot_mean']:.4f} +- {r['scot_std']:.4f}" + (f" ({r['reason']})" if r["reason"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
