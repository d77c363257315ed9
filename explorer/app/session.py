"""One browser tab's state and what it can do, without any GUI: the gait chosen (and the one
compared with it), the settings, the walks on show, the animation clock, and at most one
background job (optimise or RoA). The GUI (:mod:`.ui`) calls these methods and listens to
:class:`Listener` events; tests call them directly.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from ..gait import Gait, GaitError, gait_from_json, gait_text
from ..model import ModelError
from . import workers
from .catalog import GaitCatalog
from .jobs import Job, JobOutcome
from .views import Settings, ShownWalk, closed_loop, frame_at, gait_step, plant_and_controller, quantities_at, sample_at

__all__ = ["Session", "Listener", "Clock", "OBJECTIVES"]

from ..optimize import OBJECTIVES


@dataclass
class Clock:
    """Animation time: ``t`` in seconds of walk time, advanced by ``speed`` while ``playing``; loops."""

    t: float = 0.0
    playing: bool = True
    speed: float = 1.0

    def advance(self, dt: float, duration: float) -> float:
        if self.playing and duration > 0:
            self.t = (self.t + dt * self.speed) % duration
        return self.t


class Listener:
    """Session events; the GUI overrides what it shows."""

    def walks_changed(self, session: Session) -> None: ...
    def message(self, text: str, *, error: bool = False) -> None: ...
    def gaits_changed(self, names: list[str], selected: str) -> None: ...
    def job_progress(self, name: str, fraction: float, text: str) -> None: ...
    def job_done(self, outcome: JobOutcome) -> None: ...
    def roa_result(self, result: dict[str, Any]) -> None: ...


class Session:
    """See the module docstring. Thread-safe: GUI callbacks, the animation loop and job watchers
    share it under one lock."""

    def __init__(self, listener: Listener | None = None, *, gait: str | None = None,
                 preparing: Callable[[], str | None] | None = None) -> None:
        self.listener = listener or Listener()
        self.preparing = preparing  # while it returns a text, walks are the gait's own step (see .warmup)
        self.catalog = GaitCatalog()
        self.settings = Settings()
        names = self.catalog.names()
        self.gait_name = gait if gait in names else names[0]
        self.compare_name: str | None = None
        self.clock = Clock()
        self.job: Job | None = None
        self.closed = False
        self.view: ShownWalk | None = None
        self.compare_view: ShownWalk | None = None
        self.last_latency_s = float("nan")
        self.stopped_at_fall = False  # the clock stopped at the end of a walk that fell (instead of looping)
        self._lock = threading.RLock()

    # -- walks -------------------------------------------------------------------------------
    @property
    def gait(self) -> Gait:
        return self.catalog.get(self.gait_name)

    def views(self) -> list[ShownWalk]:
        return [v for v in (self.view, self.compare_view) if v is not None]

    def resimulate(self) -> ShownWalk | None:
        """Walk the chosen gait (and the compared one) under the current settings; a bad parameter
        is reported and the previous walk stays on show."""
        t0 = time.perf_counter()
        with self._lock:
            note = self.preparing() if self.preparing is not None else None
            try:
                view = self._walk(self.gait, note)
                other = self._walk(self.catalog.get(self.compare_name), note) if self.compare_name else None
            except (ModelError, GaitError, ValueError) as exc:
                self.listener.message(f"cannot walk: {exc}", error=True)
                return None
            self.view, self.compare_view = view, other
            self.clock.t = min(self.clock.t, view.duration)
        self.listener.walks_changed(self)
        self.last_latency_s = time.perf_counter() - t0
        return view

    def _walk(self, gait: Gait, note: str | None) -> ShownWalk:
        if note is None:
            return closed_loop(gait, self.settings)
        plant_and_controller(gait, self.settings)  # a bad value is refused now too
        return gait_step(gait, self.settings, reason="the closed-loop walker is being prepared (see below)")

    def _try(self, settings: Settings) -> ShownWalk | None:
        """Walk under ``settings``; refused (``None``), the settings in use stay."""
        with self._lock:
            old, self.settings = self.settings, settings
        view = self.resimulate()
        if view is None:
            with self._lock:
                if self.settings is settings:
                    self.settings = old
        return view

    def set_param(self, name: str, value: float) -> ShownWalk | None:
        return self._try(self.settings.with_param(name, value))

    def set_setting(self, **changes: Any) -> ShownWalk | None:
        return self._try(replace(self.settings, **changes))

    def select_gait(self, name: str) -> ShownWalk | None:
        with self._lock:
            self.catalog.get(name)
            self.gait_name = name
            self.clock.t = 0.0
        return self.resimulate()

    def set_compare(self, name: str | None) -> ShownWalk | None:
        with self._lock:
            if name is not None:
                self.catalog.get(name)
            self.compare_name = name
        return self.resimulate()

    def frame(self, k: int) -> tuple[Any, Any] | None:
        """``(Y, Yp)`` at sample ``k`` of the walk on show (``None`` without a walk)."""
        with self._lock:
            view, settings = self.view, self.settings
        if view is None:
            return None
        k = min(max(k, 0), len(view.trajectory.t) - 1)
        try:
            return frame_at(view.gait, settings, view.trajectory.q[k])
        except (ModelError, GaitError):  # a gait or a value gone meanwhile: no arrows this frame
            return None

    def quantities(self, k: int) -> dict[str, Any] | None:
        """The derivation panel's quantities at sample ``k`` of the walk on show (see :func:`.views.quantities_at`)."""
        with self._lock:
            view, settings = self.view, self.settings
        if view is None:
            return None
        try:
            return quantities_at(view.gait, settings, view, min(max(k, 0), len(view.trajectory.t) - 1))
        except (ModelError, GaitError):
            return None

    def samples(self) -> list[int]:
        return [sample_at(v, self.clock.t) for v in self.views()]

    def tick(self, dt: float) -> list[int]:
        """Advance the clock (looping over the longer walk) and return each walk's sample index. When a
        walk on show fell, the clock stops at the end instead of looping (``stopped_at_fall``)."""
        with self._lock:
            views = self.views()
            if not views:
                return []
            duration = max(v.duration for v in views)
            if any(v.fell for v in views) and self.clock.playing and self.clock.t + dt * self.clock.speed >= duration:
                self.clock.t, self.clock.playing, self.stopped_at_fall = duration, False, True
            else:
                self.clock.advance(dt, duration)
            return self.samples()

    def phase(self) -> float:
        """The first walk's phase at the clock, in [0, 1] (a failed step's can leave that range: clamped)."""
        if self.view is None:
            return 0.0
        return min(max(float(self.view.phase[sample_at(self.view, self.clock.t)]), 0.0), 1.0)

    # -- files ---------------------------------------------------------------------------------
    def gait_file(self) -> tuple[str, bytes]:
        gait = self.gait
        return f"{gait.name}.json", gait_text(gait).encode("utf-8")

    def upload(self, filename: str, content: bytes) -> str | None:
        """Add an uploaded gait file and select it; a bad file is refused with the reason."""
        try:
            with self._lock:
                name = self.catalog.add_upload(filename, content)
        except GaitError as exc:
            self.listener.message(f"upload refused: {exc}", error=True)
            return None
        self.listener.gaits_changed(self.catalog.names(), name)
        self.listener.message(f"uploaded gait {name}")
        self.select_gait(name)
        return name

    # -- background jobs -----------------------------------------------------------------------
    def start_job(self, name: str, target: Callable[[Any, Any], Any], args: Any,
               done: Callable[[JobOutcome], None], verdict: Callable[[Any], str] | None = None) -> bool:
        """Start a job (``target(args, report)`` in a worker process, ``done(outcome)`` here when it ends; at most
        one at a time); ``verdict(result)`` says why a finished job's result is a failure (a solve that did
        not converge), and the outcome is then reported as ``failed`` with that reason."""
        with self._lock:
            if self.closed:
                return False
            if self.job is not None and self.job.running:
                self.listener.message(f"a {self.job.name} job is already running; cancel it first", error=True)
                return False

            def on_progress(fraction: float, text: str) -> None:
                if not self.closed:  # the tab may be gone while the job's last reports arrive
                    self.listener.job_progress(name, fraction, text)

            def on_done(outcome: JobOutcome) -> None:
                if outcome.status == "done" and verdict is not None:
                    why = verdict(outcome.result)
                    if why:
                        outcome = replace(outcome, status="failed", message=why)
                if not self.closed:
                    done(outcome)
                    self.listener.job_done(outcome)

            self.job = Job(name, target, args, on_progress=on_progress, on_done=on_done)
            return True

    def start_optimise(self, *, speed: float, step_length: float | None, objective: str) -> bool:
        """Optimise a gait in a worker process; the result joins the gait list, a failure is explained."""
        if objective not in OBJECTIVES:
            self.listener.message(f"unknown objective {objective!r}", error=True)
            return False
        from ..optimize.presets import InfeasibleRequest, check_request

        try:  # a request no gait can meet is refused at once, with the range that would do (no worker started)
            check_request(float(speed), None if step_length is None else float(step_length))
        except InfeasibleRequest as exc:
            self.listener.message(f"cannot optimise: {exc}", error=True)
            return False
        args = {"speed": float(speed), "step_length": None if step_length is None else float(step_length),
                "objective": objective}
        return self.start_job("optimise", workers.optimise, args, self._optimised, verdict=workers.optimise_verdict)

    def _optimised(self, outcome: JobOutcome) -> None:
        if outcome.status != "done":
            self.listener.message(f"optimisation {outcome.status}: {outcome.message}", error=outcome.status == "failed")
            return
        res = outcome.result
        try:
            gait = gait_from_json(res["gait"], source="optimised gait")
        except GaitError as exc:
            self.listener.message(f"the optimiser returned an unusable gait: {exc}", error=True)
            return
        with self._lock:
            name = self.catalog.add(gait)
        self.listener.gaits_changed(self.catalog.names(), name)
        self.listener.message(f"optimised gait {name} added ({res.get('iterations')} iterations, "
                              f"{res.get('solve_time_s', float('nan')):.1f} s)")

    def start_roa(self, *, phase: float, offsets: int = 5) -> bool:
        """Estimate the reduced RoA of the current gait at ``phase`` in a worker process."""
        args = {"gait": self.gait.to_json(), "phase": float(phase), "offsets": int(offsets),
                "params": dict(self.settings.params), "Kp": self.settings.Kp, "Kd": self.settings.Kd,
                "terrain_sigma_cm": self.settings.terrain_sigma_cm}
        return self.start_job("RoA", workers.roa, args, self.roa_done)

    def roa_done(self, outcome: JobOutcome) -> None:
        """A RoA job ended: its figure, or why there is none."""
        if outcome.status == "done":
            self.listener.roa_result(outcome.result)
        else:
            self.listener.message(f"RoA estimation {outcome.status}: {outcome.message}",
                                  error=outcome.status == "failed")

    def cancel_job(self) -> None:
        job = self.job
        if job is not None and job.running:
            job.cancel()

    def close(self) -> None:
        """The tab closed: cancel its job and drop its walks."""
        self.closed = True
        job = self.job
        if job is not None and job.running:
            job.cancel()
            job.wait(10)
        self.view = self.compare_view = None
