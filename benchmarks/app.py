"""Explorer app benchmark: slider-to-plot latency and animation frame rate (measured, not asserted).

1. Server side: ``Session.set_param`` (re-simulate the walk and repack the plot data), median of 20
   slider moves.
2. In the browser (Playwright + Chromium at /usr/bin/chromium, when available): from typing a new
   hip mass into the slider's box to the page showing the new walk's number, median of 5; and the
   animation frame rate: frames the server pushed per second to the page, and frames the browser
   drew per second (requestAnimationFrame), over 5 s.

3. Five tabs at once, one of them running an RoA job: the slider latency in the other four.

Run: ``python3 benchmarks/app.py`` (a few minutes).
"""

from __future__ import annotations

import contextlib
import os
import socket
import statistics
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing


ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@contextlib.contextmanager
def served(gait: str) -> Iterator[tuple[Any, Any]]:
    """An explorer server on a free loopback port and a headless Chromium: ``(server, browser)``."""
    from playwright.sync_api import sync_playwright

    from explorer.app.server import ExplorerServer

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    app = ExplorerServer("127.0.0.1", port, gait=gait)
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            try:
                yield app, b
            finally:
                b.close()
    finally:
        app.stop()


def server_latency() -> None:
    from explorer.app.session import Session
    from explorer.app.views import Settings

    s = Session(gait="passive-0.05")
    s.settings = Settings()
    s.resimulate()
    times = []
    for k in range(20):
        t0 = time.perf_counter()
        s.set_param("mH", 10.0 + 0.1 * (k + 1))
        times.append(time.perf_counter() - t0)
    print(f"server: slider move to new plot data, median {1000 * statistics.median(times):.1f} ms, "
          f"max {1000 * max(times):.1f} ms ({s.settings.steps} steps per walk, 20 moves)")


def browser() -> None:
    if not os.path.exists("/usr/bin/chromium"):
        print("browser: skipped (/usr/bin/chromium is missing)")
        return
    with served("passive-0.05") as (app, b):
        page = b.new_page(viewport={"width": 1500, "height": 950})
        page.goto(app.url)
        page.get_by_text("walk #1").wait_for(timeout=60_000)
        ui = next(iter(app.clients.values()))
        f0, t0 = ui.frames, time.perf_counter()
        drawn = page.evaluate("""() => new Promise(done => { let n = 0; const t0 = performance.now();
            const f = () => { n++; if (performance.now() - t0 < 5000) requestAnimationFrame(f);
                              else done(n / ((performance.now() - t0) / 1000)); };
            requestAnimationFrame(f); })""")
        pushed = (ui.frames - f0) / (time.perf_counter() - t0)
        print(f"animation: server pushed {pushed:.1f} frames/s (target 30), browser drew {drawn:.1f} frames/s "
              "(software WebGL, headless)")
        page.get_by_role("tab", name="Model").click()
        row = page.get_by_text("mH (kg)", exact=True).locator("xpath=ancestor::div[3]")
        box = row.locator("input.mantine-NumberInput-input").first
        times = []
        for k in range(5):
            n = ui.plots.revision
            t0 = time.perf_counter()
            box.fill(str(11 + k))
            box.press("Enter")
            page.get_by_text(f"walk #{n + 1}").wait_for(state="attached", timeout=30_000)
            times.append(time.perf_counter() - t0)
        print(f"browser: slider move to updated page, median {1000 * statistics.median(times):.0f} ms, "
              f"max {1000 * max(times):.0f} ms (5 moves, animation playing)")


def five_tabs() -> None:
    """Five pages at once; the first runs an RoA estimation in the background while each of the other
    four moves a slider (animation paused): the slider-to-page latency of every tab, and whether the
    busy tab kept animating."""
    if not os.path.exists("/usr/bin/chromium"):
        print("five tabs: skipped (/usr/bin/chromium is missing)")
        return
    with served("scot-0.50") as (app, b):
        pages = []
        for _ in range(5):
            pg = b.new_page(viewport={"width": 1300, "height": 900})
            pg.goto(app.url)
            pg.get_by_text("walk #1").wait_for(timeout=120_000)
            pages.append(pg)
        busy = pages[0]
        busy.get_by_role("tab", name="Optimise / RoA").click()
        busy.get_by_role("button", name="Estimate RoA").click()
        phase = busy.get_by_text("phase:").first
        times = []
        for k, pg in enumerate(pages[1:]):
            pg.get_by_role("button", name="Pause").click()
            pg.get_by_role("tab", name="Model").click()
            row = pg.get_by_text("mH (kg)", exact=True).locator("xpath=ancestor::div[3]")
            box = row.locator("input.mantine-NumberInput-input").first
            n = int((pg.get_by_text("walk #").first.text_content() or "walk #1").split("walk #")[1].split()[0])
            t0 = time.perf_counter()
            box.fill(str(11 + k))
            box.press("Enter")
            pg.get_by_text(f"walk #{n + 1}").wait_for(state="attached", timeout=30_000)
            times.append(time.perf_counter() - t0)
        busy.get_by_role("tab", name="Walk").click()
        p1 = phase.inner_text()
        busy.wait_for_timeout(1000)
        moving = phase.inner_text() != p1
        print(f"five tabs (one running an RoA job): slider to updated page in the other four, median "
              f"{1000 * statistics.median(times):.0f} ms, max {1000 * max(times):.0f} ms (animation paused, "
              f"target 250 ms); the busy tab {'kept' if moving else 'did NOT keep'} animating")


if __name__ == "__main__":
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    server_latency()
    browser()
    five_tabs()
