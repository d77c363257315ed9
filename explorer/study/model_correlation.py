"""Does coupling predict robustness for the n-DOF bipeds? A grid of optimised gaits of one model, the coupling and
robustness figures of each, and Spearman's rho across them with bootstrap intervals (docs/models-robustness.md).

    python -m explorer.study.model_correlation --model three-link --out DIR [--gaits GDIR] [--speeds 0.30:1.20:0.1]
        [--steps 0.30:0.90:0.1] [--sigma 2] [--terrain-steps 1000] [--seed 0] [--no-solve] [--retry-failed]

1. **The grid** (``GDIR``, default ``DIR/gaits/``; :mod:`.model_grid`): at each speed, with the step length free
   and with each of ``--steps`` fixed where the period allows it, the SCOT-optimal gait by continuation over the
   speed (HZD-consistent, the ``spec`` preset), then the coupling-maximising and -minimising gaits warm-started
   from it. The command resumes: gaits in the folder and candidates in ``DIR/continuation.json`` are not solved
   again; a failed solve is recorded (its reason, iterations and start) in ``DIR/continuation.json`` and
   ``DIR/failed.json``, listed in the summary, not tried again from the same start unless ``--retry-failed``, and
   never stored as a gait.
2. **The figures** (``DIR/gaits.csv``): :func:`explorer.analysis.model_robustness.gait_measures` per gait, the
   terrain figure at ``--sigma`` cm (20 seeded terrains of ``--terrain-steps`` steps). A gait whose row is in
   ``gaits.csv`` with the same seed, noise level and budget is not measured again.
3. **The correlation** (``DIR/summary.json``): Spearman's rho of each coupling figure against each robustness
   figure, over all gaits and per objective; pooled, given the speed, and given the speed and the step length
   (both figures' ranks less their least-squares fit in the ranks of the speed [and the step length]), and within
   a grid point (the ranks less their mean over the point's gaits: the gaits' shapes compared); a 95 %
   percentile cluster bootstrap interval (2,000 resamples of the grid's points, the gaits of a point together,
   seeded). Figures ``DIR/correlation.png`` (coupling against robustness) and ``DIR/scot.png`` (SCOT against the
   speed, the default guesses' solve and the continuation's).

Files are written atomically. Solves take seconds each (three-link); ``nice -n 15`` for the whole grid.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.model_robustness import COUPLING_FIGURES, ROBUSTNESS_FIGURES, gait_measures, spearman_interval
from ..builtin_models import BUILTIN_MODEL_OBJECTIVES
from ..cli_support import UsageError, number_list
from ..files import atomic_write_text
from ..model_gait import MODEL_GAIT_MODELS, load_model_gait
from .model_grid import continuation_rows, grid_points, solve_grid

__all__ = ["DEFAULT_SPEEDS", "DEFAULT_STEPS", "GRID_SIGMA_CM", "GRID_TERRAIN_STEPS", "measure_grid", "correlations",
           "main"]

DEFAULT_SPEEDS = "0.30:1.20:0.1"  # the three-link's feasible range (SCOT, D and T free) by 0.1 m/s
DEFAULT_STEPS = "0.30:0.90:0.1"  # fixed step lengths (m), each where its period D / v is within the bounds
GRID_SIGMA_CM = 2.0  # the grid's terrain noise (cm): at 0.5 and 1 cm many gaits walked the whole budget
GRID_TERRAIN_STEPS = 1000  # the step budget of each terrain trial
SUBSETS = ("all", *BUILTIN_MODEL_OBJECTIVES)
GIVEN = {"pooled": (), "given_speed": ("speed",), "given_speed_and_step": ("speed", "step_length"),
         "within_point": ("point",)}  # the last: ranks less their mean over the gaits of each grid point


def _cell(v: str) -> Any:
    if v in ("True", "False"):
        return v == "True"
    try:
        return float(v)
    except ValueError:
        return v


def measure_grid(out: Path, *, seed: int = 0, sigma_cm: float = GRID_SIGMA_CM, steps: int = GRID_TERRAIN_STEPS,
                 say: Callable[[str], Any] = print, gdir: Path | None = None) -> list[dict[str, Any]]:
    """The figures of every gait in ``gdir`` (default ``out/gaits``; sorted by name), into ``out/gaits.csv``; rows
    of ``out/gaits.csv`` measured with the same seed, noise level and budget, of a gait with the same SCOT, are kept."""
    old: dict[str, dict[str, Any]] = {}
    if (out / "gaits.csv").exists():
        with open(out / "gaits.csv", newline="") as fh:
            old = {r["gait"]: {k: _cell(v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)}
    rows = []
    for path in sorted((out / "gaits" if gdir is None else gdir).glob("*.json")):
        g = load_model_gait(path)
        prev = old.get(g.name)
        if (prev is not None and prev.get("seed") == seed and prev.get("terrain_sigma_cm") == sigma_cm
                and prev.get("terrain_steps_budget") == steps
                and prev.get("scot_file") == float(f"{g.figures.get('scot', math.nan):.6g}")):  # the same gait
            rows.append(prev)
            continue
        row = gait_measures(g, seed=seed, sigma_cm=sigma_cm, steps=steps)
        fixed = g.constraints.get("D_min") if "D_min" in g.constraints.get("narrowed", []) else None
        row.update(objective=str(g.objective["name"]), step_fixed=fixed if fixed is not None else math.nan,
                   point=f"{g.constraints.get('speed', 0.0):.2f}/" + ("free" if fixed is None else f"{fixed:.2f}"),
                   seed=seed, terrain_sigma_cm=sigma_cm, terrain_steps_budget=steps)
        rows.append(row)
        say(f"{g.name}: {'ok' if row['ok'] else row.get('reason', '')}")
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(out / "gaits.csv", buf.getvalue())
    return rows


def _residual(values: Sequence[float], given: Sequence[Sequence[Any]]) -> list[float]:
    """The ranks of ``values`` less their least-squares fit (with an intercept) in the ranks of each ``given``, or
    less their mean over each group when ``given`` is one sequence of labels (strings); over the finite values
    (NaN elsewhere)."""
    from scipy import stats

    va = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(va)
    res = np.full(va.shape, np.nan)
    rv = stats.rankdata(va[ok])
    if len(given) == 1 and isinstance(given[0][0], str):
        labels = np.unique(np.asarray(given[0])[ok], return_inverse=True)[1]
        res[ok] = rv - (np.bincount(labels, rv) / np.bincount(labels))[labels]
        return [float(v) for v in res]
    A = np.column_stack([np.ones(len(rv))] + [stats.rankdata(np.asarray(g, dtype=np.float64)[ok]) for g in given])
    res[ok] = rv - A @ np.linalg.lstsq(A, rv, rcond=None)[0] if given else rv
    return [float(v) for v in res]


def correlations(rows: list[dict[str, Any]], *, seed: int = 0, resamples: int = 2000) -> dict[str, Any]:
    """Spearman's rho with cluster-bootstrap intervals (module docstring) of every coupling figure against every
    robustness figure: ``out[subset][given][f"{coupling} vs {robustness}"]`` for the subsets ``all`` and each
    objective and ``given`` in ``pooled``, ``given_speed``, ``given_speed_and_step`` and (``all`` only)
    ``within_point``. Coupling and robustness both change with the speed and the step length; at a point of the
    grid they change with the gait's shape only (``within_point``: the three gaits of a point compared)."""
    out: dict[str, Any] = {}
    for subset in SUBSETS:
        ok = [r for r in rows if r.get("ok") and subset in ("all", r.get("objective"))]
        groups = [r.get("point", r["gait"]) for r in ok]
        out[subset] = {}
        for given, by in GIVEN.items():
            if len(ok) < 4 + len(by) or (given == "within_point" and subset != "all"):  # one gait a point
                out[subset][given] = {}
                continue
            cond = [[r[b] for r in ok] for b in by]
            res = {f: _residual([r[f] for r in ok], cond) for f in (*COUPLING_FIGURES, *ROBUSTNESS_FIGURES)}
            out[subset][given] = {f"{c} vs {m}": spearman_interval(res[c], res[m], seed=seed, resamples=resamples,
                                                                   groups=groups)
                                  for c in COUPLING_FIGURES for m in ROBUSTNESS_FIGURES}
    return out


def _plot(rows: list[dict[str, Any]], path: Path, model: str) -> None:
    from ..analysis.model_figures import pyplot, save_figure

    plt = pyplot()
    ok = [r for r in rows if r.get("ok")]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    sc = None
    lo, hi = min(r["speed"] for r in ok), max(r["speed"] for r in ok)
    for ax, m in zip(axes, ("area_mean", "margin_min", "terrain_mean_steps")):
        for obj, mk in zip(BUILTIN_MODEL_OBJECTIVES, "os^"):
            sel = [r for r in ok if r["objective"] == obj]
            sc = ax.scatter([r["j_coup_abs"] for r in sel], [r[m] for r in sel], c=[r["speed"] for r in sel],
                            marker=mk, cmap="viridis", vmin=lo, vmax=hi, label=obj, s=18)
        ax.set_xlabel("j_coup_abs (closed-loop cycle)")
        if m.startswith("terrain"):
            ax.set_yscale("log")
            m = f"terrain steps ({ok[0].get('terrain_sigma_cm', '?')} cm)"
        ax.set_ylabel(m)
        ax.grid(alpha=0.3)
    axes[0].legend()
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="speed (m/s)")
    fig.suptitle(f"{model}: coupling against robustness over the grid ({len(ok)} gaits with a stable cycle)")
    save_figure(fig, path)


def _plot_scot(out: Path, path: Path, model: str) -> None:
    """SCOT against the speed per column of the grid: the default guesses' solve (open marks) and the kept one."""
    from ..analysis.model_figures import pyplot, save_figure

    plt = pyplot()
    cols: dict[str, list[tuple[float, float, float]]] = {}
    for r in continuation_rows(out):
        parts = r["gait"].split("-")  # scot-0.60 or scot-0.60-D0.50
        cols.setdefault(parts[2] if len(parts) > 2 else "D free", []).append((float(parts[1]), r["default"],
                                                                              r["kept"]))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, pts) in enumerate(sorted(cols.items())):
        if all(math.isnan(q[2]) for q in pts):  # no gait at any speed of this step length: left out (failed.json)
            continue
        pts.sort()
        color, text = f"C{i}", label if label == "D free" else f"D = {label[1:]} m"
        ax.plot([p[0] for p in pts], [p[2] for p in pts], "-o", color=color, ms=4, label=text)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "x", color=color, ms=6)
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("SCOT")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"{model}: SCOT-optimal gaits, default guesses (x) and continuation (line)")
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m explorer.study.model_correlation", description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, choices=MODEL_GAIT_MODELS)
    ap.add_argument("--out", required=True, help="the study's folder (created; resumed when it exists)")
    ap.add_argument("--speeds", default=DEFAULT_SPEEDS, help=f"START:STOP:STEP or a comma list (default "
                    f"{DEFAULT_SPEEDS} m/s)")
    ap.add_argument("--steps", default=DEFAULT_STEPS, help=f"fixed step lengths, START:STOP:STEP or a comma list, "
                    f"or 'none' for free step lengths only (default {DEFAULT_STEPS} m)")
    ap.add_argument("--sigma", type=float, default=GRID_SIGMA_CM, help=f"terrain noise in cm (default "
                    f"{GRID_SIGMA_CM})")
    ap.add_argument("--terrain-steps", type=int, default=GRID_TERRAIN_STEPS, help=f"step budget of a terrain trial "
                    f"(default {GRID_TERRAIN_STEPS})")
    ap.add_argument("--seed", type=int, default=0, help="terrains and bootstrap (default 0)")
    ap.add_argument("--gaits", help="the folder of the grid's gait files (default OUT/gaits)")
    ap.add_argument("--no-solve", action="store_true", help="measure the gaits already in the folder")
    ap.add_argument("--retry-failed", action="store_true", help="solve again what continuation.json records as "
                    "failed (default: a resumed run skips it)")
    a = ap.parse_args(argv)
    try:
        speeds = number_list(a.speeds, "--speeds")
        steps = [] if a.steps.strip().lower() == "none" else number_list(a.steps, "--steps")
        points = grid_points(a.model, speeds, steps)
    except (UsageError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not speeds or not all(math.isfinite(v) and 0.05 <= v <= 3.0 for v in speeds):
        print("error: --speeds must be numbers of m/s in [0.05, 3]", file=sys.stderr)
        return 2
    if not (math.isfinite(a.sigma) and 0.0 < a.sigma <= 10.0):
        print("error: --sigma must be a noise level in cm in (0, 10]", file=sys.stderr)
        return 2
    if not 1 <= a.terrain_steps <= 100_000:
        print("error: --terrain-steps must be a step budget in [1, 100000]", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    gdir = Path(a.gaits) if a.gaits else None
    if not a.no_solve:
        solve_grid(a.model, points, out, gdir=gdir, retry_failed=a.retry_failed)
    rows = measure_grid(out, seed=a.seed, sigma_cm=a.sigma, steps=a.terrain_steps, gdir=gdir)
    failed = json.loads((out / "failed.json").read_text()) if (out / "failed.json").exists() else []
    summary = {"model": a.model, "seed": a.seed, "terrain_sigma_cm": a.sigma, "terrain_steps": a.terrain_steps,
               "gaits": len(rows),
               "points": len({r.get("point") for r in rows}), "failed": len(failed),
               "failed_solves": [{k: f[k] for k in ("gait", "start", "iterations", "message") if k in f}
                                 for f in failed],
               "stable": sum(bool(r.get("ok")) for r in rows),
               "terrain_at_budget": sum(int(r.get("terrain_completed", 0) or 0) for r in rows if r.get("ok")),
               "not_measured": [{"gait": r["gait"], "reason": r.get("reason", "")} for r in rows if not r.get("ok")],
               "correlations": correlations(rows, seed=a.seed)}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    if summary["stable"]:
        _plot(rows, out / "correlation.png", a.model)
    if (out / "continuation.json").exists():
        _plot_scot(out, out / "scot.png", a.model)
    print(f"{summary['stable']} of {len(rows)} gaits measured; {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
