"""The default grid (docs/methods.md#gait-optimisation: 4,764 points), SCOT objective, speed screen, 2 workers.

Project: ``run_grid`` with the speed screen (one relaxed min-peak-torque problem per speed, D free,
cold and by continuation from both ends; the points of the speeds it rules out stored without a
per-point solve), then the other points solved as ``study grid`` does (per-point feasibility
screen, warm starts from solved neighbours). Prints the wall time, the counts by outcome, the
per-gait time distribution, and the load average (the 2 cores are shared with other work).

Baseline, the per-point-only run (``--no-speed-screen``), projected rather than run (it takes hours):
``--baseline-sample N`` ruled-out points drawn with a fixed seed are solved as the grid solves them
without the speed screen (per-point feasibility screen, no warm start: an upper bound), and their
mean time times the number of ruled-out points, over 2 workers, is added to the measured time of
the per-point phase. Those solves also check the screen's verdict (each must fail).

Evidence (``--verify N``): N more ruled-out points, seeded, solved in full (the SCOT problem from
every initial guess, no screen of any kind); each must be infeasible.

Target (issue 4): the default grid in 15 minutes.

``--compare LO:HI`` (e.g. ``0.51:0.52``): instead, the sub-grid solved twice in this process's pool,
side by side: the baseline per-point solve (the feasibility screen's NLP without IPOPT's
``expect_infeasible_problem`` heuristic) and the project's (with it). Prints both wall times and
their ratio, the time by outcome (solved; ruled out by a peak torque above the limit; no gait at any
torque), and checks that the same points solve to the same SCOT (1e-6 relative).

Usage: ``python benchmarks/grid.py [--store FILE] [--workers 2] [--baseline-sample 20] [--verify 5]
[--seed 0] [--speed-range 0.5:1.0] [--compare LO:HI]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.gait import parse_gait_text  # noqa: E402
from explorer.optimize import OptimizeResult, optimize_gait  # noqa: E402
from explorer.study import SCREEN_STATUS, GridSpec, GridTask, ResultStore, default_solve, make_backend, run_grid  # noqa: E402
from explorer.study.screen import default_speed_screen  # noqa: E402
from explorer.study.store import GridRecord  # noqa: E402

INFEASIBLE = ("screened-infeasible", "Infeasible_Problem_Detected")  # the per-point solver's infeasibility verdicts


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} (2 cores, shared with other work)"


def _quantiles(xs: list[float]) -> str:
    if not xs:
        return "-"
    q = np.percentile(xs, [10, 50, 90])
    return f"p10 {q[0]:.2f} s, median {q[1]:.2f} s, p90 {q[2]:.2f} s, max {max(xs):.2f} s"


def baseline_solve(task: GridTask) -> OptimizeResult:
    """The per-point solve before the screen's heuristic (the grid's default solve otherwise)."""
    warm = None if task.warm_start is None else parse_gait_text(task.warm_start, source="warm start")
    return optimize_gait(speed=task.speed, step_length=task.step_length, objective=task.objective,
                         params=dict(task.params), warm_start=warm, preset=task.preset, screen=True, hzd=task.hzd,
                         screen_expect_infeasible=False)


def _classes(rows: list[GridRecord]) -> dict[str, list[GridRecord]]:
    out: dict[str, list[GridRecord]] = {"solved": [], "peak above the limit": [], "no gait at any torque": [],
                                        "other": []}
    for r in rows:
        msg = r.result.message
        key = ("solved" if r.ok else "no gait at any torque" if "even without a torque limit" in msg
               else "peak above the limit" if "smallest peak torque found" in msg else "other")
        out[key].append(r)
    return out


def compare(lo: float, hi: float, workers: int) -> int:
    """The sub-grid with the baseline and the project's per-point solve, side by side."""
    grid = GridSpec(v_min=lo, v_max=hi)
    print(f"Sub-grid {lo}:{hi} m/s x 0.30:0.95 m, {len(grid)} points, SCOT, speed screen on, {workers} workers")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, solve in (("baseline", baseline_solve), ("project", default_solve)):
            print(f"  {name}: {_load()}")
            with ResultStore.open(Path(tmp) / f"{name}.db") as store:
                t0 = time.perf_counter()
                report = run_grid(grid, store, objective="scot", solve=solve, screen=default_speed_screen,
                                  backend=make_backend(workers=workers), progress=False)
                results[name] = (time.perf_counter() - t0, report, store.results(report.key))
    print()
    for name, (wall, report, rows) in results.items():
        print(f"{name:>9}: {wall:.0f} s wall ({report.solved} solved, {report.failed} failed)")
        for cls, group in _classes(rows).items():
            if group:
                t = [r.result.solve_time_s for r in group if math.isfinite(r.result.solve_time_s)]
                it = [r.result.iterations for r in group if r.result.iterations is not None]
                print(f"    {cls:>22}: {len(group):3d} points, IPOPT {sum(t):7.1f} s in all, mean "
                      f"{statistics.fmean(t):.2f} s, mean {statistics.fmean(it):.0f} iterations" if t and it
                      else f"    {cls:>22}: {len(group)}")
    (w0, _r0, rows0), (w1, _r1, rows1) = results["baseline"], results["project"]
    print(f"\nratio baseline / project: {w0 / w1:.2f}x ({w0:.0f} s against {w1:.0f} s)")
    ok0 = {(r.iv, r.iD): r.result.scot for r in rows0 if r.ok}
    ok1 = {(r.iv, r.iD): r.result.scot for r in rows1 if r.ok}
    same = set(ok0) == set(ok1)
    worst = max((abs(ok0[k] - ok1[k]) / abs(ok0[k]) for k in ok0.keys() & ok1.keys()), default=0.0)
    print(f"same points solved: {same} ({len(ok0)} and {len(ok1)}); largest relative SCOT difference {worst:.1e}"
          + ("" if same else f"; only baseline: {sorted(set(ok0) - set(ok1))}, only project: "
             f"{sorted(set(ok1) - set(ok0))}"))
    return 0 if same and worst <= 1e-6 else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, help="result store (default: a new temporary file)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline-sample", type=int, default=20)
    ap.add_argument("--verify", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed-range", default="0.5:1.0")
    ap.add_argument("--compare", metavar="LO:HI", help="the sub-grid with the baseline and the project side by side")
    args = ap.parse_args()
    if args.compare:
        c_lo, c_hi = (float(x) for x in args.compare.split(":"))
        return compare(c_lo, c_hi, args.workers)
    lo, hi = (float(x) for x in args.speed_range.split(":"))
    grid = GridSpec(v_min=lo, v_max=hi)
    tmp = None
    if args.store is None:
        tmp = tempfile.TemporaryDirectory()
        args.store = Path(tmp.name) / "grid.db"
    print(f"Grid {lo}:{hi} m/s x 0.30:0.95 m, {len(grid)} points, SCOT, speed screen on, {args.workers} workers")
    print(f"  at start: {_load()}")
    with ResultStore.open(args.store) as store:
        t0 = time.perf_counter()
        report = run_grid(grid, store, objective="scot", backend=make_backend(workers=args.workers), progress=True)
        wall = time.perf_counter() - t0
        rows = store.results(report.key)
    print(f"  at end:   {_load()}")
    if report.run_solved + report.run_failed + report.run_screened < len(grid):
        print(f"  note: {len(grid) - report.run_solved - report.run_failed - report.run_screened} points were "
              "already in the store; the times below are this run's")
    print(f"\nWall time {wall / 60:.1f} min ({wall:.0f} s): speed screen {report.screen_elapsed_s:.0f} s "
          f"({report.screen_passes_run} passes, {report.screen_solves_run} IPOPT solves, "
          f"{report.speeds_screened_out} of {report.speeds} speeds ruled out), per-point phase "
          f"{wall - report.screen_elapsed_s:.0f} s")
    ok = [r for r in rows if r.ok]
    screened = [r for r in rows if r.result.status == SCREEN_STATUS]
    infeasible = [r for r in rows if not r.ok and r.result.status in INFEASIBLE]
    failed = [r for r in rows if not r.ok and r.result.status != SCREEN_STATUS and r.result.status not in INFEASIBLE]
    print(f"  ruled out by the speed screen: {len(screened)}")
    print(f"  solved, feasible (gaits):      {len(ok)}")
    print(f"  solved, infeasible:            {len(infeasible)} (per-point screen or IPOPT's infeasibility verdict)")
    print(f"  failed otherwise:              {len(failed)}"
          + (f" ({', '.join(sorted({r.result.status for r in failed}))})" if failed else ""))
    passing = [v for v in report.verdicts if not v.screened_out]
    if passing:
        print("  speeds solved point by point: " + ", ".join(
            f"{v.speed:g} ({v.min_peak_torque:.1f} N m)" if v.min_peak_torque is not None else f"{v.speed:g} (?)"
            for v in passing))
    print("\nPer-gait IPOPT time (stored solve_time_s; the per-point screen included):")
    for name, group in (("feasible", ok), ("infeasible", infeasible), ("failed", failed)):
        times = [r.result.solve_time_s for r in group if math.isfinite(r.result.solve_time_s)]
        if times:
            print(f"  {name:>10}: {len(times):4d} points, {_quantiles(times)}")
    per_point_wall = wall - report.screen_elapsed_s
    n_solved = len(ok) + len(infeasible) + len(failed)
    if n_solved:
        print(f"  per-point phase: {per_point_wall * args.workers / n_solved:.2f} s per point of wall time x workers")
    rng = np.random.default_rng(args.seed)
    picks = [screened[i] for i in rng.choice(len(screened), size=min(len(screened),
                                                                       args.baseline_sample + args.verify),
                                             replace=False)] if screened else []
    base, full = picks[:args.baseline_sample], picks[args.baseline_sample:]
    if base:
        from explorer.optimize import transcription

        for objective in ("min-peak-torque", "scot"):  # the NLPs built before timing, as in a pool's worker
            transcription(objective, "spec", True)
        times, wrong = [], []
        for r in base:
            t = time.perf_counter()
            res = optimize_gait(speed=r.result.speed, step_length=r.result.step_length, objective="scot", screen=True)
            times.append(time.perf_counter() - t)
            if res.success:
                wrong.append((r.result.speed, r.result.step_length))
        mean = statistics.fmean(times)
        projected = per_point_wall + mean * len(screened) / args.workers
        print(f"\nBaseline (no speed screen), projected: {len(base)} ruled-out points solved as the grid solves them "
              f"(seed {args.seed}): {_quantiles(times)}, mean {mean:.2f} s")
        print(f"  -> the {len(screened)} ruled-out points would take {mean * len(screened) / args.workers / 60:.0f} "
              f"min on {args.workers} workers; the whole grid {projected / 60:.0f} min, against "
              f"{wall / 60:.1f} min with the speed screen ({projected / wall:.1f}x)")
        print(f"  verdicts: {len(base) - len(wrong)} of {len(base)} confirmed infeasible by the per-point solve"
              + (f"; FEASIBLE: {wrong}" if wrong else ""))
    if full:
        wrong = []
        t = time.perf_counter()
        for r in full:
            res = optimize_gait(speed=r.result.speed, step_length=r.result.step_length, objective="scot", screen=False)
            if res.success:
                wrong.append((r.result.speed, r.result.step_length))
        print(f"\nVerification: {len(full)} more ruled-out points solved in full (SCOT from every initial guess, "
              f"no screen), {time.perf_counter() - t:.0f} s: {len(full) - len(wrong)} of {len(full)} infeasible"
              + (f"; FEASIBLE: {wrong}" if wrong else ""))
        for r in full:
            print(f"  v = {r.result.speed:g} m/s, D = {r.result.step_length:g} m")
    print(f"\nTarget: the default grid in 15 min: {'met' if wall < 900 else 'NOT met'} ({wall / 60:.1f} min)")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
