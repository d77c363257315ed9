"""Study cost: the measured per-step cost of the terrain study (walk_many) and the projected full-size time.

    python benchmarks/studies.py [--terrains 20] [--steps 500]

Runs the terrain study on the built-in gaits at the lowest and highest noise level with a reduced size,
measures seconds per simulated step (wall clock, all threads), and projects the full study (4 gaits x 8
levels x 200 terrains x up to 5000 steps) two ways: the worst case (no trial falls) and with the fall rates
seen here (a lower estimate: falls at 5000 steps are rarer than the reduced budget shows). Also times one
correlation gait (K = 20 instants, 20 RoA intervals) and projects the default grid (4764 gaits).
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrains", type=int, default=20)
    ap.add_argument("--steps", type=int, default=500)
    a = ap.parse_args()
    gaits = [load_gait(n) for n in builtin_gaits()]
    terrain_study(gaits[:1], sigmas_cm=[0.2], trials=2, steps=5)  # compile / cache load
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
