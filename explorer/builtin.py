"""The built-in gaits, shipped as package data in ``explorer/gaits`` (``python -m explorer.builtin``).

Why 0.40 m/s and not the published 0.75 m/s: under the constraints of Table II (the ``spec``
preset) no gait exists at 0.75 m/s (``docs/feasibility.md``; the smallest peak torque admitting a
gait there is about 63 N m, against the 15 N m of Table II). The model walks under Table II from
0.25 m/s (the lowest speed with ``D >= 0.30 m`` and ``T <= 1.20 s``) to about 0.52 m/s; the paper
compares its gaits at the mid-point of its speed range, so these are compared at the mid-point of
the feasible range, 0.40 m/s.

The three gaits are the SCOT-optimal, coupling-maximising and coupling-minimising gaits there, with
``D`` and ``T`` free, **HZD-consistent** (:mod:`explorer.optimize.hzd`: the virtual constraint is solved
with the trajectory, so the closed loop walks the optimiser's gait). Each is warm-started from the
solution of the same objective without the virtual constraint, whose fitted constraint the closed
loop would not walk exactly.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from .gait import Gait, gait_text, parse_gait_text
from .optimize import optimize_gait

__all__ = ["BUILTIN_SPEED", "BUILTIN_OBJECTIVES", "PUBLISHED_075", "NOT_STATED", "builtin_dir", "generate",
           "relaxed_table", "main"]

BUILTIN_SPEED = 0.40
BUILTIN_OBJECTIVES = ("scot", "max-coupling", "min-coupling")
NOT_STATED = "not stated here"
# The published gaits at 0.75 m/s, as far as this repository states them: the SCOT-optimal gait's step
# length and SCOT. The paper's other values are not reproduced here and are shown as "not stated here".
PUBLISHED_075: dict[str, dict[str, float]] = {"scot": {"step_length": 0.595, "scot": 0.013}}


def builtin_dir() -> Path:
    return Path(__file__).resolve().parent / "gaits"


def generate(speed: float = BUILTIN_SPEED, preset: str = "spec", hzd: bool = True) -> dict[str, str]:
    """File name -> text of every built-in gait, solved afresh: for each objective, the solution
    without the virtual constraint, then (``hzd``) the HZD-consistent solve warm-started from it.
    Another ``preset`` (a relaxed one) names its gaits after it, e.g. ``scot-0.75-relaxed-torque-65``."""
    files: dict[str, str] = {}
    for objective in BUILTIN_OBJECTIVES:
        name = f"{objective}-{speed:.2f}" + ("" if preset == "spec" else f"-{preset}")
        free = optimize_gait(speed=speed, objective=objective, preset=preset)
        if not free.success:
            raise RuntimeError(f"built-in gait {name} failed without the virtual constraint: {free.message}")
        if not hzd:
            assert free.gait is not None
            files[f"{name}.json"] = gait_text(replace(free.gait, name=name))
            continue
        result = optimize_gait(speed=speed, objective=objective, warm_start=free, name=name, preset=preset, hzd=True)
        if not result.success or result.gait is None:
            raise RuntimeError(f"built-in gait {name} failed: {result.message}")
        files[f"{name}.json"] = gait_text(result.gait)
    return files


def relaxed_table(gaits: list[Gait], preset: str) -> str:
    """Markdown table of gaits solved under ``preset`` beside the paper's Table III (0.75 m/s). Only
    published values stated in this project are filled in (:data:`PUBLISHED_075`); the title, a
    column and every gait's name carry the preset's name."""
    lines = [f"Gaits under the preset `{preset}` (a relaxed preset: not Table II) beside the published gaits "
             "at 0.75 m/s (Table III)",
             "",
             f"| gait ({preset}) | preset | D (m) | T (s) | SCOT | J_coup | HZD-consistent | fit error (rad) "
             "| published D (m) | published SCOT |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in gaits:
        objective = str(g.objective.get("name", ""))
        pub = PUBLISHED_075.get(objective, {})
        f = g.figures
        lines.append(f"| {g.name} | {g.constraints.get('preset', '?')} | {f['step_length']:.3f} | "
                     f"{f['step_period']:.3f} | {f['scot']:.4f} | {f['j_coup']:.5f} | "
                     f"{'yes' if g.solver.get('hzd_consistent') else 'no'} | {g.fit_error:.1e} | "
                     f"{pub.get('step_length', NOT_STATED)} | {pub.get('scot', NOT_STATED)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    from .files import atomic_write_text
    from .optimize import LIMITS

    ap = argparse.ArgumentParser(prog="python -m explorer.builtin", description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=BUILTIN_SPEED, help=f"m/s (default {BUILTIN_SPEED})")
    ap.add_argument("--preset", default="spec", help="constraint preset (default spec); a relaxed one, e.g. "
                    "relaxed-torque-65, names its gaits after it")
    ap.add_argument("--free", action="store_true", help="without the virtual constraint in the NLP (the closed "
                    "loop then walks a gait near, not on, the optimiser's); not for the shipped gaits")
    ap.add_argument("--out", type=Path, help="directory to write to (default: the package's built-in gaits; only "
                    "the spec preset at the built-in speed may be written there)")
    args = ap.parse_args(argv)
    if args.preset not in LIMITS:
        ap.error(f"unknown preset {args.preset!r} (known: {', '.join(LIMITS)})")
    shipped = args.preset == "spec" and args.speed == BUILTIN_SPEED and not args.free
    if args.out is None and not shipped:
        ap.error("other speeds or presets are not built-in gaits: give --out DIR")
    out = builtin_dir() if args.out is None else args.out
    how = "without the virtual constraint in the NLP" if args.free else \
        "each without, then with the virtual constraint in the NLP"
    print(f"solving the {', '.join(BUILTIN_OBJECTIVES)} gaits at {args.speed:g} m/s under {args.preset} ({how}; "
          "a few minutes)...", file=sys.stderr, flush=True)
    gaits = []
    for fname, text in generate(args.speed, args.preset, hzd=not args.free).items():
        gaits.append(parse_gait_text(text, source=fname))
        atomic_write_text(out / fname, text)
        print(f"wrote {out / fname}", file=sys.stderr)
    if args.preset != "spec":
        print(relaxed_table(gaits, args.preset))
    return 0


if __name__ == "__main__":
    sys.exit(main())
