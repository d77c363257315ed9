"""Gait optimisation speed: one SCOT-optimal gait, warm problem (NLP built once), median of 5 solves.

Project: the collocation NLP on CasADi SX graphs (:func:`explorer.optimize.nlp`).
Baseline, in the same process and on the same NLP: the same transcription on CasADi MX graphs
(matrix expressions, the usual ``casadi.Opti``-style build without expansion to SX).
The issue's target, "the SCOT-optimal gait at 0.75 m/s in under 0.15 s", is measured at the
built-in speed, 0.40 m/s, because no gait exists at 0.75 m/s under Table II (see
``coupling-explorer feasibility``); the time spent proving 0.75 m/s infeasible is printed too.

Both modes (``--modes``, on by default): for each built-in objective at 0.40 m/s, the solve without
the virtual constraint (cold, from the heuristic guesses) and the HZD-consistent solve
(``hzd=True``, warm-started from it, as ``python -m explorer.builtin`` does): IPOPT time, total
time of ``optimize_gait``, the NLP's build time, and the ratio HZD / free.
``solve`` is IPOPT alone; ``total`` adds the NumPy re-check of every constraint, the dense samples,
the Bezier fit and the figures (what ``optimize_gait`` returns).

Grid projection (``--grid-sample N``, default 40): N points drawn with a fixed seed from the
default grid of docs/methods.md#gait-optimisation (4,764 gaits), each solved as ``study grid`` does (feasibility
screen, no warm start, so an upper bound), the per-gait time distribution by outcome, and the
projected time of the whole grid on 2 workers *without* the speed screen (the per-point-only
baseline). The whole grid with the speed screen is run by ``benchmarks/grid.py``. Target (issue
4): the default grid in 15 minutes.

n-DOF models (``--models``): the SCOT gait solve of ``three-link`` and ``five-link`` (HZD-consistent, the
NLP built once, IPOPT from the same heuristic guess each time: median of ``--repeats``, wall and CPU time)
beside the two-link's (SX) on the same terms. Targets (issue 16): three-link < 1 s, five-link < 5 s.
``--models-only`` skips everything else.

Several starts (``--starts K``, with ``--models`` or ``--models-only``, instead of the forms above): the iteration
count of the five-link's HZD solve moves between 47 and 115 when the start or the graph changes at the level of
rounding, so one start's median does not rank an option. The default NLP and each of ``--variants`` (default
``previous``, the NLP's default before: no shared subexpressions, MUMPS with its scalings), alternated, one solve of
each per start, so that they share the load, from the start of the solve (the heuristic guess, or the free solve
where the model starts from it) and ``K`` perturbations of it (``--seed``; every variable moved by ``--spread``
times its size, at least 1e-3, relative, within its bounds): per start the iterations, CPU time and objective; per
variant the median and range of both and the CPU time an iteration split into IPOPT's function evaluations
(``t_proc_nlp_*`` of ``solver.stats()``: f, g, grad_f, jac_g, hess_l) and the rest (the linear solver, MUMPS, and
IPOPT's own work). Besides the NLP's variants, ``projected`` starts from the free solve projected onto its fitted
virtual constraints, ``unprojected`` from the free solve as it is (the default's, ``NDOF_PROJECT_START``),
``blas-threads`` runs CasADi's OpenBLAS at its own thread count instead of one; the largest residual of the
virtual-constraint rows and the largest violation of any row at both starts are printed.

Usage: ``python benchmarks/optimize.py [--repeats 5] [--grid-sample 40] [--seed 0] [--no-modes] [--models]
[--models-only] [--starts K] [--variants previous,plain,...] [--spread 1e-3]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.builtin import BUILTIN_OBJECTIVES, BUILTIN_SPEED  # noqa: E402
from explorer.model import load_model  # noqa: E402
from explorer.optimize import optimize_gait, transcription  # noqa: E402
from explorer.optimize.guesses import guess_swing, initial_clearance_weights  # noqa: E402
from explorer.optimize.hzd import HZD_DEGREE  # noqa: E402
from explorer.optimize.nlp import pack  # noqa: E402


def solve_only(symbolic: str, speed: float, repeats: int) -> tuple[float, float, int]:
    """Build time, median IPOPT time and iterations of the raw NLP from the default guess."""
    t0 = time.perf_counter()
    tr = transcription("scot", "spec", False, symbolic)
    build = time.perf_counter() - t0
    p = load_model("two-link").parameters()
    X0, U0 = guess_swing(0.75, speed * 0.75, 1.0)
    z0 = pack(tr, 0.75, X0, U0, p)
    W = initial_clearance_weights()
    P = np.concatenate([p, [speed, 0.0], W])
    times = []
    iters = 0
    for _ in range(repeats):
        t = time.perf_counter()
        tr.solver(x0=z0, p=P, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg, ubg=tr.ubg)
        times.append(time.perf_counter() - t)
        iters = int(tr.solver.stats()["iter_count"])
        assert tr.solver.stats()["success"], tr.solver.stats()["return_status"]
    return build, statistics.median(times), iters


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--grid-sample", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-modes", action="store_true", help="skip the free / HZD-consistent comparison")
    ap.add_argument("--models", action="store_true", help="also the three-link and five-link SCOT solves")
    ap.add_argument("--models-only", action="store_true", help="only the n-DOF comparison")
    ap.add_argument("--model-list", default="three-link,five-link", help="the n-DOF models to time (comma list)")
    ap.add_argument("--starts", type=int, default=0, help="n-DOF: the default and --variants from K perturbed starts")
    ap.add_argument("--variants", default="previous", help=f"with --starts: of {', '.join(VARIANTS)}")
    ap.add_argument("--spread", type=float, default=1e-3, help="with --starts: the relative size of a perturbation")
    args = ap.parse_args()
    if (args.models or args.models_only) and args.starts > 0:
        for model in args.model_list.split(","):
            ndof_starts(model, args.starts, args.seed, tuple(v for v in args.variants.split(",") if v), args.spread)
    elif args.models or args.models_only:
        ndof_models(args.repeats, tuple(args.model_list.split(",")))
    if args.models_only:
        return 0
    speed = BUILTIN_SPEED
    if not args.no_modes:
        both_modes(speed)
    print(f"SCOT-optimal gait at {speed} m/s, D and T free, 30 elements x degree 3 (Radau), median of {args.repeats}")
    b_sx, t_sx, it_sx = solve_only("SX", speed, args.repeats)
    b_mx, t_mx, it_mx = solve_only("MX", speed, args.repeats)
    print(f"  project  (SX): build {b_sx:6.2f} s, solve {t_sx * 1e3:8.1f} ms ({it_sx} iterations)")
    print(f"  baseline (MX): build {b_mx:6.2f} s, solve {t_mx * 1e3:8.1f} ms ({it_mx} iterations)")
    print(f"  ratio baseline / project: {t_mx / t_sx:.1f}x;  target < 150 ms: {'met' if t_sx < 0.15 else 'NOT met'}")
    totals, solves = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        r = optimize_gait(speed=speed, objective="scot")
        totals.append(time.perf_counter() - t)
        solves.append(r.solve_time_s)
        assert r.success, r.message
    print(f"  optimize_gait: median total {statistics.median(totals) * 1e3:.1f} ms, of which IPOPT "
          f"{statistics.median(solves) * 1e3:.1f} ms (with the early-heel-strike re-solves)")
    t = time.perf_counter()
    r = optimize_gait(speed=0.75, objective="scot")
    print(f"  0.75 m/s under Table II: {r.status} after {len(r.attempts)} attempts, {time.perf_counter() - t:.2f} s")
    if args.grid_sample > 0:
        grid_projection(args.grid_sample, args.seed)
    return 0


def _median_solve(solve: Callable[[], Any], repeats: int) -> tuple[float, float, int, bool]:
    """Median wall and CPU time of ``repeats`` calls of ``solve`` (returning the solver), its iterations, success."""
    walls, cpus = [], []
    stats: dict[str, Any] = {}
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        solver = solve()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
        stats = solver.stats()
    return statistics.median(walls), statistics.median(cpus), int(stats["iter_count"]), bool(stats["success"])


_SCALED = (("ipopt.mumps_permuting_scaling", 7), ("ipopt.mumps_scaling", 77))  # IPOPT's defaults
VARIANTS: dict[str, dict[str, Any]] = {
    "previous": {"cse": False, "options": _SCALED},  # the default before: the graph as built, MUMPS's scalings on
    "plain": {"cse": False},  # the graph as built (no shared subexpressions)
    "scaled": {"options": _SCALED},  # MUMPS with its scalings of the KKT matrix
    "permuted": {"options": (("ipopt.mumps_permuting_scaling", 7),)},  # MUMPS's permuting scaling only
    "amd": {"options": (("ipopt.mumps_pivot_order", 0),)},  # MUMPS's AMD ordering (default: its choice)
    "projected": {"start": "projected"},  # the free solve's start projected onto its virtual constraints
    "unprojected": {"start": "free"},  # the free solve's start as it is
    "blas-threads": {"threads": True},  # CasADi's OpenBLAS at its own thread count (not one thread)
}
"""The NLP variants ``--starts`` compares with the default (keyword arguments of ``ndof_transcription``)."""

_FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def _start_of(model: str, v: float, project: bool | None = None) -> tuple[Any, Any, np.ndarray]:
    """The transcription's parameters and the start of the HZD-consistent SCOT solve at ``v`` (as
    ``optimize_model_gait``: for a model that starts from the free solve, that solve, projected onto its fitted
    virtual constraints if ``project``, ``None``: as the driver's ``NDOF_PROJECT_START``)."""
    from explorer.optimize.ndof_driver import _guesses, _pack, _projected
    from explorer.optimize.ndof_models import model_spec
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription

    spec = model_spec(model)
    P = np.concatenate([spec.numpy.DEFAULTS, [v]])
    start = _free_solve(model, v).gait if spec.hzd_from_free else None
    tr = ndof_transcription(model, "scot", "spec", NDOF_HZD_DEGREE)
    _label, T0, Xg, Ug, Ag = _guesses(model, v, spec.limits("spec"), start, NDOF_HZD_DEGREE)[0]
    from explorer.optimize.ndof_driver import NDOF_PROJECT_START

    if (NDOF_PROJECT_START if project is None else project) and start is not None:
        return tr, P, _projected(tr, T0, Xg, Ag, P[:-1])
    return tr, P, _pack(tr, T0, Xg, Ug, Ag, P[:-1])


@lru_cache(maxsize=4)
def _free_solve(model: str, v: float) -> Any:
    from explorer.optimize.ndof_driver import optimize_model_gait

    free = optimize_model_gait(model, v, "scot", hzd=0)
    assert free.gait is not None, free.message
    return free


def _hzd_residual(tr: Any, z: np.ndarray, P: np.ndarray) -> str:
    """The largest residual of the virtual-constraint rows (at and between the points, impact invariance) at ``z``
    and the largest violation of any row, with its name."""
    g = np.array(tr.solver.get_function("nlp_g")(z, P)).ravel()
    rows = [i for i, name in enumerate(tr.g_names) if name in _HZD_ROWS]
    viol = np.maximum(tr.lbg - g, g - tr.ubg)
    worst = int(np.argmax(viol))
    return (f"{float(np.max(np.abs(g[rows]))) if rows else 0.0:.3g}, of all rows {viol[worst]:.3g} "
            f"({tr.g_names[worst]})")


_HZD_ROWS = ("virtual-constraint", "virtual-constraint-between", "impact-invariance")


def ndof_starts(model: str, starts: int, seed: int, variants: tuple[str, ...], spread: float = 1e-3) -> None:
    """The default NLP and each variant from the start of the solve and ``starts`` perturbations of it: per start
    the iterations, CPU time and objective, per variant the median and range, the CPU time an iteration by part."""
    import os

    from explorer.optimize.ndof_driver import NDOF_ONE_BLAS_THREAD, NDOF_PROJECT_START
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription
    from explorer.optimize.ndof_start import one_blas_thread

    v = 0.5
    unknown = [x for x in variants if x not in VARIANTS]
    if unknown:
        raise SystemExit(f"--variants: unknown {', '.join(unknown)} (known: {', '.join(VARIANTS)})")
    tr0, P, z0 = _start_of(model, v, project=True)
    z_free = _start_of(model, v, project=False)[2]
    print(f"  {model}: largest residual of the virtual-constraint rows at the projected start "
          f"{_hzd_residual(tr0, z0, P)}"
          f"; at the free solve's {_hzd_residual(tr0, z_free, P)}", flush=True)
    trs = {"default": tr0}
    own = "projected" if NDOF_PROJECT_START else "free"
    how = {"default": {"start": own, "threads": False}}
    for name in variants:
        kw = {k: val for k, val in VARIANTS[name].items() if k not in ("start", "threads")}
        how[name] = {"start": VARIANTS[name].get("start", own), "threads": VARIANTS[name].get("threads", False)}
        if not kw:
            trs[name] = tr0
            continue
        t = time.process_time()
        trs[name] = ndof_transcription(model, "scot", "spec", NDOF_HZD_DEGREE, None, "exact", **kw)
        print(f"  {model} {name}: built in {time.process_time() - t:.1f} s CPU", flush=True)
    rng = np.random.default_rng(seed)
    noise = [np.zeros(z0.size)] + [rng.standard_normal(z0.size) for _ in range(starts)]

    def start(base: np.ndarray, e: np.ndarray) -> np.ndarray:
        return np.clip(base + spread * np.maximum(np.abs(base), 1e-3) * e, tr0.lbz, tr0.ubz)

    rows: dict[str, list[dict[str, Any]]] = {name: [] for name in trs}
    print(f"{model} HZD-consistent SCOT at {v} m/s from {len(noise)} starts (the solve's start and {starts} perturbed "
          f"by {spread:g}, seed {seed}), CPU s (load {os.getloadavg()[0]:.1f})")
    for k, e in enumerate(noise):
        line = []
        for name, tr in trs.items():
            z = start(z0 if how[name]["start"] == "projected" else z_free, e)
            c = time.process_time()
            with one_blas_thread(NDOF_ONE_BLAS_THREAD and not how[name]["threads"]):
                sol = tr.solver(x0=z, p=P, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg, ubg=tr.ubg)
            cpu = time.process_time() - c
            st = tr.solver.stats()
            parts = {f: float(st.get(f"t_proc_{f}", 0.0)) for f in _FUNCTIONS}
            rows[name].append({"cpu": cpu, "it": int(st["iter_count"]), "f": float(sol["f"]),
                               "ok": bool(st["success"]), **parts})
            line.append(f"{name} {cpu:6.2f} s {int(st['iter_count']):4d} it{'' if st['success'] else ' FAILED'}")
        print(f"  start {k}: " + ";  ".join(line) + f"  (load {os.getloadavg()[0]:.1f})", flush=True)
    base = rows["default"]
    for name, rs in rows.items():
        cpu, its = [r["cpu"] for r in rs], [r["it"] for r in rs]
        per_it = {f: statistics.median(r[f] / max(r["it"], 1) for r in rs) * 1e3 for f in _FUNCTIONS}
        rest = statistics.median((r["cpu"] - sum(r[f] for f in _FUNCTIONS)) / max(r["it"], 1) for r in rs) * 1e3
        df = max(abs(r["f"] - b["f"]) / abs(b["f"]) for r, b in zip(rs, base))
        print(f"  {name:>13}: CPU median {statistics.median(cpu):6.2f} s ({min(cpu):.2f}-{max(cpu):.2f}), iterations "
              f"median {statistics.median(its):g} ({min(its)}-{max(its)}), solved "
              f"{sum(r['ok'] for r in rs)}/{len(rs)}; "
              f"an iteration {statistics.median(c / max(i, 1) for c, i in zip(cpu, its)) * 1e3:.1f} ms: "
              + ", ".join(f"{f[4:]} {t:.1f}" for f, t in per_it.items()) + f", linear solver and IPOPT {rest:.1f}; "
              f"objective vs the default's within {df:.1e} (relative)")


def ndof_models(repeats: int, models: tuple[str, ...] = ("three-link", "five-link")) -> None:
    """The SCOT solve of each n-DOF model beside the two-link's: build once, then the median of ``repeats``."""
    import os

    from explorer.optimize.ndof_driver import _guesses, _pack, optimize_model_gait
    from explorer.optimize.ndof_models import model_spec
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription

    print(f"SCOT gait solve, warm problem (NLP built once), from the heuristic guess, median of {repeats} "
          f"(load {os.getloadavg()[0]:.1f})")
    speed = BUILTIN_SPEED
    p2 = load_model("two-link").parameters()
    X0, U0 = guess_swing(0.75, speed * 0.75, 1.0)
    P2 = np.concatenate([p2, [speed, 0.0], initial_clearance_weights()])
    for hzd in (0, HZD_DEGREE):
        t = time.perf_counter()
        tr2 = transcription("scot", "spec", False, "SX", hzd=hzd)
        b2 = time.perf_counter() - t
        z2 = pack(tr2, 0.75, X0, U0, p2)
        w, c, it, ok = _median_solve(lambda: (tr2.solver(x0=z2, p=P2, lbx=tr2.lbz, ubx=tr2.ubz, lbg=tr2.lbg,
                                                         ubg=tr2.ubg), tr2.solver)[1], repeats)
        print(f"  {'two-link':>10} ({'HZD' if hzd else 'free'}, {speed} m/s): build {b2:6.2f} s, solve median {w:6.3f} "
              f"s wall, {c:6.3f} s CPU ({it} iterations, {'solved' if ok else 'NOT solved'})")
    from explorer.builtin_models import BUILTIN_MODEL_SPEEDS
    from explorer.model_gait import load_model_gait

    for model, target in (("three-link", 1.0), ("five-link", 5.0)):
        if model not in models:
            continue
        v = 0.5
        spec = model_spec(model)
        P = np.concatenate([spec.numpy.DEFAULTS, [v]])
        start = None
        if spec.hzd_from_free:  # the HZD solve starts from the free one (as optimize_model_gait does)
            free = optimize_model_gait(model, v, "scot", hzd=0)
            assert free.gait is not None, free.message
            start = free.gait
        res = {}
        # the forms of the dynamics and of the Hessian; the baseline is the explicit form with the exact Hessian.
        # "plain": the graph as built, without the default's shared subexpressions (cse=False), alternated with the
        # default so that both see the same load; "MUMPS with its scalings": not the default's NDOF_LINEAR_SOLVER
        forms = {(False, "exact", ""): {}, (True, "exact", ""): {},
                 (spec.implicit, "exact", "plain"): {"cse": False},
                 (spec.implicit, "exact", "MUMPS with its scalings"): {"options": _SCALED},
                 (spec.implicit, "limited-memory", ""): {}}
        for (implicit, hessian, tag), kw in forms.items():
            t = time.perf_counter()
            tr = ndof_transcription(model, "scot", "spec", NDOF_HZD_DEGREE, implicit, hessian, **kw)
            b = time.perf_counter() - t
            _label, T0, Xg, Ug, Ag = _guesses(model, v, spec.limits("spec"), start, NDOF_HZD_DEGREE)[0]
            z0 = _pack(tr, T0, Xg, Ug, Ag, P[:-1])
            if tag == "plain":  # alternated with the default, one solve each per round
                default_tr = ndof_transcription(model, "scot", "spec", NDOF_HZD_DEGREE, implicit, hessian)
                pair = [_median_solve(lambda: (x.solver(x0=z0, p=P, lbx=x.lbz, ubx=x.ubz, lbg=x.lbg, ubg=x.ubg),
                                               x.solver)[1], 1) for _ in range(repeats) for x in (default_tr, tr)]
                shared, plain = pair[0::2], pair[1::2]
                cs, cp = statistics.median(r[1] for r in shared), statistics.median(r[1] for r in plain)
                print(f"  {model:>10} (HZD, {v} m/s, alternated, CPU median of {repeats}): common subexpressions "
                      f"shared (the default) {cs:6.3f} s ({shared[-1][2]} iterations), the graph as built {cp:6.3f} s "
                      f"({plain[-1][2]} iterations): {cp / cs:.2f}x")
                continue
            w, c, it, ok = _median_solve(lambda: (tr.solver(x0=z0, p=P, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg,
                                                            ubg=tr.ubg), tr.solver)[1], repeats)
            if not tag:
                res[(implicit, hessian)] = c
            default = implicit == spec.implicit and hessian == "exact" and not tag
            form = f"{'implicit' if implicit else 'explicit'} dynamics, {hessian} Hessian" + (f", {tag}" if tag else "")
            verdict = f"; the default, target < {target:g} s: {'met' if c < target else 'NOT met'} (CPU)"
            print(f"  {model:>10} (HZD, {v} m/s, {form}): build {b:6.2f} s, solve median {w:6.3f} s wall, {c:6.3f} s "
                  f"CPU ({it} iterations, {'solved' if ok else 'NOT solved'})" + (verdict if default else ""))
        print(f"  {model:>10}: ratio explicit / implicit (CPU) {res[(False, 'exact')] / res[(True, 'exact')]:.2f}x")
        # warm start: the default NLP from the built-in SCOT gait at another speed (what a sweep or a study does)
        vb = BUILTIN_MODEL_SPEEDS[model]
        warm = load_model_gait(f"{model}/scot-{vb:.2f}")
        vw = round(vb + 0.1, 2)
        tr = ndof_transcription(model, "scot", "spec", NDOF_HZD_DEGREE)
        Pw = np.concatenate([spec.numpy.DEFAULTS, [vw]])
        _label, T0, Xg, Ug, _A = _guesses(model, vw, spec.limits("spec"), warm, NDOF_HZD_DEGREE)[0]
        z0 = _pack(tr, T0, Xg, Ug, warm.alpha, Pw[:-1])
        w, c, it, ok = _median_solve(lambda: (tr.solver(x0=z0, p=Pw, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg,
                                                        ubg=tr.ubg), tr.solver)[1], repeats)
        print(f"  {model:>10} (HZD, {vw} m/s, warm-started from the built-in scot-{vb:.2f}): solve median {w:6.3f} s "
              f"wall, {c:6.3f} s CPU ({it} iterations, {'solved' if ok else 'NOT solved'})")


def both_modes(speed: float) -> None:
    """Solve time without and with the virtual constraint in the NLP, per built-in objective."""
    print(f"Free vs HZD-consistent solves at {speed} m/s (D and T free; HZD warm-started from the free solve)")
    for consistent in (False, True):  # the NLPs' build times, once each (cached afterwards)
        t = time.perf_counter()
        for objective in BUILTIN_OBJECTIVES:
            # optimize_gait's key
            transcription(objective, "spec", False, watch=False, hzd=HZD_DEGREE if consistent else 0)
        print(f"  build of the {len(BUILTIN_OBJECTIVES)} NLPs {'HZD-consistent' if consistent else 'free':>15}: "
              f"{time.perf_counter() - t:.2f} s")
    for objective in BUILTIN_OBJECTIVES:
        t = time.perf_counter()
        free = optimize_gait(speed=speed, objective=objective)
        t_free = time.perf_counter() - t
        assert free.success, free.message
        t = time.perf_counter()
        hzd = optimize_gait(speed=speed, objective=objective, warm_start=free, hzd=True)
        t_hzd = time.perf_counter() - t
        assert hzd.success, hzd.message
        assert free.gait is not None and hzd.gait is not None
        print(f"  {objective:>12}: free IPOPT {free.solve_time_s:6.2f} s (total {t_free:6.2f} s, fit error "
              f"{free.gait.fit_error:.1e} rad, SCOT {free.scot:.4f}); HZD IPOPT {hzd.solve_time_s:6.2f} s (total "
              f"{t_hzd:6.2f} s, fit error {hzd.gait.fit_error:.1e} rad, SCOT {hzd.scot:.4f}); "
              f"ratio HZD / free {hzd.solve_time_s / free.solve_time_s:.1f}x")


def grid_projection(n: int, seed: int) -> None:
    from explorer.study.grid import GridSpec

    points = GridSpec().points()
    rng = np.random.default_rng(seed)
    sample = [points[i] for i in rng.choice(len(points), size=min(n, len(points)), replace=False)]
    by_outcome: dict[str, list[float]] = {}
    for pt in sample:
        t = time.perf_counter()
        r = optimize_gait(speed=pt.speed, step_length=pt.step_length, objective="scot", screen=True)
        by_outcome.setdefault("solved" if r.success else r.status, []).append(time.perf_counter() - t)
    print(f"\nGrid sample: {len(sample)} of {len(points)} points of the default grid (seed {seed}), screened, cold")
    total = 0.0
    for outcome, times in sorted(by_outcome.items()):
        q = np.percentile(times, [10, 50, 90])
        total += sum(times)
        print(f"  {outcome:>20}: {len(times):3d} points, per gait p10 {q[0]:.2f} s, median {q[1]:.2f} s, "
              f"p90 {q[2]:.2f} s")
    mean = total / len(sample)
    print(f"  mean {mean:.2f} s per gait -> projected default grid {mean * len(points) / 2 / 60:.0f} min on 2 workers "
          f"(per point only, no speed screen; target 15 min)")


if __name__ == "__main__":
    sys.exit(main())
