"""Real-browser tests of the explorer: Playwright driving Debian's Chromium (``/usr/bin/chromium``).

Screenshots are saved under ``test-artifacts/app/`` (gitignored)."""

from __future__ import annotations

import json
import os
import re
import socket
import time
from pathlib import Path

import numpy as np
import pytest

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
CHROMIUM = "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    pytest.skip(f"{CHROMIUM} is missing (.ci/run installs it)", allow_module_level=True)

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts" / "app"

from benchmarks.app import PROBE  # noqa: E402  (the repository root is on sys.path: conftest.py)

COUPLING = """() => Object.values(window.__viserTestpoints.uplots).map(tp => tp.chart)
    .find(c => c.root.querySelector('.u-title').textContent.startsWith('coupling'))"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def app():
    from explorer.app.catalog import GaitCatalog
    from explorer.app.server import ExplorerServer

    server = ExplorerServer("127.0.0.1", _free_port(), gait=GaitCatalog().names()[0])
    assert server.readiness.walker.wait(600), server.readiness.preparing()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


_SHARED: list = []  # the page of the single-page tests, while it is open


@pytest.fixture
def page(browser, app):
    """One page shared by the single-page tests (opening a page costs seconds with software WebGL); it is
    closed when a test opens pages of its own (see :func:`_open`)."""
    if not _SHARED or _SHARED[0].is_closed():
        _SHARED[:] = [_open(browser, app)]
        _OPENED.remove(_SHARED[0])  # kept open for the next single-page test
    return _SHARED[0]


@pytest.fixture(autouse=True)
def _close_pages(app):
    """The pages a test opened are closed when it ends, passed or failed: a page left open keeps drawing its
    animation in the browser, and starved the next test's new page (a failure led to eight)."""
    yield
    for pg in _OPENED:
        if not pg.is_closed():
            pg.close()
    _OPENED.clear()


_OPENED: list = []


TICKS = """() => Object.values(window.__viserTestpoints.uplots).map(tp => tp.chart)
    .filter(c => c.root.offsetParent !== null)
    .map(c => [c.root.querySelector('.u-title').textContent, c.axes.map(a => (a._values || []).length)])"""


def _assert_ticks(page, expected: int = 8) -> None:
    """Every plot on show has tick values on each axis (uPlot draws them on the canvas: its axes' ``_values``
    are what it drew). They were missing on every time plot when no gait was compared (a resize and a data
    update in one render left the axes as computed for the plot's first, 0 px wide, layout)."""
    page.wait_for_function(f"({TICKS})().length === {expected}", timeout=20_000)
    page.wait_for_timeout(1500)  # a few cursor updates, one of which may land with the plots' first layout
    ticks = page.evaluate(TICKS)
    assert len(ticks) == expected and all(n > 0 for _, axes in ticks for n in axes), ticks


MUTATIONS = """(() => { window.__mutations = 0;
    new MutationObserver(() => { window.__mutations += 1; }).observe(document, {subtree: true, childList: true,
                                                                               characterData: true}); })()"""
CONNECT_S = 120.0  # bound on a page's websocket reaching the server after the page loaded
BUILD_S = 120.0  # bound on the server building a page's controls, plots and first walk
STALL_S = 30.0  # a page that shows no change for this long while it should be drawing its first walk has stalled
SHOW_S = 300.0  # and the bound on the whole of its drawing


def _open(browser, app, path: str = "", text: str = "walk #1"):
    """A new page showing its first walk (``text``), after three waits, each bounded and named when it fails:
    the page's websocket reaching the server (the page's scripts run first), the server building the page's UI
    (milliseconds to a second), and the page drawing what the server sent. The last is where the time goes on a
    busy machine: every page open in the browser draws its 3D view in software, so a new page beside two playing
    ones took 45-56 s at load 10-13, against 7 s alone; the single-page tests' page is therefore closed first, and
    the wait lasts while the page keeps changing (its DOM), up to :data:`SHOW_S`, failing after :data:`STALL_S`
    without a change."""
    for shared in _SHARED:  # its animation would compete with the new page for the browser's CPU
        if not shared.is_closed():
            shared.close()
    before = set(app.server.get_clients())
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    _OPENED.append(page)
    page.add_init_script(PROBE)  # the benchmark's in-page latency probe
    page.add_init_script(MUTATIONS)
    page.goto(app.url + path)
    _first_walk(browser, app, page, before, text)
    return page


def _first_walk(browser, app, page, before: set, text: str = "walk #1") -> None:
    """The waits of :func:`_open` for a page just (re)loaded: ``before`` are the server's clients until then."""
    state = {"t0": time.time()}

    def waited(what: str, bound: float) -> str:
        load = open("/proc/loadavg").read().split()[0] if os.path.exists("/proc/loadavg") else "?"
        others = sum(1 for c in browser.contexts for p in c.pages if p is not page and not p.is_closed())
        return (f"{what} within {bound:.0f} s (waited {time.time() - state['t0']:.0f} s in all; load {load}; "
                f"{others} other page(s) open in the browser)")

    _wait_for(lambda: set(app.server.get_clients()) - before, CONNECT_S,
              lambda: waited("the page's websocket did not reach the server", CONNECT_S))
    client = max(set(app.server.get_clients()) - before)
    _wait_for(lambda: client in app.clients, BUILD_S,
              lambda: waited(f"the server did not build client {client}'s UI (controls, plots, first walk)", BUILD_S))
    sent, last, count = time.time(), time.time(), -1
    while page.get_by_text(text).count() == 0:
        n = page.evaluate("window.__mutations")
        if n != count:
            count, last = n, time.time()
        assert time.time() - last < STALL_S, waited(f"the page stalled: no change for {STALL_S:.0f} s, {text!r} not "
                                                    f"shown {time.time() - sent:.0f} s after the server built its UI",
                                                    STALL_S)
        assert time.time() - sent < SHOW_S, waited(f"the page did not show {text!r} (still changing)", SHOW_S)
        time.sleep(0.25)


def _shot(page, name: str) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"))


def _number_box(page, label: str):
    """The number box of a slider or number field, found by its label."""
    row = page.get_by_text(label, exact=True).filter(visible=True).locator("xpath=ancestor::div[3]")
    return row.locator("input.mantine-NumberInput-input").first


def _set_number(page, label: str, value: float) -> None:
    """Put ``value`` into the number box of a slider or number field, found by its label, in one input event.
    No Enter after it: the page's box (react-number-format in Mantine's NumberInput) records the selection at
    every key pressed, and takes the next input event as an edit of that selection; an input event with no key
    before it (this fill, a paste from the mouse's menu) after an Enter in the same box was read against the
    Enter's stale caret, and dropped (0.097 over 0.25 left 0.25) or garbled (-0.03 over 2.5 sent -2.5)."""
    _number_box(page, label).fill(str(value))


def _type_number(page, label: str, value: float) -> None:
    """Type ``value`` into a number box as a user does: click it, select all, one key at a time, Enter (the page
    sends every keystroke: ``2030`` arrives as 2, 20, 203, 2030)."""
    box = _number_box(page, label)
    box.click()
    box.press("ControlOrMeta+a")
    from explorer.app.typed_values import number_text

    box.press_sequentially(number_text(value), delay=120)  # "33", not "33.0" (a box of whole numbers drops the ".")
    box.press("Enter")


def _box_number(box) -> float:
    """The number a page's number box shows (NaN while it shows none)."""
    try:
        return float((box.input_value() or "nan").replace(",", ""))
    except ValueError:
        return float("nan")


def _wait_for(predicate, timeout: float = 30.0, what=lambda: "timed out") -> None:
    deadline = time.time() + timeout
    while not predicate():
        assert time.time() < deadline, what()
        time.sleep(0.05)


def _walk_number(page) -> int:
    text = page.get_by_text("walk #").first.text_content() or ""
    return int(text.split("walk #")[1].split()[0])


def test_page_loads_with_its_controls_and_a_slider_updates_the_plots(page):
    for label in ("Gait", "Compare with", "Playback (× real time)", "Time (s)", "Camera follows"):
        assert page.get_by_text(label, exact=True).count() >= 1, label
    assert page.get_by_text("closed-loop simulation").count() == 1
    cursor = f"(({COUPLING})().data.at(-1).indexOf(1))"  # the cursor series: 1 at the animation's sample
    k0 = page.evaluate(cursor)
    page.wait_for_function(f"{cursor} !== {k0}", timeout=10_000)  # it follows the playing animation
    page.get_by_role("button", name="Pause").click()
    page.get_by_role("button", name="Play").wait_for()
    _assert_ticks(page)
    _shot(page, "01-loaded")
    canvas = page.locator("canvas").nth(1)  # the first uPlot (canvas 0 is the 3D view)
    slab = "window.__viserSceneTree.getState()['/world/ground0/slab'].message.props.dimensions[0]"
    before, n0, length = canvas.screenshot(), _walk_number(page), page.evaluate(slab)
    page.get_by_role("tab", name="Model").click()
    assert page.evaluate("window.__latency.arm()")
    _set_number(page, "mH (kg)", 14)
    latency = page.wait_for_function("window.__latency.result()", timeout=10_000).json_value()
    page.get_by_text(f"walk #{n0 + 1}").wait_for(state="attached", timeout=10_000)
    page.wait_for_function(f"{slab} !== {length}", timeout=10_000)  # the scene follows the plots, paused too
    page.wait_for_timeout(300)
    after = canvas.screenshot()
    assert before != after, "the coupling plot did not change"
    print(f"browser: slider to the coupling plot showing the new walk {latency['shown']:.0f} ms (paused)")
    _shot(page, "02-slider-moved")
    page.get_by_role("tab", name="Plots").click()
    page.get_by_role("tab", name="Derivation").click()
    assert page.locator("math").count() >= 8
    _shot(page, "03-derivation")


def test_bad_upload_is_refused_with_the_reason(page, tmp_path):
    page.get_by_role("tab", name="Files").click()
    bad = tmp_path / "bad-gait.json"
    bad.write_text(json.dumps({"format": "coupling-explorer-gait", "version": 1, "name": "x"}))
    page.locator("input[type=file]").set_input_files(str(bad))
    page.get_by_text("upload refused").first.wait_for(timeout=10_000)
    assert page.get_by_text("missing key").count() >= 1
    # viser's own notice that the bytes arrived does not stand beside the refusal (it said "File uploaded
    # successfully." next to the red reason)
    page.wait_for_timeout(700)  # viser's notice closes by itself after 4 s
    assert page.get_by_text("File uploaded successfully.").count() == 0
    _shot(page, "04-bad-upload")


def test_a_speed_outside_the_optimisers_range_is_brought_in_and_the_page_says_so(page):
    """The Optimise speed box changed a typed 3 to 1.5 without a word (the page's own clamp); now the server hears
    the 3, says what it did and why, and the box shows the speed that will be used."""
    page.get_by_role("tab", name="Optimise / RoA").click()
    _set_number(page, "Speed (m/s)", 3)
    page.get_by_text("Speed (m/s): 3 m/s is outside the optimiser's 0.3 to 1.5 m/s; using 1.5 m/s").first.wait_for(
        timeout=10_000)
    box = page.get_by_text("Speed (m/s)", exact=True).locator("xpath=ancestor::div[3]").locator("input").first
    page.wait_for_function("(el) => el.value === '1.5'", arg=box.element_handle(), timeout=10_000)
    _set_number(page, "Speed (m/s)", 0.5)  # back to the default for the next test


def test_roa_estimation_shows_its_figure(page):
    page.get_by_role("tab", name="Model").click()
    _set_number(page, "mH (kg)", 10)  # the gait's own model: the fast path applies
    page.get_by_role("tab", name="Optimise / RoA").click()
    _set_number(page, "RoA offsets", 3)
    page.get_by_role("button", name="Estimate RoA").click()
    page.get_by_text("tightest bound").first.wait_for(timeout=300_000)  # first call compiles the kernels
    from explorer.app.catalog import GaitCatalog

    assert page.get_by_text(f"RoA of {GaitCatalog().names()[0]} at phase 40%").count() == 1
    page.get_by_role("tab", name="Plots").click()  # the band figure is in the right panel, with the other plots
    plots_x = page.get_by_role("tab", name="Plots").bounding_box()["x"]
    title = page.locator(".u-title", has_text="RoA of").first
    title.wait_for(timeout=10_000)
    assert title.bounding_box()["x"] >= plots_x - 5, (title.bounding_box(), plots_x)
    _assert_ticks(page, expected=9)
    _shot(page, "05-roa")


def test_optimise_adds_a_gait(page):
    pytest.importorskip("explorer.optimize", reason="optimiser not merged yet")
    page.get_by_role("tab", name="Optimise / RoA").click()
    page.get_by_role("button", name="Optimise").click()
    page.get_by_text(re.compile(r"^optimise: ")).first.wait_for(timeout=10_000)  # the job's line, until it ends
    assert page.get_by_role("button", name="Cancel job").is_enabled()
    page.get_by_text("optimised gait scot-0.5 (optimised) added").first.wait_for(timeout=300_000)
    page.get_by_role("tab", name="Walk").click()
    page.get_by_text(re.compile(r"^scot-0\.5 \(optimised\): \d+ step")).first.wait_for(timeout=30_000)
    _shot(page, "06-optimised")


def test_two_pages_have_their_own_sessions_and_keep_animating(browser, app):
    a, b = _open(browser, app), _open(browser, app)
    assert len(app.clients) >= 2
    na, nb = _walk_number(a), _walk_number(b)
    a.get_by_role("tab", name="Model").click()
    _set_number(a, "Kd (1/s)", 20)
    a.get_by_text(f"walk #{na + 1}").wait_for(state="attached", timeout=10_000)
    assert _walk_number(b) == nb  # b's session is untouched
    phase = b.get_by_text("phase:").first
    p1 = phase.inner_text()
    b.wait_for_timeout(1200)
    assert phase.inner_text() != p1, "the second page stopped animating"
    _shot(a, "07-page-a")
    _shot(b, "08-page-b")
    ids = set(app.clients)
    a.close()
    deadline = time.time() + 10
    while len(app.clients) >= len(ids) and time.time() < deadline:
        time.sleep(0.1)
    assert len(app.clients) == len(ids) - 1, "closing a tab did not free its session"
    b.close()


PLOT_BOXES = """() => Array.from(document.querySelectorAll('.u-title')).map(el => {
    const r = el.getBoundingClientRect(); return [el.textContent, r.x, r.width]; })"""


def test_compare_with_keeps_the_plots_in_the_plots_panel_and_none_restores_them(browser, app):
    """Comparing moved every plot out of the right-hand Plots panel into the control panel, and "(none)"
    left the panel blank with console errors; now the plots stay right of the 3D view either way."""
    page = _open(browser, app)
    errors: list[str] = []
    page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    ui = app.clients[max(app.clients)]
    plots_x = page.get_by_role("tab", name="Plots").bounding_box()["x"]
    other = ui.session.catalog.names()[1]
    for value, lanes in ((other, 2), ("(none)", 1)):
        ui.compare.value = value
        page.wait_for_function(f"document.querySelectorAll('.u-title').length === 8 && "
                               f"Array.from(document.querySelectorAll('.u-series th')).some(th => "
                               f"th.textContent.startsWith('B:')) === {'true' if lanes == 2 else 'false'}",
                               timeout=20_000)
        page.wait_for_timeout(500)
        boxes = page.evaluate(PLOT_BOXES)
        assert len(boxes) == 8 and all(x >= plots_x - 5 for _, x, _ in boxes), (value, boxes)
        _assert_ticks(page)
        _shot(page, f"09-compare-{lanes}")
    assert not [e for e in errors if "non-existent" in e], errors
    page.close()


ZOOMED = """async ([lo, hi]) => {
    const charts = Object.values(window.__viserTestpoints.uplots).map(tp => tp.chart)
        .filter(c => c.root.offsetParent !== null && c.scales.cursor !== undefined);
    charts.forEach(c => c.setScale('x', {min: lo, max: hi}));
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
    return charts.map(c => ({title: c.root.querySelector('.u-title').textContent, x: [c.scales.x.min, c.scales.x.max],
                             y: [c.scales.y.min, c.scales.y.max], ticks: c.axes.map(a => (a._values || []).length)}));
}"""
ZOOMED_STEPS = """async () => {
    const c = Object.values(window.__viserTestpoints.uplots).map(tp => tp.chart)
        .find(c => c.root.offsetParent !== null && c.scales.jc !== undefined);
    const n = c.data[0].length, a = Array.from(c.data[1]), last = a.findLastIndex(v => Number.isFinite(v));
    c.setScale('x', {min: last + 1.5, max: n});
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
    return {jc: [c.scales.jc.min, c.scales.jc.max], scot: [c.scales.scot.min, c.scales.scot.max],
            ticks: Math.min(...c.axes.map(a => (a._values || []).length))};
}"""


def test_a_compared_walk_that_fell_first_stops_on_the_plots_and_the_line_over_them_says_why(browser, app):
    """Two walks of different lengths (one falls on rough ground): the one that ended has no values after its end
    on the page's plots (a gap, not its last value held), every plot still has its lines' scales and tick values,
    and the line over the plots names the walk, its end and why."""
    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    try:
        ui.compare.value = "min-coupling-0.40"
        ui.sigma.value = 1.0  # seed 0: scot-0.40 falls in its fourth step, min-coupling-0.40 later
        page.get_by_text(re.compile(r"A \(scot-0.40\) ended at [0-9.]+ s \(fell backwards: .+\): its curves stop "
                                    r"there")).wait_for(timeout=60_000)
        end = ui.session.view.duration
        page.wait_for_timeout(1500)
        got = page.evaluate(f"""() => ({COUPLING})().data.map(a => Array.from(a))""")
        t, a, b = (np.array(got[i], dtype=float) for i in range(3))
        assert np.all(np.isnan(a[t > end + 1e-6])) and np.all(np.isfinite(a[t <= end])) and np.all(np.isfinite(b))
        scales = page.evaluate(f"() => [({COUPLING})().scales.y.min, ({COUPLING})().scales.y.max]")
        assert all(np.isfinite(scales)) and scales[0] < np.nanmin(a) and scales[1] > np.nanmax(b), scales
        _assert_ticks(page)
        _shot(page, "09-compare-fell")
        # a zoom into the gap (past A's end), before the start, and across the end keeps every plot drawn: uPlot's
        # value scale went NaN (and the plot blank) when a series' first visible sample was NaN
        t_end = float(t[-1])
        for lo, hi, name in ((end + 0.05, t_end, "gap"), (-1.0, -0.2, "before"), (end - 0.3, end + 0.3, "across")):
            got = page.evaluate(ZOOMED, [lo, hi])
            bad = [g for g in got if not (np.isfinite(g["y"]).all() and np.allclose(g["x"], [lo, hi], atol=1e-6)
                                          and min(g["ticks"]) > 0)]
            assert len(got) == 7 and not bad, (name, bad)  # the seven time plots
            _shot(page, f"09-compare-fell-zoom-{name}")
        steps = page.evaluate(ZOOMED_STEPS)  # the per-step plot zoomed past A's last step
        assert all(np.isfinite(v).all() for v in steps.values()) and steps["ticks"] > 0, steps
    finally:
        ui.sigma.value = 0.0
        ui.compare.value = "(none)"
        page.close()


def test_the_3d_view_is_uncovered_and_a_fall_is_shown(browser, app):
    """The control panel is docked beside the 3D view, not over it (it covered the biped's hip); a walk
    that falls stops with the biped red and the phase line saying so (it looped, upright, at "-36 % of
    step 2")."""
    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    canvas = page.locator("canvas").first.bounding_box()
    walk_tab = page.get_by_role("tab", name="Walk").bounding_box()
    plots_tab = page.get_by_role("tab", name="Plots").bounding_box()
    assert canvas["x"] >= walk_tab["x"] + 300 and canvas["x"] + canvas["width"] <= plots_tab["x"] + 5, canvas
    view = ui.session.set_setting(mismatch_pct=-30.0, terrain_sigma_cm=1.0, seed=0, steps=8)
    assert view is not None and view.fell
    ui.session.clock.t = max(0.0, view.duration - 0.5)
    ui.session.clock.playing = True
    page.get_by_text("FELL in step").first.wait_for(timeout=20_000)
    page.get_by_role("button", name="Play").wait_for(timeout=10_000)
    page.wait_for_timeout(500)
    colour = page.evaluate("window.__viserSceneTree.getState()['/world/biped0/stance'].message.props.color")
    assert list(colour) == [215, 25, 25], colour
    _shot(page, "10-fell")
    page.close()


def test_a_reload_keeps_the_settings_and_reset_restores_the_defaults(browser, app):
    """A reload lost every setting; now the browser keeps them (and the tab walks with them again), and
    *Reset to defaults* brings every setting back."""
    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    page.get_by_role("tab", name="Model").click()
    _set_number(page, "Kd (1/s)", 20)
    deadline = time.time() + 10
    while ui.session.settings.Kd != 20 and time.time() < deadline:
        time.sleep(0.1)
    assert ui.session.settings.Kd == 20
    page.wait_for_timeout(500)
    before = set(app.server.get_clients())
    page.reload()
    _first_walk(browser, app, page, before, "walk #")
    deadline = time.time() + 20
    ui = app.clients[max(app.clients)]
    while ui.session.settings.Kd != 20 and time.time() < deadline:
        time.sleep(0.1)
    assert ui.session.settings.Kd == 20, "the reload lost the settings"
    page.get_by_role("tab", name="Walk").click()
    page.get_by_role("button", name="Reset to defaults").click()
    deadline = time.time() + 10
    while ui.session.settings.Kd != 10 and time.time() < deadline:
        time.sleep(0.1)
    assert ui.session.settings.Kd == 10 and ui.Kd.value == 10
    page.close()


def test_a_download_takes_one_click(browser, app):
    """One click on a download button saves the file (it showed a notification with a second button)."""
    page = _open(browser, app)
    page.get_by_role("tab", name="Files").click()
    with page.expect_download(timeout=20_000) as download:
        page.get_by_role("button", name="Download current gait file").click()
    assert download.value.suggested_filename.endswith(".json")
    page.get_by_role("tab", name="Plots").click()
    with page.expect_download(timeout=20_000) as download:
        page.get_by_role("button", name="Download the plots' data (CSV)").click()
    assert download.value.suggested_filename.endswith("-plots.csv")
    assert Path(download.value.path()).read_text(encoding="utf-8").startswith("gait,t,step,phase")
    page.locator("svg.ce-portrait").first.wait_for(timeout=20_000)
    page.evaluate("document.querySelector('svg.ce-portrait').scrollIntoView()")  # redrawn as the cursor moves
    page.wait_for_timeout(300)
    _shot(page, "14-phase-portrait")
    page.close()


NOTICES = """() => {
    const box = e => { const r = e.getBoundingClientRect(); return [r.x, r.y, r.right, r.bottom]; };
    return {canvas: box(document.querySelector('canvas')),
            notices: Array.from(document.querySelectorAll('.mantine-Notification-root')).map(box)};
}"""


def test_the_tour_clicks_through_seven_steps_that_set_the_page_up(browser, app):
    """The Tour tab's buttons, clicked as a teacher would: each step says "Step k of 7" and sets the app
    up (step 2 the Y, Yp arrows in the 3D view, step 4 the coupling extremes compared, step 5 rough
    ground, step 6 the three-link biped's extremes compared, step 7 the three-link on rough ground, drawn); the
    glossary is in the tour and in the controls' hover hints."""
    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    s, catalog = ui.session, ui.session.catalog
    page.set_viewport_size({"width": 1366, "height": 768})  # a classroom projector's: a narrow 3D view
    _wait_for(lambda: ui.client.camera.aspect < 0.7 and ui.models._framed_shape == round(ui.client.camera.aspect, 2),
              what=lambda: f"the camera was not aimed for the narrower view (aspect {ui.client.camera.aspect:.2f})")
    page.get_by_role("tab", name="Tour").click()
    page.get_by_role("button", name="Start the tour").click()
    checks = {
        1: lambda: s.view is not None and s.view.gait_name == catalog.names()[0] and s.compare_view is None,
        2: lambda: ui.arrows.value and ui.scene.frame_shown,
        3: lambda: not ui.scene.frame_shown,
        4: lambda: s.compare_view is not None and ui.gait.value == catalog.by_objective("max-coupling")
        and ui.compare.value == catalog.by_objective("min-coupling"),
        5: lambda: s.settings.terrain_sigma_cm == 0.5 and s.compare_view is None,
        6: lambda: ui.models.model == "three-link" and ui.models.other is not None
        and ui.models.compare.value.startswith("min-coupling"),
        7: lambda: ui.models.model == "three-link" and ui.models.other is None and ui.sigma.value == 2.0
        and "ground: " in ui.status.content,
    }
    for k in range(1, 8):
        if k > 1:
            page.get_by_role("button", name="Next").click()
        page.get_by_text(f"Step {k} of 7").wait_for(timeout=10_000)
        deadline = time.time() + 15
        while not checks[k]() and time.time() < deadline:
            time.sleep(0.1)
        assert checks[k](), f"step {k} did not set the page up"
        if k == 2:
            page.wait_for_function("window.__viserSceneTree.getState()['/world/frame/arrows'] !== undefined",
                                   timeout=10_000)
            page.wait_for_timeout(700)
            # no notice (viser's "Software WebGL rendering detected" stays until closed) over the upper part of the
            # 3D view, where the camera frames the hip and its Y, Yp arrows: it covered the Yp arrow at the top left
            got = page.evaluate(NOTICES)
            c = got["canvas"]
            area = (c[0], c[1], c[2], c[1] + 0.6 * (c[3] - c[1]))
            over = [n for n in got["notices"] if n[0] < area[2] and n[2] > area[0] and n[1] < area[3] and n[3] > area[1]]
            assert not over, (area, got)
            print(f"tour step 2: {len(got['notices'])} notice(s) on the page, none over the 3D view's upper part")
            # the hip and both arrows' ends lie inside the page's camera view (re-aimed for the projector's page;
            # the Yp arrow ran off the top, the Y arrow reached the right edge)
            from explorer.app.scene import project

            cam = ui.client.camera
            ends = ui.scene._arrows["arrows"].points.reshape(-1, 3) + np.asarray(ui.scene.world.position)
            xy = project(ends, np.asarray(cam.look_at), np.asarray(cam.position), cam.fov, cam.aspect)
            assert np.all(np.abs(xy) < 0.97), (xy, cam.aspect)
            print(f"tour step 2 at 1366 x 768 (aspect {cam.aspect:.2f}): the arrows' ends at "
                  f"{np.round(xy, 2).tolist()}")
        page.wait_for_timeout(700)
        _shot(page, f"12-tour-{k}")
    assert page.get_by_role("button", name="Next").is_disabled()
    page.get_by_text("Glossary").click()
    page.get_by_text("specific cost of transport").first.wait_for(timeout=5_000)
    _shot(page, "12-tour-glossary")
    page.get_by_role("button", name="Start the tour").click()
    page.get_by_text("Step 1 of 7").wait_for(timeout=10_000)
    page.close()


def test_the_derivation_panel_fits_and_shows_the_values_at_the_cursor(browser, app):
    """The derivations fit the panel (the two-link one was 915 px wide in a 520 px panel, cut off; the three-
    and five-link ones had quotients up to 2,100 px wide): every entry fits or wraps; the value of each
    two-link quantity at the cursor is right under its formula, and follows the cursor."""
    widths = """Array.from(document.querySelectorAll('.ce-eq')).map(e =>
        [e.scrollWidth, e.clientWidth, e.textContent.slice(0, 40)])"""
    page = _open(browser, app)
    page.get_by_role("tab", name="Derivation").click()
    page.get_by_text("Named subexpressions").wait_for(timeout=20_000)
    page.locator(".ce-val").first.wait_for(timeout=20_000)
    page.wait_for_timeout(500)
    got = page.evaluate(widths)
    assert len(got) >= 12 and all(sw <= cw + 1 for sw, cw, _ in got), got
    beside = page.evaluate("""Array.from(document.querySelectorAll('.ce-val')).map(v => {
        const mine = v.closest('.ce-val').getBoundingClientRect().top;
        const eqs = Array.from(document.querySelectorAll('.ce-eq')).filter(e => e.getBoundingClientRect().bottom <= mine + 1);
        return [v.textContent, eqs.length ? mine - eqs[eqs.length - 1].getBoundingClientRect().bottom : 1e9]; })""")
    names = [text.split(" = ")[0] for text, _ in beside]
    assert {"M", "Y", "Yp", "w", "s", "B3", "B5", "ds/dt"} <= set(names), beside
    assert all(0 <= gap < 30 for _, gap in beside), beside  # under the formula just above, no other in between
    s_value = page.locator(".ce-val", has_text="s = ").first
    before = s_value.text_content()
    page.wait_for_function(f"Array.from(document.querySelectorAll('.ce-val')).some(v => v.textContent.startsWith('s = ')"
                           f" && v.textContent !== {json.dumps(before)})", timeout=10_000)  # it follows the cursor
    _shot(page, "13-derivation")
    for model in ("three-link", "five-link"):
        page.locator("input.mantine-Select-input").last.click()
        page.get_by_role("option", name=model, exact=True).click()
        page.get_by_text(f"Model {model}").wait_for(timeout=300_000)
        page.wait_for_timeout(800)
        got = page.evaluate(widths)
        assert len(got) >= 12 and all(sw <= cw + 1 for sw, cw, _ in got), (model, [g for g in got if g[0] > g[1] + 1])
        assert page.locator(".ce-val").count() == 0  # no live values for a model the app does not walk
        _shot(page, f"13-derivation-{model}")
    page.close()


def test_a_link_opens_the_same_view(browser, app):
    """The settings travel in the page's address (its path: viser's page carries it into its websocket's
    opening request): a page opened at a view's link comes up in that view, and the Walk tab's box holds
    the link of the view on show, which opens the same view again (a reload lost every setting)."""
    from explorer.app.catalog import GaitCatalog

    names = GaitCatalog().names()
    want = {"gait": names[1], "compare": names[0], "mH": 12.0, "Kd": 20.0, "steps": 3, "speed": 2.0}

    def opened(url):
        before = set(app.clients)
        page = _open(browser, app, url.removeprefix(app.url), "walk #")
        deadline = time.time() + 20
        ui = app.clients[max(set(app.clients) - before)]
        s = ui.session

        def state():
            return {"gait": s.gait_name, "compare": s.compare_name, "mH": s.settings.params.get("mH"),
                    "Kd": s.settings.Kd, "steps": s.settings.steps, "speed": s.clock.speed}

        while state() != want and time.time() < deadline + 10:
            time.sleep(0.1)
        assert state() == want, state()
        return page, ui

    link = f"{app.url}/view/gait={names[1]}&compare={names[0]}&param.mH=12&Kd=20&steps=3&speed=2"
    page, ui = opened(link)
    box = page.get_by_text("Link to this view", exact=True).locator("xpath=ancestor::div[3]").locator("input").first
    page.wait_for_function("(el) => el.value.includes('param.mH=12') && el.value.includes('speed=2')",
                           arg=box.element_handle(), timeout=10_000)
    shared = box.input_value()
    assert shared.startswith(app.url + "/view/") and f"gait={names[1]}" in shared, shared
    page.wait_for_function("window.__viserSceneTree.getState()['/world/biped1/stance'] !== undefined",
                           timeout=20_000)  # both lanes in the 3D view
    page.wait_for_timeout(1500)
    _shot(page, "15-link")
    # the 3D view shows the bipeds (aimed in the page's first second, the camera looked at nothing: only the
    # axes' gizmo drew, about 1,800 dark pixels; the two bipeds and their ground make about 7,000)
    import io

    from PIL import Image

    shade = Image.open(io.BytesIO(page.locator("canvas").first.screenshot())).convert("L")
    dark = sum(shade.histogram()[:150])
    assert dark > 3500, f"the 3D view is empty ({dark} dark pixels)"
    again, _ = opened(shared)  # the box's link opens the same view
    page.close()
    again.close()


def test_every_slider_says_when_a_typed_value_is_outside_its_range(browser, app):
    """A value typed (a key at a time, as a user types) into a slider's number box or a bounded number box beyond
    its range: the server brings it into the range once the typing has stopped, the page says so, naming the
    control, and the control keeps a value in its range; for every slider and box: the Walk tab's (Time too), the
    Table I sliders, the gains, the terrain's sigma and seed, the hip-mass mismatch, the Optimise / RoA boxes and
    the three-link's plant sliders. It failed for the plant sliders, Time, the seed and the mismatch (values
    dropped, or a typed -0.03 for Time sent as -2.5 and kept); and the server's clamp of the first keystroke was
    written into the box under the typing (Kp typed 2030: the 2 came back as 10)."""
    from explorer.app.typed_values import number_text

    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    page.get_by_role("button", name="Pause").click()
    said_all: list[str] = []  # every line the page is given
    shown = ui.message
    ui.message = lambda text, *, error=False: (said_all.append(text), shown(text, error=error))[1]
    tabs = {"Walk": [ui.speed, ui.time, ui.steps],
            "Model": [*ui.params.values(), ui.Kp, ui.Kd, ui.sigma, ui.seed, ui.mismatch],
            "Optimise / RoA": [ui.opt_length, ui.roa_phase, ui.roa_offsets]}

    def check(handles, where):
        missed = []
        for h in handles:
            before, lo, hi, step = h.value, float(h.min), float(h.max), float(h.step or 1)
            mid = lo + round((hi - lo) / 2 / step) * step
            for typed, bound, end in ((hi + 3 * step, hi, "top"), (lo - 3 * step, lo, "bottom")):
                # the page's box turns a typed "-0" into "0" (viser's page sends the "-0" Mantine keeps as text
                # as the number -0, shown as 0): "-0.2" arrives as 0.2, a value in the range, so none is typed
                typed = -1.0 if -1.0 < typed < 0.0 else round(typed, 6)
                h.value = mid  # from the server: no note
                box = _number_box(page, h.label)
                _wait_for(lambda: _box_number(box) == pytest.approx(mid, abs=step / 2), 30.0,
                          lambda: f"{h.label}: the box shows {box.input_value()!r}, not {mid:g}")
                page.wait_for_timeout(300)
                said_all.clear()
                _type_number(page, h.label, typed)
                said = re.compile(rf"^{re.escape(h.label)}: ({re.escape(number_text(typed))} is outside .*"
                                  rf"; (using {re.escape(number_text(bound))}|keeping .*)$|"
                                  rf"{re.escape(number_text(bound))} is the {end} of its range)")


                def done() -> bool:  # said, in the range, and the box shows it
                    return any(said.search(t) for t in said_all) and lo <= h.value <= hi \
                        and _box_number(box) == pytest.approx(float(h.value), abs=step / 2)

                deadline = time.time() + 15
                while not done() and time.time() < deadline:
                    time.sleep(0.1)
                if not done():
                    missed.append((where, h.label, typed, h.value, box.input_value(), list(said_all)))
            h.value = before
        return missed

    missed = []
    for tab, handles in tabs.items():
        page.get_by_role("tab", name=tab).click()
        missed += check(handles, tab)
    _shot(page, "16-slider-out-of-range")
    page.get_by_role("tab", name="Model").click()
    ui.models.choice.value = "three-link"
    page.get_by_text("three-link: plant parameters").first.wait_for(timeout=60_000)
    missed += check(list(ui.models.params.sliders["three-link"].values()), "three-link plant")
    _shot(page, "16-slider-out-of-range-three-link")
    ui.models.choice.value = "two-link"
    for m in missed:
        print("missed:", m)
    assert not missed, missed
    page.close()


def test_a_resize_re_aims_a_camera_left_alone_and_keeps_one_the_user_has_orbited(browser, app):
    """Resizing the window re-aims the camera for the view's new shape while the user has not moved it; a camera
    the user has orbited (dragged in the 3D view) stays where the user left it (a resize reset it to the framing)."""
    from explorer.app.scene import camera_view, two_link_arrows, two_link_height, two_link_span

    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    cam = ui.client.camera

    def aimed() -> bool:  # the camera is where the framing for the view's shape puts it
        views = ui.session.views()
        look_at, position = camera_view(two_link_height(views[0].leg_length), [0.0], cam.fov, cam.aspect,
                                        span=two_link_span(views), arrows=two_link_arrows(views[0].leg_length))
        return bool(np.allclose(cam.position, position, atol=0.05) and np.allclose(cam.look_at, look_at, atol=0.05))

    def where() -> str:
        views = ui.session.views()
        want = camera_view(two_link_height(views[0].leg_length), [0.0], cam.fov, cam.aspect,
                           span=two_link_span(views), arrows=two_link_arrows(views[0].leg_length))
        return f"aspect {cam.aspect:.3f}: camera {np.round(cam.position, 3)} at {np.round(cam.look_at, 3)}, " \
               f"framing {np.round(want[1], 3)} at {np.round(want[0], 3)}"

    def settled() -> tuple[np.ndarray, np.ndarray]:  # the page's camera once it has stopped moving (its damping)
        last = None
        while True:
            now = np.array(cam.position), np.array(cam.look_at)
            if last is not None and np.allclose(now[0], last[0], atol=1e-4) and np.allclose(now[1], last[1],
                                                                                           atol=1e-4):
                return now
            last = now
            page.wait_for_timeout(700)

    _wait_for(aimed, 60.0, lambda: f"the camera was not aimed ({where()})")
    page.set_viewport_size({"width": 1366, "height": 768})  # left alone: re-aimed for the narrower view
    _wait_for(lambda: cam.aspect < 0.7 and aimed(), 60.0,
              lambda: f"the camera was not re-aimed for the narrower view ({where()})")
    box = page.locator("canvas").first.bounding_box()
    x, y = box["x"] + 0.5 * box["width"], box["y"] + 0.6 * box["height"]
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 120, y + 30, steps=12)  # orbit
    page.mouse.up()
    _wait_for(lambda: not aimed(), 20.0, lambda: "the drag did not move the camera")
    orbited = settled()
    page.set_viewport_size({"width": 1920, "height": 1080})
    _wait_for(lambda: cam.aspect > 0.8, 30.0, lambda: f"the page did not report its new shape ({cam.aspect:.2f})")
    page.wait_for_timeout(2000)  # the animation's frames would have re-aimed it by now
    kept = np.array(cam.position), np.array(cam.look_at)
    assert np.allclose(kept[0], orbited[0], atol=0.02) and np.allclose(kept[1], orbited[1], atol=0.02), \
        (orbited, kept)
    assert not aimed()
    _shot(page, "17-orbit-kept-after-resize")
    page.close()
