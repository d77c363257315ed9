"""Study cost: the measured per-step cost of the terrain study (walk_many) and the full-size terrain study.

    python benchmarks/studies.py [--terrains 20] [--steps 500]      # reduced size, projected (about a minute)
    python benchmarks/studies.py --full                              # the full terrain study, measured

Reduced: runs the terrain study on the built-in gaits at the lowest and highest noise level, measures seconds
per simulated step (wall clock, all threads), and projects the full study (4 gaits x 8 levels x 200 terrains x
up to 5000 steps) two ways: the worst case (no trial falls) and with the fall rates seen here (a lower estimate:
falls at 5000 steps are rarer than the reduced budget shows). ``--full`` runs the full study itself on the three
built-in gaits (8 levels x 200 terrains x up to 5000 steps, study tolerance rtol 1e-8), after the compiled kernels
are loaded, and prints its wall time, the steps walked, and the same study scaled to four gaits (by the mean cost
per gait). The baseline in the same process: one trial with the solve_ivp reference step (DOP853, rtol 1e-8) on the
same terrain, projected to the full study's step count. Also times one correlation gait (K = 20 instants, 20 RoA
intervals) and projects the default grid's feasible gaits.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.analysis.correlation import gait_correlation
from explorer.analysis.terrain import terrain_study
from explorer.gait import builtin_gaits, load_gait


def baseline_per_step(gait, steps: int = 20) -> float:  # type: ignore[no-untyped-def]
    """Seconds per step of the solve_ivp reference (DOP853, rtol 1e-8, atol 1e-10) walking ``gait`` on a seeded
    0.06 cm terrain (the baseline the issue measures the compiled walker against)."""
    from explorer.hybrid import reference_step
    from explorer.hzd import HZDController
    from explorer.simulate import limit_cycle, terrain_heights

    model = gait.numeric_model
    ctl = HZDController(model, gait.p, gait.constraint)
    x = limit_cycle(gait).fixed_point
    t = time.perf_counter()
    for h in terrain_heights(steps, 0.0006, 0):
        r = reference_step(model, gait.p, x, controller=ctl, rtol=1e-8, atol=1e-10, step_height=float(h))
        x = r.impact.x_plus
    return (time.perf_counter() - t) / steps


def full(gaits) -> None:  # type: ignore[no-untyped-def]
    t = time.perf_counter()
    r = terrain_study(gaits, trials=200, steps=5000, seed=0, progress=True)
    wall = time.perf_counter() - t
    per_gait = wall / len(gaits)
    print(f"full terrain study, {len(gaits)} built-in gaits x 8 levels x 200 terrains x up to 5000 steps "
          f"(rtol {r.rtol:g}): {wall / 60:.1f} min wall, {r.walked_steps:,} steps, "
          f"{1e6 * wall / r.walked_steps:.1f} us per step (2 threads)")
    print(f"scaled to 4 gaits: {4 * per_gait / 60:.1f} min (target 10 min: "
          f"{'met' if 4 * per_gait < 600 else 'NOT met'})")
    base = baseline_per_step(gaits[-1])
    print(f"baseline: solve_ivp DOP853 at rtol 1e-8, {1e3 * base:.1f} ms per step: the same {r.walked_steps:,} steps "
          f"would take {base * r.walked_steps / 3600:.0f} h ({base * r.walked_steps / wall:.0f}x)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrains", type=int, default=20)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--full", action="store_true", help="run the full terrain study (about 10 minutes)")
    a = ap.parse_args()
    gaits = [load_gait(n) for n in builtin_gaits()]
    terrain_study(gaits[:1], sigmas_cm=[0.2], trials=2, steps=5)  # compile / cache load
    if a.full:
        full(gaits)
        return
    t = time.perf_counter()
    r = terrain_study(gaits, sigmas_cm=[0.06, 0.20], trials=a.terrains, steps=a.steps, seed=0)
    per = r.seconds / r.walked_steps
    print(f"terrain: {r.walked_steps} steps in {r.seconds:.1f} s (incl. limit cycles): {1e3 * per:.3f} ms per step "
          f"(target ~0.02 ms: {'met' if per < 2e-5 else 'NOT met'})")
    full_worst = 4 * 8 * 200 * 5000
    verdict = "met" if full_worst * per < 600 else "NOT met"
    print(f"full terrain study, worst case (no falls, {full_worst:.2e} steps): {full_worst * per / 3600:.1f} h "
          f"(target 10 min: {verdict})")
    frac = {row.sigma_cm: row.mean_steps / a.steps for row in r.rows}
    lo, hi = min(frac), max(frac)
    mean_frac = sum(frac[s] for s in (lo, hi)) / 2
    print(f"with the completed-step fractions seen here ({lo} cm: {frac[lo]:.2f}, {hi} cm: {frac[hi]:.2f}): "
          f"about {full_worst * mean_frac * per / 3600:.1f} h")
    t = time.perf_counter()
    gait_correlation(gaits[0])
    one = time.perf_counter() - t
    print(f"correlation: {one:.2f} s per gait; default grid (4764 gaits) about {4764 * one / 60:.0f} min "
          f"(target 30 min: {'met' if 4764 * one < 1800 else 'NOT met'})")


if __name__ == "__main__":
    main()
