"""Command-line handlers of the n-DOF analyses (``--model three-link|five-link``): ``floquet``, ``roa`` and ``study
terrain`` for a gait of those models (docs/models-robustness.md). :mod:`explorer.analysis.cli` hands a command to
these when its ``--model`` is not the two-link's.
"""

from __future__ import annotations

import argparse

from ..cli_support import UsageError, roa_summary
from ..cli_support import emit as _emit
from ..gait import GaitError
from ..model_gait import MODEL_GAIT_MODELS, ModelGait, builtin_model_gaits, load_model_gait

__all__ = ["MODEL_CHOICES", "model_gait_argument", "model_gaits_argument", "model_floquet_command",
           "model_roa_command", "model_terrain_command", "model_compare_command"]

MODEL_CHOICES = ("two-link", *MODEL_GAIT_MODELS)


def model_gait_argument(text: str, model: str) -> ModelGait:
    """One n-DOF gait: a built-in name of ``model`` or a gait file (of that model)."""
    if not text.strip():
        raise UsageError(f"--gait needs a gait file or the name of a built-in {model} gait "
                         f"({', '.join(builtin_model_gaits(model))})")
    try:
        g = load_model_gait(text, model)
    except GaitError as exc:
        raise UsageError(str(exc)) from None
    if g.model != model:
        raise UsageError(f"--gait {text}: a {g.model} gait, not a {model} one; give --model {g.model}")
    return g


def model_gaits_argument(text: str | None, model: str) -> list[ModelGait]:
    """A comma list of n-DOF gaits (default: every built-in gait of ``model``)."""
    names = [s.strip() for s in text.split(",") if s.strip()] if text is not None else builtin_model_gaits(model)
    if not names:
        raise UsageError("--gaits needs at least one gait (a gait file or a built-in name)")
    return [model_gait_argument(n, model) for n in names]


def model_floquet_command(args: argparse.Namespace) -> int:
    from .model_robustness import floquet_row

    g = model_gait_argument(args.gait, args.model)
    row = floquet_row(g)
    mult = ", ".join(f"{v:.6f}" for v in row["multipliers_abs"])
    _emit(args, row, f"{g.model} {g.name}: {row['verdict']} (largest |multiplier| {row['spectral_radius']:.6f})\n"
          f"|multipliers|: {mult}\nzero-dynamics multiplier (closed form): {row['zero_dynamics_multiplier']:.6f}\n"
          f"closed-loop fixed point vs optimiser's post-impact state: {row['offset']:.3e}")
    return 0 if row["stable"] else 1


def model_roa_command(args: argparse.Namespace) -> int:
    from ..model_walk import ModelWalkError
    from .model_region import model_region_of_attraction
    from .model_zero_dynamics import ModelZeroDynamicsError

    g = model_gait_argument(args.gait, args.model)
    try:
        res = model_region_of_attraction(g, float(args.phase), range_=args.range, intervals=args.intervals,
                                         method=args.method)
    except (ModelWalkError, ModelZeroDynamicsError) as exc:
        raise UsageError(f"{g.model} {g.name}: {exc}") from None
    if args.plot:
        from .model_figures import plot_model_roa

        plot_model_roa([res], args.plot)
    _emit(args, res.to_json(), roa_summary(f"{g.model} {g.name}", args, res))
    return 0


def model_terrain_command(args: argparse.Namespace, sigmas: list[float]) -> int:
    from .model_terrain import model_terrain_study

    gaits = model_gaits_argument(args.gaits, args.model)
    res = model_terrain_study(gaits, sigmas_cm=sigmas, trials=args.terrains, steps=args.steps, seed=args.seed,
                              rtol=args.rtol)
    skipped = [f"{k['gait']}: not studied, it has no closed-loop limit cycle ({k['reason']})" for k in res["skipped"]]
    if not res["rows"]:
        _emit(args, res, "\n".join(skipped))
        return 1  # nothing to study: the computation failed for every gait
    if args.plot:
        from .model_figures import plot_model_terrain

        plot_model_terrain(res, args.plot)
    lines = [f"{r['gait']} sigma {r['sigma_cm']:.2f} cm: mean {r['mean_steps']:.1f} +- {r['std_steps']:.1f} steps, "
             f"{r['completed']}/{r['trials']} completed" for r in res["rows"]]
    _emit(args, res, "\n".join(lines + skipped))
    return 0


def model_compare_command(args: argparse.Namespace) -> int:
    from .model_compare import compare_model_gaits, compare_table

    gaits = model_gaits_argument(args.gaits, args.model)
    res = compare_model_gaits(gaits, trials=args.terrains, steps=args.steps, seed=args.seed)
    _emit(args, res, compare_table(res))
    return 0
