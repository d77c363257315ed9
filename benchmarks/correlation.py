"""Correlation benchmark: one gait's figures as the correlation study measures them, the batched RoAs against
the per-phase path (the baseline), alternated in this process.

    python benchmarks/correlation.py [GAIT ...] [--repeat 3]

For each gait (gait files or built-in names; default: the two grid gaits of the tests and the first built-in
gait) and each path, in alternation ``--repeat`` times:

- ``rho``: :func:`explorer.analysis.correlation.gait_correlation` at K = 100 instants and 100 intervals, with
  its limit cycle and zero dynamics (a new context each run; target <= 1.5 s a gait, one core);
- ``figures``: :func:`explorer.analysis.gait_figures.gait_figures` with the study's settings (four rho
  computations, the RoA at six phases, 50 terrains of 2,000 steps): the study's work per gait.

Prints CPU seconds (this process: the numba kernels run on one thread here, ``NUMBA_NUM_THREADS`` is set
to 1 before the import) and wall seconds, the best of the repeats, the ratio per gait, whether every
figure of the two paths is identical (bitwise; NaN equal to NaN), the load average, and the projection to
the whole feasible grid (1,261 gaits) on 2 cores from the mean CPU time per gait (target 20 min).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from pathlib import Path

os.environ["NUMBA_NUM_THREADS"] = "1"
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.analysis.correlation import gait_correlation  # noqa: E402
from explorer.analysis.gait_figures import FigureSettings, gait_figures  # noqa: E402
from explorer.gait import Gait, builtin_gaits, load_gait, parse_gait_text  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = [str(ROOT / "tests" / "data" / "correlation" / n) for n in ("scot_56_32.json", "scot_81_43.json")]
STUDY_GAITS = 1261  # the feasible grid's solved gaits of both objectives and the built-in gaits


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} (2 cores, shared with other work)"


def _gait(name: str) -> Gait:
    path = Path(name)
    return parse_gait_text(path.read_text(), source=name) if path.suffix == ".json" else load_gait(name)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _identical(a: object, b: object) -> bool:
    """Equal figures (dicts compared key by key, NaN equal to NaN) or equal tuples."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(v, b[k]) for k, v in a.items())
    return a == b


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("gaits", nargs="*", help="gait files or built-in names")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    names = a.gaits or [*DEFAULT, builtin_gaits()[0]]
    settings = FigureSettings()
    print(f"at start: {_load()}")
    best_cpu = {"per-phase": 0.0, "batch": 0.0}
    all_same = True
    for name in names:
        g = _gait(name)
        gait_figures(g, FigureSettings(terrains=1, steps=10))  # compile or cache load, outside the timings
        times: dict[tuple[str, str], list[tuple[float, float]]] = {}
        out: dict[tuple[str, str], object] = {}
        for _ in range(max(1, a.repeat)):
            for method in ("per-phase", "batch"):
                c0, t0 = _cpu(), time.perf_counter()
                r = gait_correlation(g, instants=100, intervals=100, method=method)
                times.setdefault(("rho", method), []).append((_cpu() - c0, time.perf_counter() - t0))
                out[("rho", method)] = (r.rho, r.p_value, r.rho_signed, r.p_signed, r.bound.tobytes())
                c0, t0 = _cpu(), time.perf_counter()
                f = gait_figures(g, settings, method=method)
                times.setdefault(("figures", method), []).append((_cpu() - c0, time.perf_counter() - t0))
                out[("figures", method)] = {k: v for k, v in f.items() if k != "seconds"}
        print(f"\n{g.name}:")
        for what in ("rho", "figures"):
            old, new = min(times[(what, "per-phase")]), min(times[(what, "batch")])
            if what == "figures":
                best_cpu["per-phase"] += old[0]
                best_cpu["batch"] += new[0]
            same = _identical(out[(what, "per-phase")], out[(what, "batch")])
            all_same = all_same and same
            label = "rho K=100, 100 intervals" if what == "rho" else "study figures (4 rho, 6 RoA, 50 terrains)"
            print(f"  {label:>42}: per-phase {old[0]:.2f} s CPU ({old[1]:.2f} s wall), batch {new[0]:.2f} s CPU "
                  f"({new[1]:.2f} s wall): {old[0] / new[0]:.2f}x CPU; identical: {same}")
    n = len(names)
    for method, total in best_cpu.items():
        per = total / n
        print(f"\n{method:>9}: {per:.2f} CPU s a gait (mean over {n}) -> {STUDY_GAITS} gaits on 2 cores "
              f"~{per * STUDY_GAITS / 2 / 60:.1f} min (target 20 min), if the two cores are free")
    print(f"at end: {_load()}")
    return 0 if all_same else 1


if __name__ == "__main__":
    sys.exit(main())
