"""Getting the server ready in the background, so that the first page answers at once.

Two things are slow the first time and would otherwise run on the path of the first client:

- the compiled walker (numba): compiled once per source version (about a minute on 2 cores, longer
  on a busy machine), then loaded from the on-disk cache in a second or two. On an empty cache it
  is compiled in a separate process (so that the server's own threads keep the
  interpreter and the page stays responsive), then loaded in the server;
- the derivation panel's equations (SymPy, a few seconds per model): built once per server in that
  same separate process and handed over as HTML, so no SymPy runs on the server's threads (SymPy is
  not thread-safe, and it would hold the interpreter while the first page loads; see
  :mod:`.derivation`): the two-link model first, then (after the walker) the other shipped models.

Until the walker is ready a session shows the gait's own optimised step repeated
(:func:`.views.gait_step`, no compilation) and says so; :meth:`Readiness.preparing` is that
notice, with the time so far and roughly how long it takes. Listeners hear ``"walker"`` and
``"derivation"`` (the two-link model's) when each becomes ready, and ``"derivation:<model>"`` for
each other model's panel.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["Readiness", "compile_walker", "walker_cached", "expected_compile", "expected_compile_s", "FIRST_COMPILE_S"]

FIRST_COMPILE_S = 60  # about how long the walker's first compilation takes on 2 quiet cores
DERIVE_TIMEOUT_S = 300.0  # the preparing process's derivation, at most (then the server derives itself)
_CTX = mp.get_context("spawn")


def _load() -> tuple[float, int]:
    try:
        return os.getloadavg()[0], os.cpu_count() or 1
    except OSError:
        return 0.0, os.cpu_count() or 1


def expected_compile_s() -> float:
    """Roughly how long (s) the first compilation takes here: :data:`FIRST_COMPILE_S` on 2 idle cores, scaled
    by the machine's load (the compiler gets its share of the cores)."""
    load, cores = _load()
    share = max(1.0, load / cores) * max(1.0, 2.0 / cores)
    return FIRST_COMPILE_S * share if share > 1.2 else float(FIRST_COMPILE_S)


def expected_compile(elapsed: float | None = None) -> str:
    """:func:`expected_compile_s` in words; past it (``elapsed`` seconds so far), that it is taking longer and
    why, rather than an estimate already overrun (on a first start at a load of 10-13 it said "about 390 s"
    for 900 s)."""
    load, cores = _load()
    seconds = expected_compile_s()
    estimate = f"about {10 * round(seconds / 10):.0f} s" if seconds > FIRST_COMPILE_S else f"about {FIRST_COMPILE_S} s"
    where = f" at this machine's load ({load:.1f} on {cores} cores)" if seconds > FIRST_COMPILE_S else ""
    if elapsed is not None and elapsed > seconds:
        return (f"taking longer than the {estimate.removeprefix('about ')} expected{where}: the compiler shares the "
                "cores with other work; it goes on")
    return estimate + where


def walker_cached() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, set when :mod:`explorer` is imported) holds the
    compiled walker for this source version."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    return root is not None and any(Path(root).rglob("walker.walk_kernel-*.nbi"))


def compile_walker() -> None:
    """Compile the walker's kernels into numba's cache: one short closed-loop walk (run in a child
    process on a first start, in the server when the cache is warm)."""
    from .catalog import GaitCatalog
    from .views import Settings, closed_loop

    catalog = GaitCatalog()
    closed_loop(catalog.get(catalog.names()[0]), Settings(steps=1))


def _prepare_in_child(out: Any, compile: bool) -> None:
    """The preparing process: the two-link derivation panel's HTML first (sent through ``out``), then, on
    a first start, the walker's compilation into numba's cache, then the other models' panels."""
    from .derivation import MODELS, derivation_html

    def send(model: str) -> None:
        try:
            out.send(("derivation", model, derivation_html(model)))
        except Exception as exc:
            out.send(("error", model, f"{type(exc).__name__}: {exc}"))

    send(MODELS[0])
    if compile:
        compile_walker()
    out.send(("compiled", "", ""))  # the server loads the walker now, while the other panels are built
    for model in MODELS[1:]:
        send(model)
    out.close()


class Readiness:
    """The server's background preparation (see the module docstring); :meth:`start` begins it."""

    def __init__(self, *, log: Callable[[str], None] | None = None) -> None:
        self.walker = threading.Event()
        self.derivation = threading.Event()
        self.walker_error = ""
        self.walker_seconds = float("nan")
        self.compiling = not walker_cached()
        self._log = log or (lambda text: None)
        self._listeners: list[Callable[[str], None]] = []
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self._thread: threading.Thread | None = None
        self._child: Any = None
        self._compiled = threading.Event()  # the preparing process compiled the walker (or ended)
        self.derivations_sent = threading.Event()  # the preparing process sent every model's panel (or ended)
        self.received: set[str] = set()  # the models whose panel the preparing process sent

    def start(self) -> Readiness:
        if self._thread is None:
            self._t0 = time.monotonic()
            self._thread = threading.Thread(target=self._run, name="explorer-warmup", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """The server stops: end the preparing process (a compilation need not outlive it)."""
        child = self._child
        if child is not None and child.is_alive():
            child.terminate()
            child.join(5.0)

    def add_listener(self, callback: Callable[[str], None]) -> None:
        with self._lock:
            self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[str], None]) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def _announce(self, what: str) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for callback in listeners:
            try:
                callback(what)
            except Exception as exc:  # a tab closing meanwhile must not stop the others hearing it
                self._log(f"a page could not take the {what} update: {type(exc).__name__}: {exc}")

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self._t0

    def preparing(self) -> str | None:
        """``None`` once the compiled walker is in use; before, what is being done and how long it takes."""
        if self.walker.is_set():
            return None
        if self.walker_error:
            return f"the compiled walker is not available ({self.walker_error})"
        so_far = f"{self.elapsed:.0f} s so far"
        if self.compiling:
            return (f"the closed-loop walker is compiling in the background (first start only: "
                    f"{expected_compile(self.elapsed)}; {so_far}); until then the gait's own step is shown "
                    "repeated, and the Model settings apply when it is ready")
        return f"loading the compiled closed-loop walker (a few seconds; {so_far})"

    def _run(self) -> None:
        """In a separate process (no SymPy and no compiler holding the server's interpreter): the derivation,
        then, on a first start, the walker's compilation; then the walker is loaded here from the cache."""
        if self.compiling:
            self._log(f"compiling the closed-loop walker in the background (first start only: {expected_compile()}); "
                      "pages show the gait's own step until then")
        receive, send = _CTX.Pipe(duplex=False)
        child = _CTX.Process(target=_prepare_in_child, args=(send, self.compiling), name="explorer-prepare",
                             daemon=True)
        child.start()
        self._child = child
        send.close()
        threading.Thread(target=self._derivations, args=(receive,), name="explorer-derivations", daemon=True).start()
        while not self._compiled.wait(60.0):
            if self.compiling:
                self._log(f"still compiling the walker ({self.elapsed:.0f} s so far)")
        if child.exitcode not in (None, 0) and self.compiling:
            self._log(f"the compiling process failed (exit code {child.exitcode}); compiling in the server")
        try:
            compile_walker()  # loads from the cache the child filled (or compiles, if it could not)
        except Exception as exc:
            self.walker_error = f"{type(exc).__name__}: {exc}"
            self._log(f"the compiled walker is not available: {self.walker_error}")
            self._announce("walker")
            return
        self.walker_seconds = self.elapsed
        self.walker.set()
        self._log(f"the closed-loop walker is ready ({self.walker_seconds:.0f} s after start)")
        self._announce("walker")

    def building(self, model: str) -> bool:
        """Whether the preparing process is still to send ``model``'s panel (so nobody else need build it)."""
        from .derivation import derivation_cached

        return not self.derivations_sent.is_set() and not derivation_cached(model)

    def _derivations(self, receive: Any) -> None:
        """Take each model's panel from the preparing process as it comes; the two-link one is awaited at most
        :data:`DERIVE_TIMEOUT_S`, else built here under the SymPy lock."""
        from .derivation import MODELS, remember_derivation

        first = True
        while True:
            got = None
            try:
                if receive.poll(DERIVE_TIMEOUT_S if first else None):
                    got = receive.recv()
            except (EOFError, OSError):
                pass
            if got is None:
                break
            kind, model, text = got
            if kind == "compiled":
                self._compiled.set()
                continue
            if kind == "derivation":
                remember_derivation(model, text)
                self.received.add(model)
            else:
                self._log(f"the derivation panel of {model} could not be built in the preparing process: {text}")
            if model == MODELS[0]:
                first = False
                self._two_link_ready(None if kind == "derivation" else text)
            elif kind == "derivation":
                self._announce(f"derivation:{model}")
        receive.close()
        if first:
            self._two_link_ready("the preparing process did not answer")
        self._compiled.set()
        self.derivations_sent.set()

    def _two_link_ready(self, failure: str | None) -> None:
        from .derivation import derivation_html

        if failure is not None:  # the process could not: here, under the SymPy lock
            self._log(f"deriving the model in the server ({failure})")
            try:
                derivation_html("two-link")
            except Exception as exc:
                self._log(f"the derivation panel could not be built: {type(exc).__name__}: {exc}")
        self.derivation.set()
        self._announce("derivation")
