import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("COUPLING_EXPLORER_CACHE", str(ROOT / ".ci-cache"))

from derivations.derive import derive  # noqa: E402
from derivations.models import MODELS, get_model  # noqa: E402

ALL_MODELS = list(MODELS)


@pytest.fixture(scope="session")
def derivations_by_name():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = derive(get_model(name))
        return cache[name]

    return get


@pytest.fixture(scope="module")
def connected(request):
    """``(server, the client's ClientUI, the Wire)``: the explorer served on a free port with one websocket client
    (tests/test_app_wire.py's :class:`Wire`), shared by a module's tests. A module that sets ``WAIT_FOR_WALKER =
    True`` first waits for the compiled two-link walker (from the cache)."""
    import time

    from test_app_wire import Wire, _free_port

    from explorer.app.server import ExplorerServer

    app = ExplorerServer("127.0.0.1", _free_port(), gait="passive-0.05")
    if getattr(request.module, "WAIT_FOR_WALKER", False):
        assert app.readiness.walker.wait(600), app.readiness.preparing()
    wire = Wire(f"ws://127.0.0.1:{app.port}")
    deadline = time.time() + 60
    while not app.clients and time.time() < deadline:
        time.sleep(0.05)
    assert app.clients, "the server did not take the connection"
    yield app, next(iter(app.clients.values())), wire
    wire.close()
    app.stop()
