"""The grid of optimised n-DOF gaits of the correlation study (:mod:`.model_correlation`): its points, the
SCOT-optimal gait of each by continuation over the speed, and the coupling gaits warm-started from it.

**Points** (:func:`grid_points`): every speed with the step length free (``D`` and ``T`` within the preset's box),
and every speed with each fixed step length ``D`` (``D_min = D_max``, so ``T = D / v``) whose period lies in the
preset's ``[T_min, T_max]``. At a fixed speed and step length the gaits differ in their shape only, so the coupling
varies with the speed and the step length held.

**SCOT by continuation** (:func:`solve_grid`): along each column of points (one step length, or free, by speed) an
ascending sweep solves each point from the driver's default guesses and warm-started from the SCOT gait of the
speed below, a descending sweep warm-started from the speed above; the lowest optimiser value is kept. Every
candidate's value (or failure: reason, status, iterations, guesses) is recorded in ``DIR/continuation.json`` and
not tried again when the command resumes (a failure is, with ``retry_failed``; a SCOT gait in the folder without a
record there is kept as it is); a point none of whose candidates solves is in ``DIR/failed.json`` and has no gait.

**Coupling gaits**: the coupling-maximising and -minimising gaits of each point, warm-started from its SCOT gait
(the built-in gaits' recipe; ``coupling_limits``, e.g. ``{"descent_min": 0.1}``, added to their solves). A gait
already in the folder is not solved again. Every coupling solve is recorded in ``continuation.json`` too, under the
gait's name and its start (``from scot-0.60``, with the limits added in brackets): a failure with its reason, IPOPT's
status, the iterations and the guesses tried; a resumed run does not try a recorded failure again from the same start
(the same SCOT gait, by its optimiser value, and the same limits) unless ``retry_failed``, and lists it in
``failed.json`` as before. A failed solve is never stored as a gait.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..builtin_models import BUILTIN_MODEL_OBJECTIVES
from ..files import atomic_write_text
from ..model_gait import ModelGait, load_model_gait, model_gait_text

__all__ = ["GridPoint", "grid_points", "solve_grid", "continuation_rows", "DEFAULT_ATTEMPTS", "Solve"]

Solve = Callable[..., Any]  # optimize_model_gait's signature: (model, speed, objective, *, warm_start, name,
# limits, max_attempts) -> NDofResult
DEFAULT_ATTEMPTS = 2  # the driver's guesses tried per solve from its default guesses or for a coupling gait
DEFAULT = "default guesses"


@dataclass(frozen=True)
class GridPoint:
    """One point of the grid: a speed (m/s) and a fixed step length (m), or ``None`` for a free one."""

    speed: float
    step: float | None = None

    def name(self, objective: str) -> str:
        return f"{objective}-{self.speed:.2f}" + ("" if self.step is None else f"-D{self.step:.2f}")

    @property
    def limits(self) -> dict[str, float] | None:
        return None if self.step is None else {"D_min": self.step, "D_max": self.step}


def grid_points(model: str, speeds: Sequence[float], steps: Sequence[float], preset: str = "spec"
                ) -> list[GridPoint]:
    """The free-step point of every speed, then for each step length in ``steps`` the speeds whose period
    ``D / v`` lies in the preset's bounds; ``ValueError`` for a step length outside the preset's range."""
    from ..optimize.ndof_models import model_spec

    lim = model_spec(model).limits(preset)
    pts = [GridPoint(v) for v in speeds]
    for d in steps:
        if not (math.isfinite(d) and lim["D_min"] <= d <= lim["D_max"]):
            raise ValueError(f"step length {d!r} m is outside {model}'s [{lim['D_min']}, {lim['D_max']}] m; "
                             "choose step lengths in that range")
        pts += [GridPoint(v, d) for v in speeds if lim["T_min"] * v - 1e-9 <= d <= lim["T_max"] * v + 1e-9]
    return pts


def _value(g: ModelGait) -> float:
    return float(g.objective["optimiser_value"])


def _solve(solve: Solve, model: str, pt: GridPoint, objective: str, warm: ModelGait | None, attempts: int,
           limits: Mapping[str, float] | None = None) -> Any:
    """One solve of the grid (``limits``: the point's, default); a request the driver refuses
    (:class:`InfeasibleRequest`) is a failed result."""
    from ..optimize.ndof_driver import NDofResult
    from ..optimize.presets import InfeasibleRequest

    try:
        return solve(model, pt.speed, objective, warm_start=warm, name=pt.name(objective),
                     limits=pt.limits if limits is None else limits, max_attempts=attempts)
    except InfeasibleRequest as exc:
        return NDofResult(False, "refused", f"refused: {exc}", None, 0, 0.0)


def _failure(r: Any) -> dict[str, Any]:
    """The record of a failed solve: its reason, IPOPT's status, the iterations and the guesses tried."""
    return {"failed": r.message, "status": r.status, "iterations": int(r.iterations),
            "guesses": [str(a.get("guess", "")) for a in r.attempts]}


def _with_limits(source: str, limits: Mapping[str, float]) -> str:
    return source + (" (" + ", ".join(f"{k} {v:g}" for k, v in sorted(limits.items())) + ")" if limits else "")


def solve_grid(model: str, points: Sequence[GridPoint], out: Path, *, gdir: Path | None = None,
               objectives: Sequence[str] = BUILTIN_MODEL_OBJECTIVES, solve: Solve | None = None,
               say: Callable[[str], Any] = print, coupling_at: Collection[GridPoint] | None = None,
               coupling_limits: Mapping[str, float] | None = None, retry_failed: bool = False
               ) -> list[dict[str, Any]]:
    """Solve the grid's missing gaits into ``gdir`` (default ``out/gaits``), the SCOT ones by continuation (module
    docstring); ``solve`` replaces the driver (tests). ``coupling_at``: the points whose coupling gaits are solved
    (default every point; the others are SCOT points of the continuation only). ``coupling_limits``: added to the
    coupling gaits' limits (the driver's ``limits``); ``retry_failed``: solve again what ``continuation.json``
    records as failed. Returns the failures (also in ``out/failed.json``)."""
    if solve is None:
        from ..optimize.ndof_driver import optimize_model_gait as solve
    assert solve is not None
    gdir = out / "gaits" if gdir is None else gdir
    gdir.mkdir(parents=True, exist_ok=True)
    log_path = out / "continuation.json"
    log: dict[str, dict[str, Any]] = json.loads(log_path.read_text()) if log_path.exists() else {}
    extra = dict(coupling_limits or {})
    best: dict[GridPoint, ModelGait] = {}
    for pt in points:
        if (gdir / f"{pt.name('scot')}.json").exists():
            best[pt] = load_model_gait(gdir / f"{pt.name('scot')}.json")
    on_file = {pt for pt in best if pt.name("scot") not in log}  # a gait put there by hand: kept as it is

    def attempt(pt: GridPoint, source: str, warm: ModelGait | None) -> None:
        name = pt.name("scot")
        done = log.get(name, {}).get(source)
        if pt in on_file or (done is not None and not (retry_failed and "failed" in done)):
            return
        entry = log.setdefault(name, {})
        r = _solve(solve, model, pt, "scot", warm, 1 if warm is not None else DEFAULT_ATTEMPTS)
        if r.success and r.gait is not None:
            entry[source] = {"value": _value(r.gait), "scot": float(r.gait.figures["scot"])}
            cur = best.get(pt)
            if cur is None or _value(r.gait) < _value(cur):
                best[pt] = r.gait
                atomic_write_text(gdir / f"{name}.json", model_gait_text(r.gait))
                say(f"{model} {name} ({source}): SCOT {r.gait.figures['scot']:.4f}, kept")
            else:
                say(f"{model} {name} ({source}): SCOT {r.gait.figures['scot']:.4f}, not better")
        else:
            entry[source] = _failure(r)
            say(f"{model} {name} ({source}): failed")
        atomic_write_text(log_path, json.dumps(log, indent=1, sort_keys=True) + "\n")

    columns: dict[float | None, list[GridPoint]] = {}
    for pt in points:
        columns.setdefault(pt.step, []).append(pt)
    for col in columns.values():
        col.sort(key=lambda q: q.speed)
        for i, pt in enumerate(col):
            attempt(pt, DEFAULT, None)
            if i > 0 and col[i - 1] in best:
                attempt(pt, f"from {col[i - 1].name('scot')}", best[col[i - 1]])
        for i in range(len(col) - 2, -1, -1):  # (a continuation-only point's SCOT gait is not wanted better)
            if col[i + 1] in best and (coupling_at is None or col[i] in coupling_at):
                attempt(col[i], f"from {col[i + 1].name('scot')}", best[col[i + 1]])
    failed: list[dict[str, Any]] = []
    for pt in points:
        if coupling_at is not None and pt not in coupling_at:
            if pt not in best:
                msgs = "; ".join(f"{k}: {v.get('failed', '')}" for k, v in log.get(pt.name("scot"), {}).items())
                failed.append({"gait": pt.name("scot"), "message": msgs or "not solved"})
            continue
        if pt not in best:
            msgs = "; ".join(f"{k}: {v.get('failed', '')}" for k, v in log.get(pt.name("scot"), {}).items())
            failed.append({"gait": pt.name("scot"), "message": msgs or "not solved"})
            failed += [{"gait": pt.name(o), "message": "no SCOT gait at this point to warm-start from"}
                       for o in objectives if o != "scot"]
            continue
        for obj in objectives:
            name, path = pt.name(obj), gdir / f"{pt.name(obj)}.json"
            if obj == "scot" or path.exists():
                continue
            source = _with_limits(f"from {pt.name('scot')}", extra)
            start = _value(best[pt])
            rec = log.get(name, {}).get(source)
            if rec is not None and "failed" in rec and rec.get("start_value") == start and not retry_failed:
                failed.append({"gait": name, "message": rec["failed"], "start": source, "recorded": True,
                               "iterations": rec.get("iterations")})
                say(f"{model} {name} ({source}): failed before, not tried again (retry_failed to solve it again)")
                continue
            lim = {**(pt.limits or {}), **extra}
            r = _solve(solve, model, pt, obj, best[pt], DEFAULT_ATTEMPTS, lim or None)
            if not r.success or r.gait is None:
                log.setdefault(name, {})[source] = {**_failure(r), "start_value": start}
                atomic_write_text(log_path, json.dumps(log, indent=1, sort_keys=True) + "\n")
                failed.append({"gait": name, "message": r.message, "start": source, "iterations": int(r.iterations)})
                say(f"{model} {name}: failed ({r.message[:200]})")
                continue
            log.setdefault(name, {})[source] = {"value": _value(r.gait), "iterations": int(r.iterations),
                                                "start_value": start}
            atomic_write_text(path, model_gait_text(r.gait))
            atomic_write_text(log_path, json.dumps(log, indent=1, sort_keys=True) + "\n")
            say(f"{model} {name}: solved")
    atomic_write_text(out / "failed.json", json.dumps(failed, indent=1) + "\n")
    return failed


def continuation_rows(out: Path) -> list[dict[str, Any]]:
    """Per SCOT point of ``out/continuation.json``: the SCOT of the default guesses' solve (NaN when it failed),
    the SCOT kept (lowest optimiser value over the candidates) and the candidate it came from."""
    log: dict[str, dict[str, Any]] = json.loads((out / "continuation.json").read_text())
    rows = []
    for name, entry in sorted(log.items()):
        if not name.startswith("scot-"):  # a coupling gait's record
            continue
        ok = {k: v for k, v in entry.items() if "value" in v}
        src = min(ok, key=lambda k: ok[k]["value"]) if ok else ""
        rows.append({"gait": name, "default": entry.get(DEFAULT, {}).get("scot", math.nan),
                     "kept": ok[src]["scot"] if ok else math.nan, "source": src})
    return rows
