"""Getting the server ready in the background, so that the first page answers at once.

Two things are slow the first time and would otherwise run on the path of the first client:

- the compiled walker (numba): compiled once per source version (about a minute on 2 cores, longer
  on a busy machine), then loaded from the on-disk cache in a second or two. On an empty cache it
  is compiled in a separate, lower-priority process (so that the server's own threads keep the
  interpreter and the page stays responsive), then loaded in the server;
- the derivation panel's equations (SymPy, a few seconds): built once per server, off the
  clients' threads (SymPy is not thread-safe; see :mod:`.derivation`).

Until the walker is ready a session shows the gait's own optimised step repeated
(:func:`.views.nominal_view`, no compilation) and says so; :meth:`Readiness.preparing` is that
notice, with the time so far and roughly how long it takes. Listeners hear ``"walker"`` and
``"derivation"`` when each becomes ready.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["Readiness", "compile_walker", "walker_cached", "FIRST_COMPILE_S"]

FIRST_COMPILE_S = 60  # about how long the walker's first compilation takes on 2 quiet cores
_CTX = mp.get_context("spawn")


def walker_cached() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, set when :mod:`explorer` is imported) holds the
    compiled walker for this source version."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    return root is not None and any(Path(root).rglob("walker.walk_kernel-*.nbi"))


def compile_walker() -> None:
    """Compile the walker's kernels into numba's cache: one short closed-loop walk (run in a child
    process on a first start, in the server when the cache is warm)."""
    from .catalog import GaitCatalog
    from .views import Settings, walk_view

    catalog = GaitCatalog()
    walk_view(catalog.get(catalog.names()[0]), Settings(steps=1))


def _compile_in_child() -> None:
    try:
        os.nice(5)  # the server's page comes first
    except OSError:
        pass
    compile_walker()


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

    def start(self) -> Readiness:
        if self._thread is None:
            self._t0 = time.monotonic()
            self._thread = threading.Thread(target=self._run, name="explorer-warmup", daemon=True)
            self._thread.start()
        return self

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
            return (f"the closed-loop walker is compiling in the background (first start only: about "
                    f"{FIRST_COMPILE_S} s on 2 cores, longer on a busy machine; {so_far}); until then the "
                    "gait's own step is shown repeated, and the Model settings apply when it is ready")
        return f"loading the compiled closed-loop walker (a few seconds; {so_far})"

    def _run(self) -> None:
        child = None
        if self.compiling:
            self._log(f"compiling the closed-loop walker in the background (first start only: about "
                      f"{FIRST_COMPILE_S} s on 2 cores, longer on a busy machine); pages show the gait's own "
                      "step until then")
            child = _CTX.Process(target=_compile_in_child, name="explorer-compile", daemon=True)
            child.start()
        self._derive()
        if child is not None:
            while child.is_alive():
                child.join(15.0)
                if child.is_alive():
                    self._log(f"still compiling the walker ({self.elapsed:.0f} s so far)")
            if child.exitcode != 0:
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

    def _derive(self) -> None:
        from .derivation import derivation_html

        try:
            derivation_html("two-link")
        except Exception as exc:
            self._log(f"the derivation panel could not be built: {type(exc).__name__}: {exc}")
        self.derivation.set()
        self._announce("derivation")
