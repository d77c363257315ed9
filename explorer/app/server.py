"""The explorer's server: one viser server, one :class:`.ui.ClientUI` (and its own session) per tab.

Listens on 127.0.0.1 by default; ``host="0.0.0.0"`` (``--host 0.0.0.0``) exposes the app to the
network and is an explicit choice. Closing a tab cancels its job and frees its state.
"""

from __future__ import annotations

import threading
import time
import webbrowser
from typing import Any

__all__ = ["ExplorerServer", "serve", "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class ExplorerServer:
    """A running explorer: ``url``, the per-client UIs in ``clients``, ``stop()``."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, gait: str | None = None,
                 animate: bool = True) -> None:
        import viser

        from .catalog import GaitCatalog
        from .views import Settings, walk_view

        first = GaitCatalog().names()[0]
        walk_view(GaitCatalog().get(first), Settings(steps=1))  # compile (or load) the walker, warm the gait cache
        self._gait = gait
        self._animate = animate
        self.clients: dict[int, Any] = {}
        self._lock = threading.Lock()
        self.server = viser.ViserServer(host=host, port=port, label="coupling-explorer", verbose=False)
        self.host, self.port = host, int(self.server.get_port())
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def url(self) -> str:
        shown = "localhost" if self.host == "0.0.0.0" else self.host  # the address viser prints too
        return f"http://{shown}:{self.port}"

    def _connect(self, client: Any) -> None:
        from .ui import ClientUI

        ui = ClientUI(client, gait=self._gait, animate=self._animate)
        with self._lock:
            self.clients[client.client_id] = ui

    def _disconnect(self, client: Any) -> None:
        with self._lock:
            ui = self.clients.pop(client.client_id, None)
        if ui is not None:
            ui.close()

    def stop(self) -> None:
        with self._lock:
            uis = list(self.clients.values())
            self.clients.clear()
        for ui in uis:
            ui.close()
        self.server.stop()


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, open_browser: bool = True) -> int:
    """Run the explorer until interrupted (Ctrl-C); prints the address."""
    app = ExplorerServer(host, port)
    print(f"coupling-explorer is running at {app.url}  (Ctrl-C to stop)", flush=True)
    if host == "0.0.0.0":
        print("listening on every network interface (--host 0.0.0.0): anyone who can reach this machine can use it",
              flush=True)
    if open_browser:
        threading.Thread(target=webbrowser.open, args=(app.url,), daemon=True).start()
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
    return 0
