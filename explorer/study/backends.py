"""Where the solves of a study run: in this process, a local process pool, or a Dask cluster.

A backend runs ``fn(*args)`` somewhere and hands back a future; the study's parent process waits
for the first ones to finish and alone writes the results to the store. ``fn`` and its arguments
must be picklable top-level objects for the pool and the cluster (pickling happens between our
own processes only; nothing read from a user's file is unpickled).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

__all__ = ["Backend", "BackendError", "SerialBackend", "PoolBackend", "DaskBackend", "make_backend"]


class BackendError(RuntimeError):
    """A backend that cannot be started or reached; the message says what to do."""


class Backend(Protocol):
    """The interface the study runner needs."""

    name: str

    @property
    def slots(self) -> int:
        """How many solves to keep in flight."""
        ...

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any: ...

    def wait_any(self, futures: Iterable[Any]) -> set[Any]:
        """Block until at least one future is done; return the done ones."""
        ...

    def drain(self, futures: Iterable[Any]) -> None:
        """After Ctrl-C: drop the solves that have not started and let the running ones finish
        where the backend can (a pool) or cancel them (a cluster)."""
        ...

    def close(self, *, cancel: bool) -> None:
        """Stop; with ``cancel``, drop what has not started (running solves may finish first)."""
        ...


class SerialBackend:
    """Runs each solve in this process when it is submitted (``--workers 1``)."""

    name = "serial"
    slots = 1

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        fut.set_result(fn(*args))  # exceptions other than the solver's own propagate (Ctrl-C)
        return fut

    def wait_any(self, futures: Iterable[Any]) -> set[Any]:
        return set(futures)

    def drain(self, futures: Iterable[Any]) -> None:
        return None

    def close(self, *, cancel: bool) -> None:
        return None


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops the study cleanly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolBackend:
    """A local process pool of ``workers`` processes (spawned, so no locks are inherited)."""

    name = "pool"

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise BackendError(f"--workers {workers}: needs at least 1 worker")
        self.workers = workers
        self._pool: Executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                                   initializer=_ignore_sigint)

    @property
    def slots(self) -> int:
        return self.workers

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        return self._pool.submit(fn, *args)

    def wait_any(self, futures: Iterable[Any]) -> set[Any]:
        done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
        return set(done)

    def drain(self, futures: Iterable[Any]) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def close(self, *, cancel: bool) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


class DaskBackend:
    """An existing Dask distributed scheduler at ``address`` (``tcp://host:port``)."""

    name = "dask"

    def __init__(self, address: str, *, timeout_s: float = 5.0) -> None:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - dask is in the test and cluster extras
            raise BackendError("--cluster needs dask[distributed]: pip install 'coupling-explorer[cluster]'") from None
        try:
            self._client = Client(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BackendError(f"cannot reach a Dask scheduler at {address!r} ({type(exc).__name__}: {exc}); "
                               "start one (`dask scheduler`, then `dask worker ADDRESS`) or check the address"
                               ) from None
        self.address = address

    @property
    def slots(self) -> int:
        try:
            n = sum(self._client.nthreads().values())
        except Exception:  # noqa: BLE001 - a scheduler hiccup: keep one solve in flight
            n = 1
        return max(1, int(n))

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._client.submit(fn, *args, pure=False)

    def wait_any(self, futures: Iterable[Any]) -> set[Any]:
        from distributed import wait as dask_wait

        with self._client.as_current():
            done, _ = dask_wait(list(futures), return_when="FIRST_COMPLETED")
        return set(done)

    def drain(self, futures: Iterable[Any]) -> None:
        self._client.cancel([f for f in futures if not f.done()])

    def close(self, *, cancel: bool) -> None:
        self._client.close()


def make_backend(*, workers: int | None = None, cluster: str | None = None) -> Backend:
    """The backend for the CLI options: ``--cluster ADDRESS``, else a pool of ``--workers N``
    processes (default ``os.cpu_count()``), run in this process when ``N = 1``."""
    if cluster is not None and workers is not None:
        raise BackendError("give either --workers or --cluster, not both")
    if cluster is not None:
        return DaskBackend(cluster)
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise BackendError(f"--workers {n}: needs at least 1 worker")
    return SerialBackend() if n == 1 else PoolBackend(n)
