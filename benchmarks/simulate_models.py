"""Microseconds per closed-loop walking step: two-link (explorer.simulate, the two-link walker), three-link and
five-link (explorer.model_walk, the n-DOF walker), each against solve_ivp on the same generated NumPy right-hand side.

Gaits: two-link the built-in ``scot-0.40``; three-link and five-link the built-in ``scot-0.70`` and ``scot-0.50``
(or ``--three-link NAME|FILE``, ``--five-link NAME|FILE``, or ``symmetric``: the designed gait of explorer.model_hzd).
Compiled: ``walk(gait, S)`` at rtol 1e-8, atol 1e-10, CPU time (``time.process_time``) over ``S`` steps in one call,
minimum over repeats (the machine is shared: the minimum is the figure). Baseline: the NumPy reference
(explorer.model_reference for three- and five-link, the two-link benchmark's for two-link) by ``solve_ivp`` (RK45,
rtol 1e-8, atol 1e-10) with the heel strike as a terminal event, then the impact map: CPU time of a few steps.
Targets (issue 16): three-link <= 40 us, five-link <= 150 us per step, >= 1000x solve_ivp. Quote ``uptime``.

The n-DOF walks take the exact output dynamics (the accelerations from the unactuated row alone,
``ModelWalkProblem.exact``); the general closed loop (Cholesky of M, the m x m decoupling solve) on the same walk
is timed beside it, alternated with it in the same process, with the nanoseconds per right-hand-side evaluation
of each.

Usage: ``python benchmarks/simulate_models.py [--quick] [--three-link NAME|FILE] [--five-link NAME|FILE]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from explorer.model_gait import load_model_gait  # noqa: E402
from explorer.model_hzd import symmetric_gait  # noqa: E402
from explorer.model_reference import reference_walk  # noqa: E402
from explorer.model_walk import ModelWalkOptions, ModelWalkProblem, walk  # noqa: E402

OPTIONS = ModelWalkOptions(rtol=1e-8, atol=1e-10)


def _cpu(fn: Any, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def two_link(steps: int, repeats: int) -> tuple[float, float]:
    from explorer.gait import load_gait
    from explorer.simulate import WalkOptions, limit_cycle
    from explorer.simulate import walk as walk2

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from simulate import baseline_step  # type: ignore[import-not-found]

    g = load_gait("scot-0.40")
    o = WalkOptions(rtol=1e-8, atol=1e-10)
    walk2(g, 2, options=o)
    comp = _cpu(lambda: walk2(g, steps, options=o), repeats) / steps
    x_star = limit_cycle(g).fixed_point
    base = _cpu(lambda: baseline_step(g, x_star), 1)
    return comp, base


def model(gait: Any, steps: int, repeats: int, ref_steps: int) -> tuple[float, float, int, float]:
    """``(exact us/step, solve_ivp us/step, evaluations per step, general us/step)``."""
    exact = ModelWalkProblem.build(gait, OPTIONS)
    general = dataclasses.replace(exact, exact=False)
    for pr in (exact, general):
        w = walk(gait, 2, problem=pr)
        if not w.ok:
            raise SystemExit(f"{gait.name}: {w.reason}")
    w = walk(gait, steps, problem=exact)
    best = {True: float("inf"), False: float("inf")}
    for _ in range(repeats):  # alternated: the load moves both alike
        for pr in (exact, general):
            best[pr.exact] = min(best[pr.exact], _cpu(lambda pr=pr: walk(gait, steps, problem=pr), 1))
    base = _cpu(lambda: reference_walk(gait, ref_steps, OPTIONS, rtol=1e-8, atol=1e-10, method="RK45"), 1) / ref_steps
    return best[True] / steps, base, w.nfev // steps, best[False] / steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--three-link", default="scot-0.70")
    ap.add_argument("--five-link", default="scot-0.50")
    a = ap.parse_args()
    steps, repeats, ref_steps = (20, 2, 1) if a.quick else (200, 5, 3)
    print(f"load: {os.getloadavg()}")
    rows = []
    try:
        c2, b2 = two_link(steps, repeats)
        rows.append(("two-link scot-0.40", c2, b2, None, None))
    except Exception as exc:  # noqa: BLE001 - the two-link figure is context, not the point
        print(f"two-link: skipped ({exc})")
    g3 = symmetric_gait("three-link") if a.three_link == "symmetric" else load_model_gait(a.three_link, "three-link")
    rows.append((f"three-link {g3.name}", *model(g3, steps, repeats, ref_steps)))
    g5 = symmetric_gait("five-link") if a.five_link == "symmetric" else load_model_gait(a.five_link, "five-link")
    rows.append((f"five-link {g5.name}", *model(g5, steps, repeats, ref_steps)))
    print(f"{'gait':24s} {'compiled us/step':>17s} {'solve_ivp us/step':>18s} {'ratio':>7s} {'rhs/step':>9s} "
          f"{'ns/rhs':>7s} {'general us/step':>16s} {'ns/rhs':>7s}")
    for name, c, b, nf, cg in rows:
        per = f"{c / nf * 1e9:7.0f}" if nf else f"{'':7s}"
        gen = f"{cg * 1e6:16.1f} {cg / nf * 1e9:7.0f}" if cg is not None and nf else ""
        print(f"{name:24s} {c * 1e6:17.1f} {b * 1e6:18.0f} {b / c:7.0f} {nf if nf is not None else '':>9} {per} {gen}")
    print(f"load: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
