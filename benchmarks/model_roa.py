"""n-DOF RoA benchmark: one phase, 101 offsets, the fast path (hybrid zero dynamics) beside the brute force (compiled
walker), for the three-link and five-link SCOT built-in gaits.

    python benchmarks/model_roa.py [--phase 40] [--repeat 5] [--brute-columns 3]

Prints per model: the zero-dynamics tables' build (once per gait, reused across phases), the fast path's CPU time
per phase (best of ``--repeat``; target <= 50 ms), the brute force's CPU time on ``--brute-columns`` offsets spread
over the same range (the whole phase would take 101 / columns times as long; 0 to skip) with the ratio per
column, and the largest boundary difference on those columns. CPU time (``time.process_time``) so that the
figures hold on a shared machine; the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.analysis.model_region import model_region_of_attraction
from explorer.analysis.model_zero_dynamics import model_zero_dynamics
from explorer.model_gait import load_model_gait
from explorer.model_roa import dtheta_bounds, roa_setup

GAITS = (("three-link", "scot-0.70"), ("five-link", "scot-0.50"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--phase", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--brute-columns", type=int, default=3)
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (1 min)")
    for model, name in GAITS:
        g = load_model_gait(name, model)
        t = time.process_time()
        zd = model_zero_dynamics(g)
        t_tab = time.process_time() - t
        model_region_of_attraction(g, a.phase, zd=zd)  # compile or cache load
        best = float("inf")
        for _ in range(a.repeat):
            t = time.process_time()
            fast = model_region_of_attraction(g, a.phase, zd=zd)
            best = min(best, time.process_time() - t)
        print(f"{model} {name} at {a.phase:g} %: tables {t_tab * 1e3:.1f} ms CPU ({len(zd.theta)} points); fast "
              f"{best * 1e3:.1f} ms CPU per phase of {len(fast.dtheta_offsets)} offsets (target <= 50 ms)")
        if a.brute_columns <= 0:
            continue
        setup = roa_setup(g, a.phase / 100.0)
        idx = np.linspace(0, len(fast.dtheta_offsets) - 1, a.brute_columns).round().astype(int)
        counter = [0]
        t = time.process_time()
        bounds = [dtheta_bounds(setup, float(fast.dtheta_offsets[k]), counter=counter) for k in idx]
        t_brute = time.process_time() - t
        per_col_fast = best / len(fast.dtheta_offsets)
        per_col_brute = t_brute / len(idx)
        diff = max((abs(b[0] - fast.lower[k]) for b, k in zip(bounds, idx) if np.isfinite(b[0])), default=0.0)
        diff = max([diff] + [abs(b[1] - fast.upper[k]) for b, k in zip(bounds, idx) if np.isfinite(b[1])])
        empty_same = all(np.isnan(b[0]) == np.isnan(fast.lower[k]) for b, k in zip(bounds, idx))
        print(f"  brute force: {t_brute:.2f} s CPU for {len(idx)} columns ({counter[0]} walks), so about "
              f"{per_col_brute * len(fast.dtheta_offsets):.0f} s for the phase; per column brute / fast = "
              f"{per_col_brute / per_col_fast:.0f}x; largest boundary difference {diff:.2e} rad/s; "
              f"same empty columns: {empty_same}")


if __name__ == "__main__":
    main()
