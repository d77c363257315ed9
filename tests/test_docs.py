"""The documentation site: a strict MkDocs build, every built page checked in headless Chromium (no console
error, no request leaving localhost, equations rendered by KaTeX, no raw ``$$``), the print stylesheet
(a walkthrough printed to PDF into ``test-artifacts/docs/``), and the generated walkthrough notebooks
executed with nbclient."""

from __future__ import annotations

import functools
import http.server
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parent.parent
ARTIFACTS = ROOT / "test-artifacts" / "docs"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
sys.path.insert(0, str(ROOT / "docs"))


@pytest.fixture(scope="session")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("mkdocs", reason="the docs extra is not installed: pip install -e '.[docs]'")
    pytest.importorskip("material", reason="the docs extra is not installed: pip install -e '.[docs]'")
    if not (ROOT / "node_modules" / "katex" / "package.json").is_file():
        pytest.skip("KaTeX is not installed: npm install --no-save katex@0.16 (.ci/run does)")
    built = os.environ.get("COUPLING_EXPLORER_DOCS_SITE")
    if built:
        # .ci/run has just built the site with the same strict command: check that build, not a second one
        site_dir = Path(built)
        assert (site_dir / "index.html").is_file(), f"COUPLING_EXPLORER_DOCS_SITE={built} holds no built site"
        return site_dir
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return out


def pages(site: Path) -> list[Path]:
    return sorted(p for p in site.rglob("*.html") if p.name != "404.html")


def test_every_walkthrough_step_is_on_its_page(site: Path) -> None:
    from gen_walkthrough import MODEL_SLUGS

    from derivations import derive, get_model
    from derivations.walkthrough import steps

    for name, slug in MODEL_SLUGS.items():
        html = (site / "walkthrough" / f"{slug}.html").read_text(encoding="utf-8")
        for st in steps(derive(get_model(name))):
            assert f'id="{st.id.lower()}"' in html, (name, st.id)
        assert (site / "notebooks" / f"{slug}.ipynb").is_file()
    two = (site / "walkthrough" / "two_link.html").read_text(encoding="utf-8")
    assert 'id="reduction"' in two and 'id="ds-dt"' in two


def test_site_has_the_pages_of_the_issue(site: Path) -> None:
    for rel in ("index.html", "conventions.html", "methods.html", "feasibility.html", "reproduction.html", "examples.html",
                "api/derivations.html", "api/explorer.html", "tutorials/export_c.html", "tutorials/dask_grid.html",
                "tutorials/new_model.html", "figures/conventions.svg", "figures/feasibility.png",
                "examples/00_derive_two_link.html", "assets/katex/katex.min.css"):
        assert (site / rel).is_file(), rel
    api = (site / "api" / "explorer.html").read_text(encoding="utf-8")
    assert "optimize_gait" in api and "walk_many" in api


@pytest.fixture(scope="session")
def served(site: Path) -> Iterator[str]:
    class QuietHandler(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:  # noqa: A002
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(QuietHandler, directory=str(site)))
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_pages_in_chromium(site: Path, served: str) -> None:
    if not Path(CHROMIUM).exists():
        pytest.skip("Chromium is not installed at /usr/bin/chromium (.ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    problems: list[str] = []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        context = browser.new_context()
        page = context.new_page()
        current = {"url": ""}
        page.on("console", lambda m: problems.append(f"{current['url']}: console {m.type}: {m.text}")
                if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"{current['url']}: page error: {e}"))

        def check_request(req: object) -> None:
            url = req.url  # type: ignore[attr-defined]
            parsed = urlparse(url)
            if parsed.scheme in ("data", "blob", "about"):
                return
            if parsed.scheme == "file" or parsed.hostname in ("127.0.0.1", "localhost"):
                return
            problems.append(f"{current['url']}: request leaves localhost: {url}")

        page.on("request", check_request)
        for path in pages(site):
            rel = path.relative_to(site).as_posix()
            current["url"] = rel
            response = page.goto(f"{served}/{rel}", wait_until="load", timeout=120_000)
            assert response is not None and response.ok, rel
            # the rendered prose (code samples may quote LaTeX on purpose, e.g. a docstring's ``$$ ... $$``)
            text = page.evaluate("""() => { const a = (document.querySelector('article') || document.body).cloneNode(true);
                a.querySelectorAll('code, pre, .katex').forEach(e => e.remove()); return a.innerText; }""")
            has_math = "arithmatex" in path.read_text(encoding="utf-8")
            n_katex = page.locator(".katex").count()
            if has_math and n_katex == 0:
                problems.append(f"{rel}: math on the page but no KaTeX element")
            for raw in ("$$", "\\begin{", "\\frac{"):
                if raw in text:
                    problems.append(f"{rel}: raw LaTeX {raw!r} in the rendered text")
            if rel.startswith("walkthrough/") and n_katex < 100:
                problems.append(f"{rel}: only {n_katex} KaTeX elements on a walkthrough page")
            if rel == "walkthrough/two_link.html":
                page.emulate_media(media="print")
                hidden = page.evaluate("getComputedStyle(document.querySelector('.md-sidebar')).display")
                if hidden != "none":
                    problems.append(f"{rel}: the print stylesheet does not hide the navigation ({hidden})")
                ARTIFACTS.mkdir(parents=True, exist_ok=True)
                pdf = page.pdf(path=str(ARTIFACTS / "two_link_walkthrough.pdf"), format="A4")
                if len(pdf) < 50_000:
                    problems.append(f"{rel}: the printed PDF is only {len(pdf)} bytes")
                page.emulate_media(media="screen")
        browser.close()
    assert not problems, "\n".join(problems[:40])


@pytest.mark.parametrize("name", ["two-link", "acrobot", "three-link", "five-link", "five-link-passive-knees"])
def test_walkthrough_notebook_executes(name: str, tmp_path: Path) -> None:
    pytest.importorskip("nbclient", reason="the docs extra is not installed: pip install -e '.[docs]'")
    pytest.importorskip("ipykernel", reason="the docs extra is not installed: pip install -e '.[docs]'")
    from gen_walkthrough import notebook
    from nbclient import NotebookClient

    nb = notebook(name)
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "M-orthonormal frame and ds/dt check out" in outputs
