"""Does coupling predict robustness for the n-DOF bipeds? A grid of optimised gaits of one model, the coupling and
robustness figures of each, and Spearman's rho across them with bootstrap intervals (docs/models-robustness.md).

    python -m explorer.study.model_correlation --model three-link --out DIR [--gaits GDIR] [--speeds 0.30:1.20:0.1]
        [--seed 0]

1. **The grid** (``GDIR``, default ``DIR/gaits/``): at each speed the SCOT-optimal gait (D and T free,
   HZD-consistent, the ``spec`` preset), then the coupling-maximising and the coupling-minimising gait
   warm-started from it (the built-in gaits' recipe, :func:`explorer.builtin_models.generate_model`). A gait
   already in the folder is not solved again (the command resumes); a failed solve is recorded in
   ``DIR/failed.json`` and never stored as a gait.
2. **The figures** (``DIR/gaits.csv``): :func:`explorer.analysis.model_robustness.gait_measures` per gait.
3. **The correlation** (``DIR/summary.json``): Spearman's rho of each coupling figure against each robustness
   figure, over all gaits with a stable cycle and over the SCOT-optimal ones alone, with a 95 % percentile
   bootstrap interval (2,000 resamples, seeded), and ``DIR/correlation.png``.

Files are written atomically. Solves take seconds each (three-link); ``nice -n 15`` for the whole grid.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ..analysis.model_robustness import COUPLING_FIGURES, ROBUSTNESS_FIGURES, gait_measures, spearman_interval
from ..builtin_models import BUILTIN_MODEL_OBJECTIVES
from ..cli_support import UsageError, number_list
from ..files import atomic_write_text
from ..model_gait import MODEL_GAIT_MODELS, ModelGait, load_model_gait, model_gait_text

__all__ = ["DEFAULT_SPEEDS", "solve_grid", "measure_grid", "correlations", "main"]

DEFAULT_SPEEDS = "0.30:1.20:0.1"  # the three-link's feasible range (SCOT, D and T free) by 0.1 m/s


def _name(objective: str, speed: float) -> str:
    return f"{objective}-{speed:.2f}"


def solve_grid(model: str, speeds: list[float], out: Path, say: Any = print, gdir: Path | None = None
               ) -> list[dict[str, Any]]:
    """Solve the missing gaits of the grid into ``gdir`` (default ``out/gaits``); returns the failures (also in
    ``out/failed.json``)."""
    from ..optimize.ndof_driver import optimize_model_gait

    gdir = out / "gaits" if gdir is None else gdir
    gdir.mkdir(parents=True, exist_ok=True)
    failed: list[dict[str, Any]] = []
    for v in speeds:
        warm: ModelGait | None = None
        for objective in BUILTIN_MODEL_OBJECTIVES:
            name = _name(objective, v)
            path = gdir / f"{name}.json"
            if path.exists():
                g = load_model_gait(path)
                warm = g if objective == "scot" else warm
                continue
            if objective != "scot" and warm is None:
                failed.append({"gait": name, "message": "no SCOT gait at this speed to warm-start from"})
                continue
            r = optimize_model_gait(model, v, objective, warm_start=warm, name=name)
            if not r.success or r.gait is None:
                failed.append({"gait": name, "message": r.message})
                say(f"{model} {name}: failed ({r.message})")
                continue
            atomic_write_text(path, model_gait_text(r.gait))
            say(f"{model} {name}: solved")
            if objective == "scot":
                warm = r.gait
    atomic_write_text(out / "failed.json", json.dumps(failed, indent=1) + "\n")
    return failed


def measure_grid(out: Path, *, seed: int = 0, say: Any = print, gdir: Path | None = None) -> list[dict[str, Any]]:
    """The figures of every gait in ``gdir`` (default ``out/gaits``; sorted by name), into ``out/gaits.csv``."""
    rows = []
    for path in sorted((out / "gaits" if gdir is None else gdir).glob("*.json")):
        g = load_model_gait(path)
        row = gait_measures(g, seed=seed)
        row["objective"] = g.name.rsplit("-", 1)[0]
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


def _speed_residual(values: list[float], speeds: list[float]) -> list[float]:
    """The ranks of ``values`` less their least-squares line in the ranks of the speed (for a partial rho)."""
    rv, rs = stats.rankdata(values), stats.rankdata(speeds)
    slope, intercept = np.polyfit(rs, rv, 1)
    return [float(v) for v in rv - (slope * rs + intercept)]


def correlations(rows: list[dict[str, Any]], *, seed: int = 0) -> dict[str, Any]:
    """Spearman's rho with bootstrap intervals of every coupling figure against every robustness figure, over all
    gaits and the SCOT ones; and over all gaits the partial rho given the speed (both figures' ranks less their
    linear fit in the speed's rank): coupling and robustness both change with the speed."""
    out: dict[str, Any] = {}
    for subset, keep in (("all", lambda r: True), ("scot", lambda r: r["objective"] == "scot")):
        ok = [r for r in rows if r.get("ok") and keep(r)]
        out[subset] = {f"{c} vs {m}": spearman_interval([r[c] for r in ok], [r[m] for r in ok], seed=seed)
                       for c in COUPLING_FIGURES for m in ROBUSTNESS_FIGURES}
    ok = [r for r in rows if r.get("ok")]
    v = [r["speed"] for r in ok]
    out["all_given_speed"] = {f"{c} vs {m}": spearman_interval(_speed_residual([r[c] for r in ok], v),
                                                               _speed_residual([r[m] for r in ok], v), seed=seed)
                              for c in COUPLING_FIGURES for m in ROBUSTNESS_FIGURES} if len(ok) >= 4 else {}
    return out


def _plot(rows: list[dict[str, Any]], path: Path, model: str) -> None:
    from ..analysis.model_figures import pyplot, save_figure

    plt = pyplot()
    ok = [r for r in rows if r.get("ok")]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    sc = None
    for ax, m in zip(axes, ("area_mean", "margin_min", "terrain_mean_steps")):
        for obj, mk in zip(BUILTIN_MODEL_OBJECTIVES, "os^"):
            sel = [r for r in ok if r["objective"] == obj]
            sc = ax.scatter([r["j_coup_abs"] for r in sel], [r[m] for r in sel], c=[r["speed"] for r in sel],
                            marker=mk, cmap="viridis", vmin=0.3, vmax=1.2, label=obj)
        ax.set_xlabel("j_coup_abs (closed-loop cycle)")
        ax.set_ylabel(m)
        ax.grid(alpha=0.3)
    axes[0].legend()
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="speed (m/s)")
    fig.suptitle(f"{model}: coupling against robustness over the grid ({len(ok)} gaits with a stable cycle)")
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m explorer.study.model_correlation", description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, choices=MODEL_GAIT_MODELS)
    ap.add_argument("--out", required=True, help="the study's folder (created; resumed when it exists)")
    ap.add_argument("--speeds", default=DEFAULT_SPEEDS, help=f"START:STOP:STEP or a comma list (default "
                    f"{DEFAULT_SPEEDS} m/s)")
    ap.add_argument("--seed", type=int, default=0, help="terrains and bootstrap (default 0)")
    ap.add_argument("--gaits", help="the folder of the grid's gait files (default OUT/gaits)")
    ap.add_argument("--no-solve", action="store_true", help="measure the gaits already in the folder")
    a = ap.parse_args(argv)
    try:
        speeds = number_list(a.speeds, "--speeds")
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not speeds or not all(math.isfinite(v) and 0.05 <= v <= 3.0 for v in speeds):
        print("error: --speeds must be numbers of m/s in [0.05, 3]", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    gdir = Path(a.gaits) if a.gaits else None
    if not a.no_solve:
        solve_grid(a.model, speeds, out, gdir=gdir)
    rows = measure_grid(out, seed=a.seed, gdir=gdir)
    summary = {"model": a.model, "seed": a.seed, "gaits": len(rows), "stable": sum(bool(r.get("ok")) for r in rows),
               "not_measured": [{"gait": r["gait"], "reason": r.get("reason", "")} for r in rows if not r.get("ok")],
               "correlations": correlations(rows, seed=a.seed)}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    _plot(rows, out / "correlation.png", a.model)
    print(f"{summary['stable']} of {len(rows)} gaits measured; {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
