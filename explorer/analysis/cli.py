"""Command-line handlers of the analyses: ``floquet``, ``roa``, ``reproduce`` and ``study terrain|speed|mass|
compare|correlation`` (:func:`register_study_commands` adds the latter to the ``study`` parser).

Bad input raises :class:`explorer.cli.UsageError` (exit status 2, one line naming what is wrong), and every option,
the outputs included, is checked before anything is computed or any compiled kernel is loaded.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..cli_support import Parser as _Parser
from ..cli_support import UsageError, check_seed, number_list, roa_summary
from ..cli_support import check_figure as _figure
from ..cli_support import emit as _emit
from ..files import check_output_dir, check_output_file
from ..gait import Gait, GaitError, builtin_gaits, load_gait

__all__ = ["register_study_commands", "floquet_command", "roa_command", "reproduce_command", "parse_range",
           "study_main", "add_floquet_arguments", "add_roa_arguments", "add_reproduce_arguments", "load_gaits"]


def load_gaits(text: str | None) -> list[Gait]:
    """A comma list of gait files or built-in names (default: every built-in gait)."""
    names = [s.strip() for s in text.split(",") if s.strip()] if text is not None else builtin_gaits()
    if not names:
        raise UsageError("--gaits needs at least one gait (a gait file or a built-in name)")
    try:
        return [load_gait(n) for n in names]
    except GaitError as exc:
        raise UsageError(str(exc)) from None


MAX_INTERVALS = 10_000  # RoA dq2_off intervals (default 100)
MAX_TERRAIN_STEPS = 100_000_000  # noise levels x terrains x step budget of one terrain study (full study: 8e6)
MAX_COUNT = 100_000  # terrains, instants, steps of one walk


def _one_gait(text: str) -> Gait:
    if not text.strip():
        raise UsageError("--gait needs a gait file or the name of a built-in gait")
    try:
        return load_gait(text)
    except GaitError as exc:
        raise UsageError(str(exc)) from None


def parse_range(text: str, option: str) -> list[float]:
    """``START:STOP:STEP`` (inclusive, STEP > 0) or a comma list of numbers (:func:`explorer.cli.number_list`)."""
    return number_list(text, option)


def _positive_int(value: int, option: str, limit: int = MAX_COUNT) -> int:
    if not 1 <= value <= limit:
        raise UsageError(f"{option} must be a whole number >= 1 and <= {limit:,}, got {value}")
    return value


def _store_file(path: str | None, option: str = "--store") -> None:
    """An SQLite file that is read and written: a regular file, or a new one in an existing folder."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_file():
        raise UsageError(f"{option} {path} is not a regular file; give a file name")
    if not p.exists():
        check_output_file(p, option)


# ------------------------------------------------------------------------------------------------ top level


def _output_arguments(p: argparse.ArgumentParser, figure: str) -> None:
    """``--plot FILE`` (the command's figure) and ``--json``, which every analysis command takes."""
    p.add_argument("--plot", help=f"write the {figure} (.png, .svg or .pdf)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _model_argument(p: argparse.ArgumentParser) -> None:
    from .model_cli import MODEL_CHOICES

    p.add_argument("--model", default="two-link", choices=MODEL_CHOICES,
                   help="the gait's model (default two-link; three-link, five-link: docs/models-robustness.md)")


def add_floquet_arguments(f: argparse.ArgumentParser) -> None:
    f.add_argument("--gait", required=True, help="a gait file, or the name of a built-in gait")
    _model_argument(f)
    f.add_argument("--fd-step", type=float, default=1e-3, help="size of the -h perturbations (default 0.001)")
    _output_arguments(f, "multipliers figure")


def floquet_command(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.fd_step) and 0 < args.fd_step <= 0.1):
        raise UsageError(f"--fd-step must be a number in (0, 0.1], got {args.fd_step}")
    _figure(args.plot)
    if args.model != "two-link":
        from .model_cli import model_floquet_command

        if args.plot:
            raise UsageError("--plot is not available for the n-DOF Floquet multipliers yet; use --json")
        return model_floquet_command(args)
    gait = _one_gait(args.gait)
    from .floquet import floquet, plot_floquet

    r = floquet(gait, fd_step=args.fd_step)
    if args.plot:
        plot_floquet([r], args.plot)
    mult = ", ".join(f"{abs(complex(z)):.6f}" for z in r.multipliers)
    _emit(args, r.to_json(), f"{r.gait}: {r.message}\n|multipliers|: {mult}\n"
          f"zero-dynamics multiplier (closed form): {r.zero_dynamics_multiplier:.6f}\n"
          f"closed-loop fixed point vs optimiser's post-impact state: {r.distance_to_optimised:.3e}")
    return 0 if r.ok else 1


def add_roa_arguments(r: argparse.ArgumentParser) -> None:
    from .constants import METHODS, PHASES

    r.add_argument("--gait", required=True, help="a gait file, or the name of a built-in gait")
    _model_argument(r)
    r.add_argument("--phase", type=float, required=True, help=f"phase in percent, one of {list(PHASES)}")
    r.add_argument("--range", type=float, default=0.01, help="dq2_off spans [-range, range] rad (default 0.01)")
    r.add_argument("--intervals", type=int, default=100, help="even intervals of the dq2_off grid (default 100)")
    r.add_argument("--method", default="fast", choices=METHODS, help="fast (zero dynamics) or brute (walker)")
    _output_arguments(r, "region figure")


def roa_command(args: argparse.Namespace) -> int:
    from .constants import PHASES

    if args.phase not in PHASES:
        raise UsageError(f"--phase {args.phase:g} is not one of the phases {', '.join(map(str, PHASES))} (percent)")
    if not (math.isfinite(args.range) and args.range > 0):
        raise UsageError(f"--range must be a positive number of rad, got {args.range}")
    _positive_int(args.intervals, "--intervals", MAX_INTERVALS)
    _figure(args.plot)
    if args.model != "two-link":
        from .model_cli import model_roa_command

        return model_roa_command(args)
    gait = _one_gait(args.gait)
    from .roa import plot_roa, region_of_attraction

    res = region_of_attraction(gait, float(args.phase), range_=args.range, intervals=args.intervals,
                               method=args.method, progress=not args.json)
    if args.plot:
        plot_roa([res], args.plot)
    _emit(args, res.to_json(), roa_summary(gait.name, args, res))
    return 0


def add_reproduce_arguments(r: argparse.ArgumentParser) -> None:
    r.add_argument("--out", required=True, help="directory for the report, figures and raw results")
    r.add_argument("--quick", action="store_true", help="a reduced study (minutes; what CI runs)")
    _seed_argument(r, "every random draw")
    r.add_argument("--store", help="a grid store: adds the correlation study over its SCOT gaits")
    r.add_argument("--cluster", metavar="ADDRESS", help="run the terrain study's batches on this Dask scheduler")


def reproduce_command(args: argparse.Namespace) -> int:
    check_seed(args.seed)
    check_output_dir(args.out, "--out")
    if args.store is not None and not Path(args.store).is_file():
        raise UsageError(f"--store {args.store}: no such file, or not a regular file (a grid store of "
                         "coupling-explorer study grid)")
    from .report import reproduce

    try:
        out = reproduce(args.out, quick=args.quick, seed=args.seed, store=args.store, progress=True,
                        cluster=args.cluster)
    except OSError as exc:  # the scheduler cannot be reached
        raise UsageError(f"--cluster {args.cluster}: {exc}; start a scheduler (dask scheduler) or drop --cluster") \
            from None
    print(f"wrote {out}")
    return 0


# ------------------------------------------------------------------------------------------------ studies


GAITS_HELP = "comma list of gait files or built-in names (default: every built-in gait)"


def _study_parser(ssub: argparse._SubParsersAction, name: str,  # type: ignore[type-arg]
                  handler: Callable[[argparse.Namespace], int], *, gaits: bool = True,
                  **kw: Any) -> argparse.ArgumentParser:
    """The parser of the study ``name`` (``kw``: its help and description), run by ``handler``; it takes
    ``--gaits`` unless ``gaits`` is false."""
    p = ssub.add_parser(name, **kw)
    p.set_defaults(analysis_handler=handler)
    if gaits:
        p.add_argument("--gaits", help=GAITS_HELP)
    return p


def _seed_argument(p: argparse.ArgumentParser, of: str) -> None:
    p.add_argument("--seed", type=int, default=0, help=f"seed of {of} (default 0)")


def register_study_commands(ssub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``terrain``, ``speed``, ``mass``, ``compare`` and ``correlation`` to the ``study`` subparsers; each
    sets ``analysis_handler`` (the ``study`` dispatcher calls it)."""
    t = _study_parser(ssub, "terrain", _terrain,
                      help="steps before failure on uneven terrain (docs/methods.md#uneven-terrain)")
    _model_argument(t)
    t.add_argument("--sigmas", help="noise levels in cm, START:STOP:STEP or a comma list (default 0.06:0.20:0.02; "
                   "three-link, five-link: 0.25,0.5,0.75,1)")
    t.add_argument("--terrains", type=int, default=20, help="terrains per level (default 20; the full study: 200)")
    t.add_argument("--steps", type=int, default=500, help="step budget per trial (default 500; the full study: 5000)")
    _seed_argument(t, "the terrains")
    t.add_argument("--cluster", metavar="ADDRESS", help="run the batches on this Dask scheduler (tcp://host:port)")
    t.add_argument("--store", metavar="FILE", help="keep each finished batch in this SQLite file; a re-run with the "
                   "same settings resumes from it")
    t.add_argument("--rtol", type=float, default=1e-8, help="integration tolerance (default 1e-8)")
    _output_arguments(t, "figure")
    s = _study_parser(ssub, "speed", _speed,
                      help="step-velocity distribution at small terrain noise (docs/methods.md#speed-regulation)")
    s.add_argument("--sigma", type=float, default=0.06, help="terrain noise in cm (default 0.06)")
    s.add_argument("--steps", type=int, default=250, help="steps per gait (default 250)")
    _seed_argument(s, "the terrain")
    _output_arguments(s, "density figure")
    m = _study_parser(ssub, "mass", _mass,
                      help="speed error under a wrong hip mass in the plant (docs/methods.md#model-uncertainty)")
    m.add_argument("--range", default="-30:30:2",
                   help="hip mass changes in percent (default -30:30:2; write --range=-10:10:5 for a leading minus)")
    _output_arguments(m, "figure")
    c = _study_parser(ssub, "compare", _compare, help="the built-in gaits side by side "
                      "(docs/methods.md#comparison-of-gaits; at 0.40 m/s, not 0.75: see the note)")
    _model_argument(c)
    c.add_argument("--intervals", type=int, default=100, help="RoA dq2_off intervals (default 100)")
    c.add_argument("--terrains", type=int, default=10, help="terrains per level of the attached terrain study")
    c.add_argument("--steps", type=int, default=300, help="step budget of the attached terrain study")
    _seed_argument(c, "the terrain and speed studies")
    _output_arguments(c, "RoA-margin figure")
    r = _study_parser(ssub, "correlation", _correlation, gaits=False,
                      help="coupling against robustness over the gaits of a grid store (docs/methods.md#correlation)",
                      description="Per gait: Pearson's rho of c(t_k) and |tightest RoA bound at t_k| (and the "
                      "signed variant, at K = 20 and at other RoA half-widths), the coupling figures (J_coup, "
                      "mean and minimum of c) and the robustness figures (terrain steps before failure, RoA area "
                      "and tightest bound per phase); across gaits, Pearson and Spearman of the one against the "
                      "other. With --out: the tables and figures.")
    r.add_argument("--store", required=True, help="a grid result store (coupling-explorer study grid)")
    r.add_argument("--objective", default="scot", help="which gaits of the store, a comma list (default scot)")
    r.add_argument("--instants", type=int, default=100, help="instants K per gait (default 100)")
    r.add_argument("--coarse-instants", type=int, default=20, help="the second K, for comparison (default 20)")
    r.add_argument("--intervals", type=int, default=100, help="RoA dq2_off intervals per instant (default 100)")
    r.add_argument("--range", type=float, default=0.01, help="RoA dq2_off half-width in rad (default 0.01)")
    r.add_argument("--ranges", default="0.005,0.02", help="other half-widths to recompute rho at (comma list)")
    r.add_argument("--terrains", type=int, default=50, help="terrains per gait (default 50; 0: no terrain figure)")
    r.add_argument("--steps", type=int, default=2000, help="steps per terrain (default 2000)")
    r.add_argument("--sigma", type=float, default=0.12, help="terrain noise in cm (default 0.12)")
    _seed_argument(r, "the terrains")
    r.add_argument("--limit", type=int, help="use at most this many gaits per objective")
    r.add_argument("--stride", type=int, default=1,
                   help="every N-th gait of the store (by speed, then step length): a subsample of the whole grid")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: the number of CPUs)")
    where.add_argument("--cluster", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    r.add_argument("--cache", help="keep each finished gait in this SQLite file; a re-run reuses it")
    r.add_argument("--out", help="write gaits.csv, builtin.csv, across.csv, summary.json, rho.png, across.png here")
    _output_arguments(r, "heat maps")


def _terrain(args: argparse.Namespace) -> int:
    n_dof = args.model != "two-link"
    sig = parse_range(args.sigmas or ("0.25,0.5,0.75,1" if n_dof else "0.06:0.20:0.02"), "--sigmas")
    if any(s < 0 for s in sig):
        raise UsageError("--sigmas must be >= 0 cm")
    _positive_int(args.terrains, "--terrains")
    _positive_int(args.steps, "--steps")
    if len(sig) * args.terrains * args.steps > MAX_TERRAIN_STEPS:
        raise UsageError(f"{len(sig)} noise levels x {args.terrains:,} terrains x {args.steps:,} steps = "
                         f"{len(sig) * args.terrains * args.steps:,} terrain heights per gait, more than the limit of "
                         f"{MAX_TERRAIN_STEPS:,}; use fewer terrains or steps")
    check_seed(args.seed)
    if not (math.isfinite(args.rtol) and 1e-14 <= args.rtol <= 1e-4):  # as terrain_study requires
        raise UsageError(f"--rtol must be between 1e-14 and 1e-4, got {args.rtol}")
    _store_file(args.store)
    _figure(args.plot)
    if n_dof:
        if args.cluster or args.store:
            raise UsageError("--cluster and --store are for the two-link terrain study; drop them with --model "
                             f"{args.model}")
        from .model_cli import model_terrain_command

        return model_terrain_command(args, sig)
    gaits = load_gaits(args.gaits)
    from .terrain import plot_terrain, terrain_study

    try:
        res = terrain_study(gaits, sigmas_cm=sig, trials=args.terrains, steps=args.steps,
                            seed=args.seed, progress=True, cluster=args.cluster, store=args.store, rtol=args.rtol)
    except ValueError as exc:  # a bad tolerance, or --store is not a study store
        raise UsageError(str(exc)) from None
    except OSError as exc:  # the scheduler cannot be reached
        raise UsageError(f"--cluster {args.cluster}: {exc}; start a scheduler (dask scheduler) or drop --cluster") \
            from None
    if args.plot:
        plot_terrain(res, args.plot)
    lines = [f"{'gait':>20} {'sigma cm':>8} {'mean steps':>10} {'std':>8} {'falls':>6}"]
    lines += [f"{r.gait:>20} {r.sigma_cm:8.2f} {r.mean_steps:10.1f} {r.std_steps:8.1f} {r.falls:6d}" for r in res.rows]
    _emit(args, res.to_json(), "\n".join(lines))
    return 0


def _speed(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.sigma) and args.sigma >= 0):
        raise UsageError(f"--sigma must be a finite number of cm >= 0, got {args.sigma}")
    _positive_int(args.steps, "--steps")
    check_seed(args.seed)
    _figure(args.plot)
    gaits = load_gaits(args.gaits)
    from .speed import plot_speed, speed_study

    res = speed_study(gaits, sigma_cm=args.sigma, steps=args.steps, seed=args.seed)
    if args.plot:
        plot_speed(res, args.plot)
    lines = [f"{r.gait:>20}: v {r.velocity.mean:.4f} +- {r.velocity.std:.4f} m/s, SCOT {r.scot.mean:.4f} +- "
             f"{r.scot.std:.4f}" + (f" (fell after {len(r.velocities)} steps)" if r.fell else "") for r in res.rows]
    _emit(args, res.to_json(), "\n".join(lines))
    return 0


def _mass(args: argparse.Namespace) -> int:
    changes = parse_range(args.range, "--range")
    if any(c <= -100 for c in changes):
        raise UsageError("--range: a hip mass change must be > -100 %")
    _figure(args.plot)
    gaits = load_gaits(args.gaits)
    from .mass import mass_study, plot_mass

    res = mass_study(gaits, changes=changes)
    if args.plot:
        plot_mass(res, args.plot)
    lines = [f"{r.gait:>20} {r.hip_mass_change:+6.1f} %: " + ("falls" if r.fell else f"{r.speed_error:+.5f} m/s")
             for r in res.rows]
    _emit(args, res.to_json(), "\n".join(lines))
    return 0


def _compare(args: argparse.Namespace) -> int:
    _positive_int(args.intervals, "--intervals", MAX_INTERVALS)
    _positive_int(args.terrains, "--terrains")
    _positive_int(args.steps, "--steps")
    if 3 * args.terrains * args.steps > MAX_TERRAIN_STEPS:
        raise UsageError(f"3 noise levels x {args.terrains:,} terrains x {args.steps:,} steps is more than the limit "
                         f"of {MAX_TERRAIN_STEPS:,} terrain heights per gait; use fewer terrains or steps")
    check_seed(args.seed)
    _figure(args.plot)
    if args.model != "two-link":
        from .model_cli import model_compare_command

        if args.plot:
            raise UsageError(f"--plot is for the two-link comparison; with --model {args.model} use --json")
        return model_compare_command(args)
    gaits = load_gaits(args.gaits)
    from .compare import SPEED_NOTE, compare_gaits, plot_compare
    from .mass import mass_study
    from .speed import speed_study
    from .terrain import terrain_study

    terrain = terrain_study(gaits, sigmas_cm=[0.06, 0.12, 0.20], trials=args.terrains, steps=args.steps,
                            seed=args.seed, progress=True)
    speed = speed_study(gaits, seed=args.seed)
    mass = mass_study(gaits, changes=[-30, -15, 0, 15, 30])
    res = compare_gaits(gaits, intervals=args.intervals, terrain=terrain, speed=speed, mass=mass, progress=True)
    if args.plot:
        plot_compare(res, args.plot)
    js = res.to_json()
    lines = [SPEED_NOTE]
    for g in js["gaits"]:
        lines.append(f"{g['name']}: D {g['step_length']:.4f} m, T {g['step_period']:.4f} s, SCOT {g['scot']:.4f} "
                     f"(optimiser {g['scot_optimiser']:.4f}), Floquet max {g['floquet_max']:.4f}")
        lines.append("  RoA tightest: " + ", ".join(
            f"{r['phase']:g}%: {r['tightest_bound']:+.4f}" + (f" ({r['change_vs_scot']:+.1f} %)"
                                                               if r['change_vs_scot'] is not None else "")
            for r in g["roa"]))
    _emit(args, js, "\n".join(lines))
    return 0


def _correlation(args: argparse.Namespace) -> int:
    import os
    import sys

    from ..study.store import ResultStore, StoreError

    if not 3 <= args.instants <= 1000:
        raise UsageError(f"--instants must be a whole number from 3 to 1,000, got {args.instants}")
    _positive_int(args.intervals, "--intervals", MAX_INTERVALS)
    if not Path(args.store).is_file():
        raise UsageError(f"--store {args.store}: no such file, or not a regular file (a grid store of "
                         "coupling-explorer study grid)")
    _figure(args.plot)
    if args.out:
        check_output_dir(args.out, "--out")
    if args.cache:
        _store_file(args.cache, "--cache")
    try:  # a file that is not a result store is refused before the analysis' (slow) imports
        ResultStore.open(args.store, create=False).close()
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    objectives = [o.strip() for o in args.objective.split(",") if o.strip()]
    if not objectives:
        raise UsageError("--objective needs at least one objective, e.g. scot or scot,torque2")
    ranges = tuple(parse_range(args.ranges, "--ranges")) if args.ranges.strip() else ()

    from ..study.backends import BackendError, make_backend
    from ..study.correlation import fmt, run_correlation, summarize, write_outputs
    from .gait_figures import FigureSettings

    try:
        settings = FigureSettings(instants=args.instants, intervals=args.intervals, range_=args.range,
                                  coarse_instants=args.coarse_instants, ranges=ranges, terrains=args.terrains,
                                  steps=args.steps, sigma_cm=args.sigma, seed=args.seed)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"{exc}; see coupling-explorer study correlation --help") from None
    if args.limit is not None and args.limit < 1:
        raise UsageError(f"--limit must be >= 1, got {args.limit}")
    _positive_int(args.stride, "--stride")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    try:
        backend = make_backend(workers=args.workers, cluster=args.cluster)
    except BackendError as exc:
        raise UsageError(str(exc)) from None
    slots = backend.slots
    threads = max(1, (os.cpu_count() or 1) // slots) if backend.name != "dask" else None
    try:
        study = run_correlation(args.store, objectives, settings, backend, limit=args.limit, stride=args.stride,
                                cache=args.cache,
                                progress=True, threads=threads, log=lambda m: print(m, file=sys.stderr))
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    finally:
        backend.close(cancel=False)
    summary = write_outputs(study, args.out) if args.out else summarize(study)
    if args.plot:
        from .across import plot_rho_maps

        plot_rho_maps(study.rows, args.plot)
    lines = [f"{len(study.rows)} gaits ({len(study.failed)} without a closed-loop cycle) in {study.seconds:.1f} s"
             f"{'; tables and figures in ' + str(args.out) if args.out else ''}"]
    for e in summary["rho"]:
        if e["rho"] in ("rho", "rho_signed"):
            lines.append(f"{e['objective']}: {e['rho']} mean {fmt(e['mean'])}, min {fmt(e['min'])}, "
                         f"{e['significant']} of {e['gaits']} significant at p < 0.01")
    _emit(args, summary, "\n".join(lines) + f"\n({summary['definition']})")
    return 0


def study_main(argv: list[str]) -> int:
    """``study <analysis> ...`` on its own (tests and scripts): the same parsers and handlers."""
    p = _Parser(prog="coupling-explorer study")
    register_study_commands(p.add_subparsers(dest="study_command", parser_class=_Parser))
    args = p.parse_args(argv)
    if getattr(args, "analysis_handler", None) is None:
        raise UsageError("study needs a subcommand")
    return int(args.analysis_handler(args))
