"""The ``coupling-explorer`` command line.

Subcommands (each documented by ``--help``):

- ``derive --model NAME --format latex|markdown|json [--out FILE]``: the derivation walkthrough;
- ``export --model NAME --lang numpy|c|casadi|octave --out DIR``: generated code;
- ``eval --model NAME --q ... --dq ... [--param NAME=VALUE ...] --json``: numbers at one state;
- ``passive --slope RAD [--param NAME=VALUE ...] --json``: the passive limit cycle on a slope;
- ``optimize [--model two-link|three-link|five-link] --objective OBJ --speed V [--step-length D] [--hzd-consistent]
  [--hzd-degree M] [--out FILE] --json``: one
  optimised gait;
- ``serve [--host 127.0.0.1] [--port 8080] [--no-browser]``: the explorer in the browser (also what
  ``coupling-explorer`` with no arguments starts);
- ``study grid --objective NAME --store FILE [...]`` and ``study export --store FILE --csv OUT``: a grid
  study of gait optimisations into a resumable result store, and its CSV export.

Exit status (also in ``--help``): 0 the command did what was asked (a simulated fall is a result);
1 it ran but its computation failed (no gait found by the solver, no limit cycle, a stability
analysis that did not converge), or an internal error (a traceback: please report it); 2 bad input,
refused before any computation with a one-line message naming the option or file and what to do,
and nothing written. Every ``--json`` output is strict JSON (a non-finite number is ``null``).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from .cli_support import Parser as _Parser
from .cli_support import UsageError, check_seed, number_list, print_json, walk_settings
from .cli_support import check_figure as _figure
from .cli_support import param_list as _params
from .files import InputFileError, OutputError, check_output_dir, check_output_file
from .gait import GaitError
from .jsonio import JSONInputError
from .model import MODEL_NAMES, ModelError, load_model
from .optimize.objectives import objective_help
from .study import cli as study_cli

__all__ = ["main", "UsageError", "EXIT_CODES", "number_list", "check_seed", "print_json"]

LANGS = ("numpy", "c", "casadi", "octave")
FORMATS = ("latex", "markdown", "json")
EXIT_CODES = ("exit status: 0 done (a simulated fall is a result); 1 the computation failed (the solver found no "
              "gait, no limit cycle) or an internal error; 2 bad input, refused with a one-line message before "
              "any computation")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="coupling-explorer", formatter_class=argparse.RawDescriptionHelpFormatter,
                description="Dynamic coupling and gait robustness of underactuated bipeds.\n"
                            "With no command, starts the explorer in the browser (as `serve`).",
                epilog=_overview_text() + "\n\n" + EXIT_CODES)
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    d = sub.add_parser("derive", help="write the derivation walkthrough of a model")
    d.add_argument("--model", default="two-link", help=f"one of: {', '.join(MODEL_NAMES)}")
    d.add_argument("--format", default="markdown", choices=FORMATS)
    d.add_argument("--out", type=Path, help="file to write (default: standard output; its folder must exist)")
    e = sub.add_parser("export", help="write the model's dynamics as code")
    e.add_argument("--model", default="two-link", help=f"one of: {', '.join(MODEL_NAMES)}")
    e.add_argument("--lang", required=True, choices=LANGS)
    e.add_argument("--out", type=Path, required=True,
                   help="directory to write the files into (created if missing; the folder above it must exist)")
    v = sub.add_parser("eval", help="evaluate M, C, G, B, the frame and the coupling at one state")
    v.add_argument("--model", default="two-link", help=f"one of: {', '.join(MODEL_NAMES)}")
    v.add_argument("--q", type=float, nargs="+", required=True, help="configuration, n values")
    v.add_argument("--dq", type=float, nargs="+", required=True, help="velocity, n values")
    v.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a parameter")
    v.add_argument("--json", action="store_true", help="print one JSON object (default: a table)")
    w = sub.add_parser("passive", help="find the passive limit cycle of the two-link biped on a slope")
    w.add_argument("--slope", type=float, required=True, help="downhill slope in rad, in (0, 0.5)")
    w.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a parameter")
    w.add_argument("--json", action="store_true", help="print one JSON object")
    o = sub.add_parser("optimize", help="optimise one gait by direct collocation (CasADi + IPOPT)")
    o.add_argument("--model", default="two-link",
                   help="two-link (default), three-link or five-link (the n-DOF models: objectives scot, torque2, "
                        "max-coupling, min-coupling, min-abs-coupling; HZD-consistent by default)")
    o.add_argument("--objective", default="scot", help=f"one of {objective_help()} (default: scot)")
    o.add_argument("--speed", type=float, required=True, help="walking speed v = D / T in m/s")
    o.add_argument("--step-length", type=float, help="fix the step length D in m (default: D and T free)")
    o.add_argument("--preset", default="spec", help="constraint preset: spec (Table II) or a named relaxed one")
    o.add_argument("--warm-start", help="a gait file or built-in gait to start from")
    o.add_argument("--hzd-consistent", action="store_true",
                   help="solve for the virtual constraint too (its Bezier coefficients in the NLP), so that the "
                        "closed loop walks the optimised gait; best warm-started from a solve without it")
    o.add_argument("--hzd-degree", type=int,
                   help="n-DOF models: Bezier degree of the virtual constraints in the NLP (default 6; 0: fitted "
                        "after the solve)")
    o.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter")
    o.add_argument("--out", type=Path, help="write the gait file (.json) here, only if the solve succeeds")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    f = sub.add_parser("feasibility", help="which walking speeds admit a gait under a constraint preset")
    f.add_argument("--speeds", default="0.50:0.80:0.05", help="START:STOP:STEP in m/s (inclusive), or a comma list")
    f.add_argument("--preset", default="spec", help="constraint preset (default: spec, Table II)")
    f.add_argument("--plot", type=Path, help="write the peak-torque figure (.png, .svg or .pdf)")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    a = sub.add_parser("serve", help="start the explorer in the browser and print its address")
    a.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 is an explicit choice "
                        "to let other machines in)")
    a.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken)")
    a.add_argument("--no-browser", action="store_true", help="do not open a browser tab")
    s = sub.add_parser("simulate", help="walk a gait closed-loop (HZD control) on the compiled simulator")
    s.add_argument("--model", default="two-link",
                   help="the biped: two-link (default), three-link or five-link (an n-DOF gait file, or 'symmetric' "
                        "for the designed symmetric test gait)")
    s.add_argument("--gait", required=True, help="a gait file, or the name of a built-in gait")
    s.add_argument("--steps", type=int, required=True,
                   help="number of steps to walk (0 to 100,000; 2,000 with --dense)")
    s.add_argument("--terrain-sigma", type=float, default=0.0, metavar="CM",
                   help="std of each next foothold's height, in cm (default 0: flat)")
    s.add_argument("--seed", type=int, help="seed of the terrain draws (>= 0)")
    s.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a plant parameter")
    s.add_argument("--controller-param", action="append", metavar="NAME=VALUE",
                   help="override a parameter of the controller's model")
    s.add_argument("--torque-limit", type=float, metavar="NM", help="saturate the hip torque (default: none)")
    s.add_argument("--kp", type=float, default=500.0, help="output gain Kp (default 500)")
    s.add_argument("--kd", type=float, default=10.0, help="output gain Kd (default 10)")
    s.add_argument("--dense", action="store_true", help="include the sampled trajectory (with --json)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    fq = sub.add_parser("floquet", help="Floquet multipliers of a gait's closed-loop limit cycle "
                        "(docs/methods.md#stability)")
    _analysis_cli().add_floquet_arguments(fq)
    ra = sub.add_parser("roa", help="reduced region of attraction at a phase of the step "
                        "(docs/methods.md#region-of-attraction)")
    _analysis_cli().add_roa_arguments(ra)
    rp = sub.add_parser("reproduce", help="run the robustness studies and write the Markdown report")
    _analysis_cli().add_reproduce_arguments(rp)
    study_cli.register(sub, _analysis_cli)
    return p


def _analysis_cli():  # type: ignore[no-untyped-def]
    from .analysis import cli

    return cli


def _feasibility(args: argparse.Namespace) -> int:
    from .feasibility import feasibility_scan, plot_feasibility, speed_limit
    from .optimize import LIMITS

    if args.preset not in LIMITS:
        raise UsageError(f"unknown preset {args.preset!r} (known: {', '.join(LIMITS)})")
    speeds = number_list(args.speeds, "--speeds", limit=1000)
    if any(not v > 0 for v in speeds):
        raise UsageError("--speeds must be positive numbers")
    _figure(args.plot)

    def progress(done: int, total: int) -> None:
        print(f"\rpeak-torque continuation {done}/{total}", end="", file=sys.stderr, flush=True)

    results = feasibility_scan(speeds, preset=args.preset, progress=None if args.json else progress)
    limit = speed_limit(results, args.preset)
    if args.plot is not None:
        plot_feasibility(results, str(args.plot), args.preset)
    out = {"preset": args.preset, "torque_limit": LIMITS[args.preset]["torque"],
           "speed_limit": limit if math.isfinite(limit) else None, "results": [r.to_json() for r in results]}
    if args.json:
        print_json(out)
    else:
        print(file=sys.stderr)
        print(f"{'v (m/s)':>8} {'SCOT solve':>28} {'min peak torque':>16}  binding")
        for r in results:
            pk = f"{r.min_peak_torque:.2f} N m" if math.isfinite(r.min_peak_torque) else "no gait"
            print(f"{r.speed:8.3f} {r.status:>28} {pk:>16}  {', '.join(r.binding)}")
        print(f"speed at which the peak torque reaches the limit: {limit:.3f} m/s" if math.isfinite(limit) else
              "the torque limit is not crossed in this speed range")
    return 0


def _optimize_ndof(args: argparse.Namespace) -> int:
    """``optimize --model three-link|five-link``: a :class:`explorer.model_gait.ModelGait`."""
    from .gait import GaitError
    from .model_gait import load_model_gait, save_model_gait
    from .optimize import InfeasibleRequest
    from .optimize.ndof_driver import check_ndof_request, optimize_model_gait
    from .optimize.ndof_nlp import NDOF_HZD_DEGREE

    if args.step_length is not None or args.hzd_consistent:
        raise UsageError(f"--step-length and --hzd-consistent are two-link options; {args.model} gaits are "
                         "HZD-consistent by default (--hzd-degree 0 fits the constraints after the solve)")
    degree = NDOF_HZD_DEGREE if args.hzd_degree is None else args.hzd_degree
    if not (degree == 0 or 3 <= degree <= 15):
        raise UsageError(f"--hzd-degree must be 0 or 3..15, got {degree}")
    if not math.isfinite(args.speed):
        raise UsageError(f"--speed must be a finite number, got {args.speed}")
    if args.out is not None:
        check_output_file(args.out, "--out", formats=("json",))
    try:
        check_ndof_request(args.model, args.speed, args.objective, args.preset)
        warm = load_model_gait(args.warm_start, args.model) if args.warm_start else None
        print(f"optimising a {args.objective} gait of {args.model} at {args.speed:g} m/s (preset {args.preset}"
              + (f", HZD-consistent, degree {degree}" if degree else "") + "): CasADi builds the NLP, then IPOPT "
              "solves it from up to 4 initial guesses...", file=sys.stderr, flush=True)
        result = optimize_model_gait(args.model, args.speed, args.objective, preset=args.preset, hzd=degree,
                                     params=_params(args.param), warm_start=warm)
    except (InfeasibleRequest, GaitError, ModelError) as exc:
        raise UsageError(str(exc)) from None
    if result.success and args.out is not None and result.gait is not None:
        save_model_gait(result.gait, args.out)
    out = result.to_json()
    out["written"] = str(args.out) if (args.out is not None and result.success) else None
    if args.json:
        print_json(out)
    elif result.gait is None:
        print(result.message)
    else:
        f = result.gait.figures
        print(f"{result.status}: D = {f['step_length']:.4f} m, T = {f['step_period']:.4f} s, v = {f['speed']:.4f} "
              f"m/s, SCOT = {f['scot']:.4f}, J_coup = {f['j_coup']:.5f}, peak torque {f['peak_torque']:.1f} N m "
              f"({result.iterations} iterations, {result.solve_time_s:.3f} s); active: "
              f"{', '.join(result.gait.solver['active'])}")
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0 if result.success else 1


def _optimize(args: argparse.Namespace) -> int:
    from .gait import GaitError, load_gait, save_gait
    from .optimize import OBJECTIVES, InfeasibleRequest, check_request, optimize_gait

    if args.model != "two-link":
        if args.model not in ("three-link", "five-link"):
            raise UsageError(f"--model {args.model!r}: the optimiser knows two-link, three-link and five-link")
        return _optimize_ndof(args)
    if args.hzd_degree is not None:
        raise UsageError("--hzd-degree is for the n-DOF models; the two-link takes --hzd-consistent")

    for name in ("speed", "step_length"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    if args.out is not None:
        check_output_file(args.out, "--out", formats=("json",))
    try:
        check_request(args.speed, args.step_length, args.preset)  # the speed, step length and period bounds
        if args.objective not in OBJECTIVES:
            raise InfeasibleRequest(f"unknown objective {args.objective!r} (known: {', '.join(OBJECTIVES)})")
        warm = load_gait(args.warm_start) if args.warm_start else None
        print(f"optimising a {args.objective} gait at {args.speed:g} m/s (preset {args.preset}"
              + (", HZD-consistent" if args.hzd_consistent else "") + "): CasADi builds the NLP, then IPOPT "
              "solves it from up to 4 initial guesses...", file=sys.stderr, flush=True)
        result = optimize_gait(speed=args.speed, step_length=args.step_length, objective=args.objective,
                               params=_params(args.param), warm_start=warm, preset=args.preset,
                               hzd=args.hzd_consistent)
    except (InfeasibleRequest, GaitError) as exc:
        raise UsageError(str(exc)) from None
    if result.success and args.out is not None and result.gait is not None:
        save_gait(result.gait, args.out)
    out = result.to_json()
    out.pop("attempts")
    out["attempts"] = [{k: v for k, v in a.items()} for a in result.attempts]
    if result.gait is not None:
        out["fit_error"] = result.gait.fit_error
        out["written"] = str(args.out) if args.out is not None else None
    if args.json:
        print_json(out)
    else:
        print(result.message if not result.success else
              f"{result.status}: D = {result.step_length:.4f} m, T = {result.step_period:.4f} s, "
              f"v = {result.speed:.4f} m/s, SCOT = {result.scot:.4f}, J_coup = {result.j_coup:.5f} "
              f"({result.iterations} iterations, {result.solve_time_s:.3f} s); active: {', '.join(result.active)}")
        if args.out is not None and result.success:
            print(f"wrote {args.out}")
    return 0 if result.success else 1


def _passive(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.slope) and 0 < args.slope < 0.5):
        raise UsageError(f"--slope must be a downhill slope in rad, in (0, 0.5), got {args.slope}")
    params = _params(args.param)
    load_model("two-link").parameters(params)  # a bad parameter is refused before SciPy's imports
    from .passive import passive_limit_cycle

    g = passive_limit_cycle(args.slope, params=params)
    mult = [{"re": float(z.real), "im": float(z.imag), "abs": float(abs(z))} for z in g.floquet_multipliers]
    out = {"ok": g.ok, "message": g.message, "slope": args.slope,
           "fixed_point": [float(v) for v in g.fixed_point], "step_length": g.step_length,
           "step_period": g.step_period, "floquet_multipliers": mult, "residual": g.residual}
    if args.json:
        print_json(out)
    else:
        print(g.message)
        print(f"fixed point (post-impact q1, q2, dq1, dq2): {out['fixed_point']}")
        print(f"step length {g.step_length:.4f} m, period {g.step_period:.4f} s")
        print("Floquet multipliers: " + ", ".join(f"{m['re']:+.4f}{m['im']:+.4f}i" for m in mult))
    return 0 if g.ok else 1


def _simulate(args: argparse.Namespace) -> int:
    if args.model != "two-link":
        from .model_walk_cli import simulate_model

        return simulate_model(args)
    from .gait import load_gait
    from .limits import walk_steps_problem

    if args.steps < 0:
        raise UsageError(f"--steps must be >= 0, got {args.steps}")
    problem = walk_steps_problem(args.steps, args.dense)
    if problem is not None:
        raise UsageError(f"--steps {problem}; walk fewer steps (study terrain keeps only the counts)")
    plant, controller = walk_settings(args)
    gait = load_gait(args.gait)
    for option, values in (("--param", plant), ("--controller-param", controller)):
        try:
            gait.numeric_model.parameters({**gait.parameters, **values})
        except ModelError as exc:
            raise UsageError(f"{option}: {exc}") from None
    from .simulate import WalkOptions, walk

    if args.steps > 1000 and not args.json:
        print(f"walking {args.steps:,} steps of {gait.name} ...", file=sys.stderr, flush=True)
    w = walk(gait, args.steps, terrain_sigma=args.terrain_sigma / 100.0, seed=args.seed, dense=args.dense,
             options=WalkOptions(plant=plant, controller=controller, Kp=args.kp, Kd=args.kd,
                                 torque_limit=args.torque_limit))
    if args.json:
        print_json({"gait": gait.name, **w.to_json(dense=args.dense)})
    else:
        print(f"gait {gait.name}: {w.steps_completed} of {args.steps} steps, "
              + (f"fell: {w.reason}" if w.fell else "did not fall"))
        if w.steps:
            print(f"mean step velocity {w.mean_step_velocity:.4f} m/s, mean SCOT {w.mean_scot:.4f}")
    return 0  # a fall is a result (reported), not an error


def _check_model_name(name: str) -> None:
    """Refuse an unknown model before SymPy is imported (seconds)."""
    if name not in MODEL_NAMES:
        raise UsageError(f"unknown model {name!r}; shipped models: {', '.join(MODEL_NAMES)}")


def _symbolic_model(name: str):  # type: ignore[no-untyped-def]
    from derivations.models import MODELS, get_model

    if name not in MODELS:
        raise UsageError(f"unknown model {name!r}; shipped models: {', '.join(MODELS)}")
    return get_model(name)


def _derive(args: argparse.Namespace) -> int:
    _check_model_name(args.model)
    if args.out is not None:
        check_output_file(args.out, "--out")
    from derivations.derive import derive
    from derivations.walkthrough import render

    from .files import atomic_write_text

    model = _symbolic_model(args.model)
    text = render(derive(model), args.format)
    if args.out is None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        atomic_write_text(args.out, text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _export(args: argparse.Namespace) -> int:
    _check_model_name(args.model)
    check_output_dir(args.out, "--out")
    from derivations.codegen import export_files
    from derivations.derive import derive

    from .files import atomic_write_text

    model = _symbolic_model(args.model)
    files = export_files(derive(model), args.lang)
    args.out.mkdir(exist_ok=True)
    for fname, text in files.items():
        atomic_write_text(args.out / fname, text)
    print(f"wrote {len(files)} file(s) to {args.out}: {', '.join(sorted(files))}", file=sys.stderr)
    return 0


def _first_non_finite(value: object, where: str) -> str | None:
    """The key path of the first non-finite number in a nested result, or ``None``."""
    if isinstance(value, dict):
        for k, v in value.items():
            found = _first_non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            found = _first_non_finite(v, f"{where}[{i}]")
            if found:
                return found
    elif isinstance(value, float) and not math.isfinite(value):
        return where
    return None


def _eval(args: argparse.Namespace) -> int:
    import numpy as np

    model = load_model(args.model)
    with np.errstate(all="ignore"):  # a non-finite result is refused below, with one message
        result = model.evaluate(args.q, args.dq, _params(args.param))
    bad = _first_non_finite(result, "")
    if bad is not None:
        raise UsageError(f"{bad} is not finite at this state (q {args.q}, dq {args.dq}): the numbers are beyond "
                         "what double precision can evaluate; give angles and rates of a physical size")
    if args.json:
        print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:>10}: {value}")
    return 0


def _overview_text() -> str:
    return "\n".join([
        "Shipped models: " + ", ".join(MODEL_NAMES),
        "Commands:",
        "  coupling-explorer                                              # the explorer in the browser",
        "  coupling-explorer serve --host 127.0.0.1 --port 8080 --no-browser",
        "  coupling-explorer derive --model two-link --format markdown   # the derivation walkthrough",
        "  coupling-explorer export --model two-link --lang c --out DIR   # generated code",
        "  coupling-explorer eval --model two-link --q 0.4 0.2 --dq -1 1 --json",
        "  coupling-explorer passive --slope 0.0524 --param m=5 --param I=0 --json   # passive walking",
        "  coupling-explorer simulate --gait scot-0.40 --steps 20 --json             # closed-loop walking",
        "  coupling-explorer optimize --objective scot --speed 0.5 --json             # one optimised gait",
        "Outputs (--out, --plot, --csv, --store) are checked before any computation: a file's folder must exist "
        "(folders are never created),",
        "a figure's format is its extension (.png, .svg, .pdf).",
    ])


def _serve(args: argparse.Namespace) -> int:
    from .app import serve

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port} is not a port number (0-65535)")
    return serve(args.host, args.port, open_browser=not args.no_browser)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        if args.command is None:
            args = _parser().parse_args(["serve"])
        handler = {"derive": _derive, "export": _export, "eval": _eval, "passive": _passive,
                   "optimize": _optimize, "feasibility": _feasibility, "simulate": _simulate,
                   "serve": _serve, "study": study_cli.study_command, "floquet": _analysis_cli().floquet_command,
                   "roa": _analysis_cli().roa_command, "reproduce": _analysis_cli().reproduce_command}[args.command]
        return handler(args)
    except (UsageError, ModelError, GaitError, OutputError, InputFileError, JSONInputError) as exc:
        msg = exc.args[0] if exc.args else str(exc)
        print(f"coupling-explorer: error: {msg}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file that cannot be read or written: named, exit 2
        where = f": {exc.filename}" if exc.filename else ""
        print(f"coupling-explorer: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
