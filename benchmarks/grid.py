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

``--compare LO:HI`` (e.g. ``0.49:0.52``): instead, the sub-grid solved twice in this process, side by
side, each on a new pool of ``--workers``: the baseline without the interval rule
(:mod:`explorer.study.interval`: every step length solved) and the project with it (the step lengths
past two that failed the feasibility screen after a speed's last gait stored without a solve). Prints
both wall and CPU times (this process and the pool's workers) and their ratios, the time by outcome
(solved; ruled out by a peak torque above the limit; no gait at any torque; cut by the rule), and
checks that the same points solve to the same SCOT (1e-6 relative), and with ``--reference CSV`` (a
``study export``, e.g. the feasible grid's) that the project's gaits are the CSV's.

Usage: ``python benchmarks/grid.py [--store FILE] [--workers 2] [--baseline-sample 20] [--verify 5]
[--seed 0] [--speed-range 0.5:1.0] [--compare LO:HI [--reference CSV]]``
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.optimize import optimize_gait  # noqa: E402
from explorer.study import SCREEN_STATUS, GridSpec, ResultStore, make_backend, run_grid  # noqa: E402
from explorer.study.interval import INTERVAL_STATUS  # noqa: E402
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


def _classes(rows: list[GridRecord]) -> dict[str, list[GridRecord]]:
    out: dict[str, list[GridRecord]] = {"solved": [], "peak above the limit": [], "no gait at any torque": [],
                                        "cut by the interval rule": [], "other": []}
    for r in rows:
        msg = r.result.message
        key = ("solved" if r.ok else "cut by the interval rule" if r.result.status == INTERVAL_STATUS
               else "no gait at any torque" if "even without a torque limit" in msg
               else "peak above the limit" if "smallest peak torque found" in msg else "other")
        out[key].append(r)
    return out


def _cpu() -> float:
    """CPU seconds of this process and its reaped children (the pool's workers, once it has shut down)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _reference(path: Path, lo: float, hi: float) -> dict[tuple[int, int], float]:
    """The SCOT of the solved points of a ``study export`` CSV (the feasible grid's) within ``lo:hi`` m/s."""
    out = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["objective"] == "scot" and r["ok"] == "1" and lo - 1e-9 <= float(r["speed"]) <= hi + 1e-9:
                out[(int(r["iv"]), int(r["iD"]))] = float(r["scot"])
    return out


def compare(lo: float, hi: float, workers: int, reference: Path | None) -> int:
    """The sub-grid solved without and with the interval rule, side by side in this process."""
    grid = GridSpec(v_min=lo, v_max=hi)
    print(f"Sub-grid {lo}:{hi} m/s x 0.30:0.95 m, {len(grid)} points, SCOT, speed screen on, {workers} workers")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, rule in (("baseline", False), ("project", True)):
            print(f"  {name} (interval rule {'on' if rule else 'off'}): {_load()}", flush=True)
            with ResultStore.open(Path(tmp) / f"{name}.db") as store:
                t0, c0 = time.perf_counter(), _cpu()
                report = run_grid(grid, store, objective="scot", backend=make_backend(workers=workers),
                                  progress=False, interval_rule=rule)
                results[name] = (time.perf_counter() - t0, _cpu() - c0, report, store.results(report.key))
            print(f"  {name} done: {_load()}", flush=True)
    print()
    for name, (wall, cpu, report, rows) in results.items():
        print(f"{name:>9}: {wall:.0f} s wall, {cpu:.0f} CPU s ({report.solved} solved, {report.failed} failed, "
              f"{report.cut} cut by the interval rule; speed screen {report.screen_elapsed_s:.0f} s wall)")
        for cls, group in _classes(rows).items():
            if group:
                t = [r.result.solve_time_s for r in group if math.isfinite(r.result.solve_time_s)]
                it = [r.result.iterations for r in group if r.result.iterations is not None]
                print(f"    {cls:>22}: {len(group):3d} points, IPOPT {sum(t):7.1f} s in all, mean "
                      f"{statistics.fmean(t):.2f} s, mean {statistics.fmean(it):.0f} iterations" if t and it
                      else f"    {cls:>22}: {len(group)}")
    (w0, c0, _r0, rows0), (w1, c1, _r1, rows1) = results["baseline"], results["project"]
    print(f"\nratio baseline / project: {w0 / w1:.2f}x wall ({w0:.0f} s against {w1:.0f} s), {c0 / c1:.2f}x CPU "
          f"({c0:.0f} s against {c1:.0f} s)")
    ok0 = {(r.iv, r.iD): r.result.scot for r in rows0 if r.ok}
    ok1 = {(r.iv, r.iD): r.result.scot for r in rows1 if r.ok}
    good = _agree("baseline and project", ok0, ok1)
    if reference is not None:
        good = _agree(f"project and {reference.name}", _reference(reference, lo, hi), ok1) and good
    return 0 if good else 1


def _agree(what: str, a: dict[tuple[int, int], float], b: dict[tuple[int, int], float]) -> bool:
    same = set(a) == set(b)
    worst = max((abs(a[k] - b[k]) / abs(a[k]) for k in a.keys() & b.keys()), default=0.0)
    print(f"{what}: same points solved: {same} ({len(a)} and {len(b)}); largest relative SCOT difference "
          f"{worst:.1e}" + ("" if same else f"; only the first: {sorted(set(a) - set(b))}, only the second: "
                             f"{sorted(set(b) - set(a))}"))
    return same and worst <= 1e-6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, help="result store (default: a new temporary file)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline-sample", type=int, default=20)
    ap.add_argument("--verify", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed-range", default="0.5:1.0")
    ap.add_argument("--compare", metavar="LO:HI", help="the sub-grid without and with the interval rule")
    ap.add_argument("--no-interval-rule", action="store_true", help="solve every step length (no interval rule)")
    ap.add_argument("--reference", type=Path, help="with --compare: a study export CSV whose SCOT gaits must match")
    args = ap.parse_args()
    if args.compare:
        c_lo, c_hi = (float(x) for x in args.compare.split(":"))
        return compare(c_lo, c_hi, args.workers, args.reference)
    lo, hi = (float(x) for x in args.speed_range.split(":"))
    grid = GridSpec(v_min=lo, v_max=hi)
    tmp = None
    if args.store is None:
        tmp = tempfile.TemporaryDirectory()
        args.store = Path(tmp.name) / "grid.db"
    print(f"Grid {lo}:{hi} m/s x 0.30:0.95 m, {len(grid)} points, SCOT, speed screen on, {args.workers} workers")
    print(f"  at start: {_load()}")
    with ResultStore.open(args.store) as store:
        t0, c0 = time.perf_counter(), _cpu()
        report = run_grid(grid, store, objective="scot", backend=make_backend(workers=args.workers), progress=True,
                          interval_rule=not args.no_interval_rule)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        rows = store.results(report.key)
    print(f"  at end:   {_load()}")
    if report.run_solved + report.run_failed + report.run_screened + report.run_cut < len(grid):
        print(f"  note: {len(grid) - report.run_solved - report.run_failed - report.run_screened} points were "
              "already in the store; the times below are this run's")
    print(f"\nWall time {wall / 60:.1f} min ({wall:.0f} s): speed screen {report.screen_elapsed_s:.0f} s "
          f"({report.screen_passes_run} passes, {report.screen_solves_run} IPOPT solves, "
          f"{report.speeds_screened_out} of {report.speeds} speeds ruled out), per-point phase "
          f"{wall - report.screen_elapsed_s:.0f} s; {cpu:.0f} CPU s (this process and the pool's workers), "
          f"{cpu / len(grid):.2f} CPU s a point, {cpu / max(1, report.solved):.2f} a gait")
    ok = [r for r in rows if r.ok]
    screened = [r for r in rows if r.result.status == SCREEN_STATUS]
    infeasible = [r for r in rows if not r.ok and r.result.status in INFEASIBLE]
    cut = [r for r in rows if r.result.status == INTERVAL_STATUS]
    failed = [r for r in rows if not r.ok and r.result.status not in (SCREEN_STATUS, INTERVAL_STATUS, *INFEASIBLE)]
    print(f"  ruled out by the speed screen: {len(screened)}")
    print(f"  cut by the interval rule:      {len(cut)} (past the band of gaits at their speed)")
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
