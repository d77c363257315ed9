"""A link that opens the same view: a tab's settings in the page's address.

viser's page builds its websocket's address from the page's own (``http://host:port/path`` becomes
``ws://host:port/path``; the query string is dropped, and a ``#fragment`` never reaches a server), so
the settings travel in the *path*: ``/view/gait=scot-0.40&compare=(none)&param.mH=12&speed=1.5&...``.
The server answers such a page request with the app's page (:func:`.network.guarded_serving` serves
``/`` for it) and reads the path back from the websocket's opening request (:func:`page_request`).
"""

from __future__ import annotations

import math
from typing import Any
from urllib.parse import parse_qsl, quote, urlencode

__all__ = ["PREFIX", "TEXT_KEYS", "link_path", "values_from_path", "page_request", "share_url"]

PREFIX = "/view/"
TEXT_KEYS = ("gait", "compare", "model", "model.gait", "model.compare")  # the names; the rest numbers, "arrows" yes/no


def link_path(values: dict[str, Any]) -> str:
    """The path of a link to ``values`` (the settings by key, see :meth:`.ui.ClientUI._values`)."""
    def text(v: Any) -> str:
        if isinstance(v, bool):
            return "1" if v else "0"
        if isinstance(v, float):
            return f"{v:.10g}"
        return str(v)

    return PREFIX + urlencode([(k, text(v)) for k, v in values.items()], quote_via=quote, safe="()")


def values_from_path(path: str) -> dict[str, Any]:
    """The settings in a link's path (``{}`` for any other path); values that do not parse are left out
    (the handles check ranges and names when they are applied)."""
    if not path.startswith(PREFIX):
        return {}
    out: dict[str, Any] = {}
    for key, raw in parse_qsl(path[len(PREFIX):].partition("?")[0], keep_blank_values=False):
        if key in TEXT_KEYS:
            out[key] = raw
        elif key == "arrows":
            if raw in ("0", "1"):
                out[key] = raw == "1"
        else:
            try:
                value = float(raw)
            except ValueError:
                continue
            if math.isfinite(value):
                out[key] = value
    return out


def page_request(server: Any, client_id: int) -> tuple[str, str]:
    """``(host, path)`` of the websocket request that opened ``client_id``'s connection (viser keeps the
    connection, not the request's path: read from its live connections); ``("", "")`` if unknown."""
    try:
        request = server._websock_server._live_connections[client_id].request
        return str(request.headers.get("Host", "")), str(request.path)
    except (AttributeError, KeyError):
        return "", ""


def share_url(host: str, values: dict[str, Any]) -> str:
    return f"http://{host}{link_path(values)}"
