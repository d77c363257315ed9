"""Background jobs of a session: one worker process per job, with progress and cancel.

A job runs a top-level function ``target(args, report)`` in a separate process (``spawn``), so that
a long solve (IPOPT, the RoA search) holds neither the server's GIL nor another tab's animation,
and cancelling is immediate and complete (the process is terminated). ``report(fraction, text)``
sends progress back; the function's return value must be JSON-like (it crosses a process
boundary as plain data: nothing user-supplied is unpickled in the server).

:class:`Job` is watched by a thread in the server process that calls ``on_progress(fraction, text)``
and finally ``on_done(JobOutcome)``. Until the worker's first report (a fresh Python process imports NumPy,
the model's code and the compiled kernels first: seconds, a dozen on a busy machine) the watcher itself reports
every :data:`STARTING_PERIOD_S` that the worker is starting, with the seconds so far.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Job", "JobOutcome", "Reporter", "STARTING_PERIOD_S", "starting_text"]

Reporter = Callable[[float, str], None]

_CTX = mp.get_context("spawn")
STARTING_PERIOD_S = 1.0  # how often a job whose worker has not reported yet says that it is starting


def starting_text(seconds: float) -> str:
    """What a job says while its worker process starts."""
    return (f"starting its worker process (a new Python loads the model's code and the compiled walker; "
            f"{seconds:.0f} s so far)")


@dataclass(frozen=True)
class JobOutcome:
    """``status`` is ``"done"``, ``"failed"`` (``message`` says why) or ``"cancelled"``."""

    name: str
    status: str
    message: str
    result: Any
    seconds: float


def _run(target: Callable[[Any, Reporter], Any], args: Any, out: Any) -> None:
    def report(fraction: float, text: str) -> None:
        out.put(("progress", float(fraction), str(text)))

    try:
        out.put(("done", target(args, report), ""))
    except BaseException as exc:  # the worker reports every failure as data (the traceback goes to its stderr)
        traceback.print_exc()
        out.put(("failed", None, f"{type(exc).__name__}: {exc}"))


class Job:
    """One background job (see the module docstring). ``cancel()`` terminates the worker."""

    def __init__(self, name: str, target: Callable[[Any, Reporter], Any], args: Any, *,
                 on_progress: Reporter | None = None, on_done: Callable[[JobOutcome], None] | None = None,
                 timeout_s: float = 900.0) -> None:
        self.name = name
        self._queue: Any = _CTX.Queue()
        self._process = _CTX.Process(target=_run, args=(target, args, self._queue), daemon=True)
        self._on_progress = on_progress
        self._on_done = on_done
        self._cancel = threading.Event()
        self._timeout = timeout_s
        self._t0 = time.perf_counter()
        self.outcome: JobOutcome | None = None
        self._process.start()
        self._watcher = threading.Thread(target=self._watch, name=f"job-{name}", daemon=True)
        self._watcher.start()

    @property
    def running(self) -> bool:
        return self.outcome is None

    def cancel(self) -> None:
        self._cancel.set()

    def wait(self, timeout: float | None = None) -> JobOutcome | None:
        self._watcher.join(timeout)
        return self.outcome

    def _finish(self, status: str, message: str, result: Any) -> None:
        if self._process.is_alive():
            self._process.terminate()
        self._process.join(timeout=5)
        self._queue.close()
        self.outcome = JobOutcome(self.name, status, message, result, time.perf_counter() - self._t0)
        if self._on_done is not None:
            self._on_done(self.outcome)

    def _report(self, fraction: float, text: str) -> None:
        if self._on_progress is not None:
            try:
                self._on_progress(fraction, text)
            except Exception:  # a report that cannot be shown must not end the watch (and orphan the worker)
                traceback.print_exc()

    def _watch(self) -> None:
        heard, last_note = False, self._t0
        while True:
            if self._cancel.is_set():
                return self._finish("cancelled", "cancelled", None)
            if time.perf_counter() - self._t0 > self._timeout:
                return self._finish("failed", f"stopped after the time limit of {self._timeout:.0f} s", None)
            try:
                kind, a, b = self._queue.get(timeout=0.1)
            except queue.Empty:
                if not self._process.is_alive() and self._process.exitcode not in (None, 0):
                    return self._finish("failed", f"the worker process died (exit code {self._process.exitcode})",
                                        None)
                now = time.perf_counter()
                if not heard and self._on_progress is not None and now - last_note >= STARTING_PERIOD_S:
                    last_note = now
                    self._report(0.0, starting_text(now - self._t0))
                continue
            heard = True
            if kind == "progress":
                self._report(a, b)
            elif kind == "done":
                return self._finish("done", "", a)
            else:
                return self._finish("failed", b, None)
