"""The speed-level screen of a grid study: one relaxed problem per speed instead of a solve per point.

At a speed ``v``, the problem of every grid point ``(v, D)`` is the same NLP as ``min-peak-torque``
with ``D`` free plus the equality ``D = D_fixed`` (the same ``D`` bounds ``[D_min, D_max]``, period
bounds ``[T_min, T_max]``, ``D = v T`` and every other constraint of the preset; see
:func:`explorer.feasibility.relaxed_peak_torque`). So the smallest peak torque with ``D`` free is at
most that of any grid point at ``v``, and if it exceeds the torque limit no point at ``v`` has a
gait. The objective does not enter: the SCOT, torque-squared and coupling objectives add slack
variables that are unbounded above, which leave the feasible set of ``(T, X, U)`` unchanged (the
screen is not used for the ``min-peak-torque`` objective itself, which has no torque limit).

What this proves is limited by IPOPT: each solve is a local minimum, so the value found is an
upper bound on the relaxation's global minimum, not a lower bound. The evidence is made strong by
taking the smallest peak over three passes per speed (:data:`PASSES`): a ``cold`` pass from the
optimiser's four heuristic swings (every one solved, not just the first that converges), and
continuation in speed from both ends, ``up`` (warm-started from the best solution at the speed
below) and ``down`` (from the speed above); and by a margin: a speed is ruled out only if that
smallest peak exceeds the limit by :data:`SCREEN_MARGIN` (10 %). A speed where no pass converged is
ruled out only if every start ended with IPOPT's ``Infeasible_Problem_Detected`` (no gait at any
torque). Every other speed, including one where a solve failed for another reason, is solved
point by point as without the screen. ``benchmarks/grid.py --verify N`` and the tests solve
sampled ruled-out points in full to check the verdicts.

Each pass is stored in the store's ``speed_screen`` table, one transaction each, so a stopped run
resumes without redoing them; the ruled-out points are stored as failed attempts with status
:data:`SCREEN_STATUS` and a message naming the relaxed minimum peak torque, one transaction per
speed. Only points with no stored result are written by the screen.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .store import ScreenRecord

__all__ = ["SCREEN_STATUS", "SCREEN_MARGIN", "PASSES", "INFEASIBLE_VERDICTS", "ScreenTask", "SpeedVerdict",
           "default_speed_screen", "run_screen_task", "no_warm_start", "speed_verdict", "ScreenPhase"]

SCREEN_STATUS = "speed-screened-infeasible"
SCREEN_MARGIN = 0.10  # a speed is ruled out when its relaxed minimum peak torque exceeds the limit by 10 %
PASSES = ("cold", "up", "down")
INFEASIBLE_VERDICTS = frozenset({"Infeasible_Problem_Detected"})


@dataclass(frozen=True)
class ScreenTask:
    """One pass of the screen at one speed: a cold start, or a warm start from ``warm`` (the NLP
    solution found at the speed ``warm_from``)."""

    preset: str
    params: tuple[tuple[str, float], ...]
    iv: int
    speed: float
    pass_: str
    warm: tuple[float, ...] | None = None
    warm_from: float | None = None


def default_speed_screen(task: ScreenTask) -> ScreenRecord:
    """Solve one pass with :func:`explorer.feasibility.relaxed_peak_torque` (imported here, lazily)."""
    from ..feasibility import relaxed_peak_torque

    r = relaxed_peak_torque(task.speed, preset=task.preset, params=dict(task.params), warm=task.warm,
                            warm_speed=task.warm_from)
    start = "a cold start" if task.warm is None else f"continuation from {task.warm_from:g} m/s"
    n = len(r.attempts)
    if r.converged:
        message = (f"with D free, from {start}: smallest peak torque {r.peak_torque:.3f} N m at D = "
                   f"{r.step_length:.3f} m ({sum(a['converged'] for a in r.attempts)} of {n} starts converged)")
    else:
        statuses = sorted({str(a["status"]) for a in r.attempts})
        message = f"with D free, from {start}: no start of {n} converged ({', '.join(statuses)})"
    return ScreenRecord(task.iv, task.speed, task.pass_, r.converged, r.peak_torque if r.converged else None,
                        r.step_length if r.converged else None, r.step_period if r.converged else None, r.status,
                        message, task.warm_from, n, r.iterations, r.solve_time_s, r.attempts, r.solution)


def run_screen_task(screen: Callable[[ScreenTask], ScreenRecord], task: ScreenTask) -> ScreenRecord:
    """Run in a worker: one pass; an exception of the solver becomes a pass with ``status = 'error'``,
    which is never evidence of infeasibility."""
    t0 = time.perf_counter()
    try:
        return screen(task)
    except Exception as exc:  # noqa: BLE001 - a solver bug at one speed must not stop the study
        return ScreenRecord(task.iv, task.speed, task.pass_, False, None, None, None, "error",
                            f"{type(exc).__name__}: {exc}", task.warm_from, 0, None, time.perf_counter() - t0, [])


def no_warm_start(task_iv: int, speed: float, pass_: str, neighbour: float | None) -> ScreenRecord:
    """The record of a continuation pass with nothing to continue from (no solve: no evidence)."""
    why = ("first speed of the chain" if neighbour is None
           else f"no converged solution at the neighbouring speed {neighbour:g} m/s")
    return ScreenRecord(task_iv, speed, pass_, False, None, None, None, "no-warm-start",
                        f"continuation not run: {why}", neighbour, 0, None, None, [])


@dataclass(frozen=True)
class SpeedVerdict:
    """The screen's verdict at one speed: ruled out (every grid point there infeasible, on this
    evidence) or not (solved point by point)."""

    iv: int
    speed: float
    screened_out: bool
    min_peak_torque: float | None
    limit: float
    threshold: float
    reason: str
    passes: tuple[ScreenRecord, ...]

    def to_json(self) -> dict[str, Any]:
        return {"speed": self.speed, "screened_out": self.screened_out, "min_peak_torque": self.min_peak_torque,
                "torque_limit": self.limit, "threshold": self.threshold, "reason": self.reason,
                "passes": [{"pass": r.pass_, "converged": r.converged, "peak_torque": r.peak_torque,
                            "step_length": r.step_length, "status": r.status, "warm_from": r.warm_from,
                            "solves": r.solves} for r in self.passes],
                "note": "relaxation: D free over the preset's step-length and period bounds; IPOPT local optima "
                        "from a cold start and continuation from both neighbouring speeds, so evidence, not proof"}


def _starts(passes: Sequence[ScreenRecord]) -> str:
    names = {"cold": "a cold start", "up": "continuation from below", "down": "continuation from above"}
    ran = [names.get(r.pass_, r.pass_) for r in passes if r.solves > 0]
    return ", ".join(ran) if ran else "no pass"


def speed_verdict(iv: int, speed: float, records: Mapping[str, ScreenRecord], *, limit: float,
                  margin: float = SCREEN_MARGIN) -> SpeedVerdict:
    """Combine the passes at one speed (``{pass: record}``) into a verdict; see the module docstring."""
    passes = tuple(records[p] for p in PASSES if p in records)
    threshold = limit * (1.0 + margin)
    converged = [r for r in passes if r.converged and r.peak_torque is not None]
    if converged:
        best = min(converged, key=lambda r: float(r.peak_torque or math.inf))
        peak = float(best.peak_torque or math.inf)
        if peak > threshold:
            reason = (f"speed screen: with D free the smallest peak torque at {speed:g} m/s is {peak:.1f} N m "
                      f"> {limit:g} N m (ruled out above {threshold:.2f} N m, the limit plus {margin:.0%}; best of "
                      f"{_starts(passes)}; IPOPT local optima, so evidence, not proof)")
            return SpeedVerdict(iv, speed, True, peak, limit, threshold, reason, passes)
        reason = (f"speed screen passed: with D free the smallest peak torque at {speed:g} m/s is {peak:.2f} N m "
                  f"<= {threshold:.2f} N m; solved point by point")
        return SpeedVerdict(iv, speed, False, peak, limit, threshold, reason, passes)
    ran = [r for r in passes if r.solves > 0]
    statuses = {str(a.get("status")) for r in ran for a in r.attempts}
    has_cold = any(r.pass_ == "cold" for r in ran)
    if ran and has_cold and statuses and statuses <= INFEASIBLE_VERDICTS and all(r.status != "error" for r in passes):
        n = sum(r.solves for r in ran)
        reason = (f"speed screen: with D free no gait at any torque at {speed:g} m/s (IPOPT: "
                  f"{', '.join(sorted(statuses))} from all {n} starts: {_starts(passes)}; evidence, not proof)")
        return SpeedVerdict(iv, speed, True, None, limit, threshold, reason, passes)
    why = ", ".join(sorted(statuses | {r.status for r in passes if r.status in ("error", "no-warm-start")}))
    reason = f"speed screen undecided at {speed:g} m/s ({why or 'no pass ran'}); solved point by point"
    return SpeedVerdict(iv, speed, False, None, limit, threshold, reason, passes)


class ScreenPhase:
    """Schedules the passes of the screen on a backend: every ``cold`` pass first (independent, as
    many in flight as the backend has slots), then the two continuation chains, ``up`` and ``down``,
    each one pass at a time and both at once. The warm start of a chain's pass at a speed is the
    best converged solution among the ``cold`` pass and the same chain's pass at the previous speed
    of the chain, so the result does not depend on scheduling (pool, Dask and in-process agree).

    ``submit(task, on_done)`` hands a task to the runner (which calls ``on_done(record)`` when it
    finishes and stores nothing itself); ``wait()`` blocks until at least one task has finished;
    ``busy()`` is the number of tasks in flight.
    """

    def __init__(self, ivs: Sequence[int], speeds: Mapping[int, float], records: dict[tuple[int, str], ScreenRecord],
                 *, preset: str, params: tuple[tuple[str, float], ...], slots: int,
                 save: Callable[[ScreenRecord], None]) -> None:
        self.ivs = list(ivs)
        self.speeds = speeds
        self.records = records
        self.preset = preset
        self.params = params
        self.slots = max(1, slots)
        self.save = save
        self.cold: deque[int] = deque(iv for iv in self.ivs if (iv, "cold") not in records)
        self.chains: dict[str, deque[int]] = {"up": deque(self.ivs), "down": deque(reversed(self.ivs))}
        self.prev: dict[str, int | None] = {"up": None, "down": None}
        self.chain_busy: dict[str, bool] = {"up": False, "down": False}
        self.cold_busy = 0

    def todo(self) -> int:
        """Passes still to record (cold and both chains)."""
        return sum(1 for iv in self.ivs for p in PASSES if (iv, p) not in self.records)

    def _record(self, rec: ScreenRecord) -> None:
        self.records[(rec.iv, rec.pass_)] = rec
        self.save(rec)

    def _best(self, iv: int, chain: str) -> ScreenRecord | None:
        ok = [r for p in ("cold", chain) if (r := self.records.get((iv, p))) is not None and r.converged
              and r.solution is not None]
        return min(ok, key=lambda r: float(r.peak_torque or math.inf)) if ok else None

    def _next_chain_task(self, chain: str) -> ScreenTask | None:
        order = self.chains[chain]
        while order:
            iv = order[0]
            nb = self.prev[chain]
            if (iv, chain) in self.records:
                order.popleft()
                self.prev[chain] = iv
                continue
            if nb is not None and (nb, "cold") not in self.records:
                return None  # wait for the cold pass at the neighbour (not yet done)
            order.popleft()
            self.prev[chain] = iv
            warm = None if nb is None else self._best(nb, chain)
            if warm is None:
                self._record(no_warm_start(iv, self.speeds[iv], chain, None if nb is None else self.speeds[nb]))
                continue
            return ScreenTask(self.preset, self.params, iv, self.speeds[iv], chain, warm.solution, warm.speed)
        return None

    def next_tasks(self, in_flight: int) -> list[tuple[ScreenTask, Callable[[ScreenRecord], None]]]:
        """Tasks to submit now (with their completion callbacks), given ``in_flight`` tasks running."""
        out: list[tuple[ScreenTask, Callable[[ScreenRecord], None]]] = []
        free = self.slots - in_flight
        while self.cold and free > 0:
            iv = self.cold.popleft()
            self.cold_busy += 1
            out.append((ScreenTask(self.preset, self.params, iv, self.speeds[iv], "cold"), self._cold_done))
            free -= 1
        if self.cold or self.cold_busy:
            return out  # the chains start once every cold pass is recorded
        for chain in ("up", "down"):
            if free <= 0 or self.chain_busy[chain]:
                continue
            task = self._next_chain_task(chain)
            if task is not None:
                self.chain_busy[chain] = True
                out.append((task, self._chain_done(chain)))
                free -= 1
        return out

    def _cold_done(self, rec: ScreenRecord) -> None:
        self.cold_busy -= 1
        self._record(rec)

    def _chain_done(self, chain: str) -> Callable[[ScreenRecord], None]:
        def done(rec: ScreenRecord) -> None:
            self.chain_busy[chain] = False
            self._record(rec)
        return done

    def finished(self) -> bool:
        return not self.cold and not self.cold_busy and not any(self.chains.values()) \
            and not any(self.chain_busy.values())

    def verdicts(self, limit: float, margin: float) -> dict[int, SpeedVerdict]:
        return {iv: speed_verdict(iv, self.speeds[iv], {p: r for p in PASSES
                                                       if (r := self.records.get((iv, p))) is not None},
                                  limit=limit, margin=margin) for iv in self.ivs}
