"""What the server does with bad requests from the network: an answer and one log line, no traceback.

- HTTP: a link to a view (``/view/...``, see :mod:`.link`) gets the app's page; a request line longer
  than :data:`MAX_URL` gets ``414 URI Too Long`` (viser's static-file
  handler raised ``OSError: File name too long`` on such a path, which became ``500`` and a
  traceback); any other failure of the static handler is answered ``404`` and logged in one line.
- Websocket: a message that is not one of viser's (bytes that do not decode, a text frame, an
  unknown or malformed message) ends that connection, as viser does, but is logged in one line
  instead of viser's and websockets' tracebacks.

:func:`guarded_serving` wraps viser's handler while a ``ViserServer`` is created.
"""

from __future__ import annotations

import contextlib
import dataclasses
import http
import logging
import threading
from collections.abc import Callable, Iterator
from typing import Any

from .link import PREFIX as LINK_PREFIX

__all__ = ["MAX_URL", "guarded_serving", "OneLine"]

MAX_URL = 2048  # characters of a request's path and query
_patch_lock = threading.Lock()


class OneLine(logging.Filter):
    """Turns a record with a traceback into one line: its message and the exception's type and text."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            cause = exc
            while isinstance(cause, BaseExceptionGroup) and cause.exceptions:
                cause = cause.exceptions[0]
            record.msg = f"{record.getMessage()}: {type(cause).__name__}: {str(cause)[:200]}"
            record.args = None
            record.exc_info = None
            record.exc_text = None
            record.stack_info = None
        return True


def _install_filters() -> None:
    for name in ("websockets.server", "websockets", "asyncio"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, OneLine) for f in logger.filters):
            logger.addFilter(OneLine())


def _guard(process_request: Callable[..., Any], log: Callable[[str], None]) -> Callable[..., Any]:
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    def answer(status: http.HTTPStatus, text: str) -> Response:
        body = f"{status.value} {status.phrase}: {text}\n".encode()
        return Response(status.value, status.phrase, Headers({"Content-Type": "text/plain; charset=utf-8",
                                                               "Content-Length": str(len(body))}), body)

    def guarded(connection: Any, request: Any) -> Any:
        if len(request.path) > MAX_URL:
            log(f"refused a request of {len(request.path)} characters (414; the limit is {MAX_URL})")
            return answer(http.HTTPStatus.REQUEST_URI_TOO_LONG, f"the address is longer than {MAX_URL} characters")
        if request.path.startswith(LINK_PREFIX) and request.headers.get("Upgrade") != "websocket":
            request = dataclasses.replace(request, path="/")  # a link to a view (see .link): the app's page
        try:
            return process_request(connection, request)
        except Exception as exc:
            log(f"no such page {request.path[:80]!r} (404; {type(exc).__name__}: {str(exc)[:120]})")
            return answer(http.HTTPStatus.NOT_FOUND, "no such page")

    return guarded


@contextlib.contextmanager
def guarded_serving(log: Callable[[str], None] | None = None) -> Iterator[None]:
    """While a ``viser.ViserServer`` is created in this block, its HTTP handler is wrapped (see the
    module docstring); the log filters stay installed for the process."""
    import websockets.asyncio.server as ws_server

    say = log or (lambda text: logging.getLogger("explorer.app").warning(text))
    _install_filters()
    with _patch_lock:
        original = ws_server.serve

        class GuardedServe(original):  # type: ignore[misc, valid-type]
            def __init__(self, *args: Any, process_request: Any = None, **kwargs: Any) -> None:
                if process_request is not None:
                    process_request = _guard(process_request, say)
                super().__init__(*args, process_request=process_request, **kwargs)

        ws_server.serve = GuardedServe  # type: ignore[misc]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]
