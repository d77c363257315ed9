"""Resource limits of a single walk, checked before any work (no compiled kernel is loaded to check them).

:func:`explorer.simulate.walk` keeps every step: its record (18 floats) and a ``StepRecord``, about
1 kB a step in all, and with the dense trajectory room for 400 integration nodes of 13 floats a
step (42 kB). :data:`MAX_WALK_STEPS` and :data:`MAX_DENSE_STEPS` keep one walk below ~100 MB, so
that ``simulate --steps 1000000000`` is refused with the memory it would need instead of failing
after trying to allocate it.
"""

from __future__ import annotations

__all__ = ["MAX_DENSE_STEPS", "MAX_WALK_STEPS", "walk_steps_problem"]

MAX_WALK_STEPS = 100_000
MAX_DENSE_STEPS = 2_000
STEP_BYTES = 1_000
DENSE_STEP_BYTES = 400 * 13 * 8


def walk_steps_problem(steps: int, dense: bool = False) -> str | None:
    """Why a walk of ``steps`` steps cannot be kept in memory (the memory it needs and the limit), or ``None``."""
    limit = MAX_DENSE_STEPS if dense else MAX_WALK_STEPS
    if steps <= limit:
        return None
    need = steps * (STEP_BYTES + (DENSE_STEP_BYTES if dense else 0))
    return (f"{steps:,} steps: a walk keeps every step in memory (about {need / 2**30:,.1f} GiB for this one); "
            f"the limit is {limit:,} steps" + (" with the dense trajectory" if dense else ""))
