"""The built-in gaits of the n-DOF models, shipped in ``explorer/gaits/<model>/``
(``python -m explorer.builtin_models [--model three-link|five-link]``).

For each model, at :data:`BUILTIN_MODEL_SPEEDS` (inside the speed range its ``spec`` preset admits,
found by a sweep: docs/methods.md#gait-optimisation-of-the-n-dof-models), the SCOT-optimal,
coupling-maximising and coupling-minimising gaits, ``D`` and ``T`` free, HZD-consistent (the virtual
constraints of degree :data:`explorer.optimize.ndof_nlp.NDOF_HZD_DEGREE` solved with the trajectory).
The SCOT gait is solved from the heuristic guesses, the coupling gaits are warm-started from it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .model_gait import MODEL_GAIT_MODELS, ModelGait, model_gait_text

__all__ = ["BUILTIN_MODEL_SPEEDS", "BUILTIN_MODEL_OBJECTIVES", "model_builtin_dir", "generate_model", "main"]

BUILTIN_MODEL_SPEEDS = {"three-link": 0.70, "five-link": 0.50}
BUILTIN_MODEL_OBJECTIVES = ("scot", "max-coupling", "min-coupling")


def model_builtin_dir(model: str) -> Path:
    return Path(__file__).resolve().parent / "gaits" / model


def generate_model(model: str, speed: float | None = None) -> dict[str, ModelGait]:
    """File name -> gait of every built-in gait of ``model``, solved afresh (``RuntimeError`` if one fails)."""
    from .optimize.ndof_driver import optimize_model_gait

    v = BUILTIN_MODEL_SPEEDS[model] if speed is None else speed
    out: dict[str, ModelGait] = {}
    warm: ModelGait | None = None
    for objective in BUILTIN_MODEL_OBJECTIVES:
        name = f"{objective}-{v:.2f}"
        r = optimize_model_gait(model, v, objective, warm_start=warm, name=name)
        if not r.success or r.gait is None:
            raise RuntimeError(f"built-in gait {model}/{name} failed: {r.message}")
        out[f"{name}.json"] = r.gait
        warm = warm or r.gait
    return out


def main(argv: list[str] | None = None) -> int:
    import argparse

    from .files import atomic_write_text

    ap = argparse.ArgumentParser(prog="python -m explorer.builtin_models", description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", choices=MODEL_GAIT_MODELS,
                    help="a model (repeatable; default: every n-DOF model)")
    args = ap.parse_args(argv)
    for model in args.model or MODEL_GAIT_MODELS:
        print(f"solving the {', '.join(BUILTIN_MODEL_OBJECTIVES)} gaits of {model} at "
              f"{BUILTIN_MODEL_SPEEDS[model]:g} m/s...", file=sys.stderr, flush=True)
        folder = model_builtin_dir(model)
        folder.mkdir(exist_ok=True)
        for fname, gait in generate_model(model).items():
            atomic_write_text(folder / fname, model_gait_text(gait))
            print(f"wrote {folder / fname}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
