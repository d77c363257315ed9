"""The correlation study over a grid store: every solved gait's figures, in parallel, into tables and figures.

For each objective asked for, every solved gait of the store (one study key per objective: the first
preset and parameter set in the store's order) is measured by
:func:`explorer.analysis.gait_figures.gait_figures_job` on a backend (:mod:`explorer.study.backends`: in
this process, a local pool, or a Dask cluster). The built-in gaits (:func:`explorer.gait.builtin_gaits`,
read at run time) are measured the same way, to be marked in the scatter plots. With a cache file
(:class:`explorer.analysis.batches.BatchStore`) each finished gait is kept, keyed by its content and the
settings, and a re-run takes it from there (an interrupted study resumes).

Outputs (:func:`write_outputs`): ``gaits.csv`` (one row per gait and objective, :func:`csv_columns`),
``builtin.csv``, ``across.csv`` (:func:`explorer.analysis.across.across_table`), ``summary.json`` (settings,
the rho summaries and the across-gait table), ``rho.png`` (the heat maps) and ``across.png`` (the scatters).
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..analysis.batches import BatchStore, gait_digest
from ..analysis.gait_figures import FigureSettings, gait_figures_job
from ..files import atomic_write_text
from .backends import Backend
from .store import ResultStore, StoreError

__all__ = ["CorrelationStudy", "run_correlation", "write_outputs", "summarize", "fmt", "csv_columns", "read_csv_rows",
           "FIGURE_FORMAT"]

FIGURE_FORMAT = 1  # bump when a cached gait's figures change meaning


@dataclass(frozen=True)
class CorrelationStudy:
    rows: list[dict[str, Any]]  # the store's gaits (with objective, iv, iD)
    builtin: list[dict[str, Any]]
    failed: list[dict[str, Any]]
    settings: FigureSettings
    seconds: float
    reused: int
    backend: str


def _jobs(store_path: str, objectives: Sequence[str], limit: int | None,
          stride: int = 1) -> list[tuple[dict[str, Any], str]]:
    jobs = []
    with ResultStore.open(store_path, create=False) as store:
        for obj in objectives:
            keys = [r for r in store.results(ok=True) if r.key.objective == obj]
            if not keys:
                raise StoreError(f"the store {store_path} holds no solved {obj!r} gaits (run `coupling-explorer "
                                 f"study grid --objective {obj} --store {store_path}` first)")
            key = keys[0].key
            rows = [r for r in keys if r.key == key]
            for r in rows[::stride][:limit]:
                text = store.gait_text(r.key, r.iv, r.iD)
                if text is not None:
                    jobs.append(({"objective": obj, "iv": r.iv, "iD": r.iD, "dv": r.key.dv, "dD": r.key.dD}, text))
    return jobs


def run_correlation(store_path: str, objectives: Sequence[str], settings: FigureSettings, backend: Backend, *,
                    limit: int | None = None, stride: int = 1, cache: str | None = None, builtin: bool = True,
                    progress: bool = False, threads: int | None = None,
                    log: Callable[[str], None] | None = None) -> CorrelationStudy:
    """Measure every solved gait of ``objectives`` in the store (module docstring); ``limit`` takes the first
    ``limit`` gaits of each objective in the store's order (by speed, then step length), ``stride`` every
    ``stride``-th of them (a subsample spread over the whole grid)."""
    t0 = time.perf_counter()
    jobs = _jobs(store_path, objectives, limit, stride)
    if builtin:
        from ..gait import builtin_gaits, gait_text, load_gait

        jobs += [({"objective": "builtin"}, gait_text(load_gait(n))) for n in builtin_gaits()]
    sj = settings.to_json()
    db = BatchStore(cache) if cache is not None else None
    keys = [{"study": "correlation", "format": FIGURE_FORMAT, "gait": gait_digest(json.loads(text)),
             "settings": sj} for _meta, text in jobs]
    results: dict[int, dict[str, Any]] = {}
    if db is not None:
        for i, k in enumerate(keys):
            v = db.get(k)
            if v is not None and "gait" in v:
                results[i] = v
    reused = len(results)
    todo = [i for i in range(len(jobs)) if i not in results]
    if log is not None:
        log(f"correlation study: {len(jobs)} gaits ({reused} from the cache) on {backend.name} with "
            f"{backend.slots} slot(s)")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=reused, desc="correlation study", unit="gait", file=sys.stderr)
    try:
        pending: dict[Any, int] = {}
        it = iter(todo)
        while True:
            while len(pending) < max(1, backend.slots) * 2:
                nxt = next(it, None)
                if nxt is None:
                    break
                pending[backend.submit(gait_figures_job, jobs[nxt][1], sj, threads)] = nxt
            if not pending:
                break
            for fut in backend.wait_any(list(pending)):
                i = pending.pop(fut)
                value = fut.result()
                results[i] = value
                if db is not None and "error" not in value:
                    db.put(keys[i], value)
                if bar is not None:
                    bar.update(1)
    except BaseException:
        backend.drain(list(pending) if "pending" in locals() else [])
        raise
    finally:
        if bar is not None:
            bar.close()
        if db is not None:
            db.close()
    rows: list[dict[str, Any]] = []
    marked: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []
    for i, (meta, _text) in enumerate(jobs):
        v = results[i]
        if "error" in v:
            failed.append({**meta, **v})
            continue
        (marked if meta["objective"] == "builtin" else rows).append({**meta, **v})
    return CorrelationStudy(rows, marked, failed, settings, time.perf_counter() - t0, reused, backend.name)


def csv_columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The CSV columns: the identifying ones first, then every figure in the order of the first row."""
    first = ["objective", "iv", "iD", "gait", "speed", "step_length", "step_period", "scot"]
    seen = [k for k in first if any(k in r for r in rows)]
    for r in rows:
        for k in r:
            if k not in seen and k not in ("dv", "dD"):
                seen.append(k)
    return seen


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    cols = csv_columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(float(r[c])) if isinstance(r[c], float) else r[c])
                    for c in cols])
    return buf.getvalue()


def read_csv_rows(path: str | Path) -> list[dict[str, Any]]:
    """A ``gaits.csv`` back as rows (numbers as floats, empty cells as ``None``)."""
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in r.items():
                if v == "":
                    row[k] = None
                    continue
                try:
                    row[k] = float(v) if k not in ("objective", "gait") else v
                except ValueError:
                    row[k] = v
            out.append(row)
    return out


def summarize(study: CorrelationStudy) -> dict[str, Any]:
    """Settings, the rho summaries, the across-gait table and the built-in gaits' main figures."""
    from ..analysis.across import across_table, rho_summary

    return {"settings": study.settings.to_json(), "gaits": len(study.rows), "failed": study.failed,
               "seconds": study.seconds, "reused": study.reused, "backend": study.backend,
               "definition": "rho = pearsonr(c(t_k) signed, |tightest RoA bound at t_k|), K instants at "
                             "100 k / (K - 1) % of the closed-loop step; rho_signed uses the signed bound",
               "rho": rho_summary(study.rows), "across": across_table(study.rows),
               "builtin": [{k: r.get(k) for k in ("gait", "speed", "step_length", "rho", "rho_signed", "j_coup",
                                                  "terrain_mean_steps", "area_mean", "margin_min")}
                           for r in study.builtin]}


def write_outputs(study: CorrelationStudy, out: str | Path) -> dict[str, Any]:
    """Write the tables and figures of the module docstring into the directory ``out``; returns the summary."""
    from ..analysis.across import plot_rho_maps, plot_scatter

    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    summary = summarize(study)
    atomic_write_text(d / "gaits.csv", _csv(study.rows))
    atomic_write_text(d / "builtin.csv", _csv(study.builtin))
    across = summary["across"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = ["gaits", "coupling", "robustness", "n", "pearson", "pearson_p", "spearman", "spearman_p"]
    w.writerow(cols)
    for e in across:
        w.writerow(["" if e[c] is None else (f"{e[c]:.6g}" if isinstance(e[c], float) else e[c]) for c in cols])
    atomic_write_text(d / "across.csv", buf.getvalue())
    atomic_write_text(d / "summary.json", json.dumps(summary, indent=1, allow_nan=False,
                                                     default=lambda o: None) + "\n")
    if study.rows:
        dv = float(study.rows[0].get("dv") or 0.005)
        dD = float(study.rows[0].get("dD") or 0.01)
        plot_rho_maps(study.rows, str(d / "rho.png"), dv=dv, dD=dD)
        plot_scatter(study.rows, study.builtin, str(d / "across.png"))
    return summary


def fmt(v: Any) -> str:
    """``+0.123``, or ``n/a`` for a missing number."""
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:+.3f}"
