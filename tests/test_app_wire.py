"""The explorer's messages on the wire, as a browser receives them: a websocket client speaking viser's
protocol to a running server, no browser needed. Each item received is one message window, which the
page applies as a whole: a window of GUI updates only is applied on arrival, a window that touches
the 3D scene waits for the next 3D frame (viser's client, ``messageQueue.ts``)."""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import urllib.error
import urllib.request
import warnings

import pytest

msgspec = pytest.importorskip("msgspec", reason="viser's wire format needs msgspec")
zstandard = pytest.importorskip("zstandard", reason="viser's wire format needs zstandard")
ws_client = pytest.importorskip("websockets.sync.client", reason="websockets is not installed")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _decode(raw: bytes) -> list[dict]:
    """One window: [8 bytes msgpack size][8 bytes compressed size][zstd msgpack][binary buffers]."""
    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + compressed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


class Wire:
    """A websocket client that records every window with the time it arrived."""

    def __init__(self, url: str) -> None:
        import viser

        self.windows: list[tuple[float, list[dict]]] = []
        self._lock = threading.Lock()
        self.closed = ""  # why the connection ended, if it did (a wait on messages then says so)
        # no keepalive pings from this client: its replies and the server's share the test process, where a
        # long compilation in another thread may hold the interpreter for longer than a ping's timeout
        self._ws = ws_client.connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                                     ping_interval=None)
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        # viser counts a client as connected once it reports its camera, as a page does on load
        self.send({"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, -3.0, 1.0],
                   "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 950, "image_width": 976,
                   "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0]})

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        while True:
            try:
                raw = self._ws.recv()
            except ConnectionClosed as exc:
                self.closed = f"{type(exc).__name__}: {exc}"
                return
            assert isinstance(raw, bytes)
            with self._lock:
                self.windows.append((time.perf_counter(), _decode(raw)))

    def since(self, t0: float) -> list[tuple[float, list[dict]]]:
        with self._lock:
            return [(t, w) for t, w in self.windows if t >= t0]

    def send(self, message: dict) -> None:
        self._ws.send(msgspec.msgpack.encode(message))

    def close(self) -> None:
        self._ws.close()


def _is_scene(message: dict) -> bool:
    """Messages that change the 3D scene (and so ask the page for a 3D frame)."""
    return not message["type"].startswith(("Gui", "Notification", "RemoveNotification"))


WAIT_FOR_WALKER = True  # the shared fixture ``connected`` (conftest.py) waits for the compiled walker


def _move_slider(wire: Wire, handle, value: float) -> float:
    t0 = time.perf_counter()
    wire.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})
    return t0


def _wait(predicate, timeout: float = 10.0) -> None:
    deadline = time.time() + timeout
    while not predicate():
        assert time.time() < deadline, "timed out"
        time.sleep(0.02)


@pytest.mark.parametrize("playing", [False, True], ids=["paused", "playing"])
def test_a_new_walks_plots_leave_before_and_apart_from_the_scene(connected, playing):
    """After a slider move the plots' new data come in one window and the scene's update follows in a
    later one, also when the animation is paused; paused, the plots' window holds GUI updates only (the
    page draws it at once instead of waiting for a 3D frame). Playing, a frame of the animation may
    share the plots' window: the page renders 3D frames all the time then anyway."""
    app, ui, wire = connected
    ui.session.clock.playing = playing
    time.sleep(0.3)
    plots = {h._impl.uuid for h in ui.plots._handles.values()}
    n = ui.plots.revision
    t0 = _move_slider(wire, ui.params["mH"], 12.5 if playing else 11.5)
    _wait(lambda: ui.plots.revision == n + 1)

    def data_window():
        for t, w in wire.since(t0):
            got = {m["uuid"] for m in w if m["type"] == "GuiUpdateMessage" and "data" in m["updates"]}
            if got == plots:
                return t, w
        return None

    _wait(lambda: data_window() is not None)
    t_data, window = data_window()
    if not playing:
        assert not [m["type"] for m in window if _is_scene(m)], "the plots waited in a window with scene messages"

    def scene_after():
        return [t for t, w in wire.since(t_data + 1e-9) if any(m.get("name", "").startswith("/world/ground0") for m in w)]

    _wait(lambda: bool(scene_after()), timeout=5.0)  # the scene (the ground under the new footholds) follows
    adds = [m["type"] for _, w in wire.since(t0) for m in w if m["type"].endswith(("CylinderMessage",
                                                                                   "IcosphereMessage"))]
    assert not adds, f"the biped was rebuilt for a hip-mass change: {adds}"


def test_the_cursor_follows_a_playing_animation_and_a_paused_page_gets_no_frames(connected):
    app, ui, wire = connected
    ui.session.clock.playing = True
    time.sleep(0.2)
    t0 = time.perf_counter()
    time.sleep(1.2)
    coupling = ui.plots._handles["coupling"]._impl.uuid
    cursor = [t for t, w in wire.since(t0) for m in w
              if m["type"] == "GuiUpdateMessage" and m["uuid"] == coupling and "data" in m["updates"]]
    assert 1 <= len(cursor) <= 4, f"{len(cursor)} cursor updates in 1.2 s (every 0.5 s expected)"
    poses = [t for t, w in wire.since(t0) if any(_is_scene(m) for m in w)]
    assert len(poses) >= 10, f"only {len(poses)} windows of animation frames in 1.2 s (30 frames/s expected)"
    ui.session.clock.playing = False
    time.sleep(0.3)
    t1 = time.perf_counter()
    time.sleep(0.5)
    assert not wire.since(t1), "a paused page still receives messages"


def test_an_roa_jobs_progress_reaches_the_page_while_it_runs(connected):
    """*Estimate RoA* clicked (brute force on the passive gait's slope, 9 offsets): the progress bar's
    value rises on the wire during the search and the job's line names the round, before the job's end."""
    app, ui, wire = connected
    ui.session.clock.playing = False
    _move_slider(wire, ui.roa_offsets, 9)
    _wait(lambda: ui.roa_offsets.value == 9)
    t0 = time.perf_counter()
    wire.send({"type": "GuiUpdateMessage", "uuid": ui.estimate._impl.uuid, "updates": {"value": True}})
    _wait(lambda: ui.session.job is not None and ui.session.job.name == "RoA")
    outcome = ui.session.job.wait(600)  # minutes where this process compiles the search first (cold caches)
    assert outcome is not None and outcome.status == "done", outcome
    bar, line = ui.progress._impl.uuid, ui.job_text._impl.uuid  # a markdown's text goes out as "_markdown"

    def updates(uuid, prop):
        return [(t, m["updates"][prop]) for t, w in wire.since(t0) for m in w
                if m["type"] == "GuiUpdateMessage" and m["uuid"] == uuid and prop in m["updates"]]

    _wait(lambda: any("done after" in text for _, text in updates(line, "_markdown")))
    t_end = next(t for t, text in updates(line, "_markdown") if "done after" in text)
    inner = [(t, v) for t, v in updates(bar, "value") if 0.0 < v < 100.0 and t < t_end]
    assert len(inner) >= 2, updates(bar, "value")
    assert all(a < b for (_, a), (_, b) in zip(inner, inner[1:])), inner
    assert inner[-1][0] - inner[0][0] >= 0.15, "the progress reached the page in one burst"
    assert any("round" in text and "starts so far" in text for t, text in updates(line, "_markdown") if t < t_end)


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return int(r.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)


def _updates(wire: Wire, t0: float, uuid: str, prop: str) -> list:
    return [m["updates"][prop] for _, w in wire.since(t0) for m in w
            if m["type"] == "GuiUpdateMessage" and m["uuid"] == uuid and prop in m["updates"]]


def test_a_long_address_gets_414_and_junk_messages_are_logged_in_one_line(connected, caplog, capfd):
    """A 5,000-character address is answered 414 (it was a 500 from the static handler), a missing page
    404; messages that are not viser's end their connection with one log line each, no traceback."""
    import viser

    app, ui, wire = connected
    base = f"http://127.0.0.1:{app.port}"
    assert _status(base + "/" + "a" * 5000) == 414
    assert _status(base + "/no/such/page.js") == 404
    assert _status(base + "/") == 200
    caplog.set_level(logging.INFO)
    junk = [b"\x00\xffnot msgpack at all", msgspec.msgpack.encode({"type": "NoSuchMessage"}),
            msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": 5}), "a text frame"]
    for message in junk:
        ws = ws_client.connect(f"ws://127.0.0.1:{app.port}", subprotocols=[f"viser-v{viser.__version__}"])
        ws.send(message)
        deadline = time.time() + 5
        try:
            while time.time() < deadline:
                ws.recv(timeout=0.5)
        except Exception:  # closed by the server (or nothing more to read)
            pass
        ws.close()
    time.sleep(0.5)
    err = capfd.readouterr().err
    assert "Traceback" not in err, err[-2000:]
    records = [r for r in caplog.records if r.name.startswith(("websockets", "asyncio"))]
    assert records, "the junk was not logged at all"
    for r in records:
        assert r.exc_info is None and "\n" not in r.getMessage(), r.getMessage()
    assert _status(base + "/") == 200 and ui.session.view is not None  # the server and the first tab go on


def test_compare_with_keeps_the_plots_in_the_plots_panel(connected):
    """Switching a comparison on or off shows the plots inside the right panel's Plots tab (they moved
    to the bottom of the control panel, and "(none)" did not bring them back). Each set of plots is made
    once and shown or hidden: no plot is removed (a removal that overtook the plot's creation left the
    page updates for a plot it never had: "Tried to update non-existent component")."""
    app, ui, wire = connected
    ui.session.clock.playing = False
    other = ui.session.catalog.names()[0]
    start = time.perf_counter()
    for value in (other, "(none)", other):
        t0 = time.perf_counter()
        wire.send({"type": "GuiUpdateMessage", "uuid": ui.compare._impl.uuid, "updates": {"value": value}})
        _wait(lambda: (ui.session.compare_view is None) == (value == "(none)")
              and ui.plots._compare == (value != "(none)"))
        shown = {h._impl.uuid for h in ui.plots._handles.values()}
        _wait(lambda: shown <= {m["uuid"] for _, w in wire.since(t0) for m in w
                                if m["type"] == "GuiUpdateMessage" and "data" in m["updates"]})
        assert all(h.visible for h in ui.plots._handles.values()), value
        hidden = [h for key, hs in ui.plots._sets.items() if key != ui.plots._compare for h in hs.values()]
        assert not any(h.visible for h in hidden), value
    made = [m for _, w in wire.since(start) for m in w if m["type"] == "GuiUplotMessage"]
    assert len(made) == 8 and {m["container_uuid"] for m in made} == {ui.plots_tab._id}
    uplots = {h._impl.uuid for hs in ui.plots._sets.values() for h in hs.values()}
    removed = [m for _, w in wire.since(start) for m in w if m["type"] == "GuiRemoveMessage" and m["uuid"] in uplots]
    assert removed == []


def test_a_number_outside_the_slider_is_clamped_and_a_refused_one_reset(connected):
    """mH = 0.1 (the slider starts at 1 kg) walks with 1 kg and the box shows 1; L = 0.5 with Lc = 0.9
    (Lc > L) is refused and the L box goes back to the value in use."""
    app, ui, wire = connected
    ui.session.clock.playing = False
    mH, L, Lc = ui.params["mH"], ui.params["L"], ui.params["Lc"]
    t0 = _move_slider(wire, mH, 0.1)
    _wait(lambda: ui.session.settings.params.get("mH") == 1.0)
    _wait(lambda: 1.0 in _updates(wire, t0, mH._impl.uuid, "value"))
    assert mH.value == 1.0
    for handle, value in ((mH, 10.0), (Lc, 0.9)):  # each walk shown before the next move (callbacks run in parallel)
        n = ui.plots.revision
        _move_slider(wire, handle, value)
        _wait(lambda: ui.plots.revision > n)
    time.sleep(0.3)
    t1 = _move_slider(wire, L, 0.5)
    _wait(lambda: ui.session.settings.params.get("L", 1.0) == 1.0 and 1.0 in _updates(wire, t1, L._impl.uuid, "value"))
    assert L.value == 1.0 and "Lc" in ui.error.content
    _move_slider(wire, Lc, 0.5)
    _wait(lambda: ui.session.settings.params.get("Lc") == 0.5)


def test_a_fall_stops_the_animation_and_turns_the_biped_red(connected):
    """A walk that falls: at its end the legs turn red, the animation stops there (no loop back to the
    start) and the phase line says it fell; the phase never reads below 0 %."""
    app, ui, wire = connected
    s = ui.session
    view = s.set_setting(mismatch_pct=-30.0, terrain_sigma_cm=1.0, seed=0, steps=8)
    try:
        assert view is not None and view.fell
        time.sleep(0.3)
        t0 = time.perf_counter()
        s.clock.t = max(0.0, view.duration - 0.3)
        s.clock.playing = True
        _wait(lambda: s.stopped_at_fall)
        _wait(lambda: ui.scene.fallen(0))
        assert not s.clock.playing and s.clock.t == view.duration
        time.sleep(0.5)
        assert s.clock.t == view.duration, "the animation looped after the fall"
        phase = _updates(wire, t0, ui.phase._impl.uuid, "_markdown")
        assert phase and "FELL in step" in phase[-1], phase
        red = [m for _, w in wire.since(t0) for m in w if m["type"] == "SceneNodeUpdateMessage"
               and m["name"] == "/world/biped0/stance" and "color" in m["updates"]]
        assert red and tuple(red[-1]["updates"]["color"]) == (215, 25, 25), red
        assert all("-" not in text.split("%")[0] for text in phase)
    finally:
        s.set_setting(mismatch_pct=0.0, terrain_sigma_cm=0.0, steps=8)
        s.stopped_at_fall = False
        s.clock.playing = False


def test_a_new_page_says_it_is_being_set_up_until_its_controls_come(connected):
    """A tab's UI takes seconds to make on a first start or a busy machine (the app's modules, the first walk):
    the first thing the page is sent says so, and that notice goes when the controls come."""
    from explorer.app.server import SETTING_UP

    app, _, _ = connected
    wire = Wire(f"ws://127.0.0.1:{app.port}")
    try:
        def gui(kind: str) -> list[dict]:
            return [m for _, w in wire.windows for m in w if m["type"] == kind]

        _wait(lambda: gui("GuiTabGroupMessage") and gui("GuiRemoveMessage"), timeout=120)
        made = [m for _, w in wire.windows for m in w if m["type"].startswith("Gui") and m["type"].endswith(
            "Message") and "props" in m]
        assert made[0]["type"] == "GuiMarkdownMessage" and made[0]["props"]["_markdown"] == SETTING_UP, made[0]
        assert made[0]["uuid"] in {m["uuid"] for m in gui("GuiRemoveMessage")}
    finally:
        wire.close()


def test_a_closed_tab_gets_no_more_messages_queued(connected):
    """After a tab closes, its animation moves no scene node for it (viser warned "Queued a ... on a
    closed connection" for each tab closed while animating)."""
    app, ui, wire = connected
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        before = set(app.clients)
        other = Wire(f"ws://127.0.0.1:{app.port}")
        _wait(lambda: len(set(app.clients) - before) == 1, timeout=30)
        new = app.clients[next(iter(set(app.clients) - before))]
        new.session.clock.playing = True
        time.sleep(0.5)
        other.close()
        _wait(lambda: new.client.client_id not in app.clients)
        time.sleep(0.5)
    closed = [str(w.message) for w in caught if "closed connection" in str(w.message)]
    assert not closed, closed


def test_several_tabs_at_once_on_an_empty_cache_derive_the_model_once_off_their_threads(tmp_path, monkeypatch):
    """Three tabs connecting at once to a new server on an empty derivation cache: the model is derived
    once, by the server's preparing process, not on a client's thread (SymPy is not thread-safe: two tabs
    deriving at once died with RecursionError); every tab walks and gets the equations."""
    import derivations
    from explorer.app import derivation
    from explorer.app.server import ExplorerServer

    monkeypatch.setenv("COUPLING_EXPLORER_CACHE", str(tmp_path))  # the compiled walker's cache stays
    derivation._derivation.cache_clear()
    monkeypatch.setattr(derivation, "_BUILT", {})  # empty for this test; the built panels come back after it
    calls: list[str] = []
    real = derivations.derive

    def spy(model, **kwargs):
        calls.append(threading.current_thread().name)
        return real(model, **kwargs)

    monkeypatch.setattr(derivations, "derive", spy)
    app = ExplorerServer("127.0.0.1", _free_port(), animate=False)
    wires: list[Wire] = []
    try:
        threads = [threading.Thread(target=lambda: wires.append(Wire(f"ws://127.0.0.1:{app.port}"))) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        _wait(lambda: len(app.clients) == 3, timeout=60)
        assert app.readiness.derivation.wait(300)
        _wait(lambda: all("<math" in ui.derivation.content for ui in list(app.clients.values())), timeout=30)
        assert calls == [], calls  # no SymPy derivation in the server process at all
        assert all(ui.session.view is not None for ui in app.clients.values())
        assert any(path.name.startswith("two-link") for path in tmp_path.iterdir())  # derived, not found
        assert app.readiness.walker.wait(300)
        time.sleep(0.5)  # the walker's switch reached every tab before they close
    finally:
        for w in wires:
            w.close()
        app.stop()


class _SlowCompile:
    """Stands for the compiling process of a first start: alive until ``release`` is set."""

    release = threading.Event()
    started = 0

    def __init__(self, *, target, args, **kwargs):
        self.out, self.compile = args

    def start(self):
        from multiprocessing.connection import Connection

        _SlowCompile.started += 1
        self.out = Connection(os.dup(self.out.fileno()))  # its own end, as a child's (the server closes its copy)
        self.out.send(("derivation", "two-link", "<p>the equations</p>"))
        assert self.compile, "the server did not ask for the compilation"

        def compiled():  # the compilation ends when released; no other model's panel is sent
            _SlowCompile.release.wait()
            self.out.send(("compiled", "", ""))
            self.out.close()

        threading.Thread(target=compiled, daemon=True).start()

    def is_alive(self):
        return not _SlowCompile.release.is_set()

    def join(self, timeout=None):
        _SlowCompile.release.wait(timeout)

    exitcode = 0


def test_a_first_start_answers_at_once_and_switches_to_the_compiled_walker(monkeypatch):
    """On a first start (no compiled walker in the cache) the server answers and the page walks the gait's
    own step while the walker compiles in a background process; the page says so, with the time so far
    and about how long it takes; when the walker is ready, the page's walk becomes the closed-loop one."""
    from explorer.app import warmup
    from explorer.app.server import ExplorerServer

    monkeypatch.setattr(warmup, "walker_cached", lambda: False)
    from explorer.app import derivation

    monkeypatch.setattr(derivation, "_BUILT", dict(derivation._BUILT))  # its stub panel is not kept after it
    monkeypatch.setattr(warmup._CTX, "Process", _SlowCompile)
    _SlowCompile.release.clear()
    logged: list[str] = []
    t0 = time.perf_counter()
    app = ExplorerServer("127.0.0.1", _free_port(), log=logged.append)
    try:
        assert time.perf_counter() - t0 < 10 and _status(f"http://127.0.0.1:{app.port}/") == 200
        wire = Wire(f"ws://127.0.0.1:{app.port}")
        _wait(lambda: len(app.clients) == 1, timeout=30)
        ui = next(iter(app.clients.values()))
        assert ui.session.view is not None and "the gait's own step repeated" in ui.session.view.source
        assert "compiling in the background" in ui.notice.content and "s so far" in ui.notice.content
        # the tour's text describes the closed-loop walk: under it, that the page is not like that yet
        assert ui.tour.preparing.content.startswith("*Not yet as described here:* the closed-loop walker is "
                                                    "compiling in the background")
        assert any("compiling the closed-loop walker in the background" in line and "about" in line
                   for line in logged), logged
        assert _SlowCompile.started == 1 and not app.readiness.walker.is_set()
        shown = ui.notice.content
        time.sleep(1.5)
        assert ui.notice.content != shown, "the notice's time so far did not move"
        _SlowCompile.release.set()
        assert app.readiness.walker.wait(120)
        _wait(lambda: ui.session.view.source.startswith("closed-loop simulation"), timeout=30)
        _wait(lambda: ui.notice.content == "", timeout=10)
        assert ui.tour.preparing.content == ""
        assert any("walker is ready" in line for line in logged), logged
        wire.close()
    finally:
        _SlowCompile.release.set()
        app.stop()


def _click(wire: Wire, handle) -> float:
    t0 = time.perf_counter()
    wire.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": True}})
    return t0


def test_the_tours_steps_set_the_page_up_and_step_2_draws_y_and_yp_at_the_hip(connected):
    """Start, Next x4, Back: each step sets the controls it explains (the arrows in step 2, the coupling
    extremes compared in step 4, rough ground in step 5); the arrows stand at the hip along Y and Yp,
    Y = M^-1 B / |M^-1 B|_M computed here from the mass matrix, Yp along q2, and follow the cursor."""
    import numpy as np

    from explorer.app.scene import ARROW_FRONT, to_scene
    from explorer.app.views import plant_and_controller
    from explorer.model import load_model

    app, ui, wire = connected
    s, tour, catalog = ui.session, ui.tour, ui.session.catalog
    try:
        _click(wire, tour.start)
        _wait(lambda: s.view is not None and s.view.gait_name == catalog.names()[0] and s.clock.playing)
        assert "Step 1 of 7" in tour.counter.content and not ui.arrows.value and s.compare_view is None
        t0 = _click(wire, tour.next)
        _wait(lambda: tour.index == 1 and ui.scene.frame_shown)
        assert "Step 2 of 7" in tour.counter.content and ui.speed.value == 0.5
        _wait(lambda: any(m["type"] == "ArrowMessage" and m["name"] == "/world/frame/arrows"
                          for _, w in wire.since(t0) for m in w))
        model = load_model(s.gait.model)
        directions = []
        for t in (0.05, 0.3):  # the arrows follow the cursor
            s.clock.playing = False
            s.clock.t = t
            ui._show(cursor=True)
            view, k = s.view, s.samples()[0]
            pts = np.asarray(ui.scene._arrows["arrows"].points, dtype=float)
            p = model.parameters(plant_and_controller(s.gait, s.settings)[0])
            Minv_B = np.linalg.solve(model.module.mass_matrix(view.trajectory.q[k], p), [1.0, 0.0])
            hip = to_scene(view.trajectory.hip[k]) + np.array([0.0, ARROW_FRONT, 0.0])
            assert np.allclose(pts[:, 0], hip, atol=1e-5), (pts, hip)
            y, yp = pts[0, 1] - pts[0, 0], pts[1, 1] - pts[1, 0]
            assert abs(y[1]) < 1e-6 and abs(yp[0]) < 1e-6 and yp[2] > 0  # in the walk's plane; Yp along +q2
            assert np.allclose(y[[0, 2]] / np.linalg.norm(y), Minv_B / np.linalg.norm(Minv_B), atol=1e-5)
            directions.append(y / np.linalg.norm(y))
        assert not np.allclose(*directions, atol=1e-4), "the arrows did not follow the cursor"
        t1 = _click(wire, tour.next)
        _wait(lambda: tour.index == 2 and not ui.scene.frame_shown)
        _wait(lambda: any(m["type"] == "SetSceneNodeVisibilityMessage" and m["name"] == "/world/frame/arrows"
                          and not m["visible"] for _, w in wire.since(t1) for m in w))
        _click(wire, tour.next)
        most, least = catalog.by_objective("max-coupling"), catalog.by_objective("min-coupling")
        assert most and least and most != least
        _wait(lambda: s.compare_view is not None and s.view.gait_name == most and s.compare_view.gait_name == least)
        assert catalog.get(most).objective["name"] == "max-coupling" and ui.compare.value == least
        _click(wire, tour.next)
        _wait(lambda: s.settings.terrain_sigma_cm == 0.5 and s.compare_view is None)
        assert "Step 5 of 7" in tour.counter.content and "RoA" in tour.text.content
        mode = ui.models
        _click(wire, tour.next)  # the three-link biped: its max-coupling gait beside its min-coupling one
        _wait(lambda: mode.model == "three-link" and mode.other is not None, timeout=60)
        assert "Step 6 of 7" in tour.counter.content and not tour.next.disabled
        assert mode.gait.value.startswith("max-coupling") and mode.compare.value.startswith("min-coupling")
        _click(wire, tour.next)  # the three-link's SCOT gait alone on rough ground
        _wait(lambda: tour.index == 6 and mode.other is None and ui.sigma.value == 2.0
              and "ground: " in ui.status.content, timeout=60)
        assert "Step 7 of 7" in tour.counter.content and tour.next.disabled and mode.gait.value.startswith("scot")
        _click(wire, tour.back)
        _wait(lambda: tour.index == 5 and ui.sigma.value == 0.0 and mode.other is not None, timeout=60)
        _click(wire, tour.back)
        _wait(lambda: tour.index == 4 and mode.model is None and s.settings.terrain_sigma_cm == 0.5)
        _click(wire, tour.back)
        _wait(lambda: tour.index == 3 and s.settings.terrain_sigma_cm == 0.0 and s.compare_view is not None, timeout=30)
    finally:
        for handle, value in ((ui.compare, "(none)"), (ui.gait, "passive-0.05"), (ui.sigma, 0.0), (ui.speed, 1.0),
                              (ui.arrows, False)):
            handle.value = value
        s.clock.playing = False


def test_the_derivation_panel_offers_every_model_and_the_values_at_the_cursor(connected):
    """The preparing process sends every shipped model's panel; a model not built yet says so, is built in
    the background and then shown; the two-link quantities' values follow the cursor."""
    from explorer.app import derivation
    from explorer.app.panel import segments, value_text

    app, ui, wire = connected
    panel, s = ui.reading, ui.session
    assert app.readiness.derivations_sent.wait(300)
    assert app.readiness.received == set(derivation.MODELS)
    # the panel follows the Model choice (the tour's last step chose three-link, then two-link again): the two-link
    # panel is shown once the preparing process's equations have arrived
    _wait(lambda: "M" in panel.names, timeout=60)
    s.clock.playing = False
    s.clock.t = 0.2
    ui._show(cursor=True)
    k = s.samples()[0]
    values, t = s.quantities(k), float(s.view.trajectory.t[k])
    assert {"M", "Y", "Yp", "w", "s", "B3", "B5", "ds/dt"} <= set(panel.names)
    for i, name in enumerate(panel.names):  # each value right after its own formula
        if name in values:
            assert value_text(name, values[name], t) in panel.values[i].content, name
            lhs = {"ds/dt": "<mi>ds/dt</mi>", "B3": "<mn>3</mn></msub>", "B5": "<mn>5</mn></msub>"}.get(name, f"<mi>{name}</mi>")
            assert lhs + "<mo>=</mo>" in panel.pieces[i].content, name
    assert f"s = {s.view.trajectory.s[k]:+.4g}" in panel.values[panel.names.index("s")].content
    derivation._BUILT.pop("acrobot", None)  # as if not built yet (another test may have emptied the cache)
    t0 = time.perf_counter()
    wire.send({"type": "GuiUpdateMessage", "uuid": panel.model._impl.uuid, "updates": {"value": "acrobot"}})
    _wait(lambda: any("Model acrobot" in x for x in _updates(wire, t0, panel.html._impl.uuid, "content")), timeout=60)
    shown = _updates(wire, t0, panel.html._impl.uuid, "content")
    assert shown and "not built yet" in shown[0] and "Model acrobot" in shown[-1], [x[:60] for x in shown]
    assert "two-link model" in panel.note.content  # no live values for a model the app does not walk
    assert all("ce-val'>" not in v.content for v in panel.values)
    panel.model.value = "two-link"
    first = segments(derivation.derivation_html("two-link"))[0][0]
    _wait(lambda: panel.html.content == first, timeout=60)  # as cached (a test fakes it)


def test_the_plots_tab_shows_the_phase_portrait_with_the_limit_cycle(connected):
    """A new walk's phase portrait is drawn at once; the limit cycle, found in the background, joins it."""
    from explorer.app.portrait import _key as _portrait_key

    app, ui, wire = connected
    portrait = ui.portrait
    before = portrait.html.content
    t0 = time.perf_counter()
    # a change that moves the walk and its cycle: the plant's hip mass 5 % off the controller's model. (Not a gain:
    # a walk that starts on the constraint surface never leaves it, so Kp and Kd change neither the walk nor the
    # cycle, and the page is sent nothing new; the cycle is then found in milliseconds, often before the walk's
    # own drawing, which shows it at once.)
    ui.session.set_setting(mismatch_pct=5.0)
    try:
        assert ui.session.settings.mismatch_pct == 5.0
        key = _portrait_key(ui.session.gait_name, ui.session.settings)
        _wait(lambda: portrait._key == key and "<polyline" in portrait.html.content)  # the new walk, at once
        # the cycle is found in a background thread: seconds once the walker is compiled, longer where this
        # test's process compiles a specialisation first (cold caches, a loaded machine)
        _wait(lambda: key in portrait._cycles, timeout=600)
        assert portrait._cycles[key] is not None, "no limit cycle found with the 5 % hip-mass mismatch"
        _wait(lambda: "<title>limit cycle</title>" in portrait.html.content, timeout=30)
        assert portrait.html.content != before, "the new settings did not change the portrait"
        assert not wire.closed, f"the test's connection ended: {wire.closed}"
        uuid = portrait.html._impl.uuid

        def sent() -> list[str]:  # the portrait's content on the wire since t0 (an update, or a new element)
            return [str((m.get("updates") or m.get("props") or {}).get("content", "")) for _, w in wire.since(t0)
                    for m in w if m.get("uuid") == uuid]

        # a liveness bound, not a timing (the message leaves in the next window, within a frame or so)
        deadline = time.time() + 120
        while not any("<title>limit cycle</title>" in x for x in sent()):
            assert time.time() < deadline, (f"the cycle drawn on the server did not reach the page: "
                                            f"{len(wire.since(t0))} windows since, {len(sent())} with the portrait, "
                                            f"connection {'ended: ' + wire.closed if wire.closed else 'open'}")
            time.sleep(0.02)
        assert "Phase portrait (q2, dq2)" in portrait.html.content
        assert ui.portrait.html._impl.parent_container_id == ui.plots_tab._id
    finally:
        ui.session.set_setting(mismatch_pct=0.0)


def test_a_value_typed_a_key_at_a_time_is_brought_in_only_when_the_typing_stops(connected):
    """The page sends every keystroke of a typed number: typing 2030 for Kp (10 to 2000) sends 2, 20, 203, 2030.
    The 2 was brought in at once, and the 10 the server sent back was written into the box under the typing hand
    (the next keys made 100, 1003...); now a value beyond the range is brought in once it has stayed (the typing
    stopped): the box is left alone while the keys come, then shows 2000 and the page says why. Whole numbers are
    written in full (the seed's top, 2147483647, read 2.14748e+09)."""
    from explorer.app.typed_values import SETTLE_S

    app, ui, wire = connected
    ui.session.clock.playing = False
    Kp, seed = ui.Kp, ui.seed
    try:
        t0 = time.perf_counter()
        for typed in (2, 20, 203, 2030):  # a key every 0.15 s
            _move_slider(wire, Kp, typed)
            time.sleep(0.15)
        _wait(lambda: 2000.0 in _updates(wire, t0, Kp._impl.uuid, "value"), timeout=10 + SETTLE_S)
        sent = _updates(wire, t0, Kp._impl.uuid, "value")
        assert sent == [2000.0], sent  # nothing sent to the box while the keys came
        _wait(lambda: ui.session.settings.Kp == 2000.0)
        assert "Kp (1/s²): 2030 is outside 10 to 2000; using 2000" in ui.error.content, ui.error.content
        t1 = _move_slider(wire, seed, 2**31 + 2)
        _wait(lambda: 2**31 - 1 in _updates(wire, t1, seed._impl.uuid, "value"), timeout=10 + SETTLE_S)
        _wait(lambda: ui.session.settings.seed == 2**31 - 1)
        assert "Terrain seed: 2147483650 is outside 0 to 2147483647; using 2147483647" in ui.error.content, \
            ui.error.content
    finally:
        Kp.value, seed.value = 500.0, 0
