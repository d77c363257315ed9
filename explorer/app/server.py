"""The explorer's server: one viser server, one :class:`.ui.ClientUI` (and its own session) per tab.

Listens on 127.0.0.1 by default; ``host="0.0.0.0"`` (``--host 0.0.0.0``) exposes the app to the
network and is an explicit choice. Closing a tab cancels its job and frees its state.

The server answers at once: the compiled walker and the derivation panel are prepared in the
background (:mod:`.warmup`), and each page says what is being prepared until it is ready.
"""

from __future__ import annotations

import contextlib
import io
import signal
import threading
import time
import webbrowser
from collections.abc import Callable
from typing import Any

__all__ = ["ExplorerServer", "serve", "DEFAULT_HOST", "DEFAULT_PORT", "SETTING_UP"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
SETTING_UP = ("**Setting up this page**: its controls, plots and first walk (a few seconds; longer on a first start "
              "or a busy machine)")


class ExplorerServer:
    """A running explorer: ``url``, the per-client UIs in ``clients``, ``stop()``."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, gait: str | None = None,
                 animate: bool = True, log: Callable[[str], None] | None = None) -> None:
        import viser

        from .network import guarded_serving
        from .warmup import Readiness

        self.readiness = Readiness(log=log)
        self._gait = gait
        self._animate = animate
        self.clients: dict[int, Any] = {}
        self._lock = threading.Lock()
        # viser prints its own address panel; the explorer prints one line with the address instead
        with guarded_serving(log), contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host=host, port=port, label="coupling-explorer", verbose=False)
        from .scene import INITIAL_ASPECT, camera_view, two_link_arrows, two_link_height

        look_at, position = camera_view(two_link_height(1.0), [0.0], aspect=INITIAL_ASPECT,
                                        arrows=two_link_arrows(1.0))  # as a page aims it
        self.server.initial_camera.look_at = tuple(look_at)
        self.server.initial_camera.position = tuple(position)
        self.host, self.port = host, int(self.server.get_port())
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._hear_uploads()
        if log is not None:
            log(f"running at {self.url}  (Ctrl-C to stop)")
        self.readiness.start()

    @property
    def url(self) -> str:
        shown = "localhost" if self.host == "0.0.0.0" else self.host  # the address viser prints too
        return f"http://{shown}:{self.port}"

    def _hear_uploads(self) -> None:
        """Each tab learns the id of the upload it starts (viser's page names its upload notification after it,
        see :meth:`.ui.ClientUI.upload_started`)."""
        from viser import _messages

        def started(client_id: int, message: Any) -> None:
            with self._lock:
                ui = self.clients.get(client_id)
            if ui is not None:
                ui.upload_started(str(message.transfer_uuid))

        try:
            self.server._websock_server.register_handler(_messages.FileTransferStartUpload, started)
        except AttributeError:  # another viser: its notice stays beside a refusal
            pass

    def _connect(self, client: Any) -> None:
        """A new tab: its UI (and its session's first walk). That takes a few seconds on a first start or a busy
        machine (the app's modules load, the first walk is made), so the page says what it waits for until then."""
        notice = client.gui.add_markdown(SETTING_UP)
        try:
            from .link import page_request
            from .ui import ClientUI

            host, path = page_request(self.server, client.client_id)
            ui = ClientUI(client, gait=self._gait, animate=self._animate, readiness=self.readiness,
                          page=(host or f"{self.host}:{self.port}", path))
        finally:
            notice.remove()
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
        self.readiness.stop()
        self.server.stop()


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, open_browser: bool = True) -> int:
    """Run the explorer until interrupted (Ctrl-C); prints the address, then what it prepares in the
    background and when it is ready."""

    def log(text: str) -> None:
        print(f"coupling-explorer: {text}", flush=True)

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt  # a SIGTERM stops the server as Ctrl-C does (its preparing process too)

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, interrupt)
    app = ExplorerServer(host, port, log=log)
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
