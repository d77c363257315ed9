"""RoA benchmark: one phase, 101 offsets, fast path (hybrid zero dynamics) vs brute force (compiled walker).

    python benchmarks/roa.py [--gait scot-0.40] [--phase 40] [--brute-intervals 100]

Prints both times, the compile/setup cost separately, and the largest boundary difference (the target: the
fast path under 2 s). ``--brute-intervals`` below 100 runs the brute force on a coarser grid (its offsets
are a subset of the fast path's when 100 is a multiple of it) to save time on a busy machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.analysis.roa import TOLERANCE, region_of_attraction, roa_context
from explorer.gait import load_gait


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", default="scot-0.40")
    ap.add_argument("--phase", type=float, default=40.0)
    ap.add_argument("--brute-intervals", type=int, default=100)
    a = ap.parse_args()
    g = load_gait(a.gait)
    t = time.perf_counter()
    ctx = roa_context(g)
    _ = ctx.zd
    region_of_attraction(g, a.phase, intervals=2, context=ctx)  # compile
    region_of_attraction(g, a.phase, intervals=2, context=ctx, method="brute")
    print(f"setup (limit cycle, zero-dynamics tables, numba compile or cache load): {time.perf_counter() - t:.2f} s")
    f = region_of_attraction(g, a.phase, intervals=100, context=ctx)
    print(f"fast path : 101 offsets, {f.evaluations} starts, {f.seconds:.3f} s (target < 2 s: "
          f"{'met' if f.seconds < 2 else 'NOT met'})")
    b = region_of_attraction(g, a.phase, intervals=a.brute_intervals, context=ctx, method="brute", progress=True)
    print(f"brute     : {a.brute_intervals + 1} offsets, {b.evaluations} starts, {b.seconds:.1f} s")
    step = 100 // a.brute_intervals if 100 % a.brute_intervals == 0 else None
    if step is None:
        print("brute-force grid is not a subset of the fast grid: no agreement figure")
        return
    lo = np.nanmax(np.abs(f.lower[::step] - b.lower))
    hi = np.nanmax(np.abs(f.upper[::step] - b.upper))
    print(f"agreement : max |lower diff| {lo:.2e}, max |upper diff| {hi:.2e} rad/s (bisection tolerance {TOLERANCE})")
    print(f"tightest bound: fast {f.tightest_bound:+.5f}, brute {b.tightest_bound:+.5f}; ratio of times "
          f"{b.seconds / f.seconds * (101 / (a.brute_intervals + 1)):.0f}x per offset")


if __name__ == "__main__":
    main()
