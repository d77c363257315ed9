"""The built-in gaits, shipped as package data in ``explorer/gaits`` (``python -m explorer.builtin``).

Why 0.50 m/s and not the published 0.75 m/s: under the constraints of Table II (the ``spec``
preset) no gait exists at 0.75 m/s. Evidence, from :func:`explorer.optimize.optimize_gait`:

- every initial guess ends in IPOPT's ``Infeasible_Problem_Detected`` at 0.52 m/s and above
  (free step length), the smallest constraint violation growing with speed;
- the feasibility objective ``min-peak-torque`` (the smallest torque bound for which all other
  constraints admit a gait) rises from about 16 N m at 0.50 m/s to about 80 N m at 0.75 m/s, and
  finds no gait at all at 0.80 m/s; the swing-foot speed limit over the last 10 % of the step and
  the torque-slew limit are active throughout;
- so 0.50 m/s is the fastest speed (on a 0.01 m/s scan) with feasible gaits, and the three
  built-in gaits are the SCOT-optimal, coupling-maximising and coupling-minimising gaits there,
  with ``D`` and ``T`` free. ``README.md`` has the table (``benchmarks/feasibility.py`` regenerates it).
"""

from __future__ import annotations

import sys
from pathlib import Path

from .gait import gait_text, parse_gait_text
from .optimize import optimize_gait

__all__ = ["BUILTIN_SPEED", "BUILTIN_OBJECTIVES", "builtin_dir", "generate", "main"]

BUILTIN_SPEED = 0.50
BUILTIN_OBJECTIVES = ("scot", "max-coupling", "min-coupling")


def builtin_dir() -> Path:
    return Path(__file__).resolve().parent / "gaits"


def generate() -> dict[str, str]:
    """File name -> text of every built-in gait, solved afresh (the SCOT gait warm-starts the others)."""
    files: dict[str, str] = {}
    base = None
    for objective in BUILTIN_OBJECTIVES:
        name = f"{objective}-{BUILTIN_SPEED:.2f}"
        result = optimize_gait(speed=BUILTIN_SPEED, objective=objective, warm_start=base, name=name)
        if not result.success or result.gait is None:
            raise RuntimeError(f"built-in gait {name} failed: {result.message}")
        if objective == "scot":
            base = result.gait
        files[f"{name}.json"] = gait_text(result.gait)
    return files


def main() -> int:
    from .files import atomic_write_text

    out = builtin_dir()
    for fname, text in generate().items():
        parse_gait_text(text, source=fname)
        atomic_write_text(out / fname, text)
        print(f"wrote gaits/{fname}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
