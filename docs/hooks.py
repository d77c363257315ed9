"""MkDocs hooks: generated pages and math rendered to KaTeX HTML at build time (nothing fetched when viewed).

- ``on_files`` adds the generated files: one walkthrough page and one notebook per model
  (:mod:`gen_walkthrough`), one page per example script (its module docstring is the page, its code
  follows; the script itself is copied next to it), and KaTeX's stylesheet and fonts from
  ``node_modules/katex`` (``npm install katex@0.16``) under ``assets/katex/``.
- ``on_page_content`` replaces the math that ``pymdownx.arithmatex`` (generic mode) marks up with
  the HTML of ``katex.renderToString``, one Node.js process per page; a formula KaTeX rejects fails
  the build.
"""

from __future__ import annotations

import ast
import html
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if str(DOCS) not in sys.path:
    sys.path.insert(0, str(DOCS))

import gen_walkthrough  # noqa: E402

KATEX = ROOT / "node_modules" / "katex"

_NODE = r"""
const katex = require(process.argv[1]);
let data = "";
process.stdin.on("data", (c) => { data += c; });
process.stdin.on("end", () => {
  const out = [];
  for (const [tex, display] of JSON.parse(data)) {
    try {
      out.push(katex.renderToString(tex, {displayMode: display, throwOnError: true, output: "htmlAndMathml"}));
    } catch (e) {
      out.push({error: String(e.message || e), tex: tex});
    }
  }
  process.stdout.write(JSON.stringify(out));
});
"""

_MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)


def _examples() -> list[Path]:
    return sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))


def example_markdown(path: Path) -> str:
    """The page of one example: its module docstring, then its code (without the docstring)."""
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    doc = ast.get_docstring(tree) or path.stem
    body = text
    if tree.body and isinstance(tree.body[0], ast.Expr) and isinstance(tree.body[0].value, ast.Constant):
        body = "\n".join(text.splitlines()[tree.body[0].end_lineno:]).lstrip("\n")
    title, _, rest = doc.partition("\n")
    return "\n".join([f"# {path.stem[:2]}. {title.strip().rstrip('.')}", "", rest.strip(), "",
                      f"Run it from the project's top directory: `python3 examples/{path.name}` "
                      f"([download]({path.name})). The `# %%` markers make each part a cell in editors that "
                      "run scripts as notebooks.", "", "```python", body.rstrip(), "```", ""])


def conventions_svg() -> str:
    """The two-link biped's coordinates, drawn from the generated model's own ``points`` routine."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from explorer import load_model

    model = load_model("two-link")
    p = model.parameters()
    q1, q2 = 0.6, 0.3
    P = model.module.points(np.array([q1, q2]), p)  # stance foot, hip, swing foot
    foot, hip, swing = P
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    ax.axhline(0.0, color="0.6", lw=1)
    ax.plot(*zip(foot, hip, strict=True), color="tab:blue", lw=4, solid_capstyle="round", label="stance leg")
    ax.plot(*zip(hip, swing, strict=True), color="tab:orange", lw=4, solid_capstyle="round", label="swing leg")
    ax.plot(*hip, "o", color="k", ms=14, label="hip mass $m_H$")
    ax.plot([0, 0], [0, 1.05], ":", color="0.4")
    t = np.linspace(0.0, q2, 30)
    ax.plot(0.35 * np.sin(t), 0.35 * np.cos(t), color="tab:blue")
    ax.annotate("$q_2 > 0$", (0.35 * np.sin(q2 / 2), 0.35 * np.cos(q2 / 2)), xytext=(6, 4),
                textcoords="offset points", color="tab:blue")
    # q1: at the hip, from the direction of the stance foot to the swing leg (q1 = 0: legs coincide)
    a0, a1 = np.pi + q2, np.pi + q2 - q1  # directions measured like q2, from +y clockwise
    t = np.linspace(a1, a0, 30)
    ax.plot(hip[0] + 0.3 * np.sin(t), hip[1] + 0.3 * np.cos(t), color="tab:orange")
    ax.annotate("$q_1 > 0$", (hip[0] + 0.3 * np.sin((a0 + a1) / 2), hip[1] + 0.3 * np.cos((a0 + a1) / 2)),
                xytext=(4, -14), textcoords="offset points", color="tab:orange")
    ax.annotate("", xy=(0.45, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->"})
    ax.annotate("", xy=(0, 0.45), xytext=(0, 0), arrowprops={"arrowstyle": "->"})
    ax.text(0.47, -0.06, "$x$")
    ax.text(-0.07, 0.47, "$y$")
    ax.text(foot[0] - 0.05, -0.1, "stance foot (origin)", ha="right")
    ax.text(swing[0], swing[1] - 0.1, "swing foot", ha="center")
    ax.set_aspect("equal")
    ax.set_xlim(-0.9, 1.0)
    ax.set_ylim(-0.25, 1.3)
    ax.axis("off")
    ax.legend(loc="upper left", frameon=False, fontsize=9)
    ax.set_title(f"two-link biped at $q_1 = {q1}$, $q_2 = {q2}$ rad (points from the generated code)", fontsize=9)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    return buf.getvalue()


def on_config(config: Any) -> Any:
    # MkDocs restores sys.path after loading a hook; the generators import the project at build time.
    for path in (str(ROOT), str(DOCS)):
        if path not in sys.path:
            sys.path.insert(0, path)
    return config


def on_files(files: Files, config: Any) -> Files:
    files.append(File.generated(config, "figures/conventions.svg", content=conventions_svg()))
    for name, slug in gen_walkthrough.MODEL_SLUGS.items():
        files.append(File.generated(config, f"walkthrough/{slug}.md", content=gen_walkthrough.page_markdown(name)))
        files.append(File.generated(config, f"notebooks/{slug}.ipynb", content=gen_walkthrough.notebook_json(name)))
    for path in _examples():
        files.append(File.generated(config, f"examples/{path.stem}.md", content=example_markdown(path)))
        files.append(File.generated(config, f"examples/{path.name}", abs_src_path=str(path)))
    dist = KATEX / "dist"
    if not (dist / "katex.min.css").is_file():
        raise PluginError(f"KaTeX not found under node_modules/katex: run `npm install katex@0.16` in {ROOT.name}/")
    files.append(File.generated(config, "assets/katex/katex.min.css", abs_src_path=str(dist / "katex.min.css")))
    for font in sorted((dist / "fonts").iterdir()):
        if font.suffix in (".woff2", ".woff", ".ttf"):
            files.append(File.generated(config, f"assets/katex/fonts/{font.name}", abs_src_path=str(font)))
    return files


def render_math(items: list[tuple[str, bool]]) -> list[str]:
    """KaTeX HTML of each ``(tex, display)``; raises :class:`PluginError` naming a rejected formula."""
    if not items:
        return []
    try:
        proc = subprocess.run(["node", "-e", _NODE, str(KATEX)], input=json.dumps(items), capture_output=True,
                              text=True, check=True, timeout=300)
    except (OSError, subprocess.SubprocessError) as exc:
        raise PluginError(f"KaTeX rendering failed: {exc}") from exc
    out = json.loads(proc.stdout)
    for res in out:
        if isinstance(res, dict):
            raise PluginError(f"KaTeX rejected {res['tex'][:200]!r}: {res['error']}")
    return [str(r) for r in out]


def _strip_delimiters(tex: str) -> tuple[str, bool]:
    tex = html.unescape(tex).strip()
    if tex.startswith(r"\[") and tex.endswith(r"\]"):
        return tex[2:-2], True
    if tex.startswith(r"\(") and tex.endswith(r"\)"):
        return tex[2:-2], False
    raise PluginError(f"unexpected math markup: {tex[:80]!r}")


def on_page_content(content: str, page: Any, config: Any, files: Files) -> str:
    matches = list(_MATH.finditer(content))
    if not matches:
        return content
    rendered = render_math([_strip_delimiters(m.group(2)) for m in matches])
    pieces: list[str] = []
    last = 0
    for m, out in zip(matches, rendered, strict=True):
        pieces += [content[last:m.start()], f'<{m.group(1)} class="arithmatex">{out}</{m.group(1)}>']
        last = m.end()
    pieces.append(content[last:])
    return "".join(pieces)
