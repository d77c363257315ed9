"""``coupling-explorer simulate --model three-link|five-link --gait NAME|FILE --steps N``: the n-DOF route of the
simulate command (the two-link route is :mod:`explorer.cli`'s own). ``--gait`` takes a built-in gait of the model
(``scot-0.70``; see ``explorer/gaits/<model>/``), a gait file (:mod:`explorer.model_gait`) or ``symmetric`` (the
designed test gait of :mod:`explorer.model_hzd`)."""

from __future__ import annotations

import argparse

import numpy as np

from .cli_support import UsageError, print_json, walk_settings
from .kernel.multi_step import REC_DURATION, REC_LENGTH
from .model import ModelError

__all__ = ["simulate_model", "MAX_MODEL_STEPS"]

MAX_MODEL_STEPS = 100_000


def simulate_model(args: argparse.Namespace) -> int:
    """Walk an n-DOF gait; a fall is a result (exit 0), bad input a usage error."""
    from .model_gait import GaitError, load_model_gait
    from .model_hzd import symmetric_gait
    from .model_walk import MODELS, ModelWalkError, ModelWalkOptions, walk

    if args.model not in MODELS:
        raise UsageError(f"--model {args.model!r}: the simulator walks two-link, {', '.join(MODELS)}")
    if not 0 <= args.steps <= MAX_MODEL_STEPS:
        raise UsageError(f"--steps must be 0 to {MAX_MODEL_STEPS:,} for --model {args.model}, got {args.steps}")
    if args.dense:
        raise UsageError(f"--dense is not available for --model {args.model} yet; leave it out")
    plant, controller = walk_settings(args)
    try:
        gait = symmetric_gait(args.model) if args.gait == "symmetric" else load_model_gait(args.gait, args.model)
    except (GaitError, ModelError) as exc:
        raise UsageError(f"--gait: {exc}") from None
    if gait.model != args.model:
        raise UsageError(f"--gait {args.gait} is a {gait.model} gait, not {args.model}: pass --model {gait.model}")
    steps = int(args.steps)
    terrain = np.random.default_rng(args.seed).normal(0.0, args.terrain_sigma / 100.0, steps) \
        if args.terrain_sigma > 0 else None
    options = ModelWalkOptions(plant=plant, controller=controller, Kp=args.kp, Kd=args.kd,
                               torque_limit=args.torque_limit)
    if steps == 0:
        out = {"gait": gait.name, "model": gait.model, "steps": 0, "steps_completed": 0, "fell": False, "reason": ""}
    else:
        try:
            w = walk(gait, steps, options=options, terrain=terrain)
        except ModelWalkError as exc:
            raise UsageError(str(exc)) from None
        rec = w.records
        length = rec[:, REC_LENGTH].sum() if len(rec) else 0.0
        duration = rec[:, REC_DURATION].sum() if len(rec) else 0.0
        out = {"gait": gait.name, "model": gait.model, "steps": steps, "steps_completed": w.steps_completed,
               "fell": not w.ok, "reason": w.reason,
               "mean_step_velocity": float(length / duration) if duration > 0 else None,
               "mean_step_length": float(rec[:, REC_LENGTH].mean()) if len(rec) else None,
               "mean_step_period": float(rec[:, REC_DURATION].mean()) if len(rec) else None,
               "x_final": [float(v) for v in w.x_final]}
    if args.json:
        print_json(out)
    else:
        print(f"gait {gait.name} ({gait.model}): {out['steps_completed']} of {steps} steps, "
              + (f"fell: {out['reason']}" if out["fell"] else "did not fall"))
        if out.get("mean_step_velocity") is not None:
            print(f"mean step velocity {out['mean_step_velocity']:.4f} m/s, step length "
                  f"{out['mean_step_length']:.4f} m, period {out['mean_step_period']:.4f} s")
    return 0
