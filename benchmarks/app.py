"""Explorer app benchmark: slider-to-plot latency and animation frame rate (measured, not asserted).

1. Server side: ``Session.set_param`` (re-simulate the walk and repack the plot data), median of 20
   slider moves.
2. In the browser (Playwright + Chromium at /usr/bin/chromium, when available), measured inside the
   page, not by polling it from Playwright: from the ``input`` event of the hip-mass box (its
   ``timeStamp``) to the end of the first frame the page renders after the coupling plot received the
   new walk's data (uPlot's ``setData`` with changed values, then ``requestAnimationFrame`` and a task
   after it: that frame has painted the plot). Median of 7 moves, with the animation paused and
   playing; and the animation frame rate: frames the server pushed per second, and frames the browser
   drew per second (``requestAnimationFrame``), over 5 s.
3. Five tabs at once, the first animating and running a long RoA job (brute force, 21 offsets, about
   40 s alone): the same latency in the other four (paused).
   Each tab is brought to the front before its slider moves, as a user switching tabs does: headless
   Chromium stacks its windows, and a window behind another gets about one frame a second.

0. First start (``first_start``): ``coupling-explorer serve`` started as a new process with empty caches
   (``COUPLING_EXPLORER_CACHE`` a new empty directory, ``NUMBA_CACHE_DIR`` unset): the seconds until the
   server answers HTTP, until a page shows its first walk, until the biped walks in the 3D view (its hip
   moves), and until the page shows the compiled closed-loop walk; then the same with the caches it
   filled (warm).

The machine's load is printed first: the browser figures depend on it (software WebGL, 2 cores).

Run: ``python3 benchmarks/app.py`` (about 5 minutes: the first start compiles the walker), or
``python3 benchmarks/app.py first-start`` for the first-start figures alone, ``latency`` for 1 and 2
alone, and ``compare BASELINE_CHECKOUT [ROUNDS]`` for 1 and 2 of this checkout and of another one (the
baseline, e.g. a worktree of ``main``) run alternately, ``ROUNDS`` times each (2 by default), each run
a new process on its own checkout's package, then the medians side by side with their ratio and the
load average of each run (the browser figures move by tens of milliseconds with the machine's load).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

# run from a checkout without installing; ``compare`` points a run at another checkout (the baseline) this way
CHECKOUT = Path(os.environ.get("EXPLORER_BENCH_CHECKOUT", Path(__file__).resolve().parent.parent)).resolve()
sys.path.insert(0, str(CHECKOUT))


ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Installed in every page before it loads. ``arm()`` remembers the coupling plot's data; the first
# ``input`` event after it starts the clock; the first ``setData`` whose values differ from the
# remembered ones stops it after the next rendered frame. viser registers each uPlot chart under
# ``window.__viserTestpoints.uplots`` (its end-to-end test hook).
PROBE = r"""
(() => {
  const P = window.__latency = {input: null, data: null, shown: null, chart: null, ref: null};
  document.addEventListener('input', e => { if (P.ref !== null && P.input === null) P.input = e.timeStamp; }, true);
  const frameDone = then => requestAnimationFrame(() => {
    const ch = new MessageChannel(); ch.port1.onmessage = () => then(performance.now()); ch.port2.postMessage(0); });
  const differs = (a, b) => a.length !== b.length || a.some((v, i) => v !== b[i]);
  P.arm = () => {
    const charts = Object.values((window.__viserTestpoints || {}).uplots || {}).map(tp => tp.chart);
    const c = charts.find(c => (c.root.querySelector('.u-title') || {}).textContent?.startsWith('coupling'));
    if (!c) return false;
    if (P.chart !== c) {
      P.chart = c;
      const setData = c.setData.bind(c);
      c.setData = (d, reset) => {
        setData(d, reset);
        if (P.input !== null && P.data === null && differs(Array.from(d[1]), P.ref)) {
          P.data = performance.now();
          frameDone(t => { P.shown = t; });
        }
      };
    }
    P.ref = Array.from(c.data[1]); P.input = P.data = P.shown = null;
    return true;
  };
  P.result = () => P.shown === null ? null : {shown: P.shown - P.input, data: P.data - P.input};
})();
"""

RAF_RATE = """() => new Promise(done => { let n = 0; const t0 = performance.now();
    const f = () => { n++; if (performance.now() - t0 < 5000) requestAnimationFrame(f);
                      else done(n / ((performance.now() - t0) / 1000)); };
    requestAnimationFrame(f); })"""


@contextlib.contextmanager
def served(gait: str) -> Iterator[tuple[Any, Any]]:
    """An explorer server on a free loopback port and a headless Chromium context with the latency
    probe installed: ``(server, context)``."""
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
                ctx = b.new_context(viewport={"width": 1500, "height": 950})
                ctx.add_init_script(PROBE)
                yield app, ctx
            finally:
                b.close()
    finally:
        app.stop()


def open_page(app: Any, ctx: Any) -> Any:
    page = ctx.new_page()
    page.goto(app.url)
    page.get_by_text("walk #1").wait_for(timeout=120_000)
    return page


def number_box(page: Any, tab: str, label: str) -> Any:
    """The number box of a slider or number field, found by its label on a tab of the page."""
    page.get_by_role("tab", name=tab).click()
    row = page.get_by_text(label, exact=True).locator("xpath=ancestor::div[3]")
    return row.locator("input.mantine-NumberInput-input").first


def set_number(page: Any, tab: str, label: str, value: float) -> None:
    box = number_box(page, tab, label)
    box.fill(f"{value:g}")
    box.press("Enter")


def slider_latency(page: Any, value: float) -> tuple[float, float]:
    """Type ``value`` into the hip-mass box; ``(shown, data)`` in seconds from the input event to the
    coupling plot's new data being shown (painted) and handed to uPlot."""
    box = number_box(page, "Model", "mH (kg)")
    if not page.evaluate("window.__latency.arm()"):
        raise RuntimeError("the coupling plot is not on the page")
    box.fill(f"{value:g}")
    box.press("Enter")
    handle = page.wait_for_function("window.__latency.result()", timeout=30_000, polling=50)
    out = handle.json_value()
    return out["shown"] / 1000, out["data"] / 1000


def report(label: str, times: list[tuple[float, float]]) -> None:
    shown = [s for s, _ in times]
    data = statistics.median(d for _, d in times)
    print(f"{label}: median {1000 * statistics.median(shown):.0f} ms, max {1000 * max(shown):.0f} ms "
          f"({len(times)} moves; the plot had the data after {1000 * data:.0f} ms; target 250 ms)")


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


def browser(moves: int = 7) -> None:
    if not os.path.exists("/usr/bin/chromium"):
        print("browser: skipped (/usr/bin/chromium is missing)")
        return
    with served("passive-0.05") as (app, ctx):
        page = open_page(app, ctx)
        ui = next(iter(app.clients.values()))
        f0, t0 = ui.frames, time.perf_counter()
        drawn = page.evaluate(RAF_RATE)
        pushed = (ui.frames - f0) / (time.perf_counter() - t0)
        print(f"animation: server pushed {pushed:.1f} frames/s (target 30), browser drew {drawn:.1f} frames/s "
              "(software WebGL, headless)")
        report("browser, animation playing: slider to the coupling plot showing the new walk",
               [slider_latency(page, 11 + 0.5 * k) for k in range(moves)])
        page.get_by_role("tab", name="Walk").click()
        page.get_by_role("button", name="Pause").click()
        report("browser, animation paused: slider to the coupling plot showing the new walk",
               [slider_latency(page, 15 + 0.5 * k) for k in range(moves)])


def five_tabs() -> None:
    """Five pages at once; the first animates and runs an RoA estimation in the background while each of
    the other four (paused) moves a slider: the slider-to-plot latency of each, and whether the busy tab
    kept animating."""
    if not os.path.exists("/usr/bin/chromium"):
        print("five tabs: skipped (/usr/bin/chromium is missing)")
        return
    with served("scot-0.40") as (app, ctx):
        pages = [open_page(app, ctx) for _ in range(5)]
        busy = pages[0]
        busy.bring_to_front()
        set_number(busy, "Model", "mH (kg)", 10.5)  # not the gait's own model: the RoA job takes the brute-force path
        set_number(busy, "Optimise / RoA", "RoA offsets", 21)
        busy.get_by_role("button", name="Estimate RoA").click()
        times = []
        for k, pg in enumerate(pages[1:]):
            pg.bring_to_front()
            pg.get_by_role("button", name="Pause").click()
            times.append(slider_latency(pg, 11 + k))
        running = any(ui.session.job is not None and ui.session.job.running for ui in app.clients.values())
        busy.bring_to_front()
        busy.get_by_role("tab", name="Walk").click()
        phase = busy.get_by_text("phase:").first
        p1 = phase.inner_text()
        busy.wait_for_timeout(1000)
        moving = phase.inner_text() != p1
        report("five tabs (one animating and running an RoA job): slider to plot in the other four",
               times)
        print(f"  the RoA job was {'still running' if running else 'done'} after the four moves; the busy tab "
              f"{'kept' if moving else 'did NOT keep'} animating")


def _biped_shown(page: Any) -> bool:
    """Whether the first biped is in the page's 3D scene."""
    return bool(page.evaluate("() => !!(window.__viserSceneTree?.getState() ?? {})['/world/biped0/hip']"))


def start_once(cache: str, label: str) -> dict[str, float]:
    """One start of ``coupling-explorer serve`` in a new process on ``cache``: seconds from the start to
    the HTTP answer, the first walk on the page, the biped walking, and the compiled walker in use."""
    from urllib.request import urlopen

    from playwright.sync_api import sync_playwright

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    root = Path(__file__).resolve().parent.parent
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(COUPLING_EXPLORER_CACHE=cache, PYTHONPATH=str(root))
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "explorer", "serve", "--no-browser", "--port", str(port)],
                            cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out: dict[str, float] = {}
    lines: list[str] = []

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(f"{time.perf_counter() - t0:6.1f} s  {line.rstrip()}")

    import threading

    threading.Thread(target=read, daemon=True).start()
    try:
        url = f"http://localhost:{port}"
        while "http" not in out:
            if proc.poll() is not None or time.perf_counter() - t0 > 300:
                raise RuntimeError("the server did not start:\n" + "\n".join(lines))
            try:
                with urlopen(url, timeout=2) as r:
                    if r.status == 200:
                        out["http"] = time.perf_counter() - t0
            except OSError:
                time.sleep(0.1)
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            try:
                page = b.new_page(viewport={"width": 1500, "height": 950})
                page.goto(url)
                page.get_by_text("walk #").first.wait_for(timeout=300_000)
                out["first walk"] = time.perf_counter() - t0
                phase = page.get_by_text("phase:").first
                first = None
                while "walking" not in out and time.perf_counter() - t0 < 300:  # the biped there, its phase moving
                    text = phase.inner_text() if _biped_shown(page) else None
                    if text and first is None:
                        first = text
                    elif text and text != first:
                        out["walking"] = time.perf_counter() - t0
                    page.wait_for_timeout(50)
                shots = Path(__file__).resolve().parent.parent / "test-artifacts" / "app"
                shots.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(shots / f"first-start-{label.split()[0]}.png"))
                notice = [el.locator("xpath=..").inner_text() for el in page.get_by_text("Preparing:").all()]
                out["notice"] = 1.0 if notice else 0.0
                print(f"  {label}: the page said {notice[0][:160] if notice else '(nothing: the walker was ready)'}",
                      flush=True)
                print(f"  {label}: server answered after {out['http']:.1f} s, first walk shown after "
                      f"{out['first walk']:.1f} s, biped walking after {out.get('walking', float('nan')):.1f} s",
                      flush=True)
                try:
                    page.get_by_text("source: closed-loop simulation").first.wait_for(timeout=1_800_000)
                    out["compiled walker"] = time.perf_counter() - t0
                except Exception:  # playwright's TimeoutError
                    out["compiled walker"] = float("nan")
            finally:
                b.close()
    finally:
        proc.terminate()
        proc.wait(10)
    load = os.getloadavg()[0]
    print(f"first start, {label}: server answered after {out['http']:.1f} s, first walk shown after "
          f"{out['first walk']:.1f} s, biped walking after {out.get('walking', float('nan')):.1f} s, the compiled "
          f"closed-loop walk after {out['compiled walker']:.1f} s (nan: not within 30 min; load average now "
          f"{load:.1f})", flush=True)
    for line in lines:
        print(f"    {line}")
    return out


def first_start() -> None:
    if not os.path.exists("/usr/bin/chromium"):
        print("first start: skipped (/usr/bin/chromium is missing)")
        return
    import tempfile

    with tempfile.TemporaryDirectory(prefix="explorer-first-start-") as cache:
        start_once(cache, "empty caches")
        start_once(cache, "warm caches (the same directory again)")


FIGURES = {"server": "server: slider move", "playing": "browser, animation playing",
           "paused": "browser, animation paused"}


def _medians(text: str) -> dict[str, float]:
    out = {}
    for line in text.splitlines():
        for key, start in FIGURES.items():
            if line.startswith(start) and "median " in line:
                out[key] = float(line.split("median ")[1].split(" ms")[0])
    return out


def compare(baseline: str, rounds: int = 2) -> None:
    """1 and 2 (``latency``) of this checkout and of ``baseline``, alternately, ``rounds`` times each."""
    runs: dict[str, list[tuple[dict[str, float], float]]] = {"this": [], "baseline": []}
    for k in range(rounds):
        for label, root in (("baseline", Path(baseline).resolve()), ("this", CHECKOUT)):
            load = os.getloadavg()[0]
            env = {**os.environ, "EXPLORER_BENCH_CHECKOUT": str(root), "PYTHONPATH": str(root)}
            print(f"round {k + 1}, {label} ({root}), load average {load:.1f} ...", flush=True)
            run = subprocess.run([sys.executable, __file__, "latency"], env=env, cwd=root, capture_output=True,
                                 text=True, timeout=1800)
            got = _medians(run.stdout)
            if run.returncode != 0 or len(got) < len(FIGURES):
                print(f"  failed (exit {run.returncode}): {run.stderr[-400:]}")
            runs[label].append((got, load))
            print("  " + ", ".join(f"{key} {v:.0f} ms" for key, v in got.items()), flush=True)
    print("medians over the rounds (this / baseline):")
    for key in FIGURES:
        mine = [r[key] for r, _ in runs["this"] if key in r]
        base = [r[key] for r, _ in runs["baseline"] if key in r]
        if mine and base:
            a, b = statistics.median(mine), statistics.median(base)
            print(f"  {key}: {a:.0f} ms / {b:.0f} ms = {a / b:.2f} (this: {', '.join(f'{v:.0f}' for v in mine)}; "
                  f"baseline: {', '.join(f'{v:.0f}' for v in base)})")
    loads = [f"{load:.1f}" for label in ("baseline", "this") for _, load in runs[label]]
    print(f"  load averages at the runs' starts: {', '.join(loads)}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["compare"]:
        compare(sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 2)
        sys.exit(0)
    if sys.argv[1:] == ["latency"]:
        server_latency()
        browser()
        sys.exit(0)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip() if shutil.which("uptime") \
        else f"load average {os.getloadavg()[0]:.1f}"
    print(f"{load} ({os.cpu_count()} cores)")
    first_start()
    if sys.argv[1:] == ["first-start"]:
        sys.exit(0)
    server_latency()
    browser()
    five_tabs()
