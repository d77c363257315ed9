"""``coupling-explorer study``: its parser, ``study grid`` (a speed x step-length grid of gait optimisations into a
resumable result store) and ``study export`` (the store as CSV); the analyses' studies (terrain, speed, mass,
compare, correlation) register themselves from :mod:`explorer.analysis.cli`."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..cli_support import Parser as _Parser
from ..cli_support import UsageError, print_json
from ..cli_support import param_list as _params
from ..files import check_output_file
from ..optimize.objectives import objective_help
from .grid import SPEED_RANGES

__all__ = ["register", "study_command"]


def register(sub: argparse._SubParsersAction, analysis_cli: Callable[[], Any]) -> None:  # type: ignore[type-arg]
    """Add ``study`` and its subcommands to the command line's subparsers; ``analysis_cli`` gives the module
    that registers the analyses' studies (terrain, speed, mass, compare, correlation)."""
    s = sub.add_parser("study", help="grid studies of gait optimisations (resumable result store)")
    ssub = s.add_subparsers(dest="study_command", parser_class=_Parser)
    g = ssub.add_parser("grid", help="solve the speed x step-length grid into a store "
                        "(docs/methods.md#gait-optimisation)",
                        description="Solve every grid point with 0.50 <= T = D/v <= 1.20 s, warm-started from "
                        "solved neighbours, into a SQLite result store. Re-running the same command resumes "
                        "where it stopped (Ctrl-C or kill -9).")
    g.add_argument("--objective", required=True, help=f"one of {objective_help()}")
    g.add_argument("--preset", default="spec", help="constraint preset: spec (Table II) or a named relaxed one")
    g.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter")
    g.add_argument("--dv", type=float, default=0.005, help="speed spacing in m/s (default 0.005)")
    g.add_argument("--dD", type=float, default=0.01, help="step-length spacing in m (default 0.01)")
    g.add_argument("--speed-range", default="paper", metavar="LO:HI",
                   help="speeds in m/s, or a named range: " + ", ".join(f"{k} = {lo:g}:{hi:g}" for k, (lo, hi) in
                                                                     SPEED_RANGES.items())
                   + " (default: paper, the published grid; feasible: where the model has gaits under Table II)")
    g.add_argument("--length-range", default="0.3:0.95", metavar="LO:HI",
                   help="step lengths in m (default 0.3:0.95)")
    g.add_argument("--store", type=Path, required=True,
                   help="result store file (created if missing; its folder must exist)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: the number of CPUs)")
    where.add_argument("--cluster", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--limit", type=int, metavar="K", help="solve at most K gaits in this run")
    g.add_argument("--retry-failed", action="store_true", help="solve again the points whose attempt failed")
    g.add_argument("--hzd-consistent", action="store_true",
                   help="solve every point with the virtual constraint in the NLP, so that the closed loop walks "
                        "the stored gaits (slower per point; a store holds one mode)")
    g.add_argument("--no-speed-screen", action="store_true",
                   help="solve every point, without first ruling out whole speeds by the relaxed (D free) "
                        "min-peak-torque problem")
    g.add_argument("--no-interval-rule", action="store_true",
                   help="solve every step length, also past two that failed the feasibility screen after a "
                        "speed's last gait (the interval rule, on by default, stores those without a solve)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.add_argument("--json", action="store_true", help="print a JSON summary on standard output")
    x = ssub.add_parser("export", help="export a result store as CSV (solved gaits and failed attempts)")
    x.add_argument("--store", type=Path, required=True, help="result store file")
    x.add_argument("--csv", type=Path, required=True, help="CSV file (.csv) to write (atomically)")
    analysis_cli().register_study_commands(ssub)  # terrain, speed, mass, compare, correlation


def _range(text: str, option: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        if not sep or not (math.isfinite(float(lo)) and math.isfinite(float(hi))):
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        named = "" if option != "--speed-range" else ", or one of " + ", ".join(SPEED_RANGES)
        raise UsageError(f"{option} expects LO:HI in numbers, e.g. 0.5:1.0{named}, got {text!r}") from None


def study_command(args: argparse.Namespace) -> int:
    """Run ``study grid`` or ``study export`` (or the analysis study the parser attached)."""
    from .backends import BackendError
    from .grid import GridError
    from .run import StudyError
    from .store import StoreError

    if args.study_command is None:
        raise UsageError("study needs a subcommand: grid, export, terrain, speed, mass, compare or correlation "
                         "(see coupling-explorer study --help)")
    if getattr(args, "analysis_handler", None) is not None:
        return int(args.analysis_handler(args))
    try:
        return _study_grid(args) if args.study_command == "grid" else _study_export(args)
    except (GridError, StoreError, BackendError, StudyError) as exc:
        raise UsageError(str(exc)) from None


def _study_grid(args: argparse.Namespace) -> int:
    from .backends import make_backend
    from .grid import GridError, GridSpec
    from .run import check_default_solver, resolve_params, run_grid
    from .store import ResultStore

    named = SPEED_RANGES.get(args.speed_range)
    v_lo, v_hi = named if named is not None else _range(args.speed_range, "--speed-range")
    d_lo, d_hi = _range(args.length_range, "--length-range")
    try:
        grid = GridSpec(v_min=v_lo, v_max=v_hi, dv=args.dv, d_min=d_lo, d_max=d_hi, dD=args.dD)
    except GridError as exc:
        raise UsageError(str(exc)) from None
    if args.limit is not None and args.limit < 0:
        raise UsageError(f"--limit {args.limit} must be >= 0")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    params = _params(args.param)
    resolve_params(params)  # a bad parameter fails here, before any worker starts
    if args.store.exists() and not args.store.is_file():
        raise UsageError(f"--store {args.store} is not a regular file; give --store a file name")
    if not args.store.exists():
        check_output_file(args.store, "--store")
    resume = f"re-run the same command to resume (coupling-explorer study grid ... --store {args.store})"
    check_default_solver(args.objective, args.preset)
    backend = make_backend(workers=args.workers, cluster=args.cluster)
    try:
        store = ResultStore.open(args.store)
        try:
            store.check_mode(args.hzd_consistent)  # before any solve: a store holds one optimisation mode
        except BaseException:
            store.close()
            raise
    except BaseException:
        backend.close(cancel=True)
        raise
    with store:
        try:
            report = run_grid(grid, store, objective=args.objective, preset=args.preset, params=params,
                              backend=backend, limit=args.limit, retry_failed=args.retry_failed,
                              progress=not args.quiet, speed_screen=not args.no_speed_screen,
                              hzd=args.hzd_consistent, interval_rule=not args.no_interval_rule)
        except KeyboardInterrupt:  # outside the solve loop (start-up); the store is consistent
            print(f"coupling-explorer: interrupted; {resume}", file=sys.stderr)
            return 130
    if args.json:
        print_json(report.to_json())
    screened = f" ({report.screened} of them by the speed screen)" if report.screened else ""
    if report.cut:
        screened += f" ({report.cut} past a speed's band of gaits, by the interval rule)"
    mode = " HZD-consistent" if report.hzd_consistent else ""
    line = (f"{report.solved}{mode} solved and {report.failed} failed{screened} of {report.grid_size} grid points "
            f"stored in {args.store} ({report.run_solved} solved, {report.run_failed} failed, {report.run_screened} "
            f"screened out in this run, {report.elapsed_s:.1f} s); {report.left} left")
    if report.interrupted:
        print(f"coupling-explorer: interrupted: {line}; {resume}", file=sys.stderr)
        return 130
    if not args.quiet or not args.json:
        print(line + ("; retry failed points with --retry-failed" if report.failed else ""),
              file=sys.stderr if args.json else sys.stdout)
    return 0


def _study_export(args: argparse.Namespace) -> int:
    from .store import ResultStore

    check_output_file(args.csv, "--csv", formats=("csv",))
    with ResultStore.open(args.store, create=False) as store:
        n = store.export_csv(args.csv)
    print(f"wrote {n} row(s) to {args.csv}", file=sys.stderr)
    return 0
