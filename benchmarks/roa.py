"""RoA benchmark: one phase, 101 offsets: the fast path (energy thresholds, the search compiled) against the
previous fast path (the zero dynamics step by step in the Python search, the baseline) and brute force
(compiled walker).

    python benchmarks/roa.py [--gait NAME] [--phase 40] [--repeat 5] [--brute-intervals 10]

Prints the set-up (limit cycle, zero-dynamics tables, compile or cache load) once, then the best of
``--repeat`` runs of the fast path and one run of the step-by-step path with the ratio (target: the fast
path <= 10 ms), whether their boundaries are identical, and a brute-force run on a coarser grid
(``--brute-intervals``, a divisor of 100, 0 to skip) with the largest boundary difference. Also one gait's
correlation at the paper's resolution (K = 100 instants, 100 intervals; target <= 1.5 s a gait, one core)
unless ``--no-correlation``. The default gait is the first built-in one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.analysis.correlation import gait_correlation
from explorer.analysis.roa import TOLERANCE, _search, _stepwise_oracle, region_of_attraction, roa_context
from explorer.gait import builtin_gaits, load_gait


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", default=None, help="a gait file or built-in name (default: the first built-in gait)")
    ap.add_argument("--phase", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--brute-intervals", type=int, default=10)
    ap.add_argument("--no-correlation", action="store_true")
    a = ap.parse_args()
    g = load_gait(a.gait or builtin_gaits()[0])
    t = time.perf_counter()
    ctx = roa_context(g)
    _ = ctx.fast
    region_of_attraction(g, a.phase, intervals=2, context=ctx)  # compile or cache load
    region_of_attraction(g, a.phase, intervals=2, context=ctx, method="brute")
    print(f"{g.name}, phase {a.phase:g} %")
    print(f"setup (limit cycle, zero-dynamics tables, numba compile or cache load): {time.perf_counter() - t:.2f} s")
    runs = [region_of_attraction(g, a.phase, intervals=100, context=ctx) for _ in range(max(1, a.repeat))]
    f = min(runs, key=lambda r: r.seconds)
    q2c = f.nominal_q2 + f.dq2_offsets
    dq2c = np.full(len(q2c), f.nominal_dq2)
    t = time.perf_counter()
    lo, hi, _capped, evals = _search(_stepwise_oracle(ctx, q2c, dq2c), len(q2c), -dq2c)
    ts = time.perf_counter() - t
    same = np.array_equal(lo, f.lower, equal_nan=True) and np.array_equal(hi, f.upper, equal_nan=True)
    print(f"fast path   : 101 offsets, {f.evaluations} starts, {f.seconds * 1e3:.2f} ms (best of {len(runs)}; "
          f"target <= 10 ms: {'met' if f.seconds <= 0.010 else 'NOT met'})")
    print(f"step by step: 101 offsets, {evals} starts, {ts * 1e3:.1f} ms (the previous fast path's oracle)")
    print(f"ratio       : {ts / f.seconds:.0f}x; boundaries identical: {same}")
    if a.brute_intervals > 0:
        step = 100 // a.brute_intervals
        b = region_of_attraction(g, a.phase, intervals=a.brute_intervals, context=ctx, method="brute")
        dlo = np.nanmax(np.abs(f.lower[::step] - b.lower))
        dhi = np.nanmax(np.abs(f.upper[::step] - b.upper))
        print(f"brute force : {a.brute_intervals + 1} offsets, {b.evaluations} starts, {b.seconds:.1f} s; largest "
              f"boundary difference {max(dlo, dhi):.1e} rad/s (tolerance {TOLERANCE})")
    if not a.no_correlation:
        t = time.perf_counter()
        c = gait_correlation(g, instants=100, intervals=100)
        tc = time.perf_counter() - t
        print(f"correlation : K = 100, 100 intervals, {tc:.2f} s with its limit cycle and zero dynamics (target "
              f"<= 1.5 s: {'met' if tc <= 1.5 else 'NOT met'}); rho {c.rho:+.3f} (p {c.p_value:.1e}), signed "
              f"{c.rho_signed:+.3f}")


if __name__ == "__main__":
    main()
