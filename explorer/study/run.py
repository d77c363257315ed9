"""Running a grid study: tasks with warm starts from solved neighbours, results into the store.

The parent process walks the grid in solve order (:meth:`GridSpec.points`), keeps as many solves
in flight as the backend has slots, and for each task reads the gait of the first solved
neighbour (:func:`explorer.study.grid.neighbours`) from the store as the warm start. Workers run
:func:`run_task`, which calls the solve function and turns its result into a :class:`GridRecord`
(a validated gait file text, or a failed attempt). Only the parent writes, one transaction per
result, so a study stopped at any moment (Ctrl-C, ``kill -9``) resumes exactly where it stopped.

Before the points, the speed screen (:mod:`explorer.study.screen`) solves one relaxed problem per
speed (``D`` free) on the same backend and stores the points of the speeds it rules out as failed
attempts, without a per-point solve (``speed_screen=False``, ``--no-speed-screen``, turns it off).

At each speed the interval rule (:mod:`explorer.study.interval`) stops solving step lengths past the band
of gaits once two step lengths after the last gait failed the per-point feasibility screen; the longer
ones are stored as failed attempts without a solve (``interval_rule=False``, ``--no-interval-rule``, turns
it off). To keep both workers busy while a result in flight could still cut a point, the next point of
another speed is solved first; otherwise the order is :meth:`GridSpec.points`.

The solve function is injectable: any picklable top-level callable ``solve(task) -> OptimizeResult``
(:class:`explorer.optimize.OptimizeResult`, the record the store keeps per point, see
:class:`explorer.study.store.GridRecord`). The default, :func:`default_solve`, calls
:func:`explorer.optimize.optimize_gait` (CasADi is imported on the first solve).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..gait import GaitError, gait_text, parse_gait_text
from ..optimize.result import OptimizeResult
from .backends import Backend, SerialBackend
from .grid import GridPoint, GridSpec, neighbours
from .interval import INTERVAL_STATUS, IntervalRule
from .screen import SCREEN_MARGIN, ScreenTask
from .store import GridRecord, ResultStore, ScreenRecord, StudyKey

__all__ = ["GridTask", "GridReport", "StudyError", "default_solve", "run_task", "outcome_from_result",
           "resolve_params", "study_key", "run_grid", "check_default_solver"]

MODEL = "two-link"
POINT_TOL = 1e-5  # a fixed-(v, D) result must be at the requested point (relative, or absolute below 1)


class StudyError(RuntimeError):
    """A study that cannot go on (a backend failure); the message says what to do."""


@dataclass(frozen=True)
class GridTask:
    """One solve: a grid point of a study, with the gait file text of a solved neighbour, if any."""

    objective: str
    preset: str
    params: tuple[tuple[str, float], ...]
    iv: int
    iD: int
    speed: float
    step_length: float
    warm_start: str | None = None
    warm_from: tuple[int, int] | None = None
    attempt: int = 1
    hzd: bool = False  # HZD-consistent optimisation (the virtual constraint in the NLP)


def default_solve(task: GridTask) -> OptimizeResult:
    """Solve one grid point with :func:`explorer.optimize.optimize_gait` (imported here, lazily)."""
    from ..optimize import optimize_gait

    warm = None
    if task.warm_start is not None:
        warm = parse_gait_text(task.warm_start, source=f"warm start {task.warm_from}")
    return optimize_gait(speed=task.speed, step_length=task.step_length, objective=task.objective,
                         params=dict(task.params), warm_start=warm, preset=task.preset, screen=True, hzd=task.hzd)


def check_default_solver(objective: str, preset: str) -> None:
    """Before a study with :func:`default_solve`: the optimiser can be imported and knows the
    objective and preset (otherwise every point would be stored as a failed attempt)."""
    try:
        from .. import optimize
    except ImportError as exc:
        raise StudyError(f"the gait optimiser (explorer.optimize) cannot be imported ({exc}); "
                         "install coupling-explorer with its dependencies") from None
    for what, value, known in (("objective", objective, getattr(optimize, "OBJECTIVES", None)),
                               ("constraint preset", preset, getattr(optimize, "LIMITS", None))):
        if known is not None and value not in known:
            raise StudyError(f"unknown {what} {value!r}; known: {', '.join(map(str, known))}")


def outcome_from_result(task: GridTask, r: OptimizeResult) -> GridRecord:
    """The record of a solver result at a task's point: a gait only if the solve succeeded, returned a
    gait, at the requested point, whose file text reads back; otherwise a failed attempt saying why.
    The record holds the task's exact speed and step length, and the result without its gait object."""
    warm_from = None if task.warm_from is None else f"{task.warm_from[0]},{task.warm_from[1]}"
    summary = r.to_json()
    at_point = dataclasses.replace(r, gait=None, speed=task.speed, step_length=task.step_length)

    def failed(status: str, message: str) -> GridRecord:
        return GridRecord(task.iv, task.iD, dataclasses.replace(at_point, success=False, status=status,
                                                                message=message), warm_from, summary=summary,
                          hzd_consistent=task.hzd)

    if not r.success:
        return GridRecord(task.iv, task.iD, at_point, warm_from, summary=summary, hzd_consistent=task.hzd)
    if r.gait is None:
        return failed("no-gait", f"the solver reported {r.status!r} but returned no gait")
    if bool(r.gait.solver.get("hzd_consistent", False)) != task.hzd:
        return failed("wrong-mode", "the solver returned a gait of the " + ("free" if task.hzd else "HZD-consistent")
                      + " optimisation, the task asked for the other")
    for name, want in (("speed", task.speed), ("step_length", task.step_length)):
        got = float(getattr(r, name))
        if not math.isfinite(got) or abs(got - want) > POINT_TOL * max(1.0, abs(want)):
            return failed("wrong-point", f"the solver returned {name} = {got!r}, the task asked for {want!r}")
    text = gait_text(r.gait)
    try:
        parse_gait_text(text, source="result")
    except GaitError as exc:
        return failed("invalid-gait", f"the solved gait does not read back: {exc}")
    return GridRecord(task.iv, task.iD, at_point, warm_from, gait_json=text, summary=summary, hzd_consistent=task.hzd)


def run_task(solve: Callable[[GridTask], OptimizeResult], task: GridTask) -> GridRecord:
    """Run in a worker: solve one task; an exception of the solver becomes a failed attempt
    (``status = 'error'``). Ctrl-C and other non-``Exception`` errors propagate."""
    t0 = time.perf_counter()
    try:
        result = solve(task)
    except Exception as exc:  # noqa: BLE001 - a solver bug at one point must not stop the grid
        return GridRecord(task.iv, task.iD, OptimizeResult.not_solved(
            "error", f"{type(exc).__name__}: {exc}", task.speed, task.step_length, task.objective, task.preset,
            solve_time_s=time.perf_counter() - t0),
            None if task.warm_from is None else f"{task.warm_from[0]},{task.warm_from[1]}", summary={},
            hzd_consistent=task.hzd)
    return outcome_from_result(task, result)


def resolve_params(params: Mapping[str, float] | None) -> dict[str, float]:
    """The full, validated parameter set of the two-link model with ``params`` overriding defaults
    (raises :class:`explorer.model.ModelError` naming a bad parameter)."""
    from ..model import load_model

    model = load_model(MODEL)
    p = model.parameters(dict(params or {}))
    return {k: float(v) for k, v in zip(model.parameter_names, p)}


def study_key(store: ResultStore, grid: GridSpec, *, objective: str, preset: str,
              params: Mapping[str, float] | None) -> StudyKey:
    """The store key of a study (registers its full parameter set in the store)."""
    fp = store.register_params(resolve_params(params))
    return StudyKey(objective, preset, fp, grid.dv_text, grid.dD_text)


@dataclass
class GridReport:
    """What a run did and where the study stands. ``failed`` counts every stored failed attempt of
    the grid, ``screened`` those of them ruled out by the speed screen (no per-point solve);
    ``run_failed`` counts the per-point solves of this run that failed, ``run_screened`` the points
    this run ruled out."""

    store: str
    key: StudyKey
    grid_size: int
    solved: int = 0  # stored solved gaits of this grid (all runs)
    failed: int = 0  # stored failed attempts of this grid (all runs), the screened ones included
    screened: int = 0  # stored points of this grid ruled out by the speed screen (all runs)
    cut: int = 0  # stored points of this grid ruled out by the interval rule (all runs)
    run_solved: int = 0
    run_failed: int = 0
    run_screened: int = 0
    run_cut: int = 0  # points this run ruled out by the interval rule
    interval_rule: bool = False  # whether this run used the interval rule
    left: int = 0  # grid points with no stored result (failed attempts not counted as left)
    interrupted: bool = False
    elapsed_s: float = 0.0
    backend: str = "serial"
    warm_started: int = 0
    speed_screen: bool = False  # whether this run used the speed screen
    speeds: int = 0  # distinct speeds of the grid
    speeds_screened_out: int = 0
    screen_passes_run: int = 0  # screen passes solved in this run (stored ones are reused)
    screen_solves_run: int = 0  # IPOPT solves of those passes
    screen_elapsed_s: float = 0.0
    verdicts: list[Any] = field(default_factory=list)  # SpeedVerdict per speed (when screened)
    hzd_consistent: bool = False
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"store": self.store, "objective": self.key.objective, "preset": self.key.preset,
                "params_fp": self.key.params_fp, "dv": self.key.dv, "dD": self.key.dD, "grid_size": self.grid_size,
                "solved": self.solved, "failed": self.failed, "screened": self.screened, "left": self.left,
                "run_solved": self.run_solved, "run_failed": self.run_failed, "run_screened": self.run_screened,
                "interval_rule": {"used": self.interval_rule, "cut": self.cut, "run_cut": self.run_cut},
                "warm_started": self.warm_started, "interrupted": self.interrupted,
                "elapsed_s": self.elapsed_s, "backend": self.backend, "hzd_consistent": self.hzd_consistent,
                "speed_screen": {"used": self.speed_screen, "speeds": self.speeds,
                                 "speeds_screened_out": self.speeds_screened_out,
                                 "passes_run": self.screen_passes_run, "solves_run": self.screen_solves_run,
                                 "elapsed_s": self.screen_elapsed_s,
                                 "min_peak_torque": {f"{v.speed:g}": v.min_peak_torque for v in self.verdicts}}}


class _Progress:
    """A tqdm bar on stderr with counts in its postfix and the time left (or nothing when quiet)."""

    def __init__(self, total: int, enabled: bool, desc: str = "grid", unit: str = "gait") -> None:
        self.bar: Any = None
        if enabled and total > 0:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, unit=unit, desc=desc, dynamic_ncols=True, smoothing=0.05)

    def update(self, postfix: str, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _in_relaxation(p: GridPoint, preset: str) -> bool:
    """Whether a point is a request the optimiser accepts (step length and period within the
    preset's bounds, as :func:`explorer.optimize.check_request` decides), so that its NLP is the
    relaxed one plus ``D = D_fixed``. Points it refuses keep the refusal as their stored reason."""
    from ..optimize import InfeasibleRequest, check_request

    try:
        check_request(p.speed, p.step_length, preset)
    except InfeasibleRequest:
        return False
    return True


def run_grid(grid: GridSpec, store: ResultStore, *, objective: str = "scot", preset: str = "spec",
             params: Mapping[str, float] | None = None, solve: Callable[[GridTask], OptimizeResult] | None = None,
             backend: Backend | None = None, limit: int | None = None, retry_failed: bool = False,
             progress: bool = True, speed_screen: bool = True,
             screen: Callable[[ScreenTask], ScreenRecord] | None = None,
             screen_margin: float = SCREEN_MARGIN, hzd: bool = False, interval_rule: bool = True) -> GridReport:
    """Solve the points of ``grid`` that have no stored result (and, with ``retry_failed``, those
    whose stored attempt failed), at most ``limit`` of them, into ``store``, with ``solve``
    (default :func:`default_solve`) on ``backend`` (default: in this process).

    With ``speed_screen`` (the default) and an objective with a torque limit, the speed screen
    (:mod:`explorer.study.screen`) runs first, and the points of the speeds it rules out that have
    no stored result are stored as failed attempts (status ``speed-screened-infeasible``) without a
    per-point solve; ``limit`` counts per-point solves only. The screen is the relaxation of the
    default solver's problem: with an injected ``solve`` it runs only if ``screen`` is given too.

    ``hzd=True`` solves every point HZD-consistently (:func:`explorer.optimize.optimize_gait`'s ``hzd``);
    a store holds one mode, so a study of the other mode is refused (:class:`explorer.study.store.StoreError`)
    before anything is solved. The speed screen is the same in both modes (its relaxation, ``D`` free and
    no virtual constraint, is a relaxation of either).

    ``interval_rule`` (the default) applies :mod:`explorer.study.interval`: at a speed, the step lengths
    beyond two consecutive ``screened-infeasible`` ones after the last gait are stored as failed
    attempts (status ``beyond-feasible-interval``) without a solve (``limit`` takes the first points in
    solve order as before; those of them the rule cuts are not solved).

    Returns a :class:`GridReport`; on Ctrl-C the report has ``interrupted = True`` (everything that
    finished is stored, nothing half-written). Raises :class:`StudyError` if the backend fails.
    """
    from . import screen as screen_module

    if limit is not None and limit < 0:
        raise ValueError(f"limit = {limit} must be >= 0")
    if not screen_margin >= 0:
        raise ValueError(f"screen_margin = {screen_margin} must be >= 0")
    screen_fn: Callable[[ScreenTask], ScreenRecord] | None = screen
    if solve is None:  # looked up at call time: the optimiser, checked before anything starts
        check_default_solver(objective, preset)
        solve = default_solve
        if screen_fn is None:
            screen_fn = screen_module.default_speed_screen
    if not speed_screen or not _torque_limited(objective):  # no torque limit to screen by
        screen_fn = None
    store.check_mode(hzd)
    be: Backend = backend if backend is not None else SerialBackend()
    t0 = time.perf_counter()
    key = study_key(store, grid, objective=objective, preset=preset, params=params)
    param_items = tuple(sorted((str(k), float(v)) for k, v in (params or {}).items()))
    points = grid.points()
    states = store.states(key)
    solved = {k for k, (ok, _) in states.items() if ok}
    todo: deque[GridPoint] = deque(p for p in points if (p.iv, p.iD) not in states
                                   or (retry_failed and not states[(p.iv, p.iD)][0]))
    report = GridReport(str(store.path), key, len(points), backend=be.name, speed_screen=screen_fn is not None,
                        speeds=len({p.iv for p in points}), hzd_consistent=hzd, interval_rule=interval_rule)
    in_grid = {(p.iv, p.iD) for p in points}
    rule = IntervalRule.for_points(sorted(in_grid)) if interval_rule else None
    if rule is not None:
        for row in store.results(key):
            if (row.iv, row.iD) in in_grid and not (retry_failed and not row.ok):
                rule.observe(row.iv, row.iD, row.ok, row.result.status)
    dD = float(grid.dD)

    def counts() -> None:
        now = store.states(key)
        report.solved = sum(1 for k in in_grid if now.get(k, (False, 0))[0])
        report.failed = sum(1 for k in in_grid if k in now and not now[k][0])
        report.screened = len(in_grid & store.points_with_status(key, screen_module.SCREEN_STATUS))
        report.cut = len(in_grid & store.points_with_status(key, INTERVAL_STATUS))
        report.left = len(points) - report.solved - report.failed

    inflight: dict[Any, Callable[[Any], None]] = {}  # future -> what to do with its result

    def result_of(fut: Any, what: str) -> Any:
        try:
            return fut.result()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            raise StudyError(f"the {be.name} backend failed on {what} ({type(exc).__name__}: {exc}); what finished "
                             "is stored: re-run the same command to resume") from exc

    flying: dict[Any, tuple[int, int]] = {}  # future -> its grid point (per-point solves)
    dirty: set[int] = {iv for iv, _ in rule.outcomes} if rule is not None else set()  # speeds with new outcomes

    def wait() -> None:
        for fut in be.wait_any(list(inflight)):
            flying.pop(fut, None)
            inflight.pop(fut)(fut)

    def cut_point(p: GridPoint) -> None:
        assert rule is not None
        store.put(key, GridRecord(p.iv, p.iD, OptimizeResult.not_solved(
            INTERVAL_STATUS, rule.reason(p.iv, p.iD, p.speed, dD), p.speed, p.step_length, objective, preset,
            step_period=p.step_period), summary={"interval_rule": {"status": INTERVAL_STATUS}}, hzd_consistent=hzd))
        report.run_cut += 1
        bar.update(postfix())

    def next_point() -> GridPoint | None:
        """The next point to solve in solve order, storing the points the interval rule cuts on the way
        and passing over those it holds back; None when every point left is held back."""
        if rule is None:
            return todo.popleft()
        if dirty:  # new outcomes at these speeds: store what they cut
            gone = [q for q in todo if q.iv in dirty and rule.cut(q.iv, q.iD) is not None]
            dirty.clear()
            for q in gone:
                todo.remove(q)
                cut_point(q)
        busy = list(flying.values())
        for k, q in enumerate(todo):
            if not rule.held(q.iv, q.iD, busy):
                del todo[k]
                return q
        return None

    def postfix() -> str:
        text = f"solved {report.run_solved}, failed {report.run_failed}"
        text += f", screened {report.run_screened}" if screen_fn is not None else ""
        return text + (f", cut {report.run_cut}" if rule is not None else "")

    def screen_phase(fn: Callable[[ScreenTask], ScreenRecord]) -> dict[int, Any]:
        lim = _preset_limits(preset)
        ivs = sorted({p.iv for p in points})
        speeds = {p.iv: p.speed for p in points}
        records = store.screen_records(preset, key.params_fp, key.dv)
        bar = _Progress(0, False)

        def save(rec: ScreenRecord) -> None:
            store.put_screen(preset, key.params_fp, key.dv, rec)
            if rec.solves:
                report.screen_passes_run += 1
                report.screen_solves_run += rec.solves
            bar.update(f"speeds {len({k[0] for k in phase.records})}/{len(ivs)}, solves {report.screen_solves_run}")

        phase = screen_module.ScreenPhase(ivs, speeds, records, preset=preset, params=param_items, slots=be.slots,
                                          save=save)
        bar = _Progress(phase.todo(), progress, desc="speed screen", unit="pass")
        t_screen = time.perf_counter()
        try:
            while not phase.finished():
                for task, on_done in phase.next_tasks(len(inflight)):
                    def done(fut: Any, task: ScreenTask = task, on_done: Callable[[ScreenRecord], None] = on_done
                             ) -> None:
                        on_done(result_of(fut, f"the speed-screen pass {task.pass_!r} at v = {task.speed}"))
                    inflight[be.submit(screen_module.run_screen_task, fn, task)] = done
                if not inflight:
                    if not phase.finished():
                        raise StudyError("the speed screen stalled (a bug): re-run with --no-speed-screen")
                    break
                wait()
        finally:
            bar.close()
            report.screen_elapsed_s = time.perf_counter() - t_screen
        verdicts = phase.verdicts(lim["torque"], screen_margin)
        report.verdicts = [verdicts[iv] for iv in ivs]
        report.speeds_screened_out = sum(v.screened_out for v in verdicts.values())
        return verdicts

    def task_for(p: GridPoint) -> GridTask:
        warm_text, warm_from = None, None
        for nb in neighbours(p.iv, p.iD):
            if nb in solved:
                warm_text = store.gait_text(key, *nb)
                if warm_text is not None:
                    warm_from = nb
                    break
        attempt = states[(p.iv, p.iD)][1] + 1 if (p.iv, p.iD) in states else 1
        return GridTask(objective, preset, param_items, p.iv, p.iD, p.speed, p.step_length, warm_text, warm_from,
                        attempt, hzd)

    def record(p: GridPoint, fut: Any) -> None:
        outcome: GridRecord = result_of(fut, f"the point v = {p.speed}, D = {p.step_length}")
        store.put(key, outcome)
        if rule is not None:
            rule.observe(p.iv, p.iD, outcome.ok, outcome.result.status)
            dirty.add(p.iv)
        if outcome.ok:
            solved.add((p.iv, p.iD))
            report.run_solved += 1
        else:
            report.run_failed += 1
        bar.update(postfix())

    bar = _Progress(0, False)
    try:
        try:
            if screen_fn is not None and todo:
                verdicts = screen_phase(screen_fn)
                ruled_out: dict[int, list[GridPoint]] = {}
                keep: set[tuple[int, int]] = set()  # ruled out before (a retry does not solve them either)
                was_screened = store.points_with_status(key, screen_module.SCREEN_STATUS)
                for p in todo:
                    if not verdicts[p.iv].screened_out:
                        continue
                    if (p.iv, p.iD) in was_screened:
                        keep.add((p.iv, p.iD))
                    elif (p.iv, p.iD) not in states and _in_relaxation(p, preset):
                        ruled_out.setdefault(p.iv, []).append(p)
                out = keep | {(p.iv, p.iD) for pts in ruled_out.values() for p in pts}
                todo = deque(p for p in todo if (p.iv, p.iD) not in out)
                if limit is not None:
                    todo = deque(list(todo)[:limit])
                bar = _Progress(sum(map(len, ruled_out.values())) + len(todo), progress)
                for iv, pts in ruled_out.items():  # one transaction per speed
                    v = verdicts[iv]
                    summary = {"speed_screen": v.to_json()}
                    store.put_many(key, [GridRecord(p.iv, p.iD, OptimizeResult.not_solved(
                        screen_module.SCREEN_STATUS, v.reason, p.speed, p.step_length, objective, preset,
                        step_period=p.step_period), summary=summary, hzd_consistent=hzd) for p in pts])
                    report.run_screened += len(pts)
                    bar.update(postfix(), len(pts))
            else:
                if limit is not None:
                    todo = deque(list(todo)[:limit])
                bar = _Progress(len(todo), progress)
            while todo or inflight:
                while todo and len(inflight) < be.slots:
                    p_next = next_point()
                    if p_next is None:
                        break
                    task = task_for(p_next)
                    report.warm_started += task.warm_start is not None
                    fut = be.submit(run_task, solve, task)
                    inflight[fut] = functools.partial(record, p_next)
                    flying[fut] = (p_next.iv, p_next.iD)
                if inflight:
                    wait()
                elif todo:
                    raise StudyError("the interval rule held back every point with nothing in flight (a bug): re-run "
                                     "with --no-interval-rule")
        except KeyboardInterrupt:
            report.interrupted = True
            be.drain(list(inflight))
            for fut in [f for f in inflight if f.done() and not f.cancelled()]:
                try:
                    inflight.pop(fut)(fut)
                except StudyError:
                    pass  # a solve stopped by the interrupt is not a result
            be.close(cancel=True)
        else:
            be.close(cancel=False)
    except BaseException:
        try:
            be.close(cancel=True)
        except Exception:  # noqa: BLE001 - already failing; report the first error
            pass
        raise
    finally:
        bar.close()
    counts()
    report.elapsed_s = time.perf_counter() - t0
    return report


def _torque_limited(objective: str) -> bool:
    from ..optimize.objectives import OBJECTIVE_REGISTRY

    known = OBJECTIVE_REGISTRY.get(objective)
    return known is None or known.torque_limited  # an injected solver's own objective: screened if asked


def _preset_limits(preset: str) -> Mapping[str, float]:
    from ..optimize import LIMITS

    if preset not in LIMITS:
        raise StudyError(f"unknown constraint preset {preset!r}; known: {', '.join(LIMITS)}")
    return LIMITS[preset]
